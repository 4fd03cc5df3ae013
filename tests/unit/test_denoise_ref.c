/*
 * test_denoise_ref: every variant of the reference denoiser on synthetic frames with known
 * structure (ALGORITHM.md §3-§6): two constant-mean regions (exact prediction of every output
 * pixel, and the noise reduction from the weights on sampled data), a step edge, a linear ramp
 * inside pixels (LEV), fireflies, the JB choice of the variance test, zero variances, and
 * scale invariance.
 */
#include <float.h>
#include <stdio.h>

#include "denoise_fixture.h"

#define W        64 /* px: small frames keep the sanitizer run fast */
#define H        48
#define R        MCS_DENOISE_RADIUS
#define SIGMA_S2 (2.0 * MCS_DENOISE_SIGMA_SPATIAL * MCS_DENOISE_SIGMA_SPATIAL)
#define MEAN_A   1.0 /* region A: U(0.5, 1.5) */
#define VAR_A    (1.0 / 12.0)
#define MEAN_B   4.0 /* region B: U(0, 8): far apart in every transform of mt5 */
#define VAR_B    (64.0 / 12.0)
#define JITTER   0.01 /* relative spread of hand-built means inside a region */
#define VAR_JITTER                                                                                 \
    0.2                /* relative spread of their variances: a pass that copies its input         \
                          is off by up to 10 %, far beyond TOL_EXACT */
#define TOL_EXACT 2e-5 /* relative: float32 sums over ≤ 1257 taps against double */
#define SEED      20240917u
#define ZERO_GAP  1.01 /* a second constant beside the constant 1 */

static int clampi(int v, int lo, int hi)
{
    return v < lo ? lo : v > hi ? hi : v;
}

static bool region_b(uint32_t x, uint32_t w)
{
    return x >= w / 2;
}

/*
 * Largest |mean over rows and channels of (out − truth)| of the columns on side `right` of
 * the middle: averaging across a vertical boundary biases the columns beside it, while a
 * single pixel that keeps its own noisy value (an outlier rejects its neighbours) does not.
 */
static double column_bias(const struct mcs_frame *f, const float *out, double truth, bool right)
{
    double worst = 0.0;
    for (uint32_t x = right ? f->width / 2 : 0; x < (right ? f->width : f->width / 2); x++) {
        double s = 0.0;
        for (int c = 0; c < FX_RGB; c++)
            for (uint32_t y = 0; y < f->height; y++)
                s += fx_at(out, f, c, x, y) - truth;
        s /= FX_RGB * f->height;
        worst = fabs(s) > worst ? fabs(s) : worst;
    }
    return worst;
}

/* ---- two constant regions, hand-built: every output predicted exactly ---- */

static void build_regions(struct mcs_frame *f, uint32_t w, uint32_t h)
{
    fx_frame_init(f, w, h);
    struct fx_rng r = {SEED};
    for (uint32_t y = 0; y < h; y++) {
        for (uint32_t x = 0; x < w; x++) {
            const bool b = region_b(x, w);
            const double m = (b ? MEAN_B : MEAN_A) * (1.0 + JITTER * (fx_uniform(&r) - 0.5));
            const double v = (b ? VAR_B : VAR_A) * (1.0 + VAR_JITTER * (fx_uniform(&r) - 0.5));
            struct fx_pixel p = fx_pixel_gray(FX_SPP, m, v);
            fx_set_pixel(f, x, y, &p);
        }
    }
}

/* Σ e·a / Σ e over the same-region, clamp-to-edge window of (x, y) for a frame-sized planar
 * array a: what a filter pass must compute when every same-region pair passes and every cross
 * pair fails (§3.2, §4.4, §5.4); a = the image for the mean pass, s² for pass U. */
static double predict(const struct mcs_frame *f, const float *a, uint32_t x, uint32_t y, int c)
{
    double s = 0.0, wsum = 0.0;
    for (int dy = -R; dy <= R; dy++) {
        for (int dx = -R; dx <= R; dx++) {
            if (dx * dx + dy * dy > R * R)
                continue;
            const int cx = clampi((int)x + dx, 0, (int)f->width - 1);
            const int cy = clampi((int)y + dy, 0, (int)f->height - 1);
            if (region_b((uint32_t)cx, f->width) != region_b(x, f->width))
                continue;
            const double e = exp(-(dx * dx + dy * dy) / SIGMA_S2);
            s += e * fx_at(a, f, c, (uint32_t)cx, (uint32_t)cy);
            wsum += e;
        }
    }
    return s / wsum;
}

