/*
 * test_daemon_adaptive: the adaptive loop over the wire, and worker-count independence.
 *
 * asm+mcl (budget from the denoised variance) and asn+mcl (from the noisy variance) run end
 * to end: after the uniform first iteration the leases carry per-pixel budgets that vary
 * between pixels and add up to 32·P new samples per iteration (mcs_budget's total, up to
 * rounding). For a uniform (mcl) and an adaptive (asm+mcl) variant, three simulated workers
 * that take leases together and return them in reverse order give a final statistics EXR
 * equal byte for byte to one worker's.
 * Lagged budgets (option lagged_budget): iterations 1 and 2 uniform, iteration 3 exactly the
 * budgets the synchronous schedule gives iteration 2 (both come from the statistics after
 * iteration 1), three workers byte-identical to one, a SIGKILL of the daemon mid-job and a
 * restart byte-identical to an uninterrupted run, and iteration 4's budgets differ from the
 * synchronous iteration 3's (the lag changes which budgets render).
 * Option allocation: relative by default, absolute on request (other budgets), others refused.
 */
#include "test_daemon_peer.h"

#include <math.h>

#define SIDE         64 /* film side (4 tiles of 32) */
#define MEAN_SPP     32 /* the adaptive schedule's spp per iteration (ALGORITHM.md §7.1) */
#define ADAPTIVE_SPP 96 /* three iterations of 32 mean spp */
#define UNIFORM_SPP  16 /* exponential schedule 4, 4, 8 */
#define MAX_ITER     8
#define MAX_WORKERS  3
#define HASH_MUL     1000003u
#define BUDGET_SLACK 0.01 /* relative distance of Σ budgets from 32·P */
#define LAGGED_SPP   128  /* four iterations: two uniform, then budgets of iterations 1 and 2 */
#define KILL_AFTER   2    /* lagged resume: SIGKILL once this many iterations have ended */

static const char *const sets[] = {"tile_size=32", NULL};
static struct peer_daemon dmn;

/* What the leases of one run carried, per iteration (first lease of each tile only). */
struct lease_log {
    uint64_t samples[MAX_ITER + 1];
    uint32_t min[MAX_ITER + 1], max[MAX_ITER + 1];
    uint64_t seen[MAX_ITER + 1]; /* bit t: tile t of that iteration logged */
    uint64_t hash[MAX_ITER + 1]; /* of the budgets in lease order (compares two runs) */
};

static void log_lease(struct lease_log *g, const struct mcs_msg_work_lease *l)
{
    assert_true(l->iteration <= MAX_ITER);
    uint32_t t = l->tile.y / 32 * (SIDE / 32) + l->tile.x / 32;
    if (g->seen[l->iteration] & (1ull << t))
        return;
    if (!g->seen[l->iteration])
        g->min[l->iteration] = UINT32_MAX;
    g->seen[l->iteration] |= 1ull << t;
    for (size_t i = 0; i < (size_t)l->tile.w * l->tile.h; i++) {
        uint32_t c = l->count[i];
        g->samples[l->iteration] += c;
        g->hash[l->iteration] = g->hash[l->iteration] * HASH_MUL + c;
        g->min[l->iteration] = c < g->min[l->iteration] ? c : g->min[l->iteration];
        g->max[l->iteration] = c > g->max[l->iteration] ? c : g->max[l->iteration];
    }
}

/* Return a lease; a duplicate of a tile another worker already returned is fine. */
static void return_lease(struct peer *w, const struct mcs_msg_work_lease *l)
{
    struct mcs_msg res, r;
    peer_build_result(l, &res, 0);
    peer_send(w, &res);
    mcs_msg_free(&res);
    struct mcs_proto_header h;
    assert_int_equal(peer_recv(w, &h, &r), 0);
    if (r.type != MCS_MSG_TILE_ACK)
        fail_msg("tile result: %s", r.type == MCS_MSG_ERROR ? r.u.error.text : "not an ACK");
    assert_true(r.u.tile_ack.outcome == MCS_ACK_MERGED ||
                r.u.tile_ack.outcome == MCS_ACK_DUPLICATE);
}

