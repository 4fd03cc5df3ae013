/*
 * mcs_wire_msg: codecs of the small MCSP messages (handshake, errors, jobs, fetches, JSON).
 * Field order and sizes are PROTOCOL.md §4; each decoder checks what its section says a
 * receiver must reject. Encoders check the same rules, so nothing is sent that a peer rejects.
 */
#include <math.h>
#include <string.h>
#include <stdlib.h>

#include "mcs_wire_io.h"

#define JOB_INFO_MIN_BYTES 50 /* a JOB_INFO record with an empty variant name */
#define BOOL_TRUE 1

static bool bad_positive(double v)
{
    return !isfinite(v) || v <= 0.0;
}

/* Handshake ------------------------------------------------------------------------------- */

static void wr_auth(struct mcs_wr *w, uint16_t len, const uint8_t *auth)
{
    if (len > MCS_PROTO_AUTH_MAX) {
        mcs_wr_fail(w, MCS_ERR_PROTO_OVERSIZE, "auth bytes");
        return;
    }
    mcs_wr_u16(w, len);
    mcs_wr_bytes(w, auth, len);
}

static void rd_auth(struct mcs_rd *r, uint16_t *len, uint8_t *auth)
{
    *len = mcs_rd_u16(r, "auth length");
    if (*len > MCS_PROTO_AUTH_MAX) {
        mcs_rd_fail(r, MCS_ERR_PROTO_OVERSIZE, "auth length");
        return;
    }
    const uint8_t *p = mcs_rd_bytes(r, *len, "auth bytes");
    if (p)
        memcpy(auth, p, *len);
}

void mcs_enc_hello(struct mcs_wr *w, const struct mcs_msg *m)
{
    const struct mcs_msg_hello *h = &m->u.hello;
    if (h->version_min > h->version_max || (h->role != MCS_ROLE_WORKER && h->role != MCS_ROLE_CLIENT)
        || h->max_payload < MCS_PROTO_MIN_PAYLOAD_LIMIT)
        mcs_wr_fail(w, MCS_ERR_INVALID_ARGUMENT, "HELLO versions, role or max_payload");
    mcs_wr_u16(w, h->version_min);
    mcs_wr_u16(w, h->version_max);
    mcs_wr_u8(w, h->role);
    mcs_wr_u8(w, h->auth_method);
    mcs_wr_u16(w, 0);
    mcs_wr_u32(w, h->capabilities);
    mcs_wr_u32(w, h->max_payload);
    mcs_wr_u32(w, h->threads);
    mcs_wr_str(w, h->node, sizeof(h->node), "HELLO node");
    wr_auth(w, h->auth_len, h->auth);
}

void mcs_dec_hello(struct mcs_rd *r, struct mcs_msg *m)
{
    struct mcs_msg_hello *h = &m->u.hello;
    h->version_min = mcs_rd_u16(r, "HELLO version_min");
    h->version_max = mcs_rd_u16(r, "HELLO version_max");
    h->role = mcs_rd_u8(r, "HELLO role");
    h->auth_method = mcs_rd_u8(r, "HELLO auth_method");
    mcs_rd_zero16(r, "HELLO reserved");
    h->capabilities = mcs_rd_u32(r, "HELLO capabilities");
    h->max_payload = mcs_rd_u32(r, "HELLO max_payload");
    h->threads = mcs_rd_u32(r, "HELLO threads");
    mcs_rd_str(r, h->node, sizeof(h->node), "HELLO node");
    rd_auth(r, &h->auth_len, h->auth);
    if (h->version_min > h->version_max)
        mcs_rd_fail(r, MCS_ERR_PROTO_MALFORMED, "HELLO version_min > version_max");
    if (h->role != MCS_ROLE_WORKER && h->role != MCS_ROLE_CLIENT)
        mcs_rd_fail(r, MCS_ERR_PROTO_MALFORMED, "HELLO role");
    if (h->max_payload < MCS_PROTO_MIN_PAYLOAD_LIMIT)
        mcs_rd_fail(r, MCS_ERR_PROTO_MALFORMED, "HELLO max_payload below the minimum");
}

