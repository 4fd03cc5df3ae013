/*
 * worker_loop: the I/O thread of mcstat-worker and worker_run (worker_loop.h).
 *
 * One session is one connection: each turn sends what is due (finished tiles, renewals, the
 * next WORK_REQUEST, a heartbeat PING), then waits on the socket and the wake-up pipe until
 * the next deadline, then handles every whole frame received.
 */
#include "worker_loop.h"

#include <inttypes.h>
#include <pthread.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <poll.h>

#include "mcs_clock.h"
#include "mcs_log.h"
#include "worker_state.h"

#define WORKER_POLL_MAX_MS   1000 /* longest single wait (stop is also signalled by the pipe) */
#define WORKER_JITTER_MIN    0.5  /* a backoff delay is drawn from [0.5, 1] × its value */
#define WORKER_RENEW_DIVISOR 2    /* renew a lease at half its deadline */

enum session_end { SESSION_LOST, SESSION_FINISHED };

struct session {
    struct worker_state *w;
    struct worker_conn *c;
    int wake_rd;
    bool request_pending;   /* a WORK_REQUEST awaits its WORK_LEASE or WORK_NONE */
    uint32_t request_rid;
    double retry_at_ms;     /* no WORK_REQUEST before this */
    double last_send_ms;
    double drain_until_ms;  /* on stop: give up on the last ACK after this; 0 = not draining */
};

/* ---- sending ------------------------------------------------------------------------------ */

static bool send_msg(struct session *s, const struct mcs_msg *m, uint32_t *rid)
{
    char err[MCS_ERR_LEN] = "";
    mcs_result rc = worker_conn_send(s->c, m, rid, err);
    if (rc != MCS_OK) {
        mcs_log_warn("sending %s: %s", mcs_wire_type_name(m->type), *err ? err : mcs_strerror(rc));
        return false;
    }
    s->last_send_ms = mcs_clock_now_ms();
    return true;
}

static bool send_simple(struct session *s, uint16_t type, uint32_t *rid)
{
    struct mcs_msg m;
    memset(&m, 0, sizeof m);
    m.type = type;
    if (type == MCS_MSG_WORK_REQUEST)
        m.u.work_request.want = 1;
    else if (type == MCS_MSG_BYE)
        snprintf(m.u.error.text, sizeof m.u.error.text, "worker stopping");
    return send_msg(s, &m, rid);
}

/* Send every DONE result (the I/O thread alone touches DONE and SENT slots). */
static bool send_results(struct session *s)
{
    struct worker_state *w = s->w;
    for (int i = 0; i < WORKER_SLOTS; i++) {
        struct worker_slot *sl = &w->slot[i];
        pthread_mutex_lock(&w->lock);
        bool due = sl->state == WORKER_SLOT_DONE;
        pthread_mutex_unlock(&w->lock);
        if (!due)
            continue;
        uint32_t rid = 0;
        /* A daemon that leaves zstd out (a local link, where it costs more than it saves)
         * gets raw blocks. */
        sl->result.u.tile_result.raw_blocks = !(s->c->capabilities & MCS_CAP_ZSTD);
        if (!send_msg(s, &sl->result, &rid))
            return false;
        pthread_mutex_lock(&w->lock);
        sl->state = WORKER_SLOT_SENT;
        sl->result_rid = rid;
        pthread_mutex_unlock(&w->lock);
    }
    return true;
}

/* LEASE_RENEW for every lease in hand whose renewal time has come. */
static bool send_renewals(struct session *s, double now)
{
    struct worker_state *w = s->w;
    for (int i = 0; i < WORKER_SLOTS; i++) {
        struct worker_slot *sl = &w->slot[i];
        pthread_mutex_lock(&w->lock);
        bool due = sl->state != WORKER_SLOT_FREE && sl->state != WORKER_SLOT_SENT &&
                   now >= sl->renew_at_ms;
        struct mcs_msg m;
        memset(&m, 0, sizeof m);
        m.type = MCS_MSG_LEASE_RENEW;
        m.u.lease_renew.job_id = sl->lease.u.work_lease.job_id;
        m.u.lease_renew.lease_id = sl->lease.u.work_lease.lease_id;
        if (due) /* not again before LEASE_RENEWED or another half deadline */
            sl->renew_at_ms = now + sl->deadline_ms / WORKER_RENEW_DIVISOR;
        pthread_mutex_unlock(&w->lock);
        if (due && !send_msg(s, &m, NULL))
            return false;
    }
    return true;
}

