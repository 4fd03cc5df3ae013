/*
 * mcs_wire: encoders and decoders of MCSP frames (proto/mcs_proto.h, proto/PROTOCOL.md).
 *
 * Four parts:
 *   little-endian loads and stores   the only way bytes become numbers (no struct overlays);
 *   struct mcs_buf                   a growable output buffer with a hard cap fixed at init;
 *   the framer                       mcs_wire_frame_scan: given the bytes received so far, says
 *                                    "need more", "one verified frame of N bytes", or an error,
 *                                    without copying;
 *   messages                         struct mcs_msg (a tagged union of every message type),
 *                                    mcs_wire_encode (one whole frame appended to a buffer) and
 *                                    mcs_wire_decode (from a verified payload).
 *
 * Decoders read only inside (payload, payload_len), check every length and count against its
 * limit before allocating, reject reserved bits and fields that are not zero, and fail with a
 * typed MCS_ERR_PROTO_* code and a reason in err[MCS_ERR_LEN]. A failed decode leaves nothing
 * allocated. Values that are well-formed but meaningless to the daemon (NaN in a tile plane, a
 * tile outside the film, counts that differ from the lease) are the receiver's to validate; a
 * decoder only guarantees that sizes agree with the rectangle and the layout it carries.
 *
 * Thread-safety: every function works on its arguments only (zstd contexts are per call).
 */
#ifndef MCS_WIRE_H
#define MCS_WIRE_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "mcs_layout.h"
#include "mcs_proto.h"
#include "mcs_result.h"
#include "mcs_stats.h"

/* Little-endian loads and stores ---------------------------------------------------------- */

static inline uint16_t mcs_load_le16(const uint8_t *p)
{
    return (uint16_t)(p[0] | (uint16_t)p[1] << 8);
}

