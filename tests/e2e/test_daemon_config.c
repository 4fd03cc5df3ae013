/*
 * test_daemon_config: mcstatd refuses an out-of-range budget_radius at start, from --set and
 * from a config file, with exit status 2 and a message naming the key, the value and the
 * range (line included for a file); the range's ends start a daemon.
 */
#include "test_daemon_peer.h"

#define EXIT_CONFIG 2 /* mcstatd's status for a bad setting */
#define RADIUS_MIN  "1"
#define RADIUS_MAX  "20"

/* mcstatd with args; it must exit EXIT_CONFIG and its stderr contain every string of want. */
static void expect_refused(const char *const *args, const char *const *want)
{
    const char *err = mcs_test_tmp_path("config.err");
    const int st = mcs_test_run_bin("mcstatd", args, NULL, NULL, err, PEER_DAEMON_START_S);
    mcs_test_assert_status(st, EXIT_CONFIG, args[1], err);
    char *text = mcs_test_read_file(err);
    for (size_t i = 0; want[i]; i++)
        if (!strstr(text, want[i]))
            fail_msg("%s: stderr lacks \"%s\": %s", args[1], want[i], text);
    free(text);
}

static void test_budget_radius_refused(void **state)
{
    (void)state;
    const char *sd = mcs_test_tmp_path("state");
    const char *const bad[] = {"budget_radius=0", "budget_radius=21", "budget_radius=-3",
                               "budget_radius=1000000000000"};
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        const char *args[] = {"--set", bad[i], "--state-dir", sd, "--device", "cpu", NULL};
        const char *want[] = {"mcstatd", "budget_radius",
                              "outside [" RADIUS_MIN ", " RADIUS_MAX "]",
                              bad[i] + strlen("budget_radius="), NULL};
        expect_refused(args, want);
    }
    const char *args[] = {"--set", "budget_radius=ten", "--state-dir", sd, NULL};
    const char *want[] = {"budget_radius", "'ten' is not an integer", NULL};
    expect_refused(args, want);

    char conf[PEER_PATH_MAX];
    snprintf(conf, sizeof conf, "%s", mcs_test_tmp_path("bad.conf"));
    FILE *f = fopen(conf, "w");
    assert_non_null(f);
    fputs("[mcstatd]\n# a comment\nbudget_radius = 0\n", f);
    assert_int_equal(fclose(f), 0);
    const char *fargs[] = {"--config", conf, "--state-dir", sd, NULL};
    const char *fwant[] = {conf, "budget_radius", "outside", "(line 3)", NULL};
    expect_refused(fargs, fwant);
}

static void test_budget_radius_ends_accepted(void **state)
{
    (void)state;
    const char *const ends[] = {"budget_radius=" RADIUS_MIN, "budget_radius=" RADIUS_MAX};
    for (size_t i = 0; i < sizeof ends / sizeof ends[0]; i++) {
        const char *const sets[] = {ends[i], NULL};
        struct peer_daemon dmn;
        peer_daemon_start(&dmn, mcs_test_tmp_path("state-ok"), sets);
        struct peer client;
        peer_open(&client, peer_connect_tcp(dmn.port), MCS_ROLE_CLIENT);
        peer_health_ok(&client);
        peer_close(&client);
        peer_daemon_stop(&dmn);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_budget_radius_refused),
        cmocka_unit_test(test_budget_radius_ends_accepted),
    };
    return mcs_test_run_in_tmpdir("daemon_config", tests, sizeof tests / sizeof tests[0]);
}
