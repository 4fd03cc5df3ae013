/*
 * test_denoise_guard: the guard of the reference denoiser (lib/DENOISE.md "Guard") on frames
 * sampled from heavy-tailed distributions: a one-sample firefly among smooth pixels is averaged
 * away in its own pixel and spreads nowhere, and a dark plate beside bright highlights (a few
 * samples of each highlight pixel hit a bright emitter, the veach-mis pattern) keeps its mean
 * within its confidence interval. With the guard off the unguarded method's failure comes back (so
 * these tests can fail). Where nothing is heavy-tailed the guard stays quiet, even at 4 samples per
 * pixel. Also: MT5 (λ = 3) on samples of 1e5 × the frame scale stays finite and writes no pixel as
 * 0, a statistic beyond float32 falls back to the noisy mean, and the guarded method is
 * scale-invariant.
 */
#include <float.h>
#include <stdio.h>

#include "denoise_fixture.h"

#define W    64
#define H    48
#define SEED 20260101u

/* Firefly: one sample of FIREFLY_SAMPLE among U(0.5, 1.5) samples. */
#define FIREFLY_X      (W / 2)
#define FIREFLY_Y      (H / 2)
#define FIREFLY_SAMPLE 1000.0
#define BG_MEAN        1.0
#define SPREAD_OFF     0.01  /* the unguarded method spreads at least this much (0.07-0.09) */
#define SPREAD_ON      0.002 /* the guard: a neighbour moves no more than noise-level weights */

/* Dark plate beside highlights: dark samples U(0.025, 0.075); a highlight sample hits the
 * emitter (HIGHLIGHT_VALUE) with probability HIGHLIGHT_P, else it is dark. */
#define DARK_LO         0.025
#define DARK_HI         0.075
#define DARK_MEAN       0.05
#define DARK_SD         (0.05 / 3.4641016151377544) /* (hi − lo)/√12 */
#define HIGHLIGHT_VALUE 1000.0
#define HIGHLIGHT_P     0.1
#define HIGHLIGHT_X0    (W / 2) /* columns [X0, X1) are highlight pixels */
#define HIGHLIGHT_X1    (W / 2 + 4)
#define CI_T            3.0 /* half-width of the dark pixel's confidence interval, in se */

/* Overflow: fireflies of OVERFLOW_K × the frame scale (mean luminance ≈ 1). */
#define OVERFLOW_K     1e5
#define OVERFLOW_HUGE  1e8 /* (1e8)³/3 is beyond the packed float32 range of λ = 3 */
#define OVERFLOW_EVERY 97  /* one pixel in this many has one such sample */
#define SCALE_HUGE     1e10
#define SCALE_REL_TOL  1e-6

struct firefly_ctx {
    bool firefly;
};

static void sample_firefly(const void *ctx, uint32_t x, uint32_t y, uint32_t k, struct fx_rng *r,
                           struct mcs_sample *s)
{
    const struct firefly_ctx *c = ctx;
    const bool at = c->firefly && x == FIREFLY_X && y == FIREFLY_Y && k == 0;
    for (int ch = 0; ch < FX_RGB; ch++)
        s->rgb[ch] = at ? FIREFLY_SAMPLE : 0.5 + fx_uniform(r);
    s->u = fx_uniform(r);
    s->v = fx_uniform(r);
}

static bool in_highlight(uint32_t x)
{
    return x >= HIGHLIGHT_X0 && x < HIGHLIGHT_X1;
}

/* The plate's parameters (NULL: HIGHLIGHT_P hits of HIGHLIGHT_VALUE, dark U(lo, hi)). */
struct plate_ctx {
    double p, value; /* hit probability and value of a highlight sample */
    double zero_p;   /* a dark sample is 0 with this probability, else ×1/(1 − zero_p) */
};

static void sample_plate(const void *ctx, uint32_t x, uint32_t y, uint32_t k, struct fx_rng *r,
                         struct mcs_sample *s)
{
    (void)y;
    (void)k;
    const struct plate_ctx dflt = {HIGHLIGHT_P, HIGHLIGHT_VALUE, 0.0};
    const struct plate_ctx *c = ctx ? ctx : &dflt;
    const bool hit = in_highlight(x) && fx_uniform(r) < c->p;
    const bool zero = c->zero_p > 0.0 && fx_uniform(r) < c->zero_p; /* draws only if asked */
    const double dark =
        zero ? 0.0 : (DARK_LO + (DARK_HI - DARK_LO) * fx_uniform(r)) / (1.0 - c->zero_p);
    for (int ch = 0; ch < FX_RGB; ch++)
        s->rgb[ch] = hit ? c->value : dark;
    s->u = fx_uniform(r);
    s->v = fx_uniform(r);
}

