/*
 * test_budget: the adaptive sample-budget allocation of ALGORITHM.md §7.2 on synthetic frames:
 * the total, the minimum, proportionality to σ, the σ reduction of §12.1, huge budgets,
 * non-finite inputs, σ at the ends of double's range, determinism and errors.
 */
#include "mcs_test.h"

#include <float.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "mcs_budget.h"

#define NCH     MCS_BUDGET_CHANNELS
#define DELTA   MCS_BUDGET_DEFAULT_SPP
#define MIN_NEW MCS_BUDGET_DEFAULT_MIN_NEW

struct frame {
    size_t npix;
    uint64_t *n;
    double *sigma;
    uint32_t *nstar;
};

static void frame_init(struct frame *f, size_t npix, uint64_t n0)
{
    f->npix = npix;
    f->n = malloc(npix * sizeof *f->n);
    f->sigma = calloc(npix, sizeof *f->sigma);
    f->nstar = calloc(npix, sizeof *f->nstar);
    assert_true(f->n && f->sigma && f->nstar);
    for (size_t j = 0; j < npix; j++)
        f->n[j] = n0;
}

static void frame_fini(struct frame *f)
{
    free(f->n);
    free(f->sigma);
    free(f->nstar);
}

static void allocate(struct frame *f, const struct mcs_budget_params *p,
                     struct mcs_budget_report *r)
{
    assert_int_equal(mcs_budget_allocate(p, f->n, f->sigma, f->npix, f->nstar, r), MCS_OK);
    uint64_t total = 0;
    for (size_t j = 0; j < f->npix; j++) {
        total += f->nstar[j];
        assert_true(f->nstar[j] >= (p ? p->min_new : MIN_NEW));
    }
    assert_int_equal(total, r->total);
}

/* A log-normal spread of σ over 2.5 decades and the first-iteration n = 32 everywhere: the
 * total lands within 0.1 % of Δ·P (the realised excess comes only from the min_new clamp and
 * rounding), and the excess shrinks with the number of correction steps. */
static void test_total(void **state)
{
    (void)state;
    struct frame f;
    frame_init(&f, 64 * 64, DELTA);
    struct mcs_test_rng rng = {1};
    for (size_t j = 0; j < f.npix; j++)
        f.sigma[j] = exp(2.5 * log(10.0) * (mcs_test_rng_uniform(&rng) - 0.5));
    double prev = INFINITY;
    for (uint32_t steps = 1; steps <= MCS_BUDGET_DEFAULT_STEPS; steps++) {
        const struct mcs_budget_params p = {DELTA, steps, MIN_NEW};
        struct mcs_budget_report r;
        allocate(&f, &p, &r);
        const double excess = fabs((double)r.total / (double)r.target - 1.0);
        print_message("S = %u: total %llu, target %llu, |excess| %.3g, %zu at minimum\n", steps,
                      (unsigned long long)r.total, (unsigned long long)r.target, excess,
                      r.at_minimum);
        assert_true(excess <= prev * 1.0001 || excess < 1e-4);
        prev = excess;
        if (steps == MCS_BUDGET_DEFAULT_STEPS) {
            assert_true(excess < 1e-3);
            assert_true(r.at_minimum > 0); /* the clamp is active in this frame */
        }
    }
    frame_fini(&f);
}

/* Pixels of σ = 0 (constant background) get exactly the minimum; the others share the rest. */
static void test_zero_sigma_minimum(void **state)
{
    (void)state;
    struct frame f;
    frame_init(&f, 1000, DELTA);
    for (size_t j = 0; j < f.npix; j++)
        f.sigma[j] = j % 3 == 0 ? 0.0 : 4.0 + (double)(j % 7);
    struct mcs_budget_report r;
    allocate(&f, NULL, &r);
    for (size_t j = 0; j < f.npix; j++)
        if (j % 3 == 0)
            assert_int_equal(f.nstar[j], MIN_NEW);
        else
            assert_true(f.nstar[j] > MIN_NEW);
    assert_int_equal(r.uniform, 0);
    assert_true(fabs((double)r.total / (double)r.target - 1.0) < 1e-3);
    frame_fini(&f);
}

