/*
 * sampling: direction and point warps with their densities, and piecewise-constant 1-D/2-D
 * distributions for environment-map importance sampling.
 *
 * Warps: Shirley & Chiu 1997 (concentric disk), Malley's method (cosine hemisphere), the
 * equal-area z-mapping for sphere, hemisphere and cone, Heitz 2019 ("A Low-Distortion Map Between
 * Triangle and Square") for triangles. Distributions: inverse-CDF sampling of a step function
 * (pbrt-v3 §13.6.7); the 2-D one is a marginal over rows times a conditional within the row.
 * CDFs are accumulated in double so that million-entry maps keep their small cells.
 */
#include "sampling.h"

#include <stdlib.h>
#include <string.h>

#define SAMPLE_TWO_PI    ((float)(2.0 * VM_PI))
#define SAMPLE_PI_OVER_4 ((float)(VM_PI / 4.0))
#define SAMPLE_PI_OVER_2 ((float)(VM_PI / 2.0))

struct vec2 sample_concentric_disk(const float u[2])
{
    float ox = 2.0f * u[0] - 1.0f, oy = 2.0f * u[1] - 1.0f;
    struct vec2 d = {0.0f, 0.0f};
    if (ox == 0.0f && oy == 0.0f)
        return d;
    /* Map square rings to disk rings: the larger coordinate is the radius. */
    float r, theta;
    if (fabsf(ox) > fabsf(oy)) {
        r = ox;
        theta = SAMPLE_PI_OVER_4 * (oy / ox);
    } else {
        r = oy;
        theta = SAMPLE_PI_OVER_2 - SAMPLE_PI_OVER_4 * (ox / oy);
    }
    d.x = r * cosf(theta);
    d.y = r * sinf(theta);
    return d;
}

struct vec3 sample_cosine_hemisphere(const float u[2])
{
    /* Malley: a uniform disk point lifted to the hemisphere has density cos(theta)/pi. */
    struct vec2 d = sample_concentric_disk(u);
    return v3(d.x, d.y, sqrtf(fmaxf(0.0f, 1.0f - d.x * d.x - d.y * d.y)));
}

float sample_cosine_hemisphere_pdf(float cos_theta)
{
    return cos_theta > 0.0f ? cos_theta * (float)VM_INV_PI : 0.0f;
}

/* The direction with this z and azimuth 2 pi u. */
static struct vec3 from_z(float z, float u)
{
    float r = sqrtf(fmaxf(0.0f, 1.0f - z * z));
    float phi = SAMPLE_TWO_PI * u;
    return v3(r * cosf(phi), r * sinf(phi), z);
}

struct vec3 sample_uniform_sphere(const float u[2])
{
    /* Archimedes: z is uniform on [-1, 1] for an area-uniform sphere point. */
    return from_z(1.0f - 2.0f * u[0], u[1]);
}

float sample_uniform_sphere_pdf(void)
{
    return (float)VM_INV_4PI;
}

struct vec3 sample_uniform_hemisphere(const float u[2])
{
    return from_z(1.0f - u[0], u[1]);
}

float sample_uniform_hemisphere_pdf(void)
{
    return (float)VM_INV_2PI;
}

struct vec3 sample_uniform_cone(const float u[2], float cos_theta_max)
{
    float c = fminf(1.0f, fmaxf(-1.0f, cos_theta_max));
    return from_z((1.0f - u[0]) + u[0] * c, u[1]);
}

float sample_uniform_cone_pdf(float cos_theta_max)
{
    float c = fminf(1.0f, fmaxf(-1.0f, cos_theta_max));
    float solid_angle = SAMPLE_TWO_PI * (1.0f - c);
    return solid_angle > 0.0f ? 1.0f / solid_angle : 0.0f;
}

struct vec2 sample_uniform_triangle(const float u[2])
{
    /* Heitz 2019: shear the half of the square above/below the diagonal onto the triangle. */
    struct vec2 b;
    if (u[0] < u[1]) {
        b.x = 0.5f * u[0];
        b.y = u[1] - b.x;
    } else {
        b.y = 0.5f * u[1];
        b.x = u[0] - b.y;
    }
    return b;
}

float sample_power_heuristic(float nf, float f_pdf, float ng, float g_pdf)
{
    float f = nf * f_pdf, g = ng * g_pdf;
    if (isinf(f))
        return 1.0f; /* a delta-like strategy wins outright */
    float f2 = f * f, g2 = g * g;
    if (!(f2 + g2 > 0.0f))
        return 0.0f;
    if (isinf(f2 + g2))
        return f >= g ? 1.0f : 0.0f;
    return f2 / (f2 + g2);
}

/* --- piecewise-constant distributions --------------------------------------------------- */

static float sane_value(float v)
{
    return (v > 0.0f && isfinite(v)) ? v : 0.0f;
}

/*
 * Fill cdf[0..n] for func[0..n-1] (already sanitised) and return the integral (mean of func);
 * an all-zero func gets the uniform cdf and integral 0.
 */
static float build_cdf(const float *func, float *cdf, size_t n)
{
    double sum = 0.0;
    for (size_t i = 0; i < n; i++)
        sum += func[i];
    cdf[0] = 0.0f;
    double acc = 0.0;
    for (size_t i = 0; i < n; i++) {
        acc += sum > 0.0 ? func[i] : 1.0;
        cdf[i + 1] = (float)(acc / (sum > 0.0 ? sum : (double)n));
    }
    cdf[n] = 1.0f;
    return (float)(sum / (double)n);
}

