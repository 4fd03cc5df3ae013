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
 * 3. bsdf_directional_albedo uses bsdf_sample, as the render does, so 2 alone could pass with a
 *    wrong sampler. Each family's render is also compared with an independent albedo: a
 *    deterministic quadrature of bsdf_eval alone over the sphere (cosine-weighted), plus the
 *    closed forms of the delta lobes (QUAD_TOL for the rule's error). The quadrature itself is
 *    checked against Lambert's analytic albedo Kd.
 */
#include <math.h>

#include "fresnel.h"
#include "material_eval.h"
#include "render_test.h"

#define FURNACE_SPP      (256 / RENDER_TEST_WORK_DIV) /* samples per pixel of the white furnace */
#define FURNACE_Z        5.0                          /* standard errors allowed */
#define FURNACE_ABS_TOL  1e-5                         /* float rounding of a zero-variance pixel */
#define FAMILY_RES       16 /* film side of the per-family furnaces, pixels */
#define FAMILY_SPP       (128 / RENDER_TEST_WORK_DIV) /* samples per pixel of the per-family furnaces */
#define FAMILY_FOV_DEG   1.0        /* field of view: wo varies by ±FAMILY_FOV_DEG/2 */
#define FAMILY_DIST      100.0      /* camera distance to the plane */
#define FAMILY_HALF      6.0        /* half side of the plane: covers the ±0.87 view up to 80° */
#define REF_SAMPLES      (1u << 19) /* samples of bsdf_directional_albedo at the centre direction */
#define SPREAD_SAMPLES   (1u << 16) /* ... at the extremes of the view cone (a tolerance term) */
#define REF_TOL          2e-3 /* its error: < (spread of f·cos/pdf ≤ 2)/sqrt(REF_SAMPLES), stratified */
#define DEG              0.017453292519943295 /* radians per degree */
#define SCENE_TEXT_MAX   4096                 /* bytes of a generated scene */
#define QUAD_THETA       2048 /* midpoint steps in θ over [0, π] of the bsdf_eval quadrature */
#define QUAD_PHI         1024 /* ... in φ over [0, 2π): ≥ 15 steps across the sharpest lobe */
#define QUAD_TOL         2e-3 /* its error bound (it agrees with bsdf_directional_albedo to 4e-4) */
#define QUAD_LAMBERT_TOL 1e-4 /* quadrature of Lambert against Kd: the rule's own accuracy */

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

/*
 * The independent reference: ρ(wo) = ∫ f(wo, wi) |cos θi| dωi over the whole sphere by the
 * midpoint rule in (θ, φ), dω = sin θ dθ dφ, from bsdf_eval alone (no sampling code), plus the
 * delta lobes' albedos in closed form (mirror: Kr; smooth conductor: F_c(c); smooth dielectric:
 * Kr F_d(c) + Kt (1 − F_d(c)); pass-through: 1 − opacity, the path goes on through it).
 */
static struct vec3 quad_albedo(const struct bsdf *b, struct vec3 wo)
{
    double sum[3] = {0.0, 0.0, 0.0};
    const double dth = VM_PI / QUAD_THETA, dph = 2.0 * VM_PI / QUAD_PHI;
    for (int i = 0; i < QUAD_THETA; i++) {
        double th = (i + 0.5) * dth, st = sin(th), ct = cos(th);
        for (int k = 0; k < QUAD_PHI; k++) {
            double ph = (k + 0.5) * dph;
            struct vec3 wi = v3((float)(st * cos(ph)), (float)(st * sin(ph)), (float)ct);
            struct vec3 f = bsdf_eval(b, wo, wi);
            double w = fabs(ct) * st;
            sum[0] += f.x * w;
            sum[1] += f.y * w;
            sum[2] += f.z * w;
        }
    }
    double c = fabs(wo.z), d[3] = {0.0, 0.0, 0.0};
    for (int l = 0; l < b->nlobes; l++) {
        const struct bsdf_lobe *lb = &b->lobe[l];
        if (!(lb->flags & BSDF_SPECULAR))
            continue;
        struct vec3 a = v3(0, 0, 0);
        if (lb->kind == BSDF_LOBE_MIRROR || lb->kind == BSDF_LOBE_PASSTHROUGH)
            a = lb->r; /* the pass-through continues the path: its weight 1 − opacity counts */
        else if (lb->kind == BSDF_LOBE_CONDUCTOR)
            a = fresnel_conductor_rgb((float)c, lb->eta, lb->k);
        else if (lb->kind == BSDF_LOBE_DIELECTRIC) {
            float fr = fresnel_dielectric((float)c, lb->eta.x);
            a = v3_add(v3_scale(lb->r, fr), v3_scale(lb->t, 1.0f - fr));
        }
        d[0] += a.x;
        d[1] += a.y;
        d[2] += a.z;
    }
    double area = dth * dph;
    return v3((float)(sum[0] * area + d[0]), (float)(sum[1] * area + d[1]),
              (float)(sum[2] * area + d[2]));
}

/* The quadrature reproduces Lambert's analytic albedo Kd at every view angle. */
static void test_quadrature_lambert(void **state)
{
    (void)state;
    struct bsdf b;
    struct vec3 kd = v3(0.8f, 0.5f, 0.2f);
    bsdf_init_lambert(&b, kd);
    for (size_t a = 0; a < sizeof family_angles_deg / sizeof family_angles_deg[0]; a++) {
        double theta = family_angles_deg[a] * DEG;
        struct vec3 q = quad_albedo(&b, v3((float)sin(theta), 0.0f, (float)cos(theta)));
        assert_true(fabs(q.x - kd.x) <= QUAD_LAMBERT_TOL);
        assert_true(fabs(q.y - kd.y) <= QUAD_LAMBERT_TOL);
        assert_true(fabs(q.z - kd.z) <= QUAD_LAMBERT_TOL);
    }
}

/* The plane's BSDF (as the render evaluates it) and its independent albedo at angle θ. */
static struct vec3 family_quad_albedo(const struct scene *sc, double theta)
{
    struct bsdf b;
    struct vec2 uv = {0.5f, 0.5f};
    material_eval(sc, sc->meshes[0].material, uv, &b);
    return quad_albedo(&b, v3((float)sin(theta), 0.0f, (float)cos(theta)));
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
            struct vec3 q = family_quad_albedo(j.sc, theta);
            float ref[3] = {r0.x, r0.y, r0.z}, lo[3] = {r1.x, r1.y, r1.z},
                  hi[3] = {r2.x, r2.y, r2.z}, ind[3] = {q.x, q.y, q.z};
            for (int c = 0; c < MCS_CHANNELS; c++) {
                double mean, se;
                furnace_image_mean(&st, c, &mean, &se);
                double spread = fabs(hi[c] - lo[c]);
                double tol = FURNACE_Z * se + REF_TOL + spread;
                /* and against the quadrature of bsdf_eval, which shares no sampling code */
                double qtol = FURNACE_Z * se + QUAD_TOL + spread;
                bool ok = fabs(mean - ref[c]) <= tol && fabs(mean - ind[c]) <= qtol;
                failures += !ok;
                if (c == 1 || !ok)
                    printf("%-12s theta %4.1f ch %d: render %.5f  rho %.5f  quadrature %.5f  "
                           "diff %+.2e %+.2e  (se %.1e, tol %.1e)%s\n",
                           families[f].name, family_angles_deg[a], c, mean, (double)ref[c],
                           (double)ind[c], mean - ref[c], mean - ind[c], se, tol,
                           ok ? "" : "  FAIL");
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
        cmocka_unit_test(test_quadrature_lambert),
        cmocka_unit_test(test_family_furnaces),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
