/*
 * conn: what each verified frame does, by connection state and role.
 *
 * A connection starts in CONN_HANDSHAKE and accepts only HELLO; then workers lease and
 * return tiles, clients submit and query jobs, and anyone may PING, ask HEALTH or STATUS, or
 * say BYE. A message of a known type in the wrong state or role gets ERROR
 * MCS_ERR_PROTO_STATE, an unknown type ERROR MCS_ERR_PROTO_TYPE, a payload that does not
 * decode its typed error; the connection stays usable because framing is intact.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "checkpoint.h"
#include "ingest.h"
#include "mcs_log.h"
#include "scheduler.h"
#include "server.h"
#include "status.h"

#define CONN_HEARTBEAT_DIVISOR 3 /* ask peers to PING three times per idle timeout */
#define CONN_NODE_NAME         "mcstatd"

static void send_simple(struct conn *c, uint32_t rid, struct mcs_msg *m)
{
    server_send(c, rid, 0, m);
}

static void on_hello(struct conn *c, uint32_t rid, const struct mcs_msg_hello *h)
{
    struct mcstatd *d = c->d;
    if (h->version_min > MCS_PROTO_VERSION || h->version_max < MCS_PROTO_VERSION) {
        d->count.bad_version++;
        server_send_error(c, rid, MCS_ERR_PROTO_VERSION, "this daemon speaks version %u only",
                          MCS_PROTO_VERSION);
        server_close_after_flush(c);
        return;
    }
    if (h->auth_method != MCS_AUTH_NONE) {
        server_send_error(c, rid, MCS_ERR_PROTO_AUTH, "authentication method %u unsupported",
                          h->auth_method);
        server_close_after_flush(c);
        return;
    }
    c->role = h->role;
    c->state = CONN_READY;
    struct mcs_msg m;
    memset(&m, 0, sizeof m);
    m.type = MCS_MSG_WELCOME;
    m.u.welcome.version = MCS_PROTO_VERSION;
    m.u.welcome.auth_method = MCS_AUTH_NONE;
    m.u.welcome.capabilities = h->capabilities & MCS_CAPS_KNOWN;
    if (c->local && !d->cfg.compress_local) /* tests/bench/RESULTS.md "Service": zstd costs the
                                              daemon more CPU than the loopback bytes it saves */
        m.u.welcome.capabilities &= ~(uint32_t)MCS_CAP_ZSTD;
    m.u.welcome.max_payload = (uint32_t)d->cfg.max_payload;
    m.u.welcome.idle_timeout_ms = (uint32_t)d->cfg.idle_timeout_ms;
    m.u.welcome.heartbeat_ms = (uint32_t)(d->cfg.idle_timeout_ms / CONN_HEARTBEAT_DIVISOR);
    m.u.welcome.session_id = c->id;
    snprintf(m.u.welcome.node, sizeof m.u.welcome.node, "%s", CONN_NODE_NAME);
    send_simple(c, rid, &m);
}

/* ---- jobs ------------------------------------------------------------------------------- */

