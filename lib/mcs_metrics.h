/*
 * mcs_metrics: error of an image against a reference (DESIGN.md "Metrics").
 *
 * Images are planar float32 RGB, as mcs_exr_read_rgb(…, MCS_EXR_RGB_PLANAR, …) returns them and
 * mcs_exr_write_rgb takes them: [3·width·height] floats, the R plane, then G, then B, each
 * row-major, so channel c of pixel (x, y) is at c·width·height + y·width + x.
 *
 * With x the test value and r the reference value of one pixel and channel, means are over all
 * pixels and the three channels:
 *   MSE    = mean (x − r)²                     RMSE  = sqrt(MSE)
 *   relMSE = mean (x − r)² / (r² + 0.01)       SMAPE = mean |x − r| / (|x| + |r| + 0.01)
 * Sums are formed in double with Neumaier's compensated summation (every float converts to
 * double exactly), so the result is within a few ulp of the exact mean whatever the size.
 *
 * Non-finite pixels: a pixel with any NaN or ±Inf channel enters the means with all three
 * channels 0 (the value mcs_exr's result writer stores for it, DESIGN.md "Result EXR"), so a
 * NaN costs what the user sees instead of vanishing from the average, and the metrics are always
 * finite. Such pixels are counted, separately for the test and the reference image.
 *
 * Pure computation on borrowed arrays; no allocation except in mcs_metrics_compare; no global
 * state; thread-safe.
 */
#ifndef MCS_METRICS_H
#define MCS_METRICS_H

#include <stdint.h>

#include "mcs_result.h"

#define MCS_METRICS_CHANNELS   3    /* R, G, B planes */
#define MCS_METRICS_RELMSE_EPS 0.01 /* added to r² in the relMSE denominator (radiance²) */
#define MCS_METRICS_SMAPE_EPS  0.01 /* added to |x| + |r| in the SMAPE denominator (radiance) */

/** The figures of one comparison. */
struct mcs_metrics {
    double relmse;           /* mean (x − r)² / (r² + MCS_METRICS_RELMSE_EPS) */
    double mse;              /* mean (x − r)², radiance² */
    double rmse;             /* sqrt(mse), radiance */
    double smape;            /* mean |x − r| / (|x| + |r| + MCS_METRICS_SMAPE_EPS), in [0, 1) */
    uint64_t values;         /* pixel·channel values averaged (3·width·height) */
    uint64_t test_nonfinite; /* test pixels with a non-finite channel, entered as 0 */
    uint64_t ref_nonfinite;  /* reference pixels with a non-finite channel, entered as 0 */
};

/**
 * Compare two planar RGB images of the same size (width, height ≥ 1). *out is filled on
 * success and untouched on error. Errors: MCS_ERR_MISSING_CONTEXT (NULL pointer),
 * MCS_ERR_INVALID_ARGUMENT (a zero size), MCS_ERR_TOO_BIG (3·width·height does not fit size_t).
 */
mcs_result mcs_metrics_compute(const float *test, const float *ref, uint32_t width, uint32_t height,
                               struct mcs_metrics *out);

/**
 * Box-downsample a planar RGB image of width × height by integer factors fx, fy (≥ 1): each
 * output pixel is the mean (in double, rounded once to float) of its fx × fy source pixels.
 * dst holds [3·(width/fx)·(height/fy)] floats and must not overlap src. A source pixel with a
 * non-finite channel enters with all channels 0, as in mcs_metrics_compute; *nonfinite (may be
 * NULL) receives how many there were. Errors: MCS_ERR_MISMATCH when width is not a multiple of
 * fx or height of fy; MCS_ERR_INVALID_ARGUMENT for a zero size or factor; MCS_ERR_MISSING_CONTEXT.
 */
mcs_result mcs_metrics_box_downsample(const float *src, uint32_t width, uint32_t height,
                                      uint32_t fx, uint32_t fy, float *dst, uint64_t *nonfinite);

/**
 * The factors that bring a big_w × big_h image down to w × h: *fx = big_w / w, *fy = big_h / h.
 * MCS_ERR_MISMATCH unless both sides are whole multiples (≥ 1×) of the small ones;
 * MCS_ERR_INVALID_ARGUMENT for a zero size.
 */
mcs_result mcs_metrics_factors(uint32_t big_w, uint32_t big_h, uint32_t w, uint32_t h, uint32_t *fx,
                               uint32_t *fy);

/**
 * Compare a test image with a reference of possibly another size: equal sizes are compared
 * directly; when one image is a whole multiple of the other on both axes, the larger one is
 * box-downsampled to the smaller size first (references are often rendered at reduced
 * resolution). Non-finite pixels of the downsampled image are counted at source resolution.
 * Errors: MCS_ERR_MISMATCH (sizes not related by integer factors, or one image wider and the
 * other taller), MCS_ERR_OUT_OF_MEMORY, and those of mcs_metrics_compute.
 */
mcs_result mcs_metrics_compare(const float *test, uint32_t test_w, uint32_t test_h,
                               const float *ref, uint32_t ref_w, uint32_t ref_h,
                               struct mcs_metrics *out);

#endif
