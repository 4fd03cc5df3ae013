/*
 * mcs_stats: per-pixel online statistics (ALGORITHM.md §2.3, §2.5, §4, §12.1).
 *
 * Workload: add runs once per camera sample (billions per frame), merge once per pixel and
 * tile result, finalize once per pixel and iteration. A pixel's record is layout.nplanes
 * doubles (AoS), so one sample touches one contiguous ~400-byte record.
 *
 * Both hot paths are written once, as inline helpers over one transform block. Every variant's
 * blocks use a prefix mask ({μ}, {μ, M2}, ..., the full 7-set), and each prefix mask gets its own
 * constant-mask instance of the helpers, with no per-statistic branch; any other mask runs the
 * same helpers with the layout's mask and plane table. Add computes the three channels as SIMD
 * lane pairs (R, G) and (B, 0); the MCL layout takes ≈36 ns per sample (tests/bench/RESULTS.md).
 *
 * Numerical contract: μ, M2, M3, M4, Cx, Cy and the G-buffer means are exact in double up to
 * rounding, in add (Meng's sequential order) and merge (Pébay's pairwise formulas, written with
 * the weight fractions n_A/n, n_B/n so no product of counts is formed). M1 is the online
 * approximation of §2.3; its merge is an approximation documented at block_merge().
 */
#include "mcs_stats.h"

#include <float.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "mcs_cpu.h"

#define POS_CENTRE      0.5                  /* known mean of a uniform in-pixel position */
#define POS_MAX         0x1.fffffffffffffp-1 /* largest double below 1: positions live in [0, 1) */
#define LAMBDA_IDENTITY 1.0
#define KURTOSIS_NORMAL 3.0 /* neutral K: a normal distribution, so JB = 0 */
#define JB_DIVISOR      6.0 /* JB = (n/6)(g1² + (K − 3)²/4), Eq. 10 */
#define JB_KURT_DIVISOR 4.0
#define LEV_FACTOR      4.0 /* s²_LEV = s² − 4·MAD·(|σx| + |σy|), Eq. 17 */
#define M3_COEF         3.0 /* Meng / Pébay polynomial coefficients */
#define M4_COEF_M3      4.0
#define M4_COEF_M2      6.0
#define BONETT_SE_SHIFT 3.0 /* se² = (K − (n − 3)/n)/(n − 1) */

#define ALBEDO_N 3 /* albedo planes R, G, B */
#define NORMAL_N 3 /* normal planes X, Y, Z */
#define MAX_RECORD_PLANES                                                                          \
    (2 + MCS_LAYOUT_MAX_TRANSFORMS * MCS_STAT_COUNT * MCS_CHANNELS + ALBEDO_N + NORMAL_N + 1)
#define GREY_YES 1 /* grey-mode byte of a pixel whose samples were all grey */

/*
 * Prefix masks: {mean}, {mean, M2}, ..., the full 7-set, i.e. the first `len` statistics of
 * enum mcs_stat. Every variant's transform blocks are prefix masks. Their planes follow the
 * mean plane contiguously in enum order, so prefix_offsets serves them all, and dispatching on
 * a constant mask lets the compiler drop every per-statistic branch of the inline helpers.
 */
#define PREFIX_MASK(len)  ((1u << (len)) - 1u)
#define PREFIX_LENGTHS(X) X(1) X(2) X(3) X(4) X(5) X(6) X(7)
_Static_assert(PREFIX_MASK(MCS_STAT_COUNT) == MCS_STATS_FULL, "the full set is a prefix mask");

#define PREFIX_OFFSET(s) ((s)*MCS_CHANNELS) /* plane of stat s relative to the mean plane */
static const uint32_t prefix_offsets[MCS_STAT_COUNT] = {
    PREFIX_OFFSET(MCS_STAT_MEAN), PREFIX_OFFSET(MCS_STAT_M2), PREFIX_OFFSET(MCS_STAT_M3),
    PREFIX_OFFSET(MCS_STAT_M4),   PREFIX_OFFSET(MCS_STAT_CX), PREFIX_OFFSET(MCS_STAT_CY),
    PREFIX_OFFSET(MCS_STAT_M1)};

static inline int has(uint32_t mask, enum mcs_stat s)
{
    return (mask & MCS_STAT_BIT(s)) != 0;
}

/* ---------------------------------------------------------------- lifecycle */

mcs_result mcs_stats_init(struct mcs_stats *st, const struct mcs_layout *layout, uint32_t width,
                          uint32_t height)
{
    if (!st)
        return MCS_ERR_MISSING_CONTEXT;
    memset(st, 0, sizeof *st);
    if (!layout || width == 0 || height == 0)
        return MCS_ERR_INVALID_ARGUMENT;
    struct mcs_layout l = *layout;
    mcs_result r = mcs_layout_finish(&l, NULL); /* validate; recomputes the same offsets */
    if (r != MCS_OK)
        return r;
    const size_t pixels = (size_t)width * height;
    if (pixels / width != height || pixels > SIZE_MAX / sizeof(double) / l.nplanes)
        return MCS_ERR_TOO_BIG;
    st->count = calloc(pixels, sizeof *st->count);
    st->acc = calloc(pixels * l.nplanes, sizeof *st->acc);
    if (!st->count || !st->acc) {
        free(st->count);
        free(st->acc);
        memset(st, 0, sizeof *st);
        return MCS_ERR_OUT_OF_MEMORY;
    }
    st->layout = l;
    st->width = width;
    st->height = height;
    return MCS_OK;
}

mcs_result mcs_stats_init_like(struct mcs_stats *st, const struct mcs_stats *model, uint32_t width,
                               uint32_t height)
{
    if (!model)
        return MCS_ERR_INVALID_ARGUMENT;
    mcs_result r = mcs_stats_init(st, &model->layout, width, height);
    if (r == MCS_OK && model->grey && (r = mcs_stats_grey_begin(st)) != MCS_OK)
        mcs_stats_fini(st);
    return r;
}

mcs_result mcs_stats_grey_begin(struct mcs_stats *st)
{
    if (!st || !st->count)
        return MCS_ERR_INVALID_ARGUMENT;
    const size_t pixels = (size_t)st->width * st->height;
    for (size_t i = 0; i < pixels; i++)
        if (st->count[i])
            return MCS_ERR_INVALID_ARGUMENT; /* its G and B planes are not zeros */
    if (!st->grey && !(st->grey = malloc(pixels)))
        return MCS_ERR_OUT_OF_MEMORY;
    memset(st->grey, GREY_YES, pixels);
    return MCS_OK;
}

void mcs_stats_fini(struct mcs_stats *st)
{
    if (!st)
        return;
    free(st->count);
    free(st->acc);
    free(st->grey);
    memset(st, 0, sizeof *st);
}

void mcs_stats_clear(struct mcs_stats *st)
{
    const size_t pixels = (size_t)st->width * st->height;
    if (st->count)
        memset(st->count, 0, pixels * sizeof *st->count);
    if (st->acc)
        memset(st->acc, 0, pixels * st->layout.nplanes * sizeof *st->acc);
    if (st->grey)
        memset(st->grey, GREY_YES, pixels);
    memset(st->rejected, 0, sizeof st->rejected);
}

/* ---------------------------------------------------------------- grey records */

/* Copy channel 0 of every statistic into channels 1 and 2: the RGB record a grey one stands
 * for (its G and B planes are not read before this). */
static void record_fill_channels(const struct mcs_layout *l, double *rec)
{
    for (uint32_t k = 0; k < l->ntransforms; k++)
        for (int s = 0; s < MCS_STAT_COUNT; s++) {
            const uint32_t p = l->plane[k][s];
            if (p == MCS_LAYOUT_NO_PLANE)
                continue;
            for (int c = 1; c < MCS_CHANNELS; c++)
                rec[p + c] = rec[p];
        }
}

/* The planes of a channel-0 record, in record order: every plane but the G and B planes of
 * the statistics (grey[j] = full[map[j]]); returns their number. */
static uint32_t grey_plane_map(const struct mcs_layout *l, uint32_t *map)
{
    uint32_t j = 0;
    for (uint32_t p = 0; p < l->nplanes; p++) {
        int skip = 0;
        for (uint32_t k = 0; k < l->ntransforms && !skip; k++)
            for (int s = 0; s < MCS_STAT_COUNT && !skip; s++) {
                const uint32_t first = l->plane[k][s];
                skip = first != MCS_LAYOUT_NO_PLANE && p > first && p < first + MCS_CHANNELS;
            }
        if (!skip)
            map[j++] = p;
    }
    return j;
}

int mcs_stats_all_grey(const struct mcs_stats *st)
{
    if (!st->grey)
        return 0;
    const size_t pixels = (size_t)st->width * st->height;
    for (size_t i = 0; i < pixels; i++)
        if (!st->grey[i])
            return 0;
    return 1;
}

void mcs_stats_records_full(const struct mcs_stats *st, double *out)
{
    const size_t pixels = (size_t)st->width * st->height, np = st->layout.nplanes;
    memcpy(out, st->acc, pixels * np * sizeof *out);
    if (st->grey)
        for (size_t i = 0; i < pixels; i++)
            if (st->grey[i])
                record_fill_channels(&st->layout, out + i * np);
}