static void test_regions_exact(void **state)
{
    (void)state;
    struct mcs_frame f;
    build_regions(&f, W, H);
    double *want = malloc(sizeof *want * FX_RGB * W * H);
    double *want_var = malloc(sizeof *want_var * FX_RGB * W * H);
    assert_non_null(want);
    assert_non_null(want_var);
    for (int c = 0; c < FX_RGB; c++) {
        for (uint32_t y = 0; y < H; y++) {
            for (uint32_t x = 0; x < W; x++) {
                want[(size_t)c * W * H + y * W + x] = predict(&f, f.rgb, x, y, c);
                want_var[(size_t)c * W * H + y * W + x] =
                    predict(&f, f.plane[0][MCS_STAT_M2], x, y, c);
            }
        }
    }
    for (int v = MCS_VARIANT_NOISY + 1; v < MCS_VARIANT_COUNT; v++) {
        struct fx_out o;
        fx_run(&f, (enum mcs_variant)v, true, &o);
        double worst = 0.0, worst_var = 0.0;
        for (int c = 0; c < FX_RGB; c++) {
            for (uint32_t y = 0; y < H; y++) {
                for (uint32_t x = 0; x < W; x++) {
                    const double p = want[(size_t)c * W * H + y * W + x];
                    const double e = fabs(fx_at(o.rgb, &f, c, x, y) - p) / p;
                    worst = e > worst ? e : worst;
                    const double vt = want_var[(size_t)c * W * H + y * W + x];
                    const double ev = fabs(fx_at(o.var, &f, c, x, y) - vt) / vt;
                    worst_var = ev > worst_var ? ev : worst_var;
                }
            }
        }
        printf("  %-8s max rel. error image %.2e, variance %.2e\n",
               mcs_variant_name((enum mcs_variant)v), worst, worst_var);
        assert_true(worst < TOL_EXACT);
        assert_true(worst_var < TOL_EXACT);
        assert_int_equal(o.counts.nonfinite, 0);
        assert_int_equal(o.counts.unfiltered, 0);
        fx_out_free(&o);
    }
    /* noisy: the image itself */
    struct fx_out o;
    fx_run(&f, MCS_VARIANT_NOISY, false, &o);
    assert_memory_equal(o.rgb, f.rgb, sizeof(float) * FX_RGB * W * H);
    fx_out_free(&o);
    free(want);
    free(want_var);
    mcs_frame_fini(&f);
}

/* ---- two regions from samples: no averaging across, noise reduced by Σw²/(Σw)² ---- */

static void sample_regions(const void *ctx, uint32_t x, uint32_t y, uint32_t k, struct fx_rng *r,
                           struct mcs_sample *s)
{
    const uint32_t w = *(const uint32_t *)ctx;
    (void)y;
    (void)k;
    const bool b = region_b(x, w);
    for (int c = 0; c < FX_RGB; c++)
        s->rgb[c] = b ? 8.0 * fx_uniform(r) : 0.5 + fx_uniform(r);
    s->u = fx_uniform(r);
    s->v = fx_uniform(r);
}

/* Σw²/(Σw)² of pixel (x, y) with its same-region window, weights merged per source pixel
 * (clamped taps read the same pixel): the variance factor of a weighted mean. */
static double noise_factor(uint32_t x, uint32_t y, uint32_t w, uint32_t h, double *agg)
{
    memset(agg, 0, sizeof *agg * w * h);
    double wsum = 0.0;
    for (int dy = -R; dy <= R; dy++) {
        for (int dx = -R; dx <= R; dx++) {
            if (dx * dx + dy * dy > R * R)
                continue;
            const int cx = clampi((int)x + dx, 0, (int)w - 1);
            const int cy = clampi((int)y + dy, 0, (int)h - 1);
            if (region_b((uint32_t)cx, w) != region_b(x, w))
                continue;
            const double e = exp(-(dx * dx + dy * dy) / SIGMA_S2);
            agg[(size_t)cy * w + cx] += e;
            wsum += e;
        }
    }
    double s2 = 0.0;
    for (size_t i = 0; i < (size_t)w * h; i++)
        s2 += agg[i] * agg[i];
    return s2 / (wsum * wsum);
}

