/*
 * test_stats: the per-pixel accumulators of lib/mcs_stats against closed forms and long-double
 * references: the unit-test vector of ALGORITHM.md §2.6, add-sample against two-pass sums,
 * merges of random partitions against the sequential stream (M1 against its documented bound),
 * extremes (magnitudes 1e-30..1e30, a firefly, constant pixels, n = 1, 2, 3, 10^7), sample
 * sanitisation, finalize guards and merge errors; the ingest's screen and lane merge on
 * daemon-sized tiles (every plane refused, bits of the documented scalar formulas).
 *
 * Exact statistics must agree within 1e-12 of their natural magnitude: n·s^k for M_k (or
 * Σ|x − x̄|^k where a heavy tail makes that the larger: rounding errors scale with it), n·s·σ_u
 * for Cx, Cy, max(|μ|, s) for μ. Random data come from erand48 with fixed seeds, so every run
 * checks the same numbers.
 */
#include "mcs_test.h"

#include <float.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "mcs_cpu.h"
#include "mcs_stats.h"

#define TOL_VECTOR         1e-7     /* §2.6 values are printed to 8 significant digits */
#define TOL_EXACT          1e-12    /* relative to a statistic's natural magnitude (n·s^k) */
#define TOL_BOUND_SLACK    1e-9     /* rounding slack on the M1 merge bound (relative) */
#define TOL_M1_STREAM      0.03     /* merged vs stream M1, light-tailed data (observed ≤ 0.9%) */
#define NSAMPLES_RANDOM    3000     /* samples per random pixel */
#define NSAMPLES_LARGE     10000000 /* the 10^7-sample stream */
#define FIREFLY_BACKGROUND 1000000
#define FIREFLY_VALUE      1e12
#define ZERO_FRACTION      0.15   /* share of exactly-0 samples (missed lights) in random data */
#define HEAVY_FRACTION     0.02   /* share of heavy-tailed samples */
#define HEAVY_POWER        (-1.5) /* U^-1.5: infinite-variance tail, truncated by the sample size */
#define MAX_PARTS          64
#define VECTOR_N           5
#define POS_SIGMA          0.28867513459481287  /* sqrt(1/12), the s.d. of a uniform position */
#define POS_MAX_TEST       0x1.fffffffffffffp-1 /* largest position below 1 */

/* ------------------------------------------------------------------ helpers */

static struct mcs_layout layout_named(const char *name)
{
    struct mcs_layout l;
    assert_int_equal(mcs_layout_from_name(name, &l), MCS_OK);
    return l;
}

/* A custom layout: the λ of `lambdas` (the first must be 1), each with stats mask `masks`. */
static struct mcs_layout layout_custom(uint32_t nt, const double *lambdas, const uint32_t *masks,
                                       uint32_t features)
{
    struct mcs_layout l;
    memset(&l, 0, sizeof l);
    l.ntransforms = nt;
    for (uint32_t k = 0; k < nt; k++) {
        l.lambda[k] = lambdas[k];
        l.stats[k] = masks[k];
    }
    l.features = features;
    snprintf(l.name, sizeof l.name, "custom");
    assert_int_equal(mcs_layout_finish(&l, NULL), MCS_OK);
    return l;
}

/* The generic-path layout: masks that are not the full 7-set, pow() transforms, depth only. */
static struct mcs_layout layout_generic(void)
{
    const double lambdas[] = {1.0, 3.0, 0.75};
    const uint32_t masks[] = {MCS_STATS_MOMENTS | MCS_STAT_BIT(MCS_STAT_CX) |
                                  MCS_STAT_BIT(MCS_STAT_M1),
                              MCS_STATS_MEAN_M2 | MCS_STAT_BIT(MCS_STAT_CY), MCS_STATS_FULL};
    return layout_custom(3, lambdas, masks, MCS_FEATURE_DEPTH);
}

static void stats_init(struct mcs_stats *st, const struct mcs_layout *l, uint32_t w, uint32_t h)
{
    assert_int_equal(mcs_stats_init(st, l, w, h), MCS_OK);
}

static double uniform(unsigned short seed[3])
{
    return erand48(seed);
}

/* A radiance-like value: zeros, exponential body, rare heavy tail. */
static double radiance(unsigned short seed[3], double scale)
{
    const double p = uniform(seed);
    if (p < ZERO_FRACTION)
        return 0.0;
    if (p < ZERO_FRACTION + HEAVY_FRACTION)
        return scale * pow(1.0 - uniform(seed), HEAVY_POWER);
    return -scale * log(1.0 - uniform(seed));
}

/* A light-tailed value: |normal| around a mean of 5·scale (Box-Muller). */
static double light(unsigned short seed[3], double scale)
{
    const double two_pi = 6.283185307179586;
    const double r = sqrt(-2.0 * log(1.0 - uniform(seed))), phi = two_pi * uniform(seed);
    return scale * fabs(5.0 + r * cos(phi));
}

enum tail { TAIL_HEAVY, TAIL_LIGHT };

static void fill_samples_tail(struct mcs_sample *s, size_t n, double scale, enum tail tail,
                              unsigned short seed[3])
{
    for (size_t i = 0; i < n; i++) {
        memset(&s[i], 0, sizeof s[i]);
        for (int c = 0; c < MCS_CHANNELS; c++)
            s[i].rgb[c] = tail == TAIL_HEAVY ? radiance(seed, scale * (1.0 + c))
                                             : light(seed, scale * (1.0 + c));
        s[i].u = uniform(seed);
        s[i].v = uniform(seed);
        for (int c = 0; c < 3; c++) {
            s[i].albedo[c] = (float)uniform(seed);
            s[i].normal[c] = (float)(2.0 * uniform(seed) - 1.0);
        }
        s[i].depth = (float)(10.0 * uniform(seed));
    }
}

static void fill_samples(struct mcs_sample *s, size_t n, double scale, unsigned short seed[3])
{
    fill_samples_tail(s, n, scale, TAIL_HEAVY, seed);
}

static void add_all(struct mcs_stats *st, uint32_t x, uint32_t y, const struct mcs_sample *s,
                    size_t n)
{
    for (size_t i = 0; i < n; i++)
        mcs_stats_add(st, x, y, &s[i]);
}

/* The transformed value mcstat must see: sanitised (§12.1), then x^λ/λ in long double. */
static long double ref_value(const struct mcs_sample *s, int c, double lambda)
{
    for (int j = 0; j < MCS_CHANNELS; j++)
        if (!isfinite(s->rgb[j]))
            return 0.0L;
    const long double x = s->rgb[c] > 0.0 ? s->rgb[c] : 0.0;
    const long double t = lambda == 1.0 ? x : powl(x, (long double)lambda) / (long double)lambda;
    return t < MCS_STATS_VALUE_MAX ? t : MCS_STATS_VALUE_MAX;
}

static long double ref_pos(double u)
{
    if (!(u >= 0.0))
        u = 0.0;
    if (u >= 1.0)
        u = nextafter(1.0, 0.0);
    return (long double)u - 0.5L;
}

/* Two-pass long-double reference of one transform and channel. */
struct ref {
    long double n, mean, m[5]; /* m[2..4] = Σ(x − x̄)^r */
    long double a[5]; /* a[2..4] = Σ|x − x̄|^r, the magnitude rounding errors scale with */
    long double cx, cy, sad; /* exact co-moments; Σ|x − x̄| */
    long double m1;          /* the online M1 recurrence of §2.3, in long double */
};

static void ref_compute(const struct mcs_sample *s, size_t n, double lambda, int c, struct ref *r)
{
    memset(r, 0, sizeof *r);
    r->n = (long double)n;
    long double *x = malloc((n ? n : 1) * sizeof *x); /* powl is slow: transform once */
    assert_non_null(x);
    long double run = 0.0L;
    for (size_t i = 0; i < n; i++) {
        x[i] = ref_value(&s[i], c, lambda);
        const long double d = x[i] - run, dn = d / (long double)(i + 1);
        run += dn;
        r->m1 += sqrtl(d * (d - dn));
        r->mean += x[i];
    }
    r->mean /= r->n;
    for (size_t i = 0; i < n; i++) {
        const long double d = x[i] - r->mean;
        r->m[2] += d * d;
        r->m[3] += d * d * d;
        r->m[4] += d * d * d * d;
        r->a[2] += d * d;
        r->a[3] += fabsl(d * d * d);
        r->a[4] += d * d * d * d;
        r->cx += d * ref_pos(s[i].u);
        r->cy += d * ref_pos(s[i].v);
        r->sad += fabsl(d);
    }
    free(x);
}

/* Natural magnitudes: s = population s.d.; a constant pixel falls back to |μ| (then 0 = 0). */
static double ref_sd(const struct ref *r)
{
    const double sd = (double)sqrtl(r->m[2] / r->n);
    return sd > 0.0 ? sd : fabs((double)r->mean) + DBL_MIN;
}

/*
 * Natural magnitude of M_k: n·s^k, or Σ|x − x̄|^k where a heavy tail makes that larger (radiance
 * with fireflies has kurtosis in the thousands; rounding errors scale with the absolute sum).
 */
static double moment_scale(const struct ref *r, int k)
{
    return fmax((double)r->n * pow(ref_sd(r), k), (double)r->a[k]);
}

static double plane(const struct mcs_stats *st, uint32_t x, uint32_t y, uint32_t k, enum mcs_stat s,
                    int c)
{
    return mcs_stats_record(st, x, y)[st->layout.plane[k][s] + c];
}

static int carries(const struct mcs_layout *l, uint32_t k, enum mcs_stat s)
{
    return l->plane[k][s] != MCS_LAYOUT_NO_PLANE;
}

/* Expected value and natural magnitude of every statistic, from the long-double reference. */
static void ref_expect(const struct ref *r, double want[MCS_STAT_COUNT], double mag[MCS_STAT_COUNT])
{
    const double sd = ref_sd(r), dn = (double)r->n;
    want[MCS_STAT_MEAN] = (double)r->mean;
    mag[MCS_STAT_MEAN] = fmax(fabs((double)r->mean), sd);
    for (int m = 2; m <= 4; m++) {
        want[MCS_STAT_M2 + m - 2] = (double)r->m[m];
        mag[MCS_STAT_M2 + m - 2] = moment_scale(r, m);
    }
    want[MCS_STAT_CX] = (double)r->cx;
    want[MCS_STAT_CY] = (double)r->cy;
    mag[MCS_STAT_CX] = mag[MCS_STAT_CY] = dn * sd * POS_SIGMA; /* n·s·σ_u */
    want[MCS_STAT_M1] = (double)r->m1;
    mag[MCS_STAT_M1] = dn * sd;
}

/*
 * Every statistic of pixel (x, y) of st against the same pixel of `other` or, when other is
 * NULL, against the long-double reference of s[0..n); tolerances relative to the reference's
 * natural magnitudes. M1 only when check_m1 (merges approximate it).
 */
static void check_stats(const struct mcs_stats *st, const struct mcs_stats *other, uint32_t x,
                        uint32_t y, const struct mcs_sample *s, size_t n, double tol, int check_m1)
{
    const struct mcs_layout *l = &st->layout;
    char what[96];
    for (uint32_t k = 0; k < l->ntransforms; k++) {
        for (int c = 0; c < MCS_CHANNELS; c++) {
            struct ref r;
            double want[MCS_STAT_COUNT], mag[MCS_STAT_COUNT];
            ref_compute(s, n, l->lambda[k], c, &r);
            ref_expect(&r, want, mag);
            for (int q = 0; q < MCS_STAT_COUNT; q++) {
                if (!carries(l, k, (enum mcs_stat)q) || (q == MCS_STAT_M1 && !check_m1))
                    continue;
                const double w = other ? plane(other, x, y, k, (enum mcs_stat)q, c) : want[q];
                snprintf(what, sizeof what, "k%u c%d %s%s", k, c, mcs_stat_exr_name(q),
                         other ? " vs stream" : "");
                mcs_assert_close(plane(st, x, y, k, (enum mcs_stat)q, c), w, tol, mag[q], what);
            }
        }
    }
}