/* Quiet at small n: an ordinary skewed distribution with exact zeros (shadowed samples), each
 * channel drawn on its own, at LOW_SPP samples: many channels have s² = 0 or one small by
 * chance. The guard may raise the MSE against the truth by at most QUIET_TOL. Measured: a
 * fixed cap 4·t²/n·s² without the window floor costs mcl 8.5x; MT5 without the λ-power of the
 * cap (guard_cap_power) 1.26x. */
#define LOW_SPP    4
#define ZERO_P     0.5 /* probability of a 0 sample; else 2·u² */
#define QUIET_MEAN ((1.0 - ZERO_P) * 2.0 / 3.0)
#define QUIET_TOL  1.10

static void sample_quiet(const void *ctx, uint32_t x, uint32_t y, uint32_t k, struct fx_rng *r,
                         struct mcs_sample *s)
{
    (void)ctx;
    (void)x;
    (void)y;
    (void)k;
    for (int ch = 0; ch < FX_RGB; ch++) {
        const double u = fx_uniform(r);
        s->rgb[ch] = fx_uniform(r) < ZERO_P ? 0.0 : 2.0 * u * u;
    }
    s->u = fx_uniform(r);
    s->v = fx_uniform(r);
}

/* The dark plate at 4 samples per pixel (the veach-mis pattern at its lowest count): dark
 * samples are 0 half the time, a highlight sample is moderately bright (LOW_HIGHLIGHT_VALUE)
 * with probability LOW_HIGHLIGHT_P. Two ways the guard used to let light in at n = 4: the
 * cascade's denoised variance (MC, MCL, MT5), which pools the highlight pixels' s² into a dark
 * centre's own interval, and StatMC's square-root test alone, which at n = 4 separates no dark
 * pixel from a neighbour with one bright sample. Measured worst dark pixel, in se of one noisy
 * pixel: noisy 3.5, guard off 22-33, on 0.3-0.6 (Moon 2.7); with the cascade unbounded mcl
 * 14 se, StatMC without its λ = 1 test 23 se. */
#define LOW_HIGHLIGHT_P     0.25
#define LOW_HIGHLIGHT_VALUE 20.0 /* a moderately bright sample: √20 is 4.5, not 32 */
#define LOW_ZERO_P          0.5  /* dark samples are 0 half the time (few paths reach light) */
#define LOW_DARK_CI         8.0

/* Fireflies at 4 samples per pixel: one sample of FIREFLY_SAMPLE at every FIREFLY_STEP-th
 * pixel of both axes among U(0.5, 1.5), at a random sub-pixel position. The MCL family's LEV
 * correction, 4·MAD·(|σx| + |σy|), then exceeds s² about every other time (the one huge sample
 * correlates with its own position), s²_LEV clamps to 0 and the firefly's own interval
 * accepts no neighbour: it was kept at full brightness. */
#define FIREFLY_STEP 8
#define FIREFLY_KEPT 0.1 /* a firefly averaged away keeps less than this share of its mean */

static bool at_grid_firefly(uint32_t x, uint32_t y)
{
    const uint32_t half = FIREFLY_STEP / 2;
    return x % FIREFLY_STEP == half && y % FIREFLY_STEP == half;
}

static void sample_fireflies_low(const void *ctx, uint32_t x, uint32_t y, uint32_t k,
                                 struct fx_rng *r, struct mcs_sample *s)
{
    (void)ctx;
    const bool at = at_grid_firefly(x, y) && k == 0;
    for (int ch = 0; ch < FX_RGB; ch++)
        s->rgb[ch] = at ? FIREFLY_SAMPLE : 0.5 + fx_uniform(r);
    s->u = fx_uniform(r);
    s->v = fx_uniform(r);
}

struct overflow_ctx {
    double value; /* the firefly sample */
};

static void sample_overflow(const void *ctx, uint32_t x, uint32_t y, uint32_t k, struct fx_rng *r,
                            struct mcs_sample *s)
{
    const struct overflow_ctx *c = ctx;
    const bool at = ((size_t)y * W + x) % OVERFLOW_EVERY == 0 && k == 0;
    for (int ch = 0; ch < FX_RGB; ch++)
        s->rgb[ch] = at ? c->value : 0.5 + fx_uniform(r);
    s->u = fx_uniform(r);
    s->v = fx_uniform(r);
}