static mcs_result spec_from_submit(const struct mcs_msg_job_submit *s, struct job_spec *spec,
                                   char err[MCS_ERR_LEN])
{
    memset(spec, 0, sizeof *spec);
    if (!mcs_variant_parse(s->variant, &spec->variant))
        return mcs_fail(err, MCS_ERR_INVALID_ARGUMENT, "unknown variant '%s'", s->variant);
    const size_t scene_len = strlen(s->scene_path), ref_len = strlen(s->reference_path);
    if (scene_len >= sizeof spec->scene || ref_len >= sizeof spec->reference)
        return mcs_fail(err, MCS_ERR_INVALID_ARGUMENT,
                        "%s path of %zu bytes: a job's paths are below %d bytes",
                        scene_len >= sizeof spec->scene ? "scene" : "reference",
                        scene_len >= sizeof spec->scene ? scene_len : ref_len, JOB_PATH_MAX);
    memcpy(spec->scene, s->scene_path, scene_len + 1);
    snprintf(spec->scene_hash, sizeof spec->scene_hash, "%s", s->scene_hash);
    memcpy(spec->reference, s->reference_path, ref_len + 1);
    spec->width = s->width;
    spec->height = s->height;
    spec->maxdepth = s->maxdepth;
    spec->film_scale = s->film_scale;
    spec->seed = s->seed;
    if (s->stop.kind == MCS_STOP_SPP)
        spec->stop_spp = s->stop.spp;
    else if (s->stop.kind == MCS_STOP_WALL)
        spec->stop_seconds = s->stop.value;
    else if (s->stop.kind == MCS_STOP_THRESHOLD)
        spec->stop_threshold = s->stop.value;
    for (uint32_t i = 0; i < s->noptions; i++) {
        const mcs_result rc = job_spec_option(spec, &s->options[i], err);
        if (rc != MCS_OK)
            return rc;
    }
    return MCS_OK;
}

static mcs_result make_job_dir(struct mcstatd *d, uint64_t id, char *dir, size_t size)
{
    char jobs[JOB_PATH_MAX];
    snprintf(jobs, sizeof jobs, "%s/jobs", d->cfg.state_dir);
    mkdir(d->cfg.state_dir, 0700);
    mkdir(jobs, 0700);
    int n = snprintf(dir, size, "%s/%llu", jobs, (unsigned long long)id);
    if (n < 0 || (size_t)n >= size)
        return MCS_ERR_TOO_BIG;
    return mkdir(dir, 0700) == 0 ? MCS_OK : MCS_ERR_IO;
}

static void on_submit(struct conn *c, uint32_t rid, const struct mcs_msg_job_submit *s)
{
    struct mcstatd *d = c->d;
    struct job_spec spec;
    char err[MCS_ERR_LEN] = "", dir[JOB_PATH_MAX];
    struct job *j = NULL;
    mcs_result rc = spec_from_submit(s, &spec, err);
    if (rc == MCS_OK)
        rc = job_spec_validate(&spec, (uint64_t)d->cfg.max_pixels, err);
    if (rc == MCS_OK && d->engine_state == ENGINE_FAILED)
        rc = mcs_fail(err, d->engine_rc, "the denoise engine is unavailable: %s",
                      d->engine_error);
    if (rc == MCS_OK && d->njobs >= (uint32_t)d->cfg.max_jobs)
        rc = mcs_fail(err, MCS_ERR_PROTO_BUSY, "at the limit of %lld jobs",
                      (long long)d->cfg.max_jobs);
    uint64_t id = d->next_job_id + 1;
    if (rc == MCS_OK && make_job_dir(d, id, dir, sizeof dir) != MCS_OK)
        rc = mcs_fail(err, MCS_ERR_IO, "cannot create the job directory under %s",
                      d->cfg.state_dir);
    if (rc == MCS_OK)
        rc = job_create(id, &spec, (uint32_t)d->cfg.tile_size, dir, &j, err);
    if (rc == MCS_OK) {
        double now = mcstatd_now_ms(d);
        j->resumed_at_ms = now;
        job_open_iteration(j, now);
        const struct checkpoint_next next = {j->iteration, j->budget, NULL, false, JOB_RUNNING};
        rc = checkpoint_write(j, &next, (uint32_t)d->cfg.checkpoint_keep, err);
    }
    if (rc != MCS_OK) {
        job_destroy(&j);
        server_send_error(c, rid, rc, "job refused: %s", err[0] ? err : mcs_strerror(rc));
        return;
    }
    d->next_job_id = id;
    struct job **tail = &d->jobs;
    while (*tail)
        tail = &(*tail)->next;
    *tail = j;
    d->njobs++;
    d->count.jobs_submitted++;
    mcs_log_info("job %llu: %s %ux%u, variant %s", (unsigned long long)id, spec.scene,
                 spec.width, spec.height, mcs_variant_name(spec.variant));
    struct mcs_msg m;
    memset(&m, 0, sizeof m);
    m.type = MCS_MSG_JOB_ACCEPTED;
    m.u.job_ref.job_id = id;
    send_simple(c, rid, &m);
}