/* Without clamping, n_j + n*_j is proportional to σ_j: (n + n*)/σ is one constant up to the
 * rounding of n* (half a sample). σ ∈ {2, 3, 4} with n = 32 gives 10.7, 32 and 53.3 new. */
static void test_proportional(void **state)
{
    (void)state;
    struct frame f;
    frame_init(&f, 3 * 1000, DELTA);
    for (size_t j = 0; j < f.npix; j++)
        f.sigma[j] = 2.0 + (double)(j % 3);
    struct mcs_budget_report r;
    allocate(&f, NULL, &r);
    assert_int_equal(r.at_minimum, 0);
    const double per_sigma = (double)(r.target + DELTA * f.npix) / ((2.0 + 3.0 + 4.0) * 1000.0);
    for (size_t j = 0; j < f.npix; j++) {
        const double total = (double)(f.n[j] + f.nstar[j]);
        mcs_assert_close(total / f.sigma[j], per_sigma, 0.5 + 1e-9, 1.0 / f.sigma[j],
                         "(n + n*)/sigma");
    }
    assert_int_equal(f.nstar[0], 11); /* 42.67 − 32 = 10.67 → 11 */
    assert_int_equal(f.nstar[1], 32);
    assert_int_equal(f.nstar[2], 53); /* 85.33 − 32 = 53.33 → 53 */
    frame_fini(&f);
}

/* Rounding is half away from zero: 2 pixels with σ 1 and 3 and n = 0, Δ = 3 (N = 6):
 * f = 1.5 and 4.5 → 2 and 5 at the first step. With min_new = 0 and S = 1 we see it directly. */
static void test_round_half_away(void **state)
{
    (void)state;
    struct frame f;
    frame_init(&f, 2, 0);
    f.sigma[0] = 1.0;
    f.sigma[1] = 3.0;
    const struct mcs_budget_params p = {3, 1, 0};
    struct mcs_budget_report r;
    allocate(&f, &p, &r);
    assert_int_equal(f.nstar[0], 2);
    assert_int_equal(f.nstar[1], 5);
    assert_int_equal(r.total, 7);
    frame_fini(&f);
}

/* A pixel already sampled far beyond its share gets the minimum, not a negative number. */
static void test_oversampled(void **state)
{
    (void)state;
    struct frame f;
    frame_init(&f, 100, DELTA);
    for (size_t j = 0; j < f.npix; j++)
        f.sigma[j] = 1.0;
    f.n[7] = 1000000;
    struct mcs_budget_report r;
    allocate(&f, NULL, &r);
    assert_int_equal(f.nstar[7], MIN_NEW);
    assert_int_equal(r.at_minimum, 1);
    frame_fini(&f);
}

/* Δ·P far beyond 32 bits: P = 4096, Δ = 2^31 (Δ·P = 2^43); one pixel with σ 1e30 saturates
 * at MCS_BUDGET_MAX_NEW; counts of 2^52 overflow the exact range and are refused. */
static void test_huge_budget(void **state)
{
    (void)state;
    struct frame f;
    frame_init(&f, 4096, 0);
    struct mcs_test_rng rng = {5};
    for (size_t j = 0; j < f.npix; j++)
        f.sigma[j] = 1.0 + mcs_test_rng_uniform(&rng);
    const struct mcs_budget_params p = {UINT32_C(1) << 31, MCS_BUDGET_DEFAULT_STEPS, MIN_NEW};
    struct mcs_budget_report r;
    allocate(&f, &p, &r);
    assert_int_equal(r.target, (uint64_t)4096 << 31);
    assert_true(fabs((double)r.total / (double)r.target - 1.0) < 1e-6);
    assert_int_equal(r.saturated, 0);

    f.sigma[0] = 1e30;
    allocate(&f, &p, &r);
    assert_int_equal(f.nstar[0], MCS_BUDGET_MAX_NEW);
    assert_int_equal(r.saturated, 1);
    assert_int_equal(r.at_minimum, f.npix - 1);

    f.n[1] = MCS_BUDGET_MAX_TOTAL / 2;
    f.n[2] = MCS_BUDGET_MAX_TOTAL / 2;
    f.nstar[0] = 17;
    assert_int_equal(mcs_budget_allocate(&p, f.n, f.sigma, f.npix, f.nstar, &r), MCS_ERR_TOO_BIG);
    assert_int_equal(f.nstar[0], 17);
    frame_fini(&f);
}

