/*
 * mcs_denoise_pack: struct mcs_frame → the packed float32 planes of lib/mcs_denoise.h.
 *
 * Per pixel, in double: the frame's moments of every tested transform and channel go through
 * mcs_moments_derive (the project's one finalize), and the terms the passes need are formed
 * (JB summed over RGB, Bonett lnS2 and z²·se², s²_LEV, Johnson's mean, t²/n with the exact
 * quantile for the pixel's ν), checked, and rounded to float32 once. A pixel whose noisy mean
 * is not finite is flagged NONFINITE and every one of its planes written as 0; a pixel with any
 * other non-finite or out-of-range value is flagged FALLBACK and keeps only its noisy mean and
 * s² (no neighbour: factors 0), so no NaN reaches a pass. Then the sample-count factors, which
 * need the frame-global maximum of n, the guard's NO_CAP plane, and the clamp-to-edge
 * borders.
 *
 * Workload: one pass over the frame, ~K·3 derives per pixel; OpenMP over rows, each row
 * formed in a per-thread buffer and stored plane by plane. The result does not depend on the
 * thread count (every pixel is computed independently). With budget_only every value is
 * still computed (the flags depend on all of them) but only the planes pass U reads are
 * stored, and the guard's cap floor is skipped.
 */
#include "mcs_denoise.h"

#include <float.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "mcs_tdist.h"

#define RGB             3
#define ALIGN_BYTES     64         /* plane allocation alignment (one AVX-512 / float16 vector) */
#define MAX_SIDE        (1u << 16) /* px: larger images are refused (index arithmetic stays 32-bit) */
#define JOHNSON_DIVISOR 6.0        /* μ_J = μ + m3/(6·s²·n), Johnson 1978 (§6) */
#define SQRT2           1.41421356237309504880 /* √2: the range exponent is d²/(2σ²) = (d/(√2σ))² */
#define TN_CACHE        4096 /* direct-mapped cache of t²/n by n (few distinct n per frame) */
#define CAP_WINDOW      9 /* pixels of the 3×3 window whose upper order statistic floors a cap */
/* Ascending rank (of 0..8) of that statistic, the 4th largest: three outliers (one side of a
 * straight edge) never set it. */
#define CAP_RANK            5
#define GUARD_POWER_SLOPE   2.0 /* c^{1 + 2(λ−1)} = c^{2λ−1}: see guard_cap_power */
#define GUARD_LOG_RATIO_VAR 4.0 /* (n−1)·Var(ln s²_i − ln s²_j) of normal data: 2 + 2 */

/** Round v up to a multiple of m. */
static uint32_t round_up(uint32_t v, uint32_t m)
{
    return (v + m - 1) / m * m;
}

/* t_{1−α/2, ν}: the two-sided critical value (§5.2, §12.1: exact, no cap). NaN if the
 * quantile fails (it does not for ν ≥ 1), which flags the pixel like any non-finite term. */
static double t_critical(double alpha, double nu)
{
    double t = NAN;
    if (mcs_tdist_quantile(nu, alpha, &t) != MCS_OK)
        return NAN;
    return t;
}

/* The t²/n term of the mean test's threshold (§5.2, §5.3; Moon §6). */
static double tn_term(enum mcs_mean_test test, uint32_t n)
{
    if (n < MCS_DENOISE_MIN_N_MEAN)
        return 0.0;
    const double dn = (double)n;
    const bool moon = test == MCS_MEAN_TEST_MOON;
    const double t = moon ? t_critical(MCS_DENOISE_ALPHA_MOON, dn - 1.0)
                          : t_critical(MCS_DENOISE_ALPHA_MEAN, 2.0 * dn - 2.0);
    return t * t / dn;
}

/* The per-count terms of a pixel: t²/n and each test's guard cap factor times it. */
struct tn_terms {
    double tn;                            /* t²/n of the mean test */
    double cap_tn[MCS_DENOISE_MAX_TESTS]; /* c_λk(n)·t²/n (guard on), else 0 */
};

struct tn_cache {
    uint32_t key[TN_CACHE]; /* n whose terms val holds */
    bool valid[TN_CACHE];
    struct tn_terms val[TN_CACHE];
};

/** What pack needs while filling pixels: the frame, the plan, the destination, and which
 * input planes it stores (every one, or those the budget's pass U reads). */
struct pack_ctx {
    const struct mcs_frame *f;
    struct mcs_denoise_packed *pk;
    size_t npix;
    uint32_t *keep; /* [nkeep] input planes stored, ascending (owned) */
    uint32_t nkeep;
    bool *stored; /* [ninput] whether plane q is stored (owned) */
};

/* One pixel's packed values, indexed by plane (aliased planes share a slot). */
struct pixel_vals {
    bool bad;                   /* a statistic is non-finite or out of range: FALLBACK */
    bool mean_bad;              /* the noisy mean itself is not finite: NONFINITE */
    float *v;                   /* [ninput] */
    struct mcs_moments m0[RGB]; /* transform 0's moments, read once for every role of it */
};

