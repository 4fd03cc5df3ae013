/*
 * test_render_furnace: white-furnace tests of the path tracer (issue 3, correctness tests).
 *
 * 1. tests/scenes/furnace: a Lambertian sphere of albedo 1 in a constant environment of
 *    radiance 1. Every pixel must be 1. The noise bound is the estimator's own: pixel p with n
 *    samples and sample variance s_p² has a standard error σ_p = sqrt(s_p²/n), and the test
 *    asks |mean_p − 1| ≤ FURNACE_Z·σ_p + FURNACE_ABS_TOL for every pixel and channel
 *    (FURNACE_Z = 5: a false alarm over 3072 pixel-channels has probability < 2e-3 even for
 *    the t distribution at n = 256; FURNACE_ABS_TOL covers float rounding where s_p² = 0, the
 *    background pixels, which see the environment exactly). The image mean must also lie
 *    within FURNACE_Z standard errors of 1.
 * 2. One furnace per BSDF family: a plane tilted by θ to the view, seen through a 1° fov so
 *    every pixel shares (to ±0.5°) the same direction wo, in the same environment. The image
 *    mean must equal the BSDF's directional albedo ρ(wo) (bsdf_directional_albedo, ≤ 1 for
 *    the lossy single-scattering GGX lobes) within FURNACE_Z standard errors of the image mean
 *    (from the per-pixel variances) plus the reference's own error (REF_TOL) and the spread of
 *    ρ over the ±0.5° of view directions (ρ evaluated at both extremes).
 */
#include <math.h>

#include "material_eval.h"
#include "render_test.h"

#define FURNACE_SPP     (256 / RENDER_TEST_WORK_DIV) /* samples per pixel of the white furnace */
#define FURNACE_Z       5.0                          /* standard errors allowed */
#define FURNACE_ABS_TOL 1e-5                         /* float rounding of a zero-variance pixel */
#define FAMILY_RES      16 /* film side of the per-family furnaces, pixels */
#define FAMILY_SPP      (128 / RENDER_TEST_WORK_DIV) /* samples per pixel of the per-family furnaces */
#define FAMILY_FOV_DEG  1.0        /* field of view: wo varies by ±FAMILY_FOV_DEG/2 */
#define FAMILY_DIST     100.0      /* camera distance to the plane */
#define FAMILY_HALF     6.0        /* half side of the plane: covers the ±0.87 view up to 80° */
#define REF_SAMPLES     (1u << 19) /* samples of bsdf_directional_albedo at the centre direction */
#define SPREAD_SAMPLES  (1u << 16) /* ... at the extremes of the view cone (a tolerance term) */
#define REF_TOL         2e-3 /* its error: < (spread of f·cos/pdf ≤ 2)/sqrt(REF_SAMPLES), stratified */
#define DEG             0.017453292519943295 /* radians per degree */
#define SCENE_TEXT_MAX  4096                 /* bytes of a generated scene */

/* Image mean of channel c and its standard error from the per-pixel variances. */
static void furnace_image_mean(const struct mcs_stats *st, int c, double *mean, double *se)
{
    double sum = 0.0, var = 0.0;
    size_t np = (size_t)st->width * st->height;
    for (uint32_t y = 0; y < st->height; y++)
        for (uint32_t x = 0; x < st->width; x++) {
            struct mcs_moments m;
            mcs_stats_moments(st, x, y, 0, (uint32_t)c, &m);
            double n = (double)st->count[(size_t)y * st->width + x];
            sum += m.mean;
            var += m.var / n;
        }
    *mean = sum / (double)np;
    *se = sqrt(var) / (double)np;
}