/* NaN, ±Inf and negative σ count as 0: such a pixel gets the minimum, the rest is allocated
 * exactly as if the bad values were 0, and nothing non-finite comes out. */
static void test_nonfinite_sigma(void **state)
{
    (void)state;
    struct frame f, g;
    frame_init(&f, 500, DELTA);
    frame_init(&g, 500, DELTA);
    struct mcs_test_rng rng = {9};
    for (size_t j = 0; j < f.npix; j++)
        f.sigma[j] = g.sigma[j] = 0.1 + mcs_test_rng_uniform(&rng);
    f.sigma[3] = NAN;
    f.sigma[4] = INFINITY;
    f.sigma[5] = -2.0;
    f.sigma[6] = -INFINITY;
    g.sigma[3] = g.sigma[4] = g.sigma[5] = g.sigma[6] = 0.0;
    struct mcs_budget_report r, rg;
    allocate(&f, NULL, &r);
    allocate(&g, NULL, &rg);
    assert_int_equal(r.sanitized, 4);
    assert_int_equal(rg.sanitized, 0);
    assert_memory_equal(f.nstar, g.nstar, f.npix * sizeof *f.nstar);
    for (size_t j = 3; j <= 6; j++)
        assert_int_equal(f.nstar[j], MIN_NEW);
    frame_fini(&f);
    frame_fini(&g);
}

/* A constant frame (Σσ = 0) is sampled uniformly; min_new above Δ raises everyone. */
static void test_constant_frame(void **state)
{
    (void)state;
    struct frame f;
    frame_init(&f, 10, 64);
    struct mcs_budget_report r;
    allocate(&f, NULL, &r);
    assert_int_equal(r.uniform, 1);
    for (size_t j = 0; j < f.npix; j++)
        assert_int_equal(f.nstar[j], DELTA);
    assert_int_equal(r.total, r.target);
    const struct mcs_budget_params p = {2, MCS_BUDGET_DEFAULT_STEPS, MIN_NEW};
    allocate(&f, &p, &r);
    assert_int_equal(f.nstar[0], MIN_NEW);
    frame_fini(&f);
}

/* σ_j = sqrt(mean_c max(σ̂², σ̃²)) (§12.1) with a padded plane stride; NULL denoised variance
 * (ASN); non-finite and negative variances count as 0 and mark the pixel. */
