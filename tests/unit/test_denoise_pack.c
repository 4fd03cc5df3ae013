/*
 * test_denoise_pack: the packed format and the machinery around the filter (lib/mcs_denoise.h):
 * the weight exponential, every variant's pipeline, the packed values against the one
 * finalize (mcs_moments_derive), clamp-to-edge padding, sanitisation of non-finite input,
 * n = 0/1/2 pixels, tiles equal to the whole frame bit for bit, and the adaptive variants
 * equal to their twins with uniform n.
 */
#include <float.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "denoise_fixture.h"
#include "mcs_tdist.h"

#define W           48 /* px */
#define H           40
#define TILE_W      23 /* odd tile sizes: tiles cut blocks and rows anywhere */
#define TILE_H      17
#define VAR_BG      1.0
#define MEAN_BG     0.1 /* within its own confidence interval of 0: a zeroed neighbour would pass */
#define SEED        777u
#define TOL_BG      1e-5 /* relative: rounding of a window sum, far below one stray neighbour */
#define EXP_SAMPLES 200000
#define OWN_LO      1.0 /* test_own_layouts: region means and per-sample variances */
#define OWN_HI      4.0
#define OWN_VAR_LO  (1.0 / 12.0)
#define OWN_VAR_HI  (64.0 / 12.0)
#define OWN_JITTER  0.1 /* relative spread of the pixels' means: ±5 %, about ±1 standard error */
#define OWN_TOL                                                                                    \
    0.03 /* relative: what a denoised pixel may miss the region's mean by (Moon's centre-only      \
            interval keeps a far-off centre near its own mean) */
#define OWN_GAIN        5.0 /* the denoised mean error is this many times below the noisy one */
#define RGB_PLANES      3   /* planes of an RGB role */
#define CAP_WINDOW_PX   9   /* the guard cap window of pack: 3x3 pixels */
#define CAP_WINDOW_RANK 5   /* its ascending rank that floors a cap: the 4th largest of nine */

#define GUARD_LOG_RATIO_VAR 4.0 /* (n−1)·Var(ln s²_i − ln s²_j) of normal data (pack's c(n)) */
#define MAX_INPUT_PLANES    256 /* more than any plan packs (mt5: 126) */

static void test_expf(void **state)
{
    (void)state;
    assert_true(mcs_denoise_expf(0.0f) == 1.0f);
    assert_true(mcs_denoise_expf(MCS_DENOISE_EXP_FLOOR - 1.0f) == 0.0f);
    assert_true(mcs_denoise_expf(-1e30f) == 0.0f);
    double worst = 0.0;
    for (int i = 0; i <= EXP_SAMPLES; i++) {
        const float x = MCS_DENOISE_EXP_FLOOR * (float)i / EXP_SAMPLES;
        const double want = exp((double)x);
        const double e = fabs(mcs_denoise_expf(x) - want) / want;
        worst = e > worst ? e : worst;
    }
    printf("  max relative error of mcs_denoise_expf on [%g, 0]: %.2e (%.2f ulp)\n",
           MCS_DENOISE_EXP_FLOOR, worst, worst / FLT_EPSILON);
    assert_true(worst < 2.0 * FLT_EPSILON);
}

/* Every plane a pass names exists; inputs are read-only, outputs are work planes. */
static void check_pass_planes(const struct mcs_denoise_plan *p, const struct mcs_denoise_pass *ps)
{
    const int32_t in = (int32_t)p->ninput, all = (int32_t)p->nplanes;
    for (uint32_t k = 0; k < ps->ntests; k++) {
        if (ps->kind == MCS_DENOISE_PASS_DISC) {
            assert_true(ps->s2t[k] >= 0 && ps->s2t[k] + 2 < in);
            assert_true(ps->disc[k] >= in && ps->disc[k] + 2 < all);
            assert_true(ps->vden[k] < 0 || (ps->vden[k] >= in && ps->vden[k] + 2 < all));
            continue;
        }
        assert_true(ps->value[k] >= 0 && ps->value[k] + 2 < all);
        assert_true(ps->thresh[k] >= 0 && ps->thresh[k] + 2 < all);
        assert_true(ps->select == MCS_DENOISE_SELECT_ALL || ps->jb[k] >= 0);
    }
    for (uint32_t q = 0; q < ps->naccum; q++) {
        assert_true(ps->accum_src[q] >= 0 && ps->accum_src[q] < in);
        assert_true(ps->accum_dst[q] >= in && ps->accum_dst[q] < all);
    }
}

