/*
 * test_worker_farm: mcstatd with real mcstat-worker processes rendering the Cornell box.
 *
 * One daemon (127.0.0.1 port 0 and a Unix socket, 32-pixel tiles) serves jobs of the same
 * 64×64 frame; the test submits them itself over MCSP (the film's maxdepth, scale and content
 * hash come from `mcstat-render --describe --json`, as `mcstat submit` does). The final
 * statistics EXR of a job rendered by one worker must equal, byte for byte, the one rendered
 * by three workers (on both socket kinds, with other thread counts), for a uniform and an
 * adaptive variant; and when a worker is SIGKILLed while it holds leases, the tiles are leased
 * again and the result is still the same bytes. Workers stop on SIGTERM with status 0, and
 * hand back the leases they have not started (LEASE_RELEASE): another worker gets such a tile
 * while the stopping one still renders its last, and the result is the same bytes.
 */
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <arpa/inet.h>
#include <time.h>
#include <unistd.h>

#include "mcs_test.h"
#include "mcs_wire.h"

#define FARM_SIDE        64 /* film side, pixels: 4 tiles of FARM_TILE */
#define FARM_TILE        "tile_size=32"
#define FARM_SEED        11
#define FARM_UNIFORM_SPP 8  /* mcl, exponential schedule: iterations of 4 and 4 spp */
#define FARM_ADAPT_SPP   64 /* asm+mcl: 32 spp uniform, then adaptive iterations */
#define FARM_TILES       4
#define START_S          20.0 /* the daemon writes its port file within this */
#define JOB_S            50.0 /* one job finishes within this */
#define STOP_S           20.0 /* a process exits within this after SIGTERM */
#define RECV_S           20   /* one reply arrives within this */
#define NAP_US           5000 /* polling period */
#define US_PER_S         1e6
#define READ_CHUNK       65536
#define MAX_WORKERS      3
#define RENEW_SIDE       32   /* one tile */
#define RENEW_SPP        1024 /* last iterations of 256 and 512 spp: longer than the lease */
#define RENEW_LEASE_SET  "lease_timeout_ms=300"
#define WRONG_HASH       "xxh3:0123456789abcdef"
#define RELEASE_W        64   /* a 64×32 frame: two tiles, one rendering, one prefetched */
#define RELEASE_H        32
#define RELEASE_SPP      1024 /* one iteration of 1024 spp: seconds per tile on one thread */
#define RELEASE_TILES    2    /* (the default 120 s lease timeout: no expiry hands a tile on) */

static pid_t daemon_pid;
static int daemon_port;
static int client_fd = -1;
static struct mcs_buf client_in;
static uint32_t client_rid;

struct scene_desc {
    uint32_t maxdepth;
    double film_scale;
    char hash[MCS_PROTO_HASH_SIZE];
};
static struct scene_desc desc;
static uint64_t adaptive_one; /* the asm+mcl job rendered by one worker (0: not yet) */

static void nap(void)
{
    struct timespec ts = {0, NAP_US * 1000};
    nanosleep(&ts, NULL);
}

/* ---- the test's MCSP client ---------------------------------------------------------------- */

static void client_send(const struct mcs_msg *m)
{
    struct mcs_buf out;
    char err[MCS_ERR_LEN];
    mcs_buf_init(&out, MCS_PROTO_HEADER_SIZE + (size_t)MCS_PROTO_MIN_PAYLOAD_LIMIT);
    assert_int_equal(mcs_wire_encode(&out, ++client_rid, 0, m, err), MCS_OK);
    for (size_t done = 0; done < out.len;) {
        ssize_t k = send(client_fd, out.data + done, out.len - done, MSG_NOSIGNAL);
        assert_true(k > 0);
        done += (size_t)k;
    }
    mcs_buf_fini(&out);
}

/* The next reply, decoded; a JSON reply is copied into *json (malloc'ed) and consumed. */
static void client_recv(struct mcs_msg *m, char **json)
{
    for (;;) {
        struct mcs_proto_header h;
        size_t flen = 0;
        char err[MCS_ERR_LEN];
        assert_int_equal(mcs_wire_frame_scan(client_in.data, client_in.len, MCS_PROTO_MAX_PAYLOAD,
                                             &h, &flen, err),
                         MCS_OK);
        if (flen > 0) {
            assert_int_equal(mcs_wire_decode(h.type, client_in.data + MCS_PROTO_HEADER_SIZE,
                                             h.payload_len, m, err),
                             MCS_OK);
            if (json && m->type == MCS_MSG_STATUS_REPLY) {
                *json = calloc(1, m->u.json.len + 1);
                memcpy(*json, m->u.json.json, m->u.json.len);
            }
            mcs_buf_consume(&client_in, flen);
            return;
        }
        assert_int_equal(mcs_buf_reserve(&client_in, READ_CHUNK), MCS_OK);
        ssize_t k = recv(client_fd, client_in.data + client_in.len, READ_CHUNK, 0);
        assert_true(k > 0);
        client_in.len += (size_t)k;
    }
}

