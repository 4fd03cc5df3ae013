/*
 * mcs_budget: adaptive sample-budget allocation (ALGORITHM.md §7.2 with the defaults of §12.1).
 *
 * After iteration k the daemon knows, per pixel j, the samples so far n_j, the untransformed
 * noisy variance σ̂²_j = M2_j/(n_j − 1) and the denoised variance σ̃²_j (pass U, uncorrected),
 * per channel. It hands out Δ·P new samples for iteration k + 1 in proportion to the standard
 * deviation (the Neyman-optimal split of the total, n_j + n*_j ∝ σ_j, for channel-summed MSE):
 *
 *   σ_j = sqrt(mean_c max(σ̂²_jc, σ̃²_jc))                          (§12.1)
 *   N ← Σ_j n_j + Δ·P
 *   S times: n*_j ← max(round(N·σ_j/Σ_k σ_k − n_j), min_new);  N ← N + (Δ·P − Σ_j n*_j)
 *
 * with round half away from zero. The correction is the convergent form of §7.2: it drives
 * Σ n*_j to Δ·P; because every pixel gets at least min_new, the total can end slightly above it.
 * Variances are absolute (no division by μ²) and may carry any common scale (the denoiser's
 * frame scale): only ratios σ_j/Σσ matter. σ is divided by a power of two near its maximum
 * before anything is summed, so every finite σ works, from DBL_TRUE_MIN to DBL_MAX, and σ and
 * σ·2^k give the same allocation.
 *
 * Non-finite or negative inputs (a variance or σ that is NaN, ±Inf or < 0) count as 0 and are
 * reported: such a pixel gets exactly min_new, and it cannot take the frame's budget (one +Inf
 * in Σσ would give every other pixel a share of 0). Nothing non-finite reaches an output.
 *
 * Relative allocation (mcs_budget_sigma_relative, mcs_budget_compute_relative): the metric is
 * relMSE, Σ_jc (x̂_jc − μ_jc)²/(μ_jc² + ε), not the absolute MSE the paper's σ serves. Its
 * Neyman split weights each channel's variance by 1/(μ_jc² + ε):
 *
 *   σ_j = sqrt(mean_c max(σ̂²_jc, σ̃²_jc) / (μ_jc² + ε))
 *
 * with μ the noisy mean, so dark pixels (whose error counts more per unit of variance) get
 * more samples. The allocation loop is the same. The relative form is the daemon's default
 * (job option allocation, daemon/job.h); the absolute one stays selectable. Rules tried beside
 * it in tests/bench/bench_allocation.c (RESULTS.md "Allocation") and not adopted, because none
 * gave a lower denoised relMSE on most scenes: ε of 1e-3 to 1 instead of the metric's (ε = 0.1
 * helps veach-mis a little and costs the Cornell boxes 2-3 %), σ from σ̂² or σ̃² alone instead of
 * their maximum, fewer than 4 new samples per pixel, a uniform start below 32 spp, σ^0.75 or
 * σ^1.5, σ divided by sqrt(k_j) for the k_j effective neighbours of the mean pass (worse on
 * both scenes tried, and it needs the whole pipeline per iteration), the reference's μ in
 * place of the noisy one (no better: μ's noise is not what limits the rule).
 *
 * Everything is serial and deterministic: the same inputs give the same n* on every run.
 * Thread-safety: pure functions on borrowed arrays.
 */
#ifndef MCS_BUDGET_H
#define MCS_BUDGET_H

#include <stddef.h>
#include <stdint.h>

#include "mcs_result.h"

#define MCS_BUDGET_CHANNELS        3  /* R, G, B */
#define MCS_BUDGET_DEFAULT_SPP     32 /* Δ: mean new samples per pixel per iteration (§10.1) */
#define MCS_BUDGET_DEFAULT_STEPS   8  /* S: correction steps of the allocation loop (§10.1) */
#define MCS_BUDGET_DEFAULT_MIN_NEW 4  /* new samples every pixel gets at least (§10.1) */
#define MCS_BUDGET_MAX_NEW         UINT32_MAX /* samples; a single pixel's share saturates here */
#define MCS_BUDGET_MAX_TOTAL       (UINT64_C(1) << 53) /* samples: Σn + Δ·P stays exact in double */
#define MCS_BUDGET_RELATIVE_EPS    0.01 /* ε of relMSE (lib/mcs_metrics.h), in radiance² */

/** Parameters of one allocation; MCS_BUDGET_PARAMS_DEFAULT gives the paper's. */
struct mcs_budget_params {
    uint32_t spp;     /* Δ, samples per pixel (≥ 1); the iteration renders ≈ Δ·P samples */
    uint32_t steps;   /* S, correction steps (≥ 1) */
    uint32_t min_new; /* samples every pixel gets at least; may exceed spp (the total then
                         exceeds Δ·P) */
};

