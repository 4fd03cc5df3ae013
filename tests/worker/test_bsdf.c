/*
 * test_bsdf: correctness of the worker's BSDFs (client/worker/bsdf*.c).
 *
 * - chi-square fit of bsdf_sample against bsdf_pdf for every non-delta family, several wo and
 *   roughness values (method and significance: chi2.h);
 * - bsdf_sample's f and pdf equal bsdf_eval/bsdf_pdf at the sampled direction;
 * - reciprocity of the reflective lobes, and f(wo,wi)/n_o^2 = f(wi,wo)/n_i^2 for transmission;
 * - ∫ pdf dω <= 1 by quadrature, = 1 where no sample is refused;
 * - directional albedo: Lambert = Kd, perfect conductor <= 1 within the single-scattering loss,
 *   smooth dielectric R + eta'^2 T = 1, rough dielectric <= 1; the furnace table of every
 *   family (the values the renderer's white-furnace tests compare against);
 * - delta lobes, the G-buffer albedo, the roughness remap, and degenerate input (no NaN/Inf).
 */
#include "mcs_test.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "bsdf.h"
#include "chi2.h"
#include "fresnel.h"
#include "sampling.h"

#define DEG                 ((float)(VM_PI / 180.0))
#define CHI2_SAMPLES        400000L /* per case: ~1 s for the whole table */
#define CHI2_NTHETA         32      /* cos(theta) bins over [-1, 1] */
#define CHI2_NPHI           64      /* phi bins over [0, 2 pi) */
#define CHI2_SEED           0x5EEDB5DFull
#define MAX_CASES           24
#define CONSISTENCY_SAMPLES 20000
#define RECIPROCITY_PAIRS   20000
#define RECIPROCITY_TOL     2e-3 /* relative: float half vectors of nearly opposite pairs */
#define RELATIVE_FLOOR      1e-3 /* values below this are compared absolutely (f ~ 1e-7 at TIR) */
#define ALBEDO_SAMPLES      (1u << 16) /* R3 quasi-random: error ~1/N, far below the 1 % checks */
#define QUAD_NTHETA         64         /* full-sphere quadrature grid for ∫ pdf and ∫ f cos */
#define QUAD_NPHI           128
#define QUAD_SUBCELLS       2    /* Gauss sub-cells per grid cell and dimension */
#define MASS_TOL            2e-3 /* quadrature error allowed on ∫ pdf */
#define SIGMAS              5.0  /* binomial bounds: mean ± SIGMAS standard errors */

static const struct vec3 gold_eta = {0.143f, 0.374f, 1.442f}; /* Au at 650/550/450 nm */
static const struct vec3 gold_k = {3.983f, 2.385f, 1.603f};

struct bsdf_case {
    char name[64];
    struct bsdf b;
    struct vec3 wo;
};

static struct vec3 dir_deg(float theta, float phi)
{
    return v3(sinf(theta * DEG) * cosf(phi * DEG), sinf(theta * DEG) * sinf(phi * DEG),
              cosf(theta * DEG));
}

static struct vec3 grey(float g)
{
    return v3(g, g, g);
}