static void test_regions_sampled(void **state)
{
    (void)state;
    const uint32_t w = 2 * W, h = W;
    struct mcs_frame f;
    fx_frame_sampled(&f, w, h, NULL, FX_SPP, sample_regions, &w, 1.0, SEED);
    double *agg = malloc(sizeof *agg * w * h);
    double *factor = malloc(sizeof *factor * w * h);
    assert_non_null(agg);
    assert_non_null(factor);
    for (uint32_t y = 0; y < h; y++)
        for (uint32_t x = 0; x < w; x++)
            factor[(size_t)y * w + x] = noise_factor(x, y, w, h, agg);
    const enum mcs_variant vs[] = {MCS_VARIANT_M,      MCS_VARIANT_MC,   MCS_VARIANT_MCL,
                                   MCS_VARIANT_STATMC, MCS_VARIANT_MOON, MCS_VARIANT_MT3_JB};
    for (size_t q = 0; q < sizeof vs / sizeof vs[0]; q++) {
        struct fx_out o;
        fx_run(&f, vs[q], false, &o);
        double err2[2] = {0, 0}, pred2[2] = {0, 0}, noisy2[2] = {0, 0};
        for (int c = 0; c < FX_RGB; c++) {
            for (uint32_t y = 0; y < h; y++) {
                for (uint32_t x = 0; x < w; x++) {
                    const int b = region_b(x, w);
                    const double mu = b ? MEAN_B : MEAN_A, var = b ? VAR_B : VAR_A;
                    const double e = fx_at(o.rgb, &f, c, x, y) - mu;
                    const double en = fx_at(f.rgb, &f, c, x, y) - mu;
                    err2[b] += e * e;
                    noisy2[b] += en * en;
                    pred2[b] += var / FX_SPP * factor[(size_t)y * w + x];
                }
            }
        }
        const double half = FX_RGB * w * h / 2;
        for (int b = 0; b < 2; b++) {
            const double ratio = err2[b] / pred2[b];
            const double bias = column_bias(&f, o.rgb, b ? MEAN_B : MEAN_A, b != 0);
            printf("  %-7s region %c: MSE noisy %.3e denoised %.3e, predicted %.3e "
                   "(ratio %.2f), largest column bias %.4f\n",
                   mcs_variant_name(vs[q]), 'A' + b, noisy2[b] / half, err2[b] / half,
                   pred2[b] / half, ratio, bias);
            /* No averaging across the boundary (a share p of the other region biases the
             * columns beside it by 3p) ... */
            assert_true(bias < (b ? 0.05 : 0.01));
            /* ... and the noise falls by the factor its weights predict. Not quite: the
             * tests reject some same-region pairs, and those they keep are biased towards the
             * centre's own error (an outlying centre rejects the far side). Measured: ×1.0-1.6
             * for the Welch variants, ≈ ×2.2 with LEV (s²_LEV < s² under noise, §12), ≈ ×4.4
             * for Moon's one-sided interval at 93 % acceptance. */
            const double most = vs[q] == MCS_VARIANT_MOON ? 6.0 : 3.0;
            assert_true(ratio > 0.7 && ratio < most);
        }
        fx_out_free(&o);
    }
    free(agg);
    free(factor);
    mcs_frame_fini(&f);
}

/* ---- a step edge in radiance: preserved by every variant ---- */

static void sample_step(const void *ctx, uint32_t x, uint32_t y, uint32_t k, struct fx_rng *r,
                        struct mcs_sample *s)
{
    (void)ctx;
    (void)y;
    (void)k;
    const double lo = x < W / 2 ? 0.5 : 1.0; /* means 1 and 1.5, the same variance */
    for (int c = 0; c < FX_RGB; c++)
        s->rgb[c] = lo + fx_uniform(r);
    s->u = fx_uniform(r);
    s->v = fx_uniform(r);
}

