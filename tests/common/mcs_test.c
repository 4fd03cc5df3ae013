/* mcs_test: skip handling, shared-data lookup and tolerance assertions for the tests. */
#include "mcs_test.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <sys/stat.h>
#include <unistd.h>

#define PATH_BYTES           4096
#define TMPDIR_BYTES         1024 /* leaves room for a file name within PATH_BYTES */
#define TMP_LIVE_PATHS       4    /* mcs_test_tmp_path buffers in rotation */
#define XORSHIFT_MULT        0x2545F4914F6CDD1Dull /* xorshift64* output multiplier */
#define DOUBLE_MANTISSA_BITS 53

static char tmpdir[TMPDIR_BYTES];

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

uint32_t mcs_test_rng_u32(struct mcs_test_rng *r)
{
    r->state ^= r->state >> 12;
    r->state ^= r->state << 25;
    r->state ^= r->state >> 27;
    return (uint32_t)((r->state * XORSHIFT_MULT) >> 32);
}

double mcs_test_rng_uniform(struct mcs_test_rng *r)
{
    const uint64_t hi = mcs_test_rng_u32(r), lo = mcs_test_rng_u32(r);
    const uint64_t bits = ((hi << 32) | lo) >> (64 - DOUBLE_MANTISSA_BITS);
    return ldexp((double)bits, -DOUBLE_MANTISSA_BITS);
}

int mcs_test_tmpdir_create(const char *tag)
{
    const char *base = getenv("TMPDIR");
    snprintf(tmpdir, sizeof tmpdir, "%s/mcs_test_%s_XXXXXX", base && *base ? base : "/tmp", tag);
    return mkdtemp(tmpdir) ? 0 : -1;
}

int mcs_test_tmpdir_remove(void)
{
    char cmd[PATH_BYTES + 16];
    if (!tmpdir[0])
        return 0;
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", tmpdir);
    return system(cmd) == 0 ? 0 : -1;
}

const char *mcs_test_tmpdir(void)
{
    return tmpdir;
}

const char *mcs_test_tmp_path(const char *name)
{
    static char path[TMP_LIVE_PATHS][PATH_BYTES];
    static unsigned next;
    char *p = path[next++ % TMP_LIVE_PATHS];
    snprintf(p, PATH_BYTES, "%s/%s", tmpdir, name);
    return p;
}