void mcs_stats_records_grey(const struct mcs_stats *st, double *out)
{
    uint32_t map[MAX_RECORD_PLANES];
    const uint32_t ng = grey_plane_map(&st->layout, map);
    const size_t pixels = (size_t)st->width * st->height, np = st->layout.nplanes;
    for (size_t i = 0; i < pixels; i++)
        for (uint32_t j = 0; j < ng; j++)
            out[i * ng + j] = st->acc[i * np + map[j]];
}

void mcs_stats_expand_grey_records(struct mcs_stats *st)
{
    uint32_t map[MAX_RECORD_PLANES];
    double tmp[MAX_RECORD_PLANES];
    const struct mcs_layout *l = &st->layout;
    const uint32_t ng = grey_plane_map(l, map);
    const size_t pixels = (size_t)st->width * st->height, np = l->nplanes;
    /* Last pixel first: full record i starts at or after grey record i, so it only covers grey
     * records already expanded and its own, which tmp holds. */
    for (size_t i = pixels; i-- > 0;) {
        memcpy(tmp, st->acc + i * ng, ng * sizeof *tmp);
        double *rec = st->acc + i * np;
        for (uint32_t j = 0; j < ng; j++)
            rec[map[j]] = tmp[j];
        record_fill_channels(l, rec);
    }
    free(st->grey);
    st->grey = NULL;
}

/* ---------------------------------------------------------------- add */

/*
 * Two-lane SIMD through the GCC/Clang vector extension: SSE2 on x86-64 (NEON on arm64) at every
 * optimisation level, where auto-vectorising three-channel code is unreliable (measured: -O2
 * keeps it scalar). The three channels travel as lanes (R, G) and (B, 0) from the sample to
 * the accumulators, never through a small array (a 16-byte load of two 8-byte stores stalls
 * store forwarding). Lane arithmetic is the scalar arithmetic element by element, so results do
 * not depend on this choice; the padding lane is 0 and computes zeros.
 */
#if !defined(__GNUC__)
#error "mcs_stats.c needs the GCC/Clang vector extension (vector_size)"
#endif
typedef double lane2 __attribute__((vector_size(2 * sizeof(double))));
typedef int64_t lane2i __attribute__((vector_size(2 * sizeof(int64_t))));
#define LANE_PAIR   2 /* both lanes of a lane2 are data */
#define LANE_SINGLE 1 /* the second lane is padding */

/* The hot helpers must inline wherever they are called with constant masks and lane counts:
 * that is what removes their branches (-O2's inliner declines some of them otherwise). */
#define HOT static inline __attribute__((always_inline))

/* The ingest's loops (tile screen, tile merge) are inline bodies instantiated twice, for AVX2
 * and for the baseline (no -march flag), and mcs_cpu_avx2() picks one per call: the CPU's
 * choice, or the baseline where $MCSTAT_NO_AVX2 or a test asks for it, so the baseline's bits
 * are checked on this CPU too (test_stats). The AVX2 instance computes with four-lane vectors,
 * the baseline with the scalar formulas (block_merge, plane_ok's comparisons): GCC lowers the
 * four-lane vectors to SSE2 through the stack and element-wise compares, which ran the screen
 * and the merge 3x slower than scalar code. Both give the same bits, lane arithmetic being
 * scalar arithmetic. */
enum ingest_form {
    FORM_SCALAR = 0, /* the baseline instance, and every caller outside the ingest's loops */
    FORM_LANES = 1,  /* the AVX2 instance */
};
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__)
#define INGEST_AVX2   1
#define INGEST_TARGET __attribute__((target("avx2"), noinline)) static
#else
#define INGEST_AVX2 0
#endif

/* One sample's three channels as lanes. */
struct rgb_lanes {
    lane2 rg; /* R, G */
    lane2 b;  /* B, 0 */
};

HOT lane2 splat(double x)
{
    return (lane2){x, x};
}

HOT lane2 lane_select(lane2i mask, lane2 yes, lane2 no)
{
    return (lane2)(((lane2i)yes & mask) | ((lane2i)no & ~mask));
}

HOT lane2 lane_abs(lane2 v)
{
    const lane2i magnitude = {INT64_MAX, INT64_MAX}; /* every bit but the sign */
    return (lane2)((lane2i)v & magnitude);
}

/* max(v, 0) with −0 mapped to +0 (the lanes of a sanitised sample). */
HOT lane2 lane_positive(lane2 v)
{
    const lane2 zero = {0.0, 0.0};
    return (lane2)((lane2i)v & (v > zero));
}

/* Load nl (1 or 2) doubles; the padding lane is 0. */
HOT lane2 lane_load(const double *p, int nl)
{
    if (nl == LANE_PAIR) {
        lane2 v;
        memcpy(&v, p, sizeof v);
        return v;
    }
    return (lane2){p[0], 0.0};
}

/* Store nl doubles with the width lane_load reads them, so that the next sample's loads of the
 * same pixel are forwarded from these stores. */
HOT void lane_store(double *p, lane2 v, int nl)
{
    if (nl == LANE_PAIR)
        memcpy(p, &v, sizeof v);
    else
        p[0] = v[0];
}

/* acc[p .. p+nl) += inc */
HOT void lane_accumulate(double *p, lane2 inc, int nl)
{
    lane_store(p, lane_load(p, nl) + inc, nl);
}

/* Unshifted Box-Cox x^λ/λ of one value, x ≥ 0 (dividing by 0.5 or 0.25 is exact). */
HOT double box_cox(double x, double lambda)
{
    return lambda == LAMBDA_IDENTITY ? x : mcs_pow_lambda(x, lambda) / lambda;
}

/* Box-Cox of the three channels, clamped to MCS_STATS_VALUE_MAX (mcs_stats.h); a grey sample
 * (R = G = B) computes the single lane b, which is all a grey add reads. */
HOT struct rgb_lanes box_cox_lanes(const struct rgb_lanes *x, double lambda, int grey)
{
    const lane2 vmax = splat(MCS_STATS_VALUE_MAX);
    struct rgb_lanes t = *x;
    if (lambda != LAMBDA_IDENTITY) {
        if (!grey)
            t.rg = (lane2){box_cox(x->rg[0], lambda), box_cox(x->rg[1], lambda)};
        t.b = (lane2){box_cox(x->b[0], lambda), 0.0};
    }
    if (!grey)
        t.rg = lane_select(t.rg < vmax, t.rg, vmax);
    t.b = lane_select(t.b < vmax, t.b, vmax);
    return t;
}

/* R == G == B of a sanitised sample (finite, −0 mapped to +0: == is bit equality). */
HOT int lanes_grey(const struct rgb_lanes *v)
{
    return v->rg[0] == v->rg[1] && v->rg[0] == v->b[0];
}

/* §12.1: any non-finite component → the whole sample is 0; else negatives clamp to 0. */
HOT struct rgb_lanes sanitise(struct mcs_stats *st, const double in[MCS_CHANNELS])
{
    const struct rgb_lanes zero = {{0.0, 0.0}, {0.0, 0.0}};
    if (!(isfinite(in[0]) && isfinite(in[1]) && isfinite(in[2]))) {
        st->rejected[MCS_REJECT_NONFINITE]++;
        return zero;
    }
    if (in[0] < 0.0 || in[1] < 0.0 || in[2] < 0.0)
        st->rejected[MCS_REJECT_NEGATIVE]++;
    const struct rgb_lanes v = {lane_positive(lane_load(in, LANE_PAIR)),
                                lane_positive(lane_load(in + 2, LANE_SINGLE))};
    return v;
}

/* Position relative to the pixel centre, clamped into [0, 1) first (NaN → 0). */
static inline double centred_position(double u)
{
    if (!(u >= 0.0))
        u = 0.0;
    if (u > POS_MAX)
        u = POS_MAX;
    return u - POS_CENTRE;
}

/*
 * What one sample contributes, shared by every channel and transform block: the per-sample
 * factors of Meng's update (below), computed once instead of once per channel.
 */
struct sample_ctx {
    lane2 inv_n;  /* 1/n, n already incremented */
    lane2 k2;     /* 1 − 1/n:   d·(d − dn) = d²·k2 */
    lane2 k3;     /* 1 − 1/n²:  d·(d² − dn²) = d³·k3 */
    lane2 k4;     /* 1 − 1/n³:  d·(d³ − dn³) = d⁴·k4 */
    lane2 c3;     /* −3/n:      −3·dn = d·c3 */
    lane2 c4;     /* −4/n */
    lane2 c6;     /* −6/n²:     −6·dn² = d²·c6 */
    lane2 m1_w;   /* sqrt(1 − 1/n): sqrt(d·(d − dn)) = |d|·m1_w */
    lane2 wu, wv; /* co-moment weights, see lanes_add */
};

HOT void sample_ctx_init(struct sample_ctx *sc, double inv, double pu, double pv, double su,
                         double sv)
{
    const double inv2 = inv * inv, k2 = 1.0 - inv;
    sc->inv_n = splat(inv);
    sc->k2 = splat(k2);
    sc->k3 = splat(1.0 - inv2);
    sc->k4 = splat(1.0 - inv2 * inv);
    sc->c3 = splat(-M3_COEF * inv);
    sc->c4 = splat(-M4_COEF_M3 * inv);
    sc->c6 = splat(-M4_COEF_M2 * inv2);
    sc->m1_w = splat(sqrt(k2));
    sc->wu = splat(k2 * pu - inv * su);
    sc->wv = splat(k2 * pv - inv * sv);
}