static void test_step_edge(void **state)
{
    (void)state;
    struct mcs_frame f;
    fx_frame_sampled(&f, W, H, NULL, FX_SPP, sample_step, NULL, 1.0, SEED + 1);
    for (int v = MCS_VARIANT_NOISY + 1; v < MCS_VARIANT_COUNT; v++) {
        struct fx_out o;
        fx_run(&f, (enum mcs_variant)v, false, &o);
        const double bias_l = column_bias(&f, o.rgb, 1.0, false);
        const double bias_r = column_bias(&f, o.rgb, 1.5, true);
        const uint32_t ym = H / 2;
        printf("  %-8s edge profile x=%d..%d: %.3f %.3f | %.3f %.3f, column bias %.4f %.4f\n",
               mcs_variant_name((enum mcs_variant)v), W / 2 - 2, W / 2 + 1,
               fx_at(o.rgb, &f, 0, W / 2 - 2, ym), fx_at(o.rgb, &f, 0, W / 2 - 1, ym),
               fx_at(o.rgb, &f, 0, W / 2, ym), fx_at(o.rgb, &f, 0, W / 2 + 1, ym), bias_l, bias_r);
        /* A blurred edge biases the columns beside it by 0.5 × the other side's share. */
        assert_true(bias_l < 0.005 && bias_r < 0.005);
        fx_out_free(&o);
    }
    mcs_frame_fini(&f);
}

/* ---- a linear ramp inside every pixel: LEV removes its variance (§4.1) ---- */

#define RAMP_SLOPE   1.0  /* radiance change across one pixel in u */
#define RAMP_CHECKER 0.04 /* ± mean offset of a checkerboard of pixels */
#define RAMP_SPP     128

static int checker(uint32_t x, uint32_t y)
{
    return ((x + y) & 1) ? 1 : -1;
}

static void sample_ramp(const void *ctx, uint32_t x, uint32_t y, uint32_t k, struct fx_rng *r,
                        struct mcs_sample *s)
{
    (void)ctx;
    (void)k;
    s->u = fx_uniform(r);
    s->v = fx_uniform(r);
    for (int c = 0; c < FX_RGB; c++)
        s->rgb[c] = 1.0 + RAMP_CHECKER * checker(x, y) + RAMP_SLOPE * (s->u - 0.5);
}

static double checker_contrast(const struct mcs_frame *f, const float *img)
{
    double s[2] = {0, 0};
    for (uint32_t y = 0; y < f->height; y++)
        for (uint32_t x = 0; x < f->width; x++)
            s[checker(x, y) > 0] += fx_at(img, f, 1, x, y);
    return (s[1] - s[0]) / (f->width * f->height / 2) / (2.0 * RAMP_CHECKER);
}

static void test_lev_ramp(void **state)
{
    (void)state;
    struct mcs_frame f;
    fx_frame_sampled(&f, W, H, NULL, RAMP_SPP, sample_ramp, NULL, 1.0, SEED + 2);
    /* The within-pixel variance is the ramp's s² = slope²/12; LEV leaves little of it. */
    double s2 = 0.0, lev = 0.0;
    for (uint32_t i = 0; i < W * H; i++) {
        struct mcs_moments m;
        struct mcs_derived d;
        mcs_frame_moments(&f, i, 0, 1, &m);
        mcs_moments_derive(f.n[i], &m, 1, &d);
        s2 += m.var;
        lev += d.var_lev;
    }
    const double scale2 = f.scale * f.scale;
    printf("  mean s² %.4f (slope²/12 = %.4f), mean s²_LEV %.5f\n", s2 / (W * H) * scale2,
           RAMP_SLOPE * RAMP_SLOPE / 12.0, lev / (W * H) * scale2);
    assert_true(lev < 0.1 * s2);
    /* MC's test sees the ramp's variance as noise and averages the checkerboard away; MCL's
     * LEV-corrected test sees it is not noise and keeps it. */
    struct fx_out mc, mcl;
    fx_run(&f, MCS_VARIANT_MC, false, &mc);
    fx_run(&f, MCS_VARIANT_MCL, false, &mcl);
    const double c_noisy = checker_contrast(&f, f.rgb), c_mc = checker_contrast(&f, mc.rgb);
    const double c_mcl = checker_contrast(&f, mcl.rgb);
    printf("  checkerboard contrast kept: noisy %.3f, MC %.3f, MCL %.3f\n", c_noisy, c_mc, c_mcl);
    assert_true(c_mc < 0.3);
    assert_true(c_mcl > 0.6);
    fx_out_free(&mc);
    fx_out_free(&mcl);
    mcs_frame_fini(&f);
}

/* ---- fireflies ---- */

#define FIREFLY_X      (W / 2)
#define FIREFLY_Y      (H / 2)
#define FIREFLY_LIGHT  100.0  /* a genuinely bright pixel: every sample near 100 */
#define FIREFLY_SAMPLE 1000.0 /* a firefly: one sample of 1000 among background samples */