void mcs_enc_welcome(struct mcs_wr *w, const struct mcs_msg *m)
{
    const struct mcs_msg_welcome *h = &m->u.welcome;
    if (h->max_payload < MCS_PROTO_MIN_PAYLOAD_LIMIT)
        mcs_wr_fail(w, MCS_ERR_INVALID_ARGUMENT, "WELCOME max_payload");
    mcs_wr_u16(w, h->version);
    mcs_wr_u8(w, h->auth_method);
    mcs_wr_u8(w, 0);
    mcs_wr_u32(w, h->capabilities);
    mcs_wr_u32(w, h->max_payload);
    mcs_wr_u32(w, h->heartbeat_ms);
    mcs_wr_u32(w, h->idle_timeout_ms);
    mcs_wr_u64(w, h->session_id);
    mcs_wr_str(w, h->node, sizeof(h->node), "WELCOME node");
    wr_auth(w, h->auth_len, h->auth);
}

void mcs_dec_welcome(struct mcs_rd *r, struct mcs_msg *m)
{
    struct mcs_msg_welcome *h = &m->u.welcome;
    h->version = mcs_rd_u16(r, "WELCOME version");
    h->auth_method = mcs_rd_u8(r, "WELCOME auth_method");
    mcs_rd_zero8(r, "WELCOME reserved");
    h->capabilities = mcs_rd_u32(r, "WELCOME capabilities");
    h->max_payload = mcs_rd_u32(r, "WELCOME max_payload");
    h->heartbeat_ms = mcs_rd_u32(r, "WELCOME heartbeat_ms");
    h->idle_timeout_ms = mcs_rd_u32(r, "WELCOME idle_timeout_ms");
    h->session_id = mcs_rd_u64(r, "WELCOME session_id");
    mcs_rd_str(r, h->node, sizeof(h->node), "WELCOME node");
    rd_auth(r, &h->auth_len, h->auth);
    if (h->max_payload < MCS_PROTO_MIN_PAYLOAD_LIMIT)
        mcs_rd_fail(r, MCS_ERR_PROTO_MALFORMED, "WELCOME max_payload below the minimum");
}

void mcs_enc_error(struct mcs_wr *w, const struct mcs_msg *m)
{
    mcs_wr_u32(w, m->u.error.code);
    mcs_wr_str(w, m->u.error.text, sizeof(m->u.error.text), "error text");
}

void mcs_dec_error(struct mcs_rd *r, struct mcs_msg *m)
{
    m->u.error.code = mcs_rd_u32(r, "error code");
    mcs_rd_str(r, m->u.error.text, sizeof(m->u.error.text), "error text");
}

void mcs_enc_ping(struct mcs_wr *w, const struct mcs_msg *m)
{
    mcs_wr_u64(w, m->u.ping.nonce);
}

void mcs_dec_ping(struct mcs_rd *r, struct mcs_msg *m)
{
    m->u.ping.nonce = mcs_rd_u64(r, "ping nonce");
}

void mcs_enc_empty(struct mcs_wr *w, const struct mcs_msg *m)
{
    (void)w;
    (void)m;
}

void mcs_dec_empty(struct mcs_rd *r, struct mcs_msg *m)
{
    (void)r;
    (void)m;
}

/* Jobs ------------------------------------------------------------------------------------ */

/** True for "xxh3:" followed by exactly 16 lowercase hex digits. */
static bool hash_ok(const char *s)
{
    size_t plen = strlen(MCS_PROTO_HASH_PREFIX);
    if (strncmp(s, MCS_PROTO_HASH_PREFIX, plen) != 0 || strlen(s) != plen + MCS_PROTO_HASH_HEX)
        return false;
    for (const char *p = s + plen; *p; p++)
        if (!((*p >= '0' && *p <= '9') || (*p >= 'a' && *p <= 'f')))
            return false;
    return true;
}

