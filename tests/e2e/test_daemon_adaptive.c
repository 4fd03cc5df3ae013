/*
 * test_daemon_adaptive: the adaptive loop over the wire, and worker-count independence.
 *
 * asm+mcl (budget from the denoised variance) and asn+mcl (from the noisy variance) run end
 * to end: after the uniform first iteration the leases carry per-pixel budgets that vary
 * between pixels and add up to 32·P new samples per iteration (mcs_budget's total, up to
 * rounding). For a uniform (mcl) and an adaptive (asm+mcl) variant, three simulated workers
 * that take leases together and return them in reverse order give a final statistics EXR
 * equal byte for byte to one worker's.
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

/* Run variant v to stop_spp with nw workers in state dir; stats EXR path into out. */
static void run(const char *v, uint64_t stop_spp, int nw, const char *dir, struct lease_log *g,
                char *out, size_t size)
{
    peer_daemon_start(&dmn, dir, sets);
    struct peer client, w[MAX_WORKERS];
    peer_open(&client, peer_connect_tcp(dmn.port), MCS_ROLE_CLIENT);
    for (int i = 0; i < nw; i++)
        peer_open(&w[i], peer_connect_unix(dmn.sock), MCS_ROLE_WORKER);
    uint64_t id = peer_submit(&client, v, SIDE, stop_spp);
    memset(g, 0, sizeof *g);
    struct timespec nap = {0, PEER_POLL_US * 1000};
    double t = 0;
    for (;;) {
        struct mcs_msg_job_info info = peer_job_info(&client, id);
        assert_int_not_equal(info.state, MCS_JOB_FAILED);
        if (info.state == MCS_JOB_DONE)
            break;
        if (!round_of(w, nw, g)) {
            nanosleep(&nap, NULL);
            t += PEER_POLL_US / 1e6;
            assert_true(t < PEER_DONE_S);
        }
    }
    snprintf(out, size, "%s/jobs/%llu/stats.exr", dir, (unsigned long long)id);
    for (int i = 0; i < nw; i++)
        peer_close(&w[i]);
    peer_close(&client);
    peer_daemon_stop(&dmn);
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

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_adaptive_asm),
        cmocka_unit_test(test_adaptive_asn),
        cmocka_unit_test(test_three_workers_uniform),
        cmocka_unit_test(test_three_workers_adaptive),
    };
    return mcs_test_run_in_tmpdir("daemon_adaptive", tests, sizeof tests / sizeof tests[0]);
}