static void put(struct pixel_vals *pv, int32_t plane, double x, double bound)
{
    if (plane < 0)
        return;
    if (!isfinite(x) || fabs(x) > bound)
        pv->bad = true;
    pv->v[plane] = (float)x;
}

static bool moments_finite(const struct mcs_moments *m)
{
    return isfinite(m->mean) && isfinite(m->var) && isfinite(m->skew) && isfinite(m->kurt) &&
           isfinite(m->cx) && isfinite(m->cy) && isfinite(m->mad);
}

static bool layout_has_cov(const struct mcs_layout *l, uint32_t t)
{
    const uint32_t cov = MCS_STAT_BIT(MCS_STAT_CX) | MCS_STAT_BIT(MCS_STAT_CY);
    return (l->stats[t] & cov) != 0;
}

/* Johnson's skewness-corrected transformed mean (StatMC 2024, §6), with the relative guard. */
static double johnson_mean(const struct mcs_moments *m, const struct mcs_derived *d, uint32_t n)
{
    if (!(m->var > MCS_DENOISE_JOHNSON_REL_EPS * m->mean * m->mean))
        return m->mean;
    return m->mean + d->m3 / (JOHNSON_DIVISOR * m->var * (double)n);
}

/* lnS2 of the Bonett test, with the exact-zero sentinel (§4.3, §12.1). */
static double lns2_or_zero(double ln_s2)
{
    return isfinite(ln_s2) ? ln_s2 : (double)MCS_DENOISE_LNS2_ZERO;
}

/** Plane of channel ch of role (role, k), or -1 when the plan has no such role. */
static int32_t plane_of(const struct mcs_denoise_plan *p, enum mcs_denoise_role role, uint32_t k,
                        uint32_t ch)
{
    const int32_t first = p->plane[role][k];
    return first < 0 ? -1 : first + (int32_t)ch;
}

/*
 * The guard's cap factor c(n) of the mean test: the upper quantile of the ratio of two
 * intervals T = t²/n·s² that sample one distribution. For normal data ln s² has variance
 * ≈ 2/(n−1), so ln(T_i/T_j) ≈ N(0, 4/(n−1)) and c(n) = exp(z·√(4/(n−1))), never below the
 * floor c_min (lib/DENOISE.md "Guard"). The cap is on the uncorrected s²: s²_LEV is often
 * clamped to 0.
 */
static double guard_cap_mean(uint32_t n)
{
    const double lo = MCS_DENOISE_GUARD_CAP_MEAN;
    if (n < MCS_DENOISE_MIN_N_MEAN)
        return lo;
    const double c = exp(MCS_DENOISE_GUARD_CAP_Z * sqrt(GUARD_LOG_RATIO_VAR / ((double)n - 1.0)));
    return c > lo ? c : lo;
}

/*
 * The cap factor of transform λ > 1: by the delta method s²(x^λ) ≈ λ²·μ^{2(λ−1)}·s², so two
 * pixels whose spreads differ by c and means by up to c differ by c^{2λ−1} in the transform's
 * interval. λ ≤ 1 compresses spreads: c itself.
 */
static double guard_cap_power(double c, double lambda)
{
    return lambda > 1.0 ? pow(c, 1.0 + GUARD_POWER_SLOPE * (lambda - 1.0)) : c;
}

/* The terms of count n for plan p, computed once per distinct n of a thread's rows (few per
 * frame): exp, pow and the t quantile are the same calls on the same arguments as per pixel. */
static const struct tn_terms *tn_cached(struct tn_cache *c, const struct mcs_denoise_plan *p,
                                        uint32_t n)
{
    const uint32_t slot = n % TN_CACHE;
    if (!c->valid[slot] || c->key[slot] != n) {
        struct tn_terms *t = &c->val[slot];
        c->key[slot] = n;
        c->valid[slot] = true;
        t->tn = tn_term(p->info->mean_test, n);
        for (uint32_t k = 0; k < p->ntests; k++)
            t->cap_tn[k] =
                p->guard ? guard_cap_power(guard_cap_mean(n), p->lambda[k]) * t->tn : 0.0;
    }
    return &c->val[slot];
}