/* The non-delta configurations every statistical test runs on. */
static int make_cases(struct bsdf_case *c)
{
    int n = 0;
    struct vec3 one = grey(1.0f);
#define CASE(label, theta, phi)                                                                    \
    (snprintf(c[n].name, sizeof(c[n].name), "%s wo=%g°", label, (double)(theta)),                  \
     c[n].wo = dir_deg(theta, phi), &c[n++].b)
    bsdf_init_lambert(CASE("lambert", 30.0f, 10.0f), v3(0.8f, 0.5f, 0.2f));
    bsdf_init_lambert(CASE("lambert below", 120.0f, 200.0f), v3(0.8f, 0.5f, 0.2f));
    bsdf_init_conductor(CASE("gold a=0.3", 20.0f, 30.0f), gold_eta, gold_k, 0.3f, 0.3f);
    bsdf_init_conductor(CASE("gold a=0.7", 75.0f, -60.0f), gold_eta, gold_k, 0.7f, 0.7f);
    bsdf_init_conductor(CASE("gold a=0.15/0.5", 45.0f, 30.0f), gold_eta, gold_k, 0.15f, 0.5f);
    bsdf_init_conductor(CASE("gold a=0.6/0.2 below", 110.0f, 120.0f), gold_eta, gold_k, 0.6f, 0.2f);
    bsdf_init_dielectric(CASE("glass 1.5 a=0.3 out", 30.0f, 40.0f), 1.5f, 0.3f, 0.3f, one, one);
    bsdf_init_dielectric(CASE("glass 1.5 a=0.5 in", 150.0f, 70.0f), 1.5f, 0.5f, 0.5f, one, one);
    bsdf_init_dielectric(CASE("glass 1.5 a=0.2/0.4 in TIR", 120.0f, -30.0f), 1.5f, 0.2f, 0.4f, one,
                         one);
    bsdf_init_dielectric(CASE("water 1.33 a=0.4 tinted out", 80.0f, 15.0f), 1.33f, 0.4f, 0.4f,
                         grey(0.9f), v3(0.6f, 0.8f, 1.0f));
    bsdf_init_substrate(CASE("substrate a=0.2", 30.0f, 0.0f), v3(0.7f, 0.4f, 0.2f), grey(0.04f),
                        0.2f, 0.2f);
    bsdf_init_substrate(CASE("substrate a=0.1/0.4", 70.0f, 45.0f), v3(0.3f, 0.6f, 0.2f), grey(0.3f),
                        0.1f, 0.4f);
    bsdf_init_plastic(CASE("plastic a=0.2", 40.0f, 100.0f), grey(0.5f), grey(0.5f), 0.2f);
    bsdf_init_plastic(CASE("plastic a=0.6", 80.0f, -120.0f), grey(0.25f), grey(0.25f), 0.6f);
    struct bsdf_uber_params up = {
        v3(0.64f, 0.5f, 0.3f), grey(0.3f), grey(0.0f), grey(0.0f), one, 0.25f, 0.25f, 1.5f};
    bsdf_init_uber(CASE("uber opaque a=0.25", 50.0f, 80.0f), &up);
#undef CASE
    return n;
}

/* --- closures for chi2.h -------------------------------------------------------------------- */

static bool draw_bsdf(void *ctx, struct chi2_rng *rng, struct vec3 *w)
{
    const struct bsdf_case *c = ctx;
    float u1 = chi2_rng_float(rng);
    float u2[2] = {chi2_rng_float(rng), chi2_rng_float(rng)};
    struct bsdf_sample s;
    if (!bsdf_sample(&c->b, c->wo, u1, u2, &s))
        return false;
    *w = s.wi;
    return true;
}

static double pdf_bsdf(void *ctx, struct vec3 w)
{
    const struct bsdf_case *c = ctx;
    return bsdf_pdf(&c->b, c->wo, w);
}

/* ∫ over the sphere of fn(ctx, w) dω on the quadrature grid. */
static double sphere_integral(double (*fn)(void *, double, double), void *ctx)
{
    struct chi2_domain d = {-1.0, 1.0, 0.0, 2.0 * VM_PI, QUAD_NTHETA, QUAD_NPHI, NULL, fn, ctx};
    double sum = 0.0, wx = 2.0 / QUAD_NTHETA, wy = 2.0 * VM_PI / QUAD_NPHI;
    for (int i = 0; i < QUAD_NTHETA; i++)
        for (int j = 0; j < QUAD_NPHI; j++)
            sum += chi2_integrate_cell(&d, -1.0 + i * wx, -1.0 + (i + 1) * wx, j * wy, (j + 1) * wy,
                                       QUAD_SUBCELLS);
    return sum;
}

static double quad_pdf(void *ctx, double x, double y)
{
    return pdf_bsdf(ctx, chi2_dir(x, y));
}

/*
 * ∫ f |cos| dω of the non-delta lobes, all channels at once, by the product Gauss rule of
 * sphere_integral (QUAD_NTHETA·QUAD_SUBCELLS intervals in cos theta, as many per 2pi/QUAD_NPHI).
 */
static struct vec3 quad_albedo(const struct bsdf_case *c)
{
    int nx = QUAD_NTHETA * QUAD_SUBCELLS, ny = QUAD_NPHI * QUAD_SUBCELLS;
    double hx = 2.0 / nx, hy = 2.0 * VM_PI / ny, acc[3] = {0.0, 0.0, 0.0};
    for (int i = 0; i < nx; i++)
        for (int gi = 0; gi < CHI2_GL_ORDER; gi++) {
            double x = -1.0 + (i + 0.5 + 0.5 * chi2_gl_x[gi]) * hx;
            for (int j = 0; j < ny; j++)
                for (int gj = 0; gj < CHI2_GL_ORDER; gj++) {
                    double y = (j + 0.5 + 0.5 * chi2_gl_x[gj]) * hy;
                    double w = 0.25 * chi2_gl_w[gi] * chi2_gl_w[gj] * hx * hy * fabs(x);
                    struct vec3 f = bsdf_eval(&c->b, c->wo, chi2_dir(x, y));
                    acc[0] += f.x * w;
                    acc[1] += f.y * w;
                    acc[2] += f.z * w;
                }
        }
    return v3((float)acc[0], (float)acc[1], (float)acc[2]);
}