static void test_plans(void **state)
{
    (void)state;
    struct mcs_layout l;
    fx_layout(&l);
    for (int v = 0; v < MCS_VARIANT_COUNT; v++) {
        struct mcs_denoise_plan p;
        assert_int_equal(mcs_denoise_plan_init((enum mcs_variant)v, &l, NULL, &p), MCS_OK);
        for (uint32_t q = 0; q < p.npasses; q++)
            check_pass_planes(&p, &p.pass[q]);
        printf("  %-8s passes %u (U %d, L %d), halo %2u, planes %2u in + %2u work\n",
               mcs_variant_name((enum mcs_variant)v), p.npasses, p.pass_u, p.pass_l, p.halo,
               p.ninput, p.nplanes - p.ninput);
    }
    struct mcs_denoise_plan p;
    assert_int_equal(mcs_denoise_plan_init(MCS_VARIANT_MCL, &l, NULL, &p), MCS_OK);
    assert_true(p.pass_l && !p.pass_u && p.npasses == 3 && p.halo == 2 * MCS_DENOISE_RADIUS);
    assert_int_equal(mcs_denoise_plan_init(MCS_VARIANT_ASM_MCL, &l, NULL, &p), MCS_OK);
    assert_true(p.pass_l && p.pass_u && p.adaptive && p.var_denoised && p.npasses == 4);
    assert_int_equal(mcs_denoise_plan_init(MCS_VARIANT_MC, &l, NULL, &p), MCS_OK);
    assert_true(p.pass_u && !p.pass_l && p.var_denoised);
    assert_int_equal(mcs_denoise_plan_init(MCS_VARIANT_M, &l, NULL, &p), MCS_OK);
    assert_true(!p.pass_u && !p.pass_l && p.npasses == 2 && p.halo == MCS_DENOISE_RADIUS);
    assert_int_equal(mcs_denoise_plan_init(MCS_VARIANT_MT3_JB, &l, NULL, &p), MCS_OK);
    assert_int_equal(p.pass[p.npasses - 1].select, MCS_DENOISE_SELECT_JB);
    assert_int_equal(mcs_denoise_plan_init(MCS_VARIANT_MOON, &l, NULL, &p), MCS_OK);
    assert_true(p.pass[p.npasses - 1].nb == 0.0f);
    assert_int_equal(mcs_denoise_plan_init(MCS_VARIANT_NOISY, &l, NULL, &p), MCS_OK);
    assert_int_equal(p.npasses, 0);
    /* A layout that lacks what the variant needs is refused. */
    struct mcs_layout small;
    assert_int_equal(mcs_layout_for_variant(MCS_VARIANT_M, MCS_FEATURES_DEFAULT, &small), MCS_OK);
    assert_int_equal(mcs_denoise_plan_init(MCS_VARIANT_MCL, &small, NULL, &p), MCS_ERR_LAYOUT);
    assert_int_equal(mcs_denoise_plan_init(MCS_VARIANT_COUNT, &l, NULL, &p),
                     MCS_ERR_INVALID_ARGUMENT);
}

static float packed_at(const struct mcs_denoise_packed *pk, int32_t plane, int32_t x, int32_t y)
{
    return mcs_denoise_plane(pk, plane)[mcs_denoise_index(&pk->geom, x, y)];
}

static void check_close_f(float got, double want, const char *what)
{
    mcs_assert_close(got, want, 2.0 * FLT_EPSILON, fabs(want) + FLT_MIN, what);
}

/* Pixel (x, y)'s packed planes equal mcs_moments_derive's values, rounded once. */
static void check_pixel_terms(const struct mcs_frame *f, const struct mcs_denoise_packed *pk,
                              uint32_t x, uint32_t y)
{
    const struct mcs_denoise_plan *p = &pk->plan;
    const uint32_t i = y * f->width + x;
    for (uint32_t k = 0; k < p->ntests; k++) {
        double jb = 0.0;
        for (uint32_t c = 0; c < FX_RGB; c++) {
            struct mcs_moments m;
            struct mcs_derived d;
            mcs_frame_moments(f, i, p->transform[k], c, &m);
            mcs_moments_derive(f->n[i], &m, 1, &d);
            jb += d.jb;
            const int32_t o = (int32_t)c;
            check_close_f(packed_at(pk, p->plane[MCS_DENOISE_P_LNS2L][k] + o, x, y),
                          isfinite(d.ln_s2_lev) ? d.ln_s2_lev : MCS_DENOISE_LNS2_ZERO, "lnS2L");
            check_close_f(packed_at(pk, p->plane[MCS_DENOISE_P_LNS2][k] + o, x, y),
                          isfinite(d.ln_s2) ? d.ln_s2 : MCS_DENOISE_LNS2_ZERO, "lnS2");
            check_close_f(packed_at(pk, p->plane[MCS_DENOISE_P_Q][k] + o, x, y),
                          MCS_DENOISE_Z * MCS_DENOISE_Z * d.se2, "z²se²");
            check_close_f(packed_at(pk, p->plane[MCS_DENOISE_P_VARL][k] + o, x, y), d.var_lev,
                          "s²_LEV");
            check_close_f(packed_at(pk, p->plane[MCS_DENOISE_P_MVAL][k] + o, x, y), m.mean, "mean");
        }
        check_close_f(packed_at(pk, p->plane[MCS_DENOISE_P_JB][k], x, y), jb, "JB");
    }
    const double n = f->n[i];
    double t = 0.0;
    assert_int_equal(mcs_tdist_quantile(2.0 * n - 2.0, MCS_DENOISE_ALPHA_MEAN, &t), MCS_OK);
    check_close_f(packed_at(pk, p->plane[MCS_DENOISE_P_TN][0], x, y), t * t / n, "t²/n");
}