/* Inverse-CDF sample of one step function; *cell and *pdf as distrib1d_sample. */
/* The last i < n with cdf[i] <= u: never a zero-width (zero-valued) cell. */
static inline size_t sample_steps_cell(const float *cdf, size_t n, float u)
{
    size_t lo = 0, hi = n;
    while (hi - lo > 1) {
        size_t mid = lo + (hi - lo) / 2;
        if (cdf[mid] <= u)
            lo = mid;
        else
            hi = mid;
    }
    return lo;
}

static float sample_steps(const float *func, const float *cdf, size_t n, float integral, float u,
                          float *pdf, size_t *cell)
{
    size_t lo = sample_steps_cell(cdf, n, u);
    float width = cdf[lo + 1] - cdf[lo];
    float du = u - cdf[lo];
    if (width > 0.0f)
        du /= width;
    /* Keep x inside cell lo even where rounding would push it onto the next edge. */
    float x = ((float)lo + fminf(fmaxf(du, 0.0f), 1.0f)) / (float)n;
    float edge = (float)(lo + 1) / (float)n;
    if (x >= edge)
        x = nextafterf(edge, 0.0f);
    if (pdf)
        *pdf = integral > 0.0f ? func[lo] / integral : 1.0f;
    if (cell)
        *cell = lo;
    return x;
}

static size_t cell_of(float x, size_t n)
{
    float c = floorf(x * (float)n);
    if (!(c >= 0.0f))
        return 0;
    size_t i = (size_t)c;
    return i < n ? i : n - 1;
}

/* dst[i] = sane_value(src[i]) */
static void copy_sane(float *dst, const float *src, size_t n)
{
    for (size_t i = 0; i < n; i++)
        dst[i] = sane_value(src[i]);
}

mcs_result distrib1d_init(struct distrib1d *d, const float *f, size_t n)
{
    if (!d)
        return MCS_ERR_MISSING_CONTEXT;
    memset(d, 0, sizeof(*d));
    if (!f || n == 0 || n > DISTRIB_MAX_SIZE)
        return MCS_ERR_INVALID_ARGUMENT;
    d->func = malloc(n * sizeof(float));
    d->cdf = malloc((n + 1) * sizeof(float));
    if (!d->func || !d->cdf)
        goto fail;
    copy_sane(d->func, f, n);
    d->n = n;
    d->integral = build_cdf(d->func, d->cdf, n);
    return MCS_OK;
fail:
    distrib1d_fini(d);
    return MCS_ERR_OUT_OF_MEMORY;
}

void distrib1d_fini(struct distrib1d *d)
{
    if (!d)
        return;
    free(d->func);
    free(d->cdf);
    memset(d, 0, sizeof(*d));
}

float distrib1d_sample(const struct distrib1d *d, float u, float *pdf, size_t *cell)
{
    return sample_steps(d->func, d->cdf, d->n, d->integral, u, pdf, cell);
}

size_t distrib1d_cell(const struct distrib1d *d, float u)
{
    return sample_steps_cell(d->cdf, d->n, u);
}

float distrib1d_pdf(const struct distrib1d *d, float x)
{
    if (!(x >= 0.0f && x < 1.0f) || d->n == 0)
        return 0.0f;
    if (!(d->integral > 0.0f))
        return 1.0f;
    return d->func[cell_of(x, d->n)] / d->integral;
}

mcs_result distrib2d_init(struct distrib2d *d, const float *f, size_t nu, size_t nv)
{
    if (!d)
        return MCS_ERR_MISSING_CONTEXT;
    memset(d, 0, sizeof(*d));
    if (!f || nu == 0 || nv == 0 || nu > DISTRIB_MAX_SIZE / nv)
        return MCS_ERR_INVALID_ARGUMENT;
    mcs_result rc = MCS_ERR_OUT_OF_MEMORY;
    d->func = malloc(nu * nv * sizeof(float));
    d->cond_cdf = malloc((nu + 1) * nv * sizeof(float));
    d->row_int = malloc(nv * sizeof(float));
    if (!d->func || !d->cond_cdf || !d->row_int)
        goto fail;
    d->nu = nu;
    d->nv = nv;
    copy_sane(d->func, f, nu * nv);
    for (size_t v = 0; v < nv; v++)
        d->row_int[v] = build_cdf(d->func + v * nu, d->cond_cdf + v * (nu + 1), nu);
    rc = distrib1d_init(&d->marginal, d->row_int, nv);
    if (rc != MCS_OK)
        goto fail;
    return MCS_OK;
fail:
    distrib2d_fini(d);
    return rc;
}

void distrib2d_fini(struct distrib2d *d)
{
    if (!d)
        return;
    free(d->func);
    free(d->cond_cdf);
    free(d->row_int);
    distrib1d_fini(&d->marginal);
    memset(d, 0, sizeof(*d));
}

struct vec2 distrib2d_sample(const struct distrib2d *d, const float u[2], float *pdf)
{
    size_t v, c;
    struct vec2 p;
    p.y = distrib1d_sample(&d->marginal, u[1], NULL, &v);
    p.x = sample_steps(d->func + v * d->nu, d->cond_cdf + v * (d->nu + 1), d->nu, d->row_int[v],
                       u[0], NULL, &c);
    if (pdf) {
        float total = d->marginal.integral;
        *pdf = total > 0.0f ? d->func[v * d->nu + c] / total : 1.0f;
    }
    return p;
}

float distrib2d_pdf(const struct distrib2d *d, struct vec2 p)
{
    if (!(p.x >= 0.0f && p.x < 1.0f && p.y >= 0.0f && p.y < 1.0f) || d->nu == 0)
        return 0.0f;
    float total = d->marginal.integral;
    if (!(total > 0.0f))
        return 1.0f;
    return d->func[cell_of(p.y, d->nv) * d->nu + cell_of(p.x, d->nu)] / total;
}