/* The per-test planes of pixel i for test k (§4.1-§4.3, §5.1, §6). */
static void pack_test(const struct pack_ctx *c, uint32_t i, uint32_t k, const struct tn_terms *tt,
                      struct pixel_vals *pv)
{
    const struct mcs_denoise_plan *p = &c->pk->plan;
    const uint32_t t = p->transform[k];
    const uint32_t n = c->f->n[i];
    const int has_cov = layout_has_cov(&c->f->layout, t);
    const double z2 = MCS_DENOISE_Z * MCS_DENOISE_Z;
    const double cap_tn = tt->cap_tn[k];
    double jb = 0.0;
    for (uint32_t ch = 0; ch < RGB; ch++) {
        struct mcs_moments m;
        struct mcs_derived d;
        if (t == 0)
            m = pv->m0[ch];
        else
            mcs_frame_moments(c->f, i, t, ch, &m);
        if (!moments_finite(&m))
            pv->bad = true;
        mcs_moments_derive(n, &m, has_cov, &d);
        jb += d.jb;
        if (fabs(m.mad) > MCS_DENOISE_MAX_MEAN || fabs(m.cx) > MCS_DENOISE_MAX_MEAN ||
            fabs(m.cy) > MCS_DENOISE_MAX_MEAN)
            pv->bad = true;
        put(pv, plane_of(p, MCS_DENOISE_P_LNS2, k, ch), lns2_or_zero(d.ln_s2), HUGE_VAL);
        put(pv, plane_of(p, MCS_DENOISE_P_LNS2L, k, ch), lns2_or_zero(d.ln_s2_lev), HUGE_VAL);
        put(pv, plane_of(p, MCS_DENOISE_P_Q, k, ch), z2 * d.se2, MCS_DENOISE_MAX_VAR);
        if (p->guard)
            put(pv, plane_of(p, MCS_DENOISE_P_QCAP, k, ch),
                (double)MCS_DENOISE_GUARD_CAP_VAR * z2 * d.se2, HUGE_VAL);
        if (p->guard)
            put(pv, plane_of(p, MCS_DENOISE_P_DCAP, k, ch), cap_tn * m.var, HUGE_VAL);
        put(pv, plane_of(p, MCS_DENOISE_P_VAR, k, ch), m.var, MCS_DENOISE_MAX_VAR);
        put(pv, plane_of(p, MCS_DENOISE_P_VARL, k, ch), d.var_lev, MCS_DENOISE_MAX_VAR);
        const bool johnson = p->info->mean_test == MCS_MEAN_TEST_STATMC;
        put(pv, plane_of(p, MCS_DENOISE_P_MVAL, k, ch), johnson ? johnson_mean(&m, &d, n) : m.mean,
            MCS_DENOISE_MAX_MEAN);
    }
    put(pv, plane_of(p, MCS_DENOISE_P_JB, k, 0), jb, MCS_DENOISE_MAX_VAR);
}

/* The per-frame planes of pixel i: untransformed mean and s², features, t²/n. */
static void pack_common(const struct pack_ctx *c, uint32_t i, const struct tn_terms *tt,
                        struct pixel_vals *pv)
{
    const struct mcs_denoise_plan *p = &c->pk->plan;
    const struct mcs_frame *f = c->f;
    for (uint32_t ch = 0; ch < RGB; ch++) {
        mcs_frame_moments(f, i, 0, ch, &pv->m0[ch]);
        const struct mcs_moments m = pv->m0[ch];
        /* A finite float32 noisy mean is always kept (as the pixel's own output at least);
         * beyond MAX_MEAN it cannot be a neighbour. */
        if (!isfinite(m.mean) || fabs(m.mean) > FLT_MAX || !isfinite(f->rgb[ch * c->npix + i]))
            pv->mean_bad = true;
        if (!isfinite(m.var))
            pv->bad = true;
        put(pv, p->plane[MCS_DENOISE_P_MU][0] + (int32_t)ch, m.mean, MCS_DENOISE_MAX_MEAN);
        put(pv, p->plane[MCS_DENOISE_P_VAR1][0] + (int32_t)ch, m.var, MCS_DENOISE_MAX_VAR);
    }
    const int32_t feat = p->plane[MCS_DENOISE_P_FEAT][0];
    uint32_t fi = 0;
    const float *src[] = {f->albedo, f->normal};
    const double sigma[] = {MCS_DENOISE_SIGMA_ALBEDO, MCS_DENOISE_SIGMA_NORMAL};
    for (uint32_t b = 0; b < sizeof src / sizeof src[0] && feat >= 0; b++) {
        if (!src[b])
            continue;
        /* Pre-divided by √2·σ: the range exponent becomes −Σ (F_i − F_j)² (§3.2). */
        const double inv = 1.0 / (SQRT2 * sigma[b]);
        for (uint32_t ch = 0; ch < RGB && fi < p->nfeat; ch++, fi++)
            put(pv, feat + (int32_t)fi, src[b][ch * c->npix + i] * inv, MCS_DENOISE_MAX_MEAN);
    }
    if (p->plane[MCS_DENOISE_P_TN][0] >= 0)
        put(pv, p->plane[MCS_DENOISE_P_TN][0], tt->tn, MCS_DENOISE_MAX_VAR);
}

static uint8_t count_flags(uint32_t n)
{
    uint8_t fl = 0;
    if (n < MCS_DENOISE_MIN_N_MEAN)
        fl |= MCS_DENOISE_FLAG_NO_MEAN;
    if (n < MCS_DENOISE_MIN_N_VAR)
        fl |= MCS_DENOISE_FLAG_NO_VAR;
    return fl;
}

/* A FALLBACK pixel's planes: all 0 but its noisy mean and s² (each channel's s² kept only
 * where it is a finite float; the mean was checked by pack_common). */