static void check_exact(const struct mcs_stats *st, uint32_t x, uint32_t y,
                        const struct mcs_sample *s, size_t n, double tol, int check_m1)
{
    check_stats(st, NULL, x, y, s, n, tol, check_m1);
}

static void check_features(const struct mcs_stats *st, uint32_t x, uint32_t y,
                           const struct mcs_sample *s, size_t n)
{
    long double a[3] = {0}, nn[3] = {0}, dep = 0.0L;
    for (size_t i = 0; i < n; i++) {
        for (int c = 0; c < 3; c++) {
            a[c] += isfinite(s[i].albedo[c]) ? s[i].albedo[c] : 0.0f;
            nn[c] += isfinite(s[i].normal[c]) ? s[i].normal[c] : 0.0f;
        }
        dep += isfinite(s[i].depth) ? s[i].depth : 0.0f;
    }
    float fa[3], fn[3], fd;
    mcs_stats_features(st, x, y, fa, fn, &fd);
    const struct mcs_layout *l = &st->layout;
    for (int c = 0; c < 3; c++) {
        const double ea = l->plane_albedo == MCS_LAYOUT_NO_PLANE ? 0.0 : (double)(a[c] / n);
        const double en = l->plane_normal == MCS_LAYOUT_NO_PLANE ? 0.0 : (double)(nn[c] / n);
        mcs_assert_close(fa[c], ea, FLT_EPSILON, 1.0, "albedo mean");
        mcs_assert_close(fn[c], en, FLT_EPSILON, 1.0, "normal mean");
    }
    const double ed = l->plane_depth == MCS_LAYOUT_NO_PLANE ? 0.0 : (double)(dep / n);
    mcs_assert_close(fd, ed, FLT_EPSILON, 10.0, "depth mean");
}

static int all_finite(const struct mcs_stats *st)
{
    const size_t count = (size_t)st->width * st->height * st->layout.nplanes;
    for (size_t i = 0; i < count; i++)
        if (!isfinite(st->acc[i]))
            return 0;
    return 1;
}

/* Finalize every transform and channel of a pixel; no value may be NaN. */
static void check_finalize_no_nan(const struct mcs_stats *st, uint32_t x, uint32_t y)
{
    const uint64_t n = st->count[(size_t)y * st->width + x];
    for (uint32_t k = 0; k < st->layout.ntransforms; k++) {
        for (uint32_t c = 0; c < MCS_CHANNELS; c++) {
            struct mcs_moments m;
            struct mcs_derived d;
            mcs_stats_moments(st, x, y, k, c, &m);
            mcs_moments_derive(n, &m, 1, &d);
            const double v[] = {m.mean, m.var, m.skew, m.kurt, m.cx,  m.cy,      m.mad,
                                d.m2,   d.m3,  d.m4,   d.jb,   d.se2, d.var_lev, d.var_mean};
            for (size_t i = 0; i < sizeof v / sizeof v[0]; i++)
                assert_true(isfinite(v[i]));
            assert_false(isnan(d.ln_s2));
            assert_false(isnan(d.ln_s2_lev));
        }
    }
}

/* ------------------------------------------------------------------ §2.6 unit-test vector */

struct vector_row {
    double lambda;
    double mean, m2, m3, m4, m1, cx, cy; /* raw accumulators (mean unshifted) */
    double cx_online, cy_online;         /* the authors' online approximation */
    double s2, jb, lev_exact, lev_online, ln_s2, se2;
};

/* §2.6 tables; μ of λ ≠ 1 gets +1/λ (mcstat's Box-Cox is unshifted). */
static const struct vector_row vector_rows[] = {
    {1.0, 2.3, 42.8, 164.97, 1096.946, 9.4423820, 3.195, 0.68, 2.4083333, 0.7225, 10.7, 1.4463373,
     3.382154, 4.7874952, 3.1944249, 0.64852744},
    {0.25, -0.23048291 + 4.0, 24.149664, -26.781549, 279.40580, 8.6285977, 2.4533304, -0.75940686,
     1.2798455, -0.24910694, 6.0374160, 0.28833814, 0.49313262, 3.3988730, 2.6221572, 0.49885716},
    {0.5, 0.37989899 + 2.0, 17.680404, 20.844675, 148.32493, 6.8310254, 2.1197265, -0.020588745,
     1.3677670, 0.18204582, 4.4201010, 0.40961049, 1.4959914, 2.3027389, 2.3103437, 0.49311622},
};

static void close_rel(double got, double want, const char *what)
{
    mcs_assert_close(got, want, TOL_VECTOR, fabs(want), what);
}

static void test_unit_vector(void **state)
{
    (void)state;
    static const double xs[VECTOR_N] = {0.0, 0.5, 2.0, 8.0, 1.0};
    static const double us[VECTOR_N] = {0.1, 0.7, 0.4, 0.9, 0.25};
    static const double vs[VECTOR_N] = {0.8, 0.2, 0.5, 0.6, 0.3};
    const double lambdas[] = {1.0, 0.25, 0.5};
    const uint32_t masks[] = {MCS_STATS_FULL, MCS_STATS_FULL, MCS_STATS_FULL};
    struct mcs_layout l = layout_custom(3, lambdas, masks, 0);
    struct mcs_stats st;
    stats_init(&st, &l, 1, 1);
    for (int i = 0; i < VECTOR_N; i++) {
        struct mcs_sample s = {.rgb = {xs[i], xs[i], xs[i]}, .u = us[i], .v = vs[i]};
        mcs_stats_add(&st, 0, 0, &s);
    }
    assert_int_equal(st.count[0], VECTOR_N);
    for (uint32_t k = 0; k < 3; k++) {
        const struct vector_row *w = &vector_rows[k];
        assert_true(st.layout.lambda[k] == w->lambda);
        for (int c = 0; c < MCS_CHANNELS; c++) {
            close_rel(plane(&st, 0, 0, k, MCS_STAT_MEAN, c), w->mean, "mean");
            close_rel(plane(&st, 0, 0, k, MCS_STAT_M2, c), w->m2, "M2");
            close_rel(plane(&st, 0, 0, k, MCS_STAT_M3, c), w->m3, "M3");
            close_rel(plane(&st, 0, 0, k, MCS_STAT_M4, c), w->m4, "M4");
            close_rel(plane(&st, 0, 0, k, MCS_STAT_M1, c), w->m1, "M1");
            close_rel(plane(&st, 0, 0, k, MCS_STAT_CX, c), w->cx, "Cx exact");
            close_rel(plane(&st, 0, 0, k, MCS_STAT_CY, c), w->cy, "Cy exact");

            struct mcs_moments m;
            struct mcs_derived d;
            mcs_stats_moments(&st, 0, 0, k, (uint32_t)c, &m);
            mcs_moments_derive(VECTOR_N, &m, 1, &d);
            close_rel(m.var, w->s2, "s2");
            close_rel(d.jb, w->jb, "JB");
            close_rel(d.var_lev, w->lev_exact, "s2_LEV (exact Cx, Cy)");
            close_rel(d.ln_s2, w->ln_s2, "lnS2");
            close_rel(d.se2, w->se2, "se2");
            close_rel(d.var_mean, w->s2 / VECTOR_N, "var_mean");

            /* The derived formulas with the authors' online co-moments (§2.6 third table). */
            m.cx = w->cx_online / (VECTOR_N - 1);
            m.cy = w->cy_online / (VECTOR_N - 1);
            mcs_moments_derive(VECTOR_N, &m, 1, &d);
            close_rel(d.var_lev, w->lev_online, "s2_LEV (online Cx, Cy)");
        }
    }
    mcs_stats_fini(&st);
}

/* ------------------------------------------------------------------ add vs two-pass */

static void add_vs_reference(const struct mcs_layout *l, double scale, uint16_t seed_lo)
{
    unsigned short seed[3] = {0x1234, 0x5678, seed_lo};
    struct mcs_sample *s = calloc(NSAMPLES_RANDOM, sizeof *s);
    assert_non_null(s);
    fill_samples(s, NSAMPLES_RANDOM, scale, seed);
    struct mcs_stats st;
    stats_init(&st, l, 3, 2);
    add_all(&st, 2, 1, s, NSAMPLES_RANDOM);
    assert_int_equal(st.count[1 * 3 + 2], NSAMPLES_RANDOM);
    assert_int_equal(st.count[0], 0);
    check_exact(&st, 2, 1, s, NSAMPLES_RANDOM, TOL_EXACT, 1);
    check_features(&st, 2, 1, s, NSAMPLES_RANDOM);
    /* S_u, S_v are plain sums of u − ½ */
    if (st.layout.plane_su != MCS_LAYOUT_NO_PLANE) {
        long double su = 0.0L;
        for (size_t i = 0; i < NSAMPLES_RANDOM; i++)
            su += ref_pos(s[i].u);
        mcs_assert_close(mcs_stats_record(&st, 2, 1)[st.layout.plane_su], su, TOL_EXACT,
                         NSAMPLES_RANDOM * POS_SIGMA, "S_u");
    }
    check_finalize_no_nan(&st, 2, 1);
    mcs_stats_fini(&st);
    free(s);
}

static void test_add_vs_two_pass(void **state)
{
    (void)state;
    struct mcs_layout mcl = layout_named("mcl"), gen = layout_generic();
    struct mcs_layout mt5 = layout_named("mt5"), m = layout_named("m");
    add_vs_reference(&mcl, 1.0, 1);
    add_vs_reference(&gen, 1.0, 2);
    add_vs_reference(&mt5, 1.0, 3);
    add_vs_reference(&m, 1.0, 4);
}

/* Magnitudes 1e-30..1e30: exact everywhere, and skewness/kurtosis do not move with scale. */
static void test_extreme_magnitudes(void **state)
{
    (void)state;
    static const double scales[] = {1e-30, 1e-10, 1.0, 1e10, 1e30};
    struct mcs_layout l = layout_named("mt4");
    double skew0[MCS_LAYOUT_MAX_TRANSFORMS] = {0}, kurt0[MCS_LAYOUT_MAX_TRANSFORMS] = {0};
    for (size_t i = 0; i < sizeof scales / sizeof scales[0]; i++) {
        add_vs_reference(&l, scales[i], 7); /* same seed: the same data, scaled */
        unsigned short seed[3] = {0x1234, 0x5678, 7};
        struct mcs_sample *s = calloc(NSAMPLES_RANDOM, sizeof *s);
        assert_non_null(s);
        fill_samples(s, NSAMPLES_RANDOM, scales[i], seed);
        struct mcs_stats st;
        stats_init(&st, &l, 1, 1);
        add_all(&st, 0, 0, s, NSAMPLES_RANDOM);
        for (uint32_t k = 0; k < l.ntransforms; k++) {
            struct mcs_moments m;
            mcs_stats_moments(&st, 0, 0, k, 0, &m);
            if (i == 0) {
                skew0[k] = m.skew;
                kurt0[k] = m.kurt;
            }
            mcs_assert_close(m.skew, skew0[k], TOL_EXACT * 1e2, 1.0 + fabs(skew0[k]), "skew");
            mcs_assert_close(m.kurt, kurt0[k], TOL_EXACT * 1e2, kurt0[k], "kurt");
        }
        mcs_stats_fini(&st);
        free(s);
    }
}

/* ------------------------------------------------------------------ merge */