static void test_pack_values(void **state)
{
    (void)state;
    struct mcs_frame f;
    fx_frame_init(&f, W, H);
    struct fx_rng r = {SEED};
    for (uint32_t y = 0; y < H; y++) {
        for (uint32_t x = 0; x < W; x++) {
            struct fx_pixel p = fx_pixel_gray(8 + (uint32_t)(fx_next(&r) % 50),
                                              0.5 + fx_uniform(&r), 0.2 * fx_uniform(&r));
            p.skew = fx_uniform(&r) - 0.5;
            p.kurt = 2.0 + 3.0 * fx_uniform(&r);
            p.cx = 0.05 * (fx_uniform(&r) - 0.5);
            p.cy = 0.05 * (fx_uniform(&r) - 0.5);
            if (x == 3 && y == 4)
                p = fx_pixel_gray(16, 0.7, 0.0); /* zero variance → the lnS2 sentinel */
            fx_set_pixel(&f, x, y, &p);
        }
    }
    /* MT3-JB with pass U on request packs every role of the per-test list. */
    struct mcs_denoise_packed pk;
    const struct mcs_denoise_opts opts = {.variance_out = true};
    assert_int_equal(mcs_denoise_pack(&f, MCS_VARIANT_ASM_MCL, &opts, &pk), MCS_OK);
    for (uint32_t y = 0; y < H; y += 7)
        for (uint32_t x = 0; x < W; x += 5)
            check_pixel_terms(&f, &pk, x, y);
    check_pixel_terms(&f, &pk, 3, 4);
    const struct mcs_denoise_plan *p = &pk.plan;
    assert_true(packed_at(&pk, p->plane[MCS_DENOISE_P_LNS2][0], 3, 4) == MCS_DENOISE_LNS2_ZERO);
    /* Clamp-to-edge padding: every role, every side and corner. */
    const int32_t pad = (int32_t)pk.geom.pad, xo = (int32_t)pk.geom.xoff;
    const int32_t right = (int32_t)(pk.geom.pitch - pk.geom.xoff) - 1;
    for (uint32_t q = 0; q < p->ninput; q++) {
        const int32_t pl = (int32_t)q;
        assert_true(packed_at(&pk, pl, -xo, -pad) == packed_at(&pk, pl, 0, 0));
        assert_true(packed_at(&pk, pl, right, H + pad - 1) == packed_at(&pk, pl, W - 1, H - 1));
        assert_true(packed_at(&pk, pl, -1, 7) == packed_at(&pk, pl, 0, 7));
        assert_true(packed_at(&pk, pl, W + 3, 9) == packed_at(&pk, pl, W - 1, 9));
        assert_true(packed_at(&pk, pl, 11, -3) == packed_at(&pk, pl, 11, 0));
        assert_true(packed_at(&pk, pl, 13, H + 5) == packed_at(&pk, pl, 13, H - 1));
    }
    assert_true(pk.geom.xoff % MCS_DENOISE_VEC == 0 && pk.geom.pitch % MCS_DENOISE_VEC == 0);
    assert_true((uintptr_t)pk.data % (MCS_DENOISE_VEC * sizeof(float)) == 0);
    assert_int_equal(pk.noffsets, 1257); /* inclusive r = 20 disc */
    mcs_denoise_packed_fini(&pk);
    mcs_denoise_packed_fini(&pk); /* twice is safe */

    /* StatMC: Johnson's correction, and its relative guard. */
    assert_int_equal(mcs_denoise_pack(&f, MCS_VARIANT_STATMC, NULL, &pk), MCS_OK);
    const uint32_t x = 10, y = 10, i = y * W + x;
    struct mcs_moments m;
    struct mcs_derived d;
    const int32_t kh = mcs_layout_find_lambda(&f.layout, 0.5);
    mcs_frame_moments(&f, i, (uint32_t)kh, 0, &m);
    mcs_moments_derive(f.n[i], &m, 1, &d);
    check_close_f(packed_at(&pk, pk.plan.plane[MCS_DENOISE_P_MVAL][0], x, y),
                  m.mean + d.m3 / (6.0 * m.var * f.n[i]), "Johnson mean");
    check_close_f(packed_at(&pk, pk.plan.plane[MCS_DENOISE_P_MVAL][0], 3, 4),
                  fx_plane(&f, (uint32_t)kh, MCS_STAT_MEAN, 0)[4 * W + 3], "no correction");
    mcs_denoise_packed_fini(&pk);
    mcs_frame_fini(&f);
}

static int cmp_float(const void *a, const void *b)
{
    const float x = *(const float *)a, y = *(const float *)b;
    return (x > y) - (x < y);
}

/* Ascending rank CAP_WINDOW_RANK of the 3×3 window of the W×H image `own` around (x, y),
 * clamped to the image: the guard's cap floor as a plain sort computes it. */
