/*
 * test_daemon_health: HEALTH and STATUS are answered while a 1-megapixel frame is denoised.
 *
 * A 1024² job of variant m stopping at 1 spp has one iteration; its end (finalize, the
 * denoiser's mean pass on the C reference, the result and statistics EXRs, the checkpoint)
 * runs on the daemon's thread pool and takes tens of seconds. The simulated worker returns
 * all 64 tiles of 128²; right after the last TILE_ACK a client sends HEALTH and STATUS. Their
 * replies must report that end of iteration as still running: HEALTH one iteration running,
 * STATUS the job "iterating" with every tile in and no iteration finished. So the loop
 * answered before the denoise was over. The round-trip times are printed (a benchmark figure,
 * not an assertion). The daemon is then killed: waiting for the denoise would only spend time
 * (test_daemon_adaptive and test_daemon_loop check finished jobs). Variant m rather than mcl
 * because its 18 planes per pixel ship 2.7 times fewer bytes than mcl's 50 on a loaded CI
 * machine; the end of iteration it starts is the same work on a smaller layout.
 */
#include "test_daemon_peer.h"

#include "mcs_clock.h"

#define SIDE        1024 /* film side: one megapixel */
#define TILE        128  /* tile side (the protocol's largest square tile): 64 tiles */
#define TILES       ((SIDE / TILE) * (SIDE / TILE))
#define STOP_SPP    1 /* one iteration of 1 spp, which is also the last */
#define VARIANT     "m"
#define KILL_WAIT_S 10.0 /* the killed daemon is reaped within this */
#define SIGNAL_EXIT 128  /* mcs_test_wait: 128 + the signal that ended the child */
#define JSON_KEY    128  /* bytes of a "key": pattern */

static const char *const sets[] = {"tile_size=128", NULL};
static struct peer_daemon dmn;

/* Return every lease of the only iteration; the last ACK means its end has been queued. */
static void return_every_tile(struct peer *w)
{
    uint32_t merged = 0;
    struct timespec nap = {0, PEER_POLL_US * 1000};
    for (double t = 0; merged < TILES;) {
        if (peer_work_once(w)) {
            merged++;
            continue;
        }
        nanosleep(&nap, NULL);
        t += PEER_POLL_US / 1e6;
        assert_true(t < PEER_DONE_S);
    }
}

/* The integer after "key": in a JSON text (asserting it is there). */
static long long json_int(const char *text, const char *key)
{
    char pat[JSON_KEY];
    snprintf(pat, sizeof pat, "\"%s\":", key);
    const char *at = strstr(text, pat);
    if (!at)
        fail_msg("no %s in %s", key, text);
    return strtoll(at + strlen(pat), NULL, 10);
}

/* One JSON request timed from send to reply, milliseconds. */
static char *timed_json(struct peer *client, bool full, double *ms)
{
    double t0 = mcs_clock_now_ms();
    char *text = peer_json(client, full);
    *ms = mcs_clock_now_ms() - t0;
    return text;
}

static void test_health_while_denoising(void **state)
{
    (void)state;
    peer_daemon_start(&dmn, mcs_test_tmp_path("state"), sets);
    struct peer client, worker;
    peer_open(&client, peer_connect_tcp(dmn.port), MCS_ROLE_CLIENT);
    peer_open(&worker, peer_connect_unix(dmn.sock), MCS_ROLE_WORKER);
    uint64_t id = peer_submit(&client, VARIANT, SIDE, STOP_SPP);
    return_every_tile(&worker);
    double health_ms, status_ms;

    char *health = timed_json(&client, false, &health_ms);
    assert_non_null(strstr(health, "\"status\":\"ok\""));
    assert_int_equal(json_int(health, "iterations_running"), 1);
    char *status = timed_json(&client, true, &status_ms);
    assert_int_equal(json_int(status, "iterations_running"), 1);
    assert_non_null(strstr(status, "\"state\":\"iterating\""));
    assert_int_equal(json_int(status, "tiles_done"), TILES);
    assert_int_equal(json_int(status, "iterations_done"), 0);
    assert_int_equal(json_int(status, "results_accepted"), TILES);

    assert_int_equal(peer_job_info(&client, id).iteration, 0);
    print_message("1024² %s end of iteration running: HEALTH answered in %.2f ms, STATUS in "
                  "%.2f ms\n",
                  VARIANT, health_ms, status_ms);
    free(health);
    free(status);
    peer_close(&worker);
    peer_close(&client);
    kill(dmn.pid, SIGKILL);
    assert_int_equal(mcs_test_wait(dmn.pid, KILL_WAIT_S), SIGNAL_EXIT + SIGKILL);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_health_while_denoising),
    };
    return mcs_test_run_in_tmpdir("daemon_health", tests, sizeof tests / sizeof tests[0]);
}
