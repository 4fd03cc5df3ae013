/*
 * test_signals: `kill -TERM` of the `mcstat` process a user started stops the work. For
 * `mcstat render` (which becomes mcstat-render, same PID) and for `mcstat demo` (which starts
 * mcstatd and workers and must stop them), SIGTERM of a long render ends the process by that
 * signal, leaves no process of its group running, and no output file appears.
 */
#include "mcs_test.h"

#include <dirent.h>
#include <signal.h>
#include <stdio.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>

#define SCENE_REL        "tests/scenes/cornell-box/scene.pbrt"
#define LONG_SPP         "100000"  /* minutes of rendering: only a signal ends it in time */
#define STARTUP_NS       700000000 /* 0.7 s: rendering (or the demo's start-up) is under way */
#define AFTERMATH_NS     300000000 /* 0.3 s: time for a stray writer to show itself */
#define STOP_TIMEOUT_S   30.0      /* from SIGTERM to the end of the process */
#define SIGNAL_EXIT_BASE 128       /* mcs_test_wait: status of a process ended by a signal */
#define PATH_BYTES       4096

static char scene[PATH_BYTES];

static void sleep_ns(long ns)
{
    const struct timespec ts = {0, ns};
    nanosleep(&ts, NULL);
}

/* Number of entries in `dir` other than . and .. (0 when it does not exist). */
static int entries(const char *dir)
{
    DIR *d = opendir(dir);
    if (!d)
        return 0;
    int n = 0;
    for (struct dirent *e; (e = readdir(d));)
        n += strcmp(e->d_name, ".") != 0 && strcmp(e->d_name, "..") != 0;
    closedir(d);
    return n;
}

/* Start mcstat with args, SIGTERM it once started, and check that everything stopped and
 * that `out_dir` stays empty. */
static void term_and_check(const char *const *args, const char *out_dir)
{
    const pid_t pid = mcs_test_spawn_bin("mcstat", args, NULL, NULL, mcs_test_tmp_path("term.err"));
    sleep_ns(STARTUP_NS);
    assert_int_equal(kill(pid, SIGTERM), 0);
    const int status = mcs_test_wait(pid, STOP_TIMEOUT_S);
    mcs_test_assert_group_gone(pid, args[0]);
    assert_int_equal(status, SIGNAL_EXIT_BASE + SIGTERM);
    sleep_ns(AFTERMATH_NS);
    assert_int_equal(entries(out_dir), 0);
}

static void test_term_render(void **state)
{
    (void)state;
    const char *dir = mcs_test_tmp_path("render");
    assert_int_equal(mkdir(dir, 0700), 0);
    const char *args[] = {
        "render", scene, "--spp", LONG_SPP, "-q", "-o", mcs_test_tmp_path("render/stats.exr"),
        NULL};
    term_and_check(args, dir);
}

static void test_term_demo(void **state)
{
    (void)state;
    const char *dir = mcs_test_tmp_path("demo");
    const char *args[] = {"demo", "--spp", LONG_SPP, "--out", dir, NULL};
    term_and_check(args, dir);
}

int main(void)
{
    snprintf(scene, sizeof scene, "%s/%s", mcs_test_source_dir(), SCENE_REL);
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_term_render),
        cmocka_unit_test(test_term_demo),
    };
    return mcs_test_run_in_tmpdir("signals", tests, sizeof tests / sizeof tests[0]);
}