static bool stop_ok(const struct mcs_msg_stop *s)
{
    if (s->kind == MCS_STOP_SPP)
        return s->spp >= 1;
    if (s->kind == MCS_STOP_WALL || s->kind == MCS_STOP_THRESHOLD)
        return !bad_positive(s->value);
    return false;
}

static bool film_ok(uint32_t width, uint32_t height, uint32_t maxdepth, double film_scale)
{
    return width >= 1 && height >= 1 && width <= MCS_PROTO_MAX_FILM_SIDE
           && height <= MCS_PROTO_MAX_FILM_SIDE && maxdepth <= MCS_PROTO_MAX_MAXDEPTH
           && !bad_positive(film_scale);
}

bool mcs_wire_scene_ok(const char *path, const char *hash, uint32_t width, uint32_t height,
                       uint32_t maxdepth, double film_scale)
{
    return path[0] != '\0' && hash_ok(hash) && film_ok(width, height, maxdepth, film_scale);
}

static void wr_option(struct mcs_wr *w, const struct mcs_msg_option *o)
{
    mcs_wr_u8(w, o->type);
    mcs_wr_u8(w, 0);
    mcs_wr_str(w, o->key, sizeof(o->key), "option key");
    switch (o->type) {
    case MCS_OPT_U64:
        mcs_wr_u64(w, o->u64);
        break;
    case MCS_OPT_F64:
        mcs_wr_f64(w, o->f64);
        break;
    case MCS_OPT_STRING:
        mcs_wr_str(w, o->str, sizeof(o->str), "option string");
        break;
    case MCS_OPT_BOOL:
        mcs_wr_u8(w, o->b ? BOOL_TRUE : 0);
        break;
    default:
        mcs_wr_fail(w, MCS_ERR_INVALID_ARGUMENT, "option type");
    }
}

static void rd_option(struct mcs_rd *r, struct mcs_msg_option *o)
{
    o->type = mcs_rd_u8(r, "option type");
    mcs_rd_zero8(r, "option reserved");
    mcs_rd_str(r, o->key, sizeof(o->key), "option key");
    if (r->rc == MCS_OK && o->key[0] == '\0')
        mcs_rd_fail(r, MCS_ERR_PROTO_MALFORMED, "empty option key");
    switch (o->type) {
    case MCS_OPT_U64:
        o->u64 = mcs_rd_u64(r, "option u64");
        break;
    case MCS_OPT_F64:
        o->f64 = mcs_rd_f64(r, "option f64");
        break;
    case MCS_OPT_STRING:
        mcs_rd_str(r, o->str, sizeof(o->str), "option string");
        break;
    case MCS_OPT_BOOL: {
        uint8_t b = mcs_rd_u8(r, "option bool");
        if (b > BOOL_TRUE)
            mcs_rd_fail(r, MCS_ERR_PROTO_MALFORMED, "option bool not 0 or 1");
        o->b = b == BOOL_TRUE;
        break;
    }
    default:
        mcs_rd_fail(r, MCS_ERR_PROTO_MALFORMED, "option type");
    }
}

static bool keys_distinct(const struct mcs_msg_option *o, uint32_t n)
{
    for (uint32_t i = 0; i < n; i++)
        for (uint32_t j = i + 1; j < n; j++)
            if (strcmp(o[i].key, o[j].key) == 0)
                return false;
    return true;
}

