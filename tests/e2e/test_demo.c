/*
 * test_demo: `mcstat demo`, the README's main job, over the wire. It starts mcstatd and two
 * mcstat-worker processes on a Unix socket in a temporary directory under $TMPDIR, renders the
 * Cornell box with asm+mcl, prints each iteration and the error against the shipped
 * reference, fetches its outputs into --out and exits 0 — leaving no process of its group
 * running and no temporary directory behind. SIGTERM while the job renders stops every
 * process it started, removes the temporary directory, and the demo dies of the signal.
 */
#include "mcs_test.h"

#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#define DEMO_SPP         "16" /* one uniform iteration: the test stays well under 90 s */
#define DEMO_LONG_SPP    "100000"
#define DEMO_TIMEOUT_S   90.0
#define STOP_TIMEOUT_S   40.0 /* SIGTERM to the end: the workers finish their tiles */
#define SIGNAL_EXIT_BASE 128  /* mcs_test_wait: status of a process ended by a signal */
#define POLL_NS          50000000L
#define PATH_BYTES       4096

/* The demo's $TMPDIR holds nothing any more: rmdir succeeds only on an empty directory. */
static void assert_tmp_empty(const char *dir)
{
    if (rmdir(dir) != 0)
        fail_msg("%s is not empty: the demo left its temporary directory", dir);
}

/* A fresh $TMPDIR for the demo (children inherit it). */
static const char *demo_tmpdir(const char *name)
{
    const char *dir = mcs_test_tmp_path(name);
    assert_int_equal(mkdir(dir, 0700), 0);
    assert_int_equal(setenv("TMPDIR", dir, 1), 0);
    return dir;
}

/* No process of the group of pid (the demo, reaped) is left; kills any before failing. */
static void assert_group_gone(pid_t pid)
{
    const int left = kill(-pid, 0) == 0;
    if (left)
        kill(-pid, SIGKILL);
    assert_false(left);
}

static void assert_has(const char *path, const char *needle)
{
    char *text = mcs_test_read_file(path);
    if (!strstr(text, needle))
        fail_msg("%s lacks \"%s\":\n%s", path, needle, text);
    free(text);
}

static void test_demo_end_to_end(void **state)
{
    (void)state;
    char tmp[PATH_BYTES], out_dir[PATH_BYTES], path[2 * PATH_BYTES];
    snprintf(tmp, sizeof tmp, "%s", demo_tmpdir("demo-tmp"));
    snprintf(out_dir, sizeof out_dir, "%s", mcs_test_tmp_path("demo-out"));
    const char *argv[] = {
        mcs_test_bin("mcstat"), "demo", "--spp", DEMO_SPP, "--out", out_dir, NULL};
    const char *out = mcs_test_tmp_path("demo.out"), *err = mcs_test_tmp_path("demo.err");
    const pid_t pid = mcs_test_spawn(argv, NULL, out, err);
    mcs_test_assert_status(mcs_test_wait(pid, DEMO_TIMEOUT_S), 0, "mcstat demo", err);
    assert_group_gone(pid);
    char *text = mcs_test_read_file(out);
    print_message("%s", text);
    free(text);
    assert_has(out, "mcstatd and 2 workers");
    assert_has(out, "   iteration  1     16.0 spp");
    assert_has(out, "relMSE reduced");
    static const char *const files[] = {"denoised.exr", "statistics.exr", "convergence.csv"};
    for (size_t i = 0; i < sizeof files / sizeof files[0]; i++) {
        snprintf(path, sizeof path, "%s/%s", out_dir, files[i]);
        assert_true(mcs_test_exists(path));
    }
    assert_tmp_empty(tmp);
}

/* Start a long demo writing into out_dir and return once its job is submitted (daemon and
 * workers running). */
static pid_t demo_start_long(const char *out_dir, const char *out, const char *err)
{
    const char *argv[] = {
        mcs_test_bin("mcstat"), "demo", "--spp", DEMO_LONG_SPP, "--out", out_dir, NULL};
    const pid_t pid = mcs_test_spawn(argv, NULL, out, err);
    const struct timespec nap = {0, POLL_NS};
    int submitted = 0;
    for (double t = 0; t < DEMO_TIMEOUT_S && !submitted; t += POLL_NS / 1e9) {
        nanosleep(&nap, NULL);
        char *text = mcs_test_read_file(out);
        submitted = strstr(text, "== Job") != NULL;
        free(text);
    }
    if (!submitted) {
        char *text = mcs_test_read_file(err);
        kill(-pid, SIGKILL);
        fail_msg("the demo did not submit its job in %g s:\n%s", DEMO_TIMEOUT_S, text);
    }
    return pid;
}

