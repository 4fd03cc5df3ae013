/*
 * sampling: warps from uniform random numbers in [0, 1) to directions, points and tabulated
 * distributions, each with the density it produces.
 *
 * Direction warps return unit vectors in a local frame whose z axis is the pole (normal or cone
 * axis); pdfs are per unit solid angle. The piecewise-constant distributions (pbrt-v3 §13.6.7)
 * serve environment-map importance sampling: distrib2d over the lat-long image, with the sin(theta)
 * factor folded into the function by the caller, and pdf(u, v) per unit area of [0, 1]^2
 * (divide by 2·pi^2·sin(theta) for solid angle).
 *
 * The warps are pure functions (thread-safe). A distrib1d/distrib2d owns its arrays:
 * *_init allocates, *_fini frees (fini of a zeroed or failed struct is a no-op); after init it is
 * read-only and may be shared by all render threads.
 */
#ifndef MCS_WORKER_SAMPLING_H
#define MCS_WORKER_SAMPLING_H

#include <stddef.h>

#include "mcs_result.h"
#include "vecmath.h"

#define SAMPLE_ONE_MINUS_EPSILON 0x1.fffffep-1f /* largest float below 1 */
#define DISTRIB_MAX_SIZE         (1u << 26)     /* entries per distribution, bounds allocation */

/** Concentric map of [0,1)^2 to the unit disk (Shirley & Chiu 1997); keeps strata compact. */
struct vec2 sample_concentric_disk(const float u[2]);

/** Cosine-weighted hemisphere about +z (Malley's method); pdf = cos(theta)/pi. */
struct vec3 sample_cosine_hemisphere(const float u[2]);
/** pdf of sample_cosine_hemisphere for a direction with this z; 0 below the horizon. */
float sample_cosine_hemisphere_pdf(float cos_theta);

/** Uniform over the unit sphere; pdf = 1/(4 pi). */
struct vec3 sample_uniform_sphere(const float u[2]);
float sample_uniform_sphere_pdf(void);

/** Uniform over the hemisphere z >= 0; pdf = 1/(2 pi). */
struct vec3 sample_uniform_hemisphere(const float u[2]);
float sample_uniform_hemisphere_pdf(void);

/**
 * Uniform over the cone of directions with cos(theta) >= cos_theta_max about +z (the solid angle
 * of a sphere light seen from outside). cos_theta_max is clamped to [-1, 1];
 * pdf = 1/(2 pi (1 - cos_theta_max)), 0 for a degenerate cone (cos_theta_max = 1).
 */
struct vec3 sample_uniform_cone(const float u[2], float cos_theta_max);
float sample_uniform_cone_pdf(float cos_theta_max);

/**
 * Uniform point on a triangle as barycentrics (b0, b1); b2 = 1 - b0 - b1 (Heitz 2019's
 * low-distortion map). The pdf is 1/area for the caller's triangle.
 */
struct vec2 sample_uniform_triangle(const float u[2]);

/** Veach's power heuristic (beta = 2) weight of strategy f: (nf pf)^2 / ((nf pf)^2 + (ng pg)^2). */
float sample_power_heuristic(float nf, float f_pdf, float ng, float g_pdf);

/** A 1-D piecewise-constant distribution over [0, 1) in n equal cells. */
struct distrib1d {
    float *func;    /* n cell values |f_i| (owned) */
    float *cdf;     /* n + 1 cumulative values, cdf[0] = 0, cdf[n] = 1 (owned) */
    float integral; /* ∫ f over [0, 1) = mean of func; 0 when f is all zero */
    size_t n;       /* number of cells */
};

/**
 * Tabulate f[0..n-1] (negative and non-finite values count as 0; an all-zero f becomes
 * uniform). Returns MCS_ERR_INVALID_ARGUMENT for n == 0 or n > DISTRIB_MAX_SIZE or NULL,
 * MCS_ERR_OUT_OF_MEMORY; on failure *d is zeroed and there is nothing to free.
 */
mcs_result distrib1d_init(struct distrib1d *d, const float *f, size_t n);
/** Free the arrays and zero *d; NULL and zeroed structs are fine. */
void distrib1d_fini(struct distrib1d *d);
/**
 * Continuous sample x in [0, 1) for u in [0, 1), with *pdf = f(x)/integral (may be NULL) and
 * *cell = the cell index (may be NULL). Cells of zero value are never returned.
 */
float distrib1d_sample(const struct distrib1d *d, float u, float *pdf, size_t *cell);
/** The cell distrib1d_sample(d, u, ...) falls in, without the position in it or the pdf (light
    selection needs only the index). */
size_t distrib1d_cell(const struct distrib1d *d, float u);
/** The pdf of distrib1d_sample at x in [0, 1) (0 outside). */
float distrib1d_pdf(const struct distrib1d *d, float x);

/** A 2-D piecewise-constant distribution over [0, 1)^2: nu columns × nv rows, row-major. */
struct distrib2d {
    float *func;               /* nu·nv values (owned), row v at func + v·nu */
    float *cond_cdf;           /* nv rows of nu + 1 cumulative values (owned) */
    float *row_int;            /* nv row integrals (owned; the marginal's function) */
    struct distrib1d marginal; /* over rows (v) */
    size_t nu, nv;
};

/**
 * Tabulate f[v·nu + u] (same value rules as distrib1d_init). Errors as distrib1d_init
 * (nu·nv must be ≤ DISTRIB_MAX_SIZE); on failure *d is zeroed.
 */
mcs_result distrib2d_init(struct distrib2d *d, const float *f, size_t nu, size_t nv);
void distrib2d_fini(struct distrib2d *d);
/**
 * Sample (x, y) in [0,1)^2 (x along u / columns, y along v / rows) from u in [0,1)^2; *pdf (may
 * be NULL) is the density per unit area of [0,1]^2, f(x, y)/∫f.
 */
struct vec2 distrib2d_sample(const struct distrib2d *d, const float u[2], float *pdf);
/** The density of distrib2d_sample at (x, y) (0 outside [0,1)^2). */
float distrib2d_pdf(const struct distrib2d *d, struct vec2 p);

#endif
