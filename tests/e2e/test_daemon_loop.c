/*
 * test_daemon_loop: mcstatd end to end on 127.0.0.1 port 0 and a temporary Unix socket.
 *
 * A client submits a job over TCP; a simulated worker on the Unix socket leases tiles,
 * accumulates synthetic samples of exactly the leased ranges (value a function of pixel and
 * sample index, so any worker produces the same bits) and returns them, until the job is done
 * and its outputs exist. Malformed input (bad magic, unknown type, wrong state, counts that
 * do not match the lease) gets its typed ERROR or a close while HEALTH is still answered, and
 * a non-loopback listen address is refused at start.
 */
#include "test_daemon_peer.h"

#include <sys/stat.h>

#define JOB_SIDE 64 /* film side, pixels (4 tiles of 32) */
#define JOB_TILE "tile_size=32"
#define JOB_SPP  8 /* exponential schedule: iterations of 4 and 4 spp */

static const char *const daemon_sets[] = {JOB_TILE, NULL};
static struct peer_daemon dmn;

static void start_daemon_in(const char *state_dir)
{
    peer_daemon_start(&dmn, state_dir, daemon_sets);
}

static void start_daemon(void)
{
    start_daemon_in(mcs_test_tmp_path("state"));
}

static uint64_t submit(struct peer *client)
{
    return peer_submit(client, "mcl", JOB_SIDE, JOB_SPP);
}

/* ---- tests ------------------------------------------------------------------------------- */

static void test_job_end_to_end(void **state)
{
    (void)state;
    start_daemon();
    struct peer client, worker;
    peer_open(&client, peer_connect_tcp(dmn.port), MCS_ROLE_CLIENT);
    peer_open(&worker, peer_connect_unix(mcs_test_tmp_path("sock")), MCS_ROLE_WORKER);
    uint64_t id = submit(&client);
    uint32_t merged = 0;
    struct timespec nap = {0, PEER_POLL_US * 1000};
    for (double t = 0; t < PEER_DONE_S && peer_job_info(&client, id).state != MCS_JOB_DONE;) {
        if (peer_work_once(&worker)) {
            merged++;
        } else {
            nanosleep(&nap, NULL);
            t += PEER_POLL_US / 1e6;
        }
    }
    assert_int_equal(peer_job_info(&client, id).state, MCS_JOB_DONE);
    assert_int_equal(merged, 2 * (JOB_SIDE / 32) * (JOB_SIDE / 32)); /* 2 iterations × 4 tiles */
    char path[1024];
    const char *files[] = {"result.exr", "stats.exr", "convergence.csv"};
    for (int i = 0; i < 3; i++) {
        snprintf(path, sizeof path, "%s/jobs/%llu/%s", mcs_test_tmp_path("state"),
                 (unsigned long long)id, files[i]);
        assert_true(mcs_test_exists(path));
    }
    peer_close(&worker);
    peer_close(&client);
    peer_daemon_stop(&dmn);
}

static void test_malformed_input(void **state)
{
    (void)state;
    start_daemon();
    struct peer client, worker;
    peer_open(&client, peer_connect_tcp(dmn.port), MCS_ROLE_CLIENT);
    struct mcs_proto_header h;
    struct mcs_msg r;

    /* bad magic: closed without an MCSP reply */
    int bad = peer_connect_tcp(dmn.port);
    peer_send_all(bad, "GET / HTTP/1.0\r\n\r\n", 18);
    char byte;
    assert_true(recv(bad, &byte, 1, 0) <= 0);
    close(bad);
    peer_health_ok(&client);

    /* unknown type: typed ERROR, the connection stays usable */
    uint8_t frame[MCS_PROTO_HEADER_SIZE];
    struct mcs_proto_header uh = {MCS_PROTO_MAGIC, MCS_PROTO_VERSION, 999, 42, 0, 0, 0, 0};
    mcs_wire_header_store(frame, &uh);
    peer_send_all(client.fd, frame, sizeof frame);
    assert_int_equal(peer_recv(&client, &h, &r), 0);
    assert_int_equal(r.type, MCS_MSG_ERROR);
    assert_int_equal(h.status, MCS_ERR_PROTO_TYPE);
    peer_health_ok(&client);

    /* wrong state: a client may not ask for work */
    struct mcs_msg m;
    memset(&m, 0, sizeof m);
    m.type = MCS_MSG_WORK_REQUEST;
    m.u.work_request.want = 1;
    peer_send(&client, &m);
    assert_int_equal(peer_recv(&client, &h, &r), 0);
    assert_int_equal(r.type, MCS_MSG_ERROR);
    assert_int_equal(h.status, MCS_ERR_PROTO_STATE);

    /* counts that do not match the lease: typed ERROR, nothing merged */
    peer_open(&worker, peer_connect_unix(mcs_test_tmp_path("sock")), MCS_ROLE_WORKER);
    submit(&client);
    struct mcs_msg lease, res;
    assert_int_equal(peer_lease(&worker, &lease), 1);
    peer_build_result(&lease.u.work_lease, &res, 1);
    mcs_msg_free(&lease);
    peer_send(&worker, &res);
    mcs_msg_free(&res);
    peer_expect_error(&worker, MCS_ERR_MISMATCH);
    peer_health_ok(&client);
    peer_close(&worker);
    peer_close(&client);
    peer_daemon_stop(&dmn);
}

