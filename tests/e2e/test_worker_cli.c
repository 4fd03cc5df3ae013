/*
 * test_worker_cli: mcstat-worker's command line — --help exits 0 with the usage on stdout;
 * bad usage exits 2 with one message on stderr prefixed "mcstat-worker:"; with no daemon to
 * reach it keeps retrying and still stops with status 0 on SIGTERM.
 */
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "mcs_test.h"

#define CLI_TIMEOUT_S 20.0 /* one run */
#define RETRY_NAP_MS  300  /* long enough for a few failed connects with backoff */
#define NS_PER_MS     1000000L
#define EXIT_USAGE    2

/* Run mcstat-worker with args; expect `status` and, on stderr, `needle` (NULL: nothing). */
static void expect(const char *const *args, int status, const char *needle)
{
    const char *out = mcs_test_tmp_path("out"), *err = mcs_test_tmp_path("err");
    int st = mcs_test_run_bin("mcstat-worker", args, NULL, out, err, CLI_TIMEOUT_S);
    mcs_test_assert_status(st, status, args[0] ? args[0] : "(no arguments)", err);
    char *text = mcs_test_read_file(err);
    if (needle) {
        assert_non_null(strstr(text, "mcstat-worker: "));
        assert_non_null(strstr(text, needle));
    } else {
        assert_string_equal(text, "");
    }
    free(text);
}

static void test_help(void **state)
{
    (void)state;
    const char *args[] = {"--help", NULL};
    expect(args, 0, NULL);
    char *text = mcs_test_read_file(mcs_test_tmp_path("out"));
    assert_non_null(strstr(text, "usage: mcstat worker --connect"));
    assert_non_null(strstr(text, "exit status"));
    free(text);
}

static void test_bad_usage(void **state)
{
    (void)state;
    const char *none[] = {NULL};
    expect(none, EXIT_USAGE, "no daemon given");
    const char *unknown[] = {"--bogus", NULL};
    expect(unknown, EXIT_USAGE, "unknown option '--bogus'");
    const char *missing[] = {"--connect", NULL};
    expect(missing, EXIT_USAGE, "missing value for '--connect'");
    const char *addr[] = {"--connect", "localhost", NULL};
    expect(addr, EXIT_USAGE, "neither HOST:PORT nor unix:PATH");
    const char *port[] = {"--connect", "127.0.0.1:70000", NULL};
    expect(port, EXIT_USAGE, "port '70000'");
    const char *threads[] = {"--connect", "127.0.0.1:1", "--threads", "0", NULL};
    expect(threads, EXIT_USAGE, "--threads: '0'");
    const char *level[] = {"--connect", "127.0.0.1:1", "--log-level", "loud", NULL};
    expect(level, EXIT_USAGE, "--log-level");
    const char *extra[] = {"--connect", "127.0.0.1:1", "stray", NULL};
    expect(extra, EXIT_USAGE, "unexpected argument 'stray'");
}

static void test_sigterm_while_retrying(void **state)
{
    (void)state;
    const char *err = mcs_test_tmp_path("retry.err");
    char addr[1100];
    snprintf(addr, sizeof addr, "unix:%s", mcs_test_tmp_path("no-daemon.sock"));
    const char *argv[] = {mcs_test_bin("mcstat-worker"), "--connect", addr, NULL};
    pid_t pid = mcs_test_spawn(argv, NULL, NULL, err);
    struct timespec ts = {0, RETRY_NAP_MS * NS_PER_MS};
    nanosleep(&ts, NULL);
    kill(pid, SIGTERM);
    mcs_test_assert_status(mcs_test_wait(pid, CLI_TIMEOUT_S), 0, "mcstat-worker after SIGTERM",
                           err);
    char *text = mcs_test_read_file(err);
    assert_non_null(strstr(text, "retrying with backoff"));
    free(text);
}

int main(void)
{
    mcs_test_bin_dir();
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_help),
        cmocka_unit_test(test_bad_usage),
        cmocka_unit_test(test_sigterm_while_retrying),
    };
    return mcs_test_run_in_tmpdir("worker_cli", tests, sizeof tests / sizeof tests[0]);
}
