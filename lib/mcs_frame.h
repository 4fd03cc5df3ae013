/*
 * mcs_frame: one frame of finalized per-pixel statistics, float32 and scale-free.
 *
 * This is the single hand-over format between the statistics (lib/mcs_stats), the statistics
 * EXR (lib/mcs_exr_schema, DESIGN.md "Statistics EXR") and the denoisers (lib/mcs_denoise_ref,
 * daemon/denoise): what `mcstat render` writes and `mcstat denoise` reads.
 *
 * Planes are planar (structure of arrays), row-major, channel c of a 3-channel quantity at
 * offset c·width·height. For transform k (λ_k) and statistic s the plane holds the finalized
 * value of struct mcs_moments: MEAN → mean, M2 → var, M3 → skew, M4 → kurt, CX → cx, CY → cy,
 * M1 → mad; divided by the frame scale: mean, mad, cx, cy by s^λ, var by s^{2λ}; skew and
 * kurt are scale-free. `rgb` is the unscaled noisy mean (the image itself).
 */
#ifndef MCS_FRAME_H
#define MCS_FRAME_H

#include <stdint.h>

#include "mcs_layout.h"
#include "mcs_result.h"
#include "mcs_stats.h"

struct mcs_frame {
    struct mcs_layout layout;  /* finished */
    uint32_t width, height;    /* pixels */
    double scale;              /* s > 0, e.g. the mean luminance of the noisy image */
    uint64_t seed;             /* render seed (0 if unknown) */
    uint64_t spp;              /* nominal samples per pixel (0 if unknown) */
    uint64_t rejected[MCS_REJECT_COUNT]; /* sanitised samples, per reason */
    uint32_t *n;               /* [w·h] sample counts (owned) */
    float *rgb;                /* [3·w·h] noisy mean, unscaled (owned) */
    float *plane[MCS_LAYOUT_MAX_TRANSFORMS][MCS_STAT_COUNT]; /* [3·w·h] or NULL (owned) */
    float *albedo;             /* [3·w·h] or NULL when the layout has no albedo (owned) */
    float *normal;             /* [3·w·h] or NULL (owned) */
    float *depth;              /* [w·h] or NULL (owned) */
};

/**
 * Allocate a zeroed frame for a finished layout: every plane the layout carries, no others.
 * On failure nothing stays allocated; on success mcs_frame_fini is mandatory. scale is set to 1.
 */
mcs_result mcs_frame_init(struct mcs_frame *f, const struct mcs_layout *layout, uint32_t width,
                          uint32_t height);

/** Free all planes and zero *f. Safe on a zeroed struct and twice. */
void mcs_frame_fini(struct mcs_frame *f);

/**
 * The frame scale of accumulators: the mean luminance Y = 0.2126 R + 0.7152 G + 0.0722 B of
 * the noisy image over all pixels; 1 when that is 0 or not finite. Deterministic.
 */
double mcs_frame_choose_scale(const struct mcs_stats *st);

/**
 * Finalize every pixel of st (mcs_stats_moments, in double), divide by the scale as described
 * above, round to float32 and store into f, which must have been initialised with the same
 * layout and size. Copies the rejected counters. MCS_ERR_MISMATCH when sizes/layouts differ;
 * MCS_ERR_INVALID_ARGUMENT when scale is not finite and positive.
 */
mcs_result mcs_frame_from_stats(const struct mcs_stats *st, double scale, struct mcs_frame *f);

/**
 * mcs_frame_from_stats, and from the same finalized moments the noise estimate of the noisy
 * mean: *noise = the mean over pixels and channels of s²/(n·(μ² + eps)) of transform 0,
 * unscaled, in double, with 0 for pixels without samples (eps = 0.01: the daemon's relMSE
 * estimate, DESIGN.md "Metrics"). The sum runs in long double in pixel order, then channel, so
 * *noise is bit for bit what a separate loop over mcs_stats_moments in that order gives,
 * without finalizing every pixel twice. Errors as mcs_frame_from_stats; *noise is set only
 * on success (MCS_ERR_MISSING_CONTEXT when noise is NULL).
 */
mcs_result mcs_frame_from_stats_noise(const struct mcs_stats *st, double scale, double eps,
                                      struct mcs_frame *f, double *noise);

/**
 * Read back the (scaled) moments of transform k, channel c of pixel index i = y·width + x,
 * with neutral values (struct mcs_moments) for statistics the layout does not carry.
 */
void mcs_frame_moments(const struct mcs_frame *f, uint32_t i, uint32_t k, uint32_t c,
                       struct mcs_moments *out);

#endif
