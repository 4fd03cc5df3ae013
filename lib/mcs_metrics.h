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
 * The reference's own noise. A reference of finite spp is itself an estimate: with x and r
 * independent renders of the same truth μ, E[(x − r)²] = E[(x − μ)²] + Var(r), so every MSE
 * against it carries the reference's variance of its mean v_r = s²_r / n_r, and a ratio of two
 * good images' errors is biased toward 1. Given v_r (planar like the image), the *_refvar
 * entries also report, over the same values and with the same compensated sums:
 *   MSE less the reference's noise     = mean [(x − r)² − v_r]
 *   relMSE less the reference's noise  = mean [(x − r)² − v_r] / (r² + 0.01)
 *   the reference's own relMSE         = mean v_r / (r² + 0.01)       (and MSE: mean v_r)
 * The MSE form is unbiased for independent x and r. The relMSE form divides by r² + 0.01 of
 * the noisy reference (μ is unknown), as the plain relMSE does, so it is unbiased up to the
 * reference's noise in that denominator (relative order v_r / r², i.e. the reference's own
 * relMSE, which it also reports). Both can be slightly negative for a test image better than
 * the reference can resolve: they are returned as computed, never clamped, so the caller sees
 * that the reference is not good enough.
 *
 * Pure computation on borrowed arrays (mcs_metrics_reference_read aside, which reads a file);
 * no allocation except in mcs_metrics_compare* and the reader; no global state; thread-safe.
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
    /* With the reference's variance of its mean (the *_refvar entries; NaN when unknown): */
    double relmse_less_ref;   /* mean [(x − r)² − v_r] / (r² + ε); may be < 0, not clamped */
    double mse_less_ref;      /* mean [(x − r)² − v_r], radiance²; may be < 0, not clamped */
    double ref_relmse;        /* mean v_r / (r² + ε): the reference's own relMSE */
    double ref_mse;           /* mean v_r, radiance² */
    uint64_t ref_var_invalid; /* finite reference pixels whose variance has a NaN, ±Inf or
                               * negative channel: their three v_r enter as 0 */
};

/**
 * Compare two planar RGB images of the same size (width, height ≥ 1). *out is filled on
 * success and untouched on error; the reference-noise fields are NaN (unknown). Errors:
 * MCS_ERR_MISSING_CONTEXT (NULL pointer), MCS_ERR_INVALID_ARGUMENT (a zero size),
 * MCS_ERR_TOO_BIG (3·width·height does not fit size_t).
 */
mcs_result mcs_metrics_compute(const float *test, const float *ref, uint32_t width, uint32_t height,
                               struct mcs_metrics *out);

/**
 * mcs_metrics_compute, and with ref_var (planar like ref: the reference's variance of its
 * mean per pixel and channel, radiance²; NULL = unknown, then exactly mcs_metrics_compute) the
 * figures less the reference's noise and the reference's own relMSE (file comment). A
 * reference pixel with a non-finite channel enters as 0 with variance 0 (an exact 0 has no
 * noise); a finite one whose variance is not finite and ≥ 0 enters with variance 0 and is
 * counted in ref_var_invalid, so the figures stay finite. Errors as mcs_metrics_compute.
 */
mcs_result mcs_metrics_compute_refvar(const float *test, const float *ref, const float *ref_var,
                                      uint32_t width, uint32_t height, struct mcs_metrics *out);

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

/**
 * mcs_metrics_compare with the reference's variance of its mean (ref_var: planar, ref_w ×
 * ref_h; NULL = unknown). A reference larger than the test image is box-downsampled with its
 * variance: a block mean of k independent pixels has variance Σ v / k², formed in double and
 * rounded once to float. Errors as mcs_metrics_compare.
 */
mcs_result mcs_metrics_compare_refvar(const float *test, uint32_t test_w, uint32_t test_h,
                                      const float *ref, const float *ref_var, uint32_t ref_w,
                                      uint32_t ref_h, struct mcs_metrics *out);

/** A reference image and, where its file carries them, the variances of its means. */
struct mcs_metrics_reference {
    float *rgb;             /* [3·width·height] planar RGB (owned) */
    float *var;             /* [3·width·height] variance of each mean, radiance²; NULL when the
                             * file carries none (owned) */
    uint32_t width, height; /* pixels */
    char why_no_var[MCS_ERR_LEN]; /* when var is NULL: why, naming the file; else "" */
};

/**
 * Read the reference EXR at path: its colour as mcs_exr_read_rgb reads it, and when it is a
 * statistics EXR (lib/EXR_SCHEMA.md; what `mcstat reference` writes) whose transform 0 (λ = 1)
 * carries its variance, the variance of each mean v = t0.var · mcstat.scale² / n (a pixel
 * with n = 0 has no estimate: NaN, which the *_refvar entries count in ref_var_invalid). Any
 * other readable image reads with var NULL and the reason in why_no_var: not an error.
 * On success mcs_metrics_reference_fini is mandatory; on failure *out holds nothing. Errors:
 * those of mcs_exr_read_rgb (reason in err, may be NULL), MCS_ERR_OUT_OF_MEMORY.
 */
mcs_result mcs_metrics_reference_read(const char *path, struct mcs_metrics_reference *out,
                                      char err[MCS_ERR_LEN]);

/** Free the planes of *r and zero it. Safe on a zeroed struct and twice. */
void mcs_metrics_reference_fini(struct mcs_metrics_reference *r);

#endif
