/*
 * test_sampling: the warps and tabulated distributions of client/worker/sampling.c.
 *
 * Every sampler is checked with a chi-square goodness-of-fit test against its own pdf (chi2.h:
 * fixed seeds, 1 % family-wise significance, Šidák-corrected): cosine hemisphere, uniform sphere
 * and hemisphere, cones, the concentric disk, the triangle map, distrib1d and distrib2d against
 * a known image (zero cells included). The triangle and the tabulated distributions have exact
 * expected counts; the direction warps get theirs by quadrature.
 */
#include "mcs_test.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "chi2.h"
#include "sampling.h"

#define SAMPLES       400000L
#define SEED          0x5A3B1E5Dull
#define N_CHI2_TESTS  10 /* chi-square tests in this file, for the Šidák correction */
#define SPHERE_NTHETA 20 /* cos theta bins: edges at multiples of 0.1 (cone limits) */
#define SPHERE_NPHI   40
#define DISK_BINS     32
#define TRI_BINS      24
#define IMG_W         24
#define IMG_H         12
#define SIGMAS        5.0

enum warp { WARP_COSINE, WARP_SPHERE, WARP_HEMISPHERE, WARP_CONE };

struct warp_ctx {
    enum warp kind;
    float cos_max; /* cones */
};

static bool draw_warp(void *ctx, struct chi2_rng *rng, struct vec3 *w)
{
    const struct warp_ctx *c = ctx;
    float u[2] = {chi2_rng_float(rng), chi2_rng_float(rng)};
    switch (c->kind) {
    case WARP_COSINE:
        *w = sample_cosine_hemisphere(u);
        break;
    case WARP_SPHERE:
        *w = sample_uniform_sphere(u);
        break;
    case WARP_HEMISPHERE:
        *w = sample_uniform_hemisphere(u);
        break;
    case WARP_CONE:
        *w = sample_uniform_cone(u, c->cos_max);
        break;
    }
    return true;
}

static double pdf_warp(void *ctx, struct vec3 w)
{
    const struct warp_ctx *c = ctx;
    switch (c->kind) {
    case WARP_COSINE:
        return sample_cosine_hemisphere_pdf(w.z);
    case WARP_SPHERE:
        return sample_uniform_sphere_pdf();
    case WARP_HEMISPHERE:
        return w.z >= 0.0f ? sample_uniform_hemisphere_pdf() : 0.0;
    case WARP_CONE:
        return w.z >= c->cos_max ? sample_uniform_cone_pdf(c->cos_max) : 0.0;
    }
    return 0.0;
}

static void check(const char *what, const struct chi2_result *r, bool lossless)
{
    chi2_print(what, r);
    assert_false(r->impossible);
    assert_true(r->p > chi2_significance(N_CHI2_TESTS));
    if (lossless)
        mcs_assert_close(r->pdf_mass, 1.0, 1e-4, 1.0, what);
}

static void test_sampling_directions_chi2(void **state)
{
    (void)state;
    static const struct {
        const char *name;
        struct warp_ctx c;
    } warps[] = {
        {"cosine hemisphere", {WARP_COSINE, 0.0f}},      {"uniform sphere", {WARP_SPHERE, 0.0f}},
        {"uniform hemisphere", {WARP_HEMISPHERE, 0.0f}}, {"cone cos_max 0.8", {WARP_CONE, 0.8f}},
        {"cone cos_max -0.3", {WARP_CONE, -0.3f}},
    };
    for (size_t i = 0; i < sizeof(warps) / sizeof(warps[0]); i++) {
        struct chi2_sphere s = {draw_warp, pdf_warp, (void *)&warps[i].c};
        struct chi2_result r;
        chi2_run_sphere(&s, SPHERE_NTHETA, SPHERE_NPHI, SAMPLES, SEED + i, &r);
        check(warps[i].name, &r, true);
    }
    /* Unit length, and a degenerate cone has no density. */
    float u[2] = {0.3f, 0.9f};
    assert_float_equal(v3_length(sample_uniform_cone(u, 0.5f)), 1.0f, 1e-6f);
    assert_float_equal(sample_uniform_cone_pdf(1.0f), 0.0f, 0.0f);
    assert_float_equal(sample_uniform_cone_pdf(-1.0f), (float)VM_INV_4PI, 1e-7f);
}

