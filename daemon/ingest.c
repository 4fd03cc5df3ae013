/*
 * ingest: tile results judged, validated, merged and acknowledged, on the loop or the pool.
 *
 * A result's tile is reserved (TILE_DONE) from the moment it is judged mergeable until its
 * outcome is known, so a second result of it is a duplicate even while the first is on the
 * pool; a result that then fails validation frees the tile again.
 */
#include "ingest.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "iteration.h"
#include "mcs_clock.h"
#include "scheduler.h"

/* ---- on the loop ------------------------------------------------------------------------ */

static void send_ack(struct conn *c, uint32_t rid, const struct mcs_msg_tile_result *r,
                     enum mcs_proto_ack outcome)
{
    struct mcs_msg m;
    memset(&m, 0, sizeof m);
    m.type = MCS_MSG_TILE_ACK;
    m.u.tile_ack.job_id = r->job_id;
    m.u.tile_ack.lease_id = r->lease_id;
    m.u.tile_ack.iteration = r->iteration;
    m.u.tile_ack.outcome = (uint8_t)outcome;
    server_send(c, rid, 0, &m);
}

/* The lease's budgets of tile tl, tile-local (row-major), for mcs_stats_merge_checked: the
 * result must carry exactly these counts. NULL when out of memory. */
static uint32_t *tile_budgets(const struct job *j, const struct tile *tl)
{
    uint32_t *want = malloc((size_t)tl->w * tl->h * sizeof *want);
    if (!want)
        return NULL;
    for (uint32_t y = 0; y < tl->h; y++)
        memcpy(want + (size_t)y * tl->w, j->budget + (size_t)(tl->y0 + y) * j->spec.width + tl->x0,
               tl->w * sizeof *want);
    return want;
}

/* What a tile result's head says against the daemon's leases. */
enum verdict { VERDICT_MERGE, VERDICT_STALE, VERDICT_MISMATCH, VERDICT_DUPLICATE };

/* Judge r (only its head: ids, iteration, rectangle) and count the outcome; a duplicate's
 * lease ends here. *out gets the lease of a VERDICT_MERGE or VERDICT_MISMATCH. */
static enum verdict judge_result(struct conn *c, const struct mcs_msg_tile_result *r,
                                 struct lease **out)
{
    struct mcstatd *d = c->d;
    struct lease *l = sched_find(d, r->lease_id);
    *out = l;
    if (!l || l->conn != c) {
        d->count.stale_leases++;
        return VERDICT_STALE;
    }
    struct job *j = l->job;
    const struct tile *tl = &j->tiles[l->tile];
    if (r->job_id != j->id || r->iteration != l->iteration || r->tile.x != tl->x0 ||
        r->tile.y != tl->y0 || r->tile.w != tl->w || r->tile.h != tl->h) {
        d->count.invalid_results++;
        return VERDICT_MISMATCH;
    }
    if (l->iteration != j->iteration || tl->state == TILE_DONE || j->state != JOB_RUNNING) {
        d->count.duplicate_results++;
        j->duplicates++;
        sched_release(d, l);
        return VERDICT_DUPLICATE;
    }
    return VERDICT_MERGE;
}

static void mismatch_error(struct conn *c, uint32_t rid, uint64_t lease_id)
{
    server_send_error(c, rid, MCS_ERR_MISMATCH,
                      "result does not match lease %llu (job, iteration or tile)",
                      (unsigned long long)lease_id);
}

/* Tile `tile` of j is merged (its lease, when still live, ends): count it, and start the end
 * of the iteration after its last tile. */
static void tile_merged(struct mcstatd *d, struct job *j, uint32_t tile, uint64_t lease_id,
                        double transfer_ms, double merge_ms, uint32_t payload_len)
{
    struct lease *l = sched_find(d, lease_id);
    if (l)
        sched_release(d, l);
    const struct tile *tl = &j->tiles[tile];
    j->tiles[tile].state = TILE_DONE;
    j->tiles_done++;
    d->count.results_accepted++;
    double now = mcstatd_now_ms(d);
    j->transfer_ms += transfer_ms;
    j->merge_ms += merge_ms;
    j->wire_bytes += payload_len;
    j->wire_pixel_results += (uint64_t)tl->w * tl->h;
    j->last_tile_ms = now;
    if (j->tiles_done == j->ntiles && j->state == JOB_RUNNING && iter_start(d, j) != MCS_OK) {
        j->state = JOB_FAILED;
        snprintf(j->error, sizeof j->error, "cannot queue the end of iteration %u", j->iteration);
        job_release_end_buffers(j);
    }
}

