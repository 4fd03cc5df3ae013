/*
 * worker_state: the lease slots shared by the worker's I/O thread (worker_loop.c) and its
 * render thread (worker_render.c). Private to those two files.
 *
 * Every field is read and written under `lock`, except a slot's lease and result messages:
 * the lease is written by the I/O thread before the slot becomes QUEUED and read by the
 * render thread while RENDERING; the result is written by the render thread before DONE and
 * read by the I/O thread from then on. The state transition, under the lock, hands them over.
 */
#ifndef MCS_WORKER_STATE_H
#define MCS_WORKER_STATE_H

#include <pthread.h>
#include <signal.h>
#include <stdbool.h>
#include <stdint.h>

#include "mcs_wire.h"

#define WORKER_SLOTS           8    /* leases and unacknowledged results held at once */
#define WORKER_REFUSED_PAUSE_MS 1000 /* after a refused lease, wait this long before asking */

enum worker_slot_state {
    WORKER_SLOT_FREE = 0,
    WORKER_SLOT_QUEUED,    /* lease received, waiting for the render thread */
    WORKER_SLOT_RENDERING, /* the render thread owns the lease */
    WORKER_SLOT_DONE,      /* result ready to send */
    WORKER_SLOT_SENT,      /* result sent, TILE_ACK awaited */
};

struct worker_slot {
    enum worker_slot_state state;
    uint64_t seq;           /* arrival order (the render thread takes the oldest) */
    uint64_t gen;           /* connection generation the lease belongs to */
    struct mcs_msg lease;   /* WORK_LEASE (owned) */
    struct mcs_msg result;  /* TILE_RESULT (owned stats) from DONE on */
    double renew_at_ms;     /* send LEASE_RENEW at this time (mcs_clock) */
    uint32_t deadline_ms;   /* the lease's deadline, from its grant or last renewal */
    uint32_t result_rid;    /* request id of the TILE_RESULT frame once SENT */
};

struct worker_state {
    pthread_mutex_t lock;
    pthread_cond_t cond;          /* a slot became QUEUED, or io_done / stop changed */
    struct worker_slot slot[WORKER_SLOTS];
    uint64_t gen;                 /* bumped when a connection is lost */
    uint64_t seq;
    bool io_done;                 /* the I/O thread has returned: no more leases */
    bool refused;                 /* the render thread refused a lease: pause before asking */
    volatile sig_atomic_t *stop;  /* set by the signal handler */
    int wake_wr;                  /* write end of the I/O thread's wake-up pipe */
    uint32_t threads;             /* render threads */
    uint64_t tiles_rendered, tiles_refused, samples;
};

/** Write one byte to the wake-up pipe (async-signal-safe; a full pipe is already awake). */
void worker_wake(const struct worker_state *w);

/** Free a slot's messages and make it FREE (caller holds the lock or owns the slot). */
void worker_slot_clear(struct worker_slot *s);

/**
 * The render thread: take QUEUED leases oldest first, render them, mark them DONE (or FREE
 * when refused or their connection is gone) and wake the I/O thread. Returns when no lease
 * is queued and either a stop was requested or the I/O thread has finished.
 */
void worker_render_main(struct worker_state *w);

#endif
