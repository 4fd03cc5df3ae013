/*
 * test_denoise_guard_cascade: the guard's bound on the cascade (lib/DENOISE.md "Guard"). MC, MCL
 * and MT5 test the centre against t²/n·max(s², varD | varCD); at n = 4 the variance pass's
 * Bonett test accepts s² ratios of 100 and more, so a dark centre beside a wide-interval
 * highlight pools the highlight's s² into its own interval. The guard lets that cascade widen
 * the centre's interval up to C/2 (the one-sample bound of its own interval), not up to the cap
 * C that bounds a neighbour's: otherwise the pair limit min(T_i, C_j) + T_j reaches 2·C_j and
 * the centre accepts a highlight mean that M (limit C_j + t²/n·s²_j) rejects.
 *
 * A hand-built frame (n = 4 everywhere, no sampling noise): the left half a dark plate of mean
 * DARK_MEAN and variance DARK_VAR, the right half a highlight of variance HIGHLIGHT_VAR_RATIO
 * times that (which the variance pass's Bonett test accepts at n = 4) whose mean exceeds the
 * dark one by Δ with Δ² = DELTA_CAPS·C, between the limits the two bounds give (1.5·C and
 * 2·C). The outcome follows from the rule: every dark centre's discriminator is exactly C/2,
 * no dark centre accepts a highlight pixel, and the dark plate keeps its mean (to float
 * rounding) under MC and MCL as under M; with the cascade bounded by C (the rule removed) or
 * without the guard, the dark pixels beside the highlight take its light. The same on a
 * sampled plate (zero-inflated dark samples, highlight samples that hit a moderate value): the
 * plate's mean error stays within its noise under MC and MCL as under M, and leaves it with the
 * bound at C. Reference only (the kernels' bits are test_kernels_ref's); no OpenCL device
 * needed.
 */
#include <float.h>
#include <stdio.h>

#include "../unit/denoise_fixture.h"

#define W                   48
#define H                   24
#define SPP                 4
#define BOUNDARY_X          (W / 2) /* columns ≥ BOUNDARY_X are the highlight */
#define DARK_MEAN           1.0
#define DARK_VAR            0.04
#define HIGHLIGHT_VAR_RATIO 100.0 /* an s² ratio the variance pass accepts at n = 4 */
#define KURT_LOW_N          2.25  /* sample kurtosis near its n = 4 maximum of 7/3 (one hit) */
#define DELTA_CAPS          1.732 /* Δ²/C: √(1.5 · 2), between the two bounds' limits */
#define CASCADE_SHARE       0.5   /* the rule: the cascade's bound is C/2 */
#define KEEP_REL            1e-5  /* float rounding of a weighted mean of equal values */
#define LEAK_SHARE          0.01  /* without the rule a dark pixel takes > 1 % of Δ */

static uint32_t test_identity_k(const struct mcs_denoise_packed *pk)
{
    assert_true(pk->plan.test_identity >= 0);
    return (uint32_t)pk->plan.test_identity;
}

/* The plate with highlight mean DARK_MEAN + delta. */
static void frame_plate(struct mcs_frame *f, double delta)
{
    fx_frame_init(f, W, H);
    struct fx_pixel dark = fx_pixel_gray(SPP, DARK_MEAN, DARK_VAR);
    struct fx_pixel bright = fx_pixel_gray(SPP, DARK_MEAN + delta, DARK_VAR * HIGHLIGHT_VAR_RATIO);
    dark.kurt = bright.kurt = KURT_LOW_N;
    for (uint32_t y = 0; y < H; y++)
        for (uint32_t x = 0; x < W; x++)
            fx_set_pixel(f, x, y, x < BOUNDARY_X ? &dark : &bright);
}

/* Value of role's channel 0 for test k at (x, y) of a packed frame. */
static float packed_at(const struct mcs_denoise_packed *pk, enum mcs_denoise_role role, uint32_t k,
                       uint32_t x, uint32_t y)
{
    const int32_t p = pk->plan.plane[role][k];
    assert_true(p >= 0);
    return mcs_denoise_plane(pk, p)[mcs_denoise_index(&pk->geom, (int32_t)x, (int32_t)y)];
}

/* Pack f for v and run every pass of its plan over the whole frame. */
static void run_passes(const struct mcs_frame *f, enum mcs_variant v, bool guard,
                       struct mcs_denoise_packed *pk)
{
    const struct mcs_denoise_opts o = {.guard_off = !guard};
    assert_int_equal(mcs_denoise_pack(f, v, &o, pk), MCS_OK);
    for (uint32_t q = 0; q < pk->plan.npasses; q++)
        assert_int_equal(mcs_denoise_ref_pass(pk, &pk->plan.pass[q], 0, 0, W, H), MCS_OK);
}