static float window_rank(const float *own, int32_t x, int32_t y)
{
    float v[CAP_WINDOW_PX];
    int at = 0;
    for (int32_t dy = -1; dy <= 1; dy++)
        for (int32_t dx = -1; dx <= 1; dx++) {
            const int32_t xx = x + dx < 0 ? 0 : x + dx >= W ? W - 1 : x + dx;
            const int32_t yy = y + dy < 0 ? 0 : y + dy >= H ? H - 1 : y + dy;
            v[at++] = own[yy * W + xx];
        }
    qsort(v, CAP_WINDOW_PX, sizeof v[0], cmp_float);
    return v[CAP_WINDOW_RANK];
}

/* The input planes the budget's pass U reads: those of pass 0 of the variance-only plan
 * (features, factor, each test's value, threshold, cap and JB, the averaged s²). */
static uint32_t budget_read_set(const struct mcs_denoise_plan *full, bool *rd)
{
    struct mcs_denoise_plan p = *full;
    assert_int_equal(mcs_denoise_plan_variance_only(&p), MCS_OK);
    const struct mcs_denoise_pass *u = &p.pass[0];
    memset(rd, 0, p.ninput * sizeof *rd);
    for (uint32_t q = 0; q < p.nfeat; q++)
        rd[p.plane[MCS_DENOISE_P_FEAT][0] + (int32_t)q] = true;
    rd[u->factor] = true;
    for (uint32_t k = 0; k < u->ntests; k++)
        for (int32_t c = 0; c < RGB_PLANES; c++) {
            rd[u->value[k] + c] = rd[u->thresh[k] + c] = rd[u->cap[k] + c] = true;
            if (u->jb[k] >= 0)
                rd[u->jb[k]] = true;
        }
    for (uint32_t q = 0; q < u->naccum; q++)
        rd[u->accum_src[q]] = true;
    uint32_t n = 0;
    for (uint32_t q = 0; q < p.ninput; q++)
        n += rd[q];
    return n;
}

/* The guard's unfloored mean-test cap of pixel i, test k, channel ch, as pack forms it:
 * c(n)·t²/n·s² (λ ≤ 1: no power), 0 for a pixel with no neighbour. */
static float unfloored_cap(const struct mcs_frame *f, const struct mcs_denoise_packed *pk,
                           uint32_t i, uint32_t k, uint32_t ch)
{
    const uint8_t unusable = MCS_DENOISE_FLAG_NONFINITE | MCS_DENOISE_FLAG_FALLBACK;
    const double n = f->n[i];
    if ((pk->flags[i] & unusable) || n < MCS_DENOISE_MIN_N_MEAN)
        return 0.0f;
    assert_true(pk->plan.lambda[k] <= 1.0);
    double t = 0.0;
    assert_int_equal(mcs_tdist_quantile(2.0 * n - 2.0, MCS_DENOISE_ALPHA_MEAN, &t), MCS_OK);
    const double c = fmax(exp(MCS_DENOISE_GUARD_CAP_Z * sqrt(GUARD_LOG_RATIO_VAR / (n - 1.0))),
                          MCS_DENOISE_GUARD_CAP_MEAN);
    struct mcs_moments m;
    mcs_frame_moments(f, i, pk->plan.transform[k], ch, &m);
    return (float)(c * (t * t / n) * m.var);
}

/* A random frame with a non-finite mean, statistics beyond the packed range and n = 0..3,
 * so the flags and the fallback path are exercised too. */
static void budget_frame(struct mcs_frame *f)
{
    fx_frame_init(f, W, H);
    struct fx_rng r = {SEED};
    for (uint32_t y = 0; y < H; y++)
        for (uint32_t x = 0; x < W; x++) {
            struct fx_pixel p = fx_pixel_gray(8 + (uint32_t)(fx_next(&r) % 50),
                                              0.5 + fx_uniform(&r), 0.2 * fx_uniform(&r));
            if (x == 7 && y < 4)
                p = fx_pixel_gray(y, 0.5, 0.1); /* n = 0, 1, 2, 3 */
            fx_set_pixel(f, x, y, &p);
        }
    const int kq = mcs_layout_find_lambda(&f->layout, 0.25);
    fx_plane(f, 0, MCS_STAT_MEAN, 1)[9 * W + 11] = NAN;               /* NONFINITE */
    fx_plane(f, 0, MCS_STAT_M2, 2)[15 * W + 30] = 1e35f;              /* FALLBACK: s² range */
    fx_plane(f, (uint32_t)kq, MCS_STAT_CX, 0)[22 * W + 5] = NAN;      /* FALLBACK: λ = 0.25 */
    fx_plane(f, (uint32_t)kq, MCS_STAT_MEAN, 1)[30 * W + 40] = 1e17f; /* FALLBACK: > MAX_MEAN */
}

/* The budget's pack (budget_only) stores only the planes pass U reads, and those with the
 * same bits as the full pack, with the same flags, guard on and off; the full pack's mean-test
 * caps are the unfloored caps floored by the rank-5 (ascending, of nine) value of their
 * clamped 3×3 window, recomputed here with qsort. */