/* Counts of slots by what they mean to the loop (lock held). */
static void count_slots(struct worker_state *w, uint32_t *in_hand, uint32_t *busy)
{
    *in_hand = *busy = 0;
    for (int i = 0; i < WORKER_SLOTS; i++) {
        enum worker_slot_state st = w->slot[i].state;
        *in_hand += st == WORKER_SLOT_QUEUED || st == WORKER_SLOT_RENDERING;
        *busy += st == WORKER_SLOT_RENDERING || st == WORKER_SLOT_DONE || st == WORKER_SLOT_SENT;
    }
}

/* Drop the leases waiting to render (on stop) and note them in rel[] (at most WORKER_SLOTS) so
 * that they can be handed back with LEASE_RELEASE: the daemon leases them to another worker at
 * once instead of after our BYE, which waits for the tile in hand. Lock held; returns how many. */
static uint32_t drop_queued(struct worker_state *w, struct mcs_msg_lease_release *rel)
{
    uint32_t n = 0;
    for (int i = 0; i < WORKER_SLOTS; i++) {
        struct worker_slot *sl = &w->slot[i];
        if (sl->state != WORKER_SLOT_QUEUED)
            continue;
        if (sl->gen == w->gen)
            rel[n++] = (struct mcs_msg_lease_release){sl->lease.u.work_lease.job_id,
                                                      sl->lease.u.work_lease.lease_id};
        worker_slot_clear(sl);
    }
    return n;
}

/* LEASE_RELEASE for each of the n leases dropped; the replies need no handling. */
static bool send_releases(struct session *s, const struct mcs_msg_lease_release *rel, uint32_t n)
{
    for (uint32_t i = 0; i < n; i++) {
        struct mcs_msg m;
        memset(&m, 0, sizeof m);
        m.type = MCS_MSG_LEASE_RELEASE;
        m.u.lease_release = rel[i];
        if (!send_msg(s, &m, NULL))
            return false;
        mcs_log_info("stopping: lease %" PRIu64 " of job %" PRIu64 " handed back unstarted",
                     rel[i].lease_id, rel[i].job_id);
    }
    return true;
}

/* ---- receiving ---------------------------------------------------------------------------- */

static struct worker_slot *slot_of_lease(struct worker_state *w, uint64_t lease_id)
{
    for (int i = 0; i < WORKER_SLOTS; i++)
        if (w->slot[i].state != WORKER_SLOT_FREE && w->slot[i].gen == w->gen &&
            w->slot[i].lease.u.work_lease.lease_id == lease_id)
            return &w->slot[i];
    return NULL;
}

/* A lease not taken (stopping, or no free slot) goes back at once; false: the send failed. */
static bool on_lease(struct session *s, struct mcs_msg *m)
{
    struct worker_state *w = s->w;
    s->request_pending = false;
    const struct mcs_msg_work_lease *l = &m->u.work_lease;
    pthread_mutex_lock(&w->lock);
    struct worker_slot *free_slot = NULL;
    for (int i = 0; i < WORKER_SLOTS && !free_slot; i++)
        if (w->slot[i].state == WORKER_SLOT_FREE)
            free_slot = &w->slot[i];
    if (*w->stop || !free_slot) {
        pthread_mutex_unlock(&w->lock);
        mcs_log_debug("lease %" PRIu64 " not taken (%s)", l->lease_id,
                      *w->stop ? "stopping" : "no free slot");
        struct mcs_msg_lease_release rel = {l->job_id, l->lease_id};
        mcs_msg_free(m);
        return send_releases(s, &rel, 1);
    }
    double now = mcs_clock_now_ms();
    free_slot->lease = *m; /* the slot takes the lease's arrays */
    memset(m, 0, sizeof *m);
    free_slot->seq = ++w->seq;
    free_slot->gen = w->gen;
    free_slot->deadline_ms = l->deadline_ms;
    free_slot->renew_at_ms = now + free_slot->lease.u.work_lease.deadline_ms / WORKER_RENEW_DIVISOR;
    free_slot->state = WORKER_SLOT_QUEUED;
    pthread_cond_broadcast(&w->cond);
    pthread_mutex_unlock(&w->lock);
    return true;
}

