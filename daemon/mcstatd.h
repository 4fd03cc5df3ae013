/*
 * mcstatd: the daemon's one state struct (STYLE.md rule 8: no hidden globals).
 *
 * Everything the daemon knows hangs off struct mcstatd, created by main and passed down:
 * the configuration, the libuv loop and its handles, the connections, the jobs, the leases
 * and the counters that HEALTH/STATUS report. Only the loop thread touches it, except the
 * denoise engine, which end-of-iteration work on the thread pool uses under engine_lock.
 */
#ifndef MCSTATD_H
#define MCSTATD_H

#include <stdbool.h>
#include <stdint.h>
#include <uv.h>

#include "config.h"
#include "job.h"
#include "mcs_wire.h"

struct conn;
struct iter_work;
struct ingest_pool;
struct mcs_denoise_engine;

/*
 * The denoise engine is built on libuv's thread pool after the listeners open (a cold start
 * compiles every OpenCL kernel: a minute or more). Until it is ready HELLO, HEALTH, STATUS and
 * leases are served; ends of iteration wait for it; when its build fails, jobs fail with the
 * build's error and new submits are refused with it.
 */
enum engine_state { ENGINE_WARMING = 0, ENGINE_READY, ENGINE_FAILED };

/* X(name, what it counts): malformed input and events, reported by STATUS. */
#define MCSTATD_COUNTERS(X)                                                                        \
    X(connections_accepted, "connections accepted")                                                \
    X(connections_refused, "connections refused at the maximum")                                   \
    X(bad_magic, "messages with a bad magic (connection closed)")                                  \
    X(bad_version, "messages with an unsupported version")                                         \
    X(bad_checksum, "payloads whose checksum did not match")                                       \
    X(oversize, "messages longer than the payload limit")                                          \
    X(truncated, "connections closed mid-message")                                                 \
    X(unknown_type, "messages of an unknown type")                                                 \
    X(wrong_state, "messages not allowed in the connection's state")                               \
    X(bad_payload, "payloads that failed to decode")                                               \
    X(invalid_results, "tile results rejected by validation")                                      \
    X(duplicate_results, "tile results dropped as duplicates")                                     \
    X(stale_leases, "tile results or renewals for an unknown or expired lease")                    \
    X(handshake_timeouts, "connections closed before HELLO")                                       \
    X(idle_timeouts, "connections closed for silence")                                             \
    X(leases_granted, "leases granted")                                                            \
    X(leases_duplicated, "duplicate leases of outstanding tiles")                                  \
    X(leases_expired, "leases expired")                                                            \
    X(leases_released, "leases handed back unstarted (LEASE_RELEASE)")                             \
    X(results_accepted, "tile results merged")                                                     \
    X(jobs_submitted, "jobs accepted")                                                             \
    X(iterations_done, "iterations finished")

struct mcstatd_counters {
#define MCSTATD_COUNTER_FIELD(name, what) uint64_t name;
    MCSTATD_COUNTERS(MCSTATD_COUNTER_FIELD)
#undef MCSTATD_COUNTER_FIELD
};

/** A lease: one tile of one iteration of one job, held by one connection. */
struct lease {
    uint64_t id;
    struct job *job;
    uint32_t iteration, tile;
    struct conn *conn;        /* holder; never NULL while listed */
    double granted_ms, deadline_ms;
    struct lease *prev, *next; /* struct mcstatd's list, oldest grant first */
};

struct mcstatd {
    struct config cfg;
    uv_loop_t *loop;
    uv_tcp_t tcp;                 /* listener, when cfg.listen is set */
    uv_pipe_t unix_listener;      /* listener, when cfg.unix_socket is set */
    bool tcp_open, unix_open;
    uv_timer_t sweep;             /* timeouts of connections and leases */
    uv_signal_t sigterm, sigint;
    bool stopping;                /* SIGTERM seen: no new leases, drain, exit */
    int bound_port;               /* TCP port actually bound */
    struct conn *conns;           /* open connections (list) */
    uint32_t nconns;
    struct job *jobs;             /* every job, in submit order */
    uint32_t njobs;
    uint64_t next_job_id;
    struct lease *lease_head, *lease_tail;
    uint32_t nleases;
    uint64_t next_lease_id;
    uint64_t sched_seq;           /* fair-share round-robin clock */
    uint32_t iterations_running;  /* end-of-iteration work in flight */
    struct mcs_denoise_engine *engine; /* written by the build on the pool, read after it */
    uv_mutex_t engine_lock;       /* one engine, used by one thread at a time */
    enum engine_state engine_state;
    mcs_result engine_rc;         /* the build's result (ENGINE_FAILED: why) */
    char engine_error[MCS_ERR_LEN];
    uv_work_t engine_req;         /* the build on the thread pool */
    struct iter_work *iter_waiting, *iter_waiting_tail; /* ends queued before the engine */
    double started_ms;
    struct mcstatd_counters count;
    struct mcs_msg scratch;       /* the message being handled (loop thread only; large) */
    struct mcs_wire_pool tile_pool; /* tile decode buffers reused across TILE_RESULTs (loop
                                     * thread only): no per-tile allocation or page faults */
    /* decode_on_pool: TILE_RESULTs decoded, validated and merged on the thread pool */
    uv_mutex_t merge_lock;        /* one merge at a time (a job's rejected counters are shared) */
    struct ingest_pool *idle_pools; /* decode buffers of finished ingests, for the next ones */
    uint32_t ingest_inflight;     /* ingests queued on the pool, every connection */
};

/** Milliseconds on a monotonic clock (the loop's notion of now, refreshed). */
double mcstatd_now_ms(struct mcstatd *d);

/** Find a job by id; NULL when unknown. */
struct job *mcstatd_find_job(struct mcstatd *d, uint64_t id);

/** Check whether every work item is finished after a stop request, and close the loop if so. */
void mcstatd_maybe_exit(struct mcstatd *d);

#endif
