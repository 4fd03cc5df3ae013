/*
 * status: HEALTH and STATUS replies (JSON via jansson), JOB_INFO records and RESULT_FETCH
 * chunks. All on the loop thread, from fields the loop owns, so they are answered at once
 * even while a frame denoises on the thread pool.
 */
#ifndef STATUS_H
#define STATUS_H

#include "server.h"

/** Fill a JOB_INFO record for j. */
void status_job_info(struct mcstatd *d, const struct job *j, struct mcs_msg_job_info *out);

/** Send HEALTH_REPLY (full false) or STATUS_REPLY (full true; job_id 0 = every job). */
void status_send(struct conn *c, uint32_t rid, bool full, uint64_t job_id);

/** Answer RESULT_FETCH with one RESULT_DATA chunk of a finished job's output file. */
void status_send_file(struct conn *c, uint32_t rid, const struct mcs_msg_result_fetch *f);

#endif
