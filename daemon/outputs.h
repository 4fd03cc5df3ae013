/*
 * outputs: the files a job leaves in its directory — result.exr (DESIGN.md "Result EXR",
 * assembled by lib's mcs_result_image_copy_frame),
 * stats.exr (the final statistics EXR), convergence.csv (one row per iteration; columns in
 * README "Outputs"), preview.png (the denoised image, tone-mapped: lib/mcs_png.h) and spp.png
 * (samples per pixel as a heat map with its scale).
 * Every file is written atomically (lib/mcs_outfile via the EXR writers' temporaries).
 * Runs on the thread pool; touches only its arguments.
 */
#ifndef OUTPUTS_H
#define OUTPUTS_H

#include "job.h"
#include "mcs_exr_schema.h"
#include "mcs_frame.h"

#define OUTPUTS_RESULT      "result.exr"
#define OUTPUTS_STATS       "stats.exr"
#define OUTPUTS_CONVERGENCE "convergence.csv"
#define OUTPUTS_PREVIEW     "preview.png"
#define OUTPUTS_SPP         "spp.png"
#define OUTPUTS_BYTES       "bytes.json"

/** Path of one output of job j (dir/name) into buf; MCS_ERR_TOO_BIG when it does not fit. */
mcs_result outputs_path(const struct job *j, const char *name, char *buf, size_t size);

/** Write convergence.csv from rows[0..nrows) atomically, and bytes.json beside it. */
mcs_result outputs_write_convergence(const struct job *j, const struct job_iter_row *rows,
                                     uint32_t nrows, char err[MCS_ERR_LEN]);

/**
 * The byte accounting of job j as a new JSON object (NULL when out of memory): the layout and
 * its features, what the job left out and why, bytes per pixel on the wire (raw: the layout's
 * doubles and count; received: TILE_RESULT payload bytes of the merged results per pixel and
 * merge, counted by this daemon process since it started or resumed the job) and on disk (the
 * layout's float32 planes and count; stats.exr's size per pixel once it exists).
 */
struct json_t *outputs_bytes_json(const struct job *j);

/** Write bytes.json (outputs_bytes_json) atomically. */
mcs_result outputs_write_bytes(const struct job *j, char err[MCS_ERR_LEN]);

/** Write preview.png from the denoised image rgb ([3·w·h] planar) of job j. */
mcs_result outputs_write_preview(const struct job *j, const float *rgb, uint32_t w, uint32_t h,
                                 char err[MCS_ERR_LEN]);

/** Write spp.png: the heat map of the samples per pixel count[w·h] of job j. */
mcs_result outputs_write_spp(const struct job *j, const uint64_t *count, uint32_t w, uint32_t h,
                             char err[MCS_ERR_LEN]);

#endif
