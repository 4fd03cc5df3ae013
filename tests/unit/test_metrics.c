/*
 * test_metrics: relMSE, MSE, RMSE, SMAPE against hand-computed values and a long-double
 * reference; non-finite pixels; box downsampling; comparisons across resolutions; and the
 * `mcstat metrics` command on EXR files (output format, exit status).
 */
#include "mcs_test.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>

#include "mcs_exr.h"
#include "mcs_metrics.h"

#define NCH      MCS_METRICS_CHANNELS
#define HAND_TOL 1e-15 /* relative: hand formulas evaluated in double */
#define LD_TOL   1e-15 /* relative, against the long-double reference */

/* An HDR-like value: sign-mixed, magnitudes from 1e-4 to 1e4, some exact zeros. */
static float hdr(struct mcs_test_rng *s)
{
    const double u = mcs_test_rng_uniform(s);
    if (u < 0.05)
        return 0.0f;
    const double mag = pow(10.0, -4.0 + 8.0 * mcs_test_rng_uniform(s));
    return (float)(u < 0.1 ? -mag : mag);
}

static float *image(size_t np)
{
    float *p = calloc(np * NCH, sizeof *p);
    assert_non_null(p);
    return p;
}

/* Σ in long double with Neumaier compensation: a plain long-double sum of 12 million terms
 * after a firefly drifts by ~4e-15 (measured against __float128), more than the code under test. */
struct ldsum {
    long double s, c;
};

static void ldsum_add(struct ldsum *k, long double v)
{
    const long double t = k->s + v;
    k->c += fabsl(k->s) >= fabsl(v) ? (k->s - t) + v : (v - t) + k->s;
    k->s = t;
}

/* The definitions of DESIGN.md, term by term in long double. */
static void reference_ld(const float *x, const float *r, size_t nvalues, long double out[3])
{
    struct ldsum sq = {0.0L, 0.0L}, rel = {0.0L, 0.0L}, sm = {0.0L, 0.0L};
    for (size_t i = 0; i < nvalues; i++) {
        const long double d = (long double)x[i] - (long double)r[i];
        const long double rr = r[i];
        ldsum_add(&sq, d * d);
        ldsum_add(&rel, d * d / (rr * rr + 0.01L));
        ldsum_add(&sm, fabsl(d) / (fabsl((long double)x[i]) + fabsl(rr) + 0.01L));
    }
    out[0] = (sq.s + sq.c) / nvalues;
    out[1] = (rel.s + rel.c) / nvalues;
    out[2] = (sm.s + sm.c) / nvalues;
}

static void assert_matches_ld(const float *x, const float *r, uint32_t w, uint32_t h)
{
    const size_t n = (size_t)w * h * NCH;
    long double ref[3];
    reference_ld(x, r, n, ref);
    struct mcs_metrics m;
    assert_int_equal(mcs_metrics_compute(x, r, w, h, &m), MCS_OK);
    assert_int_equal(m.values, n);
    mcs_assert_close(m.mse, (double)ref[0], LD_TOL, (double)ref[0], "MSE vs long double");
    mcs_assert_close(m.rmse, sqrt((double)ref[0]), LD_TOL, sqrt((double)ref[0]), "RMSE");
    mcs_assert_close(m.relmse, (double)ref[1], LD_TOL, (double)ref[1], "relMSE vs long double");
    mcs_assert_close(m.smape, (double)ref[2], LD_TOL, (double)ref[2], "SMAPE vs long double");
    print_message("%ux%u: rel. deviations from long double: MSE %.2g relMSE %.2g SMAPE %.2g\n", w,
                  h, fabs(m.mse / (double)ref[0] - 1.0), fabs(m.relmse / (double)ref[1] - 1.0),
                  fabs(m.smape / (double)ref[2] - 1.0));
}

/* Two pixels, values exact in float; the sums written out by hand from the definitions:
 * test (1, 2, 3), (0, 0.5, −1); ref (1, 1, 1), (0.25, 0.5, 1); d = (0, 1, 2), (−0.25, 0, −2). */