/* --- tests ---------------------------------------------------------------------------------- */

static void test_bsdf_chi2(void **state)
{
    (void)state;
    static struct bsdf_case cases[MAX_CASES];
    int n = make_cases(cases);
    double sig = chi2_significance(n);
    printf("chi2: %ld samples, %d x %d (cos theta, phi) bins, per-test significance %.2e\n",
           CHI2_SAMPLES, CHI2_NTHETA, CHI2_NPHI, sig);
    int failures = 0;
    for (int i = 0; i < n; i++) {
        struct chi2_sphere s = {draw_bsdf, pdf_bsdf, &cases[i]};
        struct chi2_result r;
        chi2_run_sphere(&s, CHI2_NTHETA, CHI2_NPHI, CHI2_SAMPLES, CHI2_SEED + (uint64_t)i, &r);
        chi2_print(cases[i].name, &r);
        double sd = sqrt(r.accepted * (1.0 - r.accepted) / CHI2_SAMPLES);
        bool ok = !r.impossible && r.p > sig && r.pdf_mass <= 1.0 + MASS_TOL &&
                  fabs(r.pdf_mass - r.accepted) <= SIGMAS * sd + MASS_TOL;
        failures += !ok;
    }
    assert_int_equal(failures, 0);
}

static void test_bsdf_sample_matches_eval(void **state)
{
    (void)state;
    static struct bsdf_case cases[MAX_CASES];
    int n = make_cases(cases);
    struct chi2_rng rng = {CHI2_SEED};
    for (int i = 0; i < n; i++) {
        const struct bsdf_case *c = &cases[i];
        int drawn = 0;
        for (int k = 0; k < CONSISTENCY_SAMPLES; k++) {
            float u1 = chi2_rng_float(&rng);
            float u2[2] = {chi2_rng_float(&rng), chi2_rng_float(&rng)};
            struct bsdf_sample s;
            if (!bsdf_sample(&c->b, c->wo, u1, u2, &s))
                continue;
            drawn++;
            struct vec3 f = bsdf_eval(&c->b, c->wo, s.wi);
            float pdf = bsdf_pdf(&c->b, c->wo, s.wi);
            assert_false(s.flags & BSDF_SPECULAR);
            assert_true(s.pdf > 0.0f && isfinite(s.pdf));
            mcs_assert_close(s.pdf, pdf, 1e-6, pdf, c->name);
            mcs_assert_close(s.f.x, f.x, 1e-6, f.x, c->name);
            mcs_assert_close(s.f.y, f.y, 1e-6, f.y, c->name);
            mcs_assert_close(s.f.z, f.z, 1e-6, f.z, c->name);
            bool reflect = s.wi.z * c->wo.z > 0.0f;
            assert_int_equal(!!(s.flags & BSDF_REFLECTION), reflect);
            assert_int_equal(!!(s.flags & BSDF_TRANSMISSION), !reflect);
            assert_true(reflect ? s.eta == 1.0f : s.eta != 1.0f);
            assert_float_equal(v3_length(s.wi), 1.0f, 1e-4f);
        }
        assert_true(drawn > CONSISTENCY_SAMPLES / 2);
    }
}

static struct vec3 random_dir(struct chi2_rng *rng, bool upper)
{
    float u[2] = {chi2_rng_float(rng), chi2_rng_float(rng)};
    struct vec3 w = sample_uniform_sphere(u);
    return (w.z >= 0.0f) == upper ? w : v3(w.x, w.y, -w.z);
}

static void assert_rel(struct vec3 a, struct vec3 b, double tol, const char *what)
{
    double scale = fmax(fmax(fabs(a.x), fabs(b.x)),
                        fmax(fmax(fabs(a.y), fabs(b.y)), fmax(fabs(a.z), fabs(b.z))));
    scale = fmax(scale, RELATIVE_FLOOR);
    mcs_assert_close(a.x, b.x, tol, scale, what);
    mcs_assert_close(a.y, b.y, tol, scale, what);
    mcs_assert_close(a.z, b.z, tol, scale, what);
}

