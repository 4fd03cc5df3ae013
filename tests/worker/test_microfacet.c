/*
 * test_microfacet: the GGX distribution, Smith masking and visible-normal sampling
 * (client/worker/microfacet.c), and the Fresnel formulas (client/worker/fresnel.c).
 *
 * - normalisation: ∫ D(m) cos(theta_m) dm = 1 and ∫ D_wo(m) dm = 1 (the latter ties Lambda to D:
 *   it holds only with the Smith G1 that matches the distribution; Heitz 2014 eq. 38);
 * - chi-square fit of microfacet_sample_visible against microfacet_pdf_visible (chi2.h);
 * - Lambda against the closed form, G2 symmetric and between G1·G1 and min(G1);
 * - Fresnel: normal incidence, Snell, total internal reflection, the reciprocity of a refracted
 *   pair, and the conductor formula's limits (k = 0 -> dielectric; k -> inf -> 1).
 */
#include "mcs_test.h"

#include <math.h>
#include <stdio.h>

#include "chi2.h"
#include "fresnel.h"
#include "microfacet.h"

#define DEG       ((float)(VM_PI / 180.0))
#define SAMPLES   400000L
#define SEED      0x3F1CE7ull
#define NTHETA    32
#define NPHI      64
#define QUAD_N    256 /* cos theta intervals of the normalisation quadrature (hemisphere) */
#define QUAD_NPHI 128
#define NORM_TOL  2e-3 /* quadrature error allowed on the normalisation integrals */

struct vndf_case {
    const char *name;
    struct microfacet md;
    struct vec3 wo;
};

static struct vec3 dir_deg(float theta, float phi)
{
    return v3(sinf(theta * DEG) * cosf(phi * DEG), sinf(theta * DEG) * sinf(phi * DEG),
              cosf(theta * DEG));
}

static int make_cases(struct vndf_case *c)
{
    int n = 0;
    c[n++] = (struct vndf_case){"a=0.3 wo=0°", microfacet_init(0.3f, 0.3f), dir_deg(0, 0)};
    c[n++] = (struct vndf_case){"a=0.5 wo=60°", microfacet_init(0.5f, 0.5f), dir_deg(60, 20)};
    c[n++] = (struct vndf_case){"a=0.8 wo=85°", microfacet_init(0.8f, 0.8f), dir_deg(85, -50)};
    c[n++] = (struct vndf_case){"a=0.2/0.6 wo=45°", microfacet_init(0.2f, 0.6f), dir_deg(45, 30)};
    c[n++] = (struct vndf_case){"a=0.7/0.25 wo=140° (below)", microfacet_init(0.7f, 0.25f),
                                dir_deg(140, 100)};
    return n;
}

static bool draw_vndf(void *ctx, struct chi2_rng *rng, struct vec3 *w)
{
    const struct vndf_case *c = ctx;
    float u[2] = {chi2_rng_float(rng), chi2_rng_float(rng)};
    *w = microfacet_sample_visible(&c->md, c->wo, u);
    return w->z > 0.0f;
}

static double pdf_vndf(void *ctx, struct vec3 m)
{
    const struct vndf_case *c = ctx;
    return microfacet_pdf_visible(&c->md, c->wo, m);
}

/* ∫ over the upper hemisphere of fn(m) dm (product Gauss rule in cos theta, phi). */
static double hemisphere_integral(double (*fn)(const struct vndf_case *, struct vec3),
                                  const struct vndf_case *c)
{
    double hx = 1.0 / QUAD_N, hy = 2.0 * VM_PI / QUAD_NPHI, sum = 0.0;
    for (int i = 0; i < QUAD_N; i++)
        for (int gi = 0; gi < CHI2_GL_ORDER; gi++) {
            double x = (i + 0.5 + 0.5 * chi2_gl_x[gi]) * hx;
            for (int j = 0; j < QUAD_NPHI; j++)
                for (int gj = 0; gj < CHI2_GL_ORDER; gj++) {
                    double y = (j + 0.5 + 0.5 * chi2_gl_x[gj]) * hy;
                    sum += 0.25 * chi2_gl_w[gi] * chi2_gl_w[gj] * hx * hy * fn(c, chi2_dir(x, y));
                }
        }
    return sum;
}

