/*
 * test_budget_relative: the relative allocation of lib/mcs_budget.h (σ weighted by
 * 1/(μ² + ε), the Neyman split for relMSE) beside the absolute one: its σ formula, that dark
 * pixels get more samples in the ratio the formula says, that it reduces to the absolute σ
 * when μ = 0 and ε = 1 (the same n*, bit for bit), scale invariance, non-finite means, errors.
 */
#include "mcs_test.h"

#include <math.h>
#include <stdlib.h>

#include "mcs_budget.h"

#define NCH      MCS_BUDGET_CHANNELS
#define NPIX     64
#define N_FIRST  32 /* samples so far, everywhere: a first uniform iteration */
#define EPS      MCS_BUDGET_RELATIVE_EPS
#define TOL_REL  1e-12
#define BRIGHT   2.0f /* mean radiance of the bright half */
#define DARK     1.0f /* mean radiance of the dark half (shares stay above min_new) */
#define VAR      0.5f /* the same absolute variance everywhere */
#define SCALE    4.0  /* a power of two: dividing by it is exact */
#define SEED_MUL 2654435761u

struct planes {
    float var[NCH * NPIX], den[NCH * NPIX], mean[NCH * NPIX];
    uint64_t n[NPIX];
    uint32_t nstar[NPIX];
};

/* A deterministic spread of variances and means; left half bright, right half dark. */
static void planes_fill(struct planes *p)
{
    for (size_t j = 0; j < NPIX; j++) {
        p->n[j] = N_FIRST;
        for (size_t c = 0; c < NCH; c++) {
            const uint32_t h = (uint32_t)(j * NCH + c + 1) * SEED_MUL;
            const float u = (float)(h >> 8) / (float)(1u << 24); /* in [0, 1) */
            p->var[c * NPIX + j] = 0.1f + u;
            p->den[c * NPIX + j] = 0.2f + 0.5f * u;
            p->mean[c * NPIX + j] = (j < NPIX / 2 ? BRIGHT : DARK) * (0.5f + u);
        }
    }
}

static void test_sigma_formula(void **state)
{
    (void)state;
    static struct planes p;
    planes_fill(&p);
    double sigma[NPIX];
    size_t bad = 1;
    assert_int_equal(mcs_budget_sigma_relative(p.var, p.den, p.mean, EPS, NPIX, NPIX, sigma, &bad),
                     MCS_OK);
    assert_int_equal(bad, 0);
    for (size_t j = 0; j < NPIX; j++) {
        double sum = 0.0;
        for (size_t c = 0; c < NCH; c++) {
            const double v = fmax(p.var[c * NPIX + j], p.den[c * NPIX + j]);
            const double m = p.mean[c * NPIX + j];
            sum += v / (m * m + EPS);
        }
        const double want = sqrt(sum / NCH);
        assert_true(fabs(sigma[j] - want) <= TOL_REL * want);
    }
}

/* Equal absolute variance: the absolute split is uniform, the relative one gives the dark
 * pixels sqrt((B² + ε)/(D² + ε)) times the bright pixels' total share. */
static void test_dark_pixels_get_more(void **state)
{
    (void)state;
    static struct planes p;
    planes_fill(&p);
    for (size_t j = 0; j < NPIX; j++)
        for (size_t c = 0; c < NCH; c++) {
            p.var[c * NPIX + j] = VAR;
            p.mean[c * NPIX + j] = j < NPIX / 2 ? BRIGHT : DARK;
        }
    uint32_t abs_n[NPIX];
    assert_int_equal(mcs_budget_compute(NULL, p.n, p.var, NULL, NPIX, NPIX, abs_n, NULL), MCS_OK);
    for (size_t j = 1; j < NPIX; j++)
        assert_int_equal(abs_n[j], abs_n[0]);
    assert_int_equal(
        mcs_budget_compute_relative(NULL, p.n, p.var, NULL, p.mean, EPS, NPIX, NPIX, p.nstar, NULL),
        MCS_OK);
    const double bright = (double)(p.nstar[0] + N_FIRST),
                 dark = (double)(p.nstar[NPIX - 1] + N_FIRST);
    const double want = sqrt(((double)BRIGHT * BRIGHT + EPS) / ((double)DARK * DARK + EPS));
    assert_true(dark > bright);
    assert_true(fabs(dark / bright - want) <= 2.0 / bright * want); /* ± rounding */
}