static void test_budget_pack(void **state)
{
    (void)state;
    struct mcs_frame f;
    budget_frame(&f);
    for (int g = 0; g < 2; g++) {
        struct mcs_denoise_packed full, budget;
        const struct mcs_denoise_opts fo = {.guard_off = g},
                                      bo = {.budget_only = true, .guard_off = g};
        assert_int_equal(mcs_denoise_pack(&f, MCS_VARIANT_ASM_MCL, &fo, &full), MCS_OK);
        assert_int_equal(mcs_denoise_pack(&f, MCS_VARIANT_ASM_MCL, &bo, &budget), MCS_OK);
        const struct mcs_denoise_plan *p = &full.plan;
        assert_true(p->guard == !g);
        assert_int_equal(memcmp(full.flags, budget.flags, (size_t)W * H), 0);
        assert_true(full.nonfinite == 1 && full.fallback == 3 && full.unfiltered == 2);
        bool rd[MAX_INPUT_PLANES];
        assert_true(p->ninput <= sizeof rd / sizeof rd[0]);
        const uint32_t nread = budget_read_set(p, rd);
        for (uint32_t q = 0; q < p->ninput; q++)
            if (rd[q])
                assert_int_equal(memcmp(mcs_denoise_plane(&full, (int32_t)q),
                                        mcs_denoise_plane(&budget, (int32_t)q),
                                        full.geom.plane_stride * sizeof(float)),
                                 0);
        printf("  budget pack, guard %s: %u of %u input planes read by pass U, each equal\n",
               g ? "off" : "on", nread, p->ninput);
        assert_true(nread < p->ninput);
        mcs_denoise_packed_fini(&budget);
        if (g) {
            mcs_denoise_packed_fini(&full);
            continue;
        }
        float *own = malloc((size_t)W * H * sizeof *own);
        assert_non_null(own);
        size_t floored = 0;
        for (uint32_t k = 0; k < p->ntests; k++)
            for (uint32_t ch = 0; ch < RGB_PLANES; ch++) {
                for (uint32_t i = 0; i < (uint32_t)(W * H); i++)
                    own[i] = unfloored_cap(&f, &full, i, k, ch);
                const int32_t pl = p->plane[MCS_DENOISE_P_DCAP][k] + (int32_t)ch;
                for (int32_t y = 0; y < H; y++)
                    for (int32_t x = 0; x < W; x++) {
                        const float want = fmaxf(own[y * W + x], window_rank(own, x, y));
                        assert_true(packed_at(&full, pl, x, y) == want);
                        floored += want != own[y * W + x];
                    }
            }
        printf("  %zu caps raised by their window's floor, each as a sort gives it\n", floored);
        assert_true(floored > 0);
        free(own);
        mcs_denoise_packed_fini(&full);
    }
    mcs_frame_fini(&f);
}

/* A constant background whose every pair passes (mean 0.1 within its interval of 0): a
 * sanitised (zeroed) or excluded pixel would pull its neighbours away from 0.1 if used. */
static void build_background(struct mcs_frame *f)
{
    fx_frame_init(f, W, H);
    for (uint32_t y = 0; y < H; y++) {
        for (uint32_t x = 0; x < W; x++) {
            struct fx_pixel p = fx_pixel_gray(FX_SPP, MEAN_BG, VAR_BG);
            fx_set_pixel(f, x, y, &p);
        }
    }
}

static void check_background(const struct mcs_frame *f, const struct fx_out *o,
                             const uint32_t (*skip)[2], size_t nskip, bool var_too)
{
    for (uint32_t y = 0; y < H; y++) {
        for (uint32_t x = 0; x < W; x++) {
            bool skipped = false;
            for (size_t s = 0; s < nskip; s++)
                skipped |= skip[s][0] == x && skip[s][1] == y;
            if (skipped)
                continue;
            for (int c = 0; c < FX_RGB; c++) {
                /* float sums of ≤ 1257 taps: ≈1e-6; one zeroed neighbour used: ≥ 1e-4 */
                mcs_assert_close(fx_at(o->rgb, f, c, x, y), MEAN_BG, TOL_BG, MEAN_BG, "image");
                if (var_too)
                    mcs_assert_close(fx_at(o->var, f, c, x, y), VAR_BG, TOL_BG, VAR_BG, "var");
            }
        }
    }
}

static bool uses_quarter(enum mcs_variant v)
{
    const struct mcs_variant_info *info = mcs_variant_info(v);
    for (uint32_t k = 0; k < info->nlambdas; k++)
        if (info->lambdas[k] == 0.25)
            return true;
    return false;
}

static const uint32_t bad_px[][2] = {{5, 5},   {20, 6},  {30, 30}, {0, 0},
                                     {47, 39}, {24, 20}, {10, 33}};

