/*
 * server: libuv listeners (TCP on loopback, Unix socket mode 0600), connections, framing,
 * buffer caps, backpressure and timeouts.
 *
 * A connection reads into one receive buffer capped at header + max_payload bytes; the
 * framer (mcs_wire_frame_scan) cuts verified frames out of it and conn_dispatch handles each.
 * Writes are queued; when a connection's queue passes write_queue_cap its reading stops until
 * the queue drains below half of it. A connection that has not sent HELLO within
 * handshake_timeout_ms, that stays silent for idle_timeout_ms, or that leaves a frame
 * incomplete for handshake_timeout_ms (a slow sender) is closed. A framing error (bad magic,
 * version, checksum, length) is fatal to the stream: typed ERROR (except for a bad magic:
 * the peer does not speak MCSP), then close.
 */
#ifndef SERVER_H
#define SERVER_H

#include "mcs_wire.h"
#include "mcstatd.h"

enum conn_state { CONN_HANDSHAKE = 0, CONN_READY, CONN_CLOSING };

struct ingest;

struct conn {
    struct mcstatd *d;
    union {
        uv_handle_t handle;
        uv_stream_t stream;
        uv_tcp_t tcp;
        uv_pipe_t pipe;
    } h;
    uint64_t id;
    enum conn_state state;
    uint8_t role;               /* enum mcs_proto_role after HELLO */
    bool local;                 /* Unix socket or loopback peer (compress_local applies) */
    struct mcs_buf in;          /* received, not yet consumed */
    size_t queued;              /* bytes written but not yet flushed */
    bool reading;               /* uv_read_start in force */
    bool closed;                /* uv_close called */
    double opened_ms, last_rx_ms, partial_since_ms;
    struct conn *prev, *next;
    /* Tile results of this connection in arrival order (decode_on_pool): each gets its reply
     * when it and every one before it is finished, so replies keep request order. While the
     * list is not empty, frames other than TILE_RESULT wait in `in`, reading paused. */
    struct ingest *ingest_head, *ingest_tail;
    uint32_t ingest_count;      /* entries in the list */
    bool ingest_paused;         /* reading stopped until the list drains */
    bool free_when_drained;     /* closed while ingests ran: the last one frees it */
};

/** Open the configured listeners; MCS_ERR_CONFIG for a non-loopback address (err says). */
mcs_result server_listen(struct mcstatd *d, char err[MCS_ERR_LEN]);

/** Close the listeners (no new connections). */
void server_stop_listening(struct mcstatd *d);

/** Encode and queue one message; on failure the connection is closed. */
mcs_result server_send(struct conn *c, uint32_t request_id, uint16_t status,
                       const struct mcs_msg *m);

/** Queue ERROR(code, text) (status = code). */
void server_send_error(struct conn *c, uint32_t request_id, mcs_result code, const char *fmt, ...)
    MCS_RESULT_PRINTF(4, 5);

/** Close once everything queued has been written (no more reading). */
void server_close_after_flush(struct conn *c);

/** Close now (pending writes are dropped). */
void server_close(struct conn *c);

/** The timeout sweep of connections (called by the daemon's timer). */
void server_sweep(struct mcstatd *d, double now_ms);

/** Handle one verified frame (conn.c). */
void conn_dispatch(struct conn *c, const struct mcs_proto_header *h, const uint8_t *payload);

/** Dispatch what waited in c's buffer and read again (after its ingests drained). */
void server_resume(struct conn *c);

/** Free a closed connection's memory (on_close, or the last of its ingests). */
void server_free(struct conn *c);

#endif