static void test_bsdf_reciprocity(void **state)
{
    (void)state;
    static struct bsdf_case cases[MAX_CASES];
    int n = make_cases(cases);
    struct chi2_rng rng = {CHI2_SEED ^ 1u};
    int transmissive = 0;
    for (int i = 0; i < n; i++) {
        const struct bsdf *b = &cases[i].b;
        bool glass = b->lobe[0].kind == BSDF_LOBE_DIELECTRIC;
        float eta = b->lobe[0].eta.x;
        for (int k = 0; k < RECIPROCITY_PAIRS; k++) {
            struct vec3 wo = random_dir(&rng, true), wi = random_dir(&rng, true);
            bool below = k & 1;
            if (below) { /* the reflective lobes seen from the other side */
                wo.z = -wo.z;
                wi.z = -wi.z;
            }
            assert_rel(bsdf_eval(b, wo, wi), bsdf_eval(b, wi, wo), RECIPROCITY_TOL, cases[i].name);
            if (!glass)
                continue;
            /* Transmission, radiance mode: f(wo, wi) / n_o^2 = f(wi, wo) / n_i^2. */
            struct vec3 wt = v3(wi.x, wi.y, -fabsf(wi.z)), wu = v3(wo.x, wo.y, fabsf(wo.z));
            struct vec3 f_in = bsdf_eval(b, wu, wt); /* n_o = 1, n_i = eta */
            struct vec3 f_out = v3_scale(bsdf_eval(b, wt, wu), 1.0f / (eta * eta));
            assert_rel(f_in, f_out, RECIPROCITY_TOL, cases[i].name);
            transmissive += !v3_is_black(f_in);
        }
    }
    printf("reciprocity: %d non-zero transmission pairs checked\n", transmissive);
    assert_true(transmissive > RECIPROCITY_PAIRS / 2); /* the η² relation was exercised */
}

static void test_bsdf_pdf_integral(void **state)
{
    (void)state;
    static struct bsdf_case cases[MAX_CASES];
    int n = make_cases(cases);
    for (int i = 0; i < n; i++) {
        double mass = sphere_integral(quad_pdf, &cases[i]);
        printf("∫pdf %-40s %.5f\n", cases[i].name, mass);
        assert_true(mass <= 1.0 + MASS_TOL);
        assert_true(mass > 0.5);
    }
    /* Lambert loses nothing (its samples never leave the hemisphere): ∫ pdf = 1. */
    mcs_assert_close(sphere_integral(quad_pdf, &cases[0]), 1.0, 1e-4, 1.0, "lambert ∫pdf");
}

static void test_bsdf_albedo_lambert(void **state)
{
    (void)state;
    struct bsdf_case c = {.name = "lambert", .wo = dir_deg(50.0f, 0.0f)};
    struct vec3 kd = v3(0.8f, 0.5f, 0.2f);
    bsdf_init_lambert(&c.b, kd);
    struct vec3 a = bsdf_directional_albedo(&c.b, c.wo, ALBEDO_SAMPLES);
    /* f cos / pdf = Kd for every cosine-distributed sample: exact up to float rounding. */
    assert_rel(a, kd, 1e-5, "lambert MC albedo");
    assert_rel(quad_albedo(&c), kd, 1e-4, "lambert quadrature albedo");
}

