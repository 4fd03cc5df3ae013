/*
 * test_render_lights: each light kind against the radiance it must produce on a white
 * Lambertian plane (Kd = 1, normal +y) seen from above through a tiny field of view, where
 * the reflected radiance is E/π for irradiance E:
 *   point    E = I / d²                          (light straight above, height d)
 *   spot     the same inside the inner cone; I·δ⁴ / d² on the falloff ramp; 0 outside
 *   distant  E = L·cos θ
 *   sphere   E = π·L·(r/d)² for a sphere of radius r whose centre is d straight above
 *   quad     E by numerical integration of the quad's solid angle (1-sided, facing down)
 *   env map  E = ∫ L(ω) cos θ dω over the upper hemisphere, integrated numerically from the
 *            environment's own lookups (tests/scenes/envsphere/sky.exr: a sky and a small
 *            bright sun, so importance sampling and its MIS with the BSDF are exercised)
 * Each image mean must match within LIGHTS_Z standard errors (from the per-pixel variances)
 * plus LIGHTS_REL_TOL of the value (the numerical integrals and the ±0.05° view spread).
 */
#include <math.h>

#include "render_test.h"

#define LIGHTS_RES      8 /* film side, pixels */
#define LIGHTS_SPP      (1024 / RENDER_TEST_WORK_DIV)
#define LIGHTS_Z        5.0  /* standard errors allowed */
#define LIGHTS_REL_TOL  2e-3 /* relative error of the expected values */
#define LIGHTS_TEXT_MAX 4096 /* bytes of a generated scene */
#define ENV_THETA_STEPS 1024 /* midpoint rule over the hemisphere: polar steps */
#define ENV_PHI_STEPS   2048 /* azimuthal steps */
#define QUAD_STEPS      512  /* midpoint rule per side of the quad light */
#define PI              3.14159265358979323846

/* Camera 1 unit above the origin looking down; a 20 × 20 white plane; maxdepth 1. */
static const char *lights_header =
    "Integrator \"path\" \"integer maxdepth\" [ 1 ]\n"
    "Film \"image\" \"integer xresolution\" [ 8 ] \"integer yresolution\" [ 8 ]\n"
    "LookAt 0 1 0  0 0 0  0 0 1\n"
    "Camera \"perspective\" \"float fov\" [ 0.1 ]\n"
    "WorldBegin\n"
    "Material \"matte\" \"rgb Kd\" [ 1 1 1 ]\n"
    "Shape \"trianglemesh\" \"integer indices\" [ 0 1 2 0 2 3 ]\n"
    "  \"point P\" [ -10 0 -10  10 0 -10  10 0 10  -10 0 10 ]\n"
    "  \"normal N\" [ 0 1 0  0 1 0  0 1 0  0 1 0 ]\n";

struct lights_case {
    const char *name;
    const char *world; /* directives after the plane */
    double expected;   /* radiance of the plane (green channel); < 0: computed by `fn` */
    double (*fn)(struct render_test_job *j);
};

/* E/π of a 1-sided quad light [x0,x1] × [z0,z1] at height h, radiance L, over the origin. */
static double lights_quad_expected(double x0, double x1, double z0, double z1, double h, double L)
{
    double e = 0.0, dx = (x1 - x0) / QUAD_STEPS, dz = (z1 - z0) / QUAD_STEPS;
    for (int i = 0; i < QUAD_STEPS; i++)
        for (int k = 0; k < QUAD_STEPS; k++) {
            double x = x0 + (i + 0.5) * dx, z = z0 + (k + 0.5) * dz;
            double d2 = x * x + h * h + z * z, cos_both = h * h / d2; /* cos at both ends */
            e += L * cos_both / d2 * dx * dz;
        }
    return e / PI;
}

static double lights_quad_case(struct render_test_job *j)
{
    (void)j;
    return lights_quad_expected(0.3, 0.7, -0.2, 0.2, 1.5, 10.0);
}

/* E/π of the environment for the plane's upper hemisphere, from the renderer's own lookups. */
static double lights_env_case(struct render_test_job *j)
{
    const struct lights *L = &j->rs.lights;
    double e = 0.0, dt = 0.5 * PI / ENV_THETA_STEPS, dp = 2.0 * PI / ENV_PHI_STEPS;
    for (int i = 0; i < ENV_THETA_STEPS; i++) {
        double t = (i + 0.5) * dt, st = sin(t), ct = cos(t);
        for (int k = 0; k < ENV_PHI_STEPS; k++) {
            double p = (k + 0.5) * dp;
            struct vec3 w = v3((float)(st * cos(p)), (float)ct, (float)(st * sin(p)));
            e += lights_env_radiance(L, 0, w).y * ct * st * dt * dp;
        }
    }
    return e / PI;
}