static double d_cos(const struct vndf_case *c, struct vec3 m)
{
    return microfacet_d(&c->md, m) * m.z;
}

static double d_visible(const struct vndf_case *c, struct vec3 m)
{
    return microfacet_pdf_visible(&c->md, c->wo, m);
}

static void test_microfacet_normalisation(void **state)
{
    (void)state;
    struct vndf_case cases[8];
    int n = make_cases(cases);
    for (int i = 0; i < n; i++) {
        double a = hemisphere_integral(d_cos, &cases[i]);
        double b = hemisphere_integral(d_visible, &cases[i]);
        printf("%-28s ∫D cos = %.5f  ∫D_wo = %.5f\n", cases[i].name, a, b);
        mcs_assert_close(a, 1.0, NORM_TOL, 1.0, "∫ D(m) cos theta_m dm");
        mcs_assert_close(b, 1.0, NORM_TOL, 1.0, "∫ D_wo(m) dm");
    }
}

static void test_microfacet_vndf_chi2(void **state)
{
    (void)state;
    struct vndf_case cases[8];
    int n = make_cases(cases);
    double sig = chi2_significance(n);
    for (int i = 0; i < n; i++) {
        struct chi2_sphere s = {draw_vndf, pdf_vndf, &cases[i]};
        struct chi2_result r;
        chi2_run_sphere(&s, NTHETA, NPHI, SAMPLES, SEED + (uint64_t)i, &r);
        chi2_print(cases[i].name, &r);
        assert_false(r.impossible);
        assert_true(r.p > sig);
        mcs_assert_close(r.pdf_mass, 1.0, NORM_TOL, 1.0, "VNDF mass");
    }
}

static void test_microfacet_masking(void **state)
{
    (void)state;
    struct microfacet md = microfacet_init(0.4f, 0.4f);
    for (float th = 0.0f; th < 89.0f; th += 7.0f) {
        double t = tan(th * DEG), want = 0.5 * (-1.0 + sqrt(1.0 + 0.16 * t * t));
        mcs_assert_close(microfacet_lambda(&md, dir_deg(th, 33.0f)), want, 1e-5, 1.0, "Lambda");
    }
    assert_float_equal(microfacet_g1(&md, v3(0.0f, 0.0f, 1.0f)), 1.0f, 0.0f);
    assert_float_equal(microfacet_g1(&md, v3(1.0f, 0.0f, 0.0f)), 0.0f, 1e-30f);
    struct microfacet an = microfacet_init(0.15f, 0.9f);
    struct chi2_rng rng = {SEED};
    for (int k = 0; k < 10000; k++) {
        struct vec3 wo = dir_deg(89.0f * chi2_rng_float(&rng), 360.0f * chi2_rng_float(&rng));
        struct vec3 wi = dir_deg(89.0f * chi2_rng_float(&rng), 360.0f * chi2_rng_float(&rng));
        float g = microfacet_g(&an, wo, wi), g1o = microfacet_g1(&an, wo),
              g1i = microfacet_g1(&an, wi);
        assert_float_equal(g, microfacet_g(&an, wi, wo), 1e-7f);
        assert_true(g <= fminf(g1o, g1i) + 1e-6f);
        assert_true(g >= g1o * g1i - 1e-6f); /* height-correlated >= uncorrelated */
    }
    /* anisotropy: the x-stretched lobe masks more along x */
    assert_true(microfacet_lambda(&an, dir_deg(70, 90)) > microfacet_lambda(&an, dir_deg(70, 0)));
    assert_true(microfacet_is_smooth(0.0f, 0.0f));
    assert_true(microfacet_is_smooth(NAN, NAN));
    assert_false(microfacet_is_smooth(MICROFACET_ALPHA_MIN, 0.0f));
    assert_float_equal(microfacet_d(&md, v3(0.0f, 0.0f, -1.0f)), 0.0f, 0.0f);
    float u[2] = {0.5f, 0.5f};
    assert_true(microfacet_sample_visible(&md, v3(1.0f, 0.0f, 0.0f), u).z >= 0.0f);
}

