/*
 * mcs_png: 8-bit PNG pictures of a job for people — a tone-mapped sRGB preview of an image and
 * a heat map of a per-pixel count with its colour scale. Not data files: the EXRs are those.
 *
 * Images are planar float32 RGB as in mcs_metrics.h ([3·w·h]: the R plane, then G, then B).
 * The preview's tone map is "clip": each linear value is clamped to [0, 1] (NaN and negative
 * values to 0, +Inf to 1) and encoded with the sRGB transfer function (IEC 61966-2-1), rounded
 * to 8 bits; no exposure or curve, so a value of 1 is white, as the renderer's film means it.
 *
 * The heat map colours each pixel's count linearly between the frame's min and max (viridis:
 * dark violet at min, yellow at max; one colour when min = max) and appends below the frame a
 * colour bar MCS_PNG_BAR_ROWS rows high: a gap, the gradient from min (left) to max (right) and
 * the min and max values printed in digits under its two ends. Both values are also written as
 * PNG tEXt chunks (keywords MCS_PNG_KEY_MIN and MCS_PNG_KEY_MAX, decimal) for programs.
 *
 * PNGs are encoded with stb_image_write and written atomically (lib/mcs_outfile). Errors:
 * MCS_ERR_INVALID_ARGUMENT (empty size), MCS_ERR_TOO_BIG (over MCS_PNG_MAX_SIDE per side),
 * MCS_ERR_OUT_OF_MEMORY, MCS_ERR_IO, each with a one-line reason in err. Thread-safe.
 */
#ifndef MCS_PNG_H
#define MCS_PNG_H

#include <stdint.h>

#include "mcs_result.h"

#define MCS_PNG_MAX_SIDE 65536        /* pixels per side */
#define MCS_PNG_BAR_ROWS 16           /* rows the heat map's colour bar adds below the frame */
#define MCS_PNG_KEY_MIN  "mcstat.min" /* tEXt keyword of the heat map's minimum */
#define MCS_PNG_KEY_MAX  "mcstat.max" /* tEXt keyword of the heat map's maximum */

/** The preview's 8-bit sRGB code of a linear value (the "clip" tone map above). Pure. */
uint8_t mcs_png_srgb8(float linear);

/** Write the planar RGB image rgb of w × h as a tone-mapped 8-bit sRGB PNG at path. */
mcs_result mcs_png_write_preview(const char *path, const float *rgb, uint32_t w, uint32_t h,
                                 char err[MCS_ERR_LEN]);

/**
 * Write the heat map of values[w·h] (row-major) at path: w × (h + MCS_PNG_BAR_ROWS) RGB
 * pixels, the scale's min and max in tEXt chunks and printed under the bar.
 */
mcs_result mcs_png_write_heatmap(const char *path, const uint64_t *values, uint32_t w, uint32_t h,
                                 char err[MCS_ERR_LEN]);

#endif
