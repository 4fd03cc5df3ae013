/*
 * mcs_denoise_ref: the plain-C reference of every denoising pass (ALGORITHM.md §3-§6), run on
 * the packed planes of lib/mcs_denoise.h. It is the oracle of the OpenCL kernels and the CPU
 * fallback of the engine.
 *
 * Arithmetic is float32 exactly as mcs_denoise.h's struct mcs_denoise_pass spells it out, in
 * IEEE order (no fast-math, no FMA contraction in ISO C mode), with the weight exponential of
 * mcs_denoise_expf. Loops run over window offsets outside and a contiguous block of centres
 * inside (ECOSYSTEM.md §8), each inner loop a simple vectorisable sweep; OpenMP over blocks.
 *
 * Tiles: every centre's result depends only on the packed planes around it and on the fixed
 * offset order, never on which tile or block it was computed in, so a tile's pixels equal the
 * whole frame's bit for bit. A tile computes each pass on itself widened by that pass's margin
 * (plan.margin: r for the variance and discriminator passes that feed the mean pass), so it
 * reads packed input up to plan.halo pixels beyond itself.
 *
 * Thread-safety: calls on one packed frame must not overlap (the passes write its work
 * planes); distinct packed frames are independent. OpenMP threads inside one call.
 */
#ifndef MCS_DENOISE_REF_H
#define MCS_DENOISE_REF_H

#include <stdint.h>

#include "mcs_denoise.h"

/** Pixels of a denoised rectangle that did not go through the filter. */
struct mcs_denoise_counts {
    uint64_t nonfinite;  /* flagged non-finite or out of range: written as 0 (mcstat.nonfinite) */
    uint64_t unfiltered; /* n < 2: the noisy mean was kept */
    uint64_t fallback;   /* a test statistic beyond float32's packed range: the noisy mean was
                            kept (and the noisy s² as the variance) */
};

/**
 * e^x for x ≤ 0, as the reference weights use it: Cody-Waite reduction by ln 2 and Cephes'
 * degree-5 polynomial (≈1 ulp), 2^k by exponent bits; exactly 1 at 0; 0 below
 * MCS_DENOISE_EXP_FLOOR. Only +, −, ×, conversions and bit moves, so vector and scalar code
 * give the same bits.
 */
float mcs_denoise_expf(float x);

/**
 * Run one pass of pk's plan for the centres in [x0, x1) × [y0, y1) (inside the image), then
 * replicate what it wrote into the padding where the rectangle touches the frame border. The
 * planes it reads must be valid wherever its window reaches. MCS_ERR_INVALID_ARGUMENT for a
 * rectangle outside the image; MCS_ERR_OUT_OF_MEMORY (scratch). An empty rectangle is a no-op.
 */
mcs_result mcs_denoise_ref_pass(struct mcs_denoise_packed *pk, const struct mcs_denoise_pass *ps,
                                uint32_t x0, uint32_t y0, uint32_t x1, uint32_t y1);

/**
 * Passes q and q + 1 of pk's plan (mcs_denoise_plan_fusable, e.g. U then L) in one sweep over
 * the centres of [x0, x1) × [y0, y1), padding refilled as mcs_denoise_ref_pass does: the same
 * bits as mcs_denoise_ref_pass of pass q and then of pass q + 1 on that rectangle, for the
 * shared range weight, JB choice and factor once per pair. MCS_ERR_INVALID_ARGUMENT when the
 * passes are not fusable or the rectangle leaves the image; MCS_ERR_OUT_OF_MEMORY.
 */
mcs_result mcs_denoise_ref_pass_fused(struct mcs_denoise_packed *pk, uint32_t q, uint32_t x0,
                                      uint32_t y0, uint32_t x1, uint32_t y1);

/**
 * Denoise the tile [x0, x1) × [y0, y1): run the plan's passes (each on the tile widened by its
 * margin, clipped to the image; fusable pairs in one sweep, mcs_denoise_ref_pass_fused) and write the tile's pixels of
 *   rgb  [3·w·h, planar R, G, B]: the denoised image, unscaled (× s);
 *   var  [3·w·h] (may be NULL): the untransformed per-sample variance, denoised by pass U when
 *        plan.var_denoised (uncorrected varD), else the noisy s²; unscaled (× s²);
 * both frame-sized arrays owned by the caller. Flagged non-finite pixels are written as 0.
 * counts (may be NULL) receives the tile's figures. MCS_ERR_INVALID_ARGUMENT for an empty or
 * out-of-image rectangle or NULL pk/rgb.
 */
mcs_result mcs_denoise_ref_tile(struct mcs_denoise_packed *pk, uint32_t x0, uint32_t y0,
                                uint32_t x1, uint32_t y1, float *rgb, float *var,
                                struct mcs_denoise_counts *counts);

/**
 * Only the store step of mcs_denoise_ref_tile: write the tile's outputs (as described there)
 * from work planes that some backend (this reference or the OpenCL engine) has already
 * computed. pk is not changed. Errors as for mcs_denoise_ref_tile.
 */
mcs_result mcs_denoise_ref_store(const struct mcs_denoise_packed *pk, uint32_t x0, uint32_t y0,
                                 uint32_t x1, uint32_t y1, float *rgb, float *var,
                                 struct mcs_denoise_counts *counts);

/**
 * The variance of the store step alone, left on the frame's variance scale (÷ s², as
 * struct mcs_frame's λ = 1 M2 plane holds the noisy s²): var [3·w·h, planar, frame-sized,
 * caller-owned] gets the tile's λ = 1 variance, denoised (P_VARD1) when plan.var_denoised,
 * else the noisy s²; flagged non-finite pixels as 0. Multiplying a value by s² in double and
 * rounding to float gives mcs_denoise_ref_store's bits. pk is not changed. counts as there.
 * MCS_ERR_INVALID_ARGUMENT for an empty or out-of-image rectangle or NULL pk/var.
 */
mcs_result mcs_denoise_ref_store_variance(const struct mcs_denoise_packed *pk, uint32_t x0,
                                          uint32_t y0, uint32_t x1, uint32_t y1, float *var,
                                          struct mcs_denoise_counts *counts);

/** mcs_denoise_ref_tile over the whole frame. */
mcs_result mcs_denoise_ref_frame(struct mcs_denoise_packed *pk, float *rgb, float *var,
                                 struct mcs_denoise_counts *counts);

/**
 * Pack frame f for variant v, denoise it whole, free the packed copy. Outputs as for
 * mcs_denoise_ref_tile (frame-sized, caller-owned). Errors of mcs_denoise_pack.
 */
mcs_result mcs_denoise_ref_run(const struct mcs_frame *f, enum mcs_variant v,
                               const struct mcs_denoise_opts *opts, float *rgb, float *var,
                               struct mcs_denoise_counts *counts);

#endif