static void keep_noisy(const struct mcs_denoise_plan *p, float *scratch)
{
    const int32_t mu = p->plane[MCS_DENOISE_P_MU][0], var = p->plane[MCS_DENOISE_P_VAR1][0];
    float keep[2 * RGB];
    for (int32_t c = 0; c < RGB; c++) {
        keep[c] = scratch[mu + c];
        keep[RGB + c] = isfinite(scratch[var + c]) ? scratch[var + c] : 0.0f;
    }
    memset(scratch, 0, p->ninput * sizeof *scratch);
    for (int32_t c = 0; c < RGB; c++) {
        scratch[mu + c] = keep[c];
        scratch[var + c] = keep[RGB + c];
    }
}

/* The NO_CAP plane holds MCS_DENOISE_NO_CAP at every pixel, flagged ones included. */
static void fill_nocap(const struct mcs_denoise_plan *p, float *scratch)
{
    const int32_t nocap = p->plane[MCS_DENOISE_P_NOCAP][0];
    for (int32_t c = 0; c < RGB && nocap >= 0; c++)
        scratch[nocap + c] = MCS_DENOISE_NO_CAP;
}

/* The input planes of pixel (x, y) except the factors, into v[0, ninput); its flags. */
static void pack_pixel(const struct pack_ctx *c, uint32_t x, uint32_t y, struct tn_cache *tc,
                       float *v)
{
    struct mcs_denoise_packed *pk = c->pk;
    const struct mcs_denoise_plan *p = &pk->plan;
    const uint32_t i = y * pk->geom.width + x;
    struct pixel_vals pv = {.bad = false, .v = v};
    memset(v, 0, p->ninput * sizeof *v);
    const struct tn_terms *tt = tn_cached(tc, p, c->f->n[i]);
    pack_common(c, i, tt, &pv);
    for (uint32_t k = 0; k < p->ntests; k++)
        pack_test(c, i, k, tt, &pv);
    /* Factor planes are filled later; 0 here keeps them finite. */
    uint8_t fl = count_flags(c->f->n[i]);
    if (pv.mean_bad) {
        fl |= MCS_DENOISE_FLAG_NONFINITE;
        memset(v, 0, p->ninput * sizeof *v);
    } else if (pv.bad) {
        fl |= MCS_DENOISE_FLAG_FALLBACK;
        keep_noisy(p, v);
    }
    fill_nocap(p, v);
    pk->flags[i] = fl;
}

/*
 * Row y: every pixel's values into row (pixel-major, ninput floats each, a buffer that stays
 * in cache), then each kept plane's row out of it in one sequential run. Storing each pixel
 * straight into its ninput planes, a plane-stride apart, cost a TLB walk and a cache-line
 * fill per value and was the largest part of the pixel loop.
 */
static void pack_row(const struct pack_ctx *c, uint32_t y, struct tn_cache *tc, float *row)
{
    const struct mcs_denoise_packed *pk = c->pk;
    const uint32_t w = pk->geom.width, ni = pk->plan.ninput;
    for (uint32_t x = 0; x < w; x++)
        pack_pixel(c, x, y, tc, row + (size_t)x * ni);
    for (uint32_t j = 0; j < c->nkeep; j++) {
        const uint32_t q = c->keep[j];
        float *dst =
            mcs_denoise_plane(pk, (int32_t)q) + mcs_denoise_index(&pk->geom, 0, (int32_t)y);
        for (uint32_t x = 0; x < w; x++)
            dst[x] = row[(size_t)x * ni + q];
    }
}

static mcs_result pack_pixels(const struct pack_ctx *c)
{
    const struct mcs_denoise_packed *pk = c->pk;
    const size_t row_floats = (size_t)pk->geom.width * pk->plan.ninput + 1;
    mcs_result rc = MCS_OK;
#pragma omp parallel
    {
        struct tn_cache *tc = malloc(sizeof *tc);
        float *row = malloc(row_floats * sizeof *row);
        if (tc)
            memset(tc->valid, 0, sizeof tc->valid);
        if (!tc || !row) {
#pragma omp atomic write
            rc = MCS_ERR_OUT_OF_MEMORY;
        }
#pragma omp for schedule(static)
        for (uint32_t y = 0; y < pk->geom.height; y++)
            if (tc && row)
                pack_row(c, y, tc, row);
        free(tc);
        free(row);
    }
    return rc;
}

/*
 * Sample-count factors (§4.4, §5.4). Adaptive: a = n/n_max, b = (n−1)/(n_max−1) over usable
 * pixels, so with uniform n they are exactly 1 and the adaptive variants compute their twins'
 * arithmetic; normalising by a frame-global constant leaves every ratio S/W unchanged.
 */
