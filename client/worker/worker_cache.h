/*
 * worker_cache: the loaded scenes and render setups of the jobs a worker is serving.
 *
 * Loading a scene and building its Embree scene costs far more than a tile, so a worker does
 * it once per job: an entry is keyed by (job id, scene content hash) and holds the scene and
 * the render setup built for the lease's film size, maxdepth, seed, film scale and layout.
 * After loading, the scene's content hash (scene_content_hash over every file the loader
 * opened) must equal the hash the lease carries; a mismatch refuses the job, and the refusal
 * is remembered so that later leases of that job are dropped without loading it again.
 * WORKER_CACHE_SLOTS entries are kept; the least recently used one is evicted.
 *
 * Thread-safety: one thread (the render thread) owns a cache.
 */
#ifndef MCS_WORKER_CACHE_H
#define MCS_WORKER_CACHE_H

#include <stdbool.h>
#include <stdint.h>

#include "mcs_result.h"
#include "mcs_wire.h"
#include "render.h"
#include "scene.h"

#define WORKER_CACHE_SLOTS 4 /* jobs held at once (a daemon serves jobs in fair share) */

struct worker_cache_entry {
    bool used;
    bool refused;                      /* the scene failed to load or its hash differs */
    uint64_t job_id;
    char hash[MCS_PROTO_HASH_SIZE];    /* the lease's scene content hash */
    uint64_t last_used;                /* cache clock at the last lookup */
    struct scene *sc;                  /* owned; NULL when refused */
    struct render_setup rs;            /* owned; borrows sc */
};

struct worker_cache {
    struct worker_cache_entry e[WORKER_CACHE_SLOTS];
    uint64_t clock;          /* lookups so far */
    uint32_t build_threads;  /* Embree BVH build threads (the render threads) */
};

/** An empty cache whose setups build their BVH with build_threads threads (0: Embree's). */
void worker_cache_init(struct worker_cache *c, uint32_t build_threads);

/** Free every entry; safe twice. */
void worker_cache_fini(struct worker_cache *c);

/**
 * The render job of a lease's job, loading the scene and building its setup on the first
 * lease of the job. *job is borrowed: valid until the next worker_cache_get or fini.
 * Errors (err says why; the job is refused from then on): those of scene_load and
 * render_setup_init; MCS_ERR_MISMATCH when the content hash differs from the lease's, or the
 * setup's film differs from the lease's; those of scene_content_hash. A job refused earlier
 * gives MCS_ERR_MISMATCH at once.
 */
mcs_result worker_cache_get(struct worker_cache *c, const struct mcs_msg_work_lease *l,
                            const struct render_job **job, char err[MCS_ERR_LEN]);

#endif
