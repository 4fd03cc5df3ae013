/*
 * test_daemon_budget_window: mcstatd builds the budget's program for its configured
 * budget_radius together with the denoise engine, before any job asks for a budget, so the
 * first adaptive iteration does not wait for a kernel compile. The engine's ready line is
 * logged on the loop after the pool thread built both programs, so when it is in the log the
 * budget's line must be there already. The OpenCL device (PoCL), since the C reference
 * builds no program.
 */
#include "test_daemon_peer.h"

#define RADIUS          "7"       /* not the default, so the line names the configured value */
#define ENGINE_READY    " (open " /* the engine ready line: "(open N ms, build N ms)" */
#define ENGINE_FAILED   "jobs fail until a restart"
#define BUDGET_BUILT    "budget program for radius " RADIUS " built"
#define POLL_US         100000
#define BUILD_TIMEOUT_S 600.0 /* a cold PoCL cache on two loaded cores */

/* The daemon's stderr once the engine has settled (heap), or NULL after the timeout. */
static char *log_after_engine(const struct peer_daemon *d)
{
    for (double waited = 0; waited < BUILD_TIMEOUT_S; waited += POLL_US / 1e6) {
        char *text = mcs_test_read_file(d->err);
        if (text && (strstr(text, ENGINE_READY) || strstr(text, ENGINE_FAILED)))
            return text;
        free(text);
        usleep(POLL_US);
    }
    return NULL;
}

static void test_budget_program_built_with_engine(void **state)
{
    (void)state;
    const char *const sets[] = {"budget_radius=" RADIUS, "log_level=info", "device=auto", NULL};
    /* PoCL's compiler (LLVM) installs its own alternate signal stack on the pool thread that
     * builds the kernels; ASan then fails to unmap its own one when that thread exits. */
    peer_asan_option("use_sigaltstack=0");
    struct peer_daemon dmn;
    peer_daemon_start(&dmn, mcs_test_tmp_path("state"), sets);
    char *text = log_after_engine(&dmn);
    peer_daemon_stop(&dmn);
    if (!text)
        fail_msg("the engine did not settle in %.0f s", BUILD_TIMEOUT_S);
    if (!strstr(text, ENGINE_READY))
        fail_msg("the denoise engine failed: %s", text);
    if (!strstr(text, BUDGET_BUILT))
        fail_msg("engine ready without the budget's program (\"%s\"): %s", BUDGET_BUILT, text);
    free(text);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_budget_program_built_with_engine),
    };
    return mcs_test_run_in_tmpdir("daemon_budget_window", tests, sizeof tests / sizeof tests[0]);
}