static void test_nonfinite(void **state)
{
    (void)state;
    struct mcs_frame f;
    build_background(&f);
    const size_t npix = (size_t)W * H;
    const size_t i[7] = {5 * W + 5, 6 * W + 20, 30 * W + 30, 0, npix - 1, 20 * W + 24, 33 * W + 10};
    const int kq = mcs_layout_find_lambda(&f.layout, 0.25);
    fx_plane(&f, 0, MCS_STAT_MEAN, 0)[i[0]] = NAN;
    fx_plane(&f, 0, MCS_STAT_M2, 1)[i[1]] = INFINITY;
    fx_plane(&f, (uint32_t)kq, MCS_STAT_M4, 2)[i[2]] = NAN;
    f.albedo[i[3]] = NAN;
    fx_plane(&f, 0, MCS_STAT_M2, 0)[i[4]] = 1e35f; /* beyond MCS_DENOISE_MAX_VAR */
    f.rgb[npix + i[5]] = -INFINITY;
    fx_plane(&f, (uint32_t)kq, MCS_STAT_CX, 0)[i[6]] = NAN;
    for (int v = 0; v < MCS_VARIANT_COUNT; v++) {
        struct fx_out o;
        fx_run(&f, (enum mcs_variant)v, true, &o);
        assert_true(fx_all_finite(o.rgb, FX_RGB * npix));
        assert_true(fx_all_finite(o.var, FX_RGB * npix));
        /* Only a non-finite noisy mean (pixels 0 and 5) is written as 0. Every other bad
         * statistic makes its pixel fall back to its noisy mean, counted: everyone reads the
         * untransformed s² (pixels 1 and 4), the denoisers also the features (3), and those
         * testing λ = 0.25 the last two (2 and 6). */
        const enum mcs_variant vv = (enum mcs_variant)v;
        const bool quarter = mcs_layout_find_lambda(&f.layout, 0.25) >= 0 && uses_quarter(vv);
        const uint64_t want = vv == MCS_VARIANT_NOISY ? 2 : quarter ? 5 : 3;
        printf("  %-8s nonfinite pixels %llu, fallback %llu\n", mcs_variant_name(vv),
               (unsigned long long)o.counts.nonfinite, (unsigned long long)o.counts.fallback);
        assert_int_equal(o.counts.nonfinite, 2);
        assert_int_equal(o.counts.fallback, want);
        for (int c = 0; c < FX_RGB; c++) {
            assert_true(o.rgb[c * npix + i[0]] == 0.0f && o.var[c * npix + i[0]] == 0.0f);
            assert_true(o.rgb[c * npix + i[5]] == 0.0f && o.var[c * npix + i[5]] == 0.0f);
        }
        if (want == 5) {
            const size_t kept[5] = {i[1], i[2], i[3], i[4], i[6]};
            for (size_t b = 0; b < 5; b++)
                for (int c = 0; c < FX_RGB; c++)
                    mcs_assert_close(o.rgb[c * npix + kept[b]], f.rgb[c * npix + kept[b]], 1e-6,
                                     MEAN_BG, "a fallback pixel keeps its noisy mean");
            check_background(&f, &o, bad_px, 7, true);
        }
        fx_out_free(&o);
    }
    mcs_frame_fini(&f);
}

static void test_small_n(void **state)
{
    (void)state;
    struct mcs_frame f;
    build_background(&f);
    const uint32_t px[3][2] = {{12, 12}, {30, 20}, {40, 8}};
    const uint32_t ns[3] = {0, 1, 2};
    const double means[3] = {0.0, 0.0, MEAN_BG};
    const double vars[3] = {0.0, 0.0, 1.2 * VAR_BG}; /* Bonett would accept 1.2 if used */
    for (int q = 0; q < 3; q++) {
        struct fx_pixel p = fx_pixel_gray(ns[q], means[q], vars[q]);
        fx_set_pixel(&f, px[q][0], px[q][1], &p);
    }
    const enum mcs_variant vs[] = {MCS_VARIANT_M,       MCS_VARIANT_MC,     MCS_VARIANT_MCL,
                                   MCS_VARIANT_ASM_MCL, MCS_VARIANT_STATMC, MCS_VARIANT_MOON,
                                   MCS_VARIANT_MT2_JB};
    for (size_t q = 0; q < sizeof vs / sizeof vs[0]; q++) {
        struct fx_out o;
        fx_run(&f, vs[q], true, &o);
        assert_int_equal(o.counts.unfiltered, 2);
        assert_int_equal(o.counts.nonfinite, 0);
        /* n = 0 and 1: no neighbour, and their own noisy value comes out. */
        for (int c = 0; c < FX_RGB; c++) {
            assert_true(fx_at(o.rgb, &f, c, px[0][0], px[0][1]) == 0.0f);
            assert_true(fx_at(o.rgb, &f, c, px[1][0], px[1][1]) == 0.0f);
        }
        /* n = 2: an ordinary mean neighbour, but no variance neighbour (n ≤ z) and it keeps
         * its own s² (only pass U outputs it; elsewhere the noisy s² is reported anyway). */
        mcs_assert_close(fx_at(o.var, &f, 0, px[2][0], px[2][1]), 1.2 * VAR_BG, 1e-6, 1.0,
                         "n = 2 keeps its variance");
        mcs_assert_close(fx_at(o.rgb, &f, 0, px[2][0], px[2][1]), MEAN_BG, TOL_BG, MEAN_BG,
                         "n = 2 is filtered");
        const uint32_t skip[3][2] = {{12, 12}, {30, 20}, {40, 8}};
        check_background(&f, &o, skip, 3, true);
        fx_out_free(&o);
    }
    mcs_frame_fini(&f);
}