/* μ = 0 and ε = 1: v/(0 + 1) is v exactly, so the relative path gives the absolute n*. */
static void test_reduces_to_absolute(void **state)
{
    (void)state;
    static struct planes p;
    planes_fill(&p);
    float zero[NCH * NPIX] = {0};
    uint32_t abs_n[NPIX];
    struct mcs_budget_report ra, rr;
    assert_int_equal(mcs_budget_compute(NULL, p.n, p.var, p.den, NPIX, NPIX, abs_n, &ra), MCS_OK);
    assert_int_equal(
        mcs_budget_compute_relative(NULL, p.n, p.var, p.den, zero, 1.0, NPIX, NPIX, p.nstar, &rr),
        MCS_OK);
    for (size_t j = 0; j < NPIX; j++)
        assert_int_equal(p.nstar[j], abs_n[j]);
    assert_int_equal(rr.total, ra.total);
}

/* A frame divided by s = 2^k (variances by s², means by s, ε by s²): σ/s, the same n*. */
static void test_scale_invariant(void **state)
{
    (void)state;
    static struct planes p, q;
    planes_fill(&p);
    planes_fill(&q);
    for (size_t i = 0; i < NCH * NPIX; i++) {
        q.var[i] = (float)(p.var[i] / (SCALE * SCALE));
        q.den[i] = (float)(p.den[i] / (SCALE * SCALE));
        q.mean[i] = (float)(p.mean[i] / SCALE);
    }
    assert_int_equal(mcs_budget_compute_relative(NULL, p.n, p.var, p.den, p.mean, EPS, NPIX, NPIX,
                                                 p.nstar, NULL),
                     MCS_OK);
    assert_int_equal(mcs_budget_compute_relative(NULL, q.n, q.var, q.den, q.mean,
                                                 EPS / (SCALE * SCALE), NPIX, NPIX, q.nstar, NULL),
                     MCS_OK);
    for (size_t j = 0; j < NPIX; j++)
        assert_int_equal(q.nstar[j], p.nstar[j]);
}

static void test_nonfinite_mean(void **state)
{
    (void)state;
    static struct planes p;
    planes_fill(&p);
    p.mean[NPIX + 3] = NAN;
    p.mean[5] = INFINITY;
    struct mcs_budget_report r;
    assert_int_equal(
        mcs_budget_compute_relative(NULL, p.n, p.var, p.den, p.mean, EPS, NPIX, NPIX, p.nstar, &r),
        MCS_OK);
    assert_int_equal(r.sanitized, 2);
    for (size_t j = 0; j < NPIX; j++)
        assert_true(p.nstar[j] >= MCS_BUDGET_DEFAULT_MIN_NEW && p.nstar[j] < MCS_BUDGET_MAX_NEW);
}

static void test_errors(void **state)
{
    (void)state;
    static struct planes p;
    planes_fill(&p);
    double sigma[NPIX];
    const double bad_eps[] = {0.0, -1.0, NAN, INFINITY};
    assert_int_equal(mcs_budget_sigma_relative(p.var, p.den, NULL, EPS, NPIX, NPIX, sigma, NULL),
                     MCS_ERR_MISSING_CONTEXT);
    assert_int_equal(
        mcs_budget_compute_relative(NULL, p.n, p.var, p.den, NULL, EPS, NPIX, NPIX, p.nstar, NULL),
        MCS_ERR_MISSING_CONTEXT);
    for (size_t i = 0; i < sizeof bad_eps / sizeof bad_eps[0]; i++) {
        assert_int_equal(
            mcs_budget_sigma_relative(p.var, p.den, p.mean, bad_eps[i], NPIX, NPIX, sigma, NULL),
            MCS_ERR_INVALID_ARGUMENT);
        assert_int_equal(mcs_budget_compute_relative(NULL, p.n, p.var, p.den, p.mean, bad_eps[i],
                                                     NPIX, NPIX, p.nstar, NULL),
                         MCS_ERR_INVALID_ARGUMENT);
    }
    assert_int_equal(
        mcs_budget_sigma_relative(p.var, p.den, p.mean, EPS, NPIX, NPIX - 1, sigma, NULL),
        MCS_ERR_INVALID_ARGUMENT);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_sigma_formula),       cmocka_unit_test(test_dark_pixels_get_more),
        cmocka_unit_test(test_reduces_to_absolute), cmocka_unit_test(test_scale_invariant),
        cmocka_unit_test(test_nonfinite_mean),      cmocka_unit_test(test_errors),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