static void test_fresnel_dielectric(void **state)
{
    (void)state;
    const float eta = 1.5f;
    mcs_assert_close(fresnel_dielectric(1.0f, eta), 0.04, 1e-6, 1.0, "F(0°)");
    mcs_assert_close(fresnel_dielectric(-1.0f, eta), 0.04, 1e-6, 1.0, "F(0°) inside");
    assert_float_equal(fresnel_dielectric(0.0f, eta), 1.0f, 1e-6f);
    assert_float_equal(fresnel_dielectric(0.5f, 1.0f), 0.0f, 1e-7f);
    assert_float_equal(fresnel_dielectric(0.5f, NAN), 0.0f, 1e-7f);
    /* Brewster: r_parallel = 0 at tan(theta_B) = eta */
    double tb = atan(eta), rs = (cos(tb) - eta * cos(asin(sin(tb) / eta))) /
                                (cos(tb) + eta * cos(asin(sin(tb) / eta)));
    mcs_assert_close(fresnel_dielectric((float)cos(tb), eta), 0.5 * rs * rs, 1e-5, 1.0, "Brewster");
    for (float th = 1.0f; th < 89.0f; th += 4.0f) {
        float ci = cosf(th * DEG), ct = fresnel_cos_transmitted(ci, eta);
        /* Snell */
        mcs_assert_close(sqrt(1.0 - ct * ct), sinf(th * DEG) / eta, 1e-5, 1.0, "Snell");
        /* the refracted pair reflects alike from both sides */
        mcs_assert_close(fresnel_dielectric(-ct, eta), fresnel_dielectric(ci, eta), 1e-5, 1.0,
                         "F reciprocity");
        /* inside beyond the critical angle: total internal reflection */
        float crit = asinf(1.0f / eta) / DEG;
        if (th > crit + 0.1f) {
            assert_float_equal(fresnel_dielectric(-ci, eta), 1.0f, 0.0f);
            assert_float_equal(fresnel_cos_transmitted(-ci, eta), -1.0f, 0.0f);
        }
    }
}

static void test_fresnel_conductor(void **state)
{
    (void)state;
    /* normal incidence: ((n-1)^2 + k^2) / ((n+1)^2 + k^2) */
    const float n = 0.2f, k = 3.9f;
    double r0 = ((n - 1) * (n - 1) + k * k) / ((n + 1) * (n + 1) + k * k);
    mcs_assert_close(fresnel_conductor(1.0f, n, k), r0, 1e-6, 1.0, "conductor F(0°)");
    assert_float_equal(fresnel_conductor(0.0f, n, k), 1.0f, 1e-6f);
    for (float th = 0.0f; th < 90.0f; th += 5.0f) {
        float c = cosf(th * DEG);
        /* k = 0 is a dielectric */
        mcs_assert_close(fresnel_conductor(c, 1.5f, 0.0f), fresnel_dielectric(c, 1.5f), 1e-5, 1.0,
                         "conductor k = 0");
        mcs_assert_close(fresnel_conductor(c, 2.4f, 0.0f), fresnel_dielectric(c, 2.4f), 1e-5, 1.0,
                         "conductor k = 0");
        /* k -> infinity is a perfect mirror */
        assert_true(fresnel_conductor(c, 1.0f, 1e4f) > 0.9999f);
        float f = fresnel_conductor(c, n, k);
        assert_true(f >= 0.0f && f <= 1.0f);
    }
    /* Gold-like: rises monotonically towards grazing after the dip of r_p is done */
    assert_true(fresnel_conductor(cosf(89.0f * DEG), 0.143f, 3.983f) >
                fresnel_conductor(1.0f, 0.143f, 3.983f));
    struct vec3 s = fresnel_schlick_rgb(1.0f, v3(0.04f, 0.5f, 1.0f));
    assert_float_equal(s.x, 0.04f, 1e-7f);
    assert_float_equal(fresnel_schlick_rgb(0.0f, v3(0.04f, 0.5f, 1.0f)).x, 1.0f, 1e-7f);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_microfacet_normalisation),
        cmocka_unit_test(test_microfacet_vndf_chi2),
        cmocka_unit_test(test_microfacet_masking),
        cmocka_unit_test(test_fresnel_dielectric),
        cmocka_unit_test(test_fresnel_conductor),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