static void sample_mixed(const void *ctx, uint32_t x, uint32_t y, uint32_t k, struct fx_rng *r,
                         struct mcs_sample *s)
{
    (void)ctx;
    (void)k;
    s->u = fx_uniform(r);
    s->v = fx_uniform(r);
    const double base = (x / 9 + y / 7) % 3 == 0 ? 2.0 : 0.5;
    for (int c = 0; c < FX_RGB; c++)
        s->rgb[c] = base * fx_uniform(r) * 2.0 + 0.2 * s->u;
    s->albedo[0] = (x > W / 2) ? 0.3f : 0.5f;
}

static uint32_t *random_spp(uint32_t lo, uint32_t span)
{
    uint32_t *spp = malloc(sizeof *spp * W * H);
    assert_non_null(spp);
    struct fx_rng r = {SEED + 1};
    for (size_t i = 0; i < (size_t)W * H; i++)
        spp[i] = lo + (uint32_t)(fx_next(&r) % span);
    return spp;
}

static void test_tiles_bitexact(void **state)
{
    (void)state;
    uint32_t *spp = random_spp(4, 60);
    struct mcs_frame f;
    fx_frame_sampled(&f, W, H, spp, 0, sample_mixed, NULL, 1.0, SEED);
    const size_t n = (size_t)FX_RGB * W * H;
    float *rgb = calloc(n, sizeof *rgb), *var = calloc(n, sizeof *var);
    assert_non_null(rgb);
    assert_non_null(var);
    /* One variant per pipeline shape: no passes, mean only (K = 1, 2, 6), U + mean, L + mean,
     * U + L + mean, JB-selected mean, adaptive factors; with the guard (its cap planes) and
     * without. */
    const enum mcs_variant vs[] = {MCS_VARIANT_NOISY,   MCS_VARIANT_MOON, MCS_VARIANT_STATMC,
                                   MCS_VARIANT_ASM_M,   MCS_VARIANT_MC,   MCS_VARIANT_MCL,
                                   MCS_VARIANT_ASM_MCL, MCS_VARIANT_MT5,  MCS_VARIANT_MT4_JB};
    const size_t nvs = sizeof vs / sizeof vs[0];
    for (size_t q = 0; q < 2 * nvs; q++) {
        const enum mcs_variant v = vs[q % nvs];
        const bool guard = q < nvs;
        const struct mcs_denoise_opts opts = {.variance_out = true, .guard_off = !guard};
        struct fx_out whole;
        fx_run_guard(&f, v, true, guard, &whole);
        struct mcs_denoise_packed pk;
        assert_int_equal(mcs_denoise_pack(&f, v, &opts, &pk), MCS_OK);
        uint64_t nonfinite = 0;
        /* Tiles in reverse order, so stale work planes of a neighbour tile cannot help. */
        for (int ty = (H - 1) / TILE_H; ty >= 0; ty--) {
            for (int tx = (W - 1) / TILE_W; tx >= 0; tx--) {
                const uint32_t x0 = (uint32_t)tx * TILE_W, y0 = (uint32_t)ty * TILE_H;
                const uint32_t x1 = x0 + TILE_W < W ? x0 + TILE_W : W;
                const uint32_t y1 = y0 + TILE_H < H ? y0 + TILE_H : H;
                struct mcs_denoise_counts cn;
                assert_int_equal(mcs_denoise_ref_tile(&pk, x0, y0, x1, y1, rgb, var, &cn), MCS_OK);
                nonfinite += cn.nonfinite;
            }
        }
        assert_memory_equal(rgb, whole.rgb, n * sizeof *rgb);
        assert_memory_equal(var, whole.var, n * sizeof *var);
        assert_int_equal(nonfinite, whole.counts.nonfinite);
        mcs_denoise_packed_fini(&pk);
        fx_out_free(&whole);
    }
    /* Out-of-image or empty tiles are refused. */
    struct mcs_denoise_packed pk;
    assert_int_equal(mcs_denoise_pack(&f, MCS_VARIANT_MCL, NULL, &pk), MCS_OK);
    assert_int_equal(mcs_denoise_ref_tile(&pk, 0, 0, W + 1, 1, rgb, var, NULL),
                     MCS_ERR_INVALID_ARGUMENT);
    assert_int_equal(mcs_denoise_ref_tile(&pk, 5, 5, 5, 9, rgb, var, NULL),
                     MCS_ERR_INVALID_ARGUMENT);
    mcs_denoise_packed_fini(&pk);
    free(rgb);
    free(var);
    free(spp);
    mcs_frame_fini(&f);
}

static bool same_output(const struct fx_out *a, const struct fx_out *b, size_t n)
{
    return memcmp(a->rgb, b->rgb, n * sizeof *a->rgb) == 0 &&
           memcmp(a->var, b->var, n * sizeof *a->var) == 0;
}