static void test_bsdf_albedo_conductor(void **state)
{
    (void)state;
    /* k -> infinity: F = 1 at every angle, so the albedo is the GGX single-scattering energy
     * E = E_{m ~ D_wo}[G2 / G1(wo)] <= 1. */
    static const float alphas[] = {0.05f, 0.2f, 0.5f, 1.0f};
    static const float thetas[] = {0.0f, 45.0f, 80.0f};
    printf("perfect-conductor albedo (MC %u samples | quadrature)\n", ALBEDO_SAMPLES);
    for (size_t t = 0; t < sizeof(thetas) / sizeof(thetas[0]); t++) {
        float prev = 1.0f + 1e-3f;
        for (size_t a = 0; a < sizeof(alphas) / sizeof(alphas[0]); a++) {
            struct bsdf_case c = {.name = "conductor", .wo = dir_deg(thetas[t], 20.0f)};
            bsdf_init_conductor(&c.b, grey(1.0f), grey(1e4f), alphas[a], alphas[a]);
            float mc = bsdf_directional_albedo(&c.b, c.wo, ALBEDO_SAMPLES).y;
            double q = quad_albedo(&c).y;
            printf("  theta %4.0f alpha %.2f  %.4f | %.4f\n", (double)thetas[t], (double)alphas[a],
                   (double)mc, q);
            assert_true(mc <= 1.0f + 1e-3f);
            assert_true(mc <= prev); /* rougher loses more to masking */
            /* quadrature resolves alpha >= 0.2 lobes; the narrow one is MC-only */
            if (alphas[a] >= 0.2f)
                mcs_assert_close(mc, q, 0.01, 1.0, "conductor MC vs quadrature");
            prev = mc;
        }
    }
    /* The single-scattering loss is negligible for a smooth-ish lobe and grows with alpha and
     * towards grazing; it stays well under half even for alpha = 1 at 80°. */
    struct bsdf b;
    bsdf_init_conductor(&b, grey(1.0f), grey(1e4f), 0.05f, 0.05f);
    assert_true(bsdf_directional_albedo(&b, dir_deg(45.0f, 0.0f), ALBEDO_SAMPLES).x > 0.98f);
    bsdf_init_conductor(&b, grey(1.0f), grey(1e4f), 1.0f, 1.0f);
    assert_true(bsdf_directional_albedo(&b, dir_deg(80.0f, 0.0f), ALBEDO_SAMPLES).x > 0.5f);
    /*
     * Closed form at alpha = 1, normal incidence: D = 1/pi, half vectors beyond 45° reflect
     * below the horizon, G2 = 1 / (1 + Lambda(wi)) with Lambda = (1/cos(2 theta_h) - 1) / 2, so
     * E = 2 ∫_0^{pi/4} tan(t) cos(2t) dt = 1 - ln 2 = 0.30685.
     */
    mcs_assert_close(bsdf_directional_albedo(&b, v3(0.0f, 0.0f, 1.0f), ALBEDO_SAMPLES).x,
                     1.0 - log(2.0), 1e-3, 1.0, "GGX alpha=1 normal-incidence energy");
    /* Smooth perfect conductor: a delta of weight F = 1. */
    bsdf_init_conductor(&b, grey(1.0f), grey(1e4f), 0.0f, 0.0f);
    assert_true(bsdf_is_delta(&b));
    assert_float_equal(bsdf_directional_albedo(&b, dir_deg(60.0f, 0.0f), 64).x, 1.0f, 1e-3f);
}

/* Sum over n samples of f |cos| / pdf, transmission weighted by eta'^2 (energy, not radiance);
 * *refl counts the reflected ones. */
static double energy(const struct bsdf *b, struct vec3 wo, int n, int *refl)
{
    struct chi2_rng rng = {CHI2_SEED ^ 2u};
    double sum = 0.0;
    *refl = 0;
    for (int k = 0; k < n; k++) {
        float u1 = chi2_rng_float(&rng);
        float u2[2] = {chi2_rng_float(&rng), chi2_rng_float(&rng)};
        struct bsdf_sample s;
        if (!bsdf_sample(b, wo, u1, u2, &s))
            continue;
        double w = s.f.y * fabs(s.wi.z) / s.pdf;
        if (s.flags & BSDF_TRANSMISSION)
            w *= (double)s.eta * s.eta;
        else
            (*refl)++;
        sum += w;
    }
    return sum / n;
}

static void test_bsdf_dielectric_smooth_energy(void **state)
{
    (void)state;
    static const float etas[] = {1.33f, 1.5f, 2.4f};
    static const float cosines[] = {1.0f, 0.7f, 0.3f, 0.05f, -1.0f, -0.9f, -0.5f, -0.05f};
    const int n = 100000;
    for (size_t e = 0; e < sizeof(etas) / sizeof(etas[0]); e++)
        for (size_t k = 0; k < sizeof(cosines) / sizeof(cosines[0]); k++) {
            struct bsdf b;
            bsdf_init_dielectric(&b, etas[e], 0.0f, 0.0f, grey(1.0f), grey(1.0f));
            assert_true(bsdf_is_delta(&b));
            float c = cosines[k], s = sqrtf(1.0f - c * c);
            struct vec3 wo = v3(s, 0.0f, c);
            int refl;
            double en = energy(&b, wo, n, &refl);
            mcs_assert_close(en, 1.0, 1e-5, 1.0, "smooth dielectric R + eta^2 T");
            double F = fresnel_dielectric(c, etas[e]);
            double sd = sqrt(F * (1.0 - F) / n);
            mcs_assert_close((double)refl / n, F, SIGMAS * sd + 1e-9, 1.0, "reflected fraction");
            /* In radiance units the transmitted part is (1 - F) / eta'^2. */
            double ep = c > 0.0f ? etas[e] : 1.0 / etas[e];
            double radiance = F + (1.0 - F) / (ep * ep);
            float mc = bsdf_directional_albedo(&b, wo, (uint32_t)n).y;
            mcs_assert_close(mc, radiance, 0.01, 1.0, "smooth dielectric radiance albedo");
        }
}

