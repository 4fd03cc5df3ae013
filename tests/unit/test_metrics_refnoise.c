/*
 * test_metrics_refnoise: the error less the reference's own noise (mcs_metrics_*_refvar)
 * against a long-double evaluation of its definition on extreme inputs (huge and tiny values,
 * zero variance, invalid variances), with downsampled references, and a Monte Carlo check:
 * a synthetic truth with Gaussian noise of known variance in the test image and in the
 * reference, where the corrected relMSE must land on the test image's true relMSE while the
 * plain one is off by the reference's own; reading a reference's variances from a statistics
 * EXR, and `mcstat metrics` with such a reference and with a plain RGB one.
 */
#include "mcs_test.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "mcs_exr.h"
#include "mcs_exr_schema.h"
#include "mcs_frame.h"
#include "mcs_metrics.h"

#define NCH    MCS_METRICS_CHANNELS
#define EPS_L  0.01L /* MCS_METRICS_RELMSE_EPS in long double */
#define LD_TOL 1e-14 /* relative to the sum of |terms|: the double pass against long double */

/* The reference-noise figures by their definition, with the scale of their terms (Σ |term|
 * / N), against which a double evaluation's rounding is judged. */
struct ld_figures {
    long double mse_less, rel_less, ref_mse, ref_rel;
    long double mse_less_abs, rel_less_abs;
};

/* The definitions of mcs_metrics.h term by term in long double; ref pixels are finite here,
 * a variance pixel with any channel NaN or negative enters as 0 (the contract). */
static void reference_ld(const float *x, const float *r, const float *v, size_t np,
                         struct ld_figures *o)
{
    /* plain long-double sums: ≤ 10⁴ terms here, so their rounding (~1e-19 each) stays far
     * below the tolerance without test_metrics' compensated 12-million-term sums */
    long double a = 0, b = 0, c = 0, d = 0, aa = 0, ba = 0;
    for (size_t i = 0; i < np; i++) {
        int ok = 1;
        for (int ch = 0; ch < NCH; ch++)
            ok &= isfinite(v[ch * np + i]) && v[ch * np + i] >= 0.0f;
        for (int ch = 0; ch < NCH; ch++) {
            const size_t k = ch * np + i;
            const long double diff = (long double)x[k] - r[k];
            const long double var = ok ? (long double)v[k] : 0.0L;
            const long double den = (long double)r[k] * r[k] + EPS_L;
            a += diff * diff - var;
            b += (diff * diff - var) / den;
            c += var;
            d += var / den;
            aa += diff * diff + var;
            ba += (diff * diff + var) / den;
        }
    }
    const long double n = (long double)(np * NCH);
    *o = (struct ld_figures){a / n, b / n, c / n, d / n, aa / n, ba / n};
}

static void assert_matches_ld(const float *x, const float *r, const float *v, size_t np,
                              const struct mcs_metrics *m)
{
    struct ld_figures e;
    reference_ld(x, r, v, np, &e);
    mcs_assert_close(m->mse_less_ref, (double)e.mse_less, LD_TOL, (double)e.mse_less_abs,
                     "MSE less the reference's noise");
    mcs_assert_close(m->relmse_less_ref, (double)e.rel_less, LD_TOL, (double)e.rel_less_abs,
                     "relMSE less the reference's noise");
    mcs_assert_close(m->ref_mse, (double)e.ref_mse, LD_TOL, (double)e.ref_mse, "reference MSE");
    mcs_assert_close(m->ref_relmse, (double)e.ref_rel, LD_TOL, (double)e.ref_rel,
                     "reference relMSE");
}

static float *planes(size_t np)
{
    float *p = calloc(np * NCH, sizeof *p);
    assert_non_null(p);
    return p;
}

/* An image whose magnitudes span `decades` around 10^centre, its reference and variance. */
static void fill_extreme(struct mcs_test_rng *g, double centre, double decades, float *x, float *r,
                         float *v, size_t n)
{
    for (size_t k = 0; k < n; k++) {
        const double mag = pow(10.0, centre + decades * (mcs_test_rng_uniform(g) - 0.5));
        r[k] = (float)mag;
        x[k] = (float)(mag * (1.0 + 0.2 * (mcs_test_rng_uniform(g) - 0.5)));
        v[k] = (float)(mag * mag * 0.01 * mcs_test_rng_uniform(g));
    }
}