struct firefly {
    int kind; /* FF_NONE, FF_LIGHT (every sample bright), FF_SAMPLE (one outlier sample) */
};
enum { FF_NONE = 0, FF_LIGHT, FF_SAMPLE };

static void sample_firefly(const void *ctx, uint32_t x, uint32_t y, uint32_t k, struct fx_rng *r,
                           struct mcs_sample *s)
{
    const struct firefly *ff = ctx;
    const bool at = x == FIREFLY_X && y == FIREFLY_Y;
    for (int c = 0; c < FX_RGB; c++) {
        double v = 0.5 + fx_uniform(r);
        if (at && ff->kind == FF_LIGHT)
            v += FIREFLY_LIGHT;
        else if (at && ff->kind == FF_SAMPLE && k == 0)
            v = FIREFLY_SAMPLE;
        s->rgb[c] = v;
    }
    s->u = fx_uniform(r);
    s->v = fx_uniform(r);
}

/* Largest |a − b| over every pixel but the firefly's (channel 0). */
static double change_elsewhere(const struct mcs_frame *f, const float *a, const float *b)
{
    double worst = 0.0;
    for (uint32_t y = 0; y < f->height; y++)
        for (uint32_t x = 0; x < f->width; x++)
            if (x != FIREFLY_X || y != FIREFLY_Y) {
                const double d = fabs(fx_at(a, f, 0, x, y) - fx_at(b, f, 0, x, y));
                worst = d > worst ? d : worst;
            }
    return worst;
}

static void test_firefly(void **state)
{
    (void)state;
    const enum mcs_variant vs[] = {MCS_VARIANT_MCL, MCS_VARIANT_STATMC, MCS_VARIANT_MOON};
    struct mcs_frame f0, f;
    const struct firefly none = {FF_NONE};
    fx_frame_sampled(&f0, W, H, NULL, FX_SPP, sample_firefly, &none, 1.0, SEED + 3);
    for (int kind = FF_LIGHT; kind <= FF_SAMPLE; kind++) {
        const struct firefly ff = {kind};
        fx_frame_sampled(&f, W, H, NULL, FX_SPP, sample_firefly, &ff, 1.0, SEED + 3);
        const double noisy = fx_at(f.rgb, &f, 0, FIREFLY_X, FIREFLY_Y);
        for (size_t q = 0; q < sizeof vs / sizeof vs[0]; q++) {
            struct fx_out o, o0;
            fx_run(&f, vs[q], false, &o);
            fx_run(&f0, vs[q], false, &o0);
            /* Every other pixel, against the same frame without the firefly (whose pixel
             * is then an ordinary neighbour of weight ≤ 1/Σw ≈ 1/300: ≲ 0.005 of change). */
            const double moved = change_elsewhere(&f, o.rgb, o0.rgb);
            const double at = fx_at(o.rgb, &f, 0, FIREFLY_X, FIREFLY_Y);
            printf("  %-7s %s: noisy %.3f -> %.4f, largest change elsewhere %.4f\n",
                   mcs_variant_name(vs[q]),
                   kind == FF_LIGHT ? "bright pixel      " : "one-sample firefly", noisy, at,
                   moved);
            if (kind == FF_LIGHT) {
                /* Real signal: every neighbour rejects it and it rejects them. It stays
                 * exactly where it is and nothing spreads. */
                mcs_assert_close(at, noisy, 1e-6, noisy, "bright pixel kept");
                assert_true(moved < 0.01);
            } else {
                /* One outlier inflates its own s² so much that Δ/sqrt(T) ≈ 1/t < 1 in every
                 * transform (DENOISE.md): the tests accept it, it is averaged away, and each
                 * neighbour takes only its weight share (≤ 1/Σw) of the excess. */
                assert_true(at < 0.1 * noisy);
                assert_true(moved < (noisy - MEAN_A) / 150.0);
            }
            fx_out_free(&o);
            fx_out_free(&o0);
        }
        mcs_frame_fini(&f);
    }
    mcs_frame_fini(&f0);
}

/* ---- the JB choice of the variance test, and one weight for every sum (§4.2, §4.4) ---- */

