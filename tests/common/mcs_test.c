/* mcs_test: skip handling, shared-data lookup, tolerance assertions and child processes for
 * the tests. */
#include "mcs_test.h"

#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#define PATH_BYTES           4096
#define TMPDIR_BYTES         1024 /* leaves room for a file name within PATH_BYTES */
#define TMP_LIVE_PATHS       4    /* mcs_test_tmp_path buffers in rotation */
#define XORSHIFT_MULT        0x2545F4914F6CDD1Dull /* xorshift64* output multiplier */
#define DOUBLE_MANTISSA_BITS 53
#define EXEC_FAILED          127      /* child's exit status when execv fails (shell convention) */
#define SIGNAL_STATUS_BASE   128      /* status of a child ended by a signal: 128 + signal */
#define WAIT_POLL_NS         20000000 /* 20 ms between checks of a running child */
#define NS_PER_S             1e9
#define GROUP_GRACE_S        2.0 /* for a finished child's group to empty */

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

int mcs_test_run_in_tmpdir(const char *tag, const struct CMUnitTest *tests, size_t count)
{
    if (mcs_test_tmpdir_create(tag) != 0) {
        fprintf(stderr, "cannot create a test directory for %s: %s\n", tag, strerror(errno));
        return 1;
    }
    const int failed = _cmocka_run_group_tests(tag, tests, count, NULL, NULL);
    return mcs_test_tmpdir_remove() == 0 ? failed : 1;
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

const char *mcs_test_bin(const char *name)
{
    static char path[TMP_LIVE_PATHS][PATH_BYTES];
    static unsigned next;
    char *p = path[next++ % TMP_LIVE_PATHS];
    snprintf(p, PATH_BYTES, "%s/%s", mcs_test_bin_dir(), name);
    if (access(p, X_OK) != 0)
        fail_msg("%s is not an executable (%s): build every target first", p, strerror(errno));
    return p;
}

/* Open `path` (NULL: /dev/null) for a child's stdout or stderr, in the parent, so the file
 * exists (truncated) as soon as mcs_test_spawn returns: a test may poll it at once. */
static int open_output(const char *path)
{
    const int fd = open(path ? path : "/dev/null", O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    if (fd < 0)
        fail_msg("cannot open %s: %s", path ? path : "/dev/null", strerror(errno));
    return fd;
}

pid_t mcs_test_spawn(const char *const *argv, const char *cwd, const char *out_path,
                     const char *err_path)
{
    const int out = open_output(out_path), err = open_output(err_path);
    fflush(NULL);
    const pid_t pid = fork();
    if (pid == 0) {
        setpgid(0, 0);
        if ((cwd && chdir(cwd) != 0) || dup2(out, STDOUT_FILENO) < 0 ||
            dup2(err, STDERR_FILENO) < 0)
            _exit(EXEC_FAILED);
        execv(argv[0], (char *const *)argv);
        _exit(EXEC_FAILED);
    }
    close(out);
    close(err);
    if (pid < 0)
        fail_msg("cannot start %s: fork: %s", argv[0], strerror(errno));
    setpgid(pid, pid); /* also here: the group exists whichever process runs first */
    return pid;
}

static double monotonic_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + (double)ts.tv_nsec / NS_PER_S;
}

int mcs_test_wait(pid_t pid, double timeout_s)
{
    const double deadline = monotonic_s() + timeout_s;
    const struct timespec poll = {0, WAIT_POLL_NS};
    int status = 0;
    for (;;) {
        const pid_t done = waitpid(pid, &status, WNOHANG);
        if (done == pid)
            break;
        if (done < 0 && errno != EINTR)
            fail_msg("waitpid %ld: %s", (long)pid, strerror(errno));
        if (monotonic_s() > deadline) {
            kill(-pid, SIGKILL);
            waitpid(pid, &status, 0);
            fail_msg("process %ld still ran after %.0f s: killed", (long)pid, timeout_s);
        }
        nanosleep(&poll, NULL);
    }
    if (WIFSIGNALED(status))
        return SIGNAL_STATUS_BASE + WTERMSIG(status);
    return WEXITSTATUS(status);
}

void mcs_test_assert_group_gone(pid_t pgid, const char *what)
{
    const double deadline = monotonic_s() + GROUP_GRACE_S;
    const struct timespec poll = {0, WAIT_POLL_NS};
    while (kill(-pgid, 0) == 0) { /* reparented zombies need a moment to be reaped */
        if (monotonic_s() > deadline) {
            kill(-pgid, SIGKILL);
            fail_msg("%s: processes of its group %ld still ran after it ended (killed)", what,
                     (long)pgid);
        }
        nanosleep(&poll, NULL);
    }
}

int mcs_test_run(const char *const *argv, const char *cwd, const char *out_path,
                 const char *err_path, double timeout_s)
{
    return mcs_test_wait(mcs_test_spawn(argv, cwd, out_path, err_path), timeout_s);
}

pid_t mcs_test_spawn_bin(const char *name, const char *const *args, const char *cwd,
                         const char *out_path, const char *err_path)
{
    const char *argv[MCS_TEST_MAX_ARGS + 2] = {mcs_test_bin(name)};
    size_t n = 0;
    while (args[n]) {
        if (n == MCS_TEST_MAX_ARGS)
            fail_msg("more than %d arguments for %s", MCS_TEST_MAX_ARGS, name);
        argv[n + 1] = args[n];
        n++;
    }
    argv[n + 1] = NULL;
    return mcs_test_spawn(argv, cwd, out_path, err_path);
}

int mcs_test_run_bin(const char *name, const char *const *args, const char *cwd,
                     const char *out_path, const char *err_path, double timeout_s)
{
    return mcs_test_wait(mcs_test_spawn_bin(name, args, cwd, out_path, err_path), timeout_s);
}

void mcs_test_assert_status(int status, int expected, const char *what, const char *err_path)
{
    if (status == expected)
        return;
    char *err = err_path ? mcs_test_read_file(err_path) : NULL;
    print_error("%s: exit status %d, expected %d\n%s\n", what, status, expected, err ? err : "");
    free(err);
    fail();
}

char *mcs_test_read_file(const char *path)
{
    return mcs_test_read_file_len(path, NULL);
}

char *mcs_test_read_file_len(const char *path, size_t *size)
{
    FILE *f = fopen(path, "rb");
    if (!f)
        fail_msg("cannot open %s: %s", path, strerror(errno));
    size_t len = 0, cap = PATH_BYTES;
    char *buf = malloc(cap);
    assert_non_null(buf);
    for (size_t n; (n = fread(buf + len, 1, cap - len - 1, f)) > 0;) {
        len += n;
        if (cap - len - 1 == 0) {
            cap *= 2;
            buf = realloc(buf, cap);
            assert_non_null(buf);
        }
    }
    const int bad = ferror(f);
    fclose(f);
    if (bad)
        fail_msg("cannot read %s", path);
    buf[len] = '\0';
    if (size)
        *size = len;
    return buf;
}

int mcs_test_exists(const char *path)
{
    struct stat sb;
    return lstat(path, &sb) == 0;
}