/* Huge (1e10-1e18, variances to 1e34), tiny (1e-18-1e-10, variances down to float
 * subnormals) and mixed magnitudes: every figure as the long-double sums. */
static void test_long_double_extremes(void **state)
{
    (void)state;
    static const double centres[] = {14.0, -14.0, 0.0};
    const size_t np = 64 * 48;
    float *x = planes(np), *r = planes(np), *v = planes(np);
    struct mcs_test_rng g = {0x5eed1234u};
    for (size_t c = 0; c < sizeof centres / sizeof centres[0]; c++) {
        fill_extreme(&g, centres[c], 8.0, x, r, v, np * NCH);
        print_message("magnitudes around 1e%+.0f\n", centres[c]);
        struct mcs_metrics m;
        assert_int_equal(mcs_metrics_compute_refvar(x, r, v, 64, 48, &m), MCS_OK);
        assert_matches_ld(x, r, v, np, &m);
        assert_true(isfinite(m.relmse_less_ref) && isfinite(m.mse_less_ref));
        assert_int_equal(m.ref_var_invalid, 0);
    }
    free(x);
    free(r);
    free(v);
}

/* A zero variance changes nothing: the corrected figures are the plain ones, bit for bit, and
 * the reference's own are 0. NULL (unknown) gives NaN, and the plain figures unchanged. */
static void test_zero_and_unknown_variance(void **state)
{
    (void)state;
    const size_t np = 40 * 30;
    float *x = planes(np), *r = planes(np), *v = planes(np);
    struct mcs_test_rng g = {77};
    fill_extreme(&g, 0.0, 6.0, x, r, v, np * NCH);
    memset(v, 0, np * NCH * sizeof *v);
    struct mcs_metrics m, plain, unknown;
    assert_int_equal(mcs_metrics_compute_refvar(x, r, v, 40, 30, &m), MCS_OK);
    assert_int_equal(mcs_metrics_compute(x, r, 40, 30, &plain), MCS_OK);
    assert_int_equal(mcs_metrics_compute_refvar(x, r, NULL, 40, 30, &unknown), MCS_OK);
    assert_true(m.relmse_less_ref == plain.relmse && m.mse_less_ref == plain.mse);
    assert_true(m.ref_relmse == 0.0 && m.ref_mse == 0.0);
    assert_true(isnan(plain.relmse_less_ref) && isnan(unknown.relmse_less_ref));
    assert_true(isnan(unknown.mse_less_ref) && isnan(unknown.ref_relmse));
    assert_true(unknown.relmse == plain.relmse && unknown.mse == plain.mse);
    free(x);
    free(r);
    free(v);
}

/* NaN, Inf and negative variances: the pixel's three variances enter as 0, counted; a
 * non-finite reference pixel enters as 0 with variance 0, not counted as a bad variance. */
static void test_invalid_variance(void **state)
{
    (void)state;
    enum { W = 8, H = 4, NP = W * H };
    float *x = planes(NP), *r = planes(NP), *v = planes(NP);
    struct mcs_test_rng g = {4242};
    fill_extreme(&g, 0.0, 2.0, x, r, v, (size_t)NP * NCH);
    v[0 * NP + 3] = NAN;      /* pixel 3, R */
    v[1 * NP + 5] = INFINITY; /* pixel 5, G */
    v[2 * NP + 7] = -1.0f;    /* pixel 7, B */
    r[0 * NP + 9] = NAN;      /* pixel 9: a non-finite reference pixel */
    v[1 * NP + 9] = NAN;      /* its variance is moot: it enters as 0 anyway */
    struct mcs_metrics m;
    assert_int_equal(mcs_metrics_compute_refvar(x, r, v, W, H, &m), MCS_OK);
    assert_int_equal(m.ref_var_invalid, 3);
    assert_int_equal(m.ref_nonfinite, 1);
    assert_true(isfinite(m.relmse_less_ref) && isfinite(m.ref_relmse));
    /* the long-double definition with reference pixel 9 and its variance zeroed */
    for (int c = 0; c < NCH; c++)
        r[c * NP + 9] = v[c * NP + 9] = 0.0f;
    assert_matches_ld(x, r, v, NP, &m);
    free(x);
    free(r);
    free(v);
}