/* Random cut points: `parts` non-empty contiguous ranges of [0, n). */
static void random_cuts(size_t n, int parts, size_t *cut, unsigned short seed[3])
{
    cut[0] = 0;
    cut[parts] = n;
    for (int p = 1; p < parts; p++)
        cut[p] = 1 + (size_t)(uniform(seed) * (double)(n - 1));
    for (int i = 1; i < parts; i++) /* insertion sort of cut[1..parts-1] */
        for (int j = i; j > 1 && cut[j] < cut[j - 1]; j--) {
            const size_t t = cut[j];
            cut[j] = cut[j - 1];
            cut[j - 1] = t;
        }
    for (int p = 1; p <= parts; p++) /* make every part non-empty */
        if (cut[p] <= cut[p - 1])
            cut[p] = cut[p - 1] + 1;
    assert_true(cut[parts] == n);
}

/*
 * The documented M1 bound over a left fold of parts: E = Σ_p |M1_p − SAD_p| plus
 * (2·nab + sqrt(nab))·|δ| per merge; the merged M1 must be within E of the exact SAD. With
 * light tails it must also stay close to the stream's M1 (with heavy tails both are unstable
 * estimates of SAD: a firefly's weight depends on where it falls in its stream).
 */
static void check_m1_bound(struct mcs_stats *parts, int np, const size_t *cut,
                           const struct mcs_sample *s, const struct mcs_stats *merged,
                           const struct mcs_stats *seq, enum tail tail)
{
    const struct mcs_layout *l = &merged->layout;
    for (uint32_t k = 0; k < l->ntransforms; k++) {
        if (!carries(l, k, MCS_STAT_M1))
            continue;
        for (int c = 0; c < MCS_CHANNELS; c++) {
            long double bound = 0.0L, n_acc = 0.0L, mu_acc = 0.0L;
            for (int p = 0; p < np; p++) {
                struct ref r;
                const size_t cnt = cut[p + 1] - cut[p];
                ref_compute(s + cut[p], cnt, l->lambda[k], c, &r);
                bound += fabsl(plane(&parts[p], 0, 0, k, MCS_STAT_M1, c) - r.sad);
                if (p > 0) {
                    const long double nab = n_acc * cnt / (n_acc + cnt);
                    const long double delta = fabsl(r.mean - mu_acc);
                    bound += (2.0L * nab + sqrtl(nab)) * delta;
                }
                mu_acc = (mu_acc * n_acc + r.mean * cnt) / (n_acc + cnt);
                n_acc += cnt;
            }
            struct ref all;
            ref_compute(s, cut[np], l->lambda[k], c, &all);
            const double got = plane(merged, 0, 0, k, MCS_STAT_M1, c);
            mcs_assert_close(got, all.sad, 1.0,
                             (double)bound * (1.0 + TOL_BOUND_SLACK) + TOL_EXACT * (double)all.sad,
                             "M1 merge bound");
            const double stream = plane(seq, 0, 0, k, MCS_STAT_M1, c);
            if (tail == TAIL_LIGHT)
                mcs_assert_close(got, stream, TOL_M1_STREAM, stream, "M1 merged vs stream");
        }
    }
}

static void merge_partitions(const struct mcs_layout *l, int np, enum tail tail, uint16_t seed_lo)
{
    unsigned short seed[3] = {0x4321, 0x8765, seed_lo};
    struct mcs_sample *s = calloc(NSAMPLES_RANDOM, sizeof *s);
    struct mcs_stats parts[MAX_PARTS], seq, fold, tree[MAX_PARTS];
    size_t cut[MAX_PARTS + 1];
    assert_non_null(s);
    fill_samples_tail(s, NSAMPLES_RANDOM, 1.0, tail, seed);
    random_cuts(NSAMPLES_RANDOM, np, cut, seed);

    stats_init(&seq, l, 1, 1);
    add_all(&seq, 0, 0, s, NSAMPLES_RANDOM);
    stats_init(&fold, l, 1, 1);
    for (int p = 0; p < np; p++) {
        stats_init(&parts[p], l, 1, 1);
        stats_init(&tree[p], l, 1, 1);
        add_all(&parts[p], 0, 0, s + cut[p], cut[p + 1] - cut[p]);
        add_all(&tree[p], 0, 0, s + cut[p], cut[p + 1] - cut[p]);
        assert_int_equal(mcs_stats_merge(&fold, 0, 0, &parts[p]), MCS_OK);
    }
    /* Pairwise tree: merged partials merged again, in stream order */
    for (int width = 1; width < np; width *= 2)
        for (int p = 0; p + width < np; p += 2 * width)
            assert_int_equal(mcs_stats_merge(&tree[p], 0, 0, &tree[p + width]), MCS_OK);

    assert_int_equal(fold.count[0], NSAMPLES_RANDOM);
    assert_int_equal(tree[0].count[0], NSAMPLES_RANDOM);
    check_exact(&fold, 0, 0, s, NSAMPLES_RANDOM, TOL_EXACT, 0);
    check_exact(&tree[0], 0, 0, s, NSAMPLES_RANDOM, TOL_EXACT, 0);
    check_stats(&fold, &seq, 0, 0, s, NSAMPLES_RANDOM, TOL_EXACT, 0);
    check_stats(&tree[0], &seq, 0, 0, s, NSAMPLES_RANDOM, TOL_EXACT, 0);
    check_features(&fold, 0, 0, s, NSAMPLES_RANDOM);
    check_m1_bound(parts, np, cut, s, &fold, &seq, tail);
    for (int p = 0; p < np; p++) {
        mcs_stats_fini(&parts[p]);
        mcs_stats_fini(&tree[p]);
    }
    mcs_stats_fini(&seq);
    mcs_stats_fini(&fold);
    free(s);
}

static void test_merge_partitions(void **state)
{
    (void)state;
    static const int counts[] = {2, 3, 5, 8, 13, 32, 64};
    struct mcs_layout mcl = layout_named("mcl"), gen = layout_generic();
    for (size_t i = 0; i < sizeof counts / sizeof counts[0]; i++) {
        merge_partitions(&mcl, counts[i], TAIL_HEAVY, (uint16_t)i);
        merge_partitions(&mcl, counts[i], TAIL_LIGHT, (uint16_t)(i + 50));
        merge_partitions(&gen, counts[i], TAIL_HEAVY, (uint16_t)(i + 100));
    }
}

/* Folding single-sample accumulators in by merge reproduces the stream, M1 included. */
static void test_merge_single_samples_is_stream(void **state)
{
    (void)state;
    enum { N = 500 };
    unsigned short seed[3] = {1, 2, 3};
    struct mcs_sample s[N];
    fill_samples(s, N, 1.0, seed);
    struct mcs_layout l = layout_named("mcl");
    struct mcs_stats acc, one;
    stats_init(&acc, &l, 1, 1);
    stats_init(&one, &l, 1, 1);
    for (int i = 0; i < N; i++) {
        mcs_stats_clear(&one);
        mcs_stats_add(&one, 0, 0, &s[i]);
        assert_int_equal(mcs_stats_merge(&acc, 0, 0, &one), MCS_OK);
    }
    check_exact(&acc, 0, 0, s, N, TOL_EXACT, 1);
    mcs_stats_fini(&acc);
    mcs_stats_fini(&one);
}

/* A tile merged at an offset lands on its pixels only; merging is bit-deterministic. */
static void test_merge_offset_and_determinism(void **state)
{
    (void)state;
    enum { W = 5, H = 4, TW = 2, TH = 3, X0 = 3, Y0 = 1, SPP = 40 };
    unsigned short seed[3] = {9, 9, 9};
    struct mcs_layout l = layout_named("mcl");
    struct mcs_stats a, b, t;
    stats_init(&a, &l, W, H);
    stats_init(&b, &l, W, H);
    stats_init(&t, &l, TW, TH);
    struct mcs_sample s[2 * SPP];
    for (uint32_t y = 0; y < TH; y++) {
        for (uint32_t x = 0; x < TW; x++) {
            fill_samples(s, 2 * SPP, 1.0, seed);
            add_all(&a, X0 + x, Y0 + y, s, SPP); /* first half in the frame ... */
            add_all(&b, X0 + x, Y0 + y, s, SPP);
            add_all(&t, x, y, s + SPP, SPP); /* ... second half in the tile */
        }
    }
    assert_int_equal(mcs_stats_merge(&a, X0, Y0, &t), MCS_OK);
    assert_int_equal(mcs_stats_merge(&b, X0, Y0, &t), MCS_OK);
    check_exact(&a, X0 + TW - 1, Y0 + TH - 1, s, 2 * SPP, TOL_EXACT, 0); /* the last pixel's */
    assert_memory_equal(a.acc, b.acc, (size_t)W * H * l.nplanes * sizeof(double));
    for (uint32_t y = 0; y < H; y++)
        for (uint32_t x = 0; x < W; x++) {
            const int inside = x >= X0 && y >= Y0;
            assert_int_equal(a.count[y * W + x], inside ? 2 * SPP : 0);
        }
    mcs_stats_fini(&a);
    mcs_stats_fini(&b);
    mcs_stats_fini(&t);
}

static void test_merge_mismatch(void **state)
{
    (void)state;
    struct mcs_layout mcl = layout_named("mcl"), mc = layout_named("mc");
    struct mcs_layout mcl_depth = mcl;
    mcl_depth.features |= MCS_FEATURE_DEPTH;
    assert_int_equal(mcs_layout_finish(&mcl_depth, NULL), MCS_OK);
    struct mcs_stats dst, other, depth, big, tile;
    stats_init(&dst, &mcl, 4, 4);
    stats_init(&other, &mc, 2, 2);
    stats_init(&depth, &mcl_depth, 2, 2);
    stats_init(&big, &mcl, 5, 1);
    stats_init(&tile, &mcl, 2, 2);
    struct mcs_sample s = {.rgb = {1, 2, 3}, .u = 0.3, .v = 0.6};
    mcs_stats_add(&dst, 1, 1, &s);
    mcs_stats_add(&other, 0, 0, &s);
    mcs_stats_add(&tile, 0, 0, &s);
    const size_t bytes = 16 * mcl.nplanes * sizeof(double);
    double *before = malloc(bytes);
    assert_non_null(before);
    memcpy(before, dst.acc, bytes);

    assert_int_equal(mcs_stats_merge(&dst, 0, 0, &other), MCS_ERR_MISMATCH);
    assert_int_equal(mcs_stats_merge(&dst, 0, 0, &depth), MCS_ERR_MISMATCH);
    assert_int_equal(mcs_stats_merge(&dst, 0, 0, &big), MCS_ERR_MISMATCH);
    assert_int_equal(mcs_stats_merge(&dst, 3, 0, &tile), MCS_ERR_MISMATCH);
    assert_int_equal(mcs_stats_merge(&dst, 0, 3, &tile), MCS_ERR_MISMATCH);
    assert_int_equal(mcs_stats_merge(&dst, UINT32_MAX, 0, &tile), MCS_ERR_MISMATCH);
    assert_memory_equal(before, dst.acc, bytes);
    assert_int_equal(dst.count[5], 1);
    assert_int_equal(mcs_stats_merge(&dst, 2, 2, &tile), MCS_OK);
    assert_int_equal(dst.count[2 * 4 + 2], 1);
    assert_int_equal(mcs_stats_merge(NULL, 0, 0, &tile), MCS_ERR_MISSING_CONTEXT);
    assert_int_equal(mcs_stats_merge(&tile, 0, 0, &tile), MCS_ERR_INVALID_ARGUMENT);
    free(before);
    mcs_stats_fini(&dst);
    mcs_stats_fini(&other);
    mcs_stats_fini(&depth);
    mcs_stats_fini(&big);
    mcs_stats_fini(&tile);
}

/* ------------------------------------------------------------------ extremes */

