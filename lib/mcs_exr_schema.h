/*
 * mcs_exr_schema: the two EXR schemas of mcstat (lib/EXR_SCHEMA.md, DESIGN.md), on mcs_exr.
 *
 *   statistics EXR  what `mcstat render` writes and `mcstat denoise` reads: exactly one
 *                   struct mcs_frame (R,G,B, n, t<k>.<stat>.<R|G|B>, Albedo.*, N.*, Z and the
 *                   mcstat.* attributes). Reading rebuilds the layout from the channels present
 *                   and the mcstat.lambdas attribute, so a file written with layout L reads
 *                   back as L (same struct, byte for byte).
 *   result EXR      what the denoiser writes: struct mcs_result_image (mcs_result_image.h:
 *                   denoised R,G,B, noisy.*, variance.* and denoised_variance.* divided by
 *                   mcstat.scale², n, Albedo.*, N.*).
 *
 * They carry `mcstat.version` = MCS_EXR_SCHEMA_VERSION and MCS_EXR_RESULT_SCHEMA_VERSION. 64-bit
 * counters (seed, spp, rejected samples, non-finite pixels) are decimal strings because EXR has no
 * 64-bit integer attribute. Float planes are written bit-exact as float32, n as uint32. Errors as
 * in mcs_exr.h: typed result plus a reason in the caller's err[MCS_ERR_LEN] (may be NULL); a
 * missing or inconsistent channel gives MCS_ERR_FILE_FORMAT naming it.
 */
#ifndef MCS_EXR_SCHEMA_H
#define MCS_EXR_SCHEMA_H

#include <stdint.h>

#include "mcs_exr.h"
#include "mcs_frame.h"
#include "mcs_result.h"
#include "mcs_result_image.h" /* struct mcs_result_image, kept reachable from here */

#define MCS_EXR_SCHEMA_VERSION        1 /* statistics EXR: mcstat.version; readers accept ≤ this */
#define MCS_EXR_RESULT_SCHEMA_VERSION 2 /* result EXR: mcstat.version; readers accept ≤ this */

/* ---- statistics EXR ------------------------------------------------------------------- */

/**
 * Write frame f (borrowed, unchanged) as a statistics EXR at path (opts NULL: scanline, NONE,
 * the measured choice: see mcs_exr_schema.c).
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

/**
 * Write img (borrowed, unchanged) as a result EXR. The variance planes are written as they
 * are (divided by img->scale²) with img->scale in mcstat.scale. Non-finite values still
 * present in any plane are written as 0; mcstat.nonfinite is
 * mcs_result_image_nonfinite_total(img). Errors of mcs_exr_write; MCS_ERR_INVALID_ARGUMENT
 * for a scale that is not finite and positive.
 */
mcs_result mcs_exr_schema_write_result(const char *path, const struct mcs_result_image *img,
                                       const struct mcs_exr_write_opts *opts,
                                       char err[MCS_ERR_LEN]);

/**
 * Read a result EXR into *out (initialised here). A layer is present when all its channels
 * are; a partial layer is MCS_ERR_FILE_FORMAT. out->scale is mcstat.scale (required from
 * version 2; a version 1 file stored the variances unscaled, so it reads with scale 1): the
 * true variances are mcs_result_image_variance(out, plane, i). out->nonfinite is the file's
 * mcstat.nonfinite. On failure *out is zeroed.
 */
mcs_result mcs_exr_schema_read_result(const char *path, const struct mcs_exr_limits *lim,
                                      struct mcs_result_image *out, char err[MCS_ERR_LEN]);

#endif