/*
 * Meng's sequential update (§2.3) of lanes c0 .. c0+nl of one transform block; `off` gives
 * each statistic's plane relative to r. With d = x − μ_old and dn = d/n:
 *   μ  += dn
 *   M2 += d·(d − dn)                         = d²·k2
 *   M3 += d·(d² − dn²) − 3·dn·M2  (M2 new)   = d³·k3 + d·c3·M2
 *   M4 += d·(d³ − dn³) − 4·dn·M3 − 6·dn²·M2  (M3, M2 new) = d⁴·k4 + d·c4·M3 + d²·c6·M2
 * Each line uses the moments the line before has just updated: this order is exact, the
 * Pébay order with these coefficients is not. The per-sample factors k, c are hoisted out of
 * the channel loop (sample_ctx), and each increment is added to its accumulator once.
 * The co-moments are exact (§12.1): C += (x − x̄_new)(u − ½) + (x̄_old − x̄_new)·S_u,old with
 * x − x̄_new = d·(1 − 1/n) and x̄_old − x̄_new = −d/n, i.e. C += d·w_u with
 * w_u = (1 − 1/n)(u − ½) − S_u,old/n, one weight per sample for every channel and transform.
 * n = 1 gives k = 0 and w = 0, so M2, M3, M4, C are exactly 0; a constant pixel has d = 0.
 */
HOT void lanes_add(double *restrict r, const uint32_t *off, uint32_t mask, lane2 x,
                   const struct sample_ctx *sc, int c0, int nl)
{
    double *const p_mu = r + off[MCS_STAT_MEAN] + c0;
    const lane2 mu = lane_load(p_mu, nl);
    const lane2 d = x - mu, d2 = d * d;
    lane_store(p_mu, mu + d * sc->inv_n, nl);
    if (has(mask, MCS_STAT_M2)) {
        double *const p2 = r + off[MCS_STAT_M2] + c0;
        const lane2 m2 = lane_load(p2, nl) + d2 * sc->k2;
        lane_store(p2, m2, nl);
        if (has(mask, MCS_STAT_M3)) {
            double *const p3 = r + off[MCS_STAT_M3] + c0;
            const lane2 m3 = lane_load(p3, nl) + (d2 * d * sc->k3 + d * sc->c3 * m2);
            lane_store(p3, m3, nl);
            if (has(mask, MCS_STAT_M4))
                lane_accumulate(r + off[MCS_STAT_M4] + c0,
                                d2 * d2 * sc->k4 + d * sc->c4 * m3 + d2 * sc->c6 * m2, nl);
        }
    }
    if (has(mask, MCS_STAT_CX))
        lane_accumulate(r + off[MCS_STAT_CX] + c0, d * sc->wu, nl);
    if (has(mask, MCS_STAT_CY))
        lane_accumulate(r + off[MCS_STAT_CY] + c0, d * sc->wv, nl);
    if (has(mask, MCS_STAT_M1))
        lane_accumulate(r + off[MCS_STAT_M1] + c0, lane_abs(d) * sc->m1_w, nl);
}

/* One transform block: channels (R, G) as a pair, B as a single lane; a grey sample adds its
 * value (lane b, equal to R) to channel 0 alone, with the arithmetic of the RGB lanes. */
HOT void block_add(double *restrict r, const uint32_t *off, uint32_t mask,
                   const struct rgb_lanes *x, const struct sample_ctx *sc, int grey)
{
    if (grey) {
        lanes_add(r, off, mask, x->b, sc, 0, LANE_SINGLE);
        return;
    }
    lanes_add(r, off, mask, x->rg, sc, 0, LANE_PAIR);
    lanes_add(r, off, mask, x->b, sc, 2, LANE_SINGLE);
}

HOT double feature_value(float f)
{
    return isfinite(f) ? (double)f : 0.0; /* non-finite features enter as 0 */
}

/* Running means g ← g + (f − g)/n of three features. */
HOT void features3_add(double *g, const float f[3], lane2 inv_n)
{
    const lane2 a = {feature_value(f[0]), feature_value(f[1])};
    const lane2 b = {feature_value(f[2]), 0.0};
    lane_accumulate(g, (a - lane_load(g, LANE_PAIR)) * inv_n, LANE_PAIR);
    lane_accumulate(g + 2, (b - lane_load(g + 2, LANE_SINGLE)) * inv_n, LANE_SINGLE);
}

HOT void sample_features_add(const struct mcs_layout *l, double *rec, const struct mcs_sample *s,
                             const struct sample_ctx *sc)
{
    if (l->plane_albedo != MCS_LAYOUT_NO_PLANE)
        features3_add(rec + l->plane_albedo, s->albedo, sc->inv_n);
    if (l->plane_normal != MCS_LAYOUT_NO_PLANE)
        features3_add(rec + l->plane_normal, s->normal, sc->inv_n);
    if (l->plane_depth != MCS_LAYOUT_NO_PLANE) {
        const lane2 v = {feature_value(s->depth), 0.0};
        double *g = rec + l->plane_depth;
        lane_accumulate(g, (v - lane_load(g, LANE_SINGLE)) * sc->inv_n, LANE_SINGLE);
    }
}

/* Transform k's block, through the constant-mask instance of its prefix mask if it has one. */
HOT void transform_add(double *rec, const struct mcs_layout *l, uint32_t k,
                       const struct rgb_lanes *t, const struct sample_ctx *sc, int grey)
{
    double *const base = rec + l->plane[k][MCS_STAT_MEAN];
    switch (l->stats[k]) {
#define ADD_PREFIX(len)                                                                            \
    case PREFIX_MASK(len):                                                                         \
        block_add(base, prefix_offsets, PREFIX_MASK(len), t, sc, grey);                            \
        return;
        PREFIX_LENGTHS(ADD_PREFIX)
#undef ADD_PREFIX
    default:
        block_add(rec, l->plane[k], l->stats[k], t, sc, grey);
    }
}

/* Every transform block of one sample; grey is a constant at both call sites. */
HOT void transforms_add(double *rec, const struct mcs_layout *l, const struct rgb_lanes *v,
                        const struct sample_ctx *sc, int grey)
{
    for (uint32_t k = 0; k < l->ntransforms; k++) {
        if (!l->stats[k])
            continue;
        const struct rgb_lanes t = box_cox_lanes(v, l->lambda[k], grey);
        transform_add(rec, l, k, &t, sc, grey);
    }
}

void mcs_stats_add(struct mcs_stats *st, uint32_t x, uint32_t y, const struct mcs_sample *s)
{
    const struct mcs_layout *l = &st->layout;
    const size_t px = (size_t)y * st->width + x;
    double *rec = st->acc + px * l->nplanes;
    const uint64_t n = ++st->count[px];
    const struct rgb_lanes v = sanitise(st, s->rgb);

    const int cov = l->plane_su != MCS_LAYOUT_NO_PLANE;
    double pu = 0.0, pv = 0.0, su = 0.0, sv = 0.0;
    if (cov) {
        pu = centred_position(s->u);
        pv = centred_position(s->v);
        su = rec[l->plane_su];
        sv = rec[l->plane_sv];
    }
    /* counts stay below 2^63: the signed conversion is one instruction, the unsigned is not */
    struct sample_ctx sc;
    sample_ctx_init(&sc, 1.0 / (double)(int64_t)n, pu, pv, su, sv);
    int grey = 0;
    if (st->grey && st->grey[px]) { /* grey mode; outside it one predictable branch */
        grey = lanes_grey(&v);
        if (!grey) { /* the first coloured sample: the pixel falls back to RGB */
            record_fill_channels(l, rec);
            st->grey[px] = 0;
        }
    }
    if (grey)
        transforms_add(rec, l, &v, &sc, 1);
    else
        transforms_add(rec, l, &v, &sc, 0);
    if (cov) {
        rec[l->plane_su] = su + pu;
        rec[l->plane_sv] = sv + pv;
    }
    sample_features_add(l, rec, s, &sc);
}

/* ---------------------------------------------------------------- merge */

/* Weights of one pixel merge A ⊕ B, n = n_A + n_B, both > 0. */
struct merge_ctx {
    double fa, fb;   /* n_A/n, n_B/n */
    double nab;      /* n_A·n_B/n (≤ min(n_A, n_B): no product of counts is formed) */
    double sqrt_nab; /* for the M1 cross term */
    double su_a, sv_a, su_b, sv_b; /* position sums of the operands */
    int b_heavier;                 /* n_B > n_A: the mean is corrected from B's side */
};

/* Mean of A ⊕ B from the side with more weight, so the correction term is the smaller one. */
static inline double merged_mean(double mu_a, double mu_b, double delta, const struct merge_ctx *m)
{
    return m->b_heavier ? mu_b - delta * m->fa : mu_a + delta * m->fb;
}