void ingest_tile_result(struct conn *c, uint32_t rid, const struct mcs_msg_tile_result *r,
                        double decode_ms, uint32_t payload_len)
{
    struct mcstatd *d = c->d;
    double t0 = mcstatd_now_ms(d);
    struct lease *l = NULL;
    enum verdict v = judge_result(c, r, &l);
    if (v == VERDICT_STALE || v == VERDICT_DUPLICATE) {
        send_ack(c, rid, r, v == VERDICT_STALE ? MCS_ACK_STALE : MCS_ACK_DUPLICATE);
        return;
    }
    if (v == VERDICT_MISMATCH) {
        mismatch_error(c, rid, l->id);
        return;
    }
    struct job *j = l->job;
    const struct tile *tl = &j->tiles[l->tile];
    char err[MCS_ERR_LEN] = "out of memory";
    uint32_t *want = tile_budgets(j, tl);
    mcs_result rc = want ? mcs_stats_merge_checked(&j->acc, tl->x0, tl->y0, &r->stats, want, err)
                         : MCS_ERR_OUT_OF_MEMORY;
    free(want);
    if (rc != MCS_OK) {
        d->count.invalid_results++;
        server_send_error(c, rid, rc, "tile result rejected: %s", err);
        return;
    }
    send_ack(c, rid, r, MCS_ACK_MERGED);
    tile_merged(d, j, l->tile, l->id, decode_ms, mcstatd_now_ms(d) - t0, payload_len);
}

/* ---- on the thread pool (decode_on_pool) ----------------------------------------------- */

struct ingest_pool {
    struct mcs_wire_pool pool;
    struct ingest_pool *next;
};

/* One TILE_RESULT of a connection: judged on the loop, then (VERDICT_MERGE) decoded, validated
 * and merged on the pool; its reply waits until every earlier ingest of its connection is done. */
struct ingest {
    uv_work_t req;
    struct conn *c;
    struct job *j;
    uint32_t rid, tile, payload_len;
    enum verdict verdict;
    struct mcs_msg_tile_result head; /* the peeked ids, for the ACK */
    uint64_t lease_id;
    uint8_t *payload; /* the frame's payload (owned until decoded) */
    uint32_t *want;   /* the lease's budgets, tile-local (owned) */
    struct ingest_pool *pool;
    double decode_ms, merge_ms;
    bool done;
    mcs_result rc;
    char err[MCS_ERR_LEN];
    struct ingest *next;
};

bool ingest_must_wait(const struct conn *c, const struct mcs_proto_header *h)
{
    return c->ingest_head &&
           (h->type != MCS_MSG_TILE_RESULT || c->ingest_count >= INGEST_MAX_INFLIGHT);
}

static void ingest_work(uv_work_t *req)
{
    struct ingest *g = req->data;
    struct mcstatd *d = g->c->d;
    struct mcs_msg m;
    double t0 = mcs_clock_now_ms();
    g->rc = mcs_wire_decode_pooled(MCS_MSG_TILE_RESULT, g->payload, g->payload_len, &m,
                                   &g->pool->pool, g->err);
    free(g->payload);
    g->payload = NULL;
    double t1 = mcs_clock_now_ms();
    g->decode_ms = t1 - t0;
    if (g->rc != MCS_OK)
        return;
    const struct tile *tl = &g->j->tiles[g->tile];
    /* The tile's own checks read only the tile: outside the lock, so ingests validate in
     * parallel and hold the lock for the checks against the frame and the merge alone. */
    g->rc = mcs_stats_validate(&m.u.tile_result.stats, g->want, g->err);
    if (g->rc == MCS_OK) {
        uv_mutex_lock(&d->merge_lock);
        g->rc =
            mcs_stats_merge_validated(&g->j->acc, tl->x0, tl->y0, &m.u.tile_result.stats, g->err);
        uv_mutex_unlock(&d->merge_lock);
    }
    mcs_msg_recycle(&m, &g->pool->pool);
    g->merge_ms = mcs_clock_now_ms() - t1;
}

/* The reply of a finished ingest, and what its outcome does to the job. */
static void ingest_finish(struct mcstatd *d, struct ingest *g)
{
    struct conn *c = g->c;
    bool open = !c->closed;
    if (g->verdict == VERDICT_STALE || g->verdict == VERDICT_DUPLICATE) {
        if (open)
            send_ack(c, g->rid, &g->head,
                     g->verdict == VERDICT_STALE ? MCS_ACK_STALE : MCS_ACK_DUPLICATE);
    } else if (g->verdict == VERDICT_MISMATCH) {
        if (open)
            mismatch_error(c, g->rid, g->lease_id);
    } else if (g->rc == MCS_OK) {
        if (open)
            send_ack(c, g->rid, &g->head, MCS_ACK_MERGED);
        tile_merged(d, g->j, g->tile, g->lease_id, g->decode_ms, g->merge_ms, g->payload_len);
    } else {
        struct tile *tl = &g->j->tiles[g->tile]; /* reserved at the judgement: free it again */
        if (g->j->iteration == g->head.iteration && tl->state == TILE_DONE)
            tl->state = tl->holders > 0 ? TILE_LEASED : TILE_PENDING;
        if (g->rc == MCS_ERR_PROTO_TRUNCATED || g->rc == MCS_ERR_PROTO_MALFORMED ||
            g->rc == MCS_ERR_PROTO_OVERSIZE || g->rc == MCS_ERR_PROTO_CODEC)
            d->count.bad_payload++;
        else
            d->count.invalid_results++;
        if (open)
            server_send_error(c, g->rid, g->rc, "tile result rejected: %s", g->err);
    }
}

