/*
 * mcs_wire: the capped buffer, the header, the stream framer, the reader/writer primitives and
 * the dispatch of mcs_wire_encode/mcs_wire_decode over the message table. The message codecs
 * live in mcs_wire_msg.c and mcs_wire_tile.c.
 */
#include "mcs_wire.h"

#include <stdlib.h>
#include <string.h>

#include <xxhash.h>
#if defined(__x86_64__)
#define XXH_DISPATCH_DISABLE_REPLACE /* call the dispatcher by its own name */
#include <xxh_x86dispatch.h>
#endif
#include <zstd.h>

#include "mcs_wire_io.h"

#define BUF_MIN_CAP 256     /* first allocation of a buffer */
#define BUF_GROWTH 2        /* capacity multiplier */
#define STR_LEN_MAX UINT16_MAX
#define CHECKSUM_MASK 0xFFFFFFFFu

/* Buffer ---------------------------------------------------------------------------------- */

void mcs_buf_init(struct mcs_buf *b, size_t max)
{
    memset(b, 0, sizeof(*b));
    b->max = max;
}

void mcs_buf_fini(struct mcs_buf *b)
{
    free(b->data);
    memset(b, 0, sizeof(*b));
}

mcs_result mcs_buf_reserve(struct mcs_buf *b, size_t extra)
{
    if (extra > b->max || b->len > b->max - extra)
        return MCS_ERR_TOO_BIG;
    size_t need = b->len + extra;
    if (need <= b->cap)
        return MCS_OK;
    size_t cap = b->cap ? b->cap : BUF_MIN_CAP;
    while (cap < need)
        cap = cap > b->max / BUF_GROWTH ? b->max : cap * BUF_GROWTH;
    uint8_t *p = realloc(b->data, cap);
    if (!p)
        return MCS_ERR_OUT_OF_MEMORY;
    b->data = p;
    b->cap = cap;
    return MCS_OK;
}

mcs_result mcs_buf_append(struct mcs_buf *b, const void *src, size_t n)
{
    mcs_result rc = mcs_buf_reserve(b, n);
    if (rc != MCS_OK)
        return rc;
    if (n)
        memcpy(b->data + b->len, src, n);
    b->len += n;
    return MCS_OK;
}

void mcs_buf_consume(struct mcs_buf *b, size_t n)
{
    if (n >= b->len) {
        b->len = 0;
        return;
    }
    memmove(b->data, b->data + n, b->len - n);
    b->len -= n;
}

/* Header and framer ----------------------------------------------------------------------- */

void mcs_wire_header_store(uint8_t out[MCS_PROTO_HEADER_SIZE], const struct mcs_proto_header *h)
{
    mcs_store_le32(out + MCS_PROTO_OFF_MAGIC, h->magic);
    mcs_store_le16(out + MCS_PROTO_OFF_VERSION, h->version);
    mcs_store_le16(out + MCS_PROTO_OFF_TYPE, h->type);
    mcs_store_le32(out + MCS_PROTO_OFF_REQUEST_ID, h->request_id);
    mcs_store_le16(out + MCS_PROTO_OFF_STATUS, h->status);
    mcs_store_le16(out + MCS_PROTO_OFF_FLAGS, h->flags);
    mcs_store_le32(out + MCS_PROTO_OFF_PAYLOAD_LEN, h->payload_len);
    mcs_store_le32(out + MCS_PROTO_OFF_PAYLOAD_CHECK, h->payload_check);
}

void mcs_wire_header_load(const uint8_t in[MCS_PROTO_HEADER_SIZE], struct mcs_proto_header *h)
{
    h->magic = mcs_load_le32(in + MCS_PROTO_OFF_MAGIC);
    h->version = mcs_load_le16(in + MCS_PROTO_OFF_VERSION);
    h->type = mcs_load_le16(in + MCS_PROTO_OFF_TYPE);
    h->request_id = mcs_load_le32(in + MCS_PROTO_OFF_REQUEST_ID);
    h->status = mcs_load_le16(in + MCS_PROTO_OFF_STATUS);
    h->flags = mcs_load_le16(in + MCS_PROTO_OFF_FLAGS);
    h->payload_len = mcs_load_le32(in + MCS_PROTO_OFF_PAYLOAD_LEN);
    h->payload_check = mcs_load_le32(in + MCS_PROTO_OFF_PAYLOAD_CHECK);
}