/*
 * Pairwise merge of one transform block, a ← a ⊕ b (Chan et al. 1979; Pébay 2008), with
 * δ = μ_B − μ_A and f_A = n_A/n, f_B = n_B/n:
 *   M2 = M2a + M2b + δ²·nab
 *   M3 = M3a + M3b + δ³·nab·(f_A − f_B) + 3δ(f_A·M2b − f_B·M2a)
 *   M4 = M4a + M4b + δ⁴·nab·(f_A² − f_A·f_B + f_B²) + 6δ²(f_A²·M2b + f_B²·M2a)
 *        + 4δ(f_A·M3b − f_B·M3a)
 *   C  = Ca + Cb + (x̄_A − x̄_AB)·S_u,A + (x̄_B − x̄_AB)·S_u,B = Ca + Cb + δ(f_A·S_u,B − f_B·S_u,A)
 * (§12.1; the mean differences are −δ·f_B and δ·f_A, formed without cancellation). A constant
 * pixel has δ = 0 and M2 = M3 = M4 = 0 on both sides, so it merges to exactly 0.
 *
 * M1 (design; the online M1 of §2.3 is not an exact statistic, so no exact merge exists):
 *   M1 = M1a + M1b + |δ|·sqrt(nab).
 * Why: the online M1 adds sqrt of each M2 increment; the cross term of the M2 merge is δ²·nab,
 * so the M1 cross term is its square root. With n_B = 1 this is exactly the online update
 * (|d|·sqrt((n−1)/n)), so folding single samples in by merge reproduces the stream; and for
 * i.i.d. normal data E|δ|·sqrt(nab) = σ·sqrt(2/π), which is the expected value of one online
 * term: the part B's first sample lost by starting a stream of its own. The merge is therefore
 * unbiased against the sequential stream for normal data, whatever the partition.
 * Bound: each term of Σ|x − c| is 1-Lipschitz in c and the combined mean moves each side's
 * centre by n_B|δ|/n (A) and n_A|δ|/n (B), so against the exact SAD_AB = Σ|x − x̄_AB|
 *   |M1_AB − SAD_AB| ≤ |M1a − SAD_A| + |M1b − SAD_B| + (2·nab + sqrt(nab))·|δ|
 * (this is what test_stats.c checks, recursively over a merge sequence).
 */
static inline void block_merge(double *restrict a, const double *restrict b, const uint32_t *off,
                               uint32_t mask, const struct merge_ctx *m)
{
    for (int c = 0; c < MCS_CHANNELS; c++) {
        const double mu_a = a[off[MCS_STAT_MEAN] + c], mu_b = b[off[MCS_STAT_MEAN] + c];
        const double delta = mu_b - mu_a;
        const double d2 = delta * delta;
        a[off[MCS_STAT_MEAN] + c] = merged_mean(mu_a, mu_b, delta, m);
        if (has(mask, MCS_STAT_M2)) {
            const double m2a = a[off[MCS_STAT_M2] + c], m2b = b[off[MCS_STAT_M2] + c];
            a[off[MCS_STAT_M2] + c] = m2a + m2b + d2 * m->nab;
            if (has(mask, MCS_STAT_M3)) {
                const double m3a = a[off[MCS_STAT_M3] + c], m3b = b[off[MCS_STAT_M3] + c];
                a[off[MCS_STAT_M3] + c] = m3a + m3b + d2 * delta * m->nab * (m->fa - m->fb) +
                                          M3_COEF * delta * (m->fa * m2b - m->fb * m2a);
                if (has(mask, MCS_STAT_M4)) {
                    const double fa2 = m->fa * m->fa, fb2 = m->fb * m->fb;
                    double *m4 = &a[off[MCS_STAT_M4] + c];
                    *m4 = *m4 + b[off[MCS_STAT_M4] + c] +
                          d2 * d2 * m->nab * (fa2 - m->fa * m->fb + fb2) +
                          M4_COEF_M2 * d2 * (fa2 * m2b + fb2 * m2a) +
                          M4_COEF_M3 * delta * (m->fa * m3b - m->fb * m3a);
                }
            }
        }
        if (has(mask, MCS_STAT_CX))
            a[off[MCS_STAT_CX] + c] +=
                b[off[MCS_STAT_CX] + c] + delta * (m->fa * m->su_b - m->fb * m->su_a);
        if (has(mask, MCS_STAT_CY))
            a[off[MCS_STAT_CY] + c] +=
                b[off[MCS_STAT_CY] + c] + delta * (m->fa * m->sv_b - m->fb * m->sv_a);
        if (has(mask, MCS_STAT_M1))
            a[off[MCS_STAT_M1] + c] += b[off[MCS_STAT_M1] + c] + fabs(delta) * m->sqrt_nab;
    }
}

/*
 * block_merge for a prefix mask with the three channels of each statistic as the lanes of one
 * four-lane vector (the fourth is padding, 0, and computes zeros): every lane runs the scalar
 * formula above operation for operation, with the scalar factors (f_A − f_B, f_A² − f_A·f_B +
 * f_B², ...) formed once as scalars, exactly as the scalar code forms them, so the bits are
 * block_merge's (contraction is off). One AVX2 operation per three scalar ones (the AVX2
 * instance of the ingest's merge only): the merge had become the ingest's largest compute cost once
 * validation was a screen (tests/bench/RESULTS.md "Service"). Vectors travel by pointer only (a
 * 32-byte vector passed by value changes the ABI between the AVX2 and baseline instances).
 */
typedef double chan_v __attribute__((vector_size(4 * sizeof(double))));
typedef int64_t chan_m __attribute__((vector_size(4 * sizeof(int64_t))));

HOT void chan_get(chan_v *v, const double *p)
{
    *v = (chan_v){p[0], p[1], p[2], 0.0};
}

HOT void chan_put(double *p, const chan_v *v)
{
    p[0] = (*v)[0];
    p[1] = (*v)[1];
    p[2] = (*v)[2];
}

/* |v| lane by lane, as fabs: the sign bit cleared. */
HOT void chan_abs(chan_v *out, const chan_v *v)
{
    chan_m bits;
    memcpy(&bits, v, sizeof bits);
    bits &= (chan_m){INT64_MAX, INT64_MAX, INT64_MAX, INT64_MAX};
    memcpy(out, &bits, sizeof bits);
}

/* merged_mean lane by lane. */
HOT void chan_mean(chan_v *out, const chan_v *mu_a, const chan_v *mu_b, const chan_v *delta,
                   const struct merge_ctx *m)
{
    if (m->b_heavier)
        *out = *mu_b - *delta * m->fa;
    else
        *out = *mu_a + *delta * m->fb;
}

HOT void block_merge_lanes(double *restrict a, const double *restrict b, uint32_t mask,
                           const struct merge_ctx *m)
{
    const uint32_t *off = prefix_offsets;
    chan_v mu_a, mu_b, mu;
    chan_get(&mu_a, a + off[MCS_STAT_MEAN]);
    chan_get(&mu_b, b + off[MCS_STAT_MEAN]);
    const chan_v delta = mu_b - mu_a;
    const chan_v d2 = delta * delta;
    chan_mean(&mu, &mu_a, &mu_b, &delta, m);
    chan_put(a + off[MCS_STAT_MEAN], &mu);
    if (has(mask, MCS_STAT_M2)) {
        chan_v m2a, m2b;
        chan_get(&m2a, a + off[MCS_STAT_M2]);
        chan_get(&m2b, b + off[MCS_STAT_M2]);
        const chan_v m2 = m2a + m2b + d2 * m->nab;
        chan_put(a + off[MCS_STAT_M2], &m2);
        if (has(mask, MCS_STAT_M3)) {
            chan_v m3a, m3b;
            chan_get(&m3a, a + off[MCS_STAT_M3]);
            chan_get(&m3b, b + off[MCS_STAT_M3]);
            const double f3 = m->fa - m->fb;
            const chan_v m3 = m3a + m3b + d2 * delta * m->nab * f3 +
                              M3_COEF * delta * (m->fa * m2b - m->fb * m2a);
            chan_put(a + off[MCS_STAT_M3], &m3);
            if (has(mask, MCS_STAT_M4)) {
                const double fa2 = m->fa * m->fa, fb2 = m->fb * m->fb;
                const double f4 = fa2 - m->fa * m->fb + fb2;
                chan_v m4a, m4b;
                chan_get(&m4a, a + off[MCS_STAT_M4]);
                chan_get(&m4b, b + off[MCS_STAT_M4]);
                const chan_v m4 = m4a + m4b + d2 * d2 * m->nab * f4 +
                                  M4_COEF_M2 * d2 * (fa2 * m2b + fb2 * m2a) +
                                  M4_COEF_M3 * delta * (m->fa * m3b - m->fb * m3a);
                chan_put(a + off[MCS_STAT_M4], &m4);
            }
        }
    }
    const enum mcs_stat co[] = {MCS_STAT_CX, MCS_STAT_CY};
    const double co_k[] = {m->fa * m->su_b - m->fb * m->su_a, m->fa * m->sv_b - m->fb * m->sv_a};
    for (int i = 0; i < 2; i++)
        if (has(mask, co[i])) {
            chan_v ca, cb;
            chan_get(&ca, a + off[co[i]]);
            chan_get(&cb, b + off[co[i]]);
            const chan_v c = ca + (cb + delta * co_k[i]);
            chan_put(a + off[co[i]], &c);
        }
    if (has(mask, MCS_STAT_M1)) {
        chan_v m1a, m1b, ad;
        chan_get(&m1a, a + off[MCS_STAT_M1]);
        chan_get(&m1b, b + off[MCS_STAT_M1]);
        chan_abs(&ad, &delta);
        const chan_v m1 = m1a + (m1b + ad * m->sqrt_nab);
        chan_put(a + off[MCS_STAT_M1], &m1);
    }
}

/* Three features (albedo, normal) as lanes: features_merge's arithmetic. */
HOT void features_merge_lanes(double *a, const double *b, const struct merge_ctx *m)
{
    chan_v ga, gb, g;
    chan_get(&ga, a);
    chan_get(&gb, b);
    const chan_v d = gb - ga;
    chan_mean(&g, &ga, &gb, &d, m);
    chan_put(a, &g);
}