/* The disk in (r^2, phi): area-uniform means uniform there, density 1/(2 pi). */
static bool draw_disk(void *ctx, struct chi2_rng *rng, double *x, double *y)
{
    (void)ctx;
    float u[2] = {chi2_rng_float(rng), chi2_rng_float(rng)};
    struct vec2 d = sample_concentric_disk(u);
    *x = (double)d.x * d.x + (double)d.y * d.y;
    double phi = atan2(d.y, d.x);
    *y = phi < 0.0 ? phi + 2.0 * VM_PI : phi;
    return *x <= 1.0 + 1e-6;
}

static double pdf_disk(void *ctx, double x, double y)
{
    (void)ctx;
    (void)x;
    (void)y;
    return VM_INV_2PI;
}

static void test_sampling_disk_chi2(void **state)
{
    (void)state;
    struct chi2_domain d = {0.0,       1.0,       0.0,      2.0 * VM_PI, DISK_BINS,
                            DISK_BINS, draw_disk, pdf_disk, NULL};
    struct chi2_result r;
    chi2_run(&d, SAMPLES, SEED ^ 7u, &r);
    check("concentric disk (r^2, phi)", &r, true);
    assert_float_equal(r.accepted, 1.0, 0.0);
}

static void test_sampling_triangle_chi2(void **state)
{
    (void)state;
    /* Bins of (b0, b1) on [0,1]^2: cells wholly inside the triangle hold 2/n^2 of the mass,
     * those the diagonal b0 + b1 = 1 cuts through their corners exactly half of that. */
    double obs[TRI_BINS * TRI_BINS] = {0}, expc[TRI_BINS * TRI_BINS];
    struct chi2_rng rng = {SEED ^ 11u};
    for (long s = 0; s < SAMPLES; s++) {
        float u[2] = {chi2_rng_float(&rng), chi2_rng_float(&rng)};
        struct vec2 b = sample_uniform_triangle(u);
        assert_true(b.x >= 0.0f && b.y >= 0.0f && b.x + b.y <= 1.0f + 1e-6f);
        int i = (int)fminf(b.x * TRI_BINS, TRI_BINS - 1),
            j = (int)fminf(b.y * TRI_BINS, TRI_BINS - 1);
        obs[j * TRI_BINS + i] += 1.0;
    }
    double full = 2.0 * SAMPLES / (TRI_BINS * TRI_BINS);
    for (int j = 0; j < TRI_BINS; j++)
        for (int i = 0; i < TRI_BINS; i++)
            expc[j * TRI_BINS + i] = i + j < TRI_BINS - 1    ? full
                                     : i + j == TRI_BINS - 1 ? 0.5 * full
                                                             : 0.0;
    struct chi2_result r = {0};
    r.pdf_mass = r.accepted = 1.0;
    chi2_test_counts(obs, expc, TRI_BINS * TRI_BINS, &r);
    check("uniform triangle (b0, b1)", &r, true);
}

/* A test image: a smooth ramp, a bright spot, a zero row and a zero column. */
static void make_image(float *img)
{
    for (int y = 0; y < IMG_H; y++)
        for (int x = 0; x < IMG_W; x++) {
            float v = 0.1f + (float)x / IMG_W + (float)(y * y) / (IMG_H * IMG_H);
            if (x == 5 || y == 3)
                v = 0.0f;
            if (x == 17 && y == 8)
                v = 40.0f;
            img[y * IMG_W + x] = v;
        }
}