/* One round: every worker takes a lease, then they return in reverse order. */
static bool round_of(struct peer *w, int nw, struct lease_log *g)
{
    struct mcs_msg l[MAX_WORKERS];
    bool got[MAX_WORKERS], any = false;
    for (int i = 0; i < nw; i++) {
        got[i] = peer_lease(&w[i], &l[i]) == 1;
        if (got[i])
            log_lease(g, &l[i].u.work_lease);
        any |= got[i];
    }
    for (int i = nw; i-- > 0;)
        if (got[i]) {
            return_lease(&w[i], &l[i].u.work_lease);
            mcs_msg_free(&l[i]);
        }
    return any;
}

/* A string option key = v appended to JOB_SUBMIT m. */
static void add_string_option(struct mcs_msg *m, const char *key, const char *v)
{
    struct mcs_msg_option *o = &m->u.job_submit.options[m->u.job_submit.noptions++];
    snprintf(o->key, sizeof o->key, "%s", key);
    o->type = MCS_OPT_STRING;
    snprintf(o->str, sizeof o->str, "%s", v);
}

/* Submit a synthetic job of variant v to stop_spp, with option lagged_budget when lagged and
 * option allocation when allocation is not NULL. */
static uint64_t submit(struct peer *client, const char *v, uint64_t stop_spp, bool lagged,
                       const char *allocation)
{
    struct mcs_msg m;
    peer_submit_msg(&m, v, SIDE, stop_spp);
    if (lagged) {
        struct mcs_msg_option *o = &m.u.job_submit.options[m.u.job_submit.noptions++];
        snprintf(o->key, sizeof o->key, "lagged_budget");
        o->type = MCS_OPT_BOOL;
        o->b = true;
    }
    if (allocation)
        add_string_option(&m, "allocation", allocation);
    return peer_submit_send(client, &m);
}

/* Rounds of nw workers on job id until it is done or (iterations > 0) has ended that many. */
static void drive(struct peer *client, struct peer *w, int nw, uint64_t id, uint32_t iterations,
                  struct lease_log *g)
{
    struct timespec nap = {0, PEER_POLL_US * 1000};
    double t = 0;
    for (;;) {
        struct mcs_msg_job_info info = peer_job_info(client, id);
        assert_int_not_equal(info.state, MCS_JOB_FAILED);
        if (iterations ? info.iteration >= iterations : info.state == MCS_JOB_DONE)
            break;
        if (!round_of(w, nw, g)) {
            nanosleep(&nap, NULL);
            t += PEER_POLL_US / 1e6;
            assert_true(t < PEER_DONE_S);
        }
    }
}

static void open_peers(struct peer *client, struct peer *w, int nw)
{
    peer_open(client, peer_connect_tcp(dmn.port), MCS_ROLE_CLIENT);
    for (int i = 0; i < nw; i++)
        peer_open(&w[i], peer_connect_unix(dmn.sock), MCS_ROLE_WORKER);
}

static void close_peers(struct peer *client, struct peer *w, int nw)
{
    for (int i = 0; i < nw; i++)
        peer_close(&w[i]);
    peer_close(client);
}

/* How a run goes: worker count, lagged budgets, a SIGKILL of the daemon and a restart, the
 * allocation option. */
struct run_mode {
    int workers;
    bool lagged;
    uint32_t kill_after;    /* 0: never; else once this many iterations have ended */
    const char *allocation; /* option allocation; NULL: the daemon's default */
};