/* Reply to every finished ingest at the head of c's list, in order; resume c's input. */
static void ingest_drain(struct conn *c)
{
    struct mcstatd *d = c->d;
    while (c->ingest_head && c->ingest_head->done) {
        struct ingest *g = c->ingest_head;
        c->ingest_head = g->next;
        if (!c->ingest_head)
            c->ingest_tail = NULL;
        c->ingest_count--;
        ingest_finish(d, g);
        if (g->pool) {
            g->pool->next = d->idle_pools;
            d->idle_pools = g->pool;
        }
        free(g->payload);
        free(g->want);
        free(g);
    }
    if (!c->ingest_head && c->free_when_drained)
        server_free(c);
    else
        server_resume(c);
    mcstatd_maybe_exit(d);
}

static void ingest_after(uv_work_t *req, int status)
{
    struct ingest *g = req->data;
    struct mcstatd *d = g->c->d;
    d->ingest_inflight--;
    if (status != 0 && g->rc == MCS_OK)
        g->rc = mcs_fail(g->err, MCS_ERR_INTERNAL, "the decode was cancelled");
    g->done = true;
    ingest_drain(g->c);
}

/* Hand a VERDICT_MERGE result to the pool: its payload and budgets copied, its tile reserved
 * (TILE_DONE: a second result is a duplicate) until the outcome is known. */
static mcs_result ingest_queue(struct mcstatd *d, struct ingest *g, const struct lease *l,
                               const uint8_t *payload)
{
    g->j = l->job;
    g->tile = l->tile;
    g->payload = malloc(g->payload_len);
    g->want = tile_budgets(g->j, &g->j->tiles[g->tile]);
    g->pool = d->idle_pools;
    if (g->pool)
        d->idle_pools = g->pool->next;
    else
        g->pool = calloc(1, sizeof *g->pool);
    if (!g->payload || !g->want || !g->pool)
        return MCS_ERR_OUT_OF_MEMORY;
    memcpy(g->payload, payload, g->payload_len);
    g->req.data = g;
    /* Everything the pool thread reads or writes is set before it can start: from
     * uv_queue_work on, g belongs to it until ingest_after. */
    enum tile_state was = g->j->tiles[g->tile].state;
    g->j->tiles[g->tile].state = TILE_DONE;
    d->ingest_inflight++;
    if (uv_queue_work(d->loop, &g->req, ingest_work, ingest_after) != 0) {
        d->ingest_inflight--;
        g->j->tiles[g->tile].state = was;
        return MCS_ERR_INTERNAL;
    }
    return MCS_OK;
}

/* A TILE_RESULT frame with decode_on_pool: judged now, decoded and merged on the pool. */
void ingest_frame(struct conn *c, const struct mcs_proto_header *h, const uint8_t *payload)
{
    struct mcstatd *d = c->d;
    struct ingest *g = calloc(1, sizeof *g);
    char err[MCS_ERR_LEN] = "";
    if (!g) {
        server_send_error(c, h->request_id, MCS_ERR_OUT_OF_MEMORY, "out of memory");
        return;
    }
    mcs_result rc = mcs_wire_peek_tile_result(payload, h->payload_len, &g->head, err);
    if (rc != MCS_OK) {
        free(g);
        d->count.bad_payload++;
        server_send_error(c, h->request_id, rc, "TILE_RESULT: %s", err);
        return;
    }
    g->c = c;
    g->rid = h->request_id;
    g->payload_len = h->payload_len;
    g->lease_id = g->head.lease_id;
    struct lease *l = NULL;
    g->verdict = judge_result(c, &g->head, &l);
    mcs_result qrc = g->verdict == VERDICT_MERGE ? ingest_queue(d, g, l, payload) : MCS_OK;
    if (g->verdict != VERDICT_MERGE || qrc != MCS_OK) { /* never queued: g is still ours */
        g->rc = qrc;
        g->done = true; /* answered in order by ingest_drain */
    }
    if (c->ingest_tail)
        c->ingest_tail->next = g;
    else
        c->ingest_head = g;
    c->ingest_tail = g;
    c->ingest_count++;
    if (g->done)
        ingest_drain(c);
}

void ingest_fini(struct mcstatd *d)
{
    while (d->idle_pools) {
        struct ingest_pool *p = d->idle_pools;
        d->idle_pools = p->next;
        mcs_wire_pool_fini(&p->pool);
        free(p);
    }
}