static void test_white_furnace(void **state)
{
    (void)state;
    struct render_test_job j;
    render_test_open(&j, "furnace/scene.pbrt", 0, 0, -1, 1, "mcl");
    struct mcs_stats st;
    render_test_frame(&j, 0, FURNACE_SPP, 0, 0, &st, NULL);
    double worst_z = 0.0, worst_dev = 0.0;
    uint32_t bad = 0;
    for (uint32_t y = 0; y < st.height; y++)
        for (uint32_t x = 0; x < st.width; x++)
            for (uint32_t c = 0; c < MCS_CHANNELS; c++) {
                struct mcs_moments m;
                mcs_stats_moments(&st, x, y, 0, c, &m);
                double sigma = sqrt(m.var / FURNACE_SPP), dev = fabs(m.mean - 1.0);
                worst_dev = fmax(worst_dev, dev);
                if (sigma > 0.0)
                    worst_z = fmax(worst_z, dev / sigma);
                if (dev > FURNACE_Z * sigma + FURNACE_ABS_TOL) {
                    bad++;
                    printf("pixel (%u, %u) channel %u: %.6f, sigma %.2e\n", (unsigned)x,
                           (unsigned)y, (unsigned)c, m.mean, sigma);
                }
            }
    double mean, se;
    furnace_image_mean(&st, 1, &mean, &se);
    printf("white furnace %ux%u at %d spp: image mean %.6f (1 - mean = %.2e, standard error "
           "%.2e), worst pixel |dev| %.2e = %.2f sigma\n",
           (unsigned)st.width, (unsigned)st.height, FURNACE_SPP, mean, 1.0 - mean, se, worst_dev,
           worst_z);
    assert_int_equal(bad, 0);
    assert_true(fabs(mean - 1.0) <= FURNACE_Z * se + FURNACE_ABS_TOL);
    mcs_stats_fini(&st);
    render_test_close(&j);
}

/* ---- one furnace per BSDF family ------------------------------------------------------ */

struct family {
    const char *name;
    const char *material; /* pbrt Material directive */
};

static const struct family families[] = {
    {"matte", "Material \"matte\" \"rgb Kd\" [ 0.8 0.5 0.2 ]"},
    {"metal rough", "Material \"metal\" \"float roughness\" [ 0.3 ] \"bool remaproughness\" "
                    "\"false\" \"rgb eta\" [ 0.2 0.92 1.1 ] \"rgb k\" [ 3.9 2.45 2.14 ]"},
    {"metal smooth", "Material \"metal\" \"float roughness\" [ 0 ] \"rgb eta\" [ 0.2 0.92 1.1 ] "
                     "\"rgb k\" [ 3.9 2.45 2.14 ]"},
    {"glass smooth", "Material \"glass\" \"float index\" [ 1.5 ]"},
    {"glass rough", "Material \"glass\" \"float index\" [ 1.5 ] \"float uroughness\" [ 0.2 ] "
                    "\"float vroughness\" [ 0.2 ] "
                    "\"bool remaproughness\" \"false\""},
    {"plastic", "Material \"plastic\" \"rgb Kd\" [ 0.5 0.3 0.1 ] \"rgb Ks\" [ 0.4 0.4 0.4 ] "
                "\"float roughness\" [ 0.1 ]"},
    {"substrate", "Material \"substrate\" \"rgb Kd\" [ 0.6 0.4 0.2 ] \"rgb Ks\" [ 0.04 0.04 0.04 ] "
                  "\"float uroughness\" [ 0.05 ] \"float vroughness\" [ 0.05 ]"},
    {"mirror", "Material \"mirror\" \"rgb Kr\" [ 0.9 0.8 0.7 ]"},
    {"uber", "Material \"uber\" \"rgb Kd\" [ 0.64 0.64 0.64 ] \"rgb Ks\" [ 0.1 0.1 0.1 ] "
             "\"float roughness\" [ 0.0104 ] \"rgb opacity\" [ 0.7 0.7 0.7 ]"},
};

static const double family_angles_deg[] = {0.0, 45.0, 70.0};