static void test_sampling_distrib2d_chi2(void **state)
{
    (void)state;
    float img[IMG_W * IMG_H];
    make_image(img);
    struct distrib2d d;
    assert_int_equal(distrib2d_init(&d, img, IMG_W, IMG_H), MCS_OK);
    double sum = 0.0;
    for (int i = 0; i < IMG_W * IMG_H; i++)
        sum += img[i];
    double obs[IMG_W * IMG_H] = {0}, expc[IMG_W * IMG_H];
    struct chi2_rng rng = {SEED ^ 13u};
    for (long s = 0; s < SAMPLES; s++) {
        float u[2] = {chi2_rng_float(&rng), chi2_rng_float(&rng)}, pdf;
        struct vec2 p = distrib2d_sample(&d, u, &pdf);
        assert_true(p.x >= 0.0f && p.x < 1.0f && p.y >= 0.0f && p.y < 1.0f);
        int cx = (int)(p.x * IMG_W), cy = (int)(p.y * IMG_H);
        /* density per unit area = f / mean(f) */
        mcs_assert_close(pdf, img[cy * IMG_W + cx] / (sum / (IMG_W * IMG_H)), 1e-5, pdf, "pdf");
        mcs_assert_close(distrib2d_pdf(&d, p), pdf, 1e-6, pdf, "distrib2d_pdf");
        obs[cy * IMG_W + cx] += 1.0;
    }
    for (int i = 0; i < IMG_W * IMG_H; i++)
        expc[i] = SAMPLES * img[i] / sum;
    struct chi2_result r = {0};
    r.pdf_mass = r.accepted = 1.0;
    chi2_test_counts(obs, expc, IMG_W * IMG_H, &r);
    check("distrib2d vs image", &r, true);
    /* pdf integrates to 1 over the unit square */
    double mass = 0.0;
    for (int y = 0; y < IMG_H; y++)
        for (int x = 0; x < IMG_W; x++)
            mass += distrib2d_pdf(&d, (struct vec2){(x + 0.5f) / IMG_W, (y + 0.5f) / IMG_H});
    mcs_assert_close(mass / (IMG_W * IMG_H), 1.0, 1e-5, 1.0, "∫ distrib2d pdf");
    assert_float_equal(distrib2d_pdf(&d, (struct vec2){1.0f, 0.5f}), 0.0f, 0.0f);
    distrib2d_fini(&d);
    distrib2d_fini(&d); /* idempotent */
}

static void test_sampling_distrib1d(void **state)
{
    (void)state;
    const float f[] = {1.0f, 0.0f, 3.0f, NAN, 0.5f, -2.0f, 4.0f, 0.0f};
    const size_t n = sizeof(f) / sizeof(f[0]);
    const double clean[] = {1.0, 0.0, 3.0, 0.0, 0.5, 0.0, 4.0, 0.0}; /* NaN, < 0 count as 0 */
    struct distrib1d d;
    assert_int_equal(distrib1d_init(&d, f, n), MCS_OK);
    mcs_assert_close(d.integral, 8.5 / n, 1e-6, 1.0, "integral");
    double obs[8] = {0}, expc[8];
    struct chi2_rng rng = {SEED ^ 17u};
    for (long s = 0; s < SAMPLES; s++) {
        float pdf;
        size_t cell;
        float x = distrib1d_sample(&d, chi2_rng_float(&rng), &pdf, &cell);
        assert_true(x >= 0.0f && x < 1.0f);
        assert_int_equal(cell, (size_t)(x * n));
        mcs_assert_close(pdf, clean[cell] / (8.5 / n), 1e-5, 1.0, "pdf");
        mcs_assert_close(distrib1d_pdf(&d, x), pdf, 1e-6, 1.0, "distrib1d_pdf");
        obs[cell] += 1.0;
    }
    for (size_t i = 0; i < n; i++)
        expc[i] = SAMPLES * clean[i] / 8.5;
    struct chi2_result r = {0};
    r.pdf_mass = r.accepted = 1.0;
    chi2_test_counts(obs, expc, (int)n, &r);
    check("distrib1d vs table", &r, true);
    /* u at the extremes stays in non-zero cells */
    size_t cell;
    distrib1d_sample(&d, 0.0f, NULL, &cell);
    assert_int_equal(cell, 0);
    distrib1d_sample(&d, SAMPLE_ONE_MINUS_EPSILON, NULL, &cell);
    assert_int_equal(cell, 6);
    distrib1d_fini(&d);
    /* all-zero input: uniform, integral 0 */
    const float z[4] = {0.0f, 0.0f, 0.0f, 0.0f};
    assert_int_equal(distrib1d_init(&d, z, 4), MCS_OK);
    assert_float_equal(d.integral, 0.0f, 0.0f);
    float pdf;
    assert_float_equal(distrib1d_sample(&d, 0.6f, &pdf, NULL), 0.6f, 1e-6f);
    assert_float_equal(pdf, 1.0f, 0.0f);
    distrib1d_fini(&d);
}