/* True once no process of the group of pid is left, polled for up to STOP_TIMEOUT_S. */
static int group_ends(pid_t pid)
{
    const struct timespec nap = {0, POLL_NS};
    for (double t = 0; t < STOP_TIMEOUT_S; t += POLL_NS / 1e9) {
        if (kill(-pid, 0) != 0)
            return 1;
        nanosleep(&nap, NULL);
    }
    return 0;
}

/* SIGKILL of the demo itself, which can stop nothing: its daemon and workers get SIGTERM from
 * the kernel (parent-death signal), checkpoint or finish their lease, and exit. */
static void test_demo_sigkill_leaves_no_orphans(void **state)
{
    (void)state;
    char out_dir[PATH_BYTES];
    demo_tmpdir("kill-tmp"); /* a demo killed outright cannot remove its temporary directory */
    snprintf(out_dir, sizeof out_dir, "%s", mcs_test_tmp_path("kill-out"));
    char out[PATH_BYTES], err[PATH_BYTES]; /* mcs_test_tmp_path's buffers are reused */
    snprintf(out, sizeof out, "%s", mcs_test_tmp_path("kill.out"));
    snprintf(err, sizeof err, "%s", mcs_test_tmp_path("kill.err"));
    const pid_t pid = demo_start_long(out_dir, out, err);
    assert_int_equal(kill(pid, SIGKILL), 0);
    mcs_test_wait(pid, STOP_TIMEOUT_S);
    const int ended = group_ends(pid);
    assert_group_gone(pid);
    assert_true(ended);
}

static void test_demo_sigterm_mid_job(void **state)
{
    (void)state;
    char tmp[PATH_BYTES], out_dir[PATH_BYTES];
    snprintf(tmp, sizeof tmp, "%s", demo_tmpdir("term-tmp"));
    snprintf(out_dir, sizeof out_dir, "%s", mcs_test_tmp_path("term-out"));
    char out[PATH_BYTES], err[PATH_BYTES];
    snprintf(out, sizeof out, "%s", mcs_test_tmp_path("term.out"));
    snprintf(err, sizeof err, "%s", mcs_test_tmp_path("term.err"));
    const pid_t pid = demo_start_long(out_dir, out, err);
    assert_int_equal(kill(pid, SIGTERM), 0);
    const int status = mcs_test_wait(pid, STOP_TIMEOUT_S);
    assert_group_gone(pid);
    mcs_test_assert_status(status, SIGNAL_EXIT_BASE + SIGTERM, "mcstat demo after SIGTERM", err);
    assert_tmp_empty(tmp);
    assert_false(mcs_test_exists(out_dir)); /* nothing was fetched */
}

static void test_demo_usage(void **state)
{
    (void)state;
    static const char *const cases[][MCS_TEST_MAX_ARGS] = {
        {"demo", "--spp", "4", "--time", "3", NULL},
        {"demo", "--workers", "0", NULL},
        {"demo", "--threads", "x", NULL},
        {"demo", "--keep=1", NULL},
    };
    static const char *const messages[] = {
        "give --spp or --time, not both", "invalid value '0' for '--workers'",
        "invalid value 'x' for '--threads'", "option '--keep' takes no value"};
    const char *err = mcs_test_tmp_path("usage.err");
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        mcs_test_assert_status(
            mcs_test_run_bin("mcstat", cases[i], NULL, NULL, err, DEMO_TIMEOUT_S), 2, messages[i],
            err);
        assert_has(err, messages[i]);
    }
}

int main(void)
{
    mcs_test_bin_dir();
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_demo_usage),
        cmocka_unit_test(test_demo_end_to_end),
        cmocka_unit_test(test_demo_sigterm_mid_job),
        cmocka_unit_test(test_demo_sigkill_leaves_no_orphans),
    };
    return mcs_test_run_in_tmpdir("demo", tests, sizeof tests / sizeof tests[0]);
}