/* XXH3 is specified bit for bit whatever its vector width; on x86-64 libxxhash's dispatcher
 * picks AVX2 at run time (the build targets baseline x86-64, where the plain entry is SSE2), so
 * checksums of tile-sized payloads cost about half (tests/bench/RESULTS.md "Service"). */
static uint64_t xxh3_64(const void *p, size_t n)
{
#if defined(__x86_64__)
    return XXH3_64bits_dispatch(p, n);
#else
    return XXH3_64bits(p, n);
#endif
}

uint32_t mcs_wire_checksum(const void *p, size_t n)
{
    return n ? (uint32_t)(xxh3_64(p, n) & CHECKSUM_MASK) : 0;
}

/* The magic bytes seen so far must match, so a stray client fails on its first byte. */
static bool magic_prefix_ok(const uint8_t *buf, size_t len)
{
    uint8_t magic[sizeof(uint32_t)];
    mcs_store_le32(magic, MCS_PROTO_MAGIC);
    size_t n = len < sizeof(magic) ? len : sizeof(magic);
    return n == 0 || memcmp(buf, magic, n) == 0;
}

static mcs_result header_check(const struct mcs_proto_header *h, uint32_t max_payload, char *err)
{
    if (h->version != MCS_PROTO_VERSION)
        return mcs_fail(err, MCS_ERR_PROTO_VERSION, "header: version %u, this build speaks %u",
                        (unsigned)h->version, MCS_PROTO_VERSION);
    if (h->flags & ~MCS_PROTO_FLAGS_KNOWN)
        return mcs_fail(err, MCS_ERR_PROTO_MALFORMED, "header: reserved flags 0x%04x set",
                        (unsigned)h->flags);
    if (h->payload_len == 0 && h->payload_check != 0)
        return mcs_fail(err, MCS_ERR_PROTO_MALFORMED, "header: checksum of an empty payload is 0");
    if (h->payload_len > max_payload)
        return mcs_fail(err, MCS_ERR_PROTO_OVERSIZE, "header: payload of %u bytes, limit %u",
                        (unsigned)h->payload_len, (unsigned)max_payload);
    return MCS_OK;
}

mcs_result mcs_wire_frame_scan(const uint8_t *buf, size_t len, uint32_t max_payload,
                               struct mcs_proto_header *hdr, size_t *frame_len, char err[MCS_ERR_LEN])
{
    *frame_len = 0;
    if (!magic_prefix_ok(buf, len))
        return mcs_fail(err, MCS_ERR_PROTO_MAGIC, "header: bad magic (not an MCSP peer)");
    if (len < MCS_PROTO_HEADER_SIZE)
        return MCS_OK;
    mcs_wire_header_load(buf, hdr);
    if (max_payload > MCS_PROTO_MAX_PAYLOAD)
        max_payload = MCS_PROTO_MAX_PAYLOAD;
    mcs_result rc = header_check(hdr, max_payload, err);
    if (rc != MCS_OK)
        return rc;
    size_t total = (size_t)MCS_PROTO_HEADER_SIZE + hdr->payload_len;
    if (len < total)
        return MCS_OK;
    uint32_t check = mcs_wire_checksum(buf + MCS_PROTO_HEADER_SIZE, hdr->payload_len);
    if (check != hdr->payload_check)
        return mcs_fail(err, MCS_ERR_PROTO_CHECKSUM,
                        "%s frame: payload checksum 0x%08x, header says 0x%08x",
                        mcs_wire_type_name(hdr->type), (unsigned)check,
                        (unsigned)hdr->payload_check);
    *frame_len = total;
    return MCS_OK;
}