/* Features are running means with the pixel's count: g = g_A + (g_B − g_A)·f_B. */
static inline void features_merge(double *a, const double *b, uint32_t count,
                                  const struct merge_ctx *m)
{
    for (uint32_t i = 0; i < count; i++)
        a[i] = merged_mean(a[i], b[i], b[i] - a[i], m);
}

/* Transform k's block, through the constant-mask instance of its prefix mask if it has one. */
HOT void transform_merge(double *a, const double *b, const struct mcs_layout *l, uint32_t k,
                         const struct merge_ctx *m, enum ingest_form form)
{
    const uint32_t base = l->plane[k][MCS_STAT_MEAN];
    switch (l->stats[k]) {
#define MERGE_PREFIX(len)                                                                          \
    case PREFIX_MASK(len):                                                                         \
        if (form == FORM_LANES)                                                                    \
            block_merge_lanes(a + base, b + base, PREFIX_MASK(len), m);                            \
        else                                                                                       \
            block_merge(a + base, b + base, prefix_offsets, PREFIX_MASK(len), m);                  \
        return;
        PREFIX_LENGTHS(MERGE_PREFIX)
#undef MERGE_PREFIX
    default:
        block_merge(a, b, l->plane[k], l->stats[k], m);
    }
}

/* The weights of A ⊕ B (n_A + n_B > 0) into m. */
HOT void merge_weights(struct merge_ctx *m, uint64_t na, uint64_t nb)
{
    const double n = (double)(na + nb);
    m->fa = (double)na / n;
    m->fb = (double)nb / n;
    m->b_heavier = nb > na;
    m->nab = (double)na * m->fb;
    m->sqrt_nab = sqrt(m->nab);
    m->su_a = m->sv_a = m->su_b = m->sv_b = 0.0; /* a layout without positions: unused */
}

/* a ← a ⊕ b with the weights of m (its position sums are filled here). */
HOT void record_merge_weighted(const struct mcs_layout *l, double *a, const double *b,
                               struct merge_ctx *m, enum ingest_form form)
{
    const int cov = l->plane_su != MCS_LAYOUT_NO_PLANE;
    if (cov) {
        m->su_a = a[l->plane_su];
        m->sv_a = a[l->plane_sv];
        m->su_b = b[l->plane_su];
        m->sv_b = b[l->plane_sv];
    }
    for (uint32_t k = 0; k < l->ntransforms; k++)
        if (l->stats[k])
            transform_merge(a, b, l, k, m, form);
    if (cov) {
        a[l->plane_su] = m->su_a + m->su_b;
        a[l->plane_sv] = m->sv_a + m->sv_b;
    }
    _Static_assert(ALBEDO_N == MCS_CHANNELS && NORMAL_N == MCS_CHANNELS, "three lanes");
    const uint32_t three[] = {l->plane_albedo, l->plane_normal};
    for (size_t i = 0; i < sizeof three / sizeof three[0]; i++) {
        if (three[i] == MCS_LAYOUT_NO_PLANE)
            continue;
        if (form == FORM_LANES)
            features_merge_lanes(a + three[i], b + three[i], m);
        else
            features_merge(a + three[i], b + three[i], MCS_CHANNELS, m);
    }
    if (l->plane_depth != MCS_LAYOUT_NO_PLANE)
        features_merge(a + l->plane_depth, b + l->plane_depth, 1, m);
}

HOT void record_merge(const struct mcs_layout *l, double *a, uint64_t na, const double *b,
                      uint64_t nb)
{
    struct merge_ctx m;
    merge_weights(&m, na, nb);
    record_merge_weighted(l, a, b, &m, FORM_SCALAR);
}

/* Pixel a (count *na) ← a ⊕ b (nb > 0 samples), plain records. */
HOT void pixel_merge(const struct mcs_layout *l, double *a, uint64_t *na, const double *b,
                     uint64_t nb)
{
    if (*na == 0)
        memcpy(a, b, l->nplanes * sizeof *a);
    else
        record_merge(l, a, *na, b, nb);
    *na += nb;
}

/* One pixel where either side is in grey mode: grey ⊕ grey stays grey (the zero G and B planes
 * merge to zeros); a grey side meeting a coloured one (or a plain dst) is expanded first. */
static void pixel_merge_grey(struct mcs_stats *dst, size_t da, const struct mcs_stats *src,
                             size_t sb)
{
    const struct mcs_layout *l = &dst->layout;
    const size_t np = l->nplanes;
    double *a = dst->acc + da * np;
    const double *b = src->acc + sb * np;
    const int a_grey = dst->grey && dst->grey[da] && dst->count[da] > 0;
    const int b_grey = src->grey && src->grey[sb];
    const int stays = dst->grey && dst->grey[da] && b_grey;
    double tmp[MAX_RECORD_PLANES];
    if (b_grey && !stays) {
        memcpy(tmp, b, np * sizeof *tmp);
        record_fill_channels(l, tmp);
        b = tmp;
    }
    if (a_grey && !stays)
        record_fill_channels(l, a);
    if (dst->grey)
        dst->grey[da] = (uint8_t)stays;
    pixel_merge(l, a, &dst->count[da], b, src->count[sb]);
}

/* The pixels of src into dst at (x0, y0), plain records on both sides: the ingest's loop,
 * compiled for AVX2 (block_merge_lanes) and the baseline (block_merge): the same bits. The weights
 * of a run of pixels are formed first, in a loop of their own: each pixel's division and square
 * root start a dependency chain longer than the out-of-order window reaches across one record's
 * merge, so formed inline they serialised pixel after pixel. */
#define MERGE_RUN 16 /* pixels whose weights are formed ahead */
HOT void merge_rows_body(struct mcs_stats *dst, uint32_t x0, uint32_t y0,
                         const struct mcs_stats *src, enum ingest_form form)
{
    const struct mcs_layout *l = &dst->layout;
    const size_t np = l->nplanes;
    struct merge_ctx w[MERGE_RUN];
    for (uint32_t y = 0; y < src->height; y++) {
        const size_t drow = (size_t)(y0 + y) * dst->width + x0;
        const size_t srow = (size_t)y * src->width;
        uint64_t *na = dst->count + drow;
        const uint64_t *nb = src->count + srow;
        for (uint32_t x = 0; x < src->width; x += MERGE_RUN) {
            const uint32_t run = src->width - x < MERGE_RUN ? src->width - x : MERGE_RUN;
            for (uint32_t i = 0; i < run; i++) /* n = 0 on both sides: NaNs, never read */
                merge_weights(&w[i], na[x + i], nb[x + i]);
            for (uint32_t i = 0; i < run; i++) {
                const size_t px = x + i;
                if (nb[px] == 0)
                    continue;
                double *a = dst->acc + (drow + px) * np;
                const double *b = src->acc + (srow + px) * np;
                if (na[px] == 0)
                    memcpy(a, b, np * sizeof *a);
                else
                    record_merge_weighted(l, a, b, &w[i], form);
                na[px] += nb[px];
            }
        }
    }
}

#if INGEST_AVX2
INGEST_TARGET void merge_rows_avx2(struct mcs_stats *dst, uint32_t x0, uint32_t y0,
                                   const struct mcs_stats *src)
{
    merge_rows_body(dst, x0, y0, src, FORM_LANES);
}
#endif

static void merge_rows(struct mcs_stats *dst, uint32_t x0, uint32_t y0, const struct mcs_stats *src)
{
#if INGEST_AVX2
    if (mcs_cpu_avx2()) {
        merge_rows_avx2(dst, x0, y0, src);
        return;
    }
#endif
    merge_rows_body(dst, x0, y0, src, FORM_SCALAR);
}

/* The same where either side is in grey mode. */
static void merge_rows_grey(struct mcs_stats *dst, uint32_t x0, uint32_t y0,
                            const struct mcs_stats *src)
{
    for (uint32_t y = 0; y < src->height; y++) {
        const size_t drow = (size_t)(y0 + y) * dst->width + x0;
        const size_t srow = (size_t)y * src->width;
        for (uint32_t x = 0; x < src->width; x++)
            if (src->count[srow + x])
                pixel_merge_grey(dst, drow + x, src, srow + x);
    }
}

mcs_result mcs_stats_merge(struct mcs_stats *dst, uint32_t x0, uint32_t y0,
                           const struct mcs_stats *src)
{
    if (!dst || !src)
        return MCS_ERR_MISSING_CONTEXT;
    if (dst == src)
        return MCS_ERR_INVALID_ARGUMENT; /* the operands must be disjoint sample sets */
    if (!mcs_layout_equal(&dst->layout, &src->layout) || x0 > dst->width || y0 > dst->height ||
        src->width > dst->width - x0 || src->height > dst->height - y0)
        return MCS_ERR_MISMATCH;
    if (dst->grey || src->grey)
        merge_rows_grey(dst, x0, y0, src);
    else
        merge_rows(dst, x0, y0, src);
    for (int r = 0; r < MCS_REJECT_COUNT; r++)
        dst->rejected[r] += src->rejected[r];
    return MCS_OK;
}

/* ---------------------------------------------------------------- validation */

/*
 * Untrusted partials (tiles from the network) are checked plane by plane against the bounds of
 * mcs_stats.h before anything merges. Every bound has the form lo ≤ v ≤ hi with
 * hi = c_n·n + c_0 and lo = −hi (signed statistics) or 0 (M2, M4, M1), so one table per call
 * (the plan) turns the per-pixel check into a branch-free loop the compiler vectorises; NaN
 * fails both comparisons and ±Inf exceeds every finite hi. Only a record that fails is walked
 * again, with the same arithmetic, to name the first bad plane.
 */
