/*
 * test_daemon_lagged_stop: a lagged-budget job (option lagged_budget) stopped by wall time and
 * by a noise threshold instead of a sample count, through mcstatd and a synthetic worker.
 *
 * In lagged mode iteration k + 1 is already rendering when the end of k finds a stop condition,
 * so exactly one more iteration runs and its end is the job's last (iteration.c). Checked for
 * both stops: the job gets DONE, writes result.exr, stats.exr and convergence.csv, and the
 * convergence rows show the stop held first at the iteration before the last one. The noise
 * stop is deterministic: T is set between the estimates of iterations THRESHOLD_AT − 1 and
 * THRESHOLD_AT of a sample-count run of the same job, so the job must end after iteration
 * THRESHOLD_AT + 1; a SIGKILL of the daemon mid-job and a restart give the same statistics
 * file byte for byte. The time stop survives a SIGKILL and restart too (the job still stops
 * and writes its outputs). A finished job's checkpoint resumes as finished: after a restart it
 * is DONE and leases nothing.
 */
#include <math.h>
#include <signal.h>
#include <sys/stat.h>

#include "test_daemon_peer.h"

#define SIDE         64 /* film side (4 tiles of 32) */
#define MEAN_SPP     32
#define PROBE_ITERS  6    /* the sample-count run whose estimates place T */
#define THRESHOLD_AT 3    /* the first iteration whose estimate is below T */
#define WALL_S       1.0  /* the time stop, seconds */
#define KILL_AFTER   3    /* SIGKILL once this iteration renders, then restart */
#define MAX_ROWS     256
#define PATH_BYTES   1400
#define DIR_BYTES    512
#define LINE_BYTES   1024

static const char *const sets[] = {"tile_size=32", NULL};
static struct peer_daemon dmn;

/* The convergence.csv columns this test reads. */
struct rows {
    int n;
    double wall[MAX_ROWS], spp[MAX_ROWS], est[MAX_ROWS];
};

static void job_file(const char *dir, uint64_t id, const char *name, char *out, size_t size)
{
    snprintf(out, size, "%s/jobs/%llu/%s", dir, (unsigned long long)id, name);
}

static void assert_file(const char *path)
{
    struct stat st;
    if (stat(path, &st) != 0 || st.st_size == 0)
        fail_msg("%s is missing or empty", path);
}

/* Rows of a finished job's convergence.csv (iteration, wall_s, …, mean_spp, relmse_estimate). */
static void read_rows(const char *dir, uint64_t id, struct rows *r)
{
    char path[PATH_BYTES], line[LINE_BYTES];
    job_file(dir, id, "convergence.csv", path, sizeof path);
    FILE *f = fopen(path, "r");
    assert_non_null(f);
    assert_non_null(fgets(line, sizeof line, f)); /* the header */
    r->n = 0;
    while (r->n < MAX_ROWS && fgets(line, sizeof line, f)) {
        unsigned it;
        const int got = sscanf(line, "%u,%lf,%*f,%*f,%*f,%*f,%*f,%*f,%lf,%lf", &it,
                               &r->wall[r->n], &r->spp[r->n], &r->est[r->n]);
        assert_int_equal(got, 4);
        assert_int_equal(it, (unsigned)r->n + 1);
        r->n++;
    }
    fclose(f);
    printf("  %d iterations:", r->n);
    for (int i = 0; i < r->n; i++)
        printf(" [%.0f spp, %.2f s, est %.4g]", r->spp[i], r->wall[i], r->est[i]);
    printf("\n");
}

/* Submit the lagged synthetic asm+mcl job with stop kind and value (spp for MCS_STOP_SPP). */
static uint64_t submit(struct peer *client, uint8_t kind, double value)
{
    static struct mcs_msg m; /* too large for a small stack frame */
    peer_submit_msg(&m, "asm+mcl", SIDE, kind == MCS_STOP_SPP ? (uint64_t)value : 0);
    m.u.job_submit.stop.kind = kind;
    if (kind != MCS_STOP_SPP)
        m.u.job_submit.stop.value = value;
    struct mcs_msg_option *o = &m.u.job_submit.options[m.u.job_submit.noptions++];
    snprintf(o->key, sizeof o->key, "lagged_budget");
    o->type = MCS_OPT_BOOL;
    o->b = true;
    return peer_submit_send(client, &m);
}

static void open_pair(struct peer *client, struct peer *w)
{
    peer_open(client, peer_connect_tcp(dmn.port), MCS_ROLE_CLIENT);
    peer_open(w, peer_connect_unix(dmn.sock), MCS_ROLE_WORKER);
}

static void close_pair(struct peer *client, struct peer *w)
{
    peer_close(w);
    peer_close(client);
}