/* A 2x2-larger reference: its variance shrinks as Σ v / 4² per block, beside its values. */
static void test_downsampled_reference(void **state)
{
    (void)state;
    enum { W = 6, H = 4, NP = W * H, BIG = 4 * NP };
    float *x = planes(NP), *r = planes(BIG), *v = planes(BIG);
    float *rs = planes(NP), *vs = planes(NP);
    struct mcs_test_rng g = {999};
    fill_extreme(&g, 0.0, 3.0, r, r, v, (size_t)BIG * NCH);
    for (size_t k = 0; k < (size_t)NP * NCH; k++)
        x[k] = (float)(2.0 * mcs_test_rng_uniform(&g));
    v[2 * BIG + 0] = NAN; /* one bad source variance: counted at source resolution */
    for (int c = 0; c < NCH; c++)
        for (uint32_t y = 0; y < H; y++)
            for (uint32_t xx = 0; xx < W; xx++) {
                double sr = 0, sv = 0;
                for (uint32_t dy = 0; dy < 2; dy++)
                    for (uint32_t dx = 0; dx < 2; dx++) {
                        const size_t s = (2 * y + dy) * (2 * W) + 2 * xx + dx;
                        const int bad = s == 0;
                        sr += r[c * BIG + s];
                        sv += bad ? 0.0 : v[c * BIG + s];
                    }
                rs[c * NP + y * W + xx] = (float)(sr / 4.0);
                vs[c * NP + y * W + xx] = (float)(sv / 16.0);
            }
    struct mcs_metrics m, direct;
    assert_int_equal(mcs_metrics_compare_refvar(x, W, H, r, v, 2 * W, 2 * H, &m), MCS_OK);
    assert_int_equal(mcs_metrics_compute_refvar(x, rs, vs, W, H, &direct), MCS_OK);
    assert_int_equal(m.ref_var_invalid, 1);
    assert_true(m.relmse_less_ref == direct.relmse_less_ref);
    assert_true(m.ref_relmse == direct.ref_relmse && m.mse_less_ref == direct.mse_less_ref);
    free(x);
    free(r);
    free(v);
    free(rs);
    free(vs);
}

/* ---- Monte Carlo --------------------------------------------------------------------- */

#define MC_W         256
#define MC_H         256
#define MC_SIGMA_REL 0.05 /* test noise: σ_x = 0.05 μ */
#define MC_REF_SHARE 0.5  /* reference variance = half the test's: plain relMSE 1.5x */
#define MC_TOL       0.03 /* corrected within 3 % of the true relMSE (see below) */
#define MC_PLAIN_OFF 0.4  /* the plain relMSE is off by more than 40 % */

static double gauss(struct mcs_test_rng *g)
{
    const double u1 = 1.0 - mcs_test_rng_uniform(g), u2 = mcs_test_rng_uniform(g);
    return sqrt(-2.0 * log(u1)) * cos(2.0 * M_PI * u2);
}

/*
 * Truth μ from 0.5 to 50 (r² ≫ ε); x = μ + N(0, σ_x²), r = μ + N(0, σ_r²), σ_r² = σ_x²/2, the
 * reference's variance given exactly. True relMSE of x: mean σ_x² / (μ² + ε). The corrected
 * figure's sampling error over 196608 values is ~0.5 % (relative sd of (x − r)² terms,
 * √2·1.5/√N), its bias from r² in the denominator ~3σ_r²/μ² ≈ 0.4 %: 3 % is ≥ 4 sd. The plain
 * figure is off by the reference's term, +50 %.
 */