/* Writer ---------------------------------------------------------------------------------- */

mcs_result mcs_wr_fail(struct mcs_wr *w, mcs_result code, const char *what)
{
    if (w->rc == MCS_OK)
        w->rc = mcs_fail(w->err, code, "encode: %s: %s", what, mcs_strerror(code));
    return w->rc;
}

uint8_t *mcs_wr_space(struct mcs_wr *w, size_t n)
{
    if (w->rc != MCS_OK)
        return NULL;
    mcs_result rc = mcs_buf_reserve(w->b, n);
    if (rc != MCS_OK) {
        mcs_wr_fail(w, rc, "output buffer");
        return NULL;
    }
    uint8_t *p = w->b->data + w->b->len;
    w->b->len += n;
    return p;
}

void mcs_wr_u8(struct mcs_wr *w, uint8_t v)
{
    uint8_t *p = mcs_wr_space(w, sizeof(v));
    if (p)
        *p = v;
}

void mcs_wr_u16(struct mcs_wr *w, uint16_t v)
{
    uint8_t *p = mcs_wr_space(w, sizeof(v));
    if (p)
        mcs_store_le16(p, v);
}

void mcs_wr_u32(struct mcs_wr *w, uint32_t v)
{
    uint8_t *p = mcs_wr_space(w, sizeof(v));
    if (p)
        mcs_store_le32(p, v);
}

void mcs_wr_u64(struct mcs_wr *w, uint64_t v)
{
    uint8_t *p = mcs_wr_space(w, sizeof(v));
    if (p)
        mcs_store_le64(p, v);
}

void mcs_wr_f64(struct mcs_wr *w, double v)
{
    uint64_t bits;
    memcpy(&bits, &v, sizeof(bits));
    mcs_wr_u64(w, bits);
}

void mcs_wr_bytes(struct mcs_wr *w, const void *src, size_t n)
{
    uint8_t *p = mcs_wr_space(w, n);
    if (p && n)
        memcpy(p, src, n);
}

void mcs_wr_str(struct mcs_wr *w, const char *s, size_t cap, const char *what)
{
    size_t n = strnlen(s, cap);
    if (n >= cap || n > STR_LEN_MAX) {
        mcs_wr_fail(w, MCS_ERR_PROTO_OVERSIZE, what);
        return;
    }
    mcs_wr_u16(w, (uint16_t)n);
    mcs_wr_bytes(w, s, n);
}

/* Reader ---------------------------------------------------------------------------------- */

mcs_result mcs_rd_fail(struct mcs_rd *r, mcs_result code, const char *what)
{
    if (r->rc == MCS_OK)
        r->rc = mcs_fail(r->err, code, "decode: %s at payload byte %zu: %s", what, r->pos,
                         mcs_strerror(code));
    return r->rc;
}

const uint8_t *mcs_rd_bytes(struct mcs_rd *r, size_t n, const char *what)
{
    if (r->rc != MCS_OK)
        return NULL;
    if (n > r->len - r->pos) {
        mcs_rd_fail(r, MCS_ERR_PROTO_TRUNCATED, what);
        return NULL;
    }
    const uint8_t *p = r->p + r->pos;
    r->pos += n;
    return p;
}

uint8_t mcs_rd_u8(struct mcs_rd *r, const char *what)
{
    const uint8_t *p = mcs_rd_bytes(r, sizeof(uint8_t), what);
    return p ? *p : 0;
}

uint16_t mcs_rd_u16(struct mcs_rd *r, const char *what)
{
    const uint8_t *p = mcs_rd_bytes(r, sizeof(uint16_t), what);
    return p ? mcs_load_le16(p) : 0;
}

uint32_t mcs_rd_u32(struct mcs_rd *r, const char *what)
{
    const uint8_t *p = mcs_rd_bytes(r, sizeof(uint32_t), what);
    return p ? mcs_load_le32(p) : 0;
}

uint64_t mcs_rd_u64(struct mcs_rd *r, const char *what)
{
    const uint8_t *p = mcs_rd_bytes(r, sizeof(uint64_t), what);
    return p ? mcs_load_le64(p) : 0;
}

