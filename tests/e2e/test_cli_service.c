/*
 * test_cli_service: the service commands of `mcstat` against a real mcstatd (Unix socket and
 * 127.0.0.1 port 0) with one real mcstat-worker rendering the Cornell box at 32×32.
 *
 * `submit --wait` exits 0 once the job is done and prints its id (progress on stderr);
 * `status` lists it as done, `status JOB --json` gives the daemon's document; `fetch` writes
 * result.exr, stats.exr and convergence.csv equal byte for byte to the daemon's own files;
 * `health` exits 0. Usage errors exit 2 with a message naming the problem, failures (missing
 * scene or reference, no daemon, unknown job) exit 1 with one; `mcstat daemon` and
 * `mcstat worker` run mcstatd and mcstat-worker.
 */
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "test_daemon_peer.h"

#define SCENE_REL  "tests/scenes/cornell-box/scene.pbrt"
#define RUN_S      60.0 /* one command, --wait included */
#define JOB_RES    "32x32"
#define JOB_SPP    "8"
#define LAGGED_SPP "96" /* three adaptive iterations: uniform, uniform, lagged budgets */
#define EXIT_HELP  "exit status: 0 success, 1 "
#define NO_DAEMON  "unix:/nonexistent/mcstatd.sock"

static struct peer_farm farm;
static char scene[PEER_PATH_MAX];
static unsigned long long job_id;

/* One command line and what it must give. */
struct cmd_case {
    const char *args[MCS_TEST_MAX_ARGS + 1]; /* after "mcstat"; NULL-terminated */
    int status;
    const char *out_has, *err_has; /* substrings of stdout / stderr (NULL: unchecked) */
};

/* Run `mcstat args`; check the status and the substrings; returns stdout (malloc'ed). */
static char *run_case(const struct cmd_case *c)
{
    const char *out = mcs_test_tmp_path("cmd.out"), *err = mcs_test_tmp_path("cmd.err");
    char what[PEER_PATH_MAX] = "mcstat";
    for (const char *const *a = c->args; *a; a++)
        snprintf(what + strlen(what), sizeof what - strlen(what), " %s", *a);
    mcs_test_assert_status(mcs_test_run_bin("mcstat", c->args, NULL, out, err, RUN_S), c->status,
                           what, err);
    char *text[2] = {mcs_test_read_file(out), mcs_test_read_file(err)};
    const char *wanted[2] = {c->out_has, c->err_has};
    for (int i = 0; i < 2; i++)
        if (wanted[i] && !strstr(text[i], wanted[i]))
            fail_msg("%s: %s lacks \"%s\":\n%s", what, i ? "stderr" : "stdout", wanted[i], text[i]);
    free(text[1]);
    return text[0];
}

static void run_cases(const struct cmd_case *cases, size_t n)
{
    for (size_t i = 0; i < n; i++)
        free(run_case(&cases[i]));
}

static void test_submit_wait_status_fetch(void **state)
{
    (void)state;
    const struct cmd_case submit = {{"submit", scene, "--variant", "mcl", "--res", JOB_RES, "--spp",
                                     JOB_SPP, "--wait", "--connect", farm.unix_addr, NULL},
                                    0,
                                    NULL,
                                    "iteration 1"};
    char *out = run_case(&submit);
    job_id = strtoull(out, NULL, 10);
    free(out);
    assert_true(job_id > 0);
    char id[32], dir[PEER_PATH_MAX], theirs[2 * PEER_PATH_MAX], ours[2 * PEER_PATH_MAX];
    snprintf(id, sizeof id, "%llu", job_id);
    snprintf(dir, sizeof dir, "%s", mcs_test_tmp_path("fetched"));
    const struct cmd_case cases[] = {
        {{"status", "--connect", farm.tcp_addr, NULL}, 0, "done      mcl        32x32", NULL},
        {{"status", id, "--connect", farm.unix_addr, NULL}, 0, "done", NULL},
        {{"status", id, "--json", "--connect", farm.unix_addr, NULL},
         0,
         "\"state\":\"done\"",
         NULL},
        {{"fetch", id, "-o", dir, "--connect", farm.tcp_addr, NULL}, 0, "stats.exr", NULL},
        {{"health", "--connect", farm.tcp_addr, NULL}, 0, ": ok, up", NULL},
    };
    run_cases(cases, sizeof cases / sizeof cases[0]);
    static const char *const files[] = {"result.exr", "stats.exr", "convergence.csv"};
    for (size_t i = 0; i < sizeof files / sizeof files[0]; i++) {
        snprintf(theirs, sizeof theirs, "%s/jobs/%llu/%s", mcs_test_tmp_path("state"), job_id,
                 files[i]);
        snprintf(ours, sizeof ours, "%s/%s", dir, files[i]);
        peer_assert_same_file(ours, theirs);
    }
}