static const enum mcs_variant guarded[] = {MCS_VARIANT_MCL,    MCS_VARIANT_M,   MCS_VARIANT_MC,
                                           MCS_VARIANT_STATMC, MCS_VARIANT_MT5, MCS_VARIANT_MOON};
#define NGUARDED (sizeof guarded / sizeof guarded[0])

/* Largest |a − b| (channel 0) over every pixel but the firefly's. */
static double change_elsewhere(const float *a, const float *b, const struct mcs_frame *f)
{
    double worst = 0.0;
    for (uint32_t y = 0; y < H; y++)
        for (uint32_t x = 0; x < W; x++)
            if (x != FIREFLY_X || y != FIREFLY_Y)
                worst = fmax(worst, fabs(fx_at(a, f, 0, x, y) - fx_at(b, f, 0, x, y)));
    return worst;
}

static void test_firefly_stays(void **state)
{
    (void)state;
    struct mcs_frame f, f0;
    const struct firefly_ctx with = {true}, without = {false};
    fx_frame_sampled(&f, W, H, NULL, FX_SPP, sample_firefly, &with, 1.0, SEED);
    fx_frame_sampled(&f0, W, H, NULL, FX_SPP, sample_firefly, &without, 1.0, SEED);
    const double noisy = fx_at(f.rgb, &f, 0, FIREFLY_X, FIREFLY_Y);
    for (size_t q = 0; q < NGUARDED; q++) {
        for (int guard = 0; guard < 2; guard++) {
            struct fx_out o, o0;
            fx_run_guard(&f, guarded[q], false, guard, &o);
            fx_run_guard(&f0, guarded[q], false, guard, &o0);
            const double moved = change_elsewhere(o.rgb, o0.rgb, &f);
            const double at = fx_at(o.rgb, &f, 0, FIREFLY_X, FIREFLY_Y);
            printf("  %-7s guard %-3s: firefly %.2f -> %.3f, largest change elsewhere %.5f\n",
                   mcs_variant_name(guarded[q]), guard ? "on" : "off", noisy, at, moved);
            if (guard) {
                /* Averaged away in its own pixel: its wide interval accepts its neighbours,
                 * and no neighbour accepts it (their caps); Moon's one-sided test alike. */
                assert_true(moved < SPREAD_ON);
                assert_true(at < 0.1 * noisy);
            } else if (guarded[q] != MCS_VARIANT_MOON) {
                /* The symmetric tests accept it both ways: it spreads over the window. */
                assert_true(moved > SPREAD_OFF);
            }
            fx_out_free(&o);
            fx_out_free(&o0);
        }
    }
    mcs_frame_fini(&f);
    mcs_frame_fini(&f0);
}

/* Largest |μ̃ − DARK_MEAN| / se of the dark plate's pixels (se of one noisy pixel of FX_SPP
 * samples of sd DARK_SD). */
static double dark_worst(const float *rgb, const struct mcs_frame *f)
{
    const double se = DARK_SD / sqrt((double)FX_SPP);
    double worst = 0.0;
    for (uint32_t y = 0; y < H; y++)
        for (uint32_t x = 0; x < W; x++)
            if (!in_highlight(x))
                worst = fmax(worst, fabs(fx_at(rgb, f, 0, x, y) - DARK_MEAN) / se);
    return worst;
}

static void test_dark_plate(void **state)
{
    (void)state;
    struct mcs_frame f;
    fx_frame_sampled(&f, W, H, NULL, FX_SPP, sample_plate, NULL, 1.0, SEED + 1);
    printf("  noisy dark plate: worst |mean - %.2f| = %.2f se\n", DARK_MEAN, dark_worst(f.rgb, &f));
    for (size_t q = 0; q < NGUARDED; q++) {
        for (int guard = 0; guard < 2; guard++) {
            struct fx_out o;
            fx_run_guard(&f, guarded[q], false, guard, &o);
            const double worst = dark_worst(o.rgb, &f);
            printf("  %-7s guard %-3s: worst dark pixel %.2f se\n", mcs_variant_name(guarded[q]),
                   guard ? "on" : "off", worst);
            if (guard)
                assert_true(worst < CI_T);
            else if (guarded[q] != MCS_VARIANT_MOON)
                assert_true(worst > CI_T); /* light pooled from the highlights */
            fx_out_free(&o);
        }
    }
    mcs_frame_fini(&f);
}