static void test_firefly(void **state)
{
    (void)state;
    const double lambdas[] = {1.0, 0.25};
    const uint32_t masks[] = {MCS_STATS_FULL, MCS_STATS_FULL};
    struct mcs_layout l = layout_custom(2, lambdas, masks, 0);
    struct mcs_stats st;
    stats_init(&st, &l, 1, 1);
    struct mcs_sample one = {.rgb = {1, 1, 1}, .u = 0.5, .v = 0.5};
    struct mcs_sample fly = {
        .rgb = {FIREFLY_VALUE, FIREFLY_VALUE, FIREFLY_VALUE}, .u = 0.5, .v = 0.5};
    for (int i = 0; i < FIREFLY_BACKGROUND; i++) {
        if (i == FIREFLY_BACKGROUND / 2)
            mcs_stats_add(&st, 0, 0, &fly);
        mcs_stats_add(&st, 0, 0, &one);
    }
    /* N values b and one value F: closed forms with δ = F − b, n = N + 1 */
    for (uint32_t k = 0; k < 2; k++) {
        const long double lam = (long double)l.lambda[k];
        const long double b = 1.0L / lam, f = powl(FIREFLY_VALUE, lam) / lam;
        const long double bn = FIREFLY_BACKGROUND, n = bn + 1.0L, d = f - b;
        const long double mean = (bn * b + f) / n;
        const long double m2 = bn * d * d / n;
        const long double m3 = d * d * d * bn * (bn - 1.0L) / (n * n);
        const long double m4 = d * d * d * d * bn * (1.0L + bn * bn * bn) / (n * n * n * n);
        const double sd = (double)sqrtl(m2 / n);
        mcs_assert_close(plane(&st, 0, 0, k, MCS_STAT_MEAN, 1), mean, TOL_EXACT, fabs((double)mean),
                         "firefly mean");
        mcs_assert_close(plane(&st, 0, 0, k, MCS_STAT_M2, 1), m2, TOL_EXACT, (double)m2,
                         "firefly M2");
        /* |M3| ≫ n·s³ here (g1 ≈ 1e3): its own magnitude is the natural one */
        mcs_assert_close(plane(&st, 0, 0, k, MCS_STAT_M3, 1), m3, TOL_EXACT,
                         fmax(fabs((double)m3), (double)n * pow(sd, 3)), "firefly M3");
        mcs_assert_close(plane(&st, 0, 0, k, MCS_STAT_M4, 1), m4, TOL_EXACT, (double)m4,
                         "firefly M4");
        /* all positions are the centre: the co-moments are exactly 0 */
        assert_true(plane(&st, 0, 0, k, MCS_STAT_CX, 1) == 0.0);
    }
    check_finalize_no_nan(&st, 0, 0);
    mcs_stats_fini(&st);
}

static void check_constant(const struct mcs_stats *st, uint32_t x, uint32_t y, double value)
{
    for (uint32_t k = 0; k < st->layout.ntransforms; k++) {
        const double lam = st->layout.lambda[k];
        const double t = lam == 1.0 ? value : pow(value, lam) / lam;
        for (int c = 0; c < MCS_CHANNELS; c++) {
            mcs_assert_close(plane(st, x, y, k, MCS_STAT_MEAN, c), t, 4 * DBL_EPSILON, t, "mean");
            assert_true(plane(st, x, y, k, MCS_STAT_M2, c) == 0.0);
            assert_true(plane(st, x, y, k, MCS_STAT_M3, c) == 0.0);
            assert_true(plane(st, x, y, k, MCS_STAT_M4, c) == 0.0);
            assert_true(plane(st, x, y, k, MCS_STAT_CX, c) == 0.0);
            assert_true(plane(st, x, y, k, MCS_STAT_CY, c) == 0.0);
            assert_true(plane(st, x, y, k, MCS_STAT_M1, c) == 0.0);
            struct mcs_moments m;
            struct mcs_derived d;
            mcs_stats_moments(st, x, y, k, (uint32_t)c, &m);
            mcs_moments_derive(st->count[y * st->width + x], &m, 1, &d);
            assert_true(m.var == 0.0 && m.skew == 0.0 && m.kurt == 3.0);
            assert_true(d.jb == 0.0 && d.se2 == 0.0 && d.var_lev == 0.0 && d.var_mean == 0.0);
            assert_true(d.ln_s2 == -HUGE_VAL && d.ln_s2_lev == -HUGE_VAL);
        }
    }
}

static void test_constant_pixels(void **state)
{
    (void)state;
    enum { N = 1000, PARTS = 7 };
    static const double values[] = {0.7, 1e-30, 3.3e25, 0.0};
    unsigned short seed[3] = {5, 6, 7};
    struct mcs_layout l = layout_named("mt4");
    for (size_t i = 0; i < sizeof values / sizeof values[0]; i++) {
        struct mcs_stats seq, acc, part;
        stats_init(&seq, &l, 1, 1);
        stats_init(&acc, &l, 1, 1);
        stats_init(&part, &l, 1, 1);
        for (int j = 0; j < N; j++) {
            struct mcs_sample s = {.rgb = {values[i], values[i], values[i]}};
            s.u = uniform(seed);
            s.v = uniform(seed);
            mcs_stats_add(&seq, 0, 0, &s);
            mcs_stats_add(&part, 0, 0, &s);
            if (j % (N / PARTS) == 0) {
                assert_int_equal(mcs_stats_merge(&acc, 0, 0, &part), MCS_OK);
                mcs_stats_clear(&part);
            }
        }
        assert_int_equal(mcs_stats_merge(&acc, 0, 0, &part), MCS_OK);
        assert_int_equal(acc.count[0], N);
        check_constant(&seq, 0, 0, values[i]);
        check_constant(&acc, 0, 0, values[i]);
        mcs_stats_fini(&seq);
        mcs_stats_fini(&acc);
        mcs_stats_fini(&part);
    }
}

static void test_small_n(void **state)
{
    (void)state;
    struct mcs_layout l = layout_named("mcl");
    struct mcs_stats st;
    stats_init(&st, &l, 1, 1);
    struct mcs_moments m;
    struct mcs_derived d;

    /* n = 0: neutral everywhere */
    mcs_stats_moments(&st, 0, 0, 0, 0, &m);
    assert_true(m.mean == 0.0 && m.var == 0.0 && m.kurt == 3.0 && m.mad == 0.0);

    /* n = 1: the mean is the sample, M2..M4 exactly 0, finalize neutral */
    struct mcs_sample s1 = {.rgb = {2.0, 4.0, 0.5}, .u = 0.9, .v = 0.1};
    mcs_stats_add(&st, 0, 0, &s1);
    mcs_stats_moments(&st, 0, 0, 0, 1, &m);
    mcs_moments_derive(1, &m, 1, &d);
    assert_true(m.mean == 4.0 && m.var == 0.0 && m.cx == 0.0 && m.mad == 0.0);
    assert_true(plane(&st, 0, 0, 0, MCS_STAT_M2, 1) == 0.0);
    assert_true(plane(&st, 0, 0, 0, MCS_STAT_M4, 1) == 0.0);
    assert_true(d.ln_s2 == -HUGE_VAL && d.se2 == 0.0 && d.jb == 0.0 && d.var_mean == 0.0);

    /* n = 2: s² = (a − b)²/2, g1 = 0, K = 1, JB = (2/6)(0 + 4/4); n ≤ z: no Bonett terms */
    struct mcs_sample s2 = {.rgb = {2.0, 1.0, 0.5}, .u = 0.1, .v = 0.1};
    mcs_stats_add(&st, 0, 0, &s2);
    mcs_stats_moments(&st, 0, 0, 0, 1, &m);
    mcs_moments_derive(2, &m, 1, &d);
    mcs_assert_close(m.var, 4.5, DBL_EPSILON, 4.5, "n=2 s2");
    mcs_assert_close(m.skew, 0.0, DBL_EPSILON, 1.0, "n=2 skew");
    mcs_assert_close(m.kurt, 1.0, DBL_EPSILON, 1.0, "n=2 kurt");
    mcs_assert_close(d.jb, 1.0 / 3.0, DBL_EPSILON, 1.0, "n=2 JB");
    /* exact Cx: x̄ = 2.5, Σ(x − x̄)(u − ½) = 1.5·0.4 + (−1.5)(−0.4) = 1.2, over n − 1 */
    mcs_assert_close(m.cx, 1.2, DBL_EPSILON * 4, 1.2, "n=2 cx");
    assert_true(d.ln_s2 == -HUGE_VAL && d.se2 == 0.0);
    mcs_assert_close(d.var_mean, 2.25, DBL_EPSILON, 2.25, "n=2 var_mean");

    /* n = 3: the first n > z; c = 3/(3 − z), se2 = K/2 */
    struct mcs_sample s3 = {.rgb = {2.0, 7.0, 0.5}, .u = 0.5, .v = 0.5};
    mcs_stats_add(&st, 0, 0, &s3);
    mcs_stats_moments(&st, 0, 0, 0, 1, &m);
    mcs_moments_derive(3, &m, 1, &d);
    const double xs[3] = {4.0, 1.0, 7.0}, mean = 4.0;
    double m2 = 0, m4 = 0;
    for (int i = 0; i < 3; i++) {
        m2 += (xs[i] - mean) * (xs[i] - mean);
        m4 += pow(xs[i] - mean, 4);
    }
    const double kurt = 3.0 * m4 / (m2 * m2);
    mcs_assert_close(m.var, m2 / 2.0, DBL_EPSILON * 4, m2, "n=3 s2");
    mcs_assert_close(m.kurt, kurt, DBL_EPSILON * 8, kurt, "n=3 kurt");
    mcs_assert_close(d.ln_s2, log(3.0 / (3.0 - MCS_BONETT_Z) * m2 / 2.0), 1e-14, 1.0, "lnS2");
    mcs_assert_close(d.se2, kurt / 2.0, DBL_EPSILON * 8, 1.0, "n=3 se2");
    mcs_stats_fini(&st);
}

/* 10^7 samples of one pixel, offset mean (cancellation-prone), against long-double two-pass. */
static void test_ten_million(void **state)
{
    (void)state;
    const double offset = 1000.0, spread = 10.0;
    const double lambdas[] = {1.0};
    const uint32_t masks[] = {MCS_STATS_FULL};
    struct mcs_layout l = layout_custom(1, lambdas, masks, 0);
    struct mcs_stats st, half;
    stats_init(&st, &l, 1, 1);
    stats_init(&half, &l, 1, 1);
    unsigned short seed[3] = {11, 12, 13};
    long double sum = 0.0L;
    for (int i = 0; i < NSAMPLES_LARGE; i++) {
        struct mcs_sample s = {.u = 0.5, .v = 0.5};
        s.rgb[0] = s.rgb[1] = s.rgb[2] = offset + spread * uniform(seed);
        mcs_stats_add(i < NSAMPLES_LARGE / 2 ? &st : &half, 0, 0, &s);
        sum += s.rgb[0];
    }
    assert_int_equal(mcs_stats_merge(&st, 0, 0, &half), MCS_OK);
    assert_int_equal(st.count[0], NSAMPLES_LARGE);
    const long double n = NSAMPLES_LARGE, mean = sum / n;
    long double c[5] = {0};
    seed[0] = 11;
    seed[1] = 12;
    seed[2] = 13;
    for (int i = 0; i < NSAMPLES_LARGE; i++) {
        const long double d = offset + spread * uniform(seed) - mean;
        c[2] += d * d;
        c[3] += d * d * d;
        c[4] += d * d * d * d;
    }
    const double sd = (double)sqrtl(c[2] / n);
    mcs_assert_close(plane(&st, 0, 0, 0, MCS_STAT_MEAN, 0), mean, TOL_EXACT, (double)mean, "mean");
    for (int m = 2; m <= 4; m++)
        mcs_assert_close(plane(&st, 0, 0, 0, (enum mcs_stat)(MCS_STAT_M2 + m - 2), 0), c[m],
                         TOL_EXACT, (double)n * pow(sd, m), "M_k at n = 1e7");
    mcs_stats_fini(&st);
    mcs_stats_fini(&half);
}