double mcs_rd_f64(struct mcs_rd *r, const char *what)
{
    uint64_t bits = mcs_rd_u64(r, what);
    double v;
    memcpy(&v, &bits, sizeof(v));
    return v;
}

void mcs_rd_zero8(struct mcs_rd *r, const char *what)
{
    if (mcs_rd_u8(r, what) != 0)
        mcs_rd_fail(r, MCS_ERR_PROTO_MALFORMED, what);
}

void mcs_rd_zero16(struct mcs_rd *r, const char *what)
{
    if (mcs_rd_u16(r, what) != 0)
        mcs_rd_fail(r, MCS_ERR_PROTO_MALFORMED, what);
}

void mcs_rd_str(struct mcs_rd *r, char *dst, size_t cap, const char *what)
{
    dst[0] = '\0';
    uint16_t n = mcs_rd_u16(r, what);
    if (r->rc != MCS_OK)
        return;
    if (n >= cap) {
        mcs_rd_fail(r, MCS_ERR_PROTO_OVERSIZE, what);
        return;
    }
    const uint8_t *p = mcs_rd_bytes(r, n, what);
    if (!p)
        return;
    if (memchr(p, '\0', n)) {
        mcs_rd_fail(r, MCS_ERR_PROTO_MALFORMED, what);
        return;
    }
    memcpy(dst, p, n);
    dst[n] = '\0';
}

void mcs_rd_end(struct mcs_rd *r)
{
    if (r->rc == MCS_OK && r->pos != r->len)
        mcs_rd_fail(r, MCS_ERR_PROTO_MALFORMED, "bytes after the last field");
}

/* Message table --------------------------------------------------------------------------- */

struct msg_codec {
    uint16_t type;
    const char *name;
    mcs_wire_enc_fn enc;
    mcs_wire_dec_fn dec;
};

static const struct msg_codec msg_codecs[] = {
    {MCS_MSG_HELLO, "HELLO", mcs_enc_hello, mcs_dec_hello},
    {MCS_MSG_WELCOME, "WELCOME", mcs_enc_welcome, mcs_dec_welcome},
    {MCS_MSG_ERROR, "ERROR", mcs_enc_error, mcs_dec_error},
    {MCS_MSG_PING, "PING", mcs_enc_ping, mcs_dec_ping},
    {MCS_MSG_PONG, "PONG", mcs_enc_ping, mcs_dec_ping},
    {MCS_MSG_BYE, "BYE", mcs_enc_error, mcs_dec_error},
    {MCS_MSG_JOB_SUBMIT, "JOB_SUBMIT", mcs_enc_job_submit, mcs_dec_job_submit},
    {MCS_MSG_JOB_ACCEPTED, "JOB_ACCEPTED", mcs_enc_job_ref, mcs_dec_job_ref},
    {MCS_MSG_JOB_STATUS, "JOB_STATUS", mcs_enc_job_ref, mcs_dec_job_ref},
    {MCS_MSG_JOB_INFO, "JOB_INFO", mcs_enc_job_info, mcs_dec_job_info},
    {MCS_MSG_JOB_CANCEL, "JOB_CANCEL", mcs_enc_job_ref, mcs_dec_job_ref},
    {MCS_MSG_JOB_LIST, "JOB_LIST", mcs_enc_job_list, mcs_dec_job_list},
    {MCS_MSG_JOB_LIST_REPLY, "JOB_LIST_REPLY", mcs_enc_job_list_reply, mcs_dec_job_list_reply},
    {MCS_MSG_WORK_REQUEST, "WORK_REQUEST", mcs_enc_work_request, mcs_dec_work_request},
    {MCS_MSG_WORK_LEASE, "WORK_LEASE", mcs_enc_work_lease, mcs_dec_work_lease},
    {MCS_MSG_WORK_NONE, "WORK_NONE", mcs_enc_work_none, mcs_dec_work_none},
    {MCS_MSG_LEASE_RENEW, "LEASE_RENEW", mcs_enc_lease_renew, mcs_dec_lease_renew},
    {MCS_MSG_LEASE_RENEWED, "LEASE_RENEWED", mcs_enc_lease_renewed, mcs_dec_lease_renewed},
    {MCS_MSG_TILE_RESULT, "TILE_RESULT", mcs_enc_tile_result, mcs_dec_tile_result},
    {MCS_MSG_TILE_ACK, "TILE_ACK", mcs_enc_tile_ack, mcs_dec_tile_ack},
    {MCS_MSG_RESULT_FETCH, "RESULT_FETCH", mcs_enc_result_fetch, mcs_dec_result_fetch},
    {MCS_MSG_RESULT_DATA, "RESULT_DATA", mcs_enc_result_data, mcs_dec_result_data},
    {MCS_MSG_HEALTH, "HEALTH", mcs_enc_empty, mcs_dec_empty},
    {MCS_MSG_HEALTH_REPLY, "HEALTH_REPLY", mcs_enc_json, mcs_dec_json},
    {MCS_MSG_STATUS, "STATUS", mcs_enc_status, mcs_dec_status},
    {MCS_MSG_STATUS_REPLY, "STATUS_REPLY", mcs_enc_json, mcs_dec_json},
    {MCS_MSG_LEASE_RELEASE, "LEASE_RELEASE", mcs_enc_lease_release, mcs_dec_lease_release},
    {MCS_MSG_LEASE_RELEASED, "LEASE_RELEASED", mcs_enc_lease_release, mcs_dec_lease_release},
};