static void test_sigma_reduction(void **state)
{
    (void)state;
    enum { NPIX = 3, STRIDE = 5 };
    float noisy[NCH * STRIDE], den[NCH * STRIDE];
    for (int i = 0; i < NCH * STRIDE; i++)
        noisy[i] = den[i] = -1.0f; /* padding: must never be read as a pixel */
    const float vn[NPIX][NCH] = {{1.0f, 4.0f, 9.0f}, {2.0f, 2.0f, 2.0f}, {NAN, 3.0f, -1.0f}};
    const float vd[NPIX][NCH] = {{2.0f, 1.0f, 9.0f}, {0.5f, 8.0f, INFINITY}, {6.0f, 0.0f, 0.0f}};
    for (int j = 0; j < NPIX; j++)
        for (int c = 0; c < NCH; c++) {
            noisy[c * STRIDE + j] = vn[j][c];
            den[c * STRIDE + j] = vd[j][c];
        }
    double sigma[NPIX];
    size_t bad = 0;
    assert_int_equal(mcs_budget_sigma(noisy, den, NPIX, STRIDE, sigma, &bad), MCS_OK);
    mcs_assert_close(sigma[0], sqrt((2.0 + 4.0 + 9.0) / 3.0), 1e-15, 1.0, "sigma 0");
    mcs_assert_close(sigma[1], sqrt((2.0 + 8.0 + 2.0) / 3.0), 1e-15, 1.0, "sigma 1 (Inf -> 0)");
    mcs_assert_close(sigma[2], sqrt((6.0 + 3.0 + 0.0) / 3.0), 1e-15, 1.0, "sigma 2 (NaN, <0)");
    assert_int_equal(bad, 2);
    assert_int_equal(mcs_budget_sigma(noisy, NULL, NPIX, STRIDE, sigma, NULL), MCS_OK);
    mcs_assert_close(sigma[0], sqrt(14.0 / 3.0), 1e-15, 1.0, "ASN: noisy only");
    assert_int_equal(mcs_budget_sigma(noisy, den, NPIX, 2, sigma, NULL), MCS_ERR_INVALID_ARGUMENT);

    /* the combined call equals the two steps */
    const uint64_t n[NPIX] = {32, 32, 32};
    uint32_t a[NPIX], b[NPIX];
    struct mcs_budget_report r;
    assert_int_equal(mcs_budget_compute(NULL, n, noisy, den, NPIX, STRIDE, a, &r), MCS_OK);
    assert_int_equal(r.sanitized, 2);
    assert_int_equal(mcs_budget_sigma(noisy, den, NPIX, STRIDE, sigma, NULL), MCS_OK);
    assert_int_equal(mcs_budget_allocate(NULL, n, sigma, NPIX, b, NULL), MCS_OK);
    assert_memory_equal(a, b, sizeof a);
}

/* Same inputs, same bits; the output does not depend on what nstar held before. */
static void test_deterministic(void **state)
{
    (void)state;
    struct frame f;
    frame_init(&f, 256 * 256, 0);
    struct mcs_test_rng rng = {77};
    for (size_t j = 0; j < f.npix; j++) {
        f.n[j] = 32 + (uint64_t)(200.0 * mcs_test_rng_uniform(&rng));
        f.sigma[j] =
            mcs_test_rng_uniform(&rng) < 0.2 ? 0.0 : pow(mcs_test_rng_uniform(&rng), 3.0) * 1e3;
    }
    uint32_t *first = malloc(f.npix * sizeof *first);
    assert_non_null(first);
    struct mcs_budget_report r;
    allocate(&f, NULL, &r);
    memcpy(first, f.nstar, f.npix * sizeof *first);
    memset(f.nstar, 0xff, f.npix * sizeof *f.nstar);
    allocate(&f, NULL, &r);
    assert_memory_equal(first, f.nstar, f.npix * sizeof *first);
    free(first);
    frame_fini(&f);
}

static void test_errors(void **state)
{
    (void)state;
    const uint64_t n[2] = {4, 4};
    const double sigma[2] = {1.0, 2.0};
    uint32_t out[2] = {0, 0};
    const struct mcs_budget_params no_spp = {0, 8, 4}, no_steps = {32, 0, 4};
    assert_int_equal(mcs_budget_allocate(NULL, NULL, sigma, 2, out, NULL), MCS_ERR_MISSING_CONTEXT);
    assert_int_equal(mcs_budget_allocate(NULL, n, NULL, 2, out, NULL), MCS_ERR_MISSING_CONTEXT);
    assert_int_equal(mcs_budget_allocate(NULL, n, sigma, 2, NULL, NULL), MCS_ERR_MISSING_CONTEXT);
    assert_int_equal(mcs_budget_allocate(NULL, n, sigma, 0, out, NULL), MCS_ERR_INVALID_ARGUMENT);
    assert_int_equal(mcs_budget_allocate(&no_spp, n, sigma, 2, out, NULL),
                     MCS_ERR_INVALID_ARGUMENT);
    assert_int_equal(mcs_budget_allocate(&no_steps, n, sigma, 2, out, NULL),
                     MCS_ERR_INVALID_ARGUMENT);
    assert_true(out[0] == 0 && out[1] == 0);
    double s[2];
    assert_int_equal(mcs_budget_sigma(NULL, NULL, 2, 2, s, NULL), MCS_ERR_MISSING_CONTEXT);
    assert_int_equal(mcs_budget_compute(NULL, n, NULL, NULL, 2, 2, out, NULL),
                     MCS_ERR_MISSING_CONTEXT);
}