static void test_bsdf_dielectric_rough_energy(void **state)
{
    (void)state;
    static const float alphas[] = {0.05f, 0.3f, 0.7f};
    static const float thetas[] = {10.0f, 60.0f, 85.0f, 170.0f, 135.0f};
    printf("rough glass 1.5: energy R + eta^2 T (reflected fraction)\n");
    for (size_t a = 0; a < sizeof(alphas) / sizeof(alphas[0]); a++)
        for (size_t t = 0; t < sizeof(thetas) / sizeof(thetas[0]); t++) {
            struct bsdf b;
            bsdf_init_dielectric(&b, 1.5f, alphas[a], alphas[a], grey(1.0f), grey(1.0f));
            int refl;
            const int n = 200000;
            double en = energy(&b, dir_deg(thetas[t], 0.0f), n, &refl);
            printf("  alpha %.2f theta %5.1f  %.4f (%.3f)\n", (double)alphas[a], (double)thetas[t],
                   en, (double)refl / n);
            /* each sample weighs G2/G1 <= 1 (see bsdf_dielectric.c), so the mean is <= 1 */
            assert_true(en <= 1.0 + 1e-4);
            if (alphas[a] <= 0.05f && fabsf(thetas[t] - 90.0f) >= 30.0f) /* not grazing */
                assert_true(en > 0.98);
            assert_true(en > 0.5);
        }
}

static void test_bsdf_furnace_table(void **state)
{
    (void)state;
    /* The white-furnace values the renderer's furnace tests compare against. */
    static struct bsdf_case cases[MAX_CASES];
    int n = make_cases(cases);
    printf("directional albedo (bsdf_directional_albedo, %u samples) at the case's wo\n",
           ALBEDO_SAMPLES);
    for (int i = 0; i < n; i++) {
        struct vec3 a = bsdf_directional_albedo(&cases[i].b, cases[i].wo, ALBEDO_SAMPLES);
        struct vec3 q = quad_albedo(&cases[i]);
        printf("  %-40s %.4f %.4f %.4f | quadrature %.4f %.4f %.4f\n", cases[i].name, (double)a.x,
               (double)a.y, (double)a.z, (double)q.x, (double)q.y, (double)q.z);
        /* Radiance-mode transmission out of a denser medium exceeds 1 (the 1/eta'^2 factor);
         * everything else conserves energy. */
        bool into_air = cases[i].b.lobe[0].kind == BSDF_LOBE_DIELECTRIC && cases[i].wo.z < 0.0f;
        assert_true(into_air || v3_max_component(a) <= 1.0f + 1e-3f);
        /* two independent integrations of the same f (MC via sample/pdf, quadrature via eval) */
        assert_rel(a, q, 0.01, cases[i].name);
    }
}

static void test_bsdf_delta_lobes(void **state)
{
    (void)state;
    struct bsdf b;
    struct bsdf_sample s;
    struct vec3 wo = dir_deg(35.0f, 60.0f);
    const float u2[2] = {0.3f, 0.7f};
    bsdf_init_mirror(&b, v3(0.9f, 0.8f, 0.7f));
    assert_true(bsdf_is_delta(&b));
    assert_true(v3_is_black(bsdf_eval(&b, wo, v3(-wo.x, -wo.y, wo.z))));
    assert_float_equal(bsdf_pdf(&b, wo, v3(-wo.x, -wo.y, wo.z)), 0.0f, 0.0f);
    assert_true(bsdf_sample(&b, wo, 0.5f, u2, &s));
    assert_true((s.flags & BSDF_SPECULAR) && (s.flags & BSDF_REFLECTION));
    assert_float_equal(s.wi.x, -wo.x, 1e-6f);
    assert_float_equal(s.wi.z, wo.z, 1e-6f);
    assert_float_equal(s.f.x * fabsf(s.wi.z) / s.pdf, 0.9f, 1e-5f);
    /* Uber with half opacity: a pass-through delta plus a diffuse lobe; not all-delta. */
    struct bsdf_uber_params up = {grey(0.8f), grey(0.0f), grey(0.0f), grey(0.0f),
                                  grey(0.5f), 0.1f,       0.1f,       1.5f};
    bsdf_init_uber(&b, &up);
    assert_false(bsdf_is_delta(&b));
    int through = 0;
    for (int k = 0; k < 1000; k++) {
        float v[2] = {(k % 31 + 0.5f) / 31.0f, (k % 17 + 0.5f) / 17.0f};
        assert_true(bsdf_sample(&b, wo, (k + 0.5f) / 1000.0f, v, &s));
        if (s.flags & BSDF_SPECULAR) {
            through++;
            assert_true(s.flags & BSDF_TRANSMISSION);
            assert_float_equal(s.wi.z, -wo.z, 1e-6f);
            assert_float_equal(s.eta, 1.0f, 0.0f);
            /* (1 - opacity) / pick probability = 0.5 / (0.5 / 0.9) */
            assert_float_equal(s.f.x * fabsf(s.wi.z) / s.pdf, 0.9f, 1e-5f);
        }
    }
    /* pick weights 0.5 (see-through) : 0.4 (0.5 opacity x Kd 0.8) */
    mcs_assert_close(through, 1000 * 0.5 / 0.9, 2.0, 1.0, "pass-through pick rate");
}