/* NaN/Inf/negative samples: counted per reason, entered as 0; positions and features guarded. */
static void test_sanitisation(void **state)
{
    (void)state;
    const double inf = HUGE_VAL, nan = NAN;
    struct mcs_sample s[] = {
        {.rgb = {nan, 1.0, 1.0}, .u = 0.2, .v = 0.2},
        {.rgb = {1.0, inf, 1.0}, .u = nan, .v = -3.0},
        {.rgb = {-inf, -1.0, 2.0}, .u = 7.0, .v = 1.0},
        {.rgb = {-1.0, 2.0, 3.0}, .u = 0.4, .v = 0.9},
        {.rgb = {-0.0, 5.0, -1e-300}, .u = 0.6, .v = 0.1},
        {.rgb = {4.0, 1.0, 0.0}, .u = 0.99, .v = 0.5},
        {.rgb = {1e200, 1e300, DBL_MAX}, .u = 0.5, .v = 0.5},
    };
    const size_t n = sizeof s / sizeof s[0];
    s[0].albedo[0] = nan;
    s[1].normal[2] = (float)inf;
    s[2].depth = -(float)inf;
    s[3].albedo[1] = 0.5f;
    struct mcs_layout l = layout_named("mt5");
    l.features |= MCS_FEATURE_DEPTH;
    assert_int_equal(mcs_layout_finish(&l, NULL), MCS_OK);
    struct mcs_stats st;
    stats_init(&st, &l, 1, 1);
    add_all(&st, 0, 0, s, n);
    assert_int_equal(st.count[0], n);
    assert_int_equal(st.rejected[MCS_REJECT_NONFINITE], 3);
    assert_int_equal(st.rejected[MCS_REJECT_NEGATIVE], 2); /* −0.0 is not negative */
    assert_true(all_finite(&st));
    check_finalize_no_nan(&st, 0, 0);
    /* λ = 1: exact against the sanitised values, the 1e200+ sample included */
    check_exact(&st, 0, 0, s, n, TOL_EXACT, 1);
    check_features(&st, 0, 0, s, n);
    mcs_stats_fini(&st);
}

/* Derived values never become NaN, whatever (even corrupt) moments they are given. */
static void test_derive_guards(void **state)
{
    (void)state;
    const struct mcs_moments bad[] = {
        {.var = NAN, .kurt = 3.0},
        {.var = 1.0, .skew = NAN, .kurt = HUGE_VAL, .mad = NAN, .cx = HUGE_VAL},
        {.var = -1.0, .kurt = 3.0},
        {.var = HUGE_VAL, .kurt = 3.0},
        {.var = 1.0, .kurt = 3.0, .mad = 10.0, .cx = 10.0, .cy = -10.0}, /* LEV clamps */
    };
    static const uint64_t ns[] = {0, 1, 2, 3, 4, 1000};
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        for (size_t j = 0; j < sizeof ns / sizeof ns[0]; j++) {
            struct mcs_derived d;
            mcs_moments_derive(ns[j], &bad[i], 1, &d);
            const double v[] = {d.m2, d.m3, d.m4, d.jb, d.se2, d.var_lev, d.var_mean};
            for (size_t q = 0; q < sizeof v / sizeof v[0]; q++)
                assert_false(isnan(v[q]));
            assert_false(isnan(d.ln_s2) || isnan(d.ln_s2_lev));
            assert_true(d.var_lev >= 0.0);
        }
    }
    struct mcs_derived d;
    mcs_moments_derive(1000, &bad[4], 1, &d);
    assert_true(d.var_lev == 0.0 && d.ln_s2_lev == -HUGE_VAL && isfinite(d.ln_s2));
    mcs_moments_derive(1000, &bad[4], 0, &d); /* no covariances: LEV is s² */
    assert_true(d.var_lev == 1.0);
}

static void test_init_errors(void **state)
{
    (void)state;
    struct mcs_layout l = layout_named("mcl");
    struct mcs_stats st;
    assert_int_equal(mcs_stats_init(&st, &l, 0, 4), MCS_ERR_INVALID_ARGUMENT);
    assert_null(st.acc);
    assert_int_equal(mcs_stats_init(&st, NULL, 4, 4), MCS_ERR_INVALID_ARGUMENT);
    assert_int_equal(mcs_stats_init(NULL, &l, 4, 4), MCS_ERR_MISSING_CONTEXT);
    assert_int_equal(mcs_stats_init(&st, &l, UINT32_MAX, UINT32_MAX), MCS_ERR_TOO_BIG);
    struct mcs_layout bad = l;
    bad.lambda[0] = 0.5;
    assert_int_equal(mcs_stats_init(&st, &bad, 4, 4), MCS_ERR_LAYOUT);
    stats_init(&st, &l, 4, 4);
    struct mcs_sample s = {.rgb = {-1, 2, 3}};
    mcs_stats_add(&st, 3, 3, &s);
    mcs_stats_clear(&st);
    assert_int_equal(st.count[15], 0);
    assert_int_equal(st.rejected[MCS_REJECT_NEGATIVE], 0);
    assert_true(mcs_stats_record(&st, 3, 3)[l.plane[0][MCS_STAT_MEAN] + 1] == 0.0);
    mcs_stats_fini(&st);
    mcs_stats_fini(&st); /* twice is safe */
}

/* ------------------------------------------------------------------ checked merge */

enum { CK_W = 7, CK_H = 6, CK_TW = 3, CK_TH = 3, CK_X0 = 4, CK_Y0 = 2, CK_SPP_MAX = 24 };

/* A private deep copy of an accumulator set (the tile a case corrupts, or a snapshot of dst). */
static void stats_copy(struct mcs_stats *out, const struct mcs_stats *in)
{
    stats_init(out, &in->layout, in->width, in->height);
    const size_t px = (size_t)in->width * in->height;
    memcpy(out->count, in->count, px * sizeof *in->count);
    memcpy(out->acc, in->acc, px * in->layout.nplanes * sizeof *in->acc);
    memcpy(out->rejected, in->rejected, sizeof in->rejected);
}

static void assert_stats_equal(const struct mcs_stats *a, const struct mcs_stats *b)
{
    const size_t px = (size_t)a->width * a->height;
    assert_memory_equal(a->count, b->count, px * sizeof *a->count);
    assert_memory_equal(a->acc, b->acc, px * a->layout.nplanes * sizeof *a->acc);
    assert_memory_equal(a->rejected, b->rejected, sizeof a->rejected);
}

/* Random pixels of 0..CK_SPP_MAX samples (pixel (0, 1) of a tile has none); counts returned. */
static void fill_random(struct mcs_stats *st, unsigned short seed[3], uint32_t *counts)
{
    struct mcs_sample s[CK_SPP_MAX];
    for (uint32_t y = 0; y < st->height; y++)
        for (uint32_t x = 0; x < st->width; x++) {
            uint32_t n = 1 + (uint32_t)(uniform(seed) * (CK_SPP_MAX - 1));
            if (x == 0 && y == 1)
                n = 0;
            fill_samples(s, n, 1.0, seed);
            s[0].rgb[1] = -s[0].rgb[1] - 1.0; /* one negative sample per pixel: counted */
            add_all(st, x, y, s, n);
            if (counts)
                counts[y * st->width + x] = n;
        }
}

/* The checked merge gives exactly the bits of mcs_stats_merge, on every layout path. */
static void test_merge_checked_identical_bits(void **state)
{
    (void)state;
    const struct mcs_layout layouts[] = {layout_named("mcl"), layout_named("mt5"),
                                         layout_named("noisy"), layout_generic()};
    for (size_t i = 0; i < sizeof layouts / sizeof layouts[0]; i++) {
        unsigned short seed[3] = {4, 5, (unsigned short)i};
        struct mcs_stats a, b, c, tile;
        uint32_t counts[CK_TW * CK_TH];
        char err[MCS_ERR_LEN] = "";
        stats_init(&a, &layouts[i], CK_W, CK_H);
        stats_init(&tile, &layouts[i], CK_TW, CK_TH);
        fill_random(&a, seed, NULL);
        a.count[(CK_Y0 + 2) * CK_W + CK_X0 + 2] = 0; /* a frame pixel with no samples yet */
        memset(mcs_stats_record(&a, CK_X0 + 2, CK_Y0 + 2), 0, layouts[i].nplanes * sizeof(double));
        fill_random(&tile, seed, counts);
        stats_copy(&b, &a);
        stats_copy(&c, &a);
        assert_int_equal(mcs_stats_merge(&a, CK_X0, CK_Y0, &tile), MCS_OK);
        const mcs_result r = mcs_stats_merge_checked(&b, CK_X0, CK_Y0, &tile, counts, err);
        if (r != MCS_OK)
            print_error("%s: %s\n", layouts[i].name, err);
        assert_int_equal(r, MCS_OK);
        assert_stats_equal(&a, &b);
        /* the two halves, as the pooled ingest runs them (validation outside its lock) */
        assert_int_equal(mcs_stats_validate(&tile, counts, err), MCS_OK);
        assert_int_equal(mcs_stats_merge_validated(&c, CK_X0, CK_Y0, &tile, err), MCS_OK);
        assert_stats_equal(&a, &c);
        mcs_stats_fini(&c);
        assert_int_equal(mcs_stats_validate(&b, NULL, err), MCS_OK); /* merged frames pass too */
        mcs_stats_fini(&a);
        mcs_stats_fini(&b);
        mcs_stats_fini(&tile);
    }
}

/* Valid extremes pass: samples clamped to MCS_STATS_VALUE_MAX (λ = 3 too), constant pixels
 * (M2 = 0), tiny values, empty pixels, every sample rejected. */
static void test_validate_accepts_extremes(void **state)
{
    (void)state;
    struct mcs_layout l = layout_named("mt5");
    l.features |= MCS_FEATURE_DEPTH;
    assert_int_equal(mcs_layout_finish(&l, NULL), MCS_OK);
    struct mcs_stats st;
    char err[MCS_ERR_LEN] = "";
    stats_init(&st, &l, 4, 1);
    const struct mcs_sample huge = {.rgb = {DBL_MAX, 1e300, 0.0},
                                    .u = 0.0,
                                    .v = POS_MAX_TEST,
                                    .albedo = {FLT_MAX, -FLT_MAX, 1.0f},
                                    .depth = FLT_MAX};
    const struct mcs_sample zero = {.rgb = {0.0, 0.0, 0.0}, .u = 0.0, .v = 0.0};
    const struct mcs_sample tiny = {.rgb = {DBL_TRUE_MIN, 1e-300, 5e-324}, .u = 0.5, .v = 0.5};
    const struct mcs_sample nan = {.rgb = {NAN, 1.0, 1.0}, .u = 0.5, .v = 0.5};
    for (int i = 0; i < 9; i++) {
        mcs_stats_add(&st, 0, 0, i % 2 ? &huge : &zero); /* maximal spread */
        mcs_stats_add(&st, 1, 0, &huge);                 /* constant at the clamp: M2 = 0 */
        mcs_stats_add(&st, 2, 0, &tiny);
        mcs_stats_add(&st, 3, 0, &nan); /* every sample rejected: a pixel of zeros, n = 9 */
    }
    const mcs_result r = mcs_stats_validate(&st, NULL, err);
    if (r != MCS_OK)
        print_error("%s\n", err);
    assert_int_equal(r, MCS_OK);
    assert_true(mcs_stats_record(&st, 1, 0)[l.plane[0][MCS_STAT_M2]] == 0.0);
    const uint32_t want[] = {9, 9, 9, 9};
    assert_int_equal(mcs_stats_validate(&st, want, err), MCS_OK);
    mcs_stats_clear(&st);
    assert_int_equal(mcs_stats_validate(&st, NULL, err), MCS_OK); /* all empty */
    mcs_stats_fini(&st);
}

/* One corruption of the tile (or of dst's counters) and what it must be refused with. */
struct bad_case {
    const char *why;
    mcs_result code;
    const char *says; /* a substring of the message: the plane or the counter */
    void (*corrupt)(struct mcs_stats *dst, struct mcs_stats *tile, uint32_t *expected);
};