static void on_job_status(struct conn *c, uint32_t rid, uint64_t id, bool cancel)
{
    struct job *j = mcstatd_find_job(c->d, id);
    if (!j) {
        server_send_error(c, rid, MCS_ERR_NOT_FOUND, "no job %llu", (unsigned long long)id);
        return;
    }
    if (cancel && (j->state == JOB_RUNNING)) {
        j->state = JOB_CANCELLED;
        job_release_end_buffers(j);
    }
    struct mcs_msg m;
    memset(&m, 0, sizeof m);
    m.type = MCS_MSG_JOB_INFO;
    status_job_info(c->d, j, &m.u.job_info);
    send_simple(c, rid, &m);
}

static void on_job_list(struct conn *c, uint32_t rid, uint32_t max)
{
    struct mcstatd *d = c->d;
    uint32_t cap = max && max < MCS_PROTO_MAX_JOBS_LIST ? max : MCS_PROTO_MAX_JOBS_LIST;
    uint32_t n = d->njobs < cap ? d->njobs : cap;
    struct mcs_msg m;
    memset(&m, 0, sizeof m);
    m.type = MCS_MSG_JOB_LIST_REPLY;
    m.u.job_list_reply.jobs = calloc(n ? n : 1, sizeof *m.u.job_list_reply.jobs);
    if (!m.u.job_list_reply.jobs) {
        server_send_error(c, rid, MCS_ERR_OUT_OF_MEMORY, "out of memory");
        return;
    }
    uint32_t i = 0;
    for (struct job *j = d->jobs; j && i < n; j = j->next)
        status_job_info(d, j, &m.u.job_list_reply.jobs[i++]);
    m.u.job_list_reply.njobs = i;
    send_simple(c, rid, &m);
    free(m.u.job_list_reply.jobs);
}

/* ---- work ------------------------------------------------------------------------------- */

static mcs_result send_lease(struct conn *c, uint32_t rid, const struct lease *l)
{
    const struct job *j = l->job;
    const struct tile *tl = &j->tiles[l->tile];
    size_t n = (size_t)tl->w * tl->h;
    struct mcs_msg m;
    memset(&m, 0, sizeof m);
    m.type = MCS_MSG_WORK_LEASE;
    struct mcs_msg_work_lease *wl = &m.u.work_lease;
    wl->first = malloc(n * sizeof *wl->first);
    wl->count = malloc(n * sizeof *wl->count);
    if (!wl->first || !wl->count) {
        free(wl->first);
        free(wl->count);
        return MCS_ERR_OUT_OF_MEMORY;
    }
    for (uint32_t y = 0; y < tl->h; y++)
        for (uint32_t x = 0; x < tl->w; x++) {
            size_t p = (size_t)(tl->y0 + y) * j->spec.width + tl->x0 + x;
            uint64_t first = j->acc.count[p];
            wl->first[(size_t)y * tl->w + x] = first > UINT32_MAX ? UINT32_MAX : (uint32_t)first;
            wl->count[(size_t)y * tl->w + x] = j->budget[p];
        }
    wl->job_id = j->id;
    wl->lease_id = l->id;
    snprintf(wl->scene_path, sizeof wl->scene_path, "%s", j->spec.scene);
    snprintf(wl->scene_hash, sizeof wl->scene_hash, "%s", j->spec.scene_hash);
    wl->width = j->spec.width;
    wl->height = j->spec.height;
    wl->seed = j->spec.seed;
    wl->maxdepth = j->spec.maxdepth;
    wl->film_scale = j->spec.film_scale;
    wl->layout = j->layout;
    wl->iteration = l->iteration;
    wl->tile = (struct mcs_msg_rect){tl->x0, tl->y0, tl->w, tl->h};
    wl->deadline_ms = (uint32_t)c->d->cfg.lease_timeout_ms;
    mcs_result rc = server_send(c, rid, 0, &m);
    free(wl->first);
    free(wl->count);
    return rc;
}

