/*
 * chi2: Pearson chi-square goodness-of-fit harness for the worker's sampling tests
 * (test_bsdf.c, test_sampling.c, test_microfacet.c).
 *
 * Method (after Mitsuba's ChiSquareTest, Jakob 2010): draw N samples, histogram them, integrate
 * the claimed pdf over every bin by Gauss-Legendre quadrature on a grid of sub-cells to get the
 * expected counts, pool bins whose expectation is below CHI2_MIN_EXPECTED (Pearson's statistic
 * needs ~5 per bin to be chi-square distributed), and compare the statistic with the chi-square
 * law of (bins - 1) degrees of freedom via the regularised incomplete gamma function. Samples
 * the sampler refuses form their own bin, expected N (1 - ∫pdf), so a lossy sampler (a
 * microfacet reflection below the horizon) is tested exactly like a lossless one.
 *
 * Stability: every test uses a fixed seed, so a run is deterministic; the significance is chosen
 * as CHI2_ALPHA = 1 % for the whole file, Šidák-corrected per test (1 - (1 - alpha)^(1/m) for m
 * tests), so a correct sampler fails with probability 1 % per file and seed, never flakily.
 * Spherical bins are over (cos theta, phi), cos theta in [-1, 1] (both hemispheres).
 */
#ifndef MCS_TEST_CHI2_H
#define MCS_TEST_CHI2_H

#include <math.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

#include "vecmath.h"

#define CHI2_MIN_EXPECTED 5.0    /* pooling threshold (Cochran's rule) */
#define CHI2_ALPHA        0.01   /* family-wise significance of one test file */
#define CHI2_GAMMA_ITER   1000   /* incomplete-gamma series / fraction iterations */
#define CHI2_GAMMA_EPS    1e-14  /* their relative convergence threshold */
#define CHI2_GAMMA_TINY   1e-300 /* Lentz's guard against zero denominators */
#define CHI2_SUBCELLS     6      /* quadrature sub-cells per bin and dimension */
#define CHI2_GL_ORDER     4      /* Gauss-Legendre points per sub-cell and dimension */
#define CHI2_RNG_GOLDEN   0x9E3779B97F4A7C15ull /* splitmix64 (Steele et al. 2014) constants */
#define CHI2_RNG_MUL1     0xBF58476D1CE4E5B9ull
#define CHI2_RNG_MUL2     0x94D049BB133111EBull
#define CHI2_FLOAT_SCALE  0x1p-24f /* 24 random bits -> [0, 1) */

/* --- random numbers ----------------------------------------------------------------------- */

struct chi2_rng {
    uint64_t state;
};

static inline uint64_t chi2_rng_next(struct chi2_rng *r)
{
    uint64_t z = (r->state += CHI2_RNG_GOLDEN);
    z = (z ^ (z >> 30)) * CHI2_RNG_MUL1;
    z = (z ^ (z >> 27)) * CHI2_RNG_MUL2;
    return z ^ (z >> 31);
}

static inline float chi2_rng_float(struct chi2_rng *r)
{
    return (float)(chi2_rng_next(r) >> 40) * CHI2_FLOAT_SCALE;
}

/* --- statistics --------------------------------------------------------------------------- */

/* Upper regularised incomplete gamma Q(a, x): series below a + 1, continued fraction above. */
static inline double chi2_gamma_q(double a, double x)
{
    if (!(x > 0.0))
        return 1.0;
    double front = exp(-x + a * log(x) - lgamma(a));
    if (x < a + 1.0) {
        double ap = a, term = 1.0 / a, sum = term;
        for (int n = 0; n < CHI2_GAMMA_ITER && fabs(term) > fabs(sum) * CHI2_GAMMA_EPS; n++) {
            ap += 1.0;
            term *= x / ap;
            sum += term;
        }
        return fmax(0.0, 1.0 - sum * front);
    }
    double b = x + 1.0 - a, c = 1.0 / CHI2_GAMMA_TINY, d = 1.0 / b, h = d;
    for (int i = 1; i < CHI2_GAMMA_ITER; i++) {
        double an = -i * (i - a);
        b += 2.0;
        d = an * d + b;
        d = fabs(d) < CHI2_GAMMA_TINY ? CHI2_GAMMA_TINY : d;
        c = b + an / c;
        c = fabs(c) < CHI2_GAMMA_TINY ? CHI2_GAMMA_TINY : c;
        d = 1.0 / d;
        h *= d * c;
        if (fabs(d * c - 1.0) < CHI2_GAMMA_EPS)
            break;
    }
    return front * h;
}

