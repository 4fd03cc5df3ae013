/*
 * ingest: a worker's TILE_RESULT, from its verified frame to its TILE_ACK — judged against the
 * daemon's leases, decoded, validated against the lease's counts and merged into the job's
 * accumulators, then acknowledged; the last tile of an iteration starts its end (iteration.h).
 *
 * Two paths, the same outcome and the same bits:
 *   - on the loop (ingest_tile_result): the frame was decoded by conn_dispatch; judged,
 *     validated and merged at once, answered at once;
 *   - on the pool (decode_on_pool=1, ingest_frame): judged on the loop from the payload's head
 *     (mcs_wire_peek_tile_result), then decoded, validated and merged on libuv's thread pool
 *     under d->merge_lock, at most INGEST_MAX_INFLIGHT per connection. Replies keep request
 *     order: every other frame of that connection waits (ingest_must_wait) until the
 *     connection's earlier ingests are answered. Distinct tiles commute, so the pool's order of
 *     merges cannot change any pixel's bits (job.h).
 * Outcomes: MERGED; DUPLICATE (the tile was already merged, or its iteration is over) and STALE
 * (no live lease of this connection) acknowledged and dropped; a mismatching head (job,
 * iteration, rectangle) ERROR MCS_ERR_MISMATCH; a payload that fails to decode or validate its
 * typed ERROR. Each is counted in d->count. Loop thread only, except the pool work itself.
 */
#ifndef INGEST_H
#define INGEST_H

#include <stdbool.h>
#include <stdint.h>

#include "server.h"

#define INGEST_MAX_INFLIGHT 4 /* tile results of one connection on the pool (libuv: 4 threads) */

/** Judge, validate and merge a decoded TILE_RESULT r of c on the loop, and answer it.
 *  decode_ms is what its decode took, payload_len its payload's size (convergence figures). */
void ingest_tile_result(struct conn *c, uint32_t rid, const struct mcs_msg_tile_result *r,
                        double decode_ms, uint32_t payload_len);

/** decode_on_pool: take a verified TILE_RESULT frame (h, payload: borrowed, copied when
 *  queued), judge it now and hand its decode and merge to the pool; it is answered in order. */
void ingest_frame(struct conn *c, const struct mcs_proto_header *h, const uint8_t *payload);

/** True when frame h of c must wait in c's buffer: c has ingests in flight and h is not a
 *  TILE_RESULT that may join them (replies keep request order). */
bool ingest_must_wait(const struct conn *c, const struct mcs_proto_header *h);

/** Free every idle decode pool of finished ingests (at exit). */
void ingest_fini(struct mcstatd *d);

#endif