/* A plane through the origin with normal (sin θ, 0, −cos θ), facing a camera on −z. */
static void family_scene(char *buf, size_t size, const char *material, double theta)
{
    double c = cos(theta), s = sin(theta), h = FAMILY_HALF;
    /* corners ±h·t1 ± h·t2 with t1 = (cos θ, 0, sin θ), t2 = (0, 1, 0) */
    snprintf(buf, size,
             "Integrator \"path\" \"integer maxdepth\" [ 1 ]\n"
             "Film \"image\" \"integer xresolution\" [ %d ] \"integer yresolution\" [ %d ]\n"
             "LookAt 0 0 %g  0 0 0  0 1 0\n"
             "Camera \"perspective\" \"float fov\" [ %g ]\n"
             "WorldBegin\n"
             "LightSource \"infinite\" \"rgb L\" [ 1 1 1 ]\n"
             "%s\n"
             "Shape \"trianglemesh\" \"integer indices\" [ 0 1 2 0 2 3 ]\n"
             "  \"point P\" [ %.9g %.9g %.9g  %.9g %.9g %.9g  %.9g %.9g %.9g  %.9g %.9g %.9g ]\n"
             "  \"normal N\" [ %.9g 0 %.9g  %.9g 0 %.9g  %.9g 0 %.9g  %.9g 0 %.9g ]\n"
             "  \"float uv\" [ 0 0  1 0  1 1  0 1 ]\n"
             "WorldEnd\n",
             FAMILY_RES, FAMILY_RES, -FAMILY_DIST, FAMILY_FOV_DEG, material, -h * c, -h, -h * s,
             h * c, -h, h * s, h * c, h, h * s, -h * c, h, -h * s, s, -c, s, -c, s, -c, s, -c);
}

/* ρ(wo) of the plane's BSDF for a view at angle θ to its normal (isotropic materials). */
static struct vec3 family_albedo(const struct scene *sc, double theta, uint32_t n)
{
    struct bsdf b;
    struct vec2 uv = {0.5f, 0.5f};
    material_eval(sc, sc->meshes[0].material, uv, &b);
    struct vec3 wo = v3((float)sin(theta), 0.0f, (float)cos(theta));
    return bsdf_directional_albedo(&b, wo, n);
}

static void test_family_furnaces(void **state)
{
    (void)state;
    char text[SCENE_TEXT_MAX];
    int failures = 0;
    for (size_t f = 0; f < sizeof families / sizeof families[0]; f++) {
        for (size_t a = 0; a < sizeof family_angles_deg / sizeof family_angles_deg[0]; a++) {
            double theta = family_angles_deg[a] * DEG;
            family_scene(text, sizeof text, families[f].material, theta);
            struct render_test_job j;
            render_test_open_text(&j, text, 0, 0, -1, 1 + f, "mc");
            struct mcs_stats st;
            render_test_frame(&j, 0, FAMILY_SPP, 0, 0, &st, NULL);
            double half = 0.5 * FAMILY_FOV_DEG * DEG;
            struct vec3 r0 = family_albedo(j.sc, theta, REF_SAMPLES);
            struct vec3 r1 = family_albedo(j.sc, fmax(0.0, theta - half), SPREAD_SAMPLES);
            struct vec3 r2 = family_albedo(j.sc, theta + half, SPREAD_SAMPLES);
            float ref[3] = {r0.x, r0.y, r0.z}, lo[3] = {r1.x, r1.y, r1.z},
                  hi[3] = {r2.x, r2.y, r2.z};
            for (int c = 0; c < MCS_CHANNELS; c++) {
                double mean, se;
                furnace_image_mean(&st, c, &mean, &se);
                double spread = fabs(hi[c] - lo[c]);
                double tol = FURNACE_Z * se + REF_TOL + spread;
                bool ok = fabs(mean - ref[c]) <= tol;
                failures += !ok;
                if (c == 1 || !ok)
                    printf("%-12s theta %4.1f ch %d: render %.5f  rho %.5f  diff %+.2e  "
                           "(se %.1e, tol %.1e)%s\n",
                           families[f].name, family_angles_deg[a], c, mean, (double)ref[c],
                           mean - ref[c], se, tol, ok ? "" : "  FAIL");
            }
            mcs_stats_fini(&st);
            render_test_close(&j);
        }
    }
    assert_int_equal(failures, 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_white_furnace),
        cmocka_unit_test(test_family_furnaces),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
