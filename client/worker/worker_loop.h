/*
 * worker_loop: the lease loop of mcstat-worker — one I/O thread beside one render thread.
 *
 * The I/O thread owns the connection: it connects (exponential backoff with jitter while the
 * daemon is away), keeps WORKER_PREFETCH leases in hand (one rendering, the next waiting) by
 * asking for one lease at a time, sends finished tiles and waits for their TILE_ACK, renews
 * every lease at half its deadline, PINGs when it has been silent for the daemon's heartbeat,
 * and honours WORK_NONE's retry-after (bounded by WORKER_RETRY_MAX_MS). The render thread
 * takes leases in arrival order, loads the job's scene once (worker_cache.h: verified by its
 * content hash), renders exactly the leased per-pixel ranges on all render threads
 * (render_rect) and hands the TILE_RESULT back.
 *
 * Leases live in a small table of slots, FREE → QUEUED → RENDERING → DONE → SENT → FREE, under
 * one mutex. A lost connection drops every lease of that connection (the daemon has released
 * them and leases them again), including the one being rendered: its result is discarded.
 *
 * BYE from the daemon means it is going away (it stops leasing, checkpoints and exits; a
 * restarted daemon resumes its jobs), so the worker reconnects with backoff and carries on.
 * A stop request (SIGTERM, SIGINT) stops asking for leases, hands the ones waiting back
 * (LEASE_RELEASE: the daemon re-queues their tiles at once), finishes and sends the one being
 * rendered, waits for its TILE_ACK (at most WORKER_DRAIN_MS), says
 * BYE and returns.
 */
#ifndef MCS_WORKER_LOOP_H
#define MCS_WORKER_LOOP_H

#include <signal.h>
#include <stdint.h>

#include "worker_conn.h"

#define WORKER_PREFETCH        2     /* leases in hand: one rendering, one waiting */
#define WORKER_RETRY_MIN_MS    10    /* shortest wait honoured after WORK_NONE */
#define WORKER_RETRY_MAX_MS    5000  /* longest wait honoured after WORK_NONE */
#define WORKER_BACKOFF_MIN_MS  100   /* first reconnect delay */
#define WORKER_BACKOFF_MAX_MS  10000 /* reconnect delays double up to this */
#define WORKER_DRAIN_MS        30000 /* on stop: wait this long for the last TILE_ACK */
#define WORKER_HANDSHAKE_MS    10000 /* WELCOME must arrive within this */

struct worker_options {
    struct worker_addr addr; /* the daemon */
    uint32_t threads;        /* render threads, ≥ 1 */
    const char *node;        /* name sent in HELLO (borrowed) */
};

/**
 * Serve the daemon until *stop becomes nonzero (set by a signal handler, which also writes a
 * byte to wake_wr). wake_rd/wake_wr are the two ends of a non-blocking pipe that wakes the I/O
 * thread. Returns 0 after a clean stop, 1 when the worker could not run (a thread did not
 * start; logged).
 */
int worker_run(const struct worker_options *o, volatile sig_atomic_t *stop, int wake_rd,
               int wake_wr);

#endif