/* Run variant v to stop_spp as mode says in state dir; stats EXR path into out. */
static void run_as(const char *v, uint64_t stop_spp, struct run_mode mode, const char *dir,
                   struct lease_log *g, char *out, size_t size)
{
    peer_daemon_start(&dmn, dir, sets);
    struct peer client, w[MAX_WORKERS];
    open_peers(&client, w, mode.workers);
    uint64_t id = submit(&client, v, stop_spp, mode.lagged, mode.allocation);
    memset(g, 0, sizeof *g);
    if (mode.kill_after) {
        drive(&client, w, mode.workers, id, mode.kill_after, g);
        close_peers(&client, w, mode.workers);
        kill(dmn.pid, SIGKILL);
        mcs_test_wait(dmn.pid, PEER_DAEMON_START_S);
        peer_daemon_start(&dmn, dir, sets);
        open_peers(&client, w, mode.workers);
    }
    drive(&client, w, mode.workers, id, 0, g);
    snprintf(out, size, "%s/jobs/%llu/stats.exr", dir, (unsigned long long)id);
    close_peers(&client, w, mode.workers);
    peer_daemon_stop(&dmn);
}

static void run(const char *v, uint64_t stop_spp, int nw, const char *dir, struct lease_log *g,
                char *out, size_t size)
{
    run_as(v, stop_spp, (struct run_mode){nw, false, 0, NULL}, dir, g, out, size);
}

static void one_vs_three(const char *v, uint64_t stop_spp)
{
    char stats[2][1400], dir[512], tag[64];
    struct lease_log g;
    for (int k = 0; k < 2; k++) {
        snprintf(tag, sizeof tag, "%s-%d", v, k);
        snprintf(dir, sizeof dir, "%s", mcs_test_tmp_path(tag));
        run(v, stop_spp, k ? MAX_WORKERS : 1, dir, &g, stats[k], sizeof stats[k]);
    }
    peer_assert_same_file(stats[0], stats[1]);
}

static void test_three_workers_uniform(void **state)
{
    (void)state;
    one_vs_three("mcl", UNIFORM_SPP);
}

static void test_three_workers_adaptive(void **state)
{
    (void)state;
    one_vs_three("asm+mcl", ADAPTIVE_SPP);
}

/* Leases carry the budgets: uniform 32 spp first, then varying budgets summing to 32·P. */
static void check_adaptive(const char *v)
{
    char stats[1400], dir[512];
    struct lease_log g;
    snprintf(dir, sizeof dir, "%s", mcs_test_tmp_path(v));
    run(v, ADAPTIVE_SPP, 1, dir, &g, stats, sizeof stats);
    const double want = (double)MEAN_SPP * SIDE * SIDE;
    assert_int_equal(g.min[1], MEAN_SPP);
    assert_int_equal(g.max[1], MEAN_SPP);
    assert_int_equal(g.samples[1], (uint64_t)want);
    for (uint32_t it = 2; it <= ADAPTIVE_SPP / MEAN_SPP; it++) {
        print_message("%s iteration %u: %llu new samples (32·P = %.0f), budgets %u..%u, "
                      "hash %016llx\n",
                      v, it, (unsigned long long)g.samples[it], want, g.min[it], g.max[it],
                      (unsigned long long)g.hash[it]);
        assert_true(g.max[it] > g.min[it]); /* per-pixel budgets, not a uniform count */
        assert_true(fabs((double)g.samples[it] - want) <= BUDGET_SLACK * want);
    }
    assert_int_equal(g.seen[ADAPTIVE_SPP / MEAN_SPP + 1], 0); /* it stopped at 96 spp */
}

static void test_adaptive_asm(void **state)
{
    (void)state;
    check_adaptive("asm+mcl");
}

static void test_adaptive_asn(void **state)
{
    (void)state;
    check_adaptive("asn+mcl");
}

/* Lagged asm+mcl to 128 spp: one worker, three, one with a SIGKILL of the daemon after
 * iteration 2 (its checkpoint holds iteration 3's and iteration 4's budgets), and the
 * synchronous schedule for comparison. */