static void test_monte_carlo(void **state)
{
    (void)state;
    const size_t np = (size_t)MC_W * MC_H, n = np * NCH;
    float *x = planes(np), *r = planes(np), *v = planes(np);
    struct mcs_test_rng g = {0xc0ffee};
    long double truth = 0.0L, ref_truth = 0.0L;
    for (size_t k = 0; k < n; k++) {
        const double mu = 0.5 * pow(100.0, mcs_test_rng_uniform(&g));
        const double sx = MC_SIGMA_REL * mu, sr2 = MC_REF_SHARE * sx * sx;
        x[k] = (float)(mu + sx * gauss(&g));
        r[k] = (float)(mu + sqrt(sr2) * gauss(&g));
        v[k] = (float)sr2;
        truth += sx * sx / (mu * mu + EPS_L);
        ref_truth += sr2 / (mu * mu + EPS_L);
    }
    const double want = (double)(truth / n), ref_want = (double)(ref_truth / n);
    struct mcs_metrics m;
    assert_int_equal(mcs_metrics_compute_refvar(x, r, v, MC_W, MC_H, &m), MCS_OK);
    print_message("true relMSE %.5g: corrected %.5g (%.2f %%), plain %.5g (%.1f %%); reference "
                  "%.5g (true %.5g)\n",
                  want, m.relmse_less_ref, 100.0 * (m.relmse_less_ref / want - 1.0), m.relmse,
                  100.0 * (m.relmse / want - 1.0), m.ref_relmse, ref_want);
    mcs_assert_close(m.relmse_less_ref, want, MC_TOL, want, "corrected relMSE vs truth");
    assert_true(m.relmse > want * (1.0 + MC_PLAIN_OFF));
    mcs_assert_close(m.relmse - m.relmse_less_ref, m.ref_relmse, 1e-12, m.ref_relmse,
                     "plain − corrected = the reference's relMSE");
    mcs_assert_close(m.ref_relmse, ref_want, MC_TOL, ref_want, "reference relMSE vs truth");
    free(x);
    free(r);
    free(v);
}

/* A test image better than the reference resolves gives a negative figure, not clamped. */
static void test_negative_not_clamped(void **state)
{
    (void)state;
    const float x[NCH] = {1.0f, 2.0f, 3.0f}, r[NCH] = {1.0f, 2.0f, 3.0f};
    const float v[NCH] = {0.01f, 0.04f, 0.09f};
    struct mcs_metrics m;
    assert_int_equal(mcs_metrics_compute_refvar(x, r, v, 1, 1, &m), MCS_OK);
    assert_true(m.relmse == 0.0);
    assert_true(m.relmse_less_ref < 0.0 && m.mse_less_ref < 0.0);
    mcs_assert_close(m.relmse_less_ref, -m.ref_relmse, 1e-15, m.ref_relmse, "−reference relMSE");
}

/* ---- reading a reference ----------------------------------------------------------- */

#define RD_W     4
#define RD_H     3
#define RD_SCALE 2.5 /* the frame scale: t0.var is stored divided by its square */

/* A statistics EXR of layout m (mean and t0.var) with known n and variances; pixel 0 has no
 * samples. Writes it to stats.exr and its colour alone to plain.exr. */
static void write_reference_files(void)
{
    struct mcs_layout l;
    struct mcs_frame f;
    char err[MCS_ERR_LEN];
    assert_int_equal(mcs_layout_from_name("m", &l), MCS_OK);
    assert_int_equal(mcs_frame_init(&f, &l, RD_W, RD_H), MCS_OK);
    f.scale = RD_SCALE;
    const size_t np = RD_W * RD_H;
    for (size_t i = 0; i < np; i++) {
        f.n[i] = (uint32_t)(4 * i);
        for (int c = 0; c < NCH; c++) {
            f.rgb[c * np + i] = (float)(1.0 + 0.5 * c + 0.1 * (double)i);
            f.plane[0][MCS_STAT_MEAN][c * np + i] = (float)(f.rgb[c * np + i] / RD_SCALE);
            f.plane[0][MCS_STAT_M2][c * np + i] = (float)(0.01 * (double)(1 + c + i));
        }
    }
    assert_int_equal(mcs_exr_schema_write_frame(mcs_test_tmp_path("stats.exr"), &f, NULL, err),
                     MCS_OK);
    assert_int_equal(
        mcs_exr_write_rgb(mcs_test_tmp_path("plain.exr"), f.rgb, RD_W, RD_H, MCS_EXR_FLOAT, err),
        MCS_OK);
    mcs_frame_fini(&f);
}