/* The dark plate's cap C of the λ = 1 test (every dark pixel has the same one: its 3×3
 * window's 4th largest cap is a dark pixel's, even beside the boundary). */
static double dark_cap(void)
{
    struct mcs_frame f;
    frame_plate(&f, 0.0);
    struct mcs_denoise_packed pk;
    const struct mcs_denoise_opts o = {0};
    assert_int_equal(mcs_denoise_pack(&f, MCS_VARIANT_MC, &o, &pk), MCS_OK);
    const uint32_t k = test_identity_k(&pk);
    const double c = packed_at(&pk, MCS_DENOISE_P_DCAP, k, 0, H / 2);
    assert_true(packed_at(&pk, MCS_DENOISE_P_DCAP, k, BOUNDARY_X - 1, H / 2) == (float)c);
    mcs_denoise_packed_fini(&pk);
    mcs_frame_fini(&f);
    return c;
}

/* Largest |μ̃ − DARK_MEAN| over the dark plate (channel 0). */
static double dark_moved(const float *rgb, const struct mcs_frame *f)
{
    double worst = 0.0;
    for (uint32_t y = 0; y < H; y++)
        for (uint32_t x = 0; x < BOUNDARY_X; x++)
            worst = fmax(worst, fabs(fx_at(rgb, f, 0, x, y) - DARK_MEAN));
    return worst;
}

/* Beside the highlight the dark centre's cascade reaches its bound: exactly C/2 with the
 * guard, beyond C without it (the pooled highlight s²). */
static void test_cascade_bound(void **state)
{
    (void)state;
    const double cap = dark_cap();
    struct mcs_frame f;
    frame_plate(&f, sqrt(DELTA_CAPS * cap));
    const enum mcs_variant vs[] = {MCS_VARIANT_MC, MCS_VARIANT_MCL};
    for (size_t q = 0; q < sizeof vs / sizeof vs[0]; q++) {
        struct mcs_denoise_packed on, off;
        run_passes(&f, vs[q], true, &on);
        run_passes(&f, vs[q], false, &off);
        const uint32_t k = test_identity_k(&on), x = BOUNDARY_X - 1, y = H / 2;
        const float c = packed_at(&on, MCS_DENOISE_P_DCAP, k, x, y);
        const float t_on = packed_at(&on, MCS_DENOISE_P_DISC, k, x, y);
        const float t_off = packed_at(&off, MCS_DENOISE_P_DISC, k, x, y);
        printf("  %-4s dark centre beside the highlight: C %.4g, T guard on %.4g (C/2 %.4g), "
               "off %.4g\n",
               mcs_variant_name(vs[q]), c, t_on, (float)CASCADE_SHARE * c, t_off);
        assert_true(t_on == (float)CASCADE_SHARE * c);
        assert_true(t_off > c); /* the pooled interval exceeds the cap: the bound binds */
        mcs_denoise_packed_fini(&on);
        mcs_denoise_packed_fini(&off);
    }
    mcs_frame_fini(&f);
}

/* No dark centre accepts the highlight: the plate keeps its mean under MC and MCL as under M;
 * without the guard the dark pixels beside the boundary take its light. */
static void test_dark_plate_kept(void **state)
{
    (void)state;
    const double delta = sqrt(DELTA_CAPS * dark_cap());
    struct mcs_frame f;
    frame_plate(&f, delta);
    const enum mcs_variant vs[] = {MCS_VARIANT_M, MCS_VARIANT_MC, MCS_VARIANT_MCL};
    for (size_t q = 0; q < sizeof vs / sizeof vs[0]; q++) {
        struct fx_out on, off;
        fx_run_guard(&f, vs[q], false, true, &on);
        fx_run_guard(&f, vs[q], false, false, &off);
        const double moved_on = dark_moved(on.rgb, &f), moved_off = dark_moved(off.rgb, &f);
        printf("  %-4s highlight +%.4f: largest dark change guard on %.3g, off %.3g\n",
               mcs_variant_name(vs[q]), delta, moved_on, moved_off);
        assert_true(moved_on <= KEEP_REL * DARK_MEAN);
        assert_true(moved_off > LEAK_SHARE * delta);
        fx_out_free(&on);
        fx_out_free(&off);
    }
    mcs_frame_fini(&f);
}