/* Largest |μ̃ − DARK_MEAN| / se of the dark plate's pixels at n samples of sd `sd`. */
static double dark_worst_n(const float *rgb, const struct mcs_frame *f, uint32_t n, double sd)
{
    return dark_worst(rgb, f) * sqrt((double)n / (double)FX_SPP) * DARK_SD / sd;
}

static void test_dark_plate_low_n(void **state)
{
    (void)state;
    struct mcs_frame f;
    const struct plate_ctx c = {LOW_HIGHLIGHT_P, LOW_HIGHLIGHT_VALUE, LOW_ZERO_P};
    /* sd of the zero-inflated dark sample: E[x²] = (σ² + μ²)/(1 − p0), μ unchanged */
    const double sd = sqrt((DARK_SD * DARK_SD + DARK_MEAN * DARK_MEAN) / (1.0 - LOW_ZERO_P) -
                           DARK_MEAN * DARK_MEAN);
    fx_frame_sampled(&f, W, H, NULL, LOW_SPP, sample_plate, &c, 1.0, SEED + 5);
    printf("  noisy dark plate, %u spp: worst %.2f se\n", LOW_SPP,
           dark_worst_n(f.rgb, &f, LOW_SPP, sd));
    for (size_t q = 0; q < NGUARDED; q++) {
        for (int guard = 0; guard < 2; guard++) {
            struct fx_out o;
            fx_run_guard(&f, guarded[q], false, guard, &o);
            const double worst = dark_worst_n(o.rgb, &f, LOW_SPP, sd);
            printf("  %-7s guard %-3s: worst dark pixel %.2f se\n", mcs_variant_name(guarded[q]),
                   guard ? "on" : "off", worst);
            if (guard)
                assert_true(worst < LOW_DARK_CI);
            else if (guarded[q] != MCS_VARIANT_MOON)
                assert_true(worst > LOW_DARK_CI);
            fx_out_free(&o);
        }
    }
    mcs_frame_fini(&f);
}

/* Every grid firefly at 4 spp is averaged away in its own pixel by every guarded variant. */
static void test_fireflies_low_n(void **state)
{
    (void)state;
    struct mcs_frame f;
    fx_frame_sampled(&f, W, H, NULL, LOW_SPP, sample_fireflies_low, NULL, 1.0, SEED + 6);
    for (size_t q = 0; q < NGUARDED; q++) {
        struct fx_out o;
        fx_run_guard(&f, guarded[q], false, true, &o);
        double kept = 0.0;
        for (uint32_t y = 0; y < H; y++)
            for (uint32_t x = 0; x < W; x++)
                if (at_grid_firefly(x, y))
                    kept = fmax(kept, fx_at(o.rgb, &f, 0, x, y) / fx_at(f.rgb, &f, 0, x, y));
        printf("  %-7s %u spp: largest share of a firefly kept %.4f\n",
               mcs_variant_name(guarded[q]), LOW_SPP, kept);
        assert_true(kept < FIREFLY_KEPT);
        fx_out_free(&o);
    }
    mcs_frame_fini(&f);
}

/* MSE of every channel against the true mean QUIET_MEAN. */
static double quiet_mse(const float *rgb, size_t n)
{
    double sum = 0.0;
    for (size_t k = 0; k < n; k++)
        sum += (rgb[k] - QUIET_MEAN) * (rgb[k] - QUIET_MEAN);
    return sum / (double)n;
}

/* Where nothing is heavy-tailed the guard costs nothing, even at 4 samples per pixel. */
static void test_quiet_at_low_n(void **state)
{
    (void)state;
    struct mcs_frame f;
    fx_frame_sampled_at(&f, W, H, NULL, LOW_SPP, sample_quiet, NULL, 1.0, SEED + 4, 1.0);
    const size_t n = (size_t)FX_RGB * W * H;
    const double noisy = quiet_mse(f.rgb, n);
    for (size_t q = 0; q < NGUARDED; q++) {
        struct fx_out on, off;
        fx_run_guard(&f, guarded[q], false, true, &on);
        fx_run_guard(&f, guarded[q], false, false, &off);
        const double e_on = quiet_mse(on.rgb, n), e_off = quiet_mse(off.rgb, n);
        printf("  %-7s %u spp: MSE noisy %.5f, guard off %.5f, on %.5f (%.3fx)\n",
               mcs_variant_name(guarded[q]), LOW_SPP, noisy, e_off, e_on, e_on / e_off);
        assert_true(e_on <= QUIET_TOL * e_off);
        fx_out_free(&on);
        fx_out_free(&off);
    }
    mcs_frame_fini(&f);
}