/* v = t0.var · scale² / n per pixel and channel (NaN where n = 0); none from a plain image. */
static void test_reference_read(void **state)
{
    (void)state;
    write_reference_files();
    struct mcs_metrics_reference r;
    char err[MCS_ERR_LEN];
    assert_int_equal(mcs_metrics_reference_read(mcs_test_tmp_path("stats.exr"), &r, err), MCS_OK);
    assert_non_null(r.var);
    assert_int_equal(r.width, RD_W);
    assert_string_equal(r.why_no_var, "");
    const size_t np = RD_W * RD_H;
    assert_true(isnan(r.var[0]) && isnan(r.var[np]) && isnan(r.var[2 * np]));
    for (size_t i = 1; i < np; i++)
        for (int c = 0; c < NCH; c++) {
            const double want =
                (double)(float)(0.01 * (double)(1 + c + i)) * RD_SCALE * RD_SCALE / (double)(4 * i);
            mcs_assert_close(r.var[c * np + i], want, 1e-6, want, "variance of the mean");
        }
    mcs_metrics_reference_fini(&r);
    assert_int_equal(mcs_metrics_reference_read(mcs_test_tmp_path("plain.exr"), &r, err), MCS_OK);
    assert_null(r.var);
    assert_non_null(r.rgb);
    assert_non_null(strstr(r.why_no_var, "carries no variances"));
    assert_non_null(strstr(r.why_no_var, "plain.exr"));
    mcs_metrics_reference_fini(&r);
    assert_int_not_equal(mcs_metrics_reference_read(mcs_test_tmp_path("absent.exr"), &r, err),
                         MCS_OK);
    assert_null(r.rgb);
}

/* `mcstat metrics TEST REF` into out (stdout) and, for the note, err (stderr); exit status. */
static int run_metrics(const char *test, const char *ref, char *out, size_t cap, char *err_text)
{
    char cmd[4096];
    snprintf(cmd, sizeof cmd, "'%s' metrics '%s' '%s' 2>'%s'", mcs_test_bin("mcstat"),
             mcs_test_tmp_path(test), mcs_test_tmp_path(ref), mcs_test_tmp_path("err.txt"));
    FILE *p = popen(cmd, "r");
    assert_non_null(p);
    size_t n = fread(out, 1, cap - 1, p);
    out[n] = '\0';
    const int status = pclose(p);
    FILE *e = fopen(mcs_test_tmp_path("err.txt"), "r");
    assert_non_null(e);
    n = fread(err_text, 1, cap - 1, e);
    err_text[n] = '\0';
    fclose(e);
    return status;
}

/* With the statistics EXR as reference: the four figures and the invalid count, corrected =
 * plain − the reference's; with the plain RGB one: none, and one note why on stderr. */
static void test_cli_reference_noise(void **state)
{
    (void)state;
    write_reference_files();
    char out[4096], err[4096];
    assert_int_equal(run_metrics("plain.exr", "stats.exr", out, sizeof out, err), 0);
    double plain, less, own;
    const char *at = strstr(out, "\nrelmse_less_ref ");
    assert_non_null(at);
    assert_int_equal(sscanf(out, "relmse %lf", &plain), 1);
    assert_int_equal(sscanf(at, "\nrelmse_less_ref %lf", &less), 1);
    assert_non_null(strstr(out, "\nmse_less_ref "));
    assert_non_null(strstr(out, "\nref_mse "));
    assert_non_null(strstr(out, "\nref_var_invalid 1\n")); /* pixel 0: n = 0 */
    at = strstr(out, "\nref_relmse ");
    assert_non_null(at);
    assert_int_equal(sscanf(at, "\nref_relmse %lf", &own), 1);
    assert_true(plain == 0.0 && own > 0.0);
    mcs_assert_close(less, -own, 1e-15, own, "identical images: corrected = −reference's");
    assert_int_equal(run_metrics("stats.exr", "plain.exr", out, sizeof out, err), 0);
    assert_null(strstr(out, "less_ref"));
    assert_null(strstr(out, "ref_relmse"));
    at = strstr(err, "carries no variances");
    assert_non_null(at);
    assert_null(strstr(at + 1, "carries no variances")); /* said once */
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_long_double_extremes),
        cmocka_unit_test(test_zero_and_unknown_variance),
        cmocka_unit_test(test_invalid_variance),
        cmocka_unit_test(test_downsampled_reference),
        cmocka_unit_test(test_monte_carlo),
        cmocka_unit_test(test_negative_not_clamped),
        cmocka_unit_test(test_reference_read),
        cmocka_unit_test(test_cli_reference_noise),
    };
    return mcs_test_run_in_tmpdir("metrics_refnoise", tests, sizeof tests / sizeof tests[0]);
}