/** Per-test significance for m tests sharing the file's CHI2_ALPHA (Šidák). */
static inline double chi2_significance(int m)
{
    return 1.0 - pow(1.0 - CHI2_ALPHA, 1.0 / m);
}

struct chi2_result {
    double stat;     /* Pearson's statistic after pooling */
    int dof;         /* degrees of freedom (bins after pooling - 1) */
    double p;        /* P(chi2_dof >= stat) */
    double pdf_mass; /* ∫ pdf over the domain (quadrature), <= 1 */
    double accepted; /* fraction of draws the sampler accepted */
    bool impossible; /* a sample fell where the pdf integrates to 0 */
};

static inline int chi2_cmp_expected(const void *a, const void *b)
{
    const double *x = a, *y = b;
    return (x[1] > y[1]) - (x[1] < y[1]);
}

/*
 * Pearson test of obs[i] against exp[i], i < n (sum of exp = sum of obs). Bins with exp below
 * CHI2_MIN_EXPECTED are pooled into one; a pool still too small joins the smallest real bin.
 */
static inline void chi2_test_counts(const double *obs, const double *expc, int n,
                                    struct chi2_result *r)
{
    double *pair = malloc(2 * sizeof(double) * (size_t)n);
    if (!pair) {
        r->p = 0.0;
        return;
    }
    for (int i = 0; i < n; i++) {
        pair[2 * i] = obs[i];
        pair[2 * i + 1] = expc[i];
        if (expc[i] <= 0.0 && obs[i] > 0.0)
            r->impossible = true;
    }
    qsort(pair, (size_t)n, 2 * sizeof(double), chi2_cmp_expected);
    double po = 0.0, pe = 0.0, stat = 0.0;
    int i = 0, bins = 0;
    for (; i < n && pair[2 * i + 1] < CHI2_MIN_EXPECTED; i++) {
        po += pair[2 * i];
        pe += pair[2 * i + 1];
    }
    if (pe > 0.0 && pe < CHI2_MIN_EXPECTED && i < n) { /* merge the pool into the next bin */
        po += pair[2 * i];
        pe += pair[2 * i + 1];
        i++;
    }
    if (pe > 0.0) {
        stat += (po - pe) * (po - pe) / pe;
        bins++;
    }
    for (; i < n; i++) {
        double d = pair[2 * i] - pair[2 * i + 1];
        stat += d * d / pair[2 * i + 1];
        bins++;
    }
    free(pair);
    r->stat = stat;
    r->dof = bins > 1 ? bins - 1 : 1;
    r->p = r->impossible ? 0.0 : chi2_gamma_q(0.5 * r->dof, 0.5 * stat);
}

/* --- 2-D domains --------------------------------------------------------------------------- */

/* Gauss-Legendre nodes and weights on [-1, 1] (order CHI2_GL_ORDER = 4). */
static const double chi2_gl_x[CHI2_GL_ORDER] = {-0.8611363115940526, -0.3399810435848563,
                                                0.3399810435848563, 0.8611363115940526};
static const double chi2_gl_w[CHI2_GL_ORDER] = {0.3478548451374538, 0.6521451548625461,
                                                0.6521451548625461, 0.3478548451374538};

/*
 * A sampler over a rectangle [x0, x1] × [y0, y1] binned nx × ny: draw() puts a point in *x, *y
 * (false: refused), pdf() is the density per unit area of that rectangle's coordinates.
 */
struct chi2_domain {
    double x0, x1, y0, y1;
    int nx, ny;
    bool (*draw)(void *ctx, struct chi2_rng *rng, double *x, double *y);
    double (*pdf)(void *ctx, double x, double y);
    void *ctx;
};

/* ∫ of d->pdf over [xa, xb] × [ya, yb]: sub × sub cells of CHI2_GL_ORDER^2 Gauss points. */
static inline double chi2_integrate_cell(const struct chi2_domain *d, double xa, double xb,
                                         double ya, double yb, int sub)
{
    double sum = 0.0, hx = (xb - xa) / sub, hy = (yb - ya) / sub;
    for (int sx = 0; sx < sub; sx++)
        for (int sy = 0; sy < sub; sy++) {
            double cx = xa + (sx + 0.5) * hx, cy = ya + (sy + 0.5) * hy;
            for (int i = 0; i < CHI2_GL_ORDER; i++)
                for (int j = 0; j < CHI2_GL_ORDER; j++)
                    sum +=
                        chi2_gl_w[i] * chi2_gl_w[j] *
                        d->pdf(d->ctx, cx + 0.5 * hx * chi2_gl_x[i], cy + 0.5 * hy * chi2_gl_x[j]);
        }
    return sum * 0.25 * hx * hy;
}

