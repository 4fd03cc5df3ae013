/*
 * test_reference: `mcstat reference`, a resumable long uniform render. A 32×32 reference of
 * the Cornell box run straight through and one stopped by SIGTERM midway and run again give
 * bit-identical pixels; the rerun resumes from the daemon's checkpoint (its first progress
 * line is already past 0 spp) instead of starting over; the progress line and the render's
 * own relMSE estimate appear; a state made for other options is refused; a finished run
 * removes OUT.state; usage errors exit 2 and a missing scene exits 1.
 */
#include "mcs_test.h"

#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "mcs_exr.h"

#define SCENE_REL        "tests/scenes/cornell-box/scene.pbrt"
#define REF_SPP          "128" /* 16 iterations of 8 spp: a few seconds at 32×32 */
#define REF_SPP_OTHER    "32"
#define REF_TARGET_TEXT  "/128 spp"
#define REF_RES          "32x32"
#define REF_TIMEOUT_S    60.0
#define STOP_TIMEOUT_S   40.0
#define KILL_AT_SPP      32.0  /* SIGTERM once the run is at least this far ... */
#define KILL_BEFORE_SPP  96.0  /* ... and still this far from its end */
#define SIGNAL_EXIT_BASE 128
#define POLL_NS          20000000L
#define PATH_BYTES       4096
#define NS_PER_S         1e9

static void assert_has(const char *path, const char *needle)
{
    char *text = mcs_test_read_file(path);
    if (!strstr(text, needle))
        fail_msg("%s lacks \"%s\":\n%s", path, needle, text);
    free(text);
}

static const char *scene_path(void)
{
    static char path[PATH_BYTES];
    snprintf(path, sizeof path, "%s/%s", mcs_test_source_dir(), SCENE_REL);
    return path;
}

/* The greatest and the first mean spp of the progress lines ("[###...] S/T spp ...") in text. */
static void progress_spp(const char *text, double *first, double *max)
{
    *first = -1;
    *max = -1;
    for (const char *p = strchr(text, '['); p; p = strchr(p + 1, '[')) {
        const char *close = strchr(p, ']');
        double spp;
        if (!close || sscanf(close + 1, " %lf/", &spp) != 1)
            continue;
        if (*first < 0)
            *first = spp;
        if (spp > *max)
            *max = spp;
    }
}

/* Run `mcstat reference SCENE -o out --spp spp --res REF_RES`; its exit status. */
static int run_reference(const char *out, const char *spp, const char *err)
{
    const char *args[] = {"reference", scene_path(), "-o", out, "--spp", spp, "--res", REF_RES,
                          NULL};
    return mcs_test_run_bin("mcstat", args, NULL, NULL, err, REF_TIMEOUT_S);
}

/* The pixels of the EXR's default layer (planar RGB), malloc'ed. */
static float *read_pixels(const char *path, uint32_t *w, uint32_t *h)
{
    char err[MCS_ERR_LEN];
    float *rgb = NULL;
    if (mcs_exr_read_rgb(path, NULL, MCS_EXR_RGB_PLANAR, &rgb, w, h, err) != MCS_OK)
        fail_msg("%s", err);
    return rgb;
}

/* Start a reference and SIGTERM it midway; it dies of the signal and keeps its state. */
static void interrupt_midway(const char *out, const char *err)
{
    const char *args[] = {"reference", scene_path(), "-o", out, "--spp", REF_SPP, "--res", REF_RES,
                          NULL};
    const pid_t pid = mcs_test_spawn_bin("mcstat", args, NULL, NULL, err);
    const struct timespec nap = {0, POLL_NS};
    double first = -1, max = -1;
    for (double t = 0; t < REF_TIMEOUT_S && max < KILL_AT_SPP; t += POLL_NS / NS_PER_S) {
        nanosleep(&nap, NULL);
        char *text = mcs_test_read_file(err);
        progress_spp(text, &first, &max);
        free(text);
    }
    assert_int_equal(kill(pid, SIGTERM), 0);
    if (!(max >= KILL_AT_SPP && max < KILL_BEFORE_SPP))
        fail_msg("SIGTERM at %.1f spp, not between %.0f and %.0f", max, KILL_AT_SPP,
                 KILL_BEFORE_SPP);
    const int status = mcs_test_wait(pid, STOP_TIMEOUT_S);
    mcs_test_assert_group_gone(pid, "mcstat reference after SIGTERM");
    mcs_test_assert_status(status, SIGNAL_EXIT_BASE + SIGTERM, "mcstat reference after SIGTERM",
                           err);
    assert_has(err, "run the same command again to resume");
}