static void pack_factors(struct mcs_denoise_packed *pk, const uint32_t *n, const bool *stored)
{
    const struct mcs_denoise_plan *p = &pk->plan;
    const size_t npix = (size_t)pk->geom.width * pk->geom.height;
    uint32_t nmax_mean = MCS_DENOISE_MIN_N_MEAN, nmax_var = MCS_DENOISE_MIN_N_VAR;
    const uint8_t unusable = MCS_DENOISE_FLAG_NONFINITE | MCS_DENOISE_FLAG_FALLBACK;
    for (size_t i = 0; i < npix; i++) {
        if (pk->flags[i] & unusable)
            continue;
        nmax_mean = n[i] > nmax_mean ? n[i] : nmax_mean;
        nmax_var = n[i] > nmax_var ? n[i] : nmax_var;
    }
    const int32_t fm = p->plane[MCS_DENOISE_P_FACTOR_MEAN][0];
    const int32_t fv = p->plane[MCS_DENOISE_P_FACTOR_VAR][0];
    const int32_t am = fm >= 0 && stored[fm] ? fm : -1;
    const int32_t av = fv >= 0 && stored[fv] ? fv : -1;
    const uint8_t no_mean = unusable | MCS_DENOISE_FLAG_NO_MEAN;
    const uint8_t no_var = unusable | MCS_DENOISE_FLAG_NO_VAR;
#pragma omp parallel for schedule(static)
    for (uint32_t y = 0; y < pk->geom.height; y++) {
        for (uint32_t x = 0; x < pk->geom.width; x++) {
            const size_t i = (size_t)y * pk->geom.width + x;
            const ptrdiff_t at = mcs_denoise_index(&pk->geom, (int32_t)x, (int32_t)y);
            const double dn = (double)n[i];
            if (am >= 0)
                mcs_denoise_plane(pk, am)[at] = (pk->flags[i] & no_mean) ? 0.0f
                                                : p->adaptive            ? (float)(dn / nmax_mean)
                                                                         : 1.0f;
            if (av >= 0)
                mcs_denoise_plane(pk, av)[at] = (pk->flags[i] & no_var) ? 0.0f
                                                : p->adaptive
                                                    ? (float)((dn - 1.0) / (nmax_var - 1.0))
                                                    : 1.0f;
        }
    }
}

/* Value of ascending rank CAP_RANK of the nine: a 25-comparator sorting network for nine
 * (Knuth, TAOCP 5.3.4; checked on all 2^9 0-1 inputs), each comparator a branch-free
 * min/max. The sorted values are those of any sort, so the rank is the same float; an
 * insertion sort's data-dependent branches mispredicted about every other compare and made
 * this floor the largest part of pack. */
#if defined(__GNUC__) && !defined(__clang__)
/* no-trapping-math lets GCC if-convert the comparators into minss/maxss; it changes no value
 * (IEEE results stay the same; only FP exceptions become unobservable) */
#define BRANCH_FREE __attribute__((optimize("no-trapping-math")))
#else
#define BRANCH_FREE
#endif
_Static_assert(CAP_WINDOW == 9, "rank9's network sorts nine values");
BRANCH_FREE static float rank9(float *v)
{
    static const uint8_t net[][2] = {{0, 3}, {1, 7}, {2, 5}, {4, 8}, {0, 7}, {2, 4}, {3, 8},
                                     {5, 6}, {0, 2}, {1, 3}, {4, 5}, {7, 8}, {1, 4}, {3, 6},
                                     {5, 7}, {0, 1}, {2, 4}, {3, 5}, {6, 8}, {2, 3}, {4, 5},
                                     {6, 7}, {1, 2}, {3, 4}, {5, 6}};
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC unroll 25 /* constant indices: v stays in registers, min/max become minss/maxss */
#endif
    for (size_t c = 0; c < sizeof net / sizeof net[0]; c++) {
        const float a = v[net[c][0]], b = v[net[c][1]];
        v[net[c][0]] = b < a ? b : a;
        v[net[c][1]] = a < b ? b : a;
    }
    return v[CAP_RANK];
}

/* The 3×3 rank-CAP_RANK value of plane src around (x, y), clamped to the image. */
static float cap_local(const struct mcs_denoise_geom *g, const float *src, int32_t x, int32_t y)
{
    float v[CAP_WINDOW];
    int at = 0;
    for (int32_t dy = -1; dy <= 1; dy++)
        for (int32_t dx = -1; dx <= 1; dx++) {
            const int32_t xx = x + dx < 0 ? 0 : x + dx >= (int32_t)g->width ? x : x + dx;
            const int32_t yy = y + dy < 0 ? 0 : y + dy >= (int32_t)g->height ? y : y + dy;
            v[at++] = src[mcs_denoise_index(g, xx, yy)];
        }
    return rank9(v);
}

/*
 * A heavy-tailed pixel of the MCL family keeps its uncorrected s² in the LEV planes (VARL,
 * LNS2L) of test k, channel ch (lib/DENOISE.md "Guard", "LEV at a heavy pixel"). The LEV
 * correction subtracts 4·MAD·(|σx| + |σy|), the variance a linear gradient over the pixel
 * would explain; one huge sample F among n correlates with its own sub-pixel position by
 * chance, and the subtraction ≈ 8F²(n−1)/n³·(|Δu| + |Δv|) against s² ≈ F²(n−1)/n² clamps s²_LEV
 * to 0 at n = 4 about every other time: the firefly's own interval then accepts no neighbour
 * and it is kept at full brightness. Its uncorrected s² makes it a centre like any other
 * variant's firefly (averaged away in its own pixel); as a pass-L neighbour its s² is bounded
 * by the centres' caps (the discriminator's min(TN·varCD, C)).
 */