static void test_sampling_distrib_errors(void **state)
{
    (void)state;
    struct distrib1d d1;
    struct distrib2d d2;
    float one = 1.0f;
    assert_int_equal(distrib1d_init(&d1, &one, 0), MCS_ERR_INVALID_ARGUMENT);
    assert_null(d1.func);
    assert_int_equal(distrib1d_init(&d1, NULL, 4), MCS_ERR_INVALID_ARGUMENT);
    assert_int_equal(distrib1d_init(&d1, &one, (size_t)DISTRIB_MAX_SIZE + 1),
                     MCS_ERR_INVALID_ARGUMENT);
    assert_int_equal(distrib1d_init(NULL, &one, 1), MCS_ERR_MISSING_CONTEXT);
    assert_int_equal(distrib2d_init(&d2, &one, 1u << 20, 1u << 20), MCS_ERR_INVALID_ARGUMENT);
    assert_null(d2.func);
    assert_int_equal(distrib2d_init(&d2, &one, 0, 1), MCS_ERR_INVALID_ARGUMENT);
    distrib1d_fini(&d1);
    distrib2d_fini(&d2);
    distrib1d_fini(NULL);
    distrib2d_fini(NULL);
}

static void test_sampling_power_heuristic(void **state)
{
    (void)state;
    assert_float_equal(sample_power_heuristic(1, 1.0f, 1, 1.0f), 0.5f, 1e-7f);
    assert_float_equal(sample_power_heuristic(1, 2.0f, 1, 1.0f), 0.8f, 1e-7f);
    assert_float_equal(sample_power_heuristic(1, 1.0f, 2, 1.0f), 0.2f, 1e-7f);
    assert_float_equal(sample_power_heuristic(1, 0.0f, 1, 1.0f), 0.0f, 0.0f);
    assert_float_equal(sample_power_heuristic(1, 0.0f, 1, 0.0f), 0.0f, 0.0f);
    assert_float_equal(sample_power_heuristic(1, INFINITY, 1, 5.0f), 1.0f, 0.0f);
    assert_float_equal(sample_power_heuristic(1, 1e30f, 1, 1e20f), 1.0f, 0.0f);
    /* the weights of two strategies sum to one */
    float a = sample_power_heuristic(1, 0.3f, 1, 1.7f),
          b = sample_power_heuristic(1, 1.7f, 1, 0.3f);
    assert_float_equal(a + b, 1.0f, 1e-6f);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_sampling_directions_chi2),
        cmocka_unit_test(test_sampling_disk_chi2),
        cmocka_unit_test(test_sampling_triangle_chi2),
        cmocka_unit_test(test_sampling_distrib2d_chi2),
        cmocka_unit_test(test_sampling_distrib1d),
        cmocka_unit_test(test_sampling_distrib_errors),
        cmocka_unit_test(test_sampling_power_heuristic),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