#define POS_SUM_PER_SAMPLE 0.5 /* |u − ½| ≤ ½ per sample */
#define CO_MOMENT_FACTOR   0.5 /* |(x − μ)(u − ½)| ≤ V/2 per sample */
#define PLANE_NAME_LEN     32

struct check_plan {
    uint32_t nplanes;
    double c_n[MAX_RECORD_PLANES];       /* hi grows by c_n per sample */
    double c_0[MAX_RECORD_PLANES];       /* hi's constant part (0 for an empty pixel) */
    double signed_[MAX_RECORD_PLANES];   /* 1: lo = −hi; 0: lo = 0 (non-negative statistic) */
    uint8_t position[MAX_RECORD_PLANES]; /* S_u, S_v: a bad one is impossible, not too big */
};

static void plan_fill(struct check_plan *cp, uint32_t first, uint32_t count, double c_n, double c_0,
                      int is_signed)
{
    for (uint32_t i = 0; i < count; i++) {
        cp->c_n[first + i] = c_n;
        cp->c_0[first + i] = c_0;
        cp->signed_[first + i] = is_signed ? 1.0 : 0.0;
        cp->position[first + i] = 0;
    }
}

/* s·V^k, the per-sample bound of a k-th power statistic. */
static double power_bound(int k)
{
    double b = MCS_STATS_BOUND_SLACK;
    for (int i = 0; i < k; i++)
        b *= MCS_STATS_VALUE_MAX;
    return b;
}

static void plan_transform(struct check_plan *cp, const struct mcs_layout *l, uint32_t k)
{
    enum { SIGNED = 1, NON_NEGATIVE = 0, POW1 = 1, POW2, POW3, POW4 };
    const uint32_t *pl = l->plane[k];
    const uint32_t none = MCS_LAYOUT_NO_PLANE;
    if (pl[MCS_STAT_MEAN] != none)
        plan_fill(cp, pl[MCS_STAT_MEAN], MCS_CHANNELS, 0.0, MCS_STATS_VALUE_MAX, SIGNED);
    if (pl[MCS_STAT_M2] != none)
        plan_fill(cp, pl[MCS_STAT_M2], MCS_CHANNELS, power_bound(POW2), 0.0, NON_NEGATIVE);
    if (pl[MCS_STAT_M3] != none)
        plan_fill(cp, pl[MCS_STAT_M3], MCS_CHANNELS, power_bound(POW3), 0.0, SIGNED);
    if (pl[MCS_STAT_M4] != none)
        plan_fill(cp, pl[MCS_STAT_M4], MCS_CHANNELS, power_bound(POW4), 0.0, NON_NEGATIVE);
    const enum mcs_stat co[] = {MCS_STAT_CX, MCS_STAT_CY};
    for (size_t i = 0; i < sizeof co / sizeof co[0]; i++)
        if (pl[co[i]] != none)
            plan_fill(cp, pl[co[i]], MCS_CHANNELS, CO_MOMENT_FACTOR * power_bound(POW1), 0.0,
                      SIGNED);
    if (pl[MCS_STAT_M1] != none)
        plan_fill(cp, pl[MCS_STAT_M1], MCS_CHANNELS, power_bound(POW1), 0.0, NON_NEGATIVE);
}

static void plan_build(const struct mcs_layout *l, struct check_plan *cp)
{
    cp->nplanes = l->nplanes;
    if (l->plane_su != MCS_LAYOUT_NO_PLANE) {
        plan_fill(cp, l->plane_su, 1, POS_SUM_PER_SAMPLE, 0.0, 1);
        plan_fill(cp, l->plane_sv, 1, POS_SUM_PER_SAMPLE, 0.0, 1);
        cp->position[l->plane_su] = cp->position[l->plane_sv] = 1;
    }
    for (uint32_t k = 0; k < l->ntransforms; k++)
        plan_transform(cp, l, k);
    const uint32_t feature_first[] = {l->plane_albedo, l->plane_normal, l->plane_depth};
    const uint32_t feature_count[] = {ALBEDO_N, NORMAL_N, 1};
    for (size_t i = 0; i < sizeof feature_first / sizeof feature_first[0]; i++)
        if (feature_first[i] != MCS_LAYOUT_NO_PLANE)
            plan_fill(cp, feature_first[i], feature_count[i], 0.0, FLT_MAX, 1);
}

/* lo ≤ v ≤ hi for plane p of a pixel of n samples (dn = n, c0_on = n > 0). */
static inline int plane_ok(const struct check_plan *cp, uint32_t p, double v, double dn,
                           double c0_on)
{
    const double hi = cp->c_n[p] * dn + cp->c_0[p] * c0_on;
    const double lo = -hi * cp->signed_[p];
    return (v >= lo) & (v <= hi);
}

static int record_ok(const struct check_plan *cp, const double *restrict rec, uint64_t n)
{
    const double dn = (double)n, c0_on = n ? 1.0 : 0.0;
    int ok = 1;
    for (uint32_t p = 0; p < cp->nplanes; p++)
        ok &= plane_ok(cp, p, rec[p], dn, c0_on);
    return ok;
}

/* "t1.M2.G", "S_u", "albedo.R": the plane as the error message names it. */
static void plane_name(const struct mcs_layout *l, uint32_t p, char out[PLANE_NAME_LEN])
{
    static const char *const stat_names[MCS_STAT_COUNT] = {"mean", "M2", "M3", "M4",
                                                           "Cx",   "Cy", "M1"};
    static const char rgb[] = "RGB", xyz[] = "XYZ";
    if (p == l->plane_su || p == l->plane_sv) {
        snprintf(out, PLANE_NAME_LEN, "%s", p == l->plane_su ? "S_u" : "S_v");
        return;
    }
    for (uint32_t k = 0; k < l->ntransforms; k++)
        for (int st = 0; st < MCS_STAT_COUNT; st++) {
            const uint32_t first = l->plane[k][st];
            if (first != MCS_LAYOUT_NO_PLANE && p >= first && p < first + MCS_CHANNELS) {
                snprintf(out, PLANE_NAME_LEN, "t%u.%s.%c", k, stat_names[st], rgb[p - first]);
                return;
            }
        }
    if (l->plane_albedo != MCS_LAYOUT_NO_PLANE && p >= l->plane_albedo &&
        p < l->plane_albedo + ALBEDO_N)
        snprintf(out, PLANE_NAME_LEN, "albedo.%c", rgb[p - l->plane_albedo]);
    else if (l->plane_normal != MCS_LAYOUT_NO_PLANE && p >= l->plane_normal &&
             p < l->plane_normal + NORMAL_N)
        snprintf(out, PLANE_NAME_LEN, "normal.%c", xyz[p - l->plane_normal]);
    else
        snprintf(out, PLANE_NAME_LEN, "depth");
}

/* Name the first plane of a record that record_ok refused, and why. */
static mcs_result record_diagnose(const struct mcs_stats *st, const struct check_plan *cp,
                                  uint32_t x, uint32_t y, uint64_t n, char *err)
{
    const double *rec = mcs_stats_record(st, x, y);
    const double dn = (double)n, c0_on = n ? 1.0 : 0.0;
    uint32_t p = 0;
    while (p + 1 < cp->nplanes && plane_ok(cp, p, rec[p], dn, c0_on))
        p++;
    const double v = rec[p];
    mcs_result code = MCS_ERR_TOO_BIG;
    const char *why = "beyond what samples up to MCS_STATS_VALUE_MAX can give";
    if (!isfinite(v)) {
        code = MCS_ERR_NONFINITE;
        why = "not finite";
    } else if (n == 0) {
        code = MCS_ERR_INVALID_ARGUMENT;
        why = "a pixel with no samples has a non-zero record";
    } else if (v < 0.0 && cp->signed_[p] == 0.0) {
        code = MCS_ERR_INVALID_ARGUMENT;
        why = "negative";
    } else if (cp->position[p]) {
        code = MCS_ERR_INVALID_ARGUMENT;
        why = "position sum beyond n/2";
    }
    char name[PLANE_NAME_LEN];
    plane_name(&st->layout, p, name);
    return mcs_fail(err, code, "tile pixel (%u, %u), plane %u (%s) = %.17g: %s", x, y, p, name, v,
                    why);
}

static mcs_result check_record(const struct mcs_stats *st, const struct check_plan *cp, uint32_t x,
                               uint32_t y, uint64_t n, char *err)
{
    if (record_ok(cp, mcs_stats_record(st, x, y), n))
        return MCS_OK;
    return record_diagnose(st, cp, x, y, n, err);
}

/* The derived fields must be the ones mcs_layout_finish computes: they index the records. */
static int layout_is_finished(const struct mcs_layout *l)
{
    struct mcs_layout f = *l;
    if (mcs_layout_finish(&f, NULL) != MCS_OK)
        return 0;
    return f.nplanes == l->nplanes && f.plane_su == l->plane_su && f.plane_sv == l->plane_sv &&
           f.plane_albedo == l->plane_albedo && f.plane_normal == l->plane_normal &&
           f.plane_depth == l->plane_depth && memcmp(f.plane, l->plane, sizeof f.plane) == 0;
}

