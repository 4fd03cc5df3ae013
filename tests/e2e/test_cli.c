/*
 * test_cli: the `mcstat` command lines as a user meets them. Exit status 0 on success and for
 * --help, 1 on a missing input or a failed check, 2 on a usage error; messages on stderr
 * prefixed with the program name; every command's --help documents the exit status. And
 * `mcstat demo` run in a fresh directory: it writes its images under ./out/demo and exits 0,
 * and exits 1 when denoising does not reduce the error (the `noisy` variant returns its input);
 * either way no process it started outlives it.
 */
#include "mcs_test.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#define SCENE_REL      "tests/scenes/cornell-box/scene.pbrt"
#define RUN_TIMEOUT_S  60.0  /* a command-line check */
#define DEMO_TIMEOUT_S 120.0 /* a whole demo: render and denoise 256² at DEMO_SPP */
#define DEMO_SPP       "4"   /* enough for the denoiser to cut the error about 10x */
#define PATH_BYTES     4096
#define EXIT_HELP_LINE "exit status: 0 success, 1 "

static char scene[PATH_BYTES];

struct cli_case {
    const char *args[MCS_TEST_MAX_ARGS + 1]; /* after "mcstat"; NULL-terminated */
    int status;
    const char *out_has, *err_has; /* substrings of stdout / stderr (NULL: unchecked) */
};

/* Run one case; check its status and output. */
static void check_case(const struct cli_case *c)
{
    const char *out = mcs_test_tmp_path("case.out"), *err = mcs_test_tmp_path("case.err");
    const int status = mcs_test_run_bin("mcstat", c->args, NULL, out, err, RUN_TIMEOUT_S);
    char what[PATH_BYTES] = "mcstat";
    for (const char *const *a = c->args; *a; a++)
        snprintf(what + strlen(what), sizeof what - strlen(what), " %s", *a);
    mcs_test_assert_status(status, c->status, what, err);
    const char *files[2] = {out, err}, *wanted[2] = {c->out_has, c->err_has};
    for (int i = 0; i < 2; i++) {
        if (!wanted[i])
            continue;
        char *text = mcs_test_read_file(files[i]);
        if (!strstr(text, wanted[i]))
            fail_msg("%s: %s lacks \"%s\":\n%s", what, i ? "stderr" : "stdout", wanted[i], text);
        free(text);
    }
}

static void check_cases(const struct cli_case *cases, size_t n)
{
    for (size_t i = 0; i < n; i++)
        check_case(&cases[i]);
}

static void test_top_level(void **state)
{
    (void)state;
    const struct cli_case cases[] = {
        {{"--version", NULL}, 0, "mcstat ", NULL},
        {{"version", NULL}, 0, "mcstat ", NULL},
        {{NULL}, 2, NULL, "usage: mcstat"},
        {{"help", NULL}, 0, EXIT_HELP_LINE, NULL},
        {{"--help", NULL}, 0, "usage: mcstat", NULL},
        {{"frobnicate", NULL}, 2, NULL, "mcstat: error: unknown command 'frobnicate'"},
        {{"--frob", NULL}, 2, NULL, "mcstat: error: unknown option '--frob'"},
    };
    check_cases(cases, sizeof cases / sizeof cases[0]);
}

/* mcs_test_tmp_path(name) into a buffer of the caller's (that function's buffers rotate). */
static void tmp_path_copy(char dst[PATH_BYTES], const char *name)
{
    snprintf(dst, PATH_BYTES, "%s", mcs_test_tmp_path(name));
}

/* A small statistics file for the denoise command lines, at `path`. */
static void tiny_stats(char path[PATH_BYTES])
{
    tmp_path_copy(path, "tiny.exr");
    const char *args[] = {"render", scene, "--res", "32x32", "--spp", "2", "-q", "-o", path, NULL};
    mcs_test_assert_status(mcs_test_run_bin("mcstat", args, NULL, NULL, NULL, RUN_TIMEOUT_S), 0,
                           "mcstat render (tiny)", NULL);
}

static void test_denoise(void **state)
{
    (void)state;
    char in[PATH_BYTES], out[PATH_BYTES], missing[PATH_BYTES]; /* tmp_path's buffers rotate */
    tiny_stats(in);
    tmp_path_copy(out, "tiny-result.exr");
    tmp_path_copy(missing, "missing.exr");
    const struct cli_case cases[] = {
        {{"denoise", "--help", NULL}, 0, EXIT_HELP_LINE, NULL},
        {{"denoise", NULL}, 2, NULL, NULL},
        {{"denoise", in, NULL}, 2, NULL, NULL}, /* no -o */
        {{"denoise", in, "-o", out, "--bogus", NULL}, 2, NULL, "--bogus"},
        {{"denoise", in, "-o", out, "--variant", "nope", NULL}, 2, NULL, "nope"},
        {{"denoise", in, "-o", out, "--tile", "many", NULL}, 2, NULL, "many"},
        {{"denoise", in, "-o", NULL}, 2, NULL, NULL},
        {{"denoise", missing, "-o", out, NULL}, 1, NULL, "missing.exr"},
        {{"denoise", in, "-o", out, "--device", "cpu", NULL}, 0, NULL, NULL},
    };
    check_cases(cases, sizeof cases / sizeof cases[0]);
    assert_true(mcs_test_exists(out));
}