static void client_connect(void)
{
    client_fd = socket(AF_INET, SOCK_STREAM, 0);
    struct sockaddr_in a = {.sin_family = AF_INET, .sin_port = htons((uint16_t)daemon_port)};
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    assert_int_equal(connect(client_fd, (struct sockaddr *)&a, sizeof a), 0);
    struct timeval tv = {RECV_S, 0};
    setsockopt(client_fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
    mcs_buf_init(&client_in, MCS_PROTO_HEADER_SIZE + (size_t)MCS_PROTO_MAX_PAYLOAD + READ_CHUNK);
    struct mcs_msg m = {.type = MCS_MSG_HELLO}, r;
    m.u.hello.version_min = m.u.hello.version_max = MCS_PROTO_VERSION;
    m.u.hello.role = MCS_ROLE_CLIENT;
    m.u.hello.max_payload = MCS_PROTO_MAX_PAYLOAD;
    snprintf(m.u.hello.node, sizeof m.u.hello.node, "test_worker_farm");
    client_send(&m);
    client_recv(&r, NULL);
    assert_int_equal(r.type, MCS_MSG_WELCOME);
}

/* Submit a w×h job; spp_per_iteration 0 keeps the variant's schedule. */
static uint64_t submit_rect(const char *variant, uint64_t spp, uint32_t w, uint32_t h,
                            const char *hash, uint64_t spp_per_iteration)
{
    static struct mcs_msg m; /* large: paths and options */
    memset(&m, 0, sizeof m);
    m.type = MCS_MSG_JOB_SUBMIT;
    struct mcs_msg_job_submit *s = &m.u.job_submit;
    snprintf(s->scene_path, sizeof s->scene_path, "%s/tests/scenes/cornell-box/scene.pbrt",
             mcs_test_source_dir());
    snprintf(s->scene_hash, sizeof s->scene_hash, "%s", hash);
    if (spp_per_iteration) {
        s->options[0].type = MCS_OPT_U64;
        snprintf(s->options[0].key, sizeof s->options[0].key, "spp_per_iteration");
        s->options[0].u64 = spp_per_iteration;
        s->noptions = 1;
    }
    s->width = w;
    s->height = h;
    s->maxdepth = desc.maxdepth;
    s->film_scale = desc.film_scale;
    s->seed = FARM_SEED;
    snprintf(s->variant, sizeof s->variant, "%s", variant);
    s->stop.kind = MCS_STOP_SPP;
    s->stop.spp = spp;
    client_send(&m);
    struct mcs_msg r;
    client_recv(&r, NULL);
    assert_int_equal(r.type, MCS_MSG_JOB_ACCEPTED);
    return r.u.job_ref.job_id;
}

static uint64_t submit(const char *variant, uint64_t spp, uint32_t side, const char *hash)
{
    return submit_rect(variant, spp, side, side, hash, 0);
}

/* A job's state; *iterations gets the iterations it has finished. */
static uint8_t job_state(uint64_t id, uint32_t *iterations)
{
    struct mcs_msg m = {.type = MCS_MSG_JOB_STATUS}, r;
    m.u.job_ref.job_id = id;
    client_send(&m);
    client_recv(&r, NULL);
    assert_int_equal(r.type, MCS_MSG_JOB_INFO);
    *iterations = r.u.job_info.iteration;
    return r.u.job_info.state;
}

/* Wait for job id to be done; returns the iterations it took. */
static uint32_t wait_done(uint64_t id)
{
    uint32_t iterations = 0;
    for (double t = 0; t < JOB_S; t += NAP_US / US_PER_S) {
        if (job_state(id, &iterations) == MCS_JOB_DONE)
            return iterations;
        nap();
    }
    fail_msg("job %llu not done within %.0f s", (unsigned long long)id, JOB_S);
    return 0;
}

/* A counter of a STATUS document. */
static long long json_counter(const char *json, const char *name)
{
    char key[MCS_PROTO_NAME_MAX];
    snprintf(key, sizeof key, "\"%s\":", name);
    const char *p = strstr(json, key);
    assert_non_null(p);
    return strtoll(p + strlen(key), NULL, 10);
}

/* The STATUS document into *json (heap; the caller's variable, which outlives the call). */
static void status_json(char **json)
{
    struct mcs_msg m = {.type = MCS_MSG_STATUS}, r;
    *json = NULL;
    client_send(&m);
    client_recv(&r, json);
    assert_non_null(*json);
}

/* A daemon counter from STATUS. */
static long long counter(const char *name)
{
    char *json;
    status_json(&json);
    long long v = json_counter(json, name);
    free(json);
    return v;
}

/* ---- processes ----------------------------------------------------------------------------- */

static void describe_scene(void)
{
    char scene[1024];
    snprintf(scene, sizeof scene, "%s/tests/scenes/cornell-box/scene.pbrt", mcs_test_source_dir());
    const char *args[] = {"--describe", scene, "--json", NULL};
    const char *out = mcs_test_tmp_path("describe.json");
    mcs_test_assert_status(mcs_test_run_bin("mcstat-render", args, NULL, out, NULL, START_S), 0,
                           "mcstat-render --describe", NULL);
    char *text = mcs_test_read_file(out);
    const char *md = strstr(text, "\"maxdepth\":"), *fs = strstr(text, "\"film_scale\":");
    const char *hs = strstr(text, "\"hash\":\"");
    assert_true(md && fs && hs);
    desc.maxdepth = (uint32_t)strtoul(md + strlen("\"maxdepth\":"), NULL, 10);
    desc.film_scale = strtod(fs + strlen("\"film_scale\":"), NULL);
    hs += strlen("\"hash\":\"");
    snprintf(desc.hash, sizeof desc.hash, "%.*s", (int)strcspn(hs, "\""), hs);
    free(text);
}

/* Start mcstatd with its state in tmp/<state_name> and one more --set (NULL: none). */
static int start_daemon(const char *state_name, const char *extra_set)
{
    const char *port_file = mcs_test_tmp_path("port");
    unlink(port_file);
    const char *argv[] = {mcs_test_bin("mcstatd"),
                          "--listen",
                          "127.0.0.1:0",
                          "--unix",
                          mcs_test_tmp_path("sock"),
                          "--state-dir",
                          mcs_test_tmp_path(state_name),
                          "--port-file",
                          port_file,
                          "--device",
                          "cpu",
                          "--set",
                          FARM_TILE,
                          "--set",
                          "log_level=warn",
                          extra_set ? "--set" : NULL,
                          extra_set,
                          NULL};
    daemon_pid = mcs_test_spawn(argv, NULL, NULL, mcs_test_tmp_path("daemon.err"));
    for (double t = 0; t < START_S; t += NAP_US / US_PER_S) {
        FILE *f = fopen(port_file, "r");
        int ok = f && fscanf(f, "%d", &daemon_port) == 1;
        if (f)
            fclose(f);
        if (ok) {
            client_connect();
            return 0;
        }
        nap();
    }
    return -1;
}

static void stop_daemon(void)
{
    close(client_fd);
    mcs_buf_fini(&client_in);
    kill(daemon_pid, SIGTERM);
    mcs_test_assert_status(mcs_test_wait(daemon_pid, STOP_S), 0, "mcstatd after SIGTERM",
                           mcs_test_tmp_path("daemon.err"));
}

/* Start a worker on the Unix socket (tcp = 0) or TCP with `threads` render threads. */
static pid_t start_worker(int tcp, const char *threads, const char *err_name)
{
    char addr[1100];
    if (tcp)
        snprintf(addr, sizeof addr, "127.0.0.1:%d", daemon_port);
    else
        snprintf(addr, sizeof addr, "unix:%s", mcs_test_tmp_path("sock"));
    const char *argv[] = {mcs_test_bin("mcstat-worker"),
                          "--connect",
                          addr,
                          "--threads",
                          threads,
                          "--log-level",
                          "warn",
                          NULL};
    return mcs_test_spawn(argv, NULL, NULL, mcs_test_tmp_path(err_name));
}

static void stop_worker(pid_t pid, const char *err_name)
{
    kill(pid, SIGTERM);
    mcs_test_assert_status(mcs_test_wait(pid, STOP_S), 0, "mcstat-worker after SIGTERM",
                           mcs_test_tmp_path(err_name));
}

/* The final statistics EXR of job id, whole. */
static char *stats_of(uint64_t id, size_t *len)
{
    char path[2048];
    snprintf(path, sizeof path, "%s/jobs/%llu/stats.exr", mcs_test_tmp_path("state"),
             (unsigned long long)id);
    FILE *f = fopen(path, "rb");
    assert_non_null(f);
    fseek(f, 0, SEEK_END);
    *len = (size_t)ftell(f);
    rewind(f);
    char *data = malloc(*len);
    assert_int_equal(fread(data, 1, *len, f), *len);
    fclose(f);
    return data;
}

static void assert_same_stats(uint64_t a, uint64_t b)
{
    size_t la, lb;
    char *da = stats_of(a, &la), *db = stats_of(b, &lb);
    assert_true(la > 0);
    assert_int_equal(la, lb);
    assert_memory_equal(da, db, la);
    free(da);
    free(db);
}

/* Render one job with `n` workers (the first on the Unix socket with 2 threads, the others
 * alternating TCP and Unix with 1 thread) and stop them. */
static uint64_t render_with(const char *variant, uint64_t spp, int n)
{
    static const char *const errs[MAX_WORKERS] = {"w0.err", "w1.err", "w2.err"};
    pid_t w[MAX_WORKERS];
    for (int i = 0; i < n; i++)
        w[i] = start_worker(i % 2, n == 1 ? "2" : "1", errs[i]);
    uint64_t id = submit(variant, spp, FARM_SIDE, desc.hash);
    wait_done(id);
    for (int i = 0; i < n; i++)
        stop_worker(w[i], errs[i]);
    return id;
}

/* ---- tests ----------------------------------------------------------------------------------- */

static void test_uniform_one_vs_three(void **state)
{
    (void)state;
    uint64_t one = render_with("mcl", FARM_UNIFORM_SPP, 1);
    uint64_t three = render_with("mcl", FARM_UNIFORM_SPP, MAX_WORKERS);
    assert_same_stats(one, three);
}

static void test_adaptive_one_vs_three(void **state)
{
    (void)state;
    adaptive_one = render_with("asm+mcl", FARM_ADAPT_SPP, 1);
    uint64_t three = render_with("asm+mcl", FARM_ADAPT_SPP, MAX_WORKERS);
    assert_same_stats(adaptive_one, three);
}

/* SIGKILL a worker that holds leases (two granted, no result in): they are leased again. */
static void test_sigkill_mid_lease(void **state)
{
    (void)state;
    uint64_t ref = adaptive_one ? adaptive_one : render_with("asm+mcl", FARM_ADAPT_SPP, 1);
    long long granted0 = counter("leases_granted"), dup0 = counter("leases_duplicated");
    long long merged0 = counter("results_accepted");
    pid_t victim = start_worker(0, "1", "victim.err");
    uint64_t id = submit("asm+mcl", FARM_ADAPT_SPP, FARM_SIDE, desc.hash);
    double t = 0;
    while (counter("leases_granted") - granted0 < 2 && t < JOB_S) {
        nap();
        t += NAP_US / US_PER_S;
    }
    assert_int_equal(counter("results_accepted"), merged0); /* still mid-lease */
    kill(victim, SIGKILL);
    mcs_test_wait(victim, STOP_S);
    pid_t rescuer = start_worker(1, "2", "rescuer.err");
    long long tiles = (long long)FARM_TILES * wait_done(id);
    assert_true(tiles > 0);
    stop_worker(rescuer, "rescuer.err");
    long long fresh = counter("leases_granted") - granted0 - (counter("leases_duplicated") - dup0);
    assert_true(fresh > tiles); /* something was leased again */
    assert_int_equal(counter("results_accepted") - merged0, tiles);
    assert_same_stats(ref, id);
}

/* Leases granted that were not duplicates, from one STATUS document. */
static long long fresh_leases(const char *json)
{
    return json_counter(json, "leases_granted") - json_counter(json, "leases_duplicated");
}

/*
 * SIGTERM of a worker that renders one tile and holds the other prefetched: it hands the
 * prefetched lease back, so a second worker gets that tile while the first still renders (no
 * result merged yet); without the release the tile would wait for the first worker's BYE,
 * after its result. Leases are counted without duplicates: an idle worker may also get a
 * duplicate of an outstanding lease (max_duplicates), which is not the hand-back. The
 * statistics equal an uninterrupted run's.
 */
static void test_sigterm_releases_prefetched(void **state)
{
    (void)state;
    pid_t one = start_worker(0, "2", "release-ref.err");
    uint64_t ref = submit_rect("mcl", RELEASE_SPP, RELEASE_W, RELEASE_H, desc.hash, RELEASE_SPP);
    wait_done(ref);
    stop_worker(one, "release-ref.err");

    char *before;
    status_json(&before);
    long long fresh0 = fresh_leases(before), merged0 = json_counter(before, "results_accepted");
    long long released0 = json_counter(before, "leases_released");
    free(before);
    pid_t stopping = start_worker(0, "1", "release-a.err");
    uint64_t id = submit_rect("mcl", RELEASE_SPP, RELEASE_W, RELEASE_H, desc.hash, RELEASE_SPP);
    double t = 0;
    while (counter("leases_granted") - counter("leases_duplicated") - fresh0 < RELEASE_TILES &&
           t < JOB_S) {
        nap();
        t += NAP_US / US_PER_S;
    }
    kill(stopping, SIGTERM);
    pid_t rescuer = start_worker(1, "1", "release-b.err");
    long long fresh = fresh0, merged = merged0;
    for (t = 0; fresh - fresh0 <= RELEASE_TILES && merged - merged0 < RELEASE_TILES && t < JOB_S;
         t += NAP_US / US_PER_S) {
        char *now;
        status_json(&now);
        fresh = fresh_leases(now);
        merged = json_counter(now, "results_accepted");
        free(now);
        nap();
    }
    assert_int_equal(fresh - fresh0, RELEASE_TILES + 1); /* the released tile, leased again */
    assert_int_equal(merged, merged0); /* ... while the stopping worker still rendered */
    assert_int_equal(counter("leases_released") - released0, 1);
    mcs_test_assert_status(mcs_test_wait(stopping, STOP_S), 0, "mcstat-worker after SIGTERM",
                           mcs_test_tmp_path("release-a.err"));
    wait_done(id);
    stop_worker(rescuer, "release-b.err");
    assert_int_equal(counter("leases_expired"), 0);
    assert_same_stats(ref, id);
}

/* A lease whose tile renders longer than the lease timeout stays alive by LEASE_RENEW. */
static void test_long_lease_renewed(void **state)
{
    (void)state;
    stop_daemon();
    assert_int_equal(start_daemon("state-renew", RENEW_LEASE_SET), 0);
    pid_t w = start_worker(0, "1", "renew.err");
    uint64_t id = submit("mcl", RENEW_SPP, RENEW_SIDE, desc.hash);
    wait_done(id);
    stop_worker(w, "renew.err");
    assert_int_equal(counter("leases_expired"), 0);
    assert_int_equal(counter("stale_leases"), 0);
}

/* A job whose content hash is not the scene's: the worker refuses it (and says so), renders
 * nothing for it, and goes on serving until SIGTERM. */
static void test_hash_mismatch_refused(void **state)
{
    (void)state;
    long long merged0 = counter("results_accepted");
    pid_t w = start_worker(1, "1", "hash.err");
    uint64_t id = submit("mcl", FARM_UNIFORM_SPP, FARM_SIDE, WRONG_HASH);
    char *text = NULL;
    for (double t = 0; t < JOB_S; t += NAP_US / US_PER_S) {
        text = mcs_test_read_file(mcs_test_tmp_path("hash.err"));
        if (strstr(text, "differs from the job's"))
            break;
        free(text);
        text = NULL;
        nap();
    }
    assert_non_null(text);
    free(text);
    assert_int_equal(counter("results_accepted"), merged0);
    struct mcs_msg m = {.type = MCS_MSG_JOB_CANCEL}, r;
    m.u.job_ref.job_id = id;
    client_send(&m);
    client_recv(&r, NULL);
    assert_int_equal(r.type, MCS_MSG_JOB_INFO);
    stop_worker(w, "hash.err");
}

static int group_setup(void **state)
{
    (void)state;
    if (mcs_test_tmpdir_create("worker_farm") != 0)
        return -1;
    describe_scene();
    return start_daemon("state", NULL);
}

static int group_teardown(void **state)
{
    (void)state;
    stop_daemon();
    return mcs_test_tmpdir_remove();
}

int main(void)
{
    mcs_test_bin_dir();
    mcs_test_source_dir();
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_uniform_one_vs_three), cmocka_unit_test(test_adaptive_one_vs_three),
        cmocka_unit_test(test_sigkill_mid_lease),    cmocka_unit_test(test_hash_mismatch_refused),
        cmocka_unit_test(test_sigterm_releases_prefetched),
        cmocka_unit_test(test_long_lease_renewed), /* last: restarts the daemon */
    };
    return cmocka_run_group_tests(tests, group_setup, group_teardown);
}