static mcs_result check_count(const struct mcs_stats *st, uint32_t x, uint32_t y, uint64_t n,
                              const uint32_t *expected, char *err)
{
    if (n > MCS_STATS_COUNT_MAX)
        return mcs_fail(err, MCS_ERR_TOO_BIG,
                        "tile pixel (%u, %u): count %llu exceeds MCS_STATS_COUNT_MAX (2^53)", x, y,
                        (unsigned long long)n);
    const size_t px = (size_t)y * st->width + x;
    if (expected && n != expected[px])
        return mcs_fail(err, MCS_ERR_MISMATCH,
                        "tile pixel (%u, %u): count %llu, the lease asked for %u", x, y,
                        (unsigned long long)n, expected[px]);
    return MCS_OK;
}

static mcs_result check_rejected(const struct mcs_stats *src, uint64_t samples, char *err)
{
    const uint64_t r0 = src->rejected[MCS_REJECT_NONFINITE];
    const uint64_t r1 = src->rejected[MCS_REJECT_NEGATIVE];
    if (r0 > samples || r1 > samples - r0)
        return mcs_fail(err, MCS_ERR_MISMATCH,
                        "rejected-sample counters (%llu non-finite, %llu negative) exceed the "
                        "tile's %llu samples",
                        (unsigned long long)r0, (unsigned long long)r1,
                        (unsigned long long)samples);
    return MCS_OK;
}

/*
 * The screen: every check above on a whole tile in one branch-free pass over its counts and
 * records, answering only "all pass" (and the tile's sample sum). It is the ingest's fast path:
 * the per-pixel walk with early exits and a plane table per element ran at ≈ 90 ns per mcl
 * pixel, slower than the merge it guards (tests/bench/RESULTS.md "Service"). Each plane uses
 * plane_ok's arithmetic (hi = c_n·n + c_0·[n > 0], lo = −hi·signed; contraction is off), so
 * the screen passes exactly the tiles the walk passes; a tile it refuses is walked again to
 * name the first bad pixel and plane with the walk's own error, so errors do not change. The
 * AVX2 instance tests four planes per step through the vector extension, the record's
 * remaining planes one by one; the baseline instance tests them all one by one.
 */
#define SCREEN_LANES 4
typedef double screen_v __attribute__((vector_size(SCREEN_LANES * sizeof(double))));
typedef int64_t screen_m __attribute__((vector_size(SCREEN_LANES * sizeof(int64_t))));

/* What one tile screen looks at besides src's own records: the lease's counts (NULL: any) and
 * the frame it merges into, for the count sums (NULL: no merge). */
struct screen_ctx {
    const uint32_t *expected;
    const struct mcs_stats *dst;
    uint32_t x0, y0;
};

/* The bounds of every plane for a pixel of dn samples, as plane_ok forms them. */
HOT void bounds_fill(const struct check_plan *restrict cp, double dn, double c0_on,
                     double *restrict lo, double *restrict hi)
{
    for (uint32_t p = 0; p < cp->nplanes; p++) {
        hi[p] = cp->c_n[p] * dn + cp->c_0[p] * c0_on;
        lo[p] = -hi[p] * cp->signed_[p];
    }
}

/* Nonzero when a plane of rec lies outside [lo, hi] (NaN fails both comparisons). */
HOT int64_t record_bad(const double *restrict rec, const double *restrict lo,
                       const double *restrict hi, uint32_t np, enum ingest_form form)
{
    screen_m bad = {0, 0, 0, 0};
    uint32_t p = 0;
    for (; form == FORM_LANES && p + SCREEN_LANES <= np; p += SCREEN_LANES) {
        screen_v v, l, h;
        memcpy(&v, rec + p, sizeof v);
        memcpy(&l, lo + p, sizeof l);
        memcpy(&h, hi + p, sizeof h);
        bad |= ~((v >= l) & (v <= h));
    }
    int64_t any = bad[0] | bad[1] | bad[2] | bad[3];
    for (; p < np; p++)
        any |= !((rec[p] >= lo[p]) & (rec[p] <= hi[p]));
    return any;
}

/* Nonzero when a count of row `row` (w pixels) is bad: above MCS_STATS_COUNT_MAX, not the
 * expected one, or summing beyond it with dst's. Adds the counts to *sum (saturating). */
HOT int64_t counts_bad(const uint64_t *restrict n, const uint32_t *restrict expected,
                       const uint64_t *restrict dcount, uint32_t w, uint64_t *sum)
{
    int64_t bad = 0;
    uint64_t s = *sum;
    for (uint32_t x = 0; x < w; x++) {
        bad |= n[x] > MCS_STATS_COUNT_MAX;
        if (expected)
            bad |= n[x] != expected[x];
        if (dcount)
            bad |= dcount[x] > MCS_STATS_COUNT_MAX - n[x]; /* wraps only when n is bad */
        const uint64_t t = s + n[x];
        s = t < s ? UINT64_MAX : t;
    }
    *sum = s;
    return bad;
}

/* 1 when every pixel of src passes: count ≤ MCS_STATS_COUNT_MAX, equal to the expected one,
 * dst's count plus it ≤ MCS_STATS_COUNT_MAX, record inside its bounds; *samples gets Σ n
 * (saturating, as mcs_stats_validate sums). The bounds are formed once per run of pixels with
 * one count (every pixel of a uniform lease). Reads only. */
HOT int tile_screen_body(const struct mcs_stats *src, const struct check_plan *cp,
                         const struct screen_ctx *sc, uint64_t *samples, enum ingest_form form)
{
    const uint32_t np = cp->nplanes;
    double lo[MAX_RECORD_PLANES], hi[MAX_RECORD_PLANES];
    uint64_t sum = 0, bounds_n = 0;
    bounds_fill(cp, 0.0, 0.0, lo, hi);
    int64_t bad = 0;
    for (uint32_t y = 0; y < src->height; y++) {
        const size_t row = (size_t)y * src->width;
        const uint64_t *n = src->count + row;
        const uint64_t *dcount =
            sc->dst ? sc->dst->count + (size_t)(sc->y0 + y) * sc->dst->width + sc->x0 : NULL;
        bad |= counts_bad(n, sc->expected ? sc->expected + row : NULL, dcount, src->width, &sum);
        for (uint32_t x = 0; x < src->width; x++) {
            if (n[x] != bounds_n) {
                bounds_n = n[x];
                bounds_fill(cp, (double)bounds_n, bounds_n ? 1.0 : 0.0, lo, hi);
            }
            bad |= record_bad(src->acc + (row + x) * np, lo, hi, np, form);
        }
    }
    *samples = sum;
    return bad == 0;
}

#if INGEST_AVX2
INGEST_TARGET int tile_screen_avx2(const struct mcs_stats *src, const struct check_plan *cp,
                                   const struct screen_ctx *sc, uint64_t *samples)
{
    return tile_screen_body(src, cp, sc, samples, FORM_LANES);
}
#endif

static int tile_screen(const struct mcs_stats *src, const struct check_plan *cp,
                       const struct screen_ctx *sc, uint64_t *samples)
{
#if INGEST_AVX2
    if (mcs_cpu_avx2())
        return tile_screen_avx2(src, cp, sc, samples);
#endif
    return tile_screen_body(src, cp, sc, samples, FORM_SCALAR);
}

/* The struct checks of mcs_stats_validate, and its plan. */
static mcs_result validate_begin(const struct mcs_stats *src, struct check_plan *cp, char *err)
{
    if (!src)
        return MCS_ERR_MISSING_CONTEXT;
    if (!src->count || !src->acc || src->width == 0 || src->height == 0 ||
        !layout_is_finished(&src->layout))
        return mcs_fail(err, MCS_ERR_INVALID_ARGUMENT,
                        "statistics struct not initialised by mcs_stats_init");
    plan_build(&src->layout, cp);
    return MCS_OK;
}

/* The walk: pixels in row order, each count then record, the first failure named. */
static mcs_result validate_walk(const struct mcs_stats *src, const struct check_plan *cp,
                                const uint32_t *expected_count, char *err)
{
    uint64_t samples = 0; /* Σ n ≤ pixels·2^53 may exceed 2^64: saturate, it only bounds */
    for (uint32_t y = 0; y < src->height; y++)
        for (uint32_t x = 0; x < src->width; x++) {
            const uint64_t n = src->count[(size_t)y * src->width + x];
            mcs_result r = check_count(src, x, y, n, expected_count, err);
            if (r == MCS_OK)
                r = check_record(src, cp, x, y, n, err);
            if (r != MCS_OK)
                return r;
            samples = n > UINT64_MAX - samples ? UINT64_MAX : samples + n;
        }
    return check_rejected(src, samples, err);
}

mcs_result mcs_stats_validate(const struct mcs_stats *src, const uint32_t *expected_count,
                              char err[MCS_ERR_LEN])
{
    struct check_plan cp;
    mcs_result r = validate_begin(src, &cp, err);
    if (r != MCS_OK)
        return r;
    const struct screen_ctx sc = {expected_count, NULL, 0, 0};
    uint64_t samples;
    if (tile_screen(src, &cp, &sc, &samples))
        return check_rejected(src, samples, err);
    return validate_walk(src, &cp, expected_count, err);
}

/* dst's rejected counters plus src's must not wrap. */
static mcs_result check_rejected_sums(const struct mcs_stats *dst, const struct mcs_stats *src,
                                      char *err)
{
    for (int r = 0; r < MCS_REJECT_COUNT; r++)
        if (dst->rejected[r] > UINT64_MAX - src->rejected[r])
            return mcs_fail(err, MCS_ERR_TOO_BIG, "rejected-sample counter %d would wrap", r);
    return MCS_OK;
}