/* Run the job to its end in state dir `dir` (a fresh daemon), with a SIGKILL of the daemon
 * once iteration kill_after renders (0: never) and a restart; returns its id. */
static uint64_t run_job(const char *dir, uint8_t kind, double value, uint32_t kill_after)
{
    peer_daemon_start(&dmn, dir, sets);
    struct peer client, w;
    open_pair(&client, &w);
    const uint64_t id = submit(&client, kind, value);
    if (kill_after) {
        peer_drive(&client, &w, id, kill_after);
        close_pair(&client, &w);
        kill(dmn.pid, SIGKILL);
        mcs_test_wait(dmn.pid, PEER_DAEMON_START_S);
        peer_daemon_start(&dmn, dir, sets);
        open_pair(&client, &w);
    }
    peer_drive(&client, &w, id, 0);
    close_pair(&client, &w);
    peer_daemon_stop(&dmn);
    return id;
}

/* The job's outputs exist. */
static void assert_outputs(const char *dir, uint64_t id)
{
    static const char *const names[] = {"result.exr", "stats.exr", "convergence.csv"};
    char path[PATH_BYTES];
    for (size_t i = 0; i < sizeof names / sizeof names[0]; i++) {
        job_file(dir, id, names[i], path, sizeof path);
        assert_file(path);
    }
}

/* A restarted daemon resumes the finished job from its checkpoint as DONE and leases nothing. */
static void assert_resumes_done(const char *dir, uint64_t id, int iterations)
{
    peer_daemon_start(&dmn, dir, sets);
    struct peer client, w;
    open_pair(&client, &w);
    const struct mcs_msg_job_info info = peer_job_info(&client, id);
    assert_int_equal(info.state, MCS_JOB_DONE);
    assert_false(peer_work_once(&w));
    close_pair(&client, &w);
    peer_daemon_stop(&dmn);
    struct rows r;
    read_rows(dir, id, &r);
    assert_int_equal(r.n, iterations);
}

/* Noise threshold: stops one iteration after the estimate first fell below T; the killed and
 * restarted run gives the same statistics. */
static void test_threshold_stop(void **state)
{
    (void)state;
    char dir[DIR_BYTES];
    snprintf(dir, sizeof dir, "%s", mcs_test_tmp_path("probe"));
    const uint64_t probe = run_job(dir, MCS_STOP_SPP, (double)MEAN_SPP * PROBE_ITERS, 0);
    struct rows p;
    read_rows(dir, probe, &p);
    assert_int_equal(p.n, PROBE_ITERS);
    const double above = p.est[THRESHOLD_AT - 2], below = p.est[THRESHOLD_AT - 1];
    assert_true(below < above); /* the estimate falls as samples come in */
    const double t = sqrt(above * below);
    printf("  threshold %.4g between %.4g and %.4g\n", t, above, below);

    char stats[2][PATH_BYTES];
    for (int k = 0; k < 2; k++) {
        snprintf(dir, sizeof dir, "%s", mcs_test_tmp_path(k ? "threshold-killed" : "threshold"));
        const uint64_t id = run_job(dir, MCS_STOP_THRESHOLD, t, k ? KILL_AFTER : 0);
        assert_outputs(dir, id);
        struct rows r;
        read_rows(dir, id, &r);
        assert_int_equal(r.n, THRESHOLD_AT + 1);
        assert_true(r.est[THRESHOLD_AT - 1] < t && r.est[THRESHOLD_AT - 2] >= t);
        for (int i = 0; i < r.n; i++) /* the same job as the probe's up to its stop */
            assert_true(r.est[i] == p.est[i]);
        job_file(dir, id, "stats.exr", stats[k], sizeof stats[k]);
        if (k)
            assert_resumes_done(dir, id, r.n);
    }
    peer_assert_same_file(stats[0], stats[1]);
}

/* Wall time: the stop held first at the iteration before the last; also after a SIGKILL and
 * a restart. */
static void test_time_stop(void **state)
{
    (void)state;
    for (int k = 0; k < 2; k++) {
        char dir[DIR_BYTES];
        snprintf(dir, sizeof dir, "%s", mcs_test_tmp_path(k ? "time-killed" : "time"));
        const uint64_t id = run_job(dir, MCS_STOP_WALL, WALL_S, k ? KILL_AFTER : 0);
        assert_outputs(dir, id);
        struct rows r;
        read_rows(dir, id, &r);
        assert_true(r.n >= 2);
        assert_true(r.wall[r.n - 2] >= WALL_S);
        if (r.n >= 3)
            assert_true(r.wall[r.n - 3] < WALL_S);
        if (k)
            assert_resumes_done(dir, id, r.n);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_threshold_stop),
        cmocka_unit_test(test_time_stop),
    };
    return mcs_test_run_in_tmpdir("daemon_lagged_stop", tests, sizeof tests / sizeof tests[0]);
}
