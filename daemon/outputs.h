/*
 * outputs: the files a job leaves in its directory — result.exr (DESIGN.md "Result EXR",
 * assembled by lib's mcs_result_image_copy_frame),
 * stats.exr (the final statistics EXR) and convergence.csv (one row per iteration).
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

/** Path of one output of job j (dir/name) into buf; MCS_ERR_TOO_BIG when it does not fit. */
mcs_result outputs_path(const struct job *j, const char *name, char *buf, size_t size);

/** Write convergence.csv from rows[0..nrows) atomically. */
mcs_result outputs_write_convergence(const struct job *j, const struct job_iter_row *rows,
                                     uint32_t nrows, char err[MCS_ERR_LEN]);

#endif