static void on_ack(struct session *s, const struct mcs_msg_tile_ack *a)
{
    static const char *const outcome[] = {"merged", "duplicate", "stale"};
    struct worker_state *w = s->w;
    pthread_mutex_lock(&w->lock);
    struct worker_slot *sl = slot_of_lease(w, a->lease_id);
    if (sl && sl->state == WORKER_SLOT_SENT)
        worker_slot_clear(sl);
    pthread_mutex_unlock(&w->lock);
    mcs_log_debug("job %" PRIu64 " lease %" PRIu64 ": %s", a->job_id, a->lease_id,
                  a->outcome <= MCS_ACK_STALE ? outcome[a->outcome] : "?");
}

static void on_renewed(struct session *s, const struct mcs_msg_lease_renewed *r)
{
    struct worker_state *w = s->w;
    pthread_mutex_lock(&w->lock);
    struct worker_slot *sl = slot_of_lease(w, r->lease_id);
    if (sl) {
        sl->deadline_ms = r->deadline_ms;
        sl->renew_at_ms = mcs_clock_now_ms() + r->deadline_ms / WORKER_RENEW_DIVISOR;
    }
    pthread_mutex_unlock(&w->lock);
}

/* An ERROR answers one of our requests: a refused result or renewal, or a failed request. */
static void on_error(struct session *s, uint32_t rid, const struct mcs_msg_error *e)
{
    struct worker_state *w = s->w;
    mcs_log_warn("daemon: %s (%s)", e->text, mcs_errname((mcs_result)e->code));
    if (s->request_pending && rid == s->request_rid) {
        s->request_pending = false;
        s->retry_at_ms = mcs_clock_now_ms() + WORKER_REFUSED_PAUSE_MS;
    }
    pthread_mutex_lock(&w->lock);
    for (int i = 0; i < WORKER_SLOTS; i++)
        if (w->slot[i].state == WORKER_SLOT_SENT && w->slot[i].result_rid == rid)
            worker_slot_clear(&w->slot[i]);
    pthread_mutex_unlock(&w->lock);
}

/* Handle one frame; false when the session ends (BYE, or a reply could not be sent). */
static bool on_frame(struct session *s, const struct mcs_proto_header *h, struct mcs_msg *m)
{
    switch (m->type) {
    case MCS_MSG_WORK_LEASE: return on_lease(s, m);
    case MCS_MSG_WORK_NONE: {
        uint32_t ms = m->u.work_none.retry_after_ms;
        ms = ms < WORKER_RETRY_MIN_MS ? WORKER_RETRY_MIN_MS : ms;
        ms = ms > WORKER_RETRY_MAX_MS ? WORKER_RETRY_MAX_MS : ms;
        s->request_pending = false;
        s->retry_at_ms = mcs_clock_now_ms() + ms;
        break;
    }
    case MCS_MSG_TILE_ACK: on_ack(s, &m->u.tile_ack); break;
    case MCS_MSG_LEASE_RENEWED: on_renewed(s, &m->u.lease_renewed); break;
    case MCS_MSG_LEASE_RELEASED: break; /* the slot was freed when the release was sent */
    case MCS_MSG_ERROR: on_error(s, h->request_id, &m->u.error); break;
    case MCS_MSG_BYE:
        mcs_log_info("the daemon said BYE (%s); reconnecting", m->u.error.text);
        return false;
    case MCS_MSG_PING: {
        struct mcs_msg pong;
        memset(&pong, 0, sizeof pong);
        pong.type = MCS_MSG_PONG;
        pong.u.ping.nonce = m->u.ping.nonce;
        return send_msg(s, &pong, NULL);
    }
    case MCS_MSG_PONG: break;
    default: mcs_log_warn("unexpected %s from the daemon", mcs_wire_type_name(m->type)); break;
    }
    return true;
}