#define MCS_BUDGET_PARAMS_DEFAULT                                                                  \
    ((struct mcs_budget_params){MCS_BUDGET_DEFAULT_SPP, MCS_BUDGET_DEFAULT_STEPS,                  \
                                MCS_BUDGET_DEFAULT_MIN_NEW})

/** What an allocation did. */
struct mcs_budget_report {
    uint64_t target;   /* Δ·P, samples */
    uint64_t total;    /* Σ n*_j, the samples the next iteration renders */
    size_t at_minimum; /* pixels given exactly min_new */
    size_t saturated;  /* pixels capped at MCS_BUDGET_MAX_NEW */
    size_t sanitized;  /* pixels with a non-finite or negative input, counted as 0 */
    int uniform;       /* 1 when Σσ = 0 (a constant frame): every pixel got max(Δ, min_new) */
};

/**
 * Per-pixel standard deviation σ_j = sqrt(mean_c max(σ̂²_jc, σ̃²_jc)) for npix pixels.
 * var_noisy and var_denoised are planar: channel c of pixel j at [c·plane_stride + j]
 * (plane_stride ≥ npix, e.g. npix for tight planes or the denoiser's padded plane stride).
 * var_denoised may be NULL (variant ASN: the noisy variance only). Non-finite or negative
 * variances count as 0; *sanitized (may be NULL) receives the number of pixels that had one.
 * Errors: MCS_ERR_MISSING_CONTEXT, MCS_ERR_INVALID_ARGUMENT (npix = 0, plane_stride < npix).
 */
mcs_result mcs_budget_sigma(const float *var_noisy, const float *var_denoised, size_t npix,
                            size_t plane_stride, double *sigma, size_t *sanitized);

/**
 * Relative σ_j = sqrt(mean_c max(σ̂²_jc, σ̃²_jc) / (μ_jc² + eps)) for npix pixels; the
 * variances as for mcs_budget_sigma, mean [3 planes, same plane_stride] the noisy mean on the
 * variances' scale (a frame divided by s: pass eps = MCS_BUDGET_RELATIVE_EPS / s²). A
 * non-finite mean counts as 0 and its pixel as sanitized, like a non-finite variance.
 * Errors: those of mcs_budget_sigma; MCS_ERR_MISSING_CONTEXT for mean NULL;
 * MCS_ERR_INVALID_ARGUMENT when eps is not finite and > 0.
 */
mcs_result mcs_budget_sigma_relative(const float *var_noisy, const float *var_denoised,
                                     const float *mean, double eps, size_t npix,
                                     size_t plane_stride, double *sigma, size_t *sanitized);

/**
 * The allocation loop: nstar[j] = new samples for pixel j, from n[j] samples so far and σ_j.
 * params NULL means MCS_BUDGET_PARAMS_DEFAULT; report may be NULL.
 * When Σσ = 0 every pixel gets max(Δ, min_new) (nothing to favour; the budget is still spent).
 * Errors: MCS_ERR_MISSING_CONTEXT; MCS_ERR_INVALID_ARGUMENT (npix = 0, spp = 0, steps = 0);
 * MCS_ERR_TOO_BIG when Σn + Δ·P exceeds MCS_BUDGET_MAX_TOTAL. nstar is untouched on error.
 */
mcs_result mcs_budget_allocate(const struct mcs_budget_params *params, const uint64_t *n,
                               const double *sigma, size_t npix, uint32_t *nstar,
                               struct mcs_budget_report *report);

/**
 * Both steps: σ from the variances (as mcs_budget_sigma), then the allocation. Allocates a
 * temporary [npix] doubles (MCS_ERR_OUT_OF_MEMORY); errors otherwise as the two steps.
 */
mcs_result mcs_budget_compute(const struct mcs_budget_params *params, const uint64_t *n,
                              const float *var_noisy, const float *var_denoised, size_t npix,
                              size_t plane_stride, uint32_t *nstar,
                              struct mcs_budget_report *report);

/**
 * mcs_budget_compute with the relative σ (mcs_budget_sigma_relative: mean, eps as there).
 * Errors: those of mcs_budget_compute and mcs_budget_sigma_relative.
 */
mcs_result mcs_budget_compute_relative(const struct mcs_budget_params *params, const uint64_t *n,
                                       const float *var_noisy, const float *var_denoised,
                                       const float *mean, double eps, size_t npix,
                                       size_t plane_stride, uint32_t *nstar,
                                       struct mcs_budget_report *report);

#endif