static void test_reference_resume(void **state)
{
    (void)state;
    char straight[PATH_BYTES], resumed[PATH_BYTES], st[PATH_BYTES + sizeof ".state"];
    snprintf(straight, sizeof straight, "%s", mcs_test_tmp_path("straight.exr"));
    snprintf(resumed, sizeof resumed, "%s", mcs_test_tmp_path("resumed.exr"));
    const char *err = mcs_test_tmp_path("straight.err");
    mcs_test_assert_status(run_reference(straight, REF_SPP, err), 0, "mcstat reference", err);
    assert_has(err, "128.0" REF_TARGET_TEXT);
    assert_has(err, "est. relMSE ");
    snprintf(st, sizeof st, "%s.state", straight);
    assert_false(mcs_test_exists(st));

    interrupt_midway(resumed, mcs_test_tmp_path("term.err"));
    snprintf(st, sizeof st, "%s.state", resumed);
    assert_true(mcs_test_exists(st));
    const char *other = mcs_test_tmp_path("other.err");
    mcs_test_assert_status(run_reference(resumed, REF_SPP_OTHER, other), 1, "other options", other);
    assert_has(other, "was made for 'spp " REF_SPP "'");

    const char *again = mcs_test_tmp_path("again.err");
    mcs_test_assert_status(run_reference(resumed, REF_SPP, again), 0, "the rerun", again);
    assert_has(again, "resuming");
    char *text = mcs_test_read_file(again);
    double first, max;
    progress_spp(text, &first, &max);
    free(text);
    if (!(first >= KILL_AT_SPP))
        fail_msg("the rerun started at %.1f spp: it did not resume", first);
    assert_false(mcs_test_exists(st));

    uint32_t w1, h1, w2, h2;
    float *a = read_pixels(straight, &w1, &h1), *b = read_pixels(resumed, &w2, &h2);
    assert_int_equal(w1, 32);
    assert_int_equal(h1, 32);
    assert_int_equal(w2, w1);
    assert_int_equal(h2, h1);
    assert_memory_equal(a, b, sizeof(float) * 3 * w1 * h1);
    free(a);
    free(b);
}

/* The estimate printed at the end is a number in (0, 1). */
static void test_reference_estimate(void **state)
{
    (void)state;
    const char *out = mcs_test_tmp_path("estimate.out"), *err = mcs_test_tmp_path("estimate.err");
    const char *args[] = {"reference", scene_path(), "-o", mcs_test_tmp_path("estimate.exr"),
                          "--spp", REF_SPP_OTHER, "--res", REF_RES, NULL};
    mcs_test_assert_status(mcs_test_run_bin("mcstat", args, NULL, out, err, REF_TIMEOUT_S), 0,
                           "mcstat reference", err);
    char *text = mcs_test_read_file(out);
    const char *at = strstr(text, "estimated relMSE ");
    double est = at ? strtod(at + strlen("estimated relMSE "), NULL) : NAN;
    free(text);
    if (!(est > 0 && est < 1))
        fail_msg("estimated relMSE %g not in (0, 1)", est);
}

static void test_reference_errors(void **state)
{
    (void)state;
    static const char *const usage[][MCS_TEST_MAX_ARGS] = {
        {"reference", NULL},
        {"reference", "scene.pbrt", NULL},
        {"reference", "scene.pbrt", "-o", "x.exr", "--res", "0x4", NULL},
        {"reference", "scene.pbrt", "-o", "x.exr", "--spp", "many", NULL},
        {"reference", "scene.pbrt", "-o", "x.exr", "--bogus", NULL},
        {"reference", "a.pbrt", "b.pbrt", "-o", "x.exr", NULL},
    };
    static const char *const messages[] = {
        "missing SCENE", "missing -o OUT.exr", "invalid value '0x4' for '--res'",
        "invalid value 'many' for '--spp'", "unknown option '--bogus'", "unexpected argument"};
    const char *err = mcs_test_tmp_path("usage.err");
    for (size_t i = 0; i < sizeof usage / sizeof usage[0]; i++) {
        mcs_test_assert_status(mcs_test_run_bin("mcstat", usage[i], NULL, NULL, err, REF_TIMEOUT_S),
                               2, messages[i], err);
        assert_has(err, messages[i]);
    }
    static const char *const missing[] = {"reference", "no-such-scene.pbrt", "-o", "x.exr", NULL};
    mcs_test_assert_status(mcs_test_run_bin("mcstat", missing, NULL, NULL, err, REF_TIMEOUT_S), 1,
                           "a missing scene", err);
    assert_false(mcs_test_exists("x.exr.state"));
}

int main(void)
{
    mcs_test_bin_dir();
    mcs_test_source_dir();
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_reference_errors),
        cmocka_unit_test(test_reference_estimate),
        cmocka_unit_test(test_reference_resume),
    };
    return mcs_test_run_in_tmpdir("reference", tests, sizeof tests / sizeof tests[0]);
}