void mcs_enc_job_submit(struct mcs_wr *w, const struct mcs_msg *m)
{
    const struct mcs_msg_job_submit *j = &m->u.job_submit;
    if (!mcs_wire_scene_ok(j->scene_path, j->scene_hash, j->width, j->height, j->maxdepth,
                           j->film_scale) || j->variant[0] == '\0' || !stop_ok(&j->stop))
        mcs_wr_fail(w, MCS_ERR_INVALID_ARGUMENT, "JOB_SUBMIT scene, film, variant or stop");
    if (j->noptions > MCS_PROTO_MAX_OPTIONS) {
        mcs_wr_fail(w, MCS_ERR_PROTO_OVERSIZE, "JOB_SUBMIT options");
        return;
    }
    if (!keys_distinct(j->options, j->noptions))
        mcs_wr_fail(w, MCS_ERR_INVALID_ARGUMENT, "JOB_SUBMIT duplicate option key");
    mcs_wr_str(w, j->scene_path, sizeof(j->scene_path), "scene path");
    mcs_wr_str(w, j->scene_hash, sizeof(j->scene_hash), "scene hash");
    mcs_wr_u32(w, j->width);
    mcs_wr_u32(w, j->height);
    mcs_wr_u32(w, j->maxdepth);
    mcs_wr_f64(w, j->film_scale);
    mcs_wr_u64(w, j->seed);
    mcs_wr_str(w, j->variant, sizeof(j->variant), "variant");
    mcs_wr_u8(w, j->stop.kind);
    mcs_wr_u8(w, 0);
    mcs_wr_u16(w, 0);
    if (j->stop.kind == MCS_STOP_SPP)
        mcs_wr_u64(w, j->stop.spp);
    else
        mcs_wr_f64(w, j->stop.value);
    mcs_wr_str(w, j->reference_path, sizeof(j->reference_path), "reference path");
    mcs_wr_u16(w, (uint16_t)j->noptions);
    mcs_wr_u16(w, 0);
    for (uint32_t i = 0; i < j->noptions; i++)
        wr_option(w, &j->options[i]);
}

void mcs_dec_job_submit(struct mcs_rd *r, struct mcs_msg *m)
{
    struct mcs_msg_job_submit *j = &m->u.job_submit;
    mcs_rd_str(r, j->scene_path, sizeof(j->scene_path), "scene path");
    mcs_rd_str(r, j->scene_hash, sizeof(j->scene_hash), "scene hash");
    j->width = mcs_rd_u32(r, "film width");
    j->height = mcs_rd_u32(r, "film height");
    j->maxdepth = mcs_rd_u32(r, "maxdepth");
    j->film_scale = mcs_rd_f64(r, "film scale");
    j->seed = mcs_rd_u64(r, "seed");
    mcs_rd_str(r, j->variant, sizeof(j->variant), "variant");
    j->stop.kind = mcs_rd_u8(r, "stop kind");
    mcs_rd_zero8(r, "stop reserved");
    mcs_rd_zero16(r, "stop reserved");
    if (j->stop.kind == MCS_STOP_SPP)
        j->stop.spp = mcs_rd_u64(r, "stop spp");
    else
        j->stop.value = mcs_rd_f64(r, "stop value");
    mcs_rd_str(r, j->reference_path, sizeof(j->reference_path), "reference path");
    j->noptions = mcs_rd_u16(r, "option count");
    mcs_rd_zero16(r, "options reserved");
    if (r->rc != MCS_OK)
        return;
    if (!mcs_wire_scene_ok(j->scene_path, j->scene_hash, j->width, j->height, j->maxdepth,
                           j->film_scale))
        mcs_rd_fail(r, MCS_ERR_PROTO_MALFORMED, "JOB_SUBMIT scene path, hash or film");
    if (j->variant[0] == '\0' || !stop_ok(&j->stop))
        mcs_rd_fail(r, MCS_ERR_PROTO_MALFORMED, "JOB_SUBMIT variant or stop condition");
    if (j->noptions > MCS_PROTO_MAX_OPTIONS) {
        mcs_rd_fail(r, MCS_ERR_PROTO_OVERSIZE, "option count");
        return;
    }
    for (uint32_t i = 0; i < j->noptions && r->rc == MCS_OK; i++)
        rd_option(r, &j->options[i]);
    if (r->rc == MCS_OK && !keys_distinct(j->options, j->noptions))
        mcs_rd_fail(r, MCS_ERR_PROTO_MALFORMED, "duplicate option key");
}

void mcs_enc_job_ref(struct mcs_wr *w, const struct mcs_msg *m)
{
    mcs_wr_u64(w, m->u.job_ref.job_id);
}

