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

#endif