static void test_adaptive_twins(void **state)
{
    (void)state;
    const enum mcs_variant as[][2] = {{MCS_VARIANT_ASM_M, MCS_VARIANT_M},
                                      {MCS_VARIANT_ASM_MC, MCS_VARIANT_MC},
                                      {MCS_VARIANT_ASM_MCL, MCS_VARIANT_MCL},
                                      {MCS_VARIANT_ASN_MCL, MCS_VARIANT_MCL}};
    const size_t n = (size_t)FX_RGB * W * H;
    uint32_t *spp = random_spp(8, 120);
    for (int uniform = 1; uniform >= 0; uniform--) {
        struct mcs_frame f;
        fx_frame_sampled(&f, W, H, uniform ? NULL : spp, FX_SPP, sample_mixed, NULL, 1.0, SEED + 2);
        for (size_t q = 0; q < sizeof as / sizeof as[0]; q++) {
            struct fx_out a, b;
            fx_run(&f, as[q][0], true, &a);
            fx_run(&f, as[q][1], true, &b);
            const bool same = same_output(&a, &b, n);
            printf("  %-7s vs %-3s with %s n: %s\n", mcs_variant_name(as[q][0]),
                   mcs_variant_name(as[q][1]), uniform ? "uniform" : "varying",
                   same ? "bit-identical" : "different");
            /* Uniform n: the factors are exactly 1, the arithmetic is the twin's. Varying n:
             * min(n_i, n_j) and n_i − 1 weight the sums. */
            assert_true(same == (uniform != 0));
            fx_out_free(&a);
            fx_out_free(&b);
        }
        mcs_frame_fini(&f);
    }
    free(spp);
}

/* Mean of |out − truth|/truth over the frame's channel-0 pixels, regions of means lo | hi. */
static double region_error(const float *a, const struct mcs_frame *f, double lo, double hi)
{
    double s = 0.0;
    for (uint32_t y = 0; y < f->height; y++) {
        for (uint32_t x = 0; x < f->width; x++) {
            const double t = x < f->width / 2 ? lo : hi;
            s += fabs(fx_at(a, f, 0, x, y) - t) / t;
        }
    }
    return s / ((double)f->width * f->height);
}

/* Every denoising variant on the minimal layout mcs_layout_for_variant gives it (what a render
 * for that variant writes): two regions, means 1 and 4, each pixel's mean jittered by ±5 %
 * (within its own confidence interval, so neighbours pass the tests), and the output must
 * be within 3 % of the region's mean everywhere and 5 times closer to it than the input on
 * average: a filter that leaves the image as it is fails both. */
static void test_own_layouts(void **state)
{
    (void)state;
    const uint32_t w = 32, h = 24;
    for (int v = MCS_VARIANT_NOISY + 1; v < MCS_VARIANT_COUNT; v++) {
        struct mcs_layout l;
        assert_int_equal(mcs_layout_for_variant((enum mcs_variant)v, MCS_FEATURES_DEFAULT, &l),
                         MCS_OK);
        struct mcs_frame f;
        fx_frame_init_layout(&f, &l, w, h);
        struct fx_rng r = {SEED + 3};
        for (uint32_t y = 0; y < h; y++) {
            for (uint32_t x = 0; x < w; x++) {
                const double m =
                    (x < w / 2 ? OWN_LO : OWN_HI) * (1.0 + OWN_JITTER * (fx_uniform(&r) - 0.5));
                struct fx_pixel p = fx_pixel_gray(FX_SPP, m, x < w / 2 ? OWN_VAR_LO : OWN_VAR_HI);
                fx_set_pixel(&f, x, y, &p);
            }
        }
        struct fx_out o;
        fx_run(&f, (enum mcs_variant)v, true, &o);
        const double e_in = region_error(f.rgb, &f, OWN_LO, OWN_HI);
        const double e_out = region_error(o.rgb, &f, OWN_LO, OWN_HI);
        printf("  %-8s mean rel. error: noisy %.4f, denoised %.4f\n",
               mcs_variant_name((enum mcs_variant)v), e_in, e_out);
        assert_true(e_out * OWN_GAIN < e_in);
        for (uint32_t y = 0; y < h; y++)
            for (uint32_t x = 0; x < w; x++)
                mcs_assert_close(fx_at(o.rgb, &f, 0, x, y), x < w / 2 ? OWN_LO : OWN_HI, OWN_TOL,
                                 x < w / 2 ? OWN_LO : OWN_HI,
                                 "region mean on the variant's layout");
        assert_true(fx_all_finite(o.var, (size_t)FX_RGB * w * h));
        fx_out_free(&o);
        mcs_frame_fini(&f);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_expf),           cmocka_unit_test(test_plans),
        cmocka_unit_test(test_pack_values),    cmocka_unit_test(test_nonfinite),
        cmocka_unit_test(test_small_n),        cmocka_unit_test(test_tiles_bitexact),
        cmocka_unit_test(test_adaptive_twins), cmocka_unit_test(test_own_layouts),
        cmocka_unit_test(test_budget_pack),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