static void lights_run(const struct lights_case *c)
{
    char text[LIGHTS_TEXT_MAX], sky_dir[RENDER_TEST_PATH_MAX];
    snprintf(text, sizeof text, "%s%s\nWorldEnd\n", lights_header, c->world);
    snprintf(sky_dir, sizeof sky_dir, "%s/tests/scenes/envsphere", mcs_test_source_dir());
    struct render_test_job j;
    memset(&j, 0, sizeof j);
    char err[SCENE_ERR_LEN] = "";
    mcs_result r = scene_load_memory(text, strlen(text), c->name, sky_dir, &j.sc, err);
    if (r != MCS_OK)
        fail_msg("%s: %s", c->name, err);
    render_test_setup(&j, 0, 0, -1, 3, "m");
    double expected = c->fn ? c->fn(&j) : c->expected;
    struct mcs_stats st;
    render_test_frame(&j, 0, LIGHTS_SPP, 0, 0, &st, NULL);
    double sum = 0.0, var = 0.0, np = (double)LIGHTS_RES * LIGHTS_RES;
    for (uint32_t y = 0; y < LIGHTS_RES; y++)
        for (uint32_t x = 0; x < LIGHTS_RES; x++) {
            struct mcs_moments m;
            mcs_stats_moments(&st, x, y, 0, 1, &m);
            sum += m.mean;
            var += m.var / LIGHTS_SPP;
        }
    double mean = sum / np, se = sqrt(var) / np;
    double tol = LIGHTS_Z * se + LIGHTS_REL_TOL * fabs(expected);
    printf("%-8s render %.6f  expected %.6f  diff %+.2e  (se %.1e, tol %.1e)\n", c->name, mean,
           expected, mean - expected, se, tol);
    assert_true(fabs(mean - expected) <= tol);
    mcs_stats_fini(&st);
    render_test_close(&j);
}

static void test_lights(void **state)
{
    (void)state;
    /* spot: axis straight down, cone 30°, delta 10°: the origin (on the axis) gets I/d²;
     * a spot tilted by 25° puts the origin on the ramp: δ = (cos25 − cos30)/(cos20 − cos30) */
    double c25 = cos(25 * PI / 180), c30 = cos(30 * PI / 180), c20 = cos(20 * PI / 180);
    double delta = (c25 - c30) / (c20 - c30), ramp = delta * delta * delta * delta;
    double tilt_x = 2.0 * tan(25 * PI / 180); /* target offset giving a 25° tilt at height 2 */
    char spot_ramp[256];
    snprintf(spot_ramp, sizeof spot_ramp,
             "LightSource \"spot\" \"point from\" [ 0 2 0 ] \"point to\" [ %.9g 0 0 ] "
             "\"rgb I\" [ 4 4 4 ] \"float coneangle\" [ 30 ] \"float conedelta\" [ 10 ]",
             tilt_x);
    const struct lights_case cases[] = {
        {"point", "LightSource \"point\" \"point from\" [ 0 2 0 ] \"rgb I\" [ 4 4 4 ]", 1.0 / PI,
         NULL},
        {"spot",
         "LightSource \"spot\" \"point from\" [ 0 2 0 ] \"point to\" [ 0 0 0 ] \"rgb I\" [ 4 4 4 ] "
         "\"float coneangle\" [ 30 ] \"float conedelta\" [ 10 ]",
         1.0 / PI, NULL},
        {"spotramp", spot_ramp, ramp / PI, NULL},
        {"distant",
         "LightSource \"distant\" \"point from\" [ 0 1 1 ] \"point to\" [ 0 0 0 ] \"rgb L\" [ 2 2 "
         "2 ]",
         2.0 * cos(PI / 4) / PI, NULL},
        {"sphere",
         "AttributeBegin\n AreaLightSource \"diffuse\" \"rgb L\" [ 8 8 8 ]\n"
         " Material \"matte\" \"rgb Kd\" [ 0 0 0 ]\n Translate 0.5 3 0.2\n"
         " Shape \"sphere\" \"float radius\" [ 0.25 ]\nAttributeEnd",
         -1.0, NULL},
        {"quad",
         "AttributeBegin\n AreaLightSource \"diffuse\" \"rgb L\" [ 10 10 10 ]\n"
         " Material \"matte\" \"rgb Kd\" [ 0 0 0 ]\n"
         " Shape \"trianglemesh\" \"integer indices\" [ 0 1 2 0 2 3 ]\n"
         "  \"point P\" [ 0.3 1.5 -0.2  0.7 1.5 -0.2  0.7 1.5 0.2  0.3 1.5 0.2 ]\n"
         "  \"normal N\" [ 0 -1 0  0 -1 0  0 -1 0  0 -1 0 ]\nAttributeEnd",
         -1.0, lights_quad_case},
        {"envmap",
         "AttributeBegin\n Rotate -90 1 0 0\n"
         " LightSource \"infinite\" \"string mapname\" [ \"sky.exr\" ] \"rgb L\" [ 1 1 1 ]\n"
         "AttributeEnd",
         -1.0, lights_env_case},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        struct lights_case c = cases[i];
        if (!strcmp(c.name, "sphere")) {
            /* irradiance of a sphere is π L sin²α times the cosine of its centre's direction */
            double d2 = 0.5 * 0.5 + 3.0 * 3.0 + 0.2 * 0.2, cos_c = 3.0 / sqrt(d2);
            c.expected = 8.0 * (0.25 * 0.25 / d2) * cos_c;
        }
        lights_run(&c);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_lights),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
