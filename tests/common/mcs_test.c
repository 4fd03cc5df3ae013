/* mcs_test: skip handling, shared-data lookup and tolerance assertions for the tests. */
#include "mcs_test.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <sys/stat.h>

#define PATH_BYTES 4096

_Noreturn void mcs_test_skip(const char *why)
{
    printf("SKIPPED: %s\n", why);
    fflush(stdout);
    exit(MCS_TEST_SKIP_CODE);
}

static int is_dir(const char *path)
{
    struct stat sb;
    return stat(path, &sb) == 0 && S_ISDIR(sb.st_mode);
}

const char *mcs_test_shared_dir(void)
{
    static char path[PATH_BYTES];
    const char *env = getenv("MCSTAT_SHARED_DIR");
    if (env && *env)
        snprintf(path, sizeof path, "%s", env);
    else
        snprintf(path, sizeof path, "%s/../shared", mcs_test_source_dir());
    if (!is_dir(path)) {
        char why[PATH_BYTES + 64];
        snprintf(why, sizeof why, "shared data directory %s is absent", path);
        mcs_test_skip(why);
    }
    return path;
}

const char *mcs_test_source_dir(void)
{
    const char *env = getenv("MCSTAT_SOURCE_DIR");
    if (!env || !*env)
        mcs_test_skip("MCSTAT_SOURCE_DIR is not set (run the test through ctest)");
    return env;
}

const char *mcs_test_bin_dir(void)
{
    const char *env = getenv("MCSTAT_BIN_DIR");
    if (!env || !*env)
        mcs_test_skip("MCSTAT_BIN_DIR is not set (run the test through ctest)");
    return env;
}

void mcs_assert_close_impl(double a, double b, double tol, double scale, const char *what,
                           const char *file, int line)
{
    const double err = fabs(a - b);
    if (!(err <= tol * scale)) {
        print_error("%s: %.17g vs %.17g (|diff| %.3g > %.3g)\n", what, a, b, err, tol * scale);
        _fail(file, line);
    }
}