/* Corruptions hit the last tile pixel, so a merge that ran before validating would have
 * changed the other eight already. */
#define LAST_X  (CK_TW - 1)
#define LAST_Y  (CK_TH - 1)
#define LAST_PX (LAST_Y * CK_TW + LAST_X)

static double *last_plane(struct mcs_stats *t, uint32_t k, enum mcs_stat st, uint32_t c)
{
    return mcs_stats_record(t, LAST_X, LAST_Y) + t->layout.plane[k][st] + c;
}

static double last_n(const struct mcs_stats *t)
{
    return (double)t->count[LAST_PX];
}

#define CORRUPT(name, body)                                                                        \
    static void name(struct mcs_stats *dst, struct mcs_stats *t, uint32_t *expected)               \
    {                                                                                              \
        (void)dst;                                                                                 \
        (void)t;                                                                                   \
        (void)expected;                                                                            \
        body;                                                                                      \
    }
CORRUPT(c_nan_mean, *last_plane(t, 0, MCS_STAT_MEAN, 0) = NAN)
CORRUPT(c_inf_m4, *last_plane(t, 1, MCS_STAT_M4, 2) = HUGE_VAL)
CORRUPT(c_neg_m2, *last_plane(t, 0, MCS_STAT_M2, 1) = -1.0)
CORRUPT(c_neg_m4, *last_plane(t, 1, MCS_STAT_M4, 0) = -1e-300)
CORRUPT(c_neg_m1, *last_plane(t, 0, MCS_STAT_M1, 0) = -0.5)
CORRUPT(c_big_mean, *last_plane(t, 0, MCS_STAT_MEAN, 2) = -2.0 * MCS_STATS_VALUE_MAX)
CORRUPT(c_big_m2, *last_plane(t, 0, MCS_STAT_M2, 0) = 2.1 * last_n(t) * 1e120)
CORRUPT(c_big_m3, *last_plane(t, 1, MCS_STAT_M3, 1) = -1e250)
CORRUPT(c_big_m4, *last_plane(t, 0, MCS_STAT_M4, 1) = 2.1 * last_n(t) * 1e240)
CORRUPT(c_big_cx, *last_plane(t, 0, MCS_STAT_CX, 0) = 1.1 * last_n(t) * MCS_STATS_VALUE_MAX)
CORRUPT(c_big_m1, *last_plane(t, 1, MCS_STAT_M1, 2) = 2.1 * last_n(t) * MCS_STATS_VALUE_MAX)
CORRUPT(c_pos_sum,
        mcs_stats_record(t, LAST_X, LAST_Y)[t->layout.plane_sv] = -0.5 * last_n(t) - 0.25)
CORRUPT(c_big_albedo, mcs_stats_record(t, LAST_X, LAST_Y)[t->layout.plane_albedo] = 1e39)
CORRUPT(c_inf_normal, mcs_stats_record(t, LAST_X, LAST_Y)[t->layout.plane_normal + 1] = -HUGE_VAL)
CORRUPT(c_empty_nonzero, t->count[LAST_PX] = 0; expected[LAST_PX] = 0)
CORRUPT(c_expected, expected[LAST_PX] += 1)
CORRUPT(c_count_max, t->count[LAST_PX] = MCS_STATS_COUNT_MAX + 1;
        expected[LAST_PX] = (uint32_t)t->count[LAST_PX])
CORRUPT(c_count_sum, dst->count[(CK_Y0 + LAST_Y) * CK_W + CK_X0 + LAST_X] = MCS_STATS_COUNT_MAX -
                                                                            t->count[LAST_PX] + 1)
CORRUPT(c_rejected_wrap, dst->rejected[MCS_REJECT_NEGATIVE] = UINT64_MAX)
CORRUPT(c_rejected_many, t->rejected[MCS_REJECT_NONFINITE] = UINT64_MAX)
static uint64_t tile_samples(const struct mcs_stats *t)
{
    uint64_t n = 0;
    for (size_t i = 0; i < (size_t)t->width * t->height; i++)
        n += t->count[i];
    return n;
}
/* each counter alone fits, their sum is one sample too many */
CORRUPT(c_rejected_sum,
        t->rejected[MCS_REJECT_NONFINITE] = tile_samples(t) - t->rejected[MCS_REJECT_NEGATIVE] + 1)
CORRUPT(c_planes, t->layout.plane_albedo = 0)
CORRUPT(c_no_counts, free(t->count); t->count = NULL)
CORRUPT(c_layout, t->layout.stats[1] &= ~MCS_STAT_BIT(MCS_STAT_M1);
        assert_int_equal(mcs_layout_finish(&t->layout, NULL), MCS_OK))

static const struct bad_case bad_cases[] = {
    {"NaN mean", MCS_ERR_NONFINITE, "t0.mean.R", c_nan_mean},
    {"Inf M4", MCS_ERR_NONFINITE, "t1.M4.B", c_inf_m4},
    {"negative M2", MCS_ERR_INVALID_ARGUMENT, "t0.M2.G", c_neg_m2},
    {"negative M4", MCS_ERR_INVALID_ARGUMENT, "t1.M4.R", c_neg_m4},
    {"negative M1", MCS_ERR_INVALID_ARGUMENT, "t0.M1.R", c_neg_m1},
    {"mean beyond the clamp", MCS_ERR_TOO_BIG, "t0.mean.B", c_big_mean},
    {"M2 beyond 2nV^2", MCS_ERR_TOO_BIG, "t0.M2.R", c_big_m2},
    {"M3 beyond 2nV^3", MCS_ERR_TOO_BIG, "t1.M3.G", c_big_m3},
    {"M4 beyond 2nV^4", MCS_ERR_TOO_BIG, "t0.M4.G", c_big_m4},
    {"Cx beyond nV", MCS_ERR_TOO_BIG, "t0.Cx.R", c_big_cx},
    {"M1 beyond 2nV", MCS_ERR_TOO_BIG, "t1.M1.B", c_big_m1},
    {"position sum beyond n/2", MCS_ERR_INVALID_ARGUMENT, "S_v", c_pos_sum},
    {"albedo beyond FLT_MAX", MCS_ERR_TOO_BIG, "albedo.R", c_big_albedo},
    {"Inf normal", MCS_ERR_NONFINITE, "normal.Y", c_inf_normal},
    {"record of an empty pixel", MCS_ERR_INVALID_ARGUMENT, "no samples", c_empty_nonzero},
    {"count not the lease's", MCS_ERR_MISMATCH, "lease", c_expected},
    {"count beyond 2^53", MCS_ERR_TOO_BIG, "MCS_STATS_COUNT_MAX", c_count_max},
    {"dst + src count beyond 2^53", MCS_ERR_TOO_BIG, "pixel (6, 4)", c_count_sum},
    {"rejected counter wraps", MCS_ERR_TOO_BIG, "wrap", c_rejected_wrap},
    {"more rejected than samples", MCS_ERR_MISMATCH, "rejected", c_rejected_many},
    {"rejected sum beyond the samples", MCS_ERR_MISMATCH, "rejected", c_rejected_sum},
    {"plane table not finish()'s", MCS_ERR_INVALID_ARGUMENT, "mcs_stats_init", c_planes},
    {"no count array", MCS_ERR_INVALID_ARGUMENT, "mcs_stats_init", c_no_counts},
    {"other layout", MCS_ERR_MISMATCH, "layout", c_layout},
};

static void run_bad_case(const struct bad_case *bc, const struct mcs_stats *frame,
                         const struct mcs_stats *tile, const uint32_t *counts)
{
    struct mcs_stats dst, t, before;
    uint32_t expected[CK_TW * CK_TH];
    char err[MCS_ERR_LEN] = "";
    stats_copy(&dst, frame);
    stats_copy(&t, tile);
    memcpy(expected, counts, sizeof expected);
    bc->corrupt(&dst, &t, expected);
    stats_copy(&before, &dst);
    const mcs_result r = mcs_stats_merge_checked(&dst, CK_X0, CK_Y0, &t, expected, err);
    if (r != bc->code || !strstr(err, bc->says))
        print_error("%s: got %s \"%s\", want %s naming \"%s\"\n", bc->why, mcs_errname(r), err,
                    mcs_errname(bc->code), bc->says);
    assert_int_equal(r, bc->code);
    assert_non_null(strstr(err, bc->says));
    assert_stats_equal(&dst, &before); /* all or nothing */
    mcs_stats_fini(&dst);
    mcs_stats_fini(&t);
    mcs_stats_fini(&before);
}

static void test_merge_checked_refuses(void **state)
{
    (void)state;
    unsigned short seed[3] = {7, 1, 3};
    const struct mcs_layout l = layout_named("mt3"); /* λ = 1, 0.25, full sets, G-buffer */
    struct mcs_stats frame, tile, t;
    uint32_t counts[CK_TW * CK_TH];
    char err[MCS_ERR_LEN] = "";
    stats_init(&frame, &l, CK_W, CK_H);
    stats_init(&tile, &l, CK_TW, CK_TH);
    fill_random(&frame, seed, NULL);
    fill_random(&tile, seed, counts);
    assert_true(tile.count[LAST_PX] > 0);
    for (size_t i = 0; i < sizeof bad_cases / sizeof bad_cases[0]; i++)
        run_bad_case(&bad_cases[i], &frame, &tile, counts);

    /* the arguments themselves, dst unchanged */
    struct mcs_stats before;
    stats_copy(&before, &frame);
    assert_int_equal(mcs_stats_merge_checked(&frame, CK_W - 2, 0, &tile, NULL, err),
                     MCS_ERR_MISMATCH);
    assert_int_equal(mcs_stats_merge_checked(&frame, 0, UINT32_MAX, &tile, NULL, err),
                     MCS_ERR_MISMATCH);
    assert_int_equal(mcs_stats_merge_checked(&frame, 0, 0, &frame, NULL, err),
                     MCS_ERR_INVALID_ARGUMENT);
    assert_int_equal(mcs_stats_merge_checked(NULL, 0, 0, &tile, NULL, err),
                     MCS_ERR_MISSING_CONTEXT);
    assert_int_equal(mcs_stats_merge_checked(&frame, 0, 0, NULL, NULL, NULL),
                     MCS_ERR_MISSING_CONTEXT);
    assert_int_equal(mcs_stats_validate(NULL, NULL, NULL), MCS_ERR_MISSING_CONTEXT);
    /* the validated half still refuses what depends on the frame */
    assert_int_equal(mcs_stats_merge_validated(&frame, CK_W - 2, 0, &tile, err), MCS_ERR_MISMATCH);
    assert_int_equal(mcs_stats_merge_validated(&frame, 0, 0, &frame, err),
                     MCS_ERR_INVALID_ARGUMENT);
    assert_int_equal(mcs_stats_merge_validated(&frame, 0, 0, NULL, err), MCS_ERR_MISSING_CONTEXT);
    assert_stats_equal(&frame, &before);
    frame.count[0] = MCS_STATS_COUNT_MAX; /* one more sample at (0, 0) would pass 2^53 */
    mcs_stats_fini(&before);
    stats_copy(&before, &frame);
    assert_int_equal(mcs_stats_merge_validated(&frame, 0, 0, &tile, err), MCS_ERR_TOO_BIG);
    assert_stats_equal(&frame, &before);
    /* the empty tile pixel (0, 1) must stay all zero: a stray value there is refused too */
    stats_copy(&t, &tile);
    mcs_stats_record(&t, 0, 1)[l.plane[1][MCS_STAT_MEAN]] = 1.0; /* a mean fine for n > 0 */
    assert_int_equal(mcs_stats_merge_checked(&frame, 0, 0, &t, NULL, err),
                     MCS_ERR_INVALID_ARGUMENT);
    assert_non_null(strstr(err, "(0, 1)"));
    assert_stats_equal(&frame, &before);
    mcs_stats_fini(&t);
    mcs_stats_fini(&before);
    mcs_stats_fini(&frame);
    mcs_stats_fini(&tile);
}

