/*
 * mcs_exr_schema: the two EXR schemas of mcstat (lib/EXR_SCHEMA.md, DESIGN.md), on mcs_exr.
 *
 *   statistics EXR  what `mcstat render` writes and `mcstat denoise` reads: exactly one
 *                   struct mcs_frame (R,G,B, n, t<k>.<stat>.<R|G|B>, Albedo.*, N.*, Z and the
 *                   mcstat.* attributes). Reading rebuilds the layout from the channels present
 *                   and the mcstat.lambdas attribute, so a file written with layout L reads
 *                   back as L (same struct, byte for byte).
 *   result EXR      what the denoiser writes: struct mcs_result_image (denoised R,G,B, noisy.*,
 *                   variance.*, denoised_variance.*, n, Albedo.*, N.*).
 *
 * Both carry `mcstat.version` = MCS_EXR_SCHEMA_VERSION. 64-bit counters (seed, spp, rejected
 * samples, non-finite pixels) are decimal strings because EXR has no 64-bit integer attribute.
 * Float planes are written bit-exact as float32, n as uint32. Errors as in mcs_exr.h: typed
 * result plus a reason in the caller's err[MCS_ERR_LEN] (may be NULL); a missing or
 * inconsistent channel gives MCS_ERR_FILE_FORMAT naming it.
 */
#ifndef MCS_EXR_SCHEMA_H
#define MCS_EXR_SCHEMA_H

#include <stdint.h>

#include "mcs_exr.h"
#include "mcs_frame.h"
#include "mcs_result.h"

#define MCS_EXR_SCHEMA_VERSION 1   /* written into mcstat.version; readers accept ≤ this */
#define MCS_RESULT_VARIANT_MAX 32  /* bytes of a variant name, NUL included */
#define MCS_RESULT_DEVICE_MAX  128 /* bytes of a device description, NUL included */

/* ---- statistics EXR ------------------------------------------------------------------- */

/**
 * Write frame f (borrowed, unchanged) as a statistics EXR at path (opts NULL: scanline, ZIP).
 * Every plane the frame's layout carries must be non-NULL. MCS_ERR_INVALID_ARGUMENT otherwise;
 * errors of mcs_exr_write.
 */
mcs_result mcs_exr_schema_write_frame(const char *path, const struct mcs_frame *f,
                                      const struct mcs_exr_write_opts *opts, char err[MCS_ERR_LEN]);

/**
 * Read a statistics EXR into *out, which this initialises (mcs_frame_init with the rebuilt
 * layout). On success mcs_frame_fini is mandatory; on failure *out is zeroed and nothing stays
 * allocated. Channels other than the schema's are ignored. Errors: those of mcs_exr_open,
 * MCS_ERR_FILE_FORMAT (not an mcstat statistics file, missing, mistyped or inconsistent
 * channel, bad attribute), MCS_ERR_UNSUPPORTED (mcstat.version newer than this build).
 */
mcs_result mcs_exr_schema_read_frame(const char *path, const struct mcs_exr_limits *lim,
                                     struct mcs_frame *out, char err[MCS_ERR_LEN]);

/** As mcs_exr_schema_read_frame, from an open reader (borrowed; still to be closed). */
mcs_result mcs_exr_schema_frame_from_reader(struct mcs_exr_reader *r, struct mcs_frame *out,
                                            char err[MCS_ERR_LEN]);

/* ---- result EXR ------------------------------------------------------------------------ */

/** Optional layers of a result image (bit mask). */
enum mcs_result_layer {
    MCS_RESULT_LAYER_NOISY = 1u << 0,             /* noisy.R/G/B: per-pixel sample mean */
    MCS_RESULT_LAYER_VARIANCE = 1u << 1,          /* variance.R/G/B: per-sample s² */
    MCS_RESULT_LAYER_DENOISED_VARIANCE = 1u << 2, /* denoised_variance.R/G/B (uncorrected) */
    MCS_RESULT_LAYER_COUNT = 1u << 3,             /* n: samples per pixel (uint32) */
    MCS_RESULT_LAYER_ALBEDO = 1u << 4,            /* Albedo.R/G/B */
    MCS_RESULT_LAYER_NORMAL = 1u << 5,            /* N.X/Y/Z */
};
#define MCS_RESULT_LAYERS_ALL 0x3fu

/**
 * The denoiser's output. Planes are planar [3·w·h] (channel c at offset c·w·h), unscaled
 * radiance units; NULL for an absent layer. Ownership: mcs_result_image_init and
 * mcs_exr_schema_read_result allocate every non-NULL plane with malloc and
 * mcs_result_image_fini frees them; a caller that fills the pointers itself may instead
 * keep them and never call fini.
 */
struct mcs_result_image {
    uint32_t width, height;               /* pixels */
    float *rgb;                           /* [3·w·h] denoised image (required) */
    float *noisy;                         /* [3·w·h] or NULL */
    float *variance;                      /* [3·w·h] or NULL */
    float *denoised_variance;             /* [3·w·h] or NULL */
    uint32_t *n;                          /* [w·h] or NULL */
    float *albedo;                        /* [3·w·h] or NULL */
    float *normal;                        /* [3·w·h] or NULL */
    char variant[MCS_RESULT_VARIANT_MAX]; /* mcstat.variant, e.g. "mcl" */
    char device[MCS_RESULT_DEVICE_MAX];   /* mcstat.device, e.g. "cpu", "opencl:0:0 ..." */
    double denoise_seconds;               /* mcstat.denoise_seconds; < 0 when unknown */
    uint64_t nonfinite;                   /* mcstat.nonfinite: pixels written as 0 */
    uint64_t spp;                         /* mcstat.spp; 0 when unknown */
};

/**
 * Allocate the denoised plane and every layer in `layers` (zeroed), set the rest to defaults
 * (denoise_seconds −1). On failure nothing stays allocated; on success fini is mandatory.
 */
mcs_result mcs_result_image_init(struct mcs_result_image *img, uint32_t width, uint32_t height,
                                 uint32_t layers);

/** Free every non-NULL plane and zero *img. Safe on a zeroed struct and twice. */
void mcs_result_image_fini(struct mcs_result_image *img);

/** Bit mask of the layers present (non-NULL) in img. */
uint32_t mcs_result_image_layers(const struct mcs_result_image *img);

/**
 * Write img (borrowed, unchanged) as a result EXR. Non-finite values still present in any
 * plane are written as 0; each pixel with at least one is added to the mcstat.nonfinite
 * attribute (on top of img->nonfinite, which counts those the denoiser already zeroed).
 */
mcs_result mcs_exr_schema_write_result(const char *path, const struct mcs_result_image *img,
                                       const struct mcs_exr_write_opts *opts,
                                       char err[MCS_ERR_LEN]);

/**
 * Read a result EXR into *out (initialised here). A layer is present when all its channels
 * are; a partial layer is MCS_ERR_FILE_FORMAT. On failure *out is zeroed.
 */
mcs_result mcs_exr_schema_read_result(const char *path, const struct mcs_exr_limits *lim,
                                      struct mcs_result_image *out, char err[MCS_ERR_LEN]);

#endif