static void test_lagged_budget(void **state)
{
    (void)state;
    static const struct run_mode modes[] = {{1, true, 0, NULL},
                                            {MAX_WORKERS, true, 0, NULL},
                                            {1, true, KILL_AFTER, NULL},
                                            {1, false, 0, NULL}};
    enum { LAG_ONE, LAG_THREE, LAG_KILLED, SYNC, NMODES };
    char stats[NMODES][1400], dir[512], tag[64];
    struct lease_log g[NMODES];
    for (int k = 0; k < NMODES; k++) {
        snprintf(tag, sizeof tag, "lagged-%d", k);
        snprintf(dir, sizeof dir, "%s", mcs_test_tmp_path(tag));
        run_as("asm+mcl", LAGGED_SPP, modes[k], dir, &g[k], stats[k], sizeof stats[k]);
    }
    const struct lease_log *lag = &g[LAG_ONE], *sync = &g[SYNC];
    for (uint32_t it = 1; it <= 2; it++) { /* no adaptive end before iteration 2's leases */
        assert_int_equal(lag->min[it], MEAN_SPP);
        assert_int_equal(lag->max[it], MEAN_SPP);
    }
    assert_true(lag->max[3] > lag->min[3]);
    assert_true(lag->hash[3] == sync->hash[2]); /* both from the statistics after iteration 1 */
    assert_true(lag->hash[4] != sync->hash[3]); /* iteration 2 differs between the two */
    assert_int_equal(lag->seen[LAGGED_SPP / MEAN_SPP + 1], 0);
    peer_assert_same_file(stats[LAG_ONE], stats[LAG_THREE]);
    peer_assert_same_file(stats[LAG_ONE], stats[LAG_KILLED]);
}

/*
 * Option allocation: the default is the relative rule (its budgets equal those of an explicit
 * "relative"), "absolute" gives other budgets with the same total; any other value is refused.
 */
static void test_allocation(void **state)
{
    (void)state;
    static const char *const rule[] = {NULL, "relative", "absolute"};
    enum { DEFAULT, RELATIVE, ABSOLUTE, NRULES };
    char stats[1400], dir[512], tag[64];
    struct lease_log g[NRULES];
    for (int k = 0; k < NRULES; k++) {
        snprintf(tag, sizeof tag, "allocation-%d", k);
        snprintf(dir, sizeof dir, "%s", mcs_test_tmp_path(tag));
        run_as("asm+mcl", ADAPTIVE_SPP, (struct run_mode){1, false, 0, rule[k]}, dir, &g[k], stats,
               sizeof stats);
    }
    const double want = (double)MEAN_SPP * SIDE * SIDE;
    for (uint32_t it = 2; it <= ADAPTIVE_SPP / MEAN_SPP; it++) {
        assert_true(g[DEFAULT].hash[it] == g[RELATIVE].hash[it]);
        assert_true(g[ABSOLUTE].hash[it] != g[RELATIVE].hash[it]);
        assert_true(fabs((double)g[ABSOLUTE].samples[it] - want) <= BUDGET_SLACK * want);
    }
    snprintf(dir, sizeof dir, "%s", mcs_test_tmp_path("allocation-bad"));
    peer_daemon_start(&dmn, dir, sets);
    struct peer client;
    peer_open(&client, peer_connect_tcp(dmn.port), MCS_ROLE_CLIENT);
    static struct mcs_msg m; /* too large for a small stack frame */
    peer_submit_msg(&m, "asm+mcl", SIDE, ADAPTIVE_SPP);
    add_string_option(&m, "allocation", "uniform");
    peer_send(&client, &m);
    peer_expect_error(&client, MCS_ERR_INVALID_ARGUMENT);
    peer_close(&client);
    peer_daemon_stop(&dmn);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_adaptive_asm),          cmocka_unit_test(test_adaptive_asn),
        cmocka_unit_test(test_three_workers_uniform), cmocka_unit_test(test_three_workers_adaptive),
        cmocka_unit_test(test_lagged_budget),         cmocka_unit_test(test_allocation),
    };
    return mcs_test_run_in_tmpdir("daemon_adaptive", tests, sizeof tests / sizeof tests[0]);
}
