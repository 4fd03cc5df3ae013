/*
 * mcs_result_image: the denoiser's output image (what the result EXR holds, lib/EXR_SCHEMA.md
 * §3) and its assembly from the statistics frame it was denoised from.
 *
 * Planes are planar [3·w·h] (channel c at offset c·w·h); NULL for an absent layer. The
 * denoised image, noisy mean, albedo and normals are in radiance (unscaled) units. The two
 * variance layers are stored divided by scale² (the frame's variance scale, as struct
 * mcs_frame's λ = 1 M2 plane), because s² itself overflows or underflows float32 for scenes
 * of radiance beyond about 1e19 or below 1e-19: mcs_result_image_variance gives the true
 * value in double.
 */
#ifndef MCS_RESULT_IMAGE_H
#define MCS_RESULT_IMAGE_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "mcs_frame.h"
#include "mcs_result.h"

#define MCS_RESULT_VARIANT_MAX 32  /* bytes of a variant name, NUL included */
#define MCS_RESULT_DEVICE_MAX  128 /* bytes of a device description, NUL included */

/** Optional layers of a result image (bit mask). */
enum mcs_result_layer {
    MCS_RESULT_LAYER_NOISY = 1u << 0,             /* noisy.R/G/B: per-pixel sample mean */
    MCS_RESULT_LAYER_VARIANCE = 1u << 1,          /* variance.R/G/B: per-sample s² / scale² */
    MCS_RESULT_LAYER_DENOISED_VARIANCE = 1u << 2, /* denoised_variance.R/G/B / scale² */
    MCS_RESULT_LAYER_COUNT = 1u << 3,             /* n: samples per pixel (uint32) */
    MCS_RESULT_LAYER_ALBEDO = 1u << 4,            /* Albedo.R/G/B */
    MCS_RESULT_LAYER_NORMAL = 1u << 5,            /* N.X/Y/Z */
};
#define MCS_RESULT_LAYERS_ALL 0x3fu

/**
 * The denoiser's output. Ownership: mcs_result_image_init and mcs_exr_schema_read_result
 * allocate every non-NULL plane with malloc and mcs_result_image_fini frees them; a caller
 * that fills the pointers itself may instead keep them and never call fini.
 */
struct mcs_result_image {
    uint32_t width, height;               /* pixels */
    float *rgb;                           /* [3·w·h] denoised image (required) */
    float *noisy;                         /* [3·w·h] or NULL */
    float *variance;                      /* [3·w·h] noisy s², divided by scale², or NULL */
    float *denoised_variance;             /* [3·w·h] denoised s², divided by scale², or NULL */
    uint32_t *n;                          /* [w·h] or NULL */
    float *albedo;                        /* [3·w·h] or NULL */
    float *normal;                        /* [3·w·h] or NULL */
    double scale;                         /* mcstat.scale: frame scale s (> 0; 1 by default) */
    char variant[MCS_RESULT_VARIANT_MAX]; /* mcstat.variant, e.g. "mcl" */
    char device[MCS_RESULT_DEVICE_MAX];   /* mcstat.device, e.g. "cpu", "opencl:0:0 ..." */
    double denoise_seconds;               /* mcstat.denoise_seconds; < 0 when unknown */
    uint64_t nonfinite;                   /* pixels the denoiser already wrote as 0 */
    uint64_t spp;                         /* mcstat.spp; 0 when unknown */
};

/**
 * Allocate the denoised plane and every layer in `layers` (zeroed), set the rest to defaults
 * (scale 1, denoise_seconds −1). MCS_ERR_INVALID_ARGUMENT (empty size, unknown layer bit),
 * MCS_ERR_TOO_BIG (over MCS_EXR_DEFAULT_MAX_DIM per side), MCS_ERR_OUT_OF_MEMORY. On failure
 * nothing stays allocated; on success fini is mandatory.
 */
mcs_result mcs_result_image_init(struct mcs_result_image *img, uint32_t width, uint32_t height,
                                 uint32_t layers);

/** Free every non-NULL plane and zero *img. Safe on a zeroed struct and twice. */
void mcs_result_image_fini(struct mcs_result_image *img);

/** Bit mask of the layers present (non-NULL) in img. */
uint32_t mcs_result_image_layers(const struct mcs_result_image *img);

/**
 * The float plane of a layer bit (0 for the denoised rgb plane), NULL when absent; also NULL
 * for MCS_RESULT_LAYER_COUNT (not a float plane) and unknown bits.
 */
float *mcs_result_image_layer(const struct mcs_result_image *img, uint32_t layer);

/** The true (radiance²) value of element i of a variance plane of img: plane[i] · scale². */
double mcs_result_image_variance(const struct mcs_result_image *img, const float *plane, size_t i);

/**
 * The layers a result of frame f carries: noisy mean and n always; the noisy variance when f
 * has the λ = 1 M2 plane, and its denoised twin too when denoise_variance; albedo and normals
 * when f has them.
 */
uint32_t mcs_result_image_layers_for(const struct mcs_frame *f, bool denoise_variance);

/**
 * Fill img's frame-derived layers from f (borrowed): noisy mean, n, the noisy variance (f's
 * λ = 1 M2 plane, already on the frame's variance scale), albedo, normals (each only where
 * img has the plane), scale and spp. The denoiser's own outputs (rgb, denoised_variance,
 * counts, names) are left as they are. MCS_ERR_MISMATCH for a different size.
 */
mcs_result mcs_result_image_copy_frame(struct mcs_result_image *img, const struct mcs_frame *f);

/**
 * Pixels the result EXR will count in mcstat.nonfinite: img->nonfinite plus every pixel
 * with a non-finite value in any of its planes (the writer writes those values as 0).
 */
uint64_t mcs_result_image_nonfinite_total(const struct mcs_result_image *img);

#endif