static void on_work_request(struct conn *c, uint32_t rid, uint32_t want)
{
    struct mcstatd *d = c->d;
    double now = mcstatd_now_ms(d);
    uint32_t granted = 0;
    for (; granted < want && !c->closed; granted++) {
        struct lease *l = sched_grant(d, c, now);
        if (!l)
            break;
        if (send_lease(c, rid, l) != MCS_OK) {
            if (!c->closed)
                sched_release(d, l);
            return;
        }
    }
    if (granted == 0 && !c->closed) {
        struct mcs_msg m;
        memset(&m, 0, sizeof m);
        m.type = MCS_MSG_WORK_NONE;
        m.u.work_none.retry_after_ms = (uint32_t)d->cfg.retry_after_ms;
        send_simple(c, rid, &m);
    }
}

static void on_renew(struct conn *c, uint32_t rid, const struct mcs_msg_lease_renew *r)
{
    struct lease *l = sched_find(c->d, r->lease_id);
    if (!l || l->conn != c || l->job->id != r->job_id) {
        c->d->count.stale_leases++;
        server_send_error(c, rid, MCS_ERR_PROTO_STATE, "lease %llu is not live",
                          (unsigned long long)r->lease_id);
        return;
    }
    sched_renew(c->d, l, mcstatd_now_ms(c->d));
    struct mcs_msg m;
    memset(&m, 0, sizeof m);
    m.type = MCS_MSG_LEASE_RENEWED;
    m.u.lease_renewed.job_id = r->job_id;
    m.u.lease_renewed.lease_id = r->lease_id;
    m.u.lease_renewed.deadline_ms = (uint32_t)c->d->cfg.lease_timeout_ms;
    send_simple(c, rid, &m);
}

/* A worker hands back a lease it has not started: the tile is pending again now. Anything but
 * the sender's own live lease of that job is refused and changes nothing. */
static void on_release(struct conn *c, uint32_t rid, const struct mcs_msg_lease_release *r)
{
    struct mcstatd *d = c->d;
    struct lease *l = sched_find(d, r->lease_id);
    if (!l) {
        server_send_error(c, rid, MCS_ERR_NOT_FOUND, "lease %llu is not live",
                          (unsigned long long)r->lease_id);
        return;
    }
    if (l->conn != c || l->job->id != r->job_id) {
        server_send_error(c, rid, MCS_ERR_PROTO_STATE, "lease %llu is not this worker's (job %llu)",
                          (unsigned long long)r->lease_id, (unsigned long long)r->job_id);
        return;
    }
    sched_release(d, l);
    d->count.leases_released++;
    struct mcs_msg m;
    memset(&m, 0, sizeof m);
    m.type = MCS_MSG_LEASE_RELEASED;
    m.u.lease_release = *r;
    send_simple(c, rid, &m);
}

/* ---- dispatch --------------------------------------------------------------------------- */

static bool role_allows(const struct conn *c, uint16_t type)
{
    switch (type) {
    case MCS_MSG_WORK_REQUEST:
    case MCS_MSG_LEASE_RENEW:
    case MCS_MSG_LEASE_RELEASE:
    case MCS_MSG_TILE_RESULT:
        return c->role == MCS_ROLE_WORKER;
    case MCS_MSG_JOB_SUBMIT:
    case MCS_MSG_JOB_STATUS:
    case MCS_MSG_JOB_CANCEL:
    case MCS_MSG_JOB_LIST:
    case MCS_MSG_RESULT_FETCH:
        return c->role == MCS_ROLE_CLIENT;
    case MCS_MSG_PING:
    case MCS_MSG_BYE:
    case MCS_MSG_HEALTH:
    case MCS_MSG_STATUS:
    case MCS_MSG_PONG:
        return true;
    default:
        return false; /* replies and HELLO are never requests to a ready daemon */
    }
}

