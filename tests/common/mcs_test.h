/*
 * mcs_test: shared helpers for mcstat's cmocka tests.
 *
 * Include this instead of <cmocka.h>: it pulls in the headers cmocka needs first. A test that
 * needs something absent calls mcs_test_skip() before cmocka starts: it prints "SKIPPED: why"
 * and exits 77, which ctest reports as skipped (cmocka's own skip exits 0 and would hide it).
 */
#ifndef MCS_TEST_H
#define MCS_TEST_H

#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <sys/types.h>

#include <cmocka.h>

#define MCS_TEST_SKIP_CODE 77 /* ctest SKIP_RETURN_CODE */

/** Print "SKIPPED: <why>" and exit 77. */
_Noreturn void mcs_test_skip(const char *why);

/**
 * The shared third-party data directory: $MCSTAT_SHARED_DIR, else ../shared beside the source
 * tree ($MCSTAT_SOURCE_DIR/../shared). Skips the test (exit 77) when it does not exist.
 * The string is static; valid for the life of the process.
 */
const char *mcs_test_shared_dir(void);

/** The source tree ($MCSTAT_SOURCE_DIR, set by ctest); skips when unset. */
const char *mcs_test_source_dir(void);

/** Directory of the built executables ($MCSTAT_BIN_DIR, set by ctest); skips when unset. */
const char *mcs_test_bin_dir(void);

/** Deterministic test data: xorshift64* (Vigna 2016); any nonzero seed. */
struct mcs_test_rng {
    uint64_t state;
};
uint32_t mcs_test_rng_u32(struct mcs_test_rng *r);
/** Uniform in [0, 1) with 53 random bits. */
double mcs_test_rng_uniform(struct mcs_test_rng *r);

/**
 * A fresh private directory under $TMPDIR (else /tmp) named after `tag`, for cmocka
 * group setup; mcs_test_tmpdir_remove() deletes it with its contents (group teardown).
 * Both return 0 on success, -1 on failure (cmocka's setup/teardown convention).
 */
int mcs_test_tmpdir_create(const char *tag);
int mcs_test_tmpdir_remove(void);
/**
 * Run `tests` (count entries) as one cmocka group inside a fresh mcs_test_tmpdir named after
 * `tag`, removed afterwards; returns cmocka's result (1 when the directory cannot be made).
 */
int mcs_test_run_in_tmpdir(const char *tag, const struct CMUnitTest *tests, size_t count);
/** The directory made by mcs_test_tmpdir_create. */
const char *mcs_test_tmpdir(void);
/** "<tmpdir>/<name>" in one of a few rotating static buffers (two may be live at once). */
const char *mcs_test_tmp_path(const char *name);

/** |a − b| ≤ tol·scale, with a readable failure message naming `what`. */
#define mcs_assert_close(a, b, tol, scale, what)                                                   \
    mcs_assert_close_impl((double)(a), (double)(b), (double)(tol), (double)(scale), (what),        \
                          __FILE__, __LINE__)
void mcs_assert_close_impl(double a, double b, double tol, double scale, const char *what,
                           const char *file, int line);

/* ---- processes (tests that run the built programs) -------------------------------------- */

/**
 * "<MCSTAT_BIN_DIR>/<name>" in one of a few rotating static buffers; fails the test (not a
 * skip: every program is part of the build) when it is not an executable file.
 */
const char *mcs_test_bin(const char *name);

/**
 * Start argv[0] (a path) with the NULL-terminated argv in its own process group, in directory
 * `cwd` (NULL: the test's own), its stdout and stderr sent to the files out_path and err_path
 * (NULL: /dev/null; relative paths are the test's, not cwd's). Both files exist, truncated,
 * when it returns, so they can be polled at once. Returns its PID; fails the test when it
 * cannot be started.
 */
pid_t mcs_test_spawn(const char *const *argv, const char *cwd, const char *out_path,
                     const char *err_path);

/**
 * Wait for the child `pid` at most timeout_s seconds. Returns its exit status, or 128 plus
 * the signal number when a signal ended it (the shell's convention). On timeout its whole
 * process group is killed and the test fails.
 */
int mcs_test_wait(pid_t pid, double timeout_s);

/**
 * After mcs_test_wait: fail unless every process of the child's group (`pgid`, its PID: the
 * processes it started and did not move elsewhere) has ended within a short grace time.
 * Leftovers are killed (SIGKILL) first, so that a failing test leaves nothing running.
 */
void mcs_test_assert_group_gone(pid_t pgid, const char *what);

/** mcs_test_spawn then mcs_test_wait: the exit status of one run. */
int mcs_test_run(const char *const *argv, const char *cwd, const char *out_path,
                 const char *err_path, double timeout_s);

/**
 * mcs_test_run of the built program `name` (mcs_test_bin) with the NULL-terminated `args`
 * (argv without argv[0], at most MCS_TEST_MAX_ARGS of them).
 */
#define MCS_TEST_MAX_ARGS 32
int mcs_test_run_bin(const char *name, const char *const *args, const char *cwd,
                     const char *out_path, const char *err_path, double timeout_s);
/** mcs_test_spawn of the built program `name` with `args`, as mcs_test_run_bin runs it. */
pid_t mcs_test_spawn_bin(const char *name, const char *const *args, const char *cwd,
                         const char *out_path, const char *err_path);

/** Fail unless status == expected, naming `what` and printing the file err_path (NULL: none). */
void mcs_test_assert_status(int status, int expected, const char *what, const char *err_path);

/** The whole file as a malloc'ed NUL-terminated string; fails the test when unreadable. */
char *mcs_test_read_file(const char *path);

/** The same for a binary file: *size (may be NULL) receives its length, NUL not counted. */
char *mcs_test_read_file_len(const char *path, size_t *size);

/** 1 when `path` exists (any type), else 0. */
int mcs_test_exists(const char *path);

#endif