static const struct msg_codec *codec_of(uint16_t type)
{
    for (size_t i = 0; i < sizeof(msg_codecs) / sizeof(msg_codecs[0]); i++)
        if (msg_codecs[i].type == type)
            return &msg_codecs[i];
    return NULL;
}

bool mcs_wire_type_known(uint16_t type)
{
    return codec_of(type) != NULL;
}

const char *mcs_wire_type_name(uint16_t type)
{
    const struct msg_codec *c = codec_of(type);
    return c ? c->name : "UNKNOWN";
}

mcs_result mcs_wire_encode(struct mcs_buf *out, uint32_t request_id, uint16_t status,
                           const struct mcs_msg *m, char err[MCS_ERR_LEN])
{
    const struct msg_codec *c = codec_of(m->type);
    if (!c)
        return mcs_fail(err, MCS_ERR_PROTO_TYPE, "encode: unknown message type %u",
                        (unsigned)m->type);
    size_t start = out->len;
    struct mcs_wr w = {.b = out, .rc = MCS_OK, .err = err};
    mcs_wr_space(&w, MCS_PROTO_HEADER_SIZE);
    c->enc(&w, m);
    size_t payload_len = out->len - start - MCS_PROTO_HEADER_SIZE;
    if (w.rc == MCS_OK && payload_len > MCS_PROTO_MAX_PAYLOAD)
        mcs_wr_fail(&w, MCS_ERR_PROTO_OVERSIZE, "payload");
    if (w.rc != MCS_OK) {
        out->len = start;
        return w.rc;
    }
    uint8_t *frame = out->data + start;
    struct mcs_proto_header h = {
        .magic = MCS_PROTO_MAGIC,
        .version = MCS_PROTO_VERSION,
        .type = m->type,
        .request_id = request_id,
        .status = status,
        .flags = 0,
        .payload_len = (uint32_t)payload_len,
        .payload_check = mcs_wire_checksum(frame + MCS_PROTO_HEADER_SIZE, payload_len),
    };
    mcs_wire_header_store(frame, &h);
    return MCS_OK;
}

