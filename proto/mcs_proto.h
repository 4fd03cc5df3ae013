/*
 * mcs_proto: the MCSP wire protocol, version 1 (proto/PROTOCOL.md is the specification; this
 * header holds its numbers). Every frame is a fixed 24-byte little-endian header followed by
 * payload_len bytes of payload:
 *
 *   0 magic u32 'MCSP' | 4 version u16 | 6 type u16 | 8 request_id u32 (echoed in reply)
 *   12 status u16 (0 in requests) | 14 flags u16 | 16 payload_len u32 | 20 payload_check u32
 *   (low 32 bits of XXH3-64 of the payload; 0 for an empty payload)
 *
 * Numbers here are append-only: a type, flag, role, codec or option number, once given, is never
 * reused or renumbered. Reserved bits and fields must be zero; a receiver rejects them otherwise
 * (MCS_ERR_PROTO_MALFORMED), so that a later version can give them a meaning. Error codes are
 * the mcs_result codes of lib/mcs_result.h (2xx are protocol errors). The encoders and decoders
 * are in lib/mcs_wire.h.
 */
#ifndef MCS_PROTO_H
#define MCS_PROTO_H

#include <stdint.h>

/* Header ------------------------------------------------------------------------------------ */

#define MCS_PROTO_MAGIC 0x5053434Du /* the bytes 'M' 'C' 'S' 'P' read as a little-endian u32 */
#define MCS_PROTO_VERSION 1u        /* the only version this build speaks */
#define MCS_PROTO_HEADER_SIZE 24u   /* bytes before the payload */

/* Byte offsets of the header fields (PROTOCOL.md §2). */
#define MCS_PROTO_OFF_MAGIC 0u
#define MCS_PROTO_OFF_VERSION 4u
#define MCS_PROTO_OFF_TYPE 6u
#define MCS_PROTO_OFF_REQUEST_ID 8u
#define MCS_PROTO_OFF_STATUS 12u
#define MCS_PROTO_OFF_FLAGS 14u
#define MCS_PROTO_OFF_PAYLOAD_LEN 16u
#define MCS_PROTO_OFF_PAYLOAD_CHECK 20u

_Static_assert(MCS_PROTO_HEADER_SIZE == 24, "MCSP header is 24 bytes");
_Static_assert(MCS_PROTO_OFF_PAYLOAD_CHECK + 4 == MCS_PROTO_HEADER_SIZE, "header offsets");

/** A decoded header (host byte order). Never overlaid on a buffer: see mcs_wire.h. */
struct mcs_proto_header {
    uint32_t magic;         /* MCS_PROTO_MAGIC */
    uint16_t version;       /* MCS_PROTO_VERSION */
    uint16_t type;          /* enum mcs_proto_type */
    uint32_t request_id;    /* chosen by the requester; a reply echoes it */
    uint16_t status;        /* mcs_result code of a reply (0 = success); 0 in requests */
    uint16_t flags;         /* MCS_PROTO_FLAG_*; bits outside MCS_PROTO_FLAGS_KNOWN must be 0 */
    uint32_t payload_len;   /* bytes after the header */
    uint32_t payload_check; /* low 32 bits of XXH3_64bits(payload); 0 when payload_len == 0 */
};

/* Flags: none are defined in version 1; every bit is reserved. */
#define MCS_PROTO_FLAGS_KNOWN 0x0000u

/* Message types (PROTOCOL.md §4). Append-only. ------------------------------------------- */