/* ------------------------------------------------------------------ the ingest's fast paths
 *
 * On tiles of the daemon's size (64×64, mcl: 50 planes, counts that vary from pixel to pixel):
 * the screen (mcs_stats_validate, mcs_stats_merge_checked) refuses a NaN, an Inf, a value
 * past its bound in every plane of a mid-tile record and leaves dst untouched, never reuses
 * the bounds of another count, refuses a count not the lease's or overflowing with dst's; the
 * merge (channels as vector lanes, weights formed ahead) gives the bits of the scalar formulas
 * documented at block_merge, written out below in scalar double in the same operation order.
 */
enum { FU_W = 80, FU_H = 76, FU_TW = 64, FU_TH = 64, FU_X0 = 16, FU_Y0 = 12, FU_SPP_MAX = 9 };
#define FU_FIREFLY 1e4 /* a rare bright sample of the random tiles */
#define FU_BAD_X   37  /* the corrupted pixel: mid-tile, mid-run */
#define FU_BAD_Y   21
#define FU_BAD_PX  (FU_BAD_Y * FU_TW + FU_BAD_X)
#define FU_BAD_N   5 /* its samples */

/* n samples into pixel (x, y): radiance with zeros and a rare firefly, positions, features. */
static void add_random(struct mcs_stats *st, uint32_t x, uint32_t y, uint32_t n,
                       unsigned short seed[3])
{
    for (uint32_t i = 0; i < n; i++) {
        const double scale = uniform(seed) < HEAVY_FRACTION ? FU_FIREFLY : 1.0;
        const double g = uniform(seed) < ZERO_FRACTION ? 0.0 : uniform(seed);
        struct mcs_sample s = {.rgb = {uniform(seed) * scale, g, 2.0 * uniform(seed)},
                               .u = uniform(seed),
                               .v = uniform(seed),
                               .albedo = {(float)uniform(seed), 0.5f, (float)uniform(seed)},
                               .normal = {0.0f, (float)uniform(seed), 1.0f},
                               .depth = (float)uniform(seed)};
        mcs_stats_add(st, x, y, &s);
    }
}

/* Random counts in 0..FU_SPP_MAX (some pixels empty) into st; the counts go to counts[]. */
static void fill_varied(struct mcs_stats *st, unsigned short seed[3], uint32_t *counts)
{
    for (uint32_t y = 0; y < st->height; y++)
        for (uint32_t x = 0; x < st->width; x++) {
            const uint32_t n = (uint32_t)(uniform(seed) * (FU_SPP_MAX + 1));
            add_random(st, x, y, n, seed);
            if (counts)
                counts[y * st->width + x] = n;
        }
}

struct fixture {
    struct mcs_layout layout;
    struct mcs_stats frame, tile;
    struct mcs_stats pristine; /* the frame before any refused merge */
    uint32_t counts[FU_TW * FU_TH];
};

static void fixture_init(struct fixture *f, unsigned short seed[3])
{
    assert_int_equal(mcs_layout_from_name("mcl", &f->layout), MCS_OK);
    assert_int_equal(mcs_stats_init(&f->frame, &f->layout, FU_W, FU_H), MCS_OK);
    assert_int_equal(mcs_stats_init(&f->tile, &f->layout, FU_TW, FU_TH), MCS_OK);
    fill_varied(&f->frame, seed, NULL);
    fill_varied(&f->tile, seed, f->counts);
    f->tile.count[FU_BAD_PX] = 0; /* the corrupted pixel has samples: 5, drawn again */
    memset(mcs_stats_record(&f->tile, FU_BAD_X, FU_BAD_Y), 0, f->layout.nplanes * sizeof(double));
    add_random(&f->tile, FU_BAD_X, FU_BAD_Y, FU_BAD_N, seed);
    f->counts[FU_BAD_PX] = FU_BAD_N;
    stats_copy(&f->pristine, &f->frame);
}

static void fixture_fini(struct fixture *f)
{
    mcs_stats_fini(&f->frame);
    mcs_stats_fini(&f->tile);
    mcs_stats_fini(&f->pristine);
}

/* merge_checked of t (expected counts want) into f's frame must fail with code, name the bad
 * pixel and leave the frame as it was; mcs_stats_validate must say the same. */
static void expect_refused(struct fixture *f, const struct mcs_stats *t, const uint32_t *want,
                           mcs_result code, const char *what)
{
    char err[MCS_ERR_LEN] = "", verr[MCS_ERR_LEN] = "";
    const mcs_result r = mcs_stats_merge_checked(&f->frame, FU_X0, FU_Y0, t, want, err);
    if (r != code || !strstr(err, "(37, 21)"))
        print_error("%s: got %s \"%s\", want %s at (37, 21)\n", what, mcs_errname(r), err,
                    mcs_errname(code));
    assert_int_equal(r, code);
    assert_non_null(strstr(err, "(37, 21)"));
    assert_stats_equal(&f->frame, &f->pristine);
    assert_int_equal(mcs_stats_validate(t, want, verr), code);
    assert_string_equal(verr, err);
}

/* Every plane of a mid-tile record, four ways bad: each refused, the frame untouched. */
static void test_screen_every_plane(void **state)
{
    (void)state;
    unsigned short seed[3] = {11, 2, 2026};
    struct fixture f;
    fixture_init(&f, seed);
    const double bad[] = {NAN, HUGE_VAL, -HUGE_VAL, 1e300};
    const mcs_result code[] = {MCS_ERR_NONFINITE, MCS_ERR_NONFINITE, MCS_ERR_NONFINITE, 0};
    for (uint32_t p = 0; p < f.layout.nplanes; p++)
        for (size_t k = 0; k < sizeof bad / sizeof bad[0]; k++) {
            double *v = mcs_stats_record(&f.tile, FU_BAD_X, FU_BAD_Y) + p;
            const double good = *v;
            *v = bad[k];
            const int position = p == f.layout.plane_su || p == f.layout.plane_sv;
            /* 1e300 is beyond every bound of a 5-sample pixel; a position sum says so itself */
            const mcs_result want = code[k]    ? code[k]
                                    : position ? MCS_ERR_INVALID_ARGUMENT
                                               : MCS_ERR_TOO_BIG;
            char what[64];
            snprintf(what, sizeof what, "plane %u, value %g", p, bad[k]);
            expect_refused(&f, &f.tile, f.counts, want, what);
            *v = good;
        }
    fixture_fini(&f);
}

/* A negative M2; a count not the lease's; a count sum beyond 2^53; an M2 that fits the
 * bound of its left neighbour's count but not its own (no bounds of another count reused). */
static void test_screen_counts_and_bounds(void **state)
{
    (void)state;
    unsigned short seed[3] = {12, 3, 2026};
    struct fixture f;
    fixture_init(&f, seed);
    const uint32_t m2 = f.layout.plane[0][MCS_STAT_M2];
    struct mcs_stats t;
    uint32_t want[FU_TW * FU_TH];

    stats_copy(&t, &f.tile);
    mcs_stats_record(&t, FU_BAD_X, FU_BAD_Y)[m2 + 1] = -1e-9;
    expect_refused(&f, &t, f.counts, MCS_ERR_INVALID_ARGUMENT, "negative M2");
    mcs_stats_fini(&t);

    memcpy(want, f.counts, sizeof want);
    want[FU_BAD_PX] += 1;
    expect_refused(&f, &f.tile, want, MCS_ERR_MISMATCH, "count not the lease's");

    /* the frame's pixel under (37, 21) FU_BAD_N − 1 samples short of 2^53: the sum is refused,
     * named in frame coordinates; the tile alone is valid */
    struct mcs_stats dst, before;
    char err[MCS_ERR_LEN] = "";
    stats_copy(&dst, &f.frame);
    const size_t under = (size_t)(FU_Y0 + FU_BAD_Y) * FU_W + FU_X0 + FU_BAD_X;
    dst.count[under] = MCS_STATS_COUNT_MAX - (FU_BAD_N - 1);
    stats_copy(&before, &dst);
    assert_int_equal(mcs_stats_merge_checked(&dst, FU_X0, FU_Y0, &f.tile, f.counts, err),
                     MCS_ERR_TOO_BIG);
    assert_non_null(strstr(err, "(53, 33)"));
    assert_stats_equal(&dst, &before);
    assert_int_equal(mcs_stats_validate(&f.tile, f.counts, err), MCS_OK);
    mcs_stats_fini(&dst);
    mcs_stats_fini(&before);

    /* left neighbour 9 samples, the bad pixel 1: 3·V² fits 2·9·V², not 2·1·V² */
    stats_copy(&t, &f.tile);
    memset(mcs_stats_record(&t, FU_BAD_X - 1, FU_BAD_Y), 0, f.layout.nplanes * sizeof(double));
    memset(mcs_stats_record(&t, FU_BAD_X, FU_BAD_Y), 0, f.layout.nplanes * sizeof(double));
    t.count[FU_BAD_PX - 1] = t.count[FU_BAD_PX] = 0;
    add_random(&t, FU_BAD_X - 1, FU_BAD_Y, FU_SPP_MAX, seed);
    add_random(&t, FU_BAD_X, FU_BAD_Y, 1, seed);
    memcpy(want, f.counts, sizeof want);
    want[FU_BAD_PX - 1] = FU_SPP_MAX;
    want[FU_BAD_PX] = 1;
    mcs_stats_record(&t, FU_BAD_X, FU_BAD_Y)[m2] = 3.0 * MCS_STATS_VALUE_MAX * MCS_STATS_VALUE_MAX;
    expect_refused(&f, &t, want, MCS_ERR_TOO_BIG, "bounds of the neighbour's count");
    mcs_stats_fini(&t);
    fixture_fini(&f);
}

/* ---- the scalar formulas of block_merge, for any statistics set ------------------------- */

struct weights {
    double fa, fb, nab, sqrt_nab, su_a, sv_a, su_b, sv_b;
    int b_heavier;
};

static double ref_mean(double mu_a, double mu_b, double delta, const struct weights *m)
{
    return m->b_heavier ? mu_b - delta * m->fa : mu_a + delta * m->fb;
}

/* Transform k's block of a ⊕ b: the statistics its mask carries (M3 needs M2, M4 needs M3). */
static void ref_block(const struct mcs_layout *l, uint32_t k, double *a, const double *b,
                      const struct weights *m)
{
    const uint32_t *pl = l->plane[k];
    const uint32_t none = MCS_LAYOUT_NO_PLANE;
    const double fa2 = m->fa * m->fa, fb2 = m->fb * m->fb;
    for (uint32_t c = 0; c < MCS_CHANNELS; c++) {
        const uint32_t mu = pl[MCS_STAT_MEAN] + c;
        const double mu_a = a[mu], mu_b = b[mu], delta = mu_b - mu_a, d2 = delta * delta;
        a[mu] = ref_mean(mu_a, mu_b, delta, m);
        if (pl[MCS_STAT_M2] != none) {
            const uint32_t i2 = pl[MCS_STAT_M2] + c;
            const double m2a = a[i2], m2b = b[i2];
            a[i2] = m2a + m2b + d2 * m->nab;
            if (pl[MCS_STAT_M3] != none) {
                const uint32_t i3 = pl[MCS_STAT_M3] + c;
                const double m3a = a[i3], m3b = b[i3];
                a[i3] = m3a + m3b + d2 * delta * m->nab * (m->fa - m->fb) +
                        3.0 * delta * (m->fa * m2b - m->fb * m2a);
                if (pl[MCS_STAT_M4] != none) {
                    const uint32_t i4 = pl[MCS_STAT_M4] + c;
                    a[i4] = a[i4] + b[i4] + d2 * d2 * m->nab * (fa2 - m->fa * m->fb + fb2) +
                            6.0 * d2 * (fa2 * m2b + fb2 * m2a) +
                            4.0 * delta * (m->fa * m3b - m->fb * m3a);
                }
            }
        }
        if (pl[MCS_STAT_CX] != none)
            a[pl[MCS_STAT_CX] + c] +=
                b[pl[MCS_STAT_CX] + c] + delta * (m->fa * m->su_b - m->fb * m->su_a);
        if (pl[MCS_STAT_CY] != none)
            a[pl[MCS_STAT_CY] + c] +=
                b[pl[MCS_STAT_CY] + c] + delta * (m->fa * m->sv_b - m->fb * m->sv_a);
        if (pl[MCS_STAT_M1] != none)
            a[pl[MCS_STAT_M1] + c] += b[pl[MCS_STAT_M1] + c] + fabs(delta) * m->sqrt_nab;
    }
}