static void test_hand_values(void **state)
{
    (void)state;
    const float test[6] = {1.0f, 0.0f, 2.0f, 0.5f, 3.0f, -1.0f}; /* planar: R0 R1 G0 G1 B0 B1 */
    const float ref[6] = {1.0f, 0.25f, 1.0f, 0.5f, 1.0f, 1.0f};
    struct mcs_metrics m;
    assert_int_equal(mcs_metrics_compute(test, ref, 2, 1, &m), MCS_OK);
    const double mse = (0.0 + 0.0625 + 1.0 + 0.0 + 4.0 + 4.0) / 6.0;
    const double relmse =
        (0.0 + 0.0625 / 0.0725 + 1.0 / 1.01 + 0.0 + 4.0 / 1.01 + 4.0 / 1.01) / 6.0;
    const double smape = (0.0 + 0.25 / 0.26 + 1.0 / 3.01 + 0.0 + 2.0 / 4.01 + 2.0 / 2.01) / 6.0;
    mcs_assert_close(m.mse, mse, HAND_TOL, mse, "MSE");
    mcs_assert_close(m.rmse, sqrt(mse), HAND_TOL, sqrt(mse), "RMSE");
    mcs_assert_close(m.relmse, relmse, HAND_TOL, relmse, "relMSE");
    mcs_assert_close(m.smape, smape, HAND_TOL, smape, "SMAPE");
    assert_int_equal(m.values, 6);
    assert_int_equal(m.test_nonfinite, 0);
    assert_int_equal(m.ref_nonfinite, 0);

    /* identical images: every metric exactly 0 */
    assert_int_equal(mcs_metrics_compute(ref, ref, 2, 1, &m), MCS_OK);
    assert_true(m.mse == 0.0 && m.rmse == 0.0 && m.relmse == 0.0 && m.smape == 0.0);
}

static void test_long_double_reference(void **state)
{
    (void)state;
    struct mcs_test_rng rng = {0x9e3779b97f4a7c15u};
    const uint32_t w = 173, h = 97;
    const size_t np = (size_t)w * h;
    float *x = image(np), *r = image(np);
    for (size_t i = 0; i < np * NCH; i++) {
        r[i] = hdr(&rng);
        x[i] = (float)(r[i] * (1.0 + 0.3 * (mcs_test_rng_uniform(&rng) - 0.5))) +
               (mcs_test_rng_uniform(&rng) < 0.01 ? 50.0f : 0.0f);
    }
    assert_matches_ld(x, r, w, h);
    free(x);
    free(r);
}

/* 12 million values where a plain double sum would drift: tiny terms after a huge one. */
static void test_large_image_compensated(void **state)
{
    (void)state;
    const uint32_t w = 2048, h = 2048;
    const size_t np = (size_t)w * h;
    float *x = image(np), *r = image(np);
    struct mcs_test_rng rng = {12345};
    for (size_t i = 0; i < np * NCH; i++) {
        r[i] = (float)(0.5 + mcs_test_rng_uniform(&rng));
        x[i] = r[i] + (float)(1e-3 * (mcs_test_rng_uniform(&rng) - 0.5));
    }
    x[0] = 3e4f; /* one firefly dominates the first partial sums */
    assert_matches_ld(x, r, w, h);
    free(x);
    free(r);
}

/* A non-finite pixel enters with all channels 0 and is counted, in either image. */
static void test_nonfinite(void **state)
{
    (void)state;
    const uint32_t w = 4, h = 3;
    const size_t np = (size_t)w * h;
    float *x = image(np), *r = image(np), *x0 = image(np), *r0 = image(np);
    struct mcs_test_rng rng = {99};
    for (size_t i = 0; i < np * NCH; i++) {
        x[i] = (float)mcs_test_rng_uniform(&rng);
        r[i] = (float)mcs_test_rng_uniform(&rng);
    }
    x[1 * np + 5] = NAN;       /* pixel 5, G */
    x[2 * np + 7] = INFINITY;  /* pixel 7, B */
    x[0 * np + 7] = -INFINITY; /* pixel 7 again: still one pixel */
    r[0 * np + 2] = NAN;       /* reference pixel 2, R */
    memcpy(x0, x, np * NCH * sizeof *x);
    memcpy(r0, r, np * NCH * sizeof *r);
    for (int c = 0; c < NCH; c++) {
        x0[c * np + 5] = x0[c * np + 7] = 0.0f;
        r0[c * np + 2] = 0.0f;
    }
    struct mcs_metrics m, m0;
    assert_int_equal(mcs_metrics_compute(x, r, w, h, &m), MCS_OK);
    assert_int_equal(mcs_metrics_compute(x0, r0, w, h, &m0), MCS_OK);
    assert_int_equal(m.test_nonfinite, 2);
    assert_int_equal(m.ref_nonfinite, 1);
    assert_int_equal(m0.test_nonfinite, 0);
    assert_true(isfinite(m.mse) && isfinite(m.relmse) && isfinite(m.smape));
    assert_true(m.mse == m0.mse && m.relmse == m0.relmse && m.smape == m0.smape);
    free(x);
    free(r);
    free(x0);
    free(r0);
}