void mcs_dec_job_ref(struct mcs_rd *r, struct mcs_msg *m)
{
    m->u.job_ref.job_id = mcs_rd_u64(r, "job id");
}

static bool job_state_ok(uint8_t s)
{
    return s >= MCS_JOB_QUEUED && s <= MCS_JOB_FAILED;
}

static void wr_job_info(struct mcs_wr *w, const struct mcs_msg_job_info *j)
{
    if (!job_state_ok(j->state))
        mcs_wr_fail(w, MCS_ERR_INVALID_ARGUMENT, "job state");
    mcs_wr_u64(w, j->job_id);
    mcs_wr_u8(w, j->state);
    mcs_wr_u8(w, 0);
    mcs_wr_u16(w, 0);
    mcs_wr_str(w, j->variant, sizeof(j->variant), "job variant");
    mcs_wr_u32(w, j->width);
    mcs_wr_u32(w, j->height);
    mcs_wr_u32(w, j->iteration);
    mcs_wr_f64(w, j->mean_spp);
    mcs_wr_f64(w, j->elapsed_s);
    mcs_wr_f64(w, j->relmse_estimate);
}

static void rd_job_info(struct mcs_rd *r, struct mcs_msg_job_info *j)
{
    j->job_id = mcs_rd_u64(r, "job id");
    j->state = mcs_rd_u8(r, "job state");
    mcs_rd_zero8(r, "job reserved");
    mcs_rd_zero16(r, "job reserved");
    mcs_rd_str(r, j->variant, sizeof(j->variant), "job variant");
    j->width = mcs_rd_u32(r, "job width");
    j->height = mcs_rd_u32(r, "job height");
    j->iteration = mcs_rd_u32(r, "job iteration");
    j->mean_spp = mcs_rd_f64(r, "job mean spp");
    j->elapsed_s = mcs_rd_f64(r, "job elapsed");
    j->relmse_estimate = mcs_rd_f64(r, "job relmse estimate");
    if (r->rc == MCS_OK && !job_state_ok(j->state))
        mcs_rd_fail(r, MCS_ERR_PROTO_MALFORMED, "job state");
}

void mcs_enc_job_info(struct mcs_wr *w, const struct mcs_msg *m)
{
    wr_job_info(w, &m->u.job_info);
}

void mcs_dec_job_info(struct mcs_rd *r, struct mcs_msg *m)
{
    rd_job_info(r, &m->u.job_info);
}

void mcs_enc_job_list(struct mcs_wr *w, const struct mcs_msg *m)
{
    if (m->u.job_list.max_jobs > MCS_PROTO_MAX_JOBS_LIST)
        mcs_wr_fail(w, MCS_ERR_PROTO_OVERSIZE, "JOB_LIST max_jobs");
    mcs_wr_u32(w, m->u.job_list.max_jobs);
}

void mcs_dec_job_list(struct mcs_rd *r, struct mcs_msg *m)
{
    m->u.job_list.max_jobs = mcs_rd_u32(r, "JOB_LIST max_jobs");
    if (m->u.job_list.max_jobs > MCS_PROTO_MAX_JOBS_LIST)
        mcs_rd_fail(r, MCS_ERR_PROTO_OVERSIZE, "JOB_LIST max_jobs");
}

void mcs_enc_job_list_reply(struct mcs_wr *w, const struct mcs_msg *m)
{
    const struct mcs_msg_job_list_reply *l = &m->u.job_list_reply;
    if (l->njobs > MCS_PROTO_MAX_JOBS_LIST) {
        mcs_wr_fail(w, MCS_ERR_PROTO_OVERSIZE, "JOB_LIST_REPLY records");
        return;
    }
    mcs_wr_u32(w, l->njobs);
    for (uint32_t i = 0; i < l->njobs; i++)
        wr_job_info(w, &l->jobs[i]);
}