enum mcs_proto_type {
    MCS_MSG_HELLO = 1,            /* peer -> daemon: first frame of every connection */
    MCS_MSG_WELCOME = 2,          /* daemon -> peer: handshake accepted */
    MCS_MSG_ERROR = 3,            /* either way: typed error (status = code), answers any request */
    MCS_MSG_PING = 4,             /* either way: liveness probe */
    MCS_MSG_PONG = 5,             /* the answer to PING, nonce echoed */
    MCS_MSG_BYE = 6,              /* either way: orderly close with a reason; no reply */
    MCS_MSG_JOB_SUBMIT = 10,      /* client -> daemon: a new job */
    MCS_MSG_JOB_ACCEPTED = 11,    /* daemon -> client: its job id */
    MCS_MSG_JOB_STATUS = 12,      /* client -> daemon: ask for one job */
    MCS_MSG_JOB_INFO = 13,        /* daemon -> client: one job's state (JOB_STATUS, JOB_CANCEL) */
    MCS_MSG_JOB_CANCEL = 14,      /* client -> daemon: stop a job */
    MCS_MSG_JOB_LIST = 15,        /* client -> daemon: list jobs */
    MCS_MSG_JOB_LIST_REPLY = 16,  /* daemon -> client: one record per job */
    MCS_MSG_WORK_REQUEST = 20,    /* worker -> daemon: lease me up to `want` tiles */
    MCS_MSG_WORK_LEASE = 21,      /* daemon -> worker: one tile to render */
    MCS_MSG_WORK_NONE = 22,       /* daemon -> worker: nothing now, ask again after retry_after */
    MCS_MSG_LEASE_RENEW = 23,     /* worker -> daemon: extend a lease */
    MCS_MSG_LEASE_RENEWED = 24,   /* daemon -> worker: its new deadline */
    MCS_MSG_TILE_RESULT = 25,     /* worker -> daemon: the accumulators of a lease's samples */
    MCS_MSG_TILE_ACK = 26,        /* daemon -> worker: merged, duplicate or stale */
    MCS_MSG_RESULT_FETCH = 30,    /* client -> daemon: one chunk of an output file */
    MCS_MSG_RESULT_DATA = 31,     /* daemon -> client: that chunk */
    MCS_MSG_HEALTH = 32,          /* anyone -> daemon: liveness and load */
    MCS_MSG_HEALTH_REPLY = 33,    /* daemon: a JSON object (PROTOCOL.md §4.9) */
    MCS_MSG_STATUS = 34,          /* anyone -> daemon: full daemon status */
    MCS_MSG_STATUS_REPLY = 35,    /* daemon: a JSON object (PROTOCOL.md §4.9) */
    MCS_MSG_LEASE_RELEASE = 36,   /* worker -> daemon: hand back a lease not started (stopping) */
    MCS_MSG_LEASE_RELEASED = 37,  /* daemon -> worker: the lease is ended, its tile re-queued */
    MCS_MSG_TYPE_END              /* one past the largest number; not a type */
};

/* Limits (PROTOCOL.md §3). A decoder checks each before allocating anything. -------------- */

#define MCS_PROTO_MAX_PAYLOAD (64u << 20)   /* hard ceiling of payload_len (a peer may lower it) */
#define MCS_PROTO_MIN_PAYLOAD_LIMIT 65536u  /* smallest max_payload a peer may announce */
#define MCS_PROTO_PATH_MAX 4096u            /* bytes of a path, NUL included */
#define MCS_PROTO_NAME_MAX 64u              /* bytes of a node/variant/option key, NUL included */
#define MCS_PROTO_TEXT_MAX 512u             /* bytes of an ERROR/BYE text, NUL included */
#define MCS_PROTO_OPTION_STR_MAX 256u       /* bytes of a string option value, NUL included */
#define MCS_PROTO_MAX_OPTIONS 32u           /* entries in a JOB_SUBMIT options block */
#define MCS_PROTO_AUTH_MAX 256u             /* opaque authentication bytes in HELLO/WELCOME */
#define MCS_PROTO_HASH_PREFIX "xxh3:"       /* scene content hash: prefix + 16 lowercase hex */
#define MCS_PROTO_HASH_HEX 16u              /* hex digits after the prefix */
#define MCS_PROTO_HASH_SIZE 22u             /* "xxh3:" + 16 hex + NUL */
#define MCS_PROTO_MAX_FILM_SIDE 32768u      /* film width and height, pixels */
#define MCS_PROTO_MAX_TILE_SIDE 256u        /* tile width and height, pixels */
#define MCS_PROTO_MAX_TILE_PIXELS 16384u    /* tile width × height (128²; default tiles are 64²) */
#define MCS_PROTO_MAX_MAXDEPTH 1024u        /* path depth */
#define MCS_PROTO_MAX_WANT 64u              /* leases one WORK_REQUEST may ask for */
#define MCS_PROTO_MAX_JOBS_LIST 4096u       /* records in one JOB_LIST_REPLY */
#define MCS_PROTO_MAX_CHUNK (4u << 20)      /* bytes of one RESULT_DATA chunk */
#define MCS_PROTO_MAX_JSON (1u << 20)       /* bytes of a HEALTH/STATUS reply */
#define MCS_PROTO_MAX_LAYOUT_BYTES 512u     /* bytes of an encoded layout block */