/* The guard setting travels as a job option: a job submitted with --guard off says so in
 * STATUS, and the default job is guarded. */
static void test_guard_option(void **state)
{
    (void)state;
    const struct cmd_case submit = {{"submit", scene, "--variant", "mcl", "--res", JOB_RES, "--spp",
                                     JOB_SPP, "--guard", "off", "--wait", "--connect",
                                     farm.unix_addr, NULL},
                                    0,
                                    NULL,
                                    NULL};
    char *out = run_case(&submit);
    char id[32];
    snprintf(id, sizeof id, "%llu", strtoull(out, NULL, 10));
    free(out);
    char on[32];
    snprintf(on, sizeof on, "%llu", job_id); /* test_submit_wait_status_fetch's job */
    const struct cmd_case cases[] = {
        {{"status", id, "--json", "--connect", farm.unix_addr, NULL}, 0, "\"guard\":false", NULL},
        {{"status", on, "--json", "--connect", farm.unix_addr, NULL}, 0, "\"guard\":true", NULL},
    };
    run_cases(cases, sizeof cases / sizeof cases[0]);
}

/* --lagged-budget travels as a job option: an adaptive job submitted with it runs to its end
 * and says so in STATUS; the default job is synchronous. */
static void test_lagged_budget_option(void **state)
{
    (void)state;
    const struct cmd_case submit = {{"submit", scene, "--variant", "asm+mcl", "--res", JOB_RES,
                                     "--spp", LAGGED_SPP, "--lagged-budget", "--wait", "--connect",
                                     farm.unix_addr, NULL},
                                    0,
                                    NULL,
                                    NULL};
    char *out = run_case(&submit);
    char id[32], sync[32];
    snprintf(id, sizeof id, "%llu", strtoull(out, NULL, 10));
    free(out);
    snprintf(sync, sizeof sync, "%llu", job_id); /* test_submit_wait_status_fetch's job */
    const struct cmd_case cases[] = {
        {{"status", id, "--json", "--connect", farm.unix_addr, NULL},
         0,
         "\"lagged_budget\":true",
         NULL},
        {{"status", id, "--connect", farm.unix_addr, NULL}, 0, "done", NULL},
        {{"status", sync, "--json", "--connect", farm.unix_addr, NULL},
         0,
         "\"lagged_budget\":false",
         NULL},
    };
    run_cases(cases, sizeof cases / sizeof cases[0]);
}