void mcs_dec_job_list_reply(struct mcs_rd *r, struct mcs_msg *m)
{
    struct mcs_msg_job_list_reply *l = &m->u.job_list_reply;
    uint32_t n = mcs_rd_u32(r, "JOB_LIST_REPLY count");
    if (r->rc != MCS_OK)
        return;
    if (n > MCS_PROTO_MAX_JOBS_LIST) {
        mcs_rd_fail(r, MCS_ERR_PROTO_OVERSIZE, "JOB_LIST_REPLY count");
        return;
    }
    /* Records present must be able to hold n records before n are allocated. */
    if ((size_t)n * JOB_INFO_MIN_BYTES > r->len - r->pos) {
        mcs_rd_fail(r, MCS_ERR_PROTO_TRUNCATED, "JOB_LIST_REPLY records");
        return;
    }
    if (n == 0)
        return;
    l->jobs = calloc(n, sizeof(*l->jobs));
    if (!l->jobs) {
        mcs_rd_fail(r, MCS_ERR_OUT_OF_MEMORY, "JOB_LIST_REPLY records");
        return;
    }
    l->njobs = n;
    for (uint32_t i = 0; i < n && r->rc == MCS_OK; i++)
        rd_job_info(r, &l->jobs[i]);
}

/* Work ------------------------------------------------------------------------------------ */

void mcs_enc_work_request(struct mcs_wr *w, const struct mcs_msg *m)
{
    uint32_t want = m->u.work_request.want;
    if (want < 1 || want > MCS_PROTO_MAX_WANT)
        mcs_wr_fail(w, MCS_ERR_INVALID_ARGUMENT, "WORK_REQUEST want");
    mcs_wr_u32(w, want);
}

void mcs_dec_work_request(struct mcs_rd *r, struct mcs_msg *m)
{
    uint32_t want = mcs_rd_u32(r, "WORK_REQUEST want");
    m->u.work_request.want = want;
    if (r->rc == MCS_OK && want < 1)
        mcs_rd_fail(r, MCS_ERR_PROTO_MALFORMED, "WORK_REQUEST want is 0");
    if (want > MCS_PROTO_MAX_WANT)
        mcs_rd_fail(r, MCS_ERR_PROTO_OVERSIZE, "WORK_REQUEST want");
}

void mcs_enc_work_none(struct mcs_wr *w, const struct mcs_msg *m)
{
    mcs_wr_u32(w, m->u.work_none.retry_after_ms);
}

void mcs_dec_work_none(struct mcs_rd *r, struct mcs_msg *m)
{
    m->u.work_none.retry_after_ms = mcs_rd_u32(r, "WORK_NONE retry_after_ms");
}

void mcs_enc_lease_renew(struct mcs_wr *w, const struct mcs_msg *m)
{
    mcs_wr_u64(w, m->u.lease_renew.job_id);
    mcs_wr_u64(w, m->u.lease_renew.lease_id);
}

void mcs_dec_lease_renew(struct mcs_rd *r, struct mcs_msg *m)
{
    m->u.lease_renew.job_id = mcs_rd_u64(r, "job id");
    m->u.lease_renew.lease_id = mcs_rd_u64(r, "lease id");
}

void mcs_enc_lease_renewed(struct mcs_wr *w, const struct mcs_msg *m)
{
    mcs_wr_u64(w, m->u.lease_renewed.job_id);
    mcs_wr_u64(w, m->u.lease_renewed.lease_id);
    mcs_wr_u32(w, m->u.lease_renewed.deadline_ms);
}

void mcs_dec_lease_renewed(struct mcs_rd *r, struct mcs_msg *m)
{
    m->u.lease_renewed.job_id = mcs_rd_u64(r, "job id");
    m->u.lease_renewed.lease_id = mcs_rd_u64(r, "lease id");
    m->u.lease_renewed.deadline_ms = mcs_rd_u32(r, "deadline_ms");
}

void mcs_enc_lease_release(struct mcs_wr *w, const struct mcs_msg *m)
{
    const struct mcs_msg_lease_release *l = &m->u.lease_release;
    if (l->job_id == 0 || l->lease_id == 0)
        mcs_wr_fail(w, MCS_ERR_INVALID_ARGUMENT, "LEASE_RELEASE job or lease id 0");
    mcs_wr_u64(w, l->job_id);
    mcs_wr_u64(w, l->lease_id);
}