static mcs_result decode(uint16_t type, const uint8_t *payload, size_t len, struct mcs_msg *out,
                         struct mcs_wire_pool *pool, char err[MCS_ERR_LEN])
{
    memset(out, 0, sizeof(*out));
    const struct msg_codec *c = codec_of(type);
    if (!c)
        return mcs_fail(err, MCS_ERR_PROTO_TYPE, "decode: unknown message type %u",
                        (unsigned)type);
    if (len > MCS_PROTO_MAX_PAYLOAD)
        return mcs_fail(err, MCS_ERR_PROTO_OVERSIZE, "decode: %s payload of %zu bytes", c->name,
                        len);
    static const uint8_t empty[1];
    struct mcs_rd r = {.p = payload ? payload : empty, .len = len, .pos = 0, .rc = MCS_OK,
                       .err = err, .pool = pool};
    out->type = type;
    c->dec(&r, out);
    mcs_rd_end(&r);
    if (r.rc != MCS_OK) {
        mcs_msg_recycle(out, pool);
        return r.rc;
    }
    return MCS_OK;
}

mcs_result mcs_wire_decode(uint16_t type, const uint8_t *payload, size_t len, struct mcs_msg *out,
                           char err[MCS_ERR_LEN])
{
    return decode(type, payload, len, out, NULL, err);
}

/* Byte offsets of the TILE_RESULT head (PROTOCOL.md §4.5). */
#define PEEK_RECT_X     0u
#define PEEK_RECT_Y     4u
#define PEEK_RECT_W     8u
#define PEEK_RECT_H     12u
#define PEEK_JOB        16u
#define PEEK_LEASE      24u
#define PEEK_ITERATION  32u
#define PEEK_HEAD_BYTES 36u

mcs_result mcs_wire_peek_tile_result(const uint8_t *payload, size_t len,
                                     struct mcs_msg_tile_result *head, char err[MCS_ERR_LEN])
{
    if (!payload || len < PEEK_HEAD_BYTES)
        return mcs_fail(err, MCS_ERR_PROTO_TRUNCATED, "TILE_RESULT: %zu bytes, head needs %u",
                        len, PEEK_HEAD_BYTES);
    head->tile = (struct mcs_msg_rect){
        mcs_load_le32(payload + PEEK_RECT_X), mcs_load_le32(payload + PEEK_RECT_Y),
        mcs_load_le32(payload + PEEK_RECT_W), mcs_load_le32(payload + PEEK_RECT_H)};
    head->job_id = mcs_load_le64(payload + PEEK_JOB);
    head->lease_id = mcs_load_le64(payload + PEEK_LEASE);
    head->iteration = mcs_load_le32(payload + PEEK_ITERATION);
    return MCS_OK;
}

mcs_result mcs_wire_decode_pooled(uint16_t type, const uint8_t *payload, size_t len,
                                  struct mcs_msg *out, struct mcs_wire_pool *pool,
                                  char err[MCS_ERR_LEN])
{
    return decode(type, payload, len, out, pool, err);
}

void mcs_msg_recycle(struct mcs_msg *m, struct mcs_wire_pool *pool)
{
    if (pool && m->type == MCS_MSG_TILE_RESULT && m->u.tile_result.stats.acc) {
        mcs_stats_fini(&pool->stats);
        pool->stats = m->u.tile_result.stats; /* ownership moves back; m is zeroed below */
        memset(&m->u.tile_result.stats, 0, sizeof(m->u.tile_result.stats));
    }
    mcs_msg_free(m);
}

void mcs_wire_pool_fini(struct mcs_wire_pool *pool)
{
    mcs_stats_fini(&pool->stats);
    free(pool->bytes);
    free(pool->counts);
    ZSTD_freeDCtx(pool->zstd);
    memset(pool, 0, sizeof(*pool));
}

void mcs_msg_free(struct mcs_msg *m)
{
    switch (m->type) {
    case MCS_MSG_JOB_LIST_REPLY:
        free(m->u.job_list_reply.jobs);
        break;
    case MCS_MSG_WORK_LEASE:
        free(m->u.work_lease.first);
        free(m->u.work_lease.count);
        break;
    case MCS_MSG_TILE_RESULT:
        mcs_stats_fini(&m->u.tile_result.stats);
        break;
    default:
        break;
    }
    memset(m, 0, sizeof(*m));
}