static void test_bsdf_gbuffer_albedo(void **state)
{
    (void)state;
    struct bsdf b;
    struct vec3 wo = dir_deg(40.0f, 0.0f), kd = v3(0.7f, 0.2f, 0.1f);
    float c = wo.z;
    bsdf_init_lambert(&b, kd);
    assert_rel(bsdf_albedo(&b, wo), kd, 1e-6, "matte albedo = Kd");
    bsdf_init_mirror(&b, grey(0.9f));
    assert_rel(bsdf_albedo(&b, wo), grey(0.9f), 1e-6, "mirror albedo = Kr");
    bsdf_init_dielectric(&b, 1.5f, 0.0f, 0.0f, grey(1.0f), grey(1.0f));
    assert_rel(bsdf_albedo(&b, wo), grey(1.0f), 1e-6, "glass albedo = 1");
    assert_rel(bsdf_albedo(&b, v3_neg(wo)), grey(1.0f), 1e-6, "glass albedo inside = 1");
    bsdf_init_conductor(&b, gold_eta, gold_k, 0.2f, 0.2f);
    assert_rel(bsdf_albedo(&b, wo), fresnel_conductor_rgb(c, gold_eta, gold_k), 1e-6,
               "metal albedo = F(cos)");
    bsdf_init_plastic(&b, kd, grey(0.5f), 0.1f);
    float F = fresnel_dielectric(c, 1.5f);
    assert_rel(bsdf_albedo(&b, wo), v3_add(kd, grey(0.5f * F)), 1e-6, "plastic albedo");
    /* caustic-glass's uber: index 1 makes the coat vanish, leaving Kd 0.64 */
    struct bsdf_uber_params up = {grey(0.64f), grey(0.1f), grey(0.0f), grey(0.0f),
                                  grey(1.0f),  0.14f,      0.14f,      1.0f};
    bsdf_init_uber(&b, &up);
    assert_int_equal(b.nlobes, 1);
    assert_rel(bsdf_albedo(&b, wo), grey(0.64f), 1e-6, "uber albedo");
    bsdf_init_plastic(&b, grey(1.0f), grey(1.0f), 0.1f);
    assert_true(v3_max_component(bsdf_albedo(&b, v3(0.0f, 0.0f, 1.0f))) <= 1.0f); /* clamped */
    bsdf_init_substrate(&b, kd, grey(0.04f), 0.2f, 0.2f);
    struct vec3 a = bsdf_albedo(&b, wo);
    assert_true(a.x > 0.6f && a.x < 0.8f);
}

static void test_bsdf_roughness_remap(void **state)
{
    (void)state;
    /* pbrt-v3 RoughnessToAlpha, evaluated here in double: 0.1 -> 0.46176 */
    double x = log(0.1);
    double want = 1.62142 + x * (0.819955 + x * (0.1734 + x * (0.0171201 + x * 0.000640711)));
    mcs_assert_close(bsdf_roughness_to_alpha(0.1f), want, 1e-5, 1.0, "remap(0.1)");
    mcs_assert_close(want, 0.46176, 1e-4, 1.0, "remap(0.1) reference");
    float prev = 0.0f;
    for (float r = 0.001f; r < 1.0f; r *= 1.5f) {
        float a = bsdf_roughness_to_alpha(r);
        assert_true(a > prev);
        prev = a;
    }
    assert_float_equal(bsdf_roughness_to_alpha(0.0f), bsdf_roughness_to_alpha(1e-3f), 0.0f);
    assert_float_equal(bsdf_roughness_to_alpha(-1.0f), 0.0f, 0.0f);
    assert_float_equal(bsdf_roughness_to_alpha(NAN), 0.0f, 0.0f);
}