/* Handshake (PROTOCOL.md §4.1) ------------------------------------------------------------ */

enum mcs_proto_role {
    MCS_ROLE_WORKER = 1, /* leases tiles, sends results */
    MCS_ROLE_CLIENT = 2, /* submits, queries and fetches jobs */
};

/* Capability bits (HELLO and WELCOME; the session uses the intersection). */
#define MCS_CAP_ZSTD (1u << 0)     /* understands MCS_CODEC_SHUFFLE_ZSTD blocks */
#define MCS_CAP_PREFETCH (1u << 1) /* worker keeps more than one lease in hand */
#define MCS_CAPS_KNOWN (MCS_CAP_ZSTD | MCS_CAP_PREFETCH)

enum mcs_proto_auth {
    MCS_AUTH_NONE = 0, /* no authentication (loopback and Unix sockets only) */
};

/* Jobs ------------------------------------------------------------------------------------ */

enum mcs_proto_stop {
    MCS_STOP_SPP = 1,       /* stop at a total mean samples per pixel (u64) */
    MCS_STOP_WALL = 2,      /* stop after wall seconds (f64 > 0) */
    MCS_STOP_THRESHOLD = 3, /* stop when the estimated relMSE of the noisy mean < T (f64 > 0) */
};

enum mcs_proto_option_type {
    MCS_OPT_U64 = 1,
    MCS_OPT_F64 = 2,
    MCS_OPT_STRING = 3,
    MCS_OPT_BOOL = 4,
};

enum mcs_proto_job_state {
    MCS_JOB_QUEUED = 1,
    MCS_JOB_RUNNING = 2,
    MCS_JOB_DONE = 3,
    MCS_JOB_CANCELLED = 4,
    MCS_JOB_FAILED = 5,
};

/* Tiles ----------------------------------------------------------------------------------- */

/** How a numeric block is stored (PROTOCOL.md §5). */
enum mcs_proto_codec {
    MCS_CODEC_RAW = 0,           /* nelem little-endian elements */
    MCS_CODEC_UNIFORM = 1,       /* one element, repeated nelem times */
    MCS_CODEC_SHUFFLE_ZSTD = 2,  /* byte shuffle by element size, then one zstd frame */
};

enum mcs_proto_ack {
    MCS_ACK_MERGED = 0,    /* first result of this (job, iteration, tile): merged */
    MCS_ACK_DUPLICATE = 1, /* the tile was already merged from another lease: dropped */
    MCS_ACK_STALE = 2,     /* the lease expired or its iteration is over: dropped */
};

enum mcs_proto_file {
    MCS_FILE_RESULT_EXR = 0,  /* the result EXR */
    MCS_FILE_STATS_EXR = 1,   /* the final statistics EXR */
    MCS_FILE_CONVERGENCE = 2, /* convergence.csv */
    MCS_FILE_PREVIEW_PNG = 3, /* preview.png: the denoised image, tone-mapped sRGB */
    MCS_FILE_SPP_PNG = 4,     /* spp.png: samples per pixel as a heat map with its scale */
    MCS_FILE_END
};

#endif