static inline uint32_t mcs_load_le32(const uint8_t *p)
{
    return (uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24;
}

static inline uint64_t mcs_load_le64(const uint8_t *p)
{
    return (uint64_t)mcs_load_le32(p) | (uint64_t)mcs_load_le32(p + 4) << 32;
}

static inline void mcs_store_le16(uint8_t *p, uint16_t v)
{
    p[0] = (uint8_t)v;
    p[1] = (uint8_t)(v >> 8);
}

static inline void mcs_store_le32(uint8_t *p, uint32_t v)
{
    p[0] = (uint8_t)v;
    p[1] = (uint8_t)(v >> 8);
    p[2] = (uint8_t)(v >> 16);
    p[3] = (uint8_t)(v >> 24);
}

static inline void mcs_store_le64(uint8_t *p, uint64_t v)
{
    mcs_store_le32(p, (uint32_t)v);
    mcs_store_le32(p + 4, (uint32_t)(v >> 32));
}

/* Output buffer --------------------------------------------------------------------------- */

/** A byte buffer that grows up to `max` bytes and no further. Zero it or mcs_buf_init it. */
struct mcs_buf {
    uint8_t *data; /* owned; NULL until the first write */
    size_t len;    /* bytes written */
    size_t cap;    /* bytes allocated */
    size_t max;    /* hard cap on len: growing past it fails with MCS_ERR_TOO_BIG */
};

/** An empty buffer that may grow to max bytes (no allocation yet). */
void mcs_buf_init(struct mcs_buf *b, size_t max);

/** Free the bytes and zero *b. Safe on a zeroed buffer and twice. */
void mcs_buf_fini(struct mcs_buf *b);

/**
 * Make room for `extra` more bytes after len. MCS_ERR_TOO_BIG when len + extra > max (the buffer
 * is unchanged); MCS_ERR_OUT_OF_MEMORY.
 */
mcs_result mcs_buf_reserve(struct mcs_buf *b, size_t extra);

/** Append n bytes (reserve + copy); errors as mcs_buf_reserve. */
mcs_result mcs_buf_append(struct mcs_buf *b, const void *src, size_t n);

/** Drop the first n ≤ len bytes (a consumed frame), moving the rest to the front. */
void mcs_buf_consume(struct mcs_buf *b, size_t n);

/* Header and framer ----------------------------------------------------------------------- */

/** Store *h into the 24 bytes at out, field by field. */
void mcs_wire_header_store(uint8_t out[MCS_PROTO_HEADER_SIZE], const struct mcs_proto_header *h);

/** Load the 24 bytes at in into *h, without checking anything. */
void mcs_wire_header_load(const uint8_t in[MCS_PROTO_HEADER_SIZE], struct mcs_proto_header *h);

/** Low 32 bits of XXH3_64bits(p, n); 0 when n == 0. */
uint32_t mcs_wire_checksum(const void *p, size_t n);

/**
 * Look at the first `len` bytes received on a stream (buf may be NULL when len is 0).
 * Checks, as soon as enough bytes are present and in this order: magic (MCS_ERR_PROTO_MAGIC,
 * checked on a partial magic too, so a wrong first byte fails at once), version
 * (MCS_ERR_PROTO_VERSION), reserved flags (MCS_ERR_PROTO_MALFORMED), a nonzero checksum of an
 * empty payload (MCS_ERR_PROTO_MALFORMED), payload_len ≤ max_payload (MCS_ERR_PROTO_OVERSIZE;
 * max_payload is clamped to MCS_PROTO_MAX_PAYLOAD), then, once the whole payload is present, the
 * checksum (MCS_ERR_PROTO_CHECKSUM).
 * MCS_OK with *frame_len == 0: need more bytes (*hdr is filled once 24 bytes are present).
 * MCS_OK with *frame_len == N > 0: the first N bytes are one verified frame; its payload is
 * buf + MCS_PROTO_HEADER_SIZE. The type is not checked: an unknown type is a frame the receiver
 * answers with ERROR MCS_ERR_PROTO_TYPE. Any error is fatal to the stream (close it).
 * err (may be NULL) gets the reason.
 */
mcs_result mcs_wire_frame_scan(const uint8_t *buf, size_t len, uint32_t max_payload,
                               struct mcs_proto_header *hdr, size_t *frame_len,
                               char err[MCS_ERR_LEN]);

/** True for a type this build can decode (enum mcs_proto_type). */
bool mcs_wire_type_known(uint16_t type);

/** "HELLO", "TILE_RESULT", ...; "UNKNOWN" for any other number. Never NULL. */
const char *mcs_wire_type_name(uint16_t type);

/* Messages -------------------------------------------------------------------------------- */

/** HELLO (peer -> daemon). */
struct mcs_msg_hello {
    uint16_t version_min, version_max;  /* protocol versions the peer speaks */
    uint8_t role;                       /* enum mcs_proto_role */
    uint8_t auth_method;                /* enum mcs_proto_auth */
    uint16_t auth_len;                  /* ≤ MCS_PROTO_AUTH_MAX; 0 for MCS_AUTH_NONE */
    uint8_t auth[MCS_PROTO_AUTH_MAX];   /* opaque bytes of the auth method */
    uint32_t capabilities;              /* MCS_CAP_* (unknown bits are ignored, not rejected) */
    uint32_t max_payload;               /* largest payload the peer accepts */
    uint32_t threads;                   /* render threads (workers; 0 for clients) */
    char node[MCS_PROTO_NAME_MAX];      /* host or program name, for logs */
};

/** WELCOME (daemon -> peer). */
struct mcs_msg_welcome {
    uint16_t version;                   /* the version of this session */
    uint8_t auth_method;                /* method accepted (MCS_AUTH_NONE) */
    uint16_t auth_len;                  /* ≤ MCS_PROTO_AUTH_MAX */
    uint8_t auth[MCS_PROTO_AUTH_MAX];   /* opaque (a later challenge-response) */
    uint32_t capabilities;              /* intersection in force */
    uint32_t max_payload;               /* largest payload the daemon accepts */
    uint32_t heartbeat_ms;              /* PING the daemon at least this often when idle */
    uint32_t idle_timeout_ms;           /* the daemon closes a silent connection after this */
    uint64_t session_id;                /* for logs */
    char node[MCS_PROTO_NAME_MAX];      /* daemon name */
};

/** ERROR and BYE: a code (mcs_result) and a human-readable text. */
struct mcs_msg_error {
    uint32_t code;                      /* mcs_result; an ERROR's header status is the same */
    char text[MCS_PROTO_TEXT_MAX];
};

/** PING / PONG. */
struct mcs_msg_ping {
    uint64_t nonce; /* echoed by PONG */
};

/** One typed key/value of a JOB_SUBMIT options block. */
struct mcs_msg_option {
    uint8_t type;                       /* enum mcs_proto_option_type */
    char key[MCS_PROTO_NAME_MAX];       /* nonempty; keys of one block are distinct */
    uint64_t u64;                       /* MCS_OPT_U64 */
    double f64;                         /* MCS_OPT_F64 */
    bool b;                             /* MCS_OPT_BOOL */
    char str[MCS_PROTO_OPTION_STR_MAX]; /* MCS_OPT_STRING */
};

/** Stop condition of a job. */
struct mcs_msg_stop {
    uint8_t kind;  /* enum mcs_proto_stop */
    uint64_t spp;  /* MCS_STOP_SPP: total mean spp ≥ 1 */
    double value;  /* MCS_STOP_WALL seconds or MCS_STOP_THRESHOLD T; finite, > 0 */
};

/** JOB_SUBMIT (client -> daemon). */
struct mcs_msg_job_submit {
    char scene_path[MCS_PROTO_PATH_MAX];     /* as the workers will open it */
    char scene_hash[MCS_PROTO_HASH_SIZE];    /* "xxh3:" + 16 lowercase hex */
    uint32_t width, height;                  /* film, 1..MCS_PROTO_MAX_FILM_SIDE */
    uint32_t maxdepth;                       /* ≤ MCS_PROTO_MAX_MAXDEPTH */
    double film_scale;                       /* finite, > 0 */
    uint64_t seed;
    char variant[MCS_PROTO_NAME_MAX];        /* variant name (DESIGN.md), nonempty */
    struct mcs_msg_stop stop;
    char reference_path[MCS_PROTO_PATH_MAX]; /* "" for none */
    uint32_t noptions;                       /* ≤ MCS_PROTO_MAX_OPTIONS */
    struct mcs_msg_option options[MCS_PROTO_MAX_OPTIONS];
};

/** JOB_ACCEPTED, JOB_STATUS, JOB_CANCEL: one job id. */
struct mcs_msg_job_ref {
    uint64_t job_id;
};

/** JOB_INFO and one record of JOB_LIST_REPLY. */
struct mcs_msg_job_info {
    uint64_t job_id;
    uint8_t state;                      /* enum mcs_proto_job_state */
    char variant[MCS_PROTO_NAME_MAX];
    uint32_t width, height;
    uint32_t iteration;                 /* iterations finished */
    double mean_spp;                    /* samples per pixel so far, mean over the film */
    double elapsed_s;                   /* wall seconds since the job started */
    double relmse_estimate;             /* estimated relMSE of the noisy mean (NaN: none yet) */
};

/** JOB_LIST (request): nothing but a cap. */
struct mcs_msg_job_list {
    uint32_t max_jobs; /* ≤ MCS_PROTO_MAX_JOBS_LIST; 0 means the limit */
};

/** JOB_LIST_REPLY: njobs records (owned after decode; borrowed by encode). */
struct mcs_msg_job_list_reply {
    uint32_t njobs;                 /* ≤ MCS_PROTO_MAX_JOBS_LIST */
    struct mcs_msg_job_info *jobs;  /* [njobs] */
};

/** WORK_REQUEST (worker -> daemon). */
struct mcs_msg_work_request {
    uint32_t want; /* 1..MCS_PROTO_MAX_WANT leases */
};

/** WORK_NONE (daemon -> worker). */
struct mcs_msg_work_none {
    uint32_t retry_after_ms; /* ask again after this */
};

/** A tile rectangle inside the film. */
struct mcs_msg_rect {
    uint32_t x, y, w, h; /* w, h ≥ 1, ≤ MCS_PROTO_MAX_TILE_SIDE, w·h ≤ MCS_PROTO_MAX_TILE_PIXELS */
};

/**
 * WORK_LEASE (daemon -> worker). Pixel i = y·w + x of the tile renders samples
 * [first[i], first[i] + count[i]) of its sequence. first/count are owned after decode (freed by
 * mcs_msg_free), borrowed by encode.
 */
struct mcs_msg_work_lease {
    uint64_t job_id, lease_id;
    char scene_path[MCS_PROTO_PATH_MAX];
    char scene_hash[MCS_PROTO_HASH_SIZE];
    uint32_t width, height;                   /* film */
    uint64_t seed;
    uint32_t maxdepth;
    double film_scale;
    struct mcs_layout layout;                 /* finished */
    uint32_t iteration;
    struct mcs_msg_rect tile;                 /* decode checks it lies inside the film */
    uint32_t deadline_ms;                     /* the lease expires this long after it was sent */
    uint32_t *first;                          /* [tile.w·tile.h] */
    uint32_t *count;                          /* [tile.w·tile.h] */
};

/** LEASE_RENEW (worker -> daemon). */
struct mcs_msg_lease_renew {
    uint64_t job_id, lease_id;
};

/**
 * LEASE_RELEASE (worker -> daemon) and LEASE_RELEASED (daemon -> worker): the same body as
 * LEASE_RENEW. Decode rejects a zero job or lease id (the daemon numbers both from 1).
 */
struct mcs_msg_lease_release {
    uint64_t job_id, lease_id;
};

/** LEASE_RENEWED (daemon -> worker). */
struct mcs_msg_lease_renewed {
    uint64_t job_id, lease_id;
    uint32_t deadline_ms; /* from now */
};

/**
 * TILE_RESULT (worker -> daemon). `stats` holds the tile's accumulators (stats.width ==
 * tile.w, stats.height == tile.h; its layout is the lease's). Encode borrows it; counts above
 * UINT32_MAX fail with MCS_ERR_PROTO_OVERSIZE. Decode initialises it (mcs_stats_init: the
 * layout, w×h, the counts, the records and the rejected counters), ready for a validating
 * merge; mcs_msg_free frees it.
 */
struct mcs_msg_tile_result {
    uint64_t job_id, lease_id;
    uint32_t iteration;
    struct mcs_msg_rect tile;
    struct mcs_stats stats;
    bool raw_blocks; /* encoder only: no MCS_CODEC_SHUFFLE_ZSTD blocks (a peer without
                        MCS_CAP_ZSTD, or a link where compression costs more than it saves) */
};

/** TILE_ACK (daemon -> worker). */
struct mcs_msg_tile_ack {
    uint64_t job_id, lease_id;
    uint32_t iteration;
    uint8_t outcome; /* enum mcs_proto_ack */
};

/** RESULT_FETCH (client -> daemon). */
struct mcs_msg_result_fetch {
    uint64_t job_id;
    uint8_t file;     /* enum mcs_proto_file */
    uint64_t offset;  /* first byte wanted */
    uint32_t max_len; /* 1..MCS_PROTO_MAX_CHUNK */
};

/**
 * RESULT_DATA (daemon -> client): bytes [offset, offset + len) of a file of `total` bytes.
 * After decode, data points INTO the decoded payload (valid while the payload is); encode
 * borrows it.
 */
struct mcs_msg_result_data {
    uint64_t job_id;
    uint8_t file;
    uint64_t offset, total;  /* offset + len ≤ total */
    uint32_t len;            /* ≤ MCS_PROTO_MAX_CHUNK */
    const uint8_t *data;
};

/** STATUS (request): which job, 0 for the whole daemon. HEALTH has an empty payload. */
struct mcs_msg_status {
    uint64_t job_id;
};

/**
 * HEALTH_REPLY, STATUS_REPLY: the whole payload is UTF-8 JSON text (no NUL, ≤ MCS_PROTO_MAX_JSON
 * bytes). After decode, json points INTO the payload (not NUL-terminated); encode borrows it.
 */
struct mcs_msg_json {
    uint32_t len;
    const char *json;
};

/** Any message: `type` says which member is valid (HELLO -> hello, ...). */
struct mcs_msg {
    uint16_t type; /* enum mcs_proto_type */
    union {
        struct mcs_msg_hello hello;                 /* HELLO */
        struct mcs_msg_welcome welcome;             /* WELCOME */
        struct mcs_msg_error error;                 /* ERROR, BYE */
        struct mcs_msg_ping ping;                   /* PING, PONG */
        struct mcs_msg_job_submit job_submit;       /* JOB_SUBMIT */
        struct mcs_msg_job_ref job_ref;             /* JOB_ACCEPTED, JOB_STATUS, JOB_CANCEL */
        struct mcs_msg_job_info job_info;           /* JOB_INFO */
        struct mcs_msg_job_list job_list;           /* JOB_LIST */
        struct mcs_msg_job_list_reply job_list_reply; /* JOB_LIST_REPLY */
        struct mcs_msg_work_request work_request;   /* WORK_REQUEST */
        struct mcs_msg_work_lease work_lease;       /* WORK_LEASE */
        struct mcs_msg_work_none work_none;         /* WORK_NONE */
        struct mcs_msg_lease_renew lease_renew;     /* LEASE_RENEW */
        struct mcs_msg_lease_renewed lease_renewed; /* LEASE_RENEWED */
        struct mcs_msg_lease_release lease_release; /* LEASE_RELEASE, LEASE_RELEASED */
        struct mcs_msg_tile_result tile_result;     /* TILE_RESULT */
        struct mcs_msg_tile_ack tile_ack;           /* TILE_ACK */
        struct mcs_msg_result_fetch result_fetch;   /* RESULT_FETCH */
        struct mcs_msg_result_data result_data;     /* RESULT_DATA */
        struct mcs_msg_status status;               /* STATUS (HEALTH: no member) */
        struct mcs_msg_json json;                   /* HEALTH_REPLY, STATUS_REPLY */
    } u;
};

/**
 * Append one whole frame (header + payload) of message m to out: version MCS_PROTO_VERSION,
 * the given request id and status, flags 0, the payload's length and checksum. Checks m against
 * the same rules the decoder enforces (MCS_ERR_INVALID_ARGUMENT or MCS_ERR_PROTO_OVERSIZE with
 * the reason in err), so a peer never receives a frame this build would reject. On failure out
 * is restored to its length before the call (MCS_ERR_TOO_BIG when out's cap is reached).
 */
mcs_result mcs_wire_encode(struct mcs_buf *out, uint32_t request_id, uint16_t status,
                           const struct mcs_msg *m, char err[MCS_ERR_LEN]);

/**
 * Decode the payload of a verified frame of type `type` into *out (zeroed first).
 * MCS_ERR_PROTO_TYPE for a type this build does not know; MCS_ERR_PROTO_TRUNCATED when a field
 * runs past len; MCS_ERR_PROTO_MALFORMED for bytes left over, reserved bits or fields not zero,
 * bad enums, strings with NUL bytes, sizes that disagree with the rectangle or the layout;
 * MCS_ERR_PROTO_OVERSIZE for a length or count beyond its limit (checked before allocating);
 * MCS_ERR_PROTO_CODEC for a compressed block that does not decode to its exact size;
 * MCS_ERR_OUT_OF_MEMORY. On failure *out holds nothing to free. On success call mcs_msg_free
 * (harmless for types that own nothing). RESULT_DATA and the JSON replies point into payload.
 */
mcs_result mcs_wire_decode(uint16_t type, const uint8_t *payload, size_t len, struct mcs_msg *out,
                           char err[MCS_ERR_LEN]);

/** Free what a decode allocated and zero m. Safe on a zeroed message and twice. */
void mcs_msg_free(struct mcs_msg *m);

/**
 * Buffers that one decoding thread reuses from one TILE_RESULT to the next, so that a steady
 * stream of tiles of one layout and size allocates (and faults in, and zeroes) nothing: the
 * accumulators lent to the decoded message and the scratch of the count and compressed blocks.
 * Zero-initialise it; mcs_wire_pool_fini frees it. Not shared between threads.
 */
struct mcs_wire_pool {
    struct mcs_stats stats; /* idle accumulators (zeroed struct while lent or never made) */
    void *bytes;            /* block scratch: decompressed, still shuffled bytes */
    void *counts;           /* count block scratch (u32) */
    size_t bytes_cap, counts_cap; /* their sizes in bytes */
    void *zstd;                   /* ZSTD_DCtx kept between blocks (its ~200 KB workspace) */
};

/** Free everything the pool holds and zero it. Safe on a zeroed pool and twice. */
void mcs_wire_pool_fini(struct mcs_wire_pool *pool);

/**
 * mcs_wire_decode with buffers from pool: a TILE_RESULT's stats are the pool's accumulators
 * when their layout and size match the frame's (not cleared: the decoder writes every count,
 * record and rejected counter before it succeeds), else freshly allocated ones. Same errors and
 * contract as mcs_wire_decode, except that the message is released with mcs_msg_recycle.
 */
mcs_result mcs_wire_decode_pooled(uint16_t type, const uint8_t *payload, size_t len,
                                  struct mcs_msg *out, struct mcs_wire_pool *pool,
                                  char err[MCS_ERR_LEN]);

/**
 * The fixed head of a TILE_RESULT payload (rectangle, job id, lease id, iteration: PROTOCOL.md
 * §4.5) into head's fields of those names, without decoding the rest (stats untouched): the
 * daemon judges a result against its lease before it hands the decode to another thread.
 * MCS_ERR_PROTO_TRUNCATED when len is shorter than the head. The full decode checks the rest.
 */
mcs_result mcs_wire_peek_tile_result(const uint8_t *payload, size_t len,
                                     struct mcs_msg_tile_result *head, char err[MCS_ERR_LEN]);

/**
 * Release a message from mcs_wire_decode_pooled (or mcs_wire_decode): a TILE_RESULT's
 * accumulators go back to pool (replacing what it held), anything else is freed; m is zeroed.
 */
void mcs_msg_recycle(struct mcs_msg *m, struct mcs_wire_pool *pool);

#endif