/* ---- one session -------------------------------------------------------------------------- */

/* What to send this turn; false when the session ends. *finished after BYE on stop. */
static bool session_send(struct session *s, double now, bool *finished)
{
    struct worker_state *w = s->w;
    uint32_t in_hand, busy, nrel = 0;
    struct mcs_msg_lease_release rel[WORKER_SLOTS];
    pthread_mutex_lock(&w->lock);
    bool stop = *w->stop;
    if (stop) {
        nrel = drop_queued(w, rel);
        pthread_cond_broadcast(&w->cond); /* the render thread may be waiting for a lease */
    }
    if (w->refused) {
        w->refused = false;
        s->retry_at_ms = now + WORKER_REFUSED_PAUSE_MS;
    }
    count_slots(w, &in_hand, &busy);
    pthread_mutex_unlock(&w->lock);
    if (!send_releases(s, rel, nrel) || !send_results(s) || !send_renewals(s, now))
        return false;
    if (stop) {
        if (s->drain_until_ms == 0)
            s->drain_until_ms = now + WORKER_DRAIN_MS;
        if (busy == 0 || now >= s->drain_until_ms) {
            if (busy > 0)
                mcs_log_warn("stopping without the last TILE_ACK");
            send_simple(s, MCS_MSG_BYE, NULL);
            *finished = true;
            return false;
        }
    } else if (!s->request_pending && in_hand < WORKER_PREFETCH && now >= s->retry_at_ms) {
        if (!send_simple(s, MCS_MSG_WORK_REQUEST, &s->request_rid))
            return false;
        s->request_pending = true;
    }
    if (s->c->heartbeat_ms > 0 && now - s->last_send_ms >= s->c->heartbeat_ms)
        return send_simple(s, MCS_MSG_PING, NULL);
    return true;
}

/* Milliseconds to wait: until the retry time, the heartbeat, or WORKER_POLL_MAX_MS. */
static int session_timeout(const struct session *s, double now)
{
    double t = WORKER_POLL_MAX_MS;
    if (!s->request_pending && s->retry_at_ms > now && s->retry_at_ms - now < t)
        t = s->retry_at_ms - now;
    if (s->c->heartbeat_ms > 0) {
        double hb = s->last_send_ms + s->c->heartbeat_ms - now;
        t = hb < t ? hb : t;
    }
    return t < 1 ? 1 : (int)t + 1;
}

static enum session_end session_run(struct session *s)
{
    char err[MCS_ERR_LEN] = "";
    s->last_send_ms = mcs_clock_now_ms();
    for (;;) {
        bool finished = false, woken = false, got = false;
        double now = mcs_clock_now_ms();
        if (!session_send(s, now, &finished))
            return finished ? SESSION_FINISHED : SESSION_LOST;
        mcs_result rc = worker_conn_wait(s->c, s->wake_rd, session_timeout(s, now), &woken, err);
        for (;;) {
            struct mcs_proto_header h;
            struct mcs_msg m;
            if (rc == MCS_OK)
                rc = worker_conn_next(s->c, &h, &m, &got, err);
            if (rc != MCS_OK || !got)
                break;
            bool go_on = on_frame(s, &h, &m);
            mcs_msg_free(&m);
            if (!go_on)
                return SESSION_LOST;
        }
        if (rc != MCS_OK) {
            mcs_log_warn("connection lost: %s", *err ? err : mcs_strerror(rc));
            return SESSION_LOST;
        }
    }
}

/* ---- the I/O thread ----------------------------------------------------------------------- */