static void build_jb(struct mcs_frame *f, bool identity_normal)
{
    /* Region variances differ 16× untransformed but only 1.09× at λ = 0.25 (means 1 and 6):
     * the Bonett test rejects the pair at λ = 1 and accepts it at λ = 0.25. */
    fx_frame_init(f, W, H);
    const int k1 = mcs_layout_find_lambda(&f->layout, 1.0);
    const int kq = mcs_layout_find_lambda(&f->layout, 0.25);
    for (uint32_t y = 0; y < H; y++) {
        for (uint32_t x = 0; x < W; x++) {
            const bool b = region_b(x, W);
            struct fx_pixel p = fx_pixel_gray(FX_SPP, b ? 6.0 : 1.0, b ? 16 * VAR_A : VAR_A);
            fx_set_pixel(f, x, y, &p);
            /* Heavy tails (K = 6, JB = n/6·9/4 per channel) in the transform not chosen. */
            const int heavy = identity_normal ? kq : k1;
            for (int c = 0; c < FX_RGB; c++)
                fx_plane(f, (uint32_t)heavy, MCS_STAT_M4, c)[y * W + x] = 6.0f;
        }
    }
}

static void test_jb_choice(void **state)
{
    (void)state;
    for (int identity_normal = 0; identity_normal <= 1; identity_normal++) {
        struct mcs_frame f;
        build_jb(&f, identity_normal != 0);
        struct fx_out o;
        fx_run(&f, MCS_VARIANT_MC, true, &o);
        const double v = fx_at(o.var, &f, 0, W / 2 - 1, H / 2);
        printf("  JB prefers λ=%s: denoised variance beside the boundary %.4f (own %.4f)\n",
               identity_normal ? "1" : "0.25", v, VAR_A);
        if (identity_normal)
            mcs_assert_close(v, VAR_A, 1e-5, VAR_A, "λ* = 1 rejects the other region");
        else
            assert_true(v > 2.0 * VAR_A); /* λ* = 0.25 accepts it, and w' sums λ = 1 too */
        fx_out_free(&o);
        mcs_frame_fini(&f);
    }
}

/* ---- passes U and L fused into one sweep: the bits of the two sweeps ---- */

/* Pack f for v with the result-EXR variance, work planes zeroed (both copies alike). */
static void pack_zeroed(const struct mcs_frame *f, enum mcs_variant v, struct mcs_denoise_packed *pk)
{
    const struct mcs_denoise_opts opts = {.variance_out = true};
    assert_int_equal(mcs_denoise_pack(f, v, &opts, pk), MCS_OK);
    const size_t at = (size_t)pk->plan.ninput * pk->geom.plane_stride;
    const size_t n = (size_t)(pk->plan.nplanes - pk->plan.ninput) * pk->geom.plane_stride;
    memset(pk->data + at, 0, n * sizeof *pk->data);
}

static void test_fused_passes(void **state)
{
    (void)state;
    struct mcs_frame f;
    fx_frame_sampled(&f, W, H, NULL, FX_SPP, sample_step, NULL, 1.0, SEED + 4);
    static const enum mcs_variant vs[] = {MCS_VARIANT_MCL, MCS_VARIANT_ASM_MCL, MCS_VARIANT_MT1,
                                          MCS_VARIANT_MT5_JB};
    for (size_t i = 0; i < sizeof vs / sizeof vs[0]; i++) {
        struct mcs_denoise_packed a, b;
        pack_zeroed(&f, vs[i], &a);
        pack_zeroed(&f, vs[i], &b);
        assert_int_equal(a.plan.pass[0].kind, MCS_DENOISE_PASS_VAR_U);
        assert_true(mcs_denoise_plan_fusable(&a.plan, 0));
        assert_false(mcs_denoise_plan_fusable(&a.plan, 1)); /* L, then the discriminator */
        for (uint32_t q = 0; q < 2; q++)
            assert_int_equal(mcs_denoise_ref_pass(&a, &a.plan.pass[q], 0, 0, W, H), MCS_OK);
        assert_int_equal(mcs_denoise_ref_pass_fused(&b, 0, 0, 0, W, H), MCS_OK);
        assert_int_equal(mcs_denoise_ref_pass_fused(&b, 1, 0, 0, W, H), MCS_ERR_INVALID_ARGUMENT);
        const size_t at = (size_t)a.plan.ninput * a.geom.plane_stride;
        const size_t n = (size_t)(a.plan.nplanes - a.plan.ninput) * a.geom.plane_stride;
        assert_memory_equal(a.data + at, b.data + at, n * sizeof *a.data);
        printf("  %s: U and L fused, %zu work values bit for bit\n", mcs_variant_name(vs[i]), n);
        /* The budget's plan is pass U alone: nothing to fuse. */
        if (vs[i] == MCS_VARIANT_ASM_MCL) {
            assert_int_equal(mcs_denoise_plan_variance_only(&a.plan), MCS_OK);
            assert_false(mcs_denoise_plan_fusable(&a.plan, 0));
        }
        mcs_denoise_packed_fini(&a);
        mcs_denoise_packed_fini(&b);
    }
    /* Without the result-EXR variance MCL has no pass U: L is first and stays alone. */
    struct mcs_denoise_plan p;
    assert_int_equal(mcs_denoise_plan_init(MCS_VARIANT_MCL, &f.layout, NULL, &p), MCS_OK);
    assert_false(mcs_denoise_plan_fusable(&p, 0));
    assert_false(mcs_denoise_plan_fusable(NULL, 0));
    mcs_frame_fini(&f);
}

