/*
 * checkpoint: a job's state after a finished iteration, in its directory, atomic and
 * checksummed, so a restarted daemon resumes it bit for bit.
 *
 * File ckpt-<iteration>.bin (iteration = the next one to render), little-endian:
 *   "MCSDCKP1" | u32 format version | spec | job state | convergence rows | layout check
 *   | counts u64[P] | records f64[P·nplanes] | budgets u32[P] | u64 XXH3-64 of all before.
 * Format 4 stores the job's channel mask (R for a grey scene) and its reason after the
 * features; format 3 files, which predate it, still load, as RGB jobs. Format 5 adds the
 * spec's lagged_budget after them, and after the budgets a u32 lag word (0: nothing more,
 * 1: u32[P] budgets of the iteration after the next follow, 2: the next iteration is the
 * last) — a lagged job resumes with both iterations' budgets (job.h "Lagged budgets");
 * formats 3 and 4 still load, as synchronous jobs.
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

/** What a checkpoint says comes next (the job's own fields say what has been done). */
struct checkpoint_next {
    uint32_t iteration;     /* the next iteration to render */
    const uint32_t *budget; /* [P] its budgets */
    const uint32_t *ahead;  /* lagged: [P] budgets of the iteration after it; NULL: none */
    bool last;              /* lagged: the next iteration is the job's last */
    enum job_state state;
};

/**
 * Write j's accumulators, spec, counters and rows with what comes next (n); the job's own
 * fields are not modified. Removes checkpoints older than the newest `keep`. A job loaded from
 * it has iteration, budget, budget_ahead, lag_last and state from n.
 */
mcs_result checkpoint_write(const struct job *j, const struct checkpoint_next *n, uint32_t keep,
                            char err[MCS_ERR_LEN]);

/**
 * Rebuild a job from the newest good checkpoint in dir (tile_size as configured). *used
 * (may be NULL) receives the iteration of the file used; corrupt files are logged and
 * skipped. MCS_ERR_NOT_FOUND when no checkpoint is good. First removes (and logs) the
 * temporary files of writes into dir that a crash cut short (mcs_outfile's
 * "<output>.<16 hex>.tmp"): call it only while nothing writes into dir (start-up).
 */
mcs_result checkpoint_load(const char *dir, uint32_t tile_size, struct job **out, uint32_t *used,
                           char err[MCS_ERR_LEN]);

#endif
