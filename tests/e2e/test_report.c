/*
 * test_report: `mcstat report` and `mcstat compare` on two small runs of the Cornell box
 * (32×32, 64 spp in 4 iterations, noisy and mcl, measured against the shipped reference)
 * rendered by a real mcstatd and mcstat-worker. The job outputs include preview.png (32×32)
 * and spp.png (32×(32 + bar)) that decode; --eval-every 1 measures every iteration; the
 * report's table has every row and its gnuplot data file holds the convergence.csv figures;
 * the comparison's table names the baseline, every run and the extra image, its data file has
 * one block per entry and its SVG the titles; a missing gnuplot is a clear error.
 */
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <stb_image.h>

#include "mcs_png.h"
#include "test_daemon_peer.h"

#define SCENE_REL "tests/scenes/cornell-box/scene.pbrt"
#define REF_REL   "tests/scenes/cornell-box/reference.exr"
#define RUN_S     90.0
#define RES       32
#define NITER     4 /* 64 spp at 16 per iteration */
#define RGB       3

static struct peer_farm farm;
static char scene[PEER_PATH_MAX], reference[PEER_PATH_MAX];

/* Run `mcstat args...`, check its exit status; returns its stdout (malloc'ed). */
static char *mcstat(int status, const char *const *args)
{
    const char *out = mcs_test_tmp_path("cmd.out"), *err = mcs_test_tmp_path("cmd.err");
    mcs_test_assert_status(mcs_test_run_bin("mcstat", args, NULL, out, err, RUN_S), status, args[0],
                           err);
    return mcs_test_read_file(out);
}

/* Submit one run, wait for it and fetch it into tmp/<name>. */
static void run_job(const char *variant, const char *eval_every, const char *name)
{
    const char *submit[] = {"submit",      scene,          "--variant",
                            variant,       "--res",        "32x32",
                            "--spp",       "64",           "--spp-per-iteration",
                            "16",          "--eval-every", eval_every,
                            "--reference", reference,      "--wait",
                            "--connect",   farm.unix_addr, NULL};
    char *out = mcstat(0, submit);
    char id[32];
    snprintf(id, sizeof id, "%llu", strtoull(out, NULL, 10));
    free(out);
    char dir[PEER_PATH_MAX];
    snprintf(dir, sizeof dir, "%s", mcs_test_tmp_path(name));
    const char *fetch[] = {"fetch", id, "-o", dir, "--connect", farm.unix_addr, NULL};
    free(mcstat(0, fetch));
}

static void assert_png_size(const char *path, int w, int h)
{
    int pw = 0, ph = 0, n = 0;
    unsigned char *px = stbi_load(path, &pw, &ph, &n, RGB);
    if (!px)
        fail_msg("%s does not decode: %s", path, stbi_failure_reason());
    stbi_image_free(px);
    assert_int_equal(pw, w);
    assert_int_equal(ph, h);
}

/* Lines of text from `from` to `to` that start with a digit after spaces (data rows, table rows).
 */
static int count_rows(const char *text, const char *from, const char *to)
{
    const char *p = from ? strstr(text, from) : text;
    const char *end = to && p ? strstr(p, to) : NULL;
    int n = 0;
    for (; p && *p && (!end || p < end); p = strchr(p, '\n'), p = p ? p + 1 : NULL) {
        const char *q = p + strspn(p, " ");
        n += *q >= '0' && *q <= '9';
    }
    return n;
}

static void test_outputs(void **state)
{
    (void)state;
    run_job("noisy", "1", "a");
    run_job("mcl", "2", "b");
    assert_png_size(mcs_test_tmp_path("a/preview.png"), RES, RES);
    assert_png_size(mcs_test_tmp_path("a/spp.png"), RES, RES + MCS_PNG_BAR_ROWS);
    char *csv = mcs_test_read_file(mcs_test_tmp_path("a/convergence.csv"));
    assert_non_null(strstr(csv, "relmse_noisy,relmse_denoised,mse_noisy,mse_denoised,"
                                "smape_noisy,smape_denoised,relmse_noisy_less_ref,"
                                "relmse_denoised_less_ref,mse_noisy_less_ref,"
                                "mse_denoised_less_ref,reference_relmse\n"));
    assert_int_equal(count_rows(csv, NULL, NULL), NITER);
    /* the shipped reference has no variances: the last five columns are empty on every row */
    for (char *p; (p = strstr(csv, ",,,,,\n")) != NULL;)
        memmove(p, p + strlen(",,,,,"), strlen(p + strlen(",,,,,")) + 1);
    assert_null(strstr(csv, ",,")); /* eval_every 1: every row measured */
    free(csv);
}

static void test_report(void **state)
{
    (void)state;
    const char *args[] = {"report", mcs_test_tmp_path("a"), NULL};
    char *out = mcstat(0, args);
    assert_non_null(strstr(out, "relMSE n"));
    assert_int_equal(count_rows(out, "iteration", "(n: noisy"), NITER);
    free(out);
    char *dat = mcs_test_read_file(mcs_test_tmp_path("a/report.dat"));
    assert_int_equal(count_rows(dat, "# noisy relMSE", "# denoised relMSE"), NITER);
    /* the noisy variant keeps no variance: its estimate is 0, which a log plot leaves out */
    assert_null(strstr(dat, "# estimated"));
    /* the first noisy row is convergence.csv's first row: wall_s and relmse_noisy */
    struct cli_row {
        double t, e;
    } d = {0, 0}, c = {0, 0};
    sscanf(strchr(strstr(dat, "# noisy relMSE"), '\n') + 1, "%lf %lf", &d.t, &d.e);
    char *csv = mcs_test_read_file(mcs_test_tmp_path("a/convergence.csv"));
    char *row = strchr(csv, '\n') + 1;
    double f[11];
    int k = 0;
    for (char *p = row; k < 11 && p; p = strchr(p, ','), p = p ? p + 1 : NULL)
        f[k++] = strtod(p, NULL);
    c.t = f[1];
    c.e = f[10];
    mcs_assert_close(d.t, c.t, 1e-8, 1.0, "plotted time");
    mcs_assert_close(d.e, c.e, 1e-8, c.e, "plotted relMSE");
    free(csv);
    free(dat);
    char *svg = mcs_test_read_file(mcs_test_tmp_path("a/report.svg"));
    assert_non_null(strstr(svg, "<svg"));
    assert_non_null(strstr(svg, "noisy relMSE"));
    assert_non_null(strstr(svg, "<path"));
    free(svg);
    assert_true(mcs_test_exists(mcs_test_tmp_path("a/report.png")));
}