/* Ids are numbered from 1: a zero one is no lease at all (a zeroed or garbled message). */
void mcs_dec_lease_release(struct mcs_rd *r, struct mcs_msg *m)
{
    struct mcs_msg_lease_release *l = &m->u.lease_release;
    l->job_id = mcs_rd_u64(r, "job id");
    l->lease_id = mcs_rd_u64(r, "lease id");
    if (r->rc == MCS_OK && (l->job_id == 0 || l->lease_id == 0))
        mcs_rd_fail(r, MCS_ERR_PROTO_MALFORMED, "LEASE_RELEASE job or lease id 0");
}

void mcs_enc_tile_ack(struct mcs_wr *w, const struct mcs_msg *m)
{
    const struct mcs_msg_tile_ack *a = &m->u.tile_ack;
    if (a->outcome > MCS_ACK_STALE)
        mcs_wr_fail(w, MCS_ERR_INVALID_ARGUMENT, "TILE_ACK outcome");
    mcs_wr_u64(w, a->job_id);
    mcs_wr_u64(w, a->lease_id);
    mcs_wr_u32(w, a->iteration);
    mcs_wr_u8(w, a->outcome);
    mcs_wr_u8(w, 0);
    mcs_wr_u16(w, 0);
}

void mcs_dec_tile_ack(struct mcs_rd *r, struct mcs_msg *m)
{
    struct mcs_msg_tile_ack *a = &m->u.tile_ack;
    a->job_id = mcs_rd_u64(r, "job id");
    a->lease_id = mcs_rd_u64(r, "lease id");
    a->iteration = mcs_rd_u32(r, "iteration");
    a->outcome = mcs_rd_u8(r, "TILE_ACK outcome");
    mcs_rd_zero8(r, "TILE_ACK reserved");
    mcs_rd_zero16(r, "TILE_ACK reserved");
    if (r->rc == MCS_OK && a->outcome > MCS_ACK_STALE)
        mcs_rd_fail(r, MCS_ERR_PROTO_MALFORMED, "TILE_ACK outcome");
}

/* Results and status ---------------------------------------------------------------------- */

void mcs_enc_result_fetch(struct mcs_wr *w, const struct mcs_msg *m)
{
    const struct mcs_msg_result_fetch *f = &m->u.result_fetch;
    if (f->file >= MCS_FILE_END || f->max_len < 1 || f->max_len > MCS_PROTO_MAX_CHUNK)
        mcs_wr_fail(w, MCS_ERR_INVALID_ARGUMENT, "RESULT_FETCH file or max_len");
    mcs_wr_u64(w, f->job_id);
    mcs_wr_u8(w, f->file);
    mcs_wr_u8(w, 0);
    mcs_wr_u16(w, 0);
    mcs_wr_u64(w, f->offset);
    mcs_wr_u32(w, f->max_len);
}

void mcs_dec_result_fetch(struct mcs_rd *r, struct mcs_msg *m)
{
    struct mcs_msg_result_fetch *f = &m->u.result_fetch;
    f->job_id = mcs_rd_u64(r, "job id");
    f->file = mcs_rd_u8(r, "RESULT_FETCH file");
    mcs_rd_zero8(r, "RESULT_FETCH reserved");
    mcs_rd_zero16(r, "RESULT_FETCH reserved");
    f->offset = mcs_rd_u64(r, "RESULT_FETCH offset");
    f->max_len = mcs_rd_u32(r, "RESULT_FETCH max_len");
    if (r->rc != MCS_OK)
        return;
    if (f->file >= MCS_FILE_END || f->max_len < 1)
        mcs_rd_fail(r, MCS_ERR_PROTO_MALFORMED, "RESULT_FETCH file or max_len");
    if (f->max_len > MCS_PROTO_MAX_CHUNK)
        mcs_rd_fail(r, MCS_ERR_PROTO_OVERSIZE, "RESULT_FETCH max_len");
}

