/*
 * mcs_tdist: Student-t and normal quantiles in double precision (ALGORITHM.md §5.2, §12.1).
 *
 * The mean test of the denoiser needs the two-sided critical value t_{1−α/2, ν} for ν = 2n − 2
 * with α = 0.005 and no cap on ν. This module computes it for any real ν > 0 (ν = +∞ gives the
 * normal quantile) and any α in (0, 1) with our own code (the packaged implementations are GPL).
 * Accuracy, measured against 40-digit references: ≤ 2e-15 relative for ν ≥ 1 over α in
 * [1e-300, 0.99]; for ν < 1 the problem itself is ill-conditioned (t ∝ α^(−1/ν)) and the error
 * grows like |ln α|·ε/ν (2.4e-14 at ν = 0.31, α = 1e-14). One call costs ~0.25 µs on average.
 * A table builder evaluates it once per sample count n so the denoiser looks values up instead
 * of solving per pixel.
 *
 * Everything here is pure computation: no allocation except in mcs_tdist_table_init, no global
 * state, thread-safe.
 */
#ifndef MCS_TDIST_H
#define MCS_TDIST_H

#include <stdint.h>

#include "mcs_result.h"

/** The significance level of the mean test (ALGORITHM.md §5.2): two-sided, α = 0.005. */
#define MCS_TDIST_MEAN_TEST_ALPHA 0.005

/** Largest n a table may cover: 2^24 entries, 128 MiB of double (far above any spp). */
#define MCS_TDIST_TABLE_MAX_N (UINT32_C(1) << 24)

/**
 * Quantile of the standard normal distribution: z with Φ(z) = p.
 * Accurate to a few ulp for p in [DBL_MIN, 1) (the lower tail is computed without cancellation,
 * so z(1e-300) ≈ −37.0471 is exact to double precision). MCS_ERR_INVALID_ARGUMENT when p is not
 * in (0, 1) or is NaN; *z is untouched then.
 */
mcs_result mcs_tdist_normal_quantile(double p, double *z);

/**
 * Two-sided Student-t critical value: t > 0 with P(|T_ν| > t) = α, i.e. t_{1−α/2, ν}.
 * ν may be any real > 0, including +INFINITY (the normal quantile z_{1−α/2}); α in (0, 1).
 * Examples: (ν = 1, α = 0.005) → 127.321336…; (ν = +∞, α = 0.005) → 2.807034….
 * Errors: MCS_ERR_INVALID_ARGUMENT for ν ≤ 0, NaN, or α outside (0, 1); MCS_ERR_NONFINITE when
 * t overflows double (only for tiny ν with tiny α, e.g. ν = 0.01, α = 1e-5); MCS_ERR_INTERNAL
 * if the root finder fails to converge (never observed). *t is untouched on error.
 */
mcs_result mcs_tdist_quantile(double nu, double alpha, double *t);

/**
 * Critical values of the mean test indexed by sample count: t[n] = t_{1−α/2, 2n−2} for n in
 * [2, n_max]; t[0] and t[1] are 0 and must not be used (n < 2 has no test: ALGORITHM.md §9 says
 * such a pixel is excluded as a neighbour, and the caller guards it).
 */
struct mcs_tdist_table {
    double alpha;   /* two-sided significance level the table was built for */
    uint32_t n_max; /* largest sample count covered */
    double *t;      /* [n_max + 1] critical values (owned) */
};

/**
 * Build a table for α and counts 2..n_max (2 ≤ n_max ≤ MCS_TDIST_TABLE_MAX_N). Each entry is
 * solved from the previous one as the starting point, and large ν use the closed expansion:
 * 5 ms for n_max = 10^5 at α = 0.005 on a 2-core Xeon VM. Entries equal
 * mcs_tdist_quantile(2n − 2, α) to ~1e-15. On failure nothing is allocated and *tab is zeroed;
 * on success mcs_tdist_table_fini is mandatory.
 * Errors: MCS_ERR_INVALID_ARGUMENT, MCS_ERR_TOO_BIG (n_max over the cap), MCS_ERR_OUT_OF_MEMORY,
 * and the errors of mcs_tdist_quantile.
 */
mcs_result mcs_tdist_table_init(struct mcs_tdist_table *tab, double alpha, uint32_t n_max);

/** Free the table and zero *tab. Safe on a zeroed struct and twice. */
void mcs_tdist_table_fini(struct mcs_tdist_table *tab);

/** t_{1−α/2, 2n−2} from the table. Precondition: 2 ≤ n ≤ tab->n_max. */
static inline double mcs_tdist_table_get(const struct mcs_tdist_table *tab, uint32_t n)
{
    return tab->t[n];
}

#endif
