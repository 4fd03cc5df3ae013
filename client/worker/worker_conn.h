/*
 * worker_conn: one MCSP connection of mcstat-worker to mcstatd (proto/mcs_proto.h).
 *
 * Blocking stream sockets (TCP to HOST:PORT, or a Unix-domain socket), framed with
 * mcs_wire_frame_scan. Sends are whole frames written in full (MSG_NOSIGNAL: a vanished daemon
 * is an error, not SIGPIPE); receives are non-blocking reads after poll(2) said the socket is
 * readable, so one thread can wait on the socket and a wake-up descriptor at once. The
 * receive buffer is capped at one header plus the payload limit announced in HELLO, the send
 * buffer at one header plus the daemon's max_payload from WELCOME.
 *
 * Thread-safety: a connection belongs to one thread (the worker's I/O thread).
 */
#ifndef MCS_WORKER_CONN_H
#define MCS_WORKER_CONN_H

#include <stdbool.h>
#include <stdint.h>

#include "mcs_result.h"
#include "mcs_wire.h"

#define WORKER_CONN_HOST_MAX 256 /* bytes of a host name, NUL included */
#define WORKER_CONN_PATH_MAX 108 /* bytes of a Unix socket path, NUL included (sun_path) */

/** Where the daemon listens: "HOST:PORT" ("[::1]:PORT" for IPv6) or "unix:PATH". */
struct worker_addr {
    bool is_unix;
    char host[WORKER_CONN_HOST_MAX]; /* TCP host, as given */
    char port[WORKER_CONN_HOST_MAX]; /* TCP port, decimal */
    char path[WORKER_CONN_PATH_MAX]; /* Unix socket path */
};

/**
 * Parse an address. MCS_ERR_INVALID_ARGUMENT (err says why: no port, port out of 1..65535,
 * empty host, path too long for a Unix socket).
 */
mcs_result worker_addr_parse(const char *spec, struct worker_addr *out, char err[MCS_ERR_LEN]);

/** An open connection after the handshake; WORKER_CONN_CLOSED when there is none. */
struct worker_conn {
    int fd;                   /* -1 when closed */
    uint32_t next_id;         /* last request id used */
    struct mcs_buf in;        /* received bytes not yet consumed */
    struct mcs_buf out;       /* scratch for one encoded frame */
    uint32_t heartbeat_ms;    /* WELCOME: send something at least this often */
    uint32_t max_payload;     /* WELCOME: the daemon's payload limit */
    uint64_t session_id;      /* WELCOME, for logs */
    uint32_t capabilities;    /* WELCOME: the session's (without MCS_CAP_ZSTD: send raw blocks) */
};

#define WORKER_CONN_CLOSED {.fd = -1}

/**
 * Connect and handshake: HELLO (role worker, version 1, capabilities zstd and prefetch,
 * `threads`, node name) and wait at most timeout_ms for WELCOME. On failure the connection is
 * closed and err says why: MCS_ERR_IO (connect, send, receive, timeout, closed),
 * MCS_ERR_PROTO_* (a framing or decode error, or an ERROR reply: its code).
 */
mcs_result worker_conn_open(struct worker_conn *c, const struct worker_addr *a, uint32_t threads,
                            const char *node, int timeout_ms, char err[MCS_ERR_LEN]);

/** Close the socket and free the buffers; safe on a WORKER_CONN_CLOSED connection and twice. */
void worker_conn_close(struct worker_conn *c);

/**
 * Encode m (request id = ++next_id, returned in *request_id when not NULL) and write the whole
 * frame. MCS_ERR_IO when the write fails (the daemon went away); encode errors as
 * mcs_wire_encode.
 */
mcs_result worker_conn_send(struct worker_conn *c, const struct mcs_msg *m, uint32_t *request_id,
                            char err[MCS_ERR_LEN]);

/**
 * Wait at most timeout_ms for the socket or wake_fd (may be -1) to become readable; reads what
 * the socket has. *woken is set when wake_fd is readable (its bytes are drained).
 * MCS_ERR_IO when the daemon closed the connection or a read failed.
 */
mcs_result worker_conn_wait(struct worker_conn *c, int wake_fd, int timeout_ms, bool *woken,
                            char err[MCS_ERR_LEN]);

/**
 * Cut the next whole frame out of the received bytes and decode it into *m (the caller
 * mcs_msg_free's it). *got is false when no whole frame is there yet. A framing or decode
 * error is fatal to the connection (MCS_ERR_PROTO_*, err says why). Replies that point into
 * their payload (JSON, RESULT_DATA) are never requested by a worker and are refused.
 */
mcs_result worker_conn_next(struct worker_conn *c, struct mcs_proto_header *h, struct mcs_msg *m,
                            bool *got, char err[MCS_ERR_LEN]);

#endif