enum resume_mode {
    RESUME_NONE = 0,  /* uninterrupted */
    RESUME_KILL,      /* SIGKILL after iteration 2, restart */
    RESUME_TRUNCATED, /* ... with the newest checkpoint cut short */
    RESUME_CORRUPTED, /* ... with one byte of the newest checkpoint flipped */
    RESUME_SUBMITTED, /* SIGKILL right after the submit (its checkpoint has no samples) */
    RESUME_MODES
};

#define RESUME_SPP     16                  /* exponential schedule 4, 4, 8: three iterations */
#define RESUME_AFTER   2                   /* iterations before the kill */
#define RESUME_NEWEST  "ckpt-00000003.bin" /* written after iteration 2 (next iteration 3) */
#define RESUME_FLIP_AT 100                 /* byte flipped inside the newest checkpoint */

/* Damage the newest checkpoint of job directory dir as the mode says. */
static void damage_checkpoint(const char *dir, enum resume_mode mode)
{
    char path[1400];
    snprintf(path, sizeof path, "%s/%s", dir, RESUME_NEWEST);
    struct stat st;
    assert_int_equal(stat(path, &st), 0);
    if (mode == RESUME_TRUNCATED) {
        assert_int_equal(truncate(path, st.st_size / 2), 0);
        return;
    }
    FILE *f = fopen(path, "r+b");
    assert_non_null(f);
    assert_int_equal(fseek(f, RESUME_FLIP_AT, SEEK_SET), 0);
    int c = fgetc(f);
    assert_int_equal(fseek(f, RESUME_FLIP_AT, SEEK_SET), 0);
    fputc(c ^ 0x40, f);
    fclose(f);
}

/* Run one job to its end in state directory dir, interrupted as mode says; the path of its
 * statistics EXR goes to stats. */
static void run_resumable(const char *dir, enum resume_mode mode, char *stats, size_t size)
{
    struct peer client, worker;
    start_daemon_in(dir);
    peer_open(&client, peer_connect_tcp(dmn.port), MCS_ROLE_CLIENT);
    peer_open(&worker, peer_connect_unix(dmn.sock), MCS_ROLE_WORKER);
    uint64_t id = peer_submit(&client, "mcl", JOB_SIDE, RESUME_SPP);
    char jobdir[1200];
    snprintf(jobdir, sizeof jobdir, "%s/jobs/%llu", dir, (unsigned long long)id);
    if (mode != RESUME_NONE) {
        if (mode != RESUME_SUBMITTED)
            peer_drive(&client, &worker, id, RESUME_AFTER);
        peer_close(&worker);
        peer_close(&client);
        kill(dmn.pid, SIGKILL);
        mcs_test_wait(dmn.pid, PEER_DAEMON_START_S);
        if (mode == RESUME_TRUNCATED || mode == RESUME_CORRUPTED)
            damage_checkpoint(jobdir, mode);
        start_daemon_in(dir);
        peer_open(&client, peer_connect_tcp(dmn.port), MCS_ROLE_CLIENT);
        peer_open(&worker, peer_connect_unix(dmn.sock), MCS_ROLE_WORKER);
        /* a damaged newest checkpoint is detected by its checksum: the previous one is used */
        uint32_t resumed = peer_job_info(&client, id).iteration;
        const uint32_t want = mode == RESUME_KILL        ? RESUME_AFTER
                              : mode == RESUME_SUBMITTED ? 0
                                                         : RESUME_AFTER - 1;
        assert_int_equal(resumed, want);
    }
    peer_drive(&client, &worker, id, 0);
    snprintf(stats, size, "%s/stats.exr", jobdir);
    peer_close(&worker);
    peer_close(&client);
    peer_daemon_stop(&dmn);
}

/* SIGKILL after iteration 2 and a restart, with the newest checkpoint intact, truncated or
 * corrupted, or SIGKILL right after the submit: the job resumes (from the previous checkpoint
 * when the newest is damaged; from its sample-less submit checkpoint) and its final
 * statistics EXR equals, byte for byte, that of an uninterrupted run. */
static void test_kill_and_resume(void **state)
{
    (void)state;
    char stats[RESUME_MODES][1400];
    for (int mode = RESUME_NONE; mode < RESUME_MODES; mode++) {
        char dir[512]; /* mcs_test_tmp_path's buffers rotate: copy */
        char tag[32];
        snprintf(tag, sizeof tag, "state-%d", mode);
        snprintf(dir, sizeof dir, "%s", mcs_test_tmp_path(tag));
        run_resumable(dir, (enum resume_mode)mode, stats[mode], sizeof stats[mode]);
    }
    for (int mode = RESUME_KILL; mode < RESUME_MODES; mode++)
        peer_assert_same_file(stats[RESUME_NONE], stats[mode]);
}

static void test_non_loopback_refused(void **state)
{
    (void)state;
    const char *args[] = {"--listen", "10.1.2.3:0", "--state-dir", mcs_test_tmp_path("state2"),
                          "--device", "cpu",        NULL};
    const char *err = mcs_test_tmp_path("nl.err");
    int st = mcs_test_run_bin("mcstatd", args, NULL, NULL, err, PEER_DAEMON_START_S);
    mcs_test_assert_status(st, 2, "mcstatd --listen 10.1.2.3:0", NULL);
    char *text = mcs_test_read_file(err);
    assert_non_null(strstr(text, "loopback"));
    free(text);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_job_end_to_end),
        cmocka_unit_test(test_malformed_input),
        cmocka_unit_test(test_kill_and_resume),
        cmocka_unit_test(test_non_loopback_refused),
    };
    return mcs_test_run_in_tmpdir("daemon_loop", tests, sizeof tests / sizeof tests[0]);
}