/* ---- zero variance: exact rules, no epsilon (§4.3, §9, §12.1) ---- */

static void test_zero_variance(void **state)
{
    (void)state;
    struct mcs_frame f;
    fx_frame_init(&f, W, H);
    /* Three bands: constant 1.01 (M2 = 0), constant 1 (M2 = 0), noisy with mean 1. The
     * first band is beyond the radius from the third. An epsilon anywhere in the zero-variance
     * rule (like the 2024 kernel's disabled "+0.01" on M2) would merge the first two. */
    for (uint32_t y = 0; y < H; y++) {
        for (uint32_t x = 0; x < W; x++) {
            const int band = (int)(x * 3 / W);
            struct fx_pixel p =
                fx_pixel_gray(FX_SPP, band == 0 ? ZERO_GAP : 1.0, band == 2 ? VAR_A : 0.0);
            fx_set_pixel(&f, x, y, &p);
        }
    }
    const enum mcs_variant vs[] = {MCS_VARIANT_MC, MCS_VARIANT_MCL, MCS_VARIANT_ASM_MCL};
    for (size_t q = 0; q < sizeof vs / sizeof vs[0]; q++) {
        struct fx_out o;
        fx_run(&f, vs[q], true, &o);
        for (uint32_t y = 0; y < H; y++) {
            for (uint32_t x = 0; x < W; x++) {
                const int band = (int)(x * 3 / W);
                const float v = fx_at(o.var, &f, 0, x, y);
                if (band < 2) {
                    /* Constant pixels: the mean test accepts only equal means (so the two
                     * constants never mix: mixing would move the pixels beside the cut by ≥ 2.5e-5;
                     * float sums of ~700 taps round by ≈ 1e-6) and zero variances stay exactly
                     * zero. */
                    mcs_assert_close(fx_at(o.rgb, &f, 0, x, y), fx_at(f.rgb, &f, 0, x, y), 4e-6,
                                     1.0, "constant");
                    assert_true(v == 0.0f);
                } else {
                    /* One zero variance rejects: the noisy band's variance is untouched. */
                    mcs_assert_close(v, VAR_A, 1e-5, VAR_A, "noisy band variance");
                }
            }
        }
        fx_out_free(&o);
    }
    mcs_frame_fini(&f);
}

/* ---- scale invariance (DESIGN.md) ---- */

static void sample_scene(const void *ctx, uint32_t x, uint32_t y, uint32_t k, struct fx_rng *r,
                         struct mcs_sample *s)
{
    (void)ctx;
    (void)k;
    s->u = fx_uniform(r);
    s->v = fx_uniform(r);
    const double base = x < W / 3 ? 0.2 : (y < H / 2 ? 1.0 : 3.0);
    for (int c = 0; c < FX_RGB; c++) {
        const double e = fx_uniform(r);
        s->rgb[c] = base * (0.5 + e * e * 2.0) + 0.3 * (s->u - 0.5) * (c + 1);
        if (s->rgb[c] < 0.0)
            s->rgb[c] = 0.0;
    }
}

static double max_rel_diff(const float *a, const float *b, double k, size_t n)
{
    double worst = 0.0, ref = 0.0;
    for (size_t i = 0; i < n; i++)
        ref = fabs(b[i]) > ref ? fabs(b[i]) : ref;
    for (size_t i = 0; i < n; i++) {
        const double d = fabs(a[i] / k - b[i]) / (fabs(b[i]) + FLT_EPSILON * ref);
        worst = d > worst ? d : worst;
    }
    return worst;
}