static void handle(struct conn *c, uint32_t rid, struct mcs_msg *m, double decode_ms,
                   uint32_t payload_len)
{
    struct mcs_msg reply;
    switch (m->type) {
    case MCS_MSG_PING:
        memset(&reply, 0, sizeof reply);
        reply.type = MCS_MSG_PONG;
        reply.u.ping.nonce = m->u.ping.nonce;
        send_simple(c, rid, &reply);
        break;
    case MCS_MSG_PONG: break;
    case MCS_MSG_BYE: server_close_after_flush(c); break;
    case MCS_MSG_HEALTH: status_send(c, rid, false, 0); break;
    case MCS_MSG_STATUS: status_send(c, rid, true, m->u.status.job_id); break;
    case MCS_MSG_JOB_SUBMIT: on_submit(c, rid, &m->u.job_submit); break;
    case MCS_MSG_JOB_STATUS: on_job_status(c, rid, m->u.job_ref.job_id, false); break;
    case MCS_MSG_JOB_CANCEL: on_job_status(c, rid, m->u.job_ref.job_id, true); break;
    case MCS_MSG_JOB_LIST: on_job_list(c, rid, m->u.job_list.max_jobs); break;
    case MCS_MSG_RESULT_FETCH: status_send_file(c, rid, &m->u.result_fetch); break;
    case MCS_MSG_WORK_REQUEST: on_work_request(c, rid, m->u.work_request.want); break;
    case MCS_MSG_LEASE_RENEW: on_renew(c, rid, &m->u.lease_renew); break;
    case MCS_MSG_LEASE_RELEASE: on_release(c, rid, &m->u.lease_release); break;
    case MCS_MSG_TILE_RESULT:
        ingest_tile_result(c, rid, &m->u.tile_result, decode_ms, payload_len);
        break;
    default: break;
    }
}

void conn_dispatch(struct conn *c, const struct mcs_proto_header *h, const uint8_t *payload)
{
    struct mcstatd *d = c->d;
    if (!mcs_wire_type_known(h->type)) {
        d->count.unknown_type++;
        server_send_error(c, h->request_id, MCS_ERR_PROTO_TYPE, "unknown message type %u",
                          h->type);
        return;
    }
    bool hello = h->type == MCS_MSG_HELLO;
    if ((c->state == CONN_HANDSHAKE) != hello || (!hello && !role_allows(c, h->type))) {
        d->count.wrong_state++;
        server_send_error(c, h->request_id, MCS_ERR_PROTO_STATE, "%s not allowed %s",
                          mcs_wire_type_name(h->type),
                          c->state == CONN_HANDSHAKE ? "before HELLO" : "in this state or role");
        if (c->state == CONN_HANDSHAKE)
            server_close_after_flush(c);
        return;
    }
    if (h->type == MCS_MSG_TILE_RESULT && d->cfg.decode_on_pool) {
        ingest_frame(c, h, payload);
        return;
    }
    double t0 = mcstatd_now_ms(d);
    char err[MCS_ERR_LEN] = "";
    struct mcs_msg *m = &d->scratch;
    mcs_result rc = mcs_wire_decode_pooled(h->type, payload, h->payload_len, m, &d->tile_pool, err);
    if (rc != MCS_OK) {
        d->count.bad_payload++;
        server_send_error(c, h->request_id, rc, "%s: %s", mcs_wire_type_name(h->type), err);
        if (hello)
            server_close_after_flush(c);
        return;
    }
    if (hello)
        on_hello(c, h->request_id, &m->u.hello);
    else
        handle(c, h->request_id, m, mcstatd_now_ms(d) - t0, h->payload_len);
    mcs_msg_recycle(m, &d->tile_pool);
}