static void assert_finite_result(const struct bsdf *b, struct vec3 wo, struct vec3 wi)
{
    struct vec3 f = bsdf_eval(b, wo, wi);
    float p = bsdf_pdf(b, wo, wi);
    assert_true(isfinite(f.x) && isfinite(f.y) && isfinite(f.z) && f.x >= 0.0f);
    assert_true(isfinite(p) && p >= 0.0f);
    struct bsdf_sample s;
    static const float u[4][2] = {{0.0f, 0.0f}, {0.5f, 0.5f}, {0.999999f, 0.25f}, {0.1f, 0.9f}};
    for (int k = 0; k < 4; k++) {
        bool ok = bsdf_sample(b, wo, u[k][1], u[k], &s);
        assert_true(isfinite(s.f.x) && isfinite(s.pdf) && isfinite(s.wi.z));
        assert_true(ok ? s.pdf > 0.0f : (s.pdf == 0.0f && v3_is_black(s.f)));
    }
    struct vec3 a = bsdf_albedo(b, wo);
    assert_true(a.x >= 0.0f && a.x <= 1.0f && isfinite(a.y));
}

static void test_bsdf_degenerate(void **state)
{
    (void)state;
    struct bsdf bs[10];
    bsdf_init_lambert(&bs[0], v3(NAN, 2.0f, -1.0f));
    bsdf_init_conductor(&bs[1], v3(0.0f, NAN, INFINITY), v3(-1.0f, NAN, INFINITY), NAN, 0.0f);
    bsdf_init_conductor(&bs[2], gold_eta, gold_k, 1e-9f, 0.5f);
    bsdf_init_dielectric(&bs[3], 0.0f, 0.3f, 0.3f, grey(1.0f), grey(1.0f));
    bsdf_init_dielectric(&bs[4], 1.5f, 1e-4f, 1e-4f, grey(1.0f), grey(1.0f));
    bsdf_init_dielectric(&bs[5], 1.0001f, 0.01f, INFINITY, grey(1.0f), grey(1.0f));
    bsdf_init_substrate(&bs[6], grey(1.0f), grey(1.0f), 0.0f, 0.0f);
    bsdf_init_plastic(&bs[7], grey(0.0f), grey(0.0f), 0.1f); /* black: no lobe */
    bsdf_init_mirror(&bs[8], grey(1.0f));
    struct bsdf_uber_params up = {grey(1.0f), grey(1.0f), grey(1.0f), grey(1.0f),
                                  grey(0.3f), 0.0f,       1.0f,       1.7f};
    bsdf_init_uber(&bs[9], &up);
    assert_int_equal(bs[7].nlobes, 0);
    const struct vec3 dirs[] = {v3(0.0f, 0.0f, 1.0f),   v3(1.0f, 0.0f, 0.0f),
                                v3(0.0f, 0.0f, -1.0f),  v3(1.0f, 0.0f, 1e-9f),
                                v3(0.6f, 0.0f, -1e-7f), v3(0.0f, 0.0f, 0.0f),
                                v3(NAN, 0.0f, 1.0f),    v3(INFINITY, 0.0f, 0.0f),
                                dir_deg(89.999f, 0.0f), dir_deg(90.001f, 180.0f)};
    size_t nd = sizeof(dirs) / sizeof(dirs[0]);
    for (size_t i = 0; i < sizeof(bs) / sizeof(bs[0]); i++)
        for (size_t a = 0; a < nd; a++) {
            for (size_t c = 0; c < nd; c++)
                assert_finite_result(&bs[i], dirs[a], dirs[c]);
            assert_finite_result(&bs[i], dirs[a], v3_neg(dirs[a]));
            assert_finite_result(&bs[i], dirs[a], v3(-dirs[a].x, -dirs[a].y, dirs[a].z));
        }
    struct bsdf_sample s;
    assert_false(bsdf_sample(&bs[7], v3(0.0f, 0.0f, 1.0f), 0.5f, (float[2]){0.5f, 0.5f}, &s));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_bsdf_chi2),
        cmocka_unit_test(test_bsdf_sample_matches_eval),
        cmocka_unit_test(test_bsdf_reciprocity),
        cmocka_unit_test(test_bsdf_pdf_integral),
        cmocka_unit_test(test_bsdf_albedo_lambert),
        cmocka_unit_test(test_bsdf_albedo_conductor),
        cmocka_unit_test(test_bsdf_dielectric_smooth_energy),
        cmocka_unit_test(test_bsdf_dielectric_rough_energy),
        cmocka_unit_test(test_bsdf_furnace_table),
        cmocka_unit_test(test_bsdf_delta_lobes),
        cmocka_unit_test(test_bsdf_gbuffer_albedo),
        cmocka_unit_test(test_bsdf_roughness_remap),
        cmocka_unit_test(test_bsdf_degenerate),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