static bool chunk_ok(const struct mcs_msg_result_data *d)
{
    return d->file < MCS_FILE_END && d->offset <= d->total && d->len <= d->total - d->offset;
}

void mcs_enc_result_data(struct mcs_wr *w, const struct mcs_msg *m)
{
    const struct mcs_msg_result_data *d = &m->u.result_data;
    if (d->len > MCS_PROTO_MAX_CHUNK) {
        mcs_wr_fail(w, MCS_ERR_PROTO_OVERSIZE, "RESULT_DATA chunk");
        return;
    }
    if (!chunk_ok(d) || (d->len && !d->data))
        mcs_wr_fail(w, MCS_ERR_INVALID_ARGUMENT, "RESULT_DATA file, offset or length");
    mcs_wr_u64(w, d->job_id);
    mcs_wr_u8(w, d->file);
    mcs_wr_u8(w, 0);
    mcs_wr_u16(w, 0);
    mcs_wr_u64(w, d->offset);
    mcs_wr_u64(w, d->total);
    mcs_wr_u32(w, d->len);
    mcs_wr_bytes(w, d->data, d->len);
}

void mcs_dec_result_data(struct mcs_rd *r, struct mcs_msg *m)
{
    struct mcs_msg_result_data *d = &m->u.result_data;
    d->job_id = mcs_rd_u64(r, "job id");
    d->file = mcs_rd_u8(r, "RESULT_DATA file");
    mcs_rd_zero8(r, "RESULT_DATA reserved");
    mcs_rd_zero16(r, "RESULT_DATA reserved");
    d->offset = mcs_rd_u64(r, "RESULT_DATA offset");
    d->total = mcs_rd_u64(r, "RESULT_DATA total");
    d->len = mcs_rd_u32(r, "RESULT_DATA length");
    if (r->rc != MCS_OK)
        return;
    if (d->len > MCS_PROTO_MAX_CHUNK) {
        mcs_rd_fail(r, MCS_ERR_PROTO_OVERSIZE, "RESULT_DATA length");
        return;
    }
    if (!chunk_ok(d))
        mcs_rd_fail(r, MCS_ERR_PROTO_MALFORMED, "RESULT_DATA file or range beyond total");
    d->data = mcs_rd_bytes(r, d->len, "RESULT_DATA bytes");
}

void mcs_enc_status(struct mcs_wr *w, const struct mcs_msg *m)
{
    mcs_wr_u64(w, m->u.status.job_id);
}

void mcs_dec_status(struct mcs_rd *r, struct mcs_msg *m)
{
    m->u.status.job_id = mcs_rd_u64(r, "STATUS job id");
}

void mcs_enc_json(struct mcs_wr *w, const struct mcs_msg *m)
{
    const struct mcs_msg_json *j = &m->u.json;
    if (j->len > MCS_PROTO_MAX_JSON) {
        mcs_wr_fail(w, MCS_ERR_PROTO_OVERSIZE, "JSON reply");
        return;
    }
    if (j->len && (!j->json || memchr(j->json, '\0', j->len)))
        mcs_wr_fail(w, MCS_ERR_INVALID_ARGUMENT, "JSON reply holds a NUL");
    mcs_wr_bytes(w, j->json, j->len);
}

void mcs_dec_json(struct mcs_rd *r, struct mcs_msg *m)
{
    struct mcs_msg_json *j = &m->u.json;
    size_t n = r->len - r->pos;
    if (n > MCS_PROTO_MAX_JSON) {
        mcs_rd_fail(r, MCS_ERR_PROTO_OVERSIZE, "JSON reply");
        return;
    }
    const uint8_t *p = mcs_rd_bytes(r, n, "JSON reply");
    if (p && memchr(p, '\0', n)) {
        mcs_rd_fail(r, MCS_ERR_PROTO_MALFORMED, "JSON reply holds a NUL");
        return;
    }
    j->len = (uint32_t)n;
    j->json = (const char *)p;
}