static void test_builtin_usage(void **state)
{
    (void)state;
    char missing[PATH_BYTES], dir[PATH_BYTES];
    tmp_path_copy(missing, "missing.pbrt");
    tmp_path_copy(dir, "d1");
    const struct cli_case cases[] = {
        {{"demo", "--help", NULL}, 0, EXIT_HELP_LINE, NULL},
        {{"demo", "-h", NULL}, 0, "usage: mcstat demo", NULL},
        {{"demo", "--bogus", NULL}, 2, NULL, "mcstat demo: error: unknown option '--bogus'"},
        {{"demo", "-x", NULL}, 2, NULL, "mcstat demo: error: unknown option '-x'"},
        {{"demo", "--out", NULL}, 2, NULL, "mcstat demo: error: missing value for '--out'"},
        {{"demo", "--help=1", NULL}, 2, NULL, "option '--help' takes no value"},
        {{"demo", "extra", NULL}, 2, NULL, "unexpected argument 'extra'"},
        {{"demo", "--variant", "nope", NULL}, 2, NULL, "unknown variant 'nope'"},
        {{"demo", "--scene", missing, "--out", dir, NULL}, 1, NULL, "missing.pbrt"},
        {{"metrics", "--help", NULL}, 0, EXIT_HELP_LINE, NULL},
        {{"metrics", "--frob", NULL}, 2, NULL, "mcstat metrics: error: unknown option '--frob'"},
        {{"metrics", "--json=1", "a", "b", NULL}, 2, NULL, "option '--json' takes no value"},
        {{"metrics", "a.exr", NULL}, 2, NULL, "mcstat metrics: error: need a test"},
        {{"metrics", missing, missing, NULL}, 1, NULL, "mcstat metrics: error:"},
        {{"render", "--help", NULL}, 0, EXIT_HELP_LINE, NULL},
    };
    check_cases(cases, sizeof cases / sizeof cases[0]);
}

/* Run `mcstat` ARGS (a demo) and check that nothing it started outlives it; its exit status. */
static int run_demo(const char *const *args, const char *cwd, const char *out, const char *err)
{
    const pid_t pid = mcs_test_spawn_bin("mcstat", args, cwd, out, err);
    const int status = mcs_test_wait(pid, DEMO_TIMEOUT_S);
    mcs_test_assert_group_gone(pid, "mcstat demo");
    return status;
}

/* `mcstat demo` with its default output directory, relative to a fresh working directory. */
static void test_demo_in_tmpdir(void **state)
{
    (void)state;
    const char *cwd = mcs_test_tmp_path("demo-run");
    assert_int_equal(mkdir(cwd, 0700), 0);
    const char *args[] = {"demo", "--spp", DEMO_SPP, NULL};
    const char *out = mcs_test_tmp_path("demo.out"), *err = mcs_test_tmp_path("demo.err");
    mcs_test_assert_status(run_demo(args, cwd, out, err), 0, "mcstat demo", err);
    char *text = mcs_test_read_file(out);
    print_message("%s", text);
    assert_non_null(strstr(text, "relMSE reduced"));
    free(text);
    assert_true(mcs_test_exists(mcs_test_tmp_path("demo-run/out/demo/statistics.exr")));
    assert_true(mcs_test_exists(mcs_test_tmp_path("demo-run/out/demo/denoised.exr")));
}

static void test_demo_fails_without_reduction(void **state)
{
    (void)state;
    const char *args[] = {
        "demo", "--spp", DEMO_SPP, "--variant", "noisy", "--out", mcs_test_tmp_path("demo-noisy"),
        NULL};
    const char *err = mcs_test_tmp_path("demo-noisy.err");
    mcs_test_assert_status(run_demo(args, NULL, NULL, err), 1, "mcstat demo --variant noisy", err);
    char *text = mcs_test_read_file(err);
    assert_non_null(strstr(text, "mcstat demo: error: noisy did not reduce the error"));
    free(text);
}

int main(void)
{
    snprintf(scene, sizeof scene, "%s/%s", mcs_test_source_dir(), SCENE_REL);
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_top_level),
        cmocka_unit_test(test_denoise),
        cmocka_unit_test(test_builtin_usage),
        cmocka_unit_test(test_demo_in_tmpdir),
        cmocka_unit_test(test_demo_fails_without_reduction),
    };
    return mcs_test_run_in_tmpdir("cli", tests, sizeof tests / sizeof tests[0]);
}