static void guard_unlev(const struct pack_ctx *c, uint32_t k, uint32_t ch, uint32_t x, uint32_t y)
{
    struct mcs_denoise_packed *pk = c->pk;
    const struct mcs_denoise_plan *p = &pk->plan;
    const uint32_t i = y * pk->geom.width + x;
    const int32_t varl = plane_of(p, MCS_DENOISE_P_VARL, k, ch);
    const int32_t lnl = plane_of(p, MCS_DENOISE_P_LNS2L, k, ch);
    const uint8_t unusable = MCS_DENOISE_FLAG_NONFINITE | MCS_DENOISE_FLAG_FALLBACK;
    if (varl < 0 || (pk->flags[i] & unusable))
        return;
    struct mcs_moments m;
    struct mcs_derived d;
    const uint32_t t = p->transform[k];
    mcs_frame_moments(c->f, i, t, ch, &m);
    mcs_moments_derive(c->f->n[i], &m, layout_has_cov(&c->f->layout, t), &d);
    if (!(m.var <= MCS_DENOISE_MAX_VAR))
        return;
    const ptrdiff_t at = mcs_denoise_index(&pk->geom, (int32_t)x, (int32_t)y);
    mcs_denoise_plane(pk, varl)[at] = (float)m.var;
    if (lnl >= 0)
        mcs_denoise_plane(pk, lnl)[at] = (float)lns2_or_zero(d.ln_s2);
}

/*
 * The guard's mean-test caps floored by the 4th largest cap of their 3×3 window: a cap
 * compares a neighbour's interval with the local typical one, not with the centre's own s²
 * alone, which at small n is often small by chance or exactly 0 (all samples equal). Up to
 * three fireflies (or highlight pixels beside a straight edge) among the nine never set it.
 * First, for the MCL family, pack_unlev (≈ 0.5 % of pixels under local homogeneity).
 */
/*
 * The MCL family's heavy pixels of test k, channel ch, from the unfloored caps `cap`: the
 * uncorrected s² behind a cap is cap/(c_λ(n)·t²/n) (into s2, a plane-sized scratch), and a pixel
 * whose s² exceeds c(n) times the 4th largest s² of its 3×3 window gets guard_unlev. On s², not
 * on the intervals: under adaptive sampling t²/n differs between neighbours by itself.
 */
static void pack_unlev(const struct pack_ctx *c, uint32_t k, uint32_t ch, const float *cap,
                       float *s2)
{
    struct mcs_denoise_packed *pk = c->pk;
    const struct mcs_denoise_plan *p = &pk->plan;
    const float *tn = mcs_denoise_plane(pk, p->plane[MCS_DENOISE_P_TN][0]);
#pragma omp parallel for schedule(static)
    for (uint32_t y = 0; y < pk->geom.height; y++)
        for (uint32_t x = 0; x < pk->geom.width; x++) {
            const ptrdiff_t at = mcs_denoise_index(&pk->geom, (int32_t)x, (int32_t)y);
            const uint32_t n = c->f->n[y * pk->geom.width + x];
            const double f = guard_cap_power(guard_cap_mean(n), p->lambda[k]) * tn[at];
            s2[at] = f > 0.0 ? (float)(cap[at] / f) : 0.0f;
        }
#pragma omp parallel for schedule(static)
    for (uint32_t y = 0; y < pk->geom.height; y++)
        for (uint32_t x = 0; x < pk->geom.width; x++) {
            const ptrdiff_t at = mcs_denoise_index(&pk->geom, (int32_t)x, (int32_t)y);
            const double m = cap_local(&pk->geom, s2, (int32_t)x, (int32_t)y);
            if (s2[at] > guard_cap_mean(c->f->n[y * pk->geom.width + x]) * m)
                guard_unlev(c, k, ch, x, y);
        }
}

static mcs_result pack_cap_floor(const struct pack_ctx *c)
{
    struct mcs_denoise_packed *pk = c->pk;
    const struct mcs_denoise_plan *p = &pk->plan;
    if (!p->guard)
        return MCS_OK;
    float *tmp = malloc(pk->geom.plane_stride * sizeof *tmp);
    float *s2 = p->pass_l ? malloc(pk->geom.plane_stride * sizeof *s2) : NULL;
    if (!tmp || (p->pass_l && !s2)) {
        free(tmp);
        free(s2);
        return MCS_ERR_OUT_OF_MEMORY;
    }
    for (uint32_t k = 0; k < p->ntests; k++)
        for (uint32_t ch = 0; ch < RGB; ch++) {
            float *cap = mcs_denoise_plane(pk, plane_of(p, MCS_DENOISE_P_DCAP, k, ch));
            memcpy(tmp, cap, pk->geom.plane_stride * sizeof *tmp);
            if (s2)
                pack_unlev(c, k, ch, tmp, s2);
#pragma omp parallel for schedule(static)
            for (uint32_t y = 0; y < pk->geom.height; y++)
                for (uint32_t x = 0; x < pk->geom.width; x++) {
                    const ptrdiff_t at = mcs_denoise_index(&pk->geom, (int32_t)x, (int32_t)y);
                    const float m = cap_local(&pk->geom, tmp, (int32_t)x, (int32_t)y);
                    cap[at] = cap[at] > m ? cap[at] : m;
                }
        }
    free(tmp);
    free(s2);
    return MCS_OK;
}