/* The sampled plate at n = 4 (the veach-mis pattern, as test_denoise_guard's low-n plate but
 * with moderate highlight samples): dark samples U(0.025, 0.075), 0 half the time (×2
 * otherwise); in the highlight band a sample is SAMPLED_HIT with probability SAMPLED_HIT_P.
 * Measured mean of the dark plate's error (3 seeds), in se of the plate's own noisy mean
 * (0.0005): m 0.0–0.4, mc 0.0–0.6 and mcl 0.4–1.4 with the rule; with the cascade bounded at
 * C, mc 3.6, mcl 2.4–3.2; so a bound of SAMPLED_CI se. */
#define SAMPLED_W      64
#define SAMPLED_H      48
#define SAMPLED_BAND0  (SAMPLED_W / 2) /* highlight columns [BAND0, BAND0 + BAND_W) */
#define SAMPLED_BAND_W 4
#define SAMPLED_HIT    4.0
#define SAMPLED_HIT_P  0.25
#define SAMPLED_ZERO_P 0.5
#define SAMPLED_LO     0.025
#define SAMPLED_HI     0.075
#define SAMPLED_MEAN   0.05
#define SAMPLED_CI     2.0
#define SAMPLED_SEED   1000u

static bool in_band(uint32_t x)
{
    return x >= SAMPLED_BAND0 && x < SAMPLED_BAND0 + SAMPLED_BAND_W;
}

static void sample_plate(const void *ctx, uint32_t x, uint32_t y, uint32_t k, struct fx_rng *r,
                         struct mcs_sample *s)
{
    (void)ctx;
    (void)y;
    (void)k;
    const bool hit = in_band(x) && fx_uniform(r) < SAMPLED_HIT_P;
    const bool zero = fx_uniform(r) < SAMPLED_ZERO_P;
    const double dark =
        zero ? 0.0
             : (SAMPLED_LO + (SAMPLED_HI - SAMPLED_LO) * fx_uniform(r)) / (1.0 - SAMPLED_ZERO_P);
    for (int ch = 0; ch < FX_RGB; ch++)
        s->rgb[ch] = hit ? SAMPLED_HIT : dark;
    s->u = fx_uniform(r);
    s->v = fx_uniform(r);
}

/* Mean of (μ̃ − SAMPLED_MEAN) over the dark pixels (channel 0). */
static double plate_bias(const float *rgb, const struct mcs_frame *f)
{
    double sum = 0.0;
    size_t count = 0;
    for (uint32_t y = 0; y < SAMPLED_H; y++)
        for (uint32_t x = 0; x < SAMPLED_W; x++)
            if (!in_band(x)) {
                sum += fx_at(rgb, f, 0, x, y) - SAMPLED_MEAN;
                count++;
            }
    return sum / (double)count;
}

static void test_sampled_plate(void **state)
{
    (void)state;
    struct mcs_frame f;
    fx_frame_sampled(&f, SAMPLED_W, SAMPLED_H, NULL, SPP, sample_plate, NULL, 1.0, SAMPLED_SEED);
    /* sd of a dark sample: E[x²] = (σ² + μ²)/(1 − p0) with σ² = (hi − lo)²/12 */
    const double sigma2 = (SAMPLED_HI - SAMPLED_LO) * (SAMPLED_HI - SAMPLED_LO) / 12.0;
    const double sd = sqrt((sigma2 + SAMPLED_MEAN * SAMPLED_MEAN) / (1.0 - SAMPLED_ZERO_P) -
                           SAMPLED_MEAN * SAMPLED_MEAN);
    const double ndark = (double)(SAMPLED_W - SAMPLED_BAND_W) * SAMPLED_H;
    const double se = sd / sqrt(ndark * SPP);
    printf("  noisy dark plate: mean error %.2f se\n", plate_bias(f.rgb, &f) / se);
    const enum mcs_variant vs[] = {MCS_VARIANT_M, MCS_VARIANT_MC, MCS_VARIANT_MCL};
    for (size_t q = 0; q < sizeof vs / sizeof vs[0]; q++) {
        struct fx_out on, off;
        fx_run_guard(&f, vs[q], false, true, &on);
        fx_run_guard(&f, vs[q], false, false, &off);
        const double b_on = plate_bias(on.rgb, &f) / se, b_off = plate_bias(off.rgb, &f) / se;
        printf("  %-4s dark plate mean error: guard on %.2f se, off %.2f se\n",
               mcs_variant_name(vs[q]), b_on, b_off);
        assert_true(fabs(b_on) < SAMPLED_CI);
        assert_true(b_off > SAMPLED_CI);
        fx_out_free(&on);
        fx_out_free(&off);
    }
    mcs_frame_fini(&f);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_cascade_bound),
        cmocka_unit_test(test_dark_plate_kept),
        cmocka_unit_test(test_sampled_plate),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
