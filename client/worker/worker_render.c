/*
 * worker_render: the render thread of mcstat-worker (worker_state.h). It renders exactly the
 * samples a lease names, [first[i], first[i] + count[i]) for pixel i of the tile, so the
 * result is the same bits whichever worker renders it and however many threads it uses
 * (render_rect: one merge per pixel).
 */
#include <inttypes.h>
#include <string.h>
#include <unistd.h>

#include "mcs_log.h"
#include "render.h"
#include "worker_cache.h"
#include "worker_state.h"

void worker_wake(const struct worker_state *w)
{
    const char byte = 1;
    ssize_t k = write(w->wake_wr, &byte, 1);
    (void)k; /* EAGAIN: the pipe is full, so the I/O thread will wake anyway */
}

void worker_slot_clear(struct worker_slot *s)
{
    mcs_msg_free(&s->lease);
    mcs_stats_fini(&s->result.u.tile_result.stats);
    memset(s, 0, sizeof *s);
}

/* Render one lease into a TILE_RESULT message (*res is zeroed first). */
static mcs_result render_lease(struct worker_cache *cache, uint32_t threads,
                               const struct mcs_msg_work_lease *l, struct mcs_msg *res,
                               uint64_t *samples, char err[MCS_ERR_LEN])
{
    memset(res, 0, sizeof *res);
    const struct render_job *job = NULL;
    mcs_result rc = worker_cache_get(cache, l, &job, err);
    if (rc != MCS_OK)
        return rc;
    res->type = MCS_MSG_TILE_RESULT;
    struct mcs_msg_tile_result *r = &res->u.tile_result;
    r->job_id = l->job_id;
    r->lease_id = l->lease_id;
    r->iteration = l->iteration;
    r->tile = l->tile;
    rc = mcs_stats_init(&r->stats, &l->layout, l->tile.w, l->tile.h);
    /* A grey scene's lease: channel 0 only while the samples stay grey (mcs_stats.h). */
    if (rc == MCS_OK && l->layout.channels == MCS_LAYOUT_CHANNELS_R &&
        (rc = mcs_stats_grey_begin(&r->stats)) != MCS_OK)
        mcs_stats_fini(&r->stats);
    if (rc != MCS_OK)
        return mcs_fail(err, rc, "tile statistics: %s", mcs_strerror(rc));
    struct render_range range = {.first_px = l->first, .count_px = l->count};
    struct render_options ro = {.threads = threads};
    struct render_counters cnt = {0};
    rc = render_rect(job, l->tile.x, l->tile.y, l->tile.w, l->tile.h, &range, &ro, &r->stats,
                     &cnt);
    if (rc != MCS_OK) {
        mcs_stats_fini(&r->stats);
        return mcs_fail(err, rc, "rendering tile (%u, %u) %ux%u: %s", l->tile.x, l->tile.y,
                        l->tile.w, l->tile.h, mcs_strerror(rc));
    }
    *samples = cnt.samples;
    return MCS_OK;
}

/* The oldest QUEUED slot, or NULL (lock held). */
static struct worker_slot *oldest_queued(struct worker_state *w)
{
    struct worker_slot *best = NULL;
    for (int i = 0; i < WORKER_SLOTS; i++) {
        struct worker_slot *s = &w->slot[i];
        if (s->state == WORKER_SLOT_QUEUED && (!best || s->seq < best->seq))
            best = s;
    }
    return best;
}

/* Record the outcome of a render (lock held). */
static void finish_slot(struct worker_state *w, struct worker_slot *s, mcs_result rc,
                        uint64_t samples)
{
    if (rc != MCS_OK) {
        w->tiles_refused++;
        w->refused = true;
        worker_slot_clear(s);
    } else if (s->gen != w->gen) { /* the connection that leased it is gone */
        worker_slot_clear(s);
    } else {
        w->tiles_rendered++;
        w->samples += samples;
        s->state = WORKER_SLOT_DONE;
    }
}

void worker_render_main(struct worker_state *w)
{
    struct worker_cache cache;
    worker_cache_init(&cache, w->threads);
    pthread_mutex_lock(&w->lock);
    for (;;) {
        if (*w->stop) /* the lease being rendered was the last one */
            break;
        struct worker_slot *s = oldest_queued(w);
        if (!s) {
            if (w->io_done)
                break;
            pthread_cond_wait(&w->cond, &w->lock);
            continue;
        }
        s->state = WORKER_SLOT_RENDERING;
        pthread_mutex_unlock(&w->lock);

        const struct mcs_msg_work_lease *l = &s->lease.u.work_lease;
        char err[MCS_ERR_LEN] = "";
        uint64_t samples = 0;
        mcs_result rc = render_lease(&cache, w->threads, l, &s->result, &samples, err);
        if (rc != MCS_OK)
            mcs_log_error("job %" PRIu64 " lease %" PRIu64 " dropped: %s", l->job_id,
                          l->lease_id, err);
        else
            mcs_log_debug("job %" PRIu64 " lease %" PRIu64 ": tile (%u, %u) %ux%u, %" PRIu64
                          " samples", l->job_id, l->lease_id, l->tile.x, l->tile.y, l->tile.w,
                          l->tile.h, samples);

        pthread_mutex_lock(&w->lock);
        finish_slot(w, s, rc, samples);
        worker_wake(w);
    }
    pthread_mutex_unlock(&w->lock);
    worker_cache_fini(&cache);
}