static mcs_result check_merge_sums(const struct mcs_stats *dst, uint32_t x0, uint32_t y0,
                                   const struct mcs_stats *src, char *err)
{
    for (uint32_t y = 0; y < src->height; y++)
        for (uint32_t x = 0; x < src->width; x++) {
            const uint64_t na = dst->count[(size_t)(y0 + y) * dst->width + x0 + x];
            const uint64_t nb = src->count[(size_t)y * src->width + x];
            if (na > MCS_STATS_COUNT_MAX - nb) /* nb ≤ MAX: validated */
                return mcs_fail(err, MCS_ERR_TOO_BIG,
                                "pixel (%u, %u): %llu + %llu samples exceed MCS_STATS_COUNT_MAX "
                                "(2^53)",
                                x0 + x, y0 + y, (unsigned long long)na, (unsigned long long)nb);
        }
    return check_rejected_sums(dst, src, err);
}

/* The checks of a merge that need no value of src: both present, distinct, same layout, src
 * inside dst at (x0, y0). */
static mcs_result check_placement(const struct mcs_stats *dst, uint32_t x0, uint32_t y0,
                                  const struct mcs_stats *src, char *err)
{
    if (!dst || !src)
        return mcs_fail(err, MCS_ERR_MISSING_CONTEXT, "merge: NULL statistics");
    if (dst == src)
        return mcs_fail(err, MCS_ERR_INVALID_ARGUMENT, "merge: a tile merged into itself");
    if (!mcs_layout_equal(&dst->layout, &src->layout))
        return mcs_fail(err, MCS_ERR_MISMATCH, "merge: tile layout differs from the frame's");
    if (x0 > dst->width || y0 > dst->height || src->width > dst->width - x0 ||
        src->height > dst->height - y0)
        return mcs_fail(err, MCS_ERR_MISMATCH,
                        "merge: %ux%u tile at (%u, %u) leaves the %ux%u frame", src->width,
                        src->height, x0, y0, dst->width, dst->height);
    return MCS_OK;
}

mcs_result mcs_stats_merge_validated(struct mcs_stats *dst, uint32_t x0, uint32_t y0,
                                     const struct mcs_stats *src, char err[MCS_ERR_LEN])
{
    mcs_result r = check_placement(dst, x0, y0, src, err);
    if (r == MCS_OK)
        r = check_merge_sums(dst, x0, y0, src, err);
    return r == MCS_OK ? mcs_stats_merge(dst, x0, y0, src) : r;
}

mcs_result mcs_stats_merge_checked(struct mcs_stats *dst, uint32_t x0, uint32_t y0,
                                   const struct mcs_stats *src, const uint32_t *expected_count,
                                   char err[MCS_ERR_LEN])
{
    struct check_plan cp;
    mcs_result r = check_placement(dst, x0, y0, src, err);
    if (r == MCS_OK)
        r = validate_begin(src, &cp, err);
    if (r != MCS_OK)
        return r;
    /* One screen for the tile's own checks and the count sums; the rejected counters last,
     * as mcs_stats_validate and check_merge_sums order them. Anything refused is checked
     * again the slow way, which names it. */
    const struct screen_ctx sc = {expected_count, dst, x0, y0};
    uint64_t samples;
    if (tile_screen(src, &cp, &sc, &samples) && check_rejected(src, samples, NULL) == MCS_OK &&
        check_rejected_sums(dst, src, NULL) == MCS_OK)
        return mcs_stats_merge(dst, x0, y0, src);
    r = validate_walk(src, &cp, expected_count, err);
    if (r == MCS_OK)
        r = check_merge_sums(dst, x0, y0, src, err);
    return r == MCS_OK ? mcs_stats_merge(dst, x0, y0, src) : r;
}

/* ---------------------------------------------------------------- finalize */

static void moments_neutral(struct mcs_moments *out)
{
    *out = (struct mcs_moments){.kurt = KURTOSIS_NORMAL};
}

/* The value if finite, else the neutral one: finalize never hands on a NaN or an Inf. */
static inline double finite_or(double v, double neutral)
{
    return isfinite(v) ? v : neutral;
}

static double plane_value(const double *rec, const struct mcs_layout *l, uint32_t k,
                          enum mcs_stat s, uint32_t c)
{
    const uint32_t p = l->plane[k][s];
    return p == MCS_LAYOUT_NO_PLANE ? 0.0 : rec[p + c];
}

void mcs_stats_moments(const struct mcs_stats *st, uint32_t x, uint32_t y, uint32_t k, uint32_t c,
                       struct mcs_moments *out)
{
    const struct mcs_layout *l = &st->layout;
    moments_neutral(out);
    if (k >= l->ntransforms || c >= MCS_CHANNELS || !l->stats[k])
        return;
    if (mcs_stats_pixel_grey(st, x, y))
        c = 0; /* its G and B planes are zeros standing for copies of R */
    const double *rec = mcs_stats_record(st, x, y);
    const uint64_t n = st->count[(size_t)y * st->width + x];
    const double dn = (double)n;
    /* finite_or: accumulators merged from a corrupt tile must not reach a kernel as NaN.
     * Reciprocals of n, n − 1 and M2 are formed once: finalize runs per pixel and iteration. */
    out->mean = finite_or(plane_value(rec, l, k, MCS_STAT_MEAN, c), 0.0);
    if (n >= 1)
        out->mad = finite_or(plane_value(rec, l, k, MCS_STAT_M1, c) / dn, 0.0);
    if (n < 2)
        return;
    const double inv_n1 = 1.0 / (dn - 1.0);
    const double m2 = finite_or(plane_value(rec, l, k, MCS_STAT_M2, c), 0.0);
    out->var = m2 * inv_n1;
    out->cx = finite_or(plane_value(rec, l, k, MCS_STAT_CX, c) * inv_n1, 0.0);
    out->cy = finite_or(plane_value(rec, l, k, MCS_STAT_CY, c) * inv_n1, 0.0);
    if (!(m2 > 0.0))
        return;
    const double inv_m2 = 1.0 / m2;
    if (l->plane[k][MCS_STAT_M3] != MCS_LAYOUT_NO_PLANE) {
        /* g1 = (M3/n)/(M2/n)^{3/2} = sqrt(n/M2)·M3/M2: no power of M2 beyond the first */
        const double m3 = plane_value(rec, l, k, MCS_STAT_M3, c);
        out->skew = finite_or(sqrt(dn * inv_m2) * (m3 * inv_m2), 0.0);
    }
    if (l->plane[k][MCS_STAT_M4] != MCS_LAYOUT_NO_PLANE) {
        const double m4 = plane_value(rec, l, k, MCS_STAT_M4, c);
        out->kurt = finite_or(dn * (m4 * inv_m2) * inv_m2, KURTOSIS_NORMAL);
    }
}

/* ln(c·s²) with c = n/(n − z); −HUGE_VAL for s² = 0 (the zero-variance branch of §4.3). */
static double bonett_ln(double dn, double s2)
{
    if (!(s2 > 0.0))
        return -HUGE_VAL;
    return log(dn / (dn - MCS_BONETT_Z)) + log(s2);
}

void mcs_moments_derive(uint64_t n, const struct mcs_moments *m, int has_cov,
                        struct mcs_derived *out)
{
    *out = (struct mcs_derived){.ln_s2 = -HUGE_VAL, .ln_s2_lev = -HUGE_VAL};
    const double s2 = finite_or(m->var, 0.0);
    if (n < 2 || !(s2 > 0.0))
        return;
    const double dn = (double)n;
    const double g1 = finite_or(m->skew, 0.0);
    const double kurt = finite_or(m->kurt, KURTOSIS_NORMAL);
    const double m2 = s2 * (dn - 1.0) / dn;
    out->m2 = m2;
    out->m3 = g1 * m2 * sqrt(m2);
    out->m4 = kurt * m2 * m2;
    const double ek = kurt - KURTOSIS_NORMAL;
    out->jb = dn / JB_DIVISOR * (g1 * g1 + ek * ek / JB_KURT_DIVISOR);
    out->var_mean = s2 / dn;
    out->var_lev = s2;
    if (has_cov) {
        const double mad = finite_or(m->mad, 0.0);
        const double cov = fabs(finite_or(m->cx, 0.0)) + fabs(finite_or(m->cy, 0.0));
        const double lev = s2 - LEV_FACTOR * mad * cov;
        out->var_lev = lev > 0.0 ? lev : 0.0;
    }
    if (dn <= MCS_BONETT_Z)
        return;
    out->ln_s2 = bonett_ln(dn, s2);
    out->ln_s2_lev = bonett_ln(dn, out->var_lev);
    out->se2 = finite_or((kurt - (dn - BONETT_SE_SHIFT) / dn) / (dn - 1.0), 0.0);
}

static void features_get(const double *rec, uint32_t plane, uint32_t count, float *out)
{
    for (uint32_t i = 0; i < count; i++)
        out[i] = plane == MCS_LAYOUT_NO_PLANE ? 0.0f : (float)rec[plane + i];
}

void mcs_stats_features(const struct mcs_stats *st, uint32_t x, uint32_t y, float albedo[3],
                        float normal[3], float *depth)
{
    const struct mcs_layout *l = &st->layout;
    const double *rec = mcs_stats_record(st, x, y);
    features_get(rec, l->plane_albedo, ALBEDO_N, albedo);
    features_get(rec, l->plane_normal, NORMAL_N, normal);
    features_get(rec, l->plane_depth, 1, depth);
}