static void test_compare(void **state)
{
    (void)state;
    char prefix[PEER_PATH_MAX], image[PEER_PATH_MAX];
    snprintf(prefix, sizeof prefix, "%s", mcs_test_tmp_path("cmp"));
    snprintf(image, sizeof image, "%s", mcs_test_tmp_path("b/result.exr"));
    const char *args[] = {"compare",
                          mcs_test_tmp_path("a"),
                          mcs_test_tmp_path("b"),
                          "--image",
                          image,
                          "--label",
                          "other",
                          "--time",
                          "0.25",
                          "-o",
                          prefix,
                          "--reference",
                          reference,
                          NULL};
    char *out = mcstat(0, args);
    assert_non_null(strstr(out, "baseline a"));
    assert_non_null(strstr(out, "\na "));
    assert_non_null(strstr(out, "\nb "));
    assert_non_null(strstr(out, "\nother "));
    free(out);
    char *dat = mcs_test_read_file(mcs_test_tmp_path("cmp.dat"));
    assert_int_equal(count_rows(dat, "# a:", "# b:"), NITER);
    assert_true(count_rows(dat, "# b:", "# other:") >= 2); /* eval_every 2, and the end */
    assert_int_equal(count_rows(dat, "# other:", NULL), 1);
    assert_non_null(strstr(dat, "0.25 "));
    free(dat);
    char *svg = mcs_test_read_file(mcs_test_tmp_path("cmp.svg"));
    assert_non_null(strstr(svg, ">other<"));
    assert_non_null(strstr(svg, "target"));
    free(svg);
}

/* relMSE of a's result.exr (its denoised image) against the reference, as mcstat metrics gives it.
 */
static double final_relmse(void)
{
    char result[PEER_PATH_MAX];
    snprintf(result, sizeof result, "%s", mcs_test_tmp_path("a/result.exr"));
    const char *args[] = {"metrics", "--json", result, reference, NULL};
    char *out = mcstat(0, args);
    const char *key = strstr(out, "\"relmse\": ");
    assert_non_null(key);
    double v = strtod(key + strlen("\"relmse\": "), NULL);
    free(out);
    return v;
}

/*
 * A target a hair (1e-7 relative) below the baseline's final relMSE counts as reached: the
 * same error written by the daemon (9 digits) and measured again differs in its last digits.
 */
static void test_compare_target_slack(void **state)
{
    (void)state;
    char target[64];
    snprintf(target, sizeof target, "%.12g", final_relmse() * (1 - 1e-7));
    const char *args[] = {"compare", mcs_test_tmp_path("a"),     "--target-relmse", target,
                          "-o",      mcs_test_tmp_path("slack"), "--reference",     reference,
                          NULL};
    char *out = mcstat(0, args);
    const char *row = strstr(out, "\na ");
    assert_non_null(row);
    const char *end = strchr(row + 1, '\n');
    /* t@target is a number and the speed-up over itself is exactly 1; then relMSE-r, "-"
     * (the shipped reference has no variances), in a field of CMP_COL + 1 characters */
    const long field = 11;
    assert_true(end - row > field + 2 && strncmp(end - field - 2, " 1", 2) == 0);
    assert_true(end[-1] == '-');
    free(out);
}

static void test_errors(void **state)
{
    (void)state;
    const char *noarg[] = {"compare", NULL};
    free(mcstat(2, noarg));
    const char *missing[] = {"report", mcs_test_tmp_path("none"), NULL};
    free(mcstat(1, missing));
    const char *path = getenv("PATH");
    char saved[PEER_PATH_MAX];
    snprintf(saved, sizeof saved, "%s", path ? path : "");
    setenv("PATH", "/nonexistent", 1);
    const char *args[] = {"report", mcs_test_tmp_path("a"), NULL};
    free(mcstat(1, args));
    setenv("PATH", saved, 1);
    char *err = mcs_test_read_file(mcs_test_tmp_path("cmd.err"));
    assert_non_null(strstr(err, "gnuplot is not installed"));
    free(err);
}

static int setup(void **state)
{
    (void)state;
    return peer_farm_start(&farm, "report");
}

static int teardown(void **state)
{
    (void)state;
    return peer_farm_stop(&farm);
}

int main(void)
{
    snprintf(scene, sizeof scene, "%s/%s", mcs_test_source_dir(), SCENE_REL);
    snprintf(reference, sizeof reference, "%s/%s", mcs_test_source_dir(), REF_REL);
    mcs_test_bin_dir();
    if (system("command -v gnuplot >/dev/null 2>&1") != 0)
        mcs_test_skip("gnuplot is not installed (config/deps.sh installs gnuplot-nox)");
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_outputs), cmocka_unit_test(test_report),
        cmocka_unit_test(test_compare), cmocka_unit_test(test_compare_target_slack),
        cmocka_unit_test(test_errors),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