static void pack_counts(struct mcs_denoise_packed *pk)
{
    const size_t npix = (size_t)pk->geom.width * pk->geom.height;
    pk->nonfinite = pk->unfiltered = pk->fallback = 0;
    for (size_t i = 0; i < npix; i++) {
        if (pk->flags[i] & MCS_DENOISE_FLAG_NONFINITE)
            pk->nonfinite++;
        else if (pk->flags[i] & MCS_DENOISE_FLAG_FALLBACK)
            pk->fallback++;
        else if (pk->flags[i] & MCS_DENOISE_FLAG_NO_MEAN)
            pk->unfiltered++;
    }
}

/* Window offsets in loop order and their spatial exponents (§3.2, §12.1 inclusive window). */
static mcs_result pack_window(struct mcs_denoise_packed *pk)
{
    const int32_t r = MCS_DENOISE_RADIUS;
    const size_t side = 2 * (size_t)r + 1;
    pk->es = malloc(side * side * sizeof *pk->es);
    pk->off_dx = malloc(side * side * sizeof *pk->off_dx);
    pk->off_dy = malloc(side * side * sizeof *pk->off_dy);
    if (!pk->es || !pk->off_dx || !pk->off_dy)
        return MCS_ERR_OUT_OF_MEMORY;
    const double k = -1.0 / (2.0 * MCS_DENOISE_SIGMA_SPATIAL * MCS_DENOISE_SIGMA_SPATIAL);
    pk->noffsets = 0;
    for (int32_t dy = -r; dy <= r; dy++) {
        for (int32_t dx = -r; dx <= r; dx++) {
            const int32_t d2 = dx * dx + dy * dy;
            if (d2 > r * r)
                continue;
            pk->off_dx[pk->noffsets] = dx;
            pk->off_dy[pk->noffsets] = dy;
            pk->es[pk->noffsets] = (float)(k * d2);
            pk->noffsets++;
        }
    }
    return MCS_OK;
}

static void mark_rgb(bool *mark, int32_t first)
{
    for (int32_t c = 0; c < RGB && first >= 0; c++)
        mark[first + c] = true;
}

/*
 * The input planes the budget's pass U reads (mcs_denoise_plan_variance_only keeps pass 0
 * alone when it is pass U): the features of the range weight, its factor, each test's value,
 * threshold and cap triples and JB plane, and the s² it averages. False when the plan has no
 * such pass (then the budget's pack stores every plane, as without budget_only).
 */
static bool budget_reads(const struct mcs_denoise_plan *p, bool *mark)
{
    if (!p->info || p->info->adaptive != MCS_ADAPTIVE_DENOISED || !p->var_denoised ||
        p->npasses == 0 || p->pass[0].kind != MCS_DENOISE_PASS_VAR_U)
        return false;
    const struct mcs_denoise_pass *u = &p->pass[0];
    for (uint32_t q = 0; q < p->nfeat; q++)
        mark[p->plane[MCS_DENOISE_P_FEAT][0] + (int32_t)q] = true;
    if (u->factor >= 0)
        mark[u->factor] = true;
    for (uint32_t k = 0; k < u->ntests; k++) {
        mark_rgb(mark, u->value[k]);
        mark_rgb(mark, u->thresh[k]);
        mark_rgb(mark, u->cap[k]);
        if (u->jb[k] >= 0)
            mark[u->jb[k]] = true;
    }
    for (uint32_t q = 0; q < u->naccum; q++)
        mark[u->accum_src[q]] = true;
    return true;
}

/* Which input planes pack stores: all, or with budget_only those pass U reads. */
static mcs_result pack_keep(struct pack_ctx *c, bool budget)
{
    const struct mcs_denoise_plan *p = &c->pk->plan;
    const uint32_t ni = p->ninput ? p->ninput : 1;
    c->stored = calloc(ni, sizeof *c->stored);
    c->keep = malloc(ni * sizeof *c->keep);
    if (!c->stored || !c->keep)
        return MCS_ERR_OUT_OF_MEMORY;
    if (!(budget && budget_reads(p, c->stored)))
        for (uint32_t q = 0; q < p->ninput; q++)
            c->stored[q] = true;
    c->nkeep = 0;
    for (uint32_t q = 0; q < p->ninput; q++)
        if (c->stored[q])
            c->keep[c->nkeep++] = q;
    return MCS_OK;
}

static mcs_result geom_init(struct mcs_denoise_geom *g, uint32_t w, uint32_t h)
{
    if (w == 0 || h == 0)
        return MCS_ERR_INVALID_ARGUMENT;
    if (w > MAX_SIDE || h > MAX_SIDE)
        return MCS_ERR_TOO_BIG;
    g->width = w;
    g->height = h;
    g->pad = MCS_DENOISE_PAD;
    g->xoff = round_up(MCS_DENOISE_PAD, MCS_DENOISE_VEC);
    g->pitch = round_up(g->xoff + round_up(w, MCS_DENOISE_VEC) + g->pad, MCS_DENOISE_VEC);
    g->rows = h + 2 * g->pad;
    g->plane_stride = (size_t)g->pitch * g->rows;
    return MCS_OK;
}