static void test_scale_invariance(void **state)
{
    (void)state;
    const double ks[] = {1e-10, 1e10};
    const enum mcs_variant vs[] = {MCS_VARIANT_MC, MCS_VARIANT_STATMC, MCS_VARIANT_MOON,
                                   MCS_VARIANT_MT5_JB, MCS_VARIANT_ASM_MCL};
    const size_t n = (size_t)FX_RGB * W * H;
    struct mcs_frame f1;
    fx_frame_sampled(&f1, W, H, NULL, FX_SPP, sample_scene, NULL, 1.0, SEED + 4);
    for (size_t q = 0; q < sizeof vs / sizeof vs[0]; q++) {
        struct fx_out o1;
        fx_run(&f1, vs[q], true, &o1);
        for (size_t s = 0; s < sizeof ks / sizeof ks[0]; s++) {
            struct mcs_frame fk;
            fx_frame_sampled(&fk, W, H, NULL, FX_SPP, sample_scene, NULL, ks[s], SEED + 4);
            struct fx_out ok;
            fx_run(&fk, vs[q], true, &ok);
            const double di = max_rel_diff(ok.rgb, o1.rgb, ks[s], n);
            const double dv = max_rel_diff(ok.var, o1.var, ks[s] * ks[s], n);
            printf("  %-7s ×%g: max rel. difference image %.1e, variance %.1e\n",
                   mcs_variant_name(vs[q]), ks[s], di, dv);
            assert_true(di < 1e-5);
            assert_true(dv < 1e-5);
            fx_out_free(&ok);
            mcs_frame_fini(&fk);
        }
        fx_out_free(&o1);
    }
    mcs_frame_fini(&f1);
}

/* The frame scale left at 1: the packed values themselves are 1e-10 or 1e10 times larger,
 * so any absolute epsilon in a decision would show. */
static void test_scale_invariance_unscaled(void **state)
{
    (void)state;
    const double ks[] = {1.0, 1e-10, 1e10};
    const enum mcs_variant vs[] = {MCS_VARIANT_M, MCS_VARIANT_MC, MCS_VARIANT_ASM_MCL};
    const size_t n = (size_t)FX_RGB * W * H;
    struct mcs_frame f[3];
    for (size_t s = 0; s < 3; s++) {
        fx_frame_init(&f[s], W, H);
        struct fx_rng r = {SEED + 5};
        for (uint32_t y = 0; y < H; y++) {
            for (uint32_t x = 0; x < W; x++) {
                const double m = (x < W / 2 ? 1.0 : 2.0) * (1.0 + 0.1 * fx_uniform(&r));
                struct fx_pixel p = fx_pixel_gray(FX_SPP, m * ks[s], VAR_A * ks[s] * ks[s]);
                p.skew = 0.5;
                p.kurt = 4.0 + fx_uniform(&r);
                p.cx = 0.01 * ks[s];
                fx_set_pixel(&f[s], x, y, &p);
            }
        }
    }
    for (size_t q = 0; q < sizeof vs / sizeof vs[0]; q++) {
        struct fx_out o[3];
        for (size_t s = 0; s < 3; s++)
            fx_run(&f[s], vs[q], true, &o[s]);
        for (size_t s = 1; s < 3; s++) {
            const double di = max_rel_diff(o[s].rgb, o[0].rgb, ks[s], n);
            const double dv = max_rel_diff(o[s].var, o[0].var, ks[s] * ks[s], n);
            printf("  %-7s ×%g (scale 1): max rel. difference image %.1e, variance %.1e\n",
                   mcs_variant_name(vs[q]), ks[s], di, dv);
            assert_true(di < 1e-4);
            assert_true(dv < 1e-4);
        }
        for (size_t s = 0; s < 3; s++)
            fx_out_free(&o[s]);
    }
    for (size_t s = 0; s < 3; s++)
        mcs_frame_fini(&f[s]);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_regions_exact),
        cmocka_unit_test(test_regions_sampled),
        cmocka_unit_test(test_step_edge),
        cmocka_unit_test(test_lev_ramp),
        cmocka_unit_test(test_firefly),
        cmocka_unit_test(test_jb_choice),
        cmocka_unit_test(test_fused_passes),
        cmocka_unit_test(test_zero_variance),
        cmocka_unit_test(test_scale_invariance),
        cmocka_unit_test(test_scale_invariance_unscaled),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
