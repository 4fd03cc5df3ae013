/*
 * checkpoint: a job's state after a finished iteration, in its directory, atomic and
 * checksummed, so a restarted daemon resumes it bit for bit.
 *
 * File ckpt-<iteration>.bin (iteration = the next one to render), little-endian:
 *   "MCSDCKP1" | u32 format version | spec | job state | convergence rows | layout check
 *   | counts u64[P] | records f64[P·nplanes] | budgets u32[P] | u64 XXH3-64 of all before.
 * Format 4 stores the job's channel mask (R for a grey scene) and its reason after the
 * features; format 3 files, which predate it, still load, as RGB jobs.
 * A job that has merged no sample yet (its first checkpoint, written on submit) stores planes
 * = 0 and no counts or records: loading gives it zeroed accumulators.
 * Written through mcs_outfile (unique temporary, fsync, rename, directory fsync); the newest
 * cfg.checkpoint_keep files are kept. Loading tries the newest first and falls back to an
 * older one when a file is truncated or its checksum does not match.
 * Thread-safety: runs on the thread pool on a job the pool owns, or at start-up.
 */
#ifndef CHECKPOINT_H
#define CHECKPOINT_H

#include "job.h"

#define CHECKPOINT_PREFIX "ckpt-"
#define CHECKPOINT_SUFFIX ".bin"

/**
 * Write j's state with `next_iteration`, budgets `budget` and `state` (the job's own fields
 * are not modified). Removes checkpoints older than the newest `keep`.
 */
mcs_result checkpoint_write(const struct job *j, uint32_t next_iteration, const uint32_t *budget,
                            enum job_state state, uint32_t keep, char err[MCS_ERR_LEN]);

/**
 * Rebuild a job from the newest good checkpoint in dir (tile_size as configured). *used
 * (may be NULL) receives the iteration of the file used; corrupt files are logged and
 * skipped. MCS_ERR_NOT_FOUND when no checkpoint is good.
 */
mcs_result checkpoint_load(const char *dir, uint32_t tile_size, struct job **out, uint32_t *used,
                           char err[MCS_ERR_LEN]);

#endif