static void test_usage_errors(void **state)
{
    (void)state;
    const struct cmd_case cases[] = {
        {{"submit", "--help", NULL}, 0, EXIT_HELP, NULL},
        {{"status", "--help", NULL}, 0, EXIT_HELP, NULL},
        {{"health", "-h", NULL}, 0, EXIT_HELP, NULL},
        {{"fetch", "--help", NULL}, 0, EXIT_HELP, NULL},
        {{"submit", NULL}, 2, NULL, "mcstat submit: error: need a scene"},
        {{"submit", scene, NULL}, 2, NULL, "need --variant"},
        {{"submit", scene, "--variant", "nope", NULL}, 2, NULL, "unknown variant 'nope'"},
        {{"submit", scene, "--variant", "mcl", "--spp", "4", "--time", "2", NULL},
         2,
         NULL,
         "give one of --spp, --time and --threshold"},
        {{"submit", scene, "--variant", "mcl", "--spp", "0", NULL},
         2,
         NULL,
         "invalid value '0' for '--spp'"},
        {{"submit", scene, "--variant", "mcl", "--threshold", "-1", NULL},
         2,
         NULL,
         "invalid value '-1' for '--threshold'"},
        {{"submit", scene, "--variant", "mcl", "--res", "10", NULL},
         2,
         NULL,
         "invalid value '10' for '--res'"},
        {{"submit", scene, "--variant", "mcl", "--guard", "maybe", NULL},
         2,
         NULL,
         "--guard: expected on or off, got 'maybe'"},
        {{"submit", scene, "--variant", "mcl", "--bogus", NULL},
         2,
         NULL,
         "unknown option '--bogus'"},
        {{"submit", scene, "--variant", "mcl", "--wait=1", NULL},
         2,
         NULL,
         "option '--wait' takes no value"},
        {{"submit", scene, "extra", "--variant", "mcl", NULL},
         2,
         NULL,
         "unexpected argument 'extra'"},
        {{"status", "abc", NULL}, 2, NULL, "mcstat status: error: invalid value 'abc'"},
        {{"status", "1", "2", NULL}, 2, NULL, "unexpected argument '2'"},
        {{"status", "--connect", NULL}, 2, NULL, "missing value for '--connect'"},
        {{"fetch", "1", NULL}, 2, NULL, "mcstat fetch: error: need a job id and -o DIR"},
        {{"fetch", "1", "-o", NULL}, 2, NULL, "missing value for '-o'"},
        {{"health", "extra", NULL}, 2, NULL, "unexpected argument 'extra'"},
    };
    run_cases(cases, sizeof cases / sizeof cases[0]);
}

static void test_failures(void **state)
{
    (void)state;
    char missing[PEER_PATH_MAX], dir[PEER_PATH_MAX];
    snprintf(missing, sizeof missing, "%s", mcs_test_tmp_path("missing.pbrt"));
    snprintf(dir, sizeof dir, "%s", mcs_test_tmp_path("none"));
    const struct cmd_case cases[] = {
        {{"submit", missing, "--variant", "mcl", "--connect", farm.unix_addr, NULL},
         1,
         NULL,
         "mcstat submit: error: cannot open the scene"},
        {{"submit", scene, "--variant", "mcl", "--reference", missing, "--connect", farm.unix_addr,
          NULL},
         1,
         NULL,
         "cannot open the reference"},
        {{"submit", scene, "--variant", "mcl", "--connect", NO_DAEMON, NULL},
         1,
         NULL,
         "cannot connect to " NO_DAEMON},
        {{"status", "--connect", NO_DAEMON, NULL}, 1, NULL, "mcstat status: error: cannot connect"},
        {{"status", "--connect", "nowhere", NULL}, 1, NULL, "bad address 'nowhere'"},
        {{"health", "--connect", NO_DAEMON, NULL}, 1, NULL, "cannot connect"},
        {{"status", "999", "--connect", farm.unix_addr, NULL}, 1, NULL, "no job 999"},
        {{"fetch", "999", "-o", dir, "--connect", farm.unix_addr, NULL},
         1,
         NULL,
         "job 999 has no result to fetch"},
    };
    run_cases(cases, sizeof cases / sizeof cases[0]);
    assert_false(mcs_test_exists(mcs_test_tmp_path("none/result.exr")));
}

static void test_daemon_and_worker_run(void **state)
{
    (void)state;
    const struct cmd_case cases[] = {
        {{"daemon", "--help", NULL}, 0, "usage: mcstatd", NULL},
        {{"worker", "--help", NULL}, 0, "usage: mcstat worker --connect", NULL},
    };
    run_cases(cases, sizeof cases / sizeof cases[0]);
}

static int setup(void **state)
{
    (void)state;
    return peer_farm_start(&farm, "cli_service");
}

static int teardown(void **state)
{
    (void)state;
    return peer_farm_stop(&farm);
}

int main(void)
{
    snprintf(scene, sizeof scene, "%s/%s", mcs_test_source_dir(), SCENE_REL);
    mcs_test_bin_dir();
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_submit_wait_status_fetch),
        cmocka_unit_test(test_guard_option),
        cmocka_unit_test(test_lagged_budget_option),
        cmocka_unit_test(test_usage_errors),
        cmocka_unit_test(test_failures),
        cmocka_unit_test(test_daemon_and_worker_run),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
