/*
 * scheduler: leases of tiles to workers — fair share between jobs, timeouts, renewal,
 * re-leasing, and duplicates of the oldest outstanding leases when every queue is empty.
 *
 * A tile of the current iteration is pending, leased (one or more live leases) or done. A
 * lease ends when its result arrives, when it expires (deadline passed), or when its holder's
 * connection closes; a leased tile whose last lease ends without a result is pending again.
 * When no job has a pending tile, an idle worker gets a second lease of the oldest outstanding
 * tile (at most cfg.max_duplicates extra holders), so one slow node does not hold the
 * iteration barrier; the first valid result wins and the rest are acknowledged as duplicates.
 * Fair share: among jobs with pending tiles, the one with the fewest live leases is served,
 * ties going to the one served longest ago.
 */
#ifndef SCHEDULER_H
#define SCHEDULER_H

#include "mcstatd.h"

/** Grant one lease to conn, or return NULL when there is nothing to lease (or stopping). */
struct lease *sched_grant(struct mcstatd *d, struct conn *conn, double now_ms);

/** The live lease with this id, or NULL. */
struct lease *sched_find(struct mcstatd *d, uint64_t lease_id);

/** End a lease (result in, expired or holder gone) and free it; the tile becomes pending
 *  again when it is not done and has no other live lease. */
void sched_release(struct mcstatd *d, struct lease *l);

/** End every lease held by conn (its connection is closing). */
void sched_release_conn(struct mcstatd *d, struct conn *conn);

/** Push a lease's deadline to now + lease_timeout_ms. */
void sched_renew(struct mcstatd *d, struct lease *l, double now_ms);

/** Expire every lease whose deadline has passed; returns how many. */
uint32_t sched_sweep(struct mcstatd *d, double now_ms);

#endif
