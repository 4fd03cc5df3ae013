/*
 * test_daemon_warmup: mcstatd serves before its denoise engine is built.
 *
 * The daemon opens its sockets first and builds the engine on libuv's thread pool; the config
 * key engine_build_delay_ms holds that build back so the warming window is long enough to
 * observe on any machine. While it warms, HEALTH and STATUS say "engine":"warming", a job is
 * accepted and its tiles are leased and merged; its end of iteration waits for the engine, and
 * the job then completes. A build that fails (a device that does not exist) is reported in
 * HEALTH with its error; a new submit is refused with a typed error and the daemon keeps
 * serving.
 */
#include "test_daemon_peer.h"

#define SIDE          64  /* one 64² tile */
#define STOP_SPP      8   /* m: 4 + 4 spp, two iterations (both wait for the engine first) */
#define VARIANT       "m"
#define BUILD_DELAY   "engine_build_delay_ms=3000" /* far longer than the checks while warming */
#define BAD_DEVICE    "device=opencl:99:99"        /* no such platform anywhere */
#define ENGINE_WAIT_S 30.0                         /* a failed build is reported within this */

static struct peer_daemon dmn;

static bool json_has(const char *text, const char *needle)
{
    return strstr(text, needle) != NULL;
}

static void test_serves_while_warming(void **state)
{
    (void)state;
    static const char *const sets[] = {BUILD_DELAY, NULL};
    peer_daemon_start(&dmn, mcs_test_tmp_path("state"), sets);
    struct peer client, worker;
    peer_open(&client, peer_connect_tcp(dmn.port), MCS_ROLE_CLIENT);
    peer_open(&worker, peer_connect_unix(dmn.sock), MCS_ROLE_WORKER);
    char *health = peer_json(&client, false);
    if (!json_has(health, "\"engine\":\"warming\""))
        fail_msg("HEALTH before the build: %s", health);
    free(health);
    char *status = peer_json(&client, true);
    assert_true(json_has(status, "\"engine\":\"warming\""));
    free(status);

    uint64_t id = peer_submit(&client, VARIANT, SIDE, STOP_SPP);
    assert_int_equal(peer_work_once(&worker), 1); /* leased and merged while warming */
    health = peer_json(&client, false);
    bool warming = json_has(health, "\"engine\":\"warming\"");
    free(health);
    assert_true(warming); /* the end of iteration 0 waits: no lease of iteration 1 yet */
    peer_drive(&client, &worker, id, 0);
    health = peer_json(&client, false);
    assert_true(json_has(health, "\"engine\":\"ready\""));
    free(health);
    assert_int_equal(peer_job_info(&client, id).state, MCS_JOB_DONE);
    peer_close(&worker);
    peer_close(&client);
    peer_daemon_stop(&dmn);
}

/* HEALTH until the engine is no longer warming; the last reply (heap). */
static char *health_after_build(struct peer *client)
{
    struct timespec nap = {0, PEER_POLL_US * 1000};
    for (double t = 0; t < ENGINE_WAIT_S; t += PEER_POLL_US / 1e6) {
        char *health = peer_json(client, false);
        if (!json_has(health, "\"engine\":\"warming\""))
            return health;
        free(health);
        nanosleep(&nap, NULL);
    }
    fail_msg("the engine build did not finish");
    return NULL;
}

static void test_failed_build_is_reported(void **state)
{
    (void)state;
    static const char *const sets[] = {BAD_DEVICE, NULL};
    peer_daemon_start(&dmn, mcs_test_tmp_path("state-bad"), sets);
    struct peer client;
    peer_open(&client, peer_connect_tcp(dmn.port), MCS_ROLE_CLIENT);
    char *health = health_after_build(&client);
    if (!json_has(health, "\"engine\":\"failed\"") || !json_has(health, "\"engine_error\":"))
        fail_msg("HEALTH after a failed build: %s", health);
    free(health);

    struct mcs_msg m;
    peer_submit_msg(&m, VARIANT, SIDE, STOP_SPP);
    peer_send(&client, &m);
    struct mcs_proto_header h;
    struct mcs_msg r;
    assert_int_equal(peer_recv(&client, &h, &r), 0);
    assert_int_equal(r.type, MCS_MSG_ERROR);
    assert_non_null(strstr(r.u.error.text, "denoise engine is unavailable"));
    peer_health_ok(&client); /* still serving */
    peer_close(&client);
    peer_daemon_stop(&dmn);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_serves_while_warming),
        cmocka_unit_test(test_failed_build_is_reported),
    };
    return mcs_test_run_in_tmpdir("daemon_warmup", tests, sizeof tests / sizeof tests[0]);
}