/* MT5's λ = 3 statistics of 1e5 × the frame scale are finite and no pixel is written as 0;
 * 1e8 × is beyond the packed range: those pixels keep their noisy mean and are counted. */
static void test_overflow_mt5(void **state)
{
    (void)state;
    const double values[] = {OVERFLOW_K, OVERFLOW_HUGE};
    const enum mcs_variant vs[] = {MCS_VARIANT_MT5, MCS_VARIANT_MT5_JB};
    for (size_t i = 0; i < sizeof values / sizeof values[0]; i++) {
        const struct overflow_ctx c = {values[i]};
        struct mcs_frame f;
        /* Frame scale 1, the background's level, as in a large frame with few fireflies. */
        fx_frame_sampled_at(&f, W, H, NULL, FX_SPP, sample_overflow, &c, 1.0, SEED + 2, 1.0);
        const size_t n = (size_t)FX_RGB * W * H;
        for (uint32_t t = 0; t < f.layout.ntransforms; t++)
            for (int s = 0; s < MCS_STAT_COUNT && values[i] == OVERFLOW_K; s++)
                if (f.plane[t][s])
                    assert_true(fx_all_finite(f.plane[t][s], n));
        for (size_t q = 0; q < sizeof vs / sizeof vs[0]; q++) {
            struct fx_out o;
            fx_run_guard(&f, vs[q], true, true, &o);
            size_t zeros = 0;
            for (size_t k = 0; k < n; k++)
                zeros += o.rgb[k] == 0.0f;
            printf("  %-7s samples of %.0e x scale %.3f: %zu zero values, %llu non-finite, %llu "
                   "fallback\n",
                   mcs_variant_name(vs[q]), values[i], f.scale, zeros,
                   (unsigned long long)o.counts.nonfinite, (unsigned long long)o.counts.fallback);
            assert_true(fx_all_finite(o.rgb, n));
            assert_true(fx_all_finite(o.var, n));
            assert_int_equal(zeros, 0);
            assert_int_equal(o.counts.nonfinite, 0);
            if (values[i] == OVERFLOW_K)
                assert_int_equal(o.counts.fallback, 0);
            else
                assert_true(o.counts.fallback > 0);
            fx_out_free(&o);
        }
        mcs_frame_fini(&f);
    }
}

/* The guarded method on a frame with a firefly and its ×1e10 twin: the same image (× 1e10). */
static void test_scale_invariance_guarded(void **state)
{
    (void)state;
    struct mcs_frame f, fs;
    const struct firefly_ctx with = {true};
    fx_frame_sampled(&f, W, H, NULL, FX_SPP, sample_firefly, &with, 1.0, SEED + 3);
    fx_frame_sampled(&fs, W, H, NULL, FX_SPP, sample_firefly, &with, SCALE_HUGE, SEED + 3);
    const size_t n = (size_t)FX_RGB * W * H;
    for (size_t q = 0; q < NGUARDED; q++) {
        struct fx_out o, os;
        fx_run_guard(&f, guarded[q], true, true, &o);
        fx_run_guard(&fs, guarded[q], true, true, &os);
        double worst = 0.0;
        for (size_t k = 0; k < n; k++)
            worst = fmax(worst, fabs(os.rgb[k] / SCALE_HUGE - o.rgb[k]) / fabs(o.rgb[k]));
        printf("  %-7s x1e10 with the guard: max rel. difference %.1e\n",
               mcs_variant_name(guarded[q]), worst);
        assert_true(worst < SCALE_REL_TOL);
        fx_out_free(&o);
        fx_out_free(&os);
    }
    mcs_frame_fini(&f);
    mcs_frame_fini(&fs);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_firefly_stays),
        cmocka_unit_test(test_dark_plate),
        cmocka_unit_test(test_quiet_at_low_n),
        cmocka_unit_test(test_dark_plate_low_n),
        cmocka_unit_test(test_fireflies_low_n),
        cmocka_unit_test(test_overflow_mt5),
        cmocka_unit_test(test_scale_invariance_guarded),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