/* σ = k_j·2^s for every s from DBL_TRUE_MIN (s = −1074) to near DBL_MAX (s = 1023 − 3): the
 * allocation must be the one of σ = k_j (Σσ of σ ≈ 1e308 overflows to +Inf, N/Σσ of σ ≈ 1e-323
 * does too; either gave every pixel one extreme of the range), and it must be proportional. */
static void test_extreme_sigma_scale(void **state)
{
    (void)state;
    enum { NPIX = 600, KMAX = 7, HEADROOM = 3 }; /* k ≤ 7 < 2^3: k·2^(1023−3) is finite */
    const int shifts[] = {-1074, -1060, -1022, -600, 0, 600, 1000, 1023 - HEADROOM};
    struct frame ref, f;
    struct mcs_budget_report rr, r;
    frame_init(&ref, NPIX, 0);
    frame_init(&f, NPIX, 0);
    for (size_t j = 0; j < NPIX; j++)
        ref.sigma[j] = (double)(1 + j % KMAX);
    allocate(&ref, NULL, &rr);
    /* proportional: n* / σ is the same for every pixel (n = 0), within rounding */
    double sum_sigma = 0.0;
    for (size_t j = 0; j < NPIX; j++)
        sum_sigma += ref.sigma[j];
    const double per_sigma = (double)rr.target / sum_sigma;
    for (size_t j = 0; j < NPIX; j++)
        mcs_assert_close((double)ref.nstar[j] / ref.sigma[j], per_sigma, 0.5 + 1e-9,
                         1.0 / ref.sigma[j], "n*/sigma");
    for (size_t i = 0; i < sizeof shifts / sizeof shifts[0]; i++) {
        for (size_t j = 0; j < NPIX; j++)
            f.sigma[j] = ldexp(ref.sigma[j], shifts[i]);
        assert_true(isfinite(f.sigma[NPIX - 1]) && f.sigma[0] > 0.0);
        allocate(&f, NULL, &r);
        if (memcmp(f.nstar, ref.nstar, NPIX * sizeof *f.nstar) != 0)
            print_error("sigma scaled by 2^%d: pixel 0 gets %u, %u unscaled\n", shifts[i],
                        f.nstar[0], ref.nstar[0]);
        assert_memory_equal(f.nstar, ref.nstar, NPIX * sizeof *f.nstar);
        assert_int_equal(r.total, rr.total);
        assert_int_equal(r.sanitized, 0);
    }
    /* the ends themselves: DBL_MAX beside DBL_MAX/2, DBL_TRUE_MIN beside 2·DBL_TRUE_MIN */
    const double pairs[][2] = {{DBL_MAX, DBL_MAX / 2.0}, {2.0 * DBL_TRUE_MIN, DBL_TRUE_MIN}};
    for (size_t i = 0; i < sizeof pairs / sizeof pairs[0]; i++) {
        for (size_t j = 0; j < NPIX; j++)
            f.sigma[j] = pairs[i][j % 2];
        allocate(&f, NULL, &r);
        /* N = 32·P split 2:1 → 42.67 and 21.33 per pixel */
        assert_int_equal(f.nstar[0], 43);
        assert_int_equal(f.nstar[1], 21);
    }
    frame_fini(&ref);
    frame_fini(&f);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_total),           cmocka_unit_test(test_zero_sigma_minimum),
        cmocka_unit_test(test_proportional),    cmocka_unit_test(test_round_half_away),
        cmocka_unit_test(test_oversampled),     cmocka_unit_test(test_huge_budget),
        cmocka_unit_test(test_nonfinite_sigma), cmocka_unit_test(test_constant_frame),
        cmocka_unit_test(test_sigma_reduction), cmocka_unit_test(test_deterministic),
        cmocka_unit_test(test_errors),          cmocka_unit_test(test_extreme_sigma_scale),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