/* 4×2 → 2×1 by 2×2 blocks, hand values; factor 1×1 copies; bad factors are refused. */
static void test_box_downsample(void **state)
{
    (void)state;
    /* R plane rows: 1 2 3 4 / 5 6 7 8; G = R·10; B: a NaN in the right block */
    float src[3 * 8];
    for (int i = 0; i < 8; i++) {
        src[i] = (float)(i + 1);
        src[8 + i] = 10.0f * (float)(i + 1);
        src[16 + i] = 1.0f;
    }
    src[16 + 3] = NAN; /* pixel (3, 0): enters as 0 in all three channels */
    float dst[3 * 2];
    uint64_t bad = 99;
    assert_int_equal(mcs_metrics_box_downsample(src, 4, 2, 2, 2, dst, &bad), MCS_OK);
    assert_int_equal(bad, 1);
    assert_true(dst[0] == (1.0f + 2.0f + 5.0f + 6.0f) / 4.0f);
    assert_true(dst[1] == (3.0f + 0.0f + 7.0f + 8.0f) / 4.0f);
    assert_true(dst[2] == 35.0f);
    assert_true(dst[3] == (30.0f + 0.0f + 70.0f + 80.0f) / 4.0f);
    assert_true(dst[4] == 1.0f);
    assert_true(dst[5] == 0.75f);

    float same[3 * 8];
    assert_int_equal(mcs_metrics_box_downsample(src, 4, 2, 1, 1, same, NULL), MCS_OK);
    for (int i = 0; i < 24; i++) {
        const int in_pixel3 = i % 8 == 3; /* R, G and B of the NaN pixel */
        assert_true(same[i] == (in_pixel3 ? 0.0f : src[i]));
    }

    float row[3 * 1];
    assert_int_equal(mcs_metrics_box_downsample(src, 4, 2, 4, 2, row, NULL), MCS_OK);
    assert_true(row[0] == (1.0f + 2.0f + 3.0f + 5.0f + 6.0f + 7.0f + 8.0f) / 8.0f);
    assert_int_equal(mcs_metrics_box_downsample(src, 4, 2, 3, 1, dst, NULL), MCS_ERR_MISMATCH);
    assert_int_equal(mcs_metrics_box_downsample(src, 4, 2, 1, 3, dst, NULL), MCS_ERR_MISMATCH);
    assert_int_equal(mcs_metrics_box_downsample(src, 4, 2, 0, 1, dst, NULL),
                     MCS_ERR_INVALID_ARGUMENT);
    assert_int_equal(mcs_metrics_box_downsample(NULL, 4, 2, 1, 1, dst, NULL),
                     MCS_ERR_MISSING_CONTEXT);
}