static mcs_result frame_check(const struct mcs_frame *f)
{
    if (!f || !f->n || !f->rgb)
        return MCS_ERR_INVALID_ARGUMENT;
    if (!isfinite(f->scale) || !(f->scale > 0.0))
        return MCS_ERR_INVALID_ARGUMENT;
    return MCS_OK;
}

static mcs_result pack_alloc(struct mcs_denoise_packed *pk)
{
    const size_t stride = pk->geom.plane_stride;
    const size_t nplanes = pk->plan.nplanes ? pk->plan.nplanes : 1;
    if (stride > SIZE_MAX / sizeof(float) / nplanes)
        return MCS_ERR_TOO_BIG;
    const size_t bytes = stride * nplanes * sizeof(float);
    pk->data = aligned_alloc(ALIGN_BYTES, bytes);
    pk->flags = calloc((size_t)pk->geom.width * pk->geom.height, 1);
    if (!pk->data || !pk->flags)
        return MCS_ERR_OUT_OF_MEMORY;
    return pack_window(pk);
}

mcs_result mcs_denoise_pack(const struct mcs_frame *f, enum mcs_variant v,
                            const struct mcs_denoise_opts *opts, struct mcs_denoise_packed *out)
{
    if (!out)
        return MCS_ERR_INVALID_ARGUMENT;
    memset(out, 0, sizeof *out);
    mcs_result rc = frame_check(f);
    if (rc == MCS_OK)
        rc = mcs_denoise_plan_init(v, &f->layout, opts, &out->plan);
    if (rc == MCS_OK)
        rc = geom_init(&out->geom, f->width, f->height);
    if (rc == MCS_OK)
        rc = pack_alloc(out);
    const bool budget = opts && opts->budget_only;
    struct pack_ctx c = {.f = f, .pk = out, .npix = (size_t)f->width * f->height};
    if (rc == MCS_OK)
        rc = pack_keep(&c, budget);
    if (rc == MCS_OK)
        rc = pack_pixels(&c);
    if (rc == MCS_OK) {
        out->scale = f->scale;
        pack_factors(out, f->n, c.stored);
        pack_counts(out);
        rc = budget ? MCS_OK : pack_cap_floor(&c);
    }
    for (uint32_t j = 0; j < c.nkeep && rc == MCS_OK; j++)
        mcs_denoise_pad_fill(out, (int32_t)c.keep[j], 0, 0, f->width, f->height);
    free(c.keep);
    free(c.stored);
    if (rc != MCS_OK)
        mcs_denoise_packed_fini(out);
    return rc;
}

void mcs_denoise_packed_fini(struct mcs_denoise_packed *pk)
{
    if (!pk)
        return;
    free(pk->data);
    free(pk->flags);
    free(pk->es);
    free(pk->off_dx);
    free(pk->off_dy);
    memset(pk, 0, sizeof *pk);
}

/* Copy the row segment [lo, hi) (plane columns relative to the image) from row sy to row dy. */
static void copy_row(float *pl, const struct mcs_denoise_geom *g, int32_t lo, int32_t hi,
                     int32_t sy, int32_t dy)
{
    memcpy(pl + mcs_denoise_index(g, lo, dy), pl + mcs_denoise_index(g, lo, sy),
           (size_t)(hi - lo) * sizeof *pl);
}

void mcs_denoise_pad_fill(const struct mcs_denoise_packed *pk, int32_t p, uint32_t x0, uint32_t y0,
                          uint32_t x1, uint32_t y1)
{
    const struct mcs_denoise_geom *g = &pk->geom;
    float *pl = mcs_denoise_plane(pk, p);
    const int32_t w = (int32_t)g->width, h = (int32_t)g->height;
    const int32_t left = -(int32_t)g->xoff, right = (int32_t)(g->pitch - g->xoff);
    const bool at_left = x0 == 0, at_right = x1 == g->width;
    /* Columns left and right of the image, for the rows of the rectangle. */
    for (int32_t y = (int32_t)y0; y < (int32_t)y1; y++) {
        float *row = pl + mcs_denoise_index(g, 0, y);
        for (int32_t x = left; x < 0 && at_left; x++)
            row[x] = row[0];
        for (int32_t x = w; x < right && at_right; x++)
            row[x] = row[w - 1];
    }
    /* Rows above and below, from the (now padded) first and last image rows. */
    const int32_t lo = at_left ? left : (int32_t)x0;
    const int32_t hi = at_right ? right : (int32_t)x1;
    for (int32_t y = -(int32_t)g->pad; y < 0 && y0 == 0; y++)
        copy_row(pl, g, lo, hi, 0, y);
    for (int32_t y = h; y < h + (int32_t)g->pad && y1 == g->height; y++)
        copy_row(pl, g, lo, hi, h - 1, y);
}