struct io_args {
    struct worker_state *w;
    const struct worker_options *o;
    int wake_rd;
};

/* Forget every lease of the lost connection; the one rendering is dropped when it ends. */
static void connection_lost(struct worker_state *w)
{
    pthread_mutex_lock(&w->lock);
    w->gen++;
    for (int i = 0; i < WORKER_SLOTS; i++)
        if (w->slot[i].state != WORKER_SLOT_FREE && w->slot[i].state != WORKER_SLOT_RENDERING)
            worker_slot_clear(&w->slot[i]);
    pthread_mutex_unlock(&w->lock);
}

/* Sleep a jittered backoff delay, woken early by the pipe (a stop). */
static void backoff_sleep(int wake_rd, uint32_t delay_ms, unsigned *seed)
{
    double f = WORKER_JITTER_MIN + (1.0 - WORKER_JITTER_MIN) * rand_r(seed) / (double)RAND_MAX;
    struct pollfd p = {.fd = wake_rd, .events = POLLIN};
    poll(&p, 1, (int)(delay_ms * f));
}

static void *io_main(void *arg)
{
    struct io_args *a = arg;
    struct worker_state *w = a->w;
    uint32_t backoff = WORKER_BACKOFF_MIN_MS;
    unsigned seed = (unsigned)time(NULL) ^ (unsigned)(uintptr_t)&seed;
    bool warned = false;
    while (!*w->stop) {
        struct worker_conn c = WORKER_CONN_CLOSED;
        char err[MCS_ERR_LEN] = "";
        mcs_result rc = worker_conn_open(&c, &a->o->addr, a->o->threads, a->o->node,
                                         WORKER_HANDSHAKE_MS, err);
        if (rc != MCS_OK) {
            if (!warned)
                mcs_log_warn("%s; retrying with backoff", err);
            warned = true;
            backoff_sleep(a->wake_rd, backoff, &seed);
            backoff = backoff * 2 > WORKER_BACKOFF_MAX_MS ? WORKER_BACKOFF_MAX_MS : backoff * 2;
            continue;
        }
        mcs_log_info("connected (session %" PRIu64 ", %u render threads)", c.session_id,
                     a->o->threads);
        backoff = WORKER_BACKOFF_MIN_MS;
        warned = false;
        struct session s = {.w = w, .c = &c, .wake_rd = a->wake_rd};
        enum session_end end = session_run(&s);
        connection_lost(w);
        worker_conn_close(&c);
        if (end == SESSION_FINISHED)
            break;
    }
    pthread_mutex_lock(&w->lock);
    w->io_done = true;
    pthread_cond_broadcast(&w->cond);
    pthread_mutex_unlock(&w->lock);
    return NULL;
}

int worker_run(const struct worker_options *o, volatile sig_atomic_t *stop, int wake_rd,
               int wake_wr)
{
    struct worker_state *w = calloc(1, sizeof *w); /* large: two messages in every slot */
    if (!w) {
        mcs_log_error("out of memory");
        return 1;
    }
    pthread_mutex_init(&w->lock, NULL);
    pthread_cond_init(&w->cond, NULL);
    w->stop = stop;
    w->wake_wr = wake_wr;
    w->threads = o->threads;
    struct io_args a = {.w = w, .o = o, .wake_rd = wake_rd};
    pthread_t io;
    int status = 0;
    if (pthread_create(&io, NULL, io_main, &a) != 0) {
        mcs_log_error("cannot start the I/O thread");
        status = 1;
    } else {
        worker_render_main(w);
        pthread_join(io, NULL);
        mcs_log_info("stopped: %" PRIu64 " tiles rendered (%" PRIu64 " samples), %" PRIu64
                     " refused", w->tiles_rendered, w->samples, w->tiles_refused);
    }
    for (int i = 0; i < WORKER_SLOTS; i++)
        worker_slot_clear(&w->slot[i]);
    pthread_cond_destroy(&w->cond);
    pthread_mutex_destroy(&w->lock);
    free(w);
    return status;
}