/* compare(): the larger image is shrunk first, whichever it is; unrelated sizes fail. */
static void test_compare_resolutions(void **state)
{
    (void)state;
    const uint32_t bw = 12, bh = 8, sw = 4, sh = 2; /* factors 3 × 4 */
    const size_t bnp = (size_t)bw * bh, snp = (size_t)sw * sh;
    float *big = image(bnp), *small = image(snp), *shrunk = image(snp);
    struct mcs_test_rng rng = {7};
    for (size_t i = 0; i < bnp * NCH; i++)
        big[i] = (float)(10.0 * mcs_test_rng_uniform(&rng));
    for (size_t i = 0; i < snp * NCH; i++)
        small[i] = (float)(10.0 * mcs_test_rng_uniform(&rng));
    big[5] = NAN;
    uint64_t bad = 0;
    assert_int_equal(mcs_metrics_box_downsample(big, bw, bh, 3, 4, shrunk, &bad), MCS_OK);
    assert_int_equal(bad, 1);

    struct mcs_metrics m, direct;
    assert_int_equal(mcs_metrics_compare(big, bw, bh, small, sw, sh, &m), MCS_OK);
    assert_int_equal(mcs_metrics_compute(shrunk, small, sw, sh, &direct), MCS_OK);
    assert_true(m.mse == direct.mse && m.relmse == direct.relmse && m.smape == direct.smape);
    assert_int_equal(m.values, snp * NCH);
    assert_int_equal(m.test_nonfinite, 1);
    assert_int_equal(m.ref_nonfinite, 0);

    /* the reference is the larger one: relMSE is not symmetric, so check the roles */
    assert_int_equal(mcs_metrics_compare(small, sw, sh, big, bw, bh, &m), MCS_OK);
    assert_int_equal(mcs_metrics_compute(small, shrunk, sw, sh, &direct), MCS_OK);
    assert_true(m.relmse == direct.relmse && m.smape == direct.smape);
    assert_int_equal(m.test_nonfinite, 0);
    assert_int_equal(m.ref_nonfinite, 1);

    struct mcs_metrics untouched = {.mse = 42.0};
    assert_int_equal(mcs_metrics_compare(big, bw, bh, small, 5, 2, &untouched), MCS_ERR_MISMATCH);
    assert_int_equal(mcs_metrics_compare(big, bw, bh, small, 24, 4, &untouched), MCS_ERR_MISMATCH);
    assert_true(untouched.mse == 42.0);
    uint32_t fx = 0, fy = 0;
    assert_int_equal(mcs_metrics_factors(bw, bh, sw, sh, &fx, &fy), MCS_OK);
    assert_int_equal(fx, 3);
    assert_int_equal(fy, 4);
    assert_int_equal(mcs_metrics_factors(bw, bh, 0, sh, &fx, &fy), MCS_ERR_INVALID_ARGUMENT);
    free(big);
    free(small);
    free(shrunk);
}

static void test_errors(void **state)
{
    (void)state;
    const float px[3] = {1.0f, 2.0f, 3.0f};
    struct mcs_metrics m = {.mse = 42.0};
    assert_int_equal(mcs_metrics_compute(NULL, px, 1, 1, &m), MCS_ERR_MISSING_CONTEXT);
    assert_int_equal(mcs_metrics_compute(px, px, 1, 1, NULL), MCS_ERR_MISSING_CONTEXT);
    assert_int_equal(mcs_metrics_compute(px, px, 0, 1, &m), MCS_ERR_INVALID_ARGUMENT);
    assert_int_equal(mcs_metrics_compute(px, px, 1, 0, &m), MCS_ERR_INVALID_ARGUMENT);
    if (SIZE_MAX <= UINT64_MAX / 2) /* 3·4·(2^32−1)² overflows a 64-bit size_t */
        assert_int_equal(mcs_metrics_compute(px, px, UINT32_MAX, UINT32_MAX, &m), MCS_ERR_TOO_BIG);
    assert_true(m.mse == 42.0);
}

/* ---- mcstat metrics --------------------------------------------------------------------- */

#define CLI_CMD_BYTES 8192
#define CLI_OUT_BYTES 4096

/* Run `mcstat metrics ARGS` (stderr discarded); its stdout into out; returns the exit status. */
static int run_cli(const char *args, char *out, size_t cap)
{
    char cmd[2 * CLI_CMD_BYTES];
    /* the CLI is part of every build with tests: its absence fails, never skips */
    snprintf(cmd, sizeof cmd, "'%s' metrics %s 2>/dev/null", mcs_test_bin("mcstat"), args);
    FILE *p = popen(cmd, "r");
    assert_non_null(p);
    const size_t n = fread(out, 1, cap - 1, p);
    out[n] = '\0';
    const int status = pclose(p);
    assert_true(WIFEXITED(status));
    return WEXITSTATUS(status);
}

/* The value of `name value` in text output (NAN if absent). */
static double cli_value(const char *out, const char *name)
{
    const size_t len = strlen(name);
    for (const char *line = out; *line; line = strchr(line, '\n') ? strchr(line, '\n') + 1 : "")
        if (strncmp(line, name, len) == 0 && line[len] == ' ')
            return strtod(line + len + 1, NULL);
    return NAN;
}

static void write_rgb(const char *name, const float *rgb, uint32_t w, uint32_t h)
{
    char err[MCS_ERR_LEN];
    assert_int_equal(mcs_exr_write_rgb(mcs_test_tmp_path(name), rgb, w, h, MCS_EXR_FLOAT, err),
                     MCS_OK);
}

