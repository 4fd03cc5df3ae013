/*
 * scheduler: the lease list and the choice of the next tile.
 *
 * The daemon keeps all live leases in one list in grant order, so the oldest outstanding
 * lease is the head; the list is short (a few leases per worker), so lookups are linear.
 */
#include "scheduler.h"

#include <stdlib.h>

static struct lease *lease_new(struct mcstatd *d, struct job *j, uint32_t t, struct conn *conn,
                               double now_ms)
{
    struct lease *l = calloc(1, sizeof *l);
    if (!l)
        return NULL;
    l->id = ++d->next_lease_id;
    l->job = j;
    l->iteration = j->iteration;
    l->tile = t;
    l->conn = conn;
    l->granted_ms = now_ms;
    l->deadline_ms = now_ms + (double)d->cfg.lease_timeout_ms;
    l->prev = d->lease_tail;
    if (d->lease_tail)
        d->lease_tail->next = l;
    else
        d->lease_head = l;
    d->lease_tail = l;
    d->nleases++;
    struct tile *tl = &j->tiles[t];
    if (tl->holders++ == 0)
        tl->leased_at_ms = now_ms;
    tl->state = TILE_LEASED;
    j->leases_out++;
    d->count.leases_granted++;
    return l;
}

/* The first pending tile of j, or UINT32_MAX. Tiles are scanned in order, so a job's
 * iteration fills in row-major order and the oldest (lowest) pending tile goes first. */
static uint32_t first_pending(const struct job *j)
{
    for (uint32_t t = 0; t < j->ntiles; t++)
        if (j->tiles[t].state == TILE_PENDING)
            return t;
    return UINT32_MAX;
}

static struct job *fair_share_pick(struct mcstatd *d, uint32_t *tile)
{
    struct job *best = NULL;
    uint32_t best_tile = UINT32_MAX;
    for (struct job *j = d->jobs; j; j = j->next) {
        if (j->state != JOB_RUNNING)
            continue;
        uint32_t t = first_pending(j);
        if (t == UINT32_MAX)
            continue;
        if (!best || j->leases_out < best->leases_out ||
            (j->leases_out == best->leases_out && j->sched_seq < best->sched_seq)) {
            best = j;
            best_tile = t;
        }
    }
    *tile = best_tile;
    return best;
}

static bool conn_holds_tile(const struct mcstatd *d, const struct conn *conn,
                            const struct lease *of)
{
    for (const struct lease *l = d->lease_head; l; l = l->next)
        if (l->conn == conn && l->job == of->job && l->iteration == of->iteration &&
            l->tile == of->tile)
            return true;
    return false;
}

/* The oldest outstanding lease whose tile may take one more holder, for a duplicate. */
static struct lease *duplicate_candidate(struct mcstatd *d, const struct conn *conn)
{
    for (struct lease *l = d->lease_head; l; l = l->next) {
        struct job *j = l->job;
        if (j->state != JOB_RUNNING || l->iteration != j->iteration)
            continue;
        const struct tile *tl = &j->tiles[l->tile];
        if (tl->state != TILE_LEASED || tl->holders > (uint32_t)d->cfg.max_duplicates)
            continue;
        if (!conn_holds_tile(d, conn, l))
            return l;
    }
    return NULL;
}

struct lease *sched_grant(struct mcstatd *d, struct conn *conn, double now_ms)
{
    if (d->stopping)
        return NULL;
    uint32_t t;
    struct job *j = fair_share_pick(d, &t);
    if (j) {
        j->sched_seq = ++d->sched_seq;
        return lease_new(d, j, t, conn, now_ms);
    }
    struct lease *old = duplicate_candidate(d, conn);
    if (!old)
        return NULL;
    struct lease *l = lease_new(d, old->job, old->tile, conn, now_ms);
    if (l)
        d->count.leases_duplicated++;
    return l;
}

struct lease *sched_find(struct mcstatd *d, uint64_t lease_id)
{
    for (struct lease *l = d->lease_head; l; l = l->next)
        if (l->id == lease_id)
            return l;
    return NULL;
}

void sched_release(struct mcstatd *d, struct lease *l)
{
    if (l->prev)
        l->prev->next = l->next;
    else
        d->lease_head = l->next;
    if (l->next)
        l->next->prev = l->prev;
    else
        d->lease_tail = l->prev;
    d->nleases--;
    struct job *j = l->job;
    if (l->iteration == j->iteration && j->state == JOB_RUNNING) {
        struct tile *tl = &j->tiles[l->tile];
        if (tl->holders > 0)
            tl->holders--;
        if (tl->holders == 0 && tl->state == TILE_LEASED)
            tl->state = TILE_PENDING;
        if (j->leases_out > 0)
            j->leases_out--;
    }
    free(l);
}

void sched_release_conn(struct mcstatd *d, struct conn *conn)
{
    struct lease *l = d->lease_head;
    while (l) {
        struct lease *next = l->next;
        if (l->conn == conn)
            sched_release(d, l);
        l = next;
    }
}

void sched_renew(struct mcstatd *d, struct lease *l, double now_ms)
{
    l->deadline_ms = now_ms + (double)d->cfg.lease_timeout_ms;
}

uint32_t sched_sweep(struct mcstatd *d, double now_ms)
{
    uint32_t expired = 0;
    struct lease *l = d->lease_head;
    while (l) {
        struct lease *next = l->next;
        if (l->deadline_ms <= now_ms) {
            sched_release(d, l);
            d->count.leases_expired++;
            expired++;
        }
        l = next;
    }
    return expired;
}