/** Run the test with `n` draws from `seed`; fills *r (see struct chi2_result). */
static inline void chi2_run(const struct chi2_domain *d, long n, uint64_t seed,
                            struct chi2_result *r)
{
    int cells = d->nx * d->ny;
    double *obs = calloc((size_t)cells + 1, sizeof(double));
    double *expc = calloc((size_t)cells + 1, sizeof(double));
    struct chi2_rng rng = {seed};
    *r = (struct chi2_result){0};
    if (!obs || !expc) {
        free(obs);
        free(expc);
        return;
    }
    long ok = 0;
    for (long s = 0; s < n; s++) {
        double x, y;
        if (!d->draw(d->ctx, &rng, &x, &y)) {
            obs[cells] += 1.0; /* the refusal bin */
            continue;
        }
        ok++;
        int ix = (int)floor((x - d->x0) / (d->x1 - d->x0) * d->nx);
        int iy = (int)floor((y - d->y0) / (d->y1 - d->y0) * d->ny);
        ix = ix < 0 ? 0 : (ix >= d->nx ? d->nx - 1 : ix);
        iy = iy < 0 ? 0 : (iy >= d->ny ? d->ny - 1 : iy);
        obs[iy * d->nx + ix] += 1.0;
    }
    double mass = 0.0, wx = (d->x1 - d->x0) / d->nx, wy = (d->y1 - d->y0) / d->ny;
    for (int iy = 0; iy < d->ny; iy++)
        for (int ix = 0; ix < d->nx; ix++) {
            double m = chi2_integrate_cell(d, d->x0 + ix * wx, d->x0 + (ix + 1) * wx,
                                           d->y0 + iy * wy, d->y0 + (iy + 1) * wy, CHI2_SUBCELLS);
            expc[iy * d->nx + ix] = m * (double)n;
            mass += m;
        }
    expc[cells] = fmax(0.0, 1.0 - mass) * (double)n;
    r->pdf_mass = mass;
    r->accepted = (double)ok / (double)n;
    chi2_test_counts(obs, expc, cells + 1, r);
    free(obs);
    free(expc);
}

/* --- directions ---------------------------------------------------------------------------- */

/* A direction sampler: draw() gives a unit vector (false: refused), pdf() per steradian. */
struct chi2_sphere {
    bool (*draw)(void *ctx, struct chi2_rng *rng, struct vec3 *w);
    double (*pdf)(void *ctx, struct vec3 w);
    void *ctx;
};

static inline struct vec3 chi2_dir(double cos_theta, double phi)
{
    double s = sqrt(fmax(0.0, 1.0 - cos_theta * cos_theta));
    return v3((float)(s * cos(phi)), (float)(s * sin(phi)), (float)cos_theta);
}

static inline bool chi2_sphere_draw(void *ctx, struct chi2_rng *rng, double *x, double *y)
{
    const struct chi2_sphere *s = ctx;
    struct vec3 w;
    if (!s->draw(s->ctx, rng, &w))
        return false;
    *x = fmin(1.0, fmax(-1.0, w.z));
    double phi = atan2(w.y, w.x);
    *y = phi < 0.0 ? phi + 2.0 * VM_PI : phi;
    return true;
}

static inline double chi2_sphere_pdf(void *ctx, double x, double y)
{
    const struct chi2_sphere *s = ctx;
    return s->pdf(s->ctx, chi2_dir(x, y));
}

/** Chi-square test of a direction sampler on (cos theta, phi) bins, dω = dcos(theta) dphi. */
static inline void chi2_run_sphere(const struct chi2_sphere *s, int ntheta, int nphi, long n,
                                   uint64_t seed, struct chi2_result *r)
{
    struct chi2_domain d = {
        -1.0, 1.0, 0.0, 2.0 * VM_PI, ntheta, nphi, chi2_sphere_draw, chi2_sphere_pdf, (void *)s};
    chi2_run(&d, n, seed, r);
}

static inline void chi2_print(const char *what, const struct chi2_result *r)
{
    printf("chi2 %-44s stat %9.1f dof %5d p %.4f  ∫pdf %.5f accepted %.5f%s\n", what, r->stat,
           r->dof, r->p, r->pdf_mass, r->accepted, r->impossible ? "  IMPOSSIBLE SAMPLE" : "");
}

#endif