/* Text and JSON output carry exactly the library's figures (17 digits round-trip). */
static void test_cli_output(void **state)
{
    (void)state;
    enum { BW = 8, BH = 4, SW = 4, SH = 2 };
    float big[NCH * BW * BH], small[NCH * SW * SH];
    struct mcs_test_rng rng = {31};
    for (int i = 0; i < NCH * BW * BH; i++)
        big[i] = (float)(4.0 * mcs_test_rng_uniform(&rng));
    for (int i = 0; i < NCH * SW * SH; i++)
        small[i] = (float)(4.0 * mcs_test_rng_uniform(&rng));
    big[9] = INFINITY;
    write_rgb("big.exr", big, BW, BH);
    write_rgb("small.exr", small, SW, SH);
    struct mcs_metrics m;
    assert_int_equal(mcs_metrics_compare(big, BW, BH, small, SW, SH, &m), MCS_OK);

    char args[CLI_CMD_BYTES], out[CLI_OUT_BYTES];
    snprintf(args, sizeof args, "'%s' '%s'", mcs_test_tmp_path("big.exr"),
             mcs_test_tmp_path("small.exr"));
    assert_int_equal(run_cli(args, out, sizeof out), 0);
    assert_true(cli_value(out, "relmse") == m.relmse);
    assert_true(cli_value(out, "mse") == m.mse);
    assert_true(cli_value(out, "rmse") == m.rmse);
    assert_true(cli_value(out, "smape") == m.smape);
    assert_true(cli_value(out, "nonfinite_test") == 1.0);
    assert_true(cli_value(out, "nonfinite_ref") == 0.0);
    assert_true(cli_value(out, "width") == SW && cli_value(out, "height") == SH);
    assert_non_null(strstr(out, "\ndownsampled test\n"));

    snprintf(args, sizeof args, "--json '%s' '%s'", mcs_test_tmp_path("big.exr"),
             mcs_test_tmp_path("small.exr"));
    assert_int_equal(run_cli(args, out, sizeof out), 0);
    const char *rel = strstr(out, "\"relmse\": ");
    assert_true(out[0] == '{' && rel != NULL);
    assert_true(strtod(rel + strlen("\"relmse\": "), NULL) == m.relmse);
    assert_non_null(strstr(out, "\"nonfinite_test\": 1,"));
}

/* Unreadable files and unrelated sizes exit 1; usage errors exit 2; --help exits 0. */
static void test_cli_errors(void **state)
{
    (void)state;
    const float px[NCH * 6] = {0};
    write_rgb("a.exr", px, 3, 2);
    write_rgb("b.exr", px, 2, 1);
    FILE *f = fopen(mcs_test_tmp_path("corrupt.exr"), "wb");
    assert_non_null(f);
    fputs("v/1\001 this is not an EXR file", f);
    fclose(f);
    const char *a = mcs_test_tmp_path("a.exr");
    char args[CLI_CMD_BYTES], out[CLI_OUT_BYTES];
    static const struct {
        const char *fmt; /* %s: a.exr, %s: the other file */
        const char *other;
        int status;
    } cases[] = {
        {"'%s' '%s'", "missing.exr", 1},
        {"'%s' '%s'", "corrupt.exr", 1},
        {"'%s' '%s'", "b.exr", 1},
        {"'%s'", "", 2},
        {"--frob '%s' '%s'", "b.exr", 2},
        {"'%s' '%s' extra", "a.exr", 2},
        {"--help", "", 0},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        snprintf(args, sizeof args, cases[i].fmt, a, mcs_test_tmp_path(cases[i].other));
        assert_int_equal(run_cli(args, out, sizeof out), cases[i].status);
    }
    assert_non_null(strstr(out, "usage: mcstat metrics"));
}

static int group_setup(void **state)
{
    (void)state;
    return mcs_test_tmpdir_create("metrics");
}

static int group_teardown(void **state)
{
    (void)state;
    return mcs_test_tmpdir_remove();
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_hand_values),
        cmocka_unit_test(test_long_double_reference),
        cmocka_unit_test(test_large_image_compensated),
        cmocka_unit_test(test_nonfinite),
        cmocka_unit_test(test_box_downsample),
        cmocka_unit_test(test_compare_resolutions),
        cmocka_unit_test(test_errors),
        cmocka_unit_test(test_cli_output),
        cmocka_unit_test(test_cli_errors),
    };
    return cmocka_run_group_tests(tests, group_setup, group_teardown);
}
