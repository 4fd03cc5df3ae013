/*
 * iteration: the end of an iteration, run on libuv's thread pool (never on the loop).
 *
 * When the last tile of iteration k is merged, iter_start hands the job to the pool: finalize
 * the frame, estimate the noise, decide whether a stop condition holds, run the variance
 * passes and mcs_budget (adaptive variants) or the next uniform count, run the mean pass and
 * write an image where one is due (32·2^k mean spp, the end), write the checkpoint, and, at
 * the end, the outputs. Back on the loop, the job opens iteration k + 1 with the new budgets
 * (or is done). While it runs the job is JOB_ITERATING and its accumulators belong to the pool.
 */
#ifndef ITERATION_H
#define ITERATION_H

#include "mcstatd.h"

/**
 * Queue the end of j's current iteration; j must have every tile done. While the denoise
 * engine is still building, the end waits (in arrival order) until iter_engine_settled; when
 * the build failed, the job fails at once with the build's error.
 */
mcs_result iter_start(struct mcstatd *d, struct job *j);

/** The engine build has finished (d->engine_state READY or FAILED): queue, or fail, every end
 *  of iteration that waited for it. Loop thread only. */
void iter_engine_settled(struct mcstatd *d);

#endif