/* count features from plane `first` (NO_PLANE: none) merged as running means. */
static void ref_features(double *a, const double *b, uint32_t first, uint32_t count,
                         const struct weights *m)
{
    for (uint32_t i = 0; first != MCS_LAYOUT_NO_PLANE && i < count; i++)
        a[first + i] = ref_mean(a[first + i], b[first + i], b[first + i] - a[first + i], m);
}

/* Pixel a (count na) ⊕ b (count nb > 0) of layout l: S_u, S_v, every block, the features. */
static void ref_pixel(const struct mcs_layout *l, double *a, uint64_t na, const double *b,
                      uint64_t nb)
{
    if (na == 0) {
        memcpy(a, b, l->nplanes * sizeof *a);
        return;
    }
    const double n = (double)(na + nb);
    struct weights m = {.fa = (double)na / n, .fb = (double)nb / n, .b_heavier = nb > na};
    m.nab = (double)na * m.fb;
    m.sqrt_nab = sqrt(m.nab);
    const int cov = l->plane_su != MCS_LAYOUT_NO_PLANE;
    if (cov) {
        m.su_a = a[l->plane_su];
        m.sv_a = a[l->plane_sv];
        m.su_b = b[l->plane_su];
        m.sv_b = b[l->plane_sv];
    }
    for (uint32_t k = 0; k < l->ntransforms; k++)
        if (l->stats[k])
            ref_block(l, k, a, b, &m);
    if (cov) {
        a[l->plane_su] = m.su_a + m.su_b;
        a[l->plane_sv] = m.sv_a + m.sv_b;
    }
    ref_features(a, b, l->plane_albedo, 3, &m);
    ref_features(a, b, l->plane_normal, 3, &m);
    ref_features(a, b, l->plane_depth, 1, &m);
}

/* Tile t merged into ref at (x0, y0) by the formulas above. */
static void ref_merge(struct mcs_stats *ref, uint32_t x0, uint32_t y0, const struct mcs_stats *t)
{
    const struct mcs_layout *l = &ref->layout;
    for (uint32_t y = 0; y < t->height; y++)
        for (uint32_t x = 0; x < t->width; x++) {
            const size_t px = (size_t)(y0 + y) * ref->width + x0 + x;
            const uint64_t nb = t->count[(size_t)y * t->width + x];
            if (nb == 0)
                continue;
            ref_pixel(l, ref->acc + px * l->nplanes, ref->count[px],
                      t->acc + ((size_t)y * t->width + x) * l->nplanes, nb);
            ref->count[px] += nb;
        }
    for (int k = 0; k < MCS_REJECT_COUNT; k++)
        ref->rejected[k] += t->rejected[k];
}

/* Three rounds of tiles into a frame (the second round heavier than the first, so both sides
 * of b_heavier merge): the library's bits are the formulas' bits. */
static void test_merge_bits(void **state)
{
    (void)state;
    unsigned short seed[3] = {13, 4, 2026};
    struct fixture f;
    fixture_init(&f, seed);
    const struct mcs_layout *l = &f.layout;
    assert_int_equal(l->ntransforms, 2);
    assert_int_equal(l->stats[0] & l->stats[1], MCS_STATS_FULL);
    struct mcs_stats ref, checked;
    stats_copy(&ref, &f.frame);
    stats_copy(&checked, &f.frame);
    char err[MCS_ERR_LEN] = "";
    for (int round = 0; round < 3; round++) {
        struct mcs_stats t;
        uint32_t want[FU_TW * FU_TH];
        assert_int_equal(mcs_stats_init(&t, l, FU_TW, FU_TH), MCS_OK);
        for (uint32_t i = 0; i < FU_TW * FU_TH; i++) {
            want[i] = (uint32_t)(uniform(seed) * (FU_SPP_MAX + 1)) * (round == 1 ? 4 : 1);
            add_random(&t, i % FU_TW, i / FU_TW, want[i], seed);
        }
        const uint32_t x0 = FU_X0 - 7 * (uint32_t)round, y0 = FU_Y0 - 5 * (uint32_t)round;
        assert_int_equal(mcs_stats_merge(&f.frame, x0, y0, &t), MCS_OK);
        const mcs_result r = mcs_stats_merge_checked(&checked, x0, y0, &t, want, err);
        if (r != MCS_OK)
            print_error("round %d: %s\n", round, err);
        assert_int_equal(r, MCS_OK);
        ref_merge(&ref, x0, y0, &t);
        mcs_stats_fini(&t);
    }
    assert_stats_equal(&f.frame, &ref);
    assert_stats_equal(&checked, &ref);
    mcs_stats_fini(&ref);
    mcs_stats_fini(&checked);
    fixture_fini(&f);
}

/* Every shipped statistics set and a hand-made one (M1 without M3, a second transform with
 * fewer statistics, depth: the non-prefix path and the scalar feature merge) merge to the
 * formulas' bits, through mcs_stats_merge and mcs_stats_merge_checked; two rounds, the second
 * heavier, so both sides of b_heavier run. */
static void test_merge_bits_layouts(void **state)
{
    (void)state;
    const char *const names[] = {"noisy", "moon", "statmc", "m", "mc", "mcl", "mt5", NULL};
    unsigned short seed[3] = {14, 5, 2026};
    for (size_t i = 0; i <= sizeof names / sizeof names[0] - 1; i++) {
        struct mcs_layout l = {0};
        if (names[i]) {
            assert_int_equal(mcs_layout_from_name(names[i], &l), MCS_OK);
        } else {
            l.ntransforms = 2;
            l.lambda[0] = 1.0;
            l.lambda[1] = 0.5;
            l.stats[0] =
                MCS_STAT_BIT(MCS_STAT_MEAN) | MCS_STAT_BIT(MCS_STAT_M2) | MCS_STAT_BIT(MCS_STAT_M1);
            l.stats[1] = MCS_STAT_BIT(MCS_STAT_MEAN) | MCS_STAT_BIT(MCS_STAT_M2);
            l.features = MCS_FEATURE_ALBEDO | MCS_FEATURE_DEPTH;
            assert_int_equal(mcs_layout_finish(&l, NULL), MCS_OK);
        }
        struct mcs_stats frame, ref, checked;
        assert_int_equal(mcs_stats_init(&frame, &l, FU_W, FU_H), MCS_OK);
        fill_varied(&frame, seed, NULL);
        stats_copy(&ref, &frame);
        stats_copy(&checked, &frame);
        for (uint32_t round = 0; round < 2; round++) {
            struct mcs_stats t;
            uint32_t want[FU_TW * FU_TH];
            assert_int_equal(mcs_stats_init(&t, &l, FU_TW, FU_TH), MCS_OK);
            for (uint32_t p = 0; p < FU_TW * FU_TH; p++) {
                want[p] = (uint32_t)(uniform(seed) * (FU_SPP_MAX + 1)) * (round ? 4 : 1);
                add_random(&t, p % FU_TW, p / FU_TW, want[p], seed);
            }
            const uint32_t x0 = FU_X0 - 9 * round, y0 = FU_Y0 - 3 * round;
            char err[MCS_ERR_LEN] = "";
            assert_int_equal(mcs_stats_merge(&frame, x0, y0, &t), MCS_OK);
            if (mcs_stats_merge_checked(&checked, x0, y0, &t, want, err) != MCS_OK)
                fail_msg("%s: %s", names[i] ? names[i] : "custom", err);
            ref_merge(&ref, x0, y0, &t);
            mcs_stats_fini(&t);
        }
        assert_stats_equal(&frame, &ref);
        assert_stats_equal(&checked, &ref);
        mcs_stats_fini(&frame);
        mcs_stats_fini(&ref);
        mcs_stats_fini(&checked);
    }
}

/* ---- the baseline loops: the AVX2 ones run above where the CPU has AVX2 -------------------- */

/* The switch: the CPU's answer by default, the baseline when forced or when $MCSTAT_NO_AVX2 is
 * set (not "0") at the first call after a reset, the CPU's answer again after the reset. */
static void test_cpu_switch(void **state)
{
    (void)state;
    const bool cpu = __builtin_cpu_supports("avx2") != 0;
    assert_int_equal(unsetenv(MCS_CPU_NO_AVX2_ENV), 0);
    mcs_cpu_force_baseline(false);
    assert_int_equal(mcs_cpu_avx2(), cpu);
    mcs_cpu_force_baseline(true);
    assert_false(mcs_cpu_avx2());
    assert_int_equal(setenv(MCS_CPU_NO_AVX2_ENV, "1", 1), 0);
    mcs_cpu_force_baseline(false);
    assert_false(mcs_cpu_avx2());
    assert_int_equal(setenv(MCS_CPU_NO_AVX2_ENV, "0", 1), 0);
    mcs_cpu_force_baseline(false);
    assert_int_equal(mcs_cpu_avx2(), cpu);
    assert_int_equal(unsetenv(MCS_CPU_NO_AVX2_ENV), 0);
    mcs_cpu_force_baseline(false);
    assert_int_equal(mcs_cpu_avx2(), cpu);
}

static int baseline_on(void **state)
{
    (void)state;
    mcs_cpu_force_baseline(true);
    return mcs_cpu_avx2() ? -1 : 0;
}

static int baseline_off(void **state)
{
    (void)state;
    mcs_cpu_force_baseline(false);
    return 0;
}

#define BASELINE(test)                                                                             \
    {                                                                                              \
        "baseline " #test, test, baseline_on, baseline_off, NULL                                   \
    }

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_unit_vector),
        cmocka_unit_test(test_add_vs_two_pass),
        cmocka_unit_test(test_extreme_magnitudes),
        cmocka_unit_test(test_merge_partitions),
        cmocka_unit_test(test_merge_single_samples_is_stream),
        cmocka_unit_test(test_merge_offset_and_determinism),
        cmocka_unit_test(test_merge_mismatch),
        cmocka_unit_test(test_firefly),
        cmocka_unit_test(test_constant_pixels),
        cmocka_unit_test(test_small_n),
        cmocka_unit_test(test_ten_million),
        cmocka_unit_test(test_sanitisation),
        cmocka_unit_test(test_derive_guards),
        cmocka_unit_test(test_init_errors),
        cmocka_unit_test(test_merge_checked_identical_bits),
        cmocka_unit_test(test_validate_accepts_extremes),
        cmocka_unit_test(test_merge_checked_refuses),
        cmocka_unit_test(test_screen_every_plane),
        cmocka_unit_test(test_screen_counts_and_bounds),
        cmocka_unit_test(test_merge_bits),
        cmocka_unit_test(test_merge_bits_layouts),
        cmocka_unit_test(test_cpu_switch),
        BASELINE(test_screen_every_plane),
        BASELINE(test_screen_counts_and_bounds),
        BASELINE(test_merge_bits),
        BASELINE(test_merge_bits_layouts),
        BASELINE(test_merge_checked_identical_bits),
        BASELINE(test_merge_checked_refuses),
        BASELINE(test_merge_partitions),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
