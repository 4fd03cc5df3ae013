/*
 * render: tiles of camera samples into mcs_stats accumulators, and a frame from many tiles on a
 * pool of threads.
 *
 * Reproducibility (DESIGN.md "Work", STYLE.md rule 19): sample k of frame pixel p is a pure
 * function of (job seed, p, k) through rng.h, so a tile renders the same bits on any worker, in
 * any order, in any thread. A tile renders a per-pixel sample-index range [first, first + count)
 * and *adds* it to its accumulators in increasing k, so rendering [a, b) then [b, c) into the
 * same accumulators gives exactly the statistics of [a, c); rendering them into two
 * accumulators and merging them with mcs_stats_merge gives them up to the merge's rounding.
 *
 * Frames: tiles of RENDER_TILE_DEFAULT² pixels are handed to the threads by an atomic counter
 * (dynamic load balancing, no lock per sample). Each thread renders a tile into a private
 * mcs_stats and merges it into the frame under a mutex (one lock per tile). Tiles cover
 * disjoint pixels, so every frame pixel receives exactly one merge whatever the completion order:
 * the frame does not depend on thread count or timing, bit for bit.
 */
#ifndef MCS_WORKER_RENDER_H
#define MCS_WORKER_RENDER_H

#include <stdbool.h>
#include <stdint.h>

#include "camera.h"
#include "integrator.h"
#include "mcs_layout.h"
#include "mcs_result.h"
#include "mcs_stats.h"

#define RENDER_TILE_DEFAULT 32   /* tile side, pixels: ~1k pixels keeps 2 threads balanced */
#define RENDER_TILE_MAX     4096 /* largest tile side accepted, pixels */
#define RENDER_THREADS_MAX  1024 /* largest thread count accepted */
#define RENDER_BATCH        32   /* samples buffered per pixel before they enter the stats */

/** One job: everything a sample depends on. Borrowed pointers; read-only while rendering. */
struct render_job {
    struct integrator integ;  /* scene, Embree scene, lights, maxdepth, features */
    struct camera camera;     /* film size = frame size */
    struct mcs_layout layout; /* finished; the tiles' and the frame's layout */
    uint64_t seed;            /* job seed (rng key) */
    float film_scale;         /* Film "scale": multiplies every sample */
    bool time_stats;          /* measure mcs_stats_add in thread CPU time into stats_ns (two
                                 clock reads per RENDER_BATCH samples, ~1 %); samples unchanged */
};

/** Work and time counters, summed over threads. */
struct render_counters {
    uint64_t samples;       /* camera samples rendered */
    uint64_t rays;          /* rtcIntersect1 calls */
    uint64_t shadow_rays;   /* rtcOccluded1 calls */
    uint64_t stats_ns;      /* thread CPU time in mcs_stats_add, ns, summed over threads; 0 unless
                               job.time_stats */
    uint64_t tiles;         /* tiles rendered */
    uint64_t stats_batches; /* timed batches (each interval also holds one clock read's cost) */
};

/**
 * Per-pixel sample ranges of a tile or rectangle: uniform [first, first + count), or per-pixel
 * arrays. The arrays are row-major with `stride` elements between rows (0: the tile's width), so
 * a sub-tile can point into the arrays of the rectangle around it.
 */
struct render_range {
    uint32_t first;           /* first sample index (when first_px is NULL) */
    uint32_t count;           /* samples per pixel (when count_px is NULL) */
    const uint32_t *first_px; /* NULL, or first index of each pixel, row-major */
    const uint32_t *count_px; /* NULL, or sample count of each pixel, row-major */
    uint32_t stride;          /* elements between rows of the arrays; 0 = the width */
};

/**
 * Check that no pixel of a w × h range would index a sample beyond 32 bits (first + count ≤
 * 2³²) and that a stride, when given, is at least w. MCS_OK or MCS_ERR_INVALID_ARGUMENT.
 */
mcs_result render_range_check(const struct render_range *range, uint32_t w, uint32_t h);

/**
 * Render the samples of `range` for the tile whose top-left frame pixel is (x0, y0) and whose
 * size is tile->width × tile->height, adding them to `tile` (initialised by the caller with the
 * job's layout; not cleared here). Counters are added to *cnt (may be NULL). The calling thread
 * should have run embree_thread_init. MCS_ERR_INVALID_ARGUMENT when the tile leaves the frame,
 * the layouts differ, or a sample index would overflow 32 bits (render_range_check: the whole
 * range is checked before any sample is rendered, so a refused tile is left unchanged).
 */
mcs_result render_tile(const struct render_job *job, uint32_t x0, uint32_t y0,
                       const struct render_range *range, struct mcs_stats *tile,
                       struct render_counters *cnt);

/** Called after each finished tile, serialised (never concurrently); cheap, non-blocking. */
typedef void (*render_progress_fn)(void *user, uint64_t tiles_done, uint64_t tiles_total);

struct render_options {
    uint32_t threads;            /* 0 = the online cores */
    uint32_t tile_size;          /* 0 = RENDER_TILE_DEFAULT */
    render_progress_fn progress; /* NULL: none */
    void *progress_user;
};

/**
 * Render the samples of `ranges` (over the w × h rectangle: arrays indexed by rectangle pixel,
 * row-major with ranges->stride, 0 = w) for the frame rectangle whose top-left pixel is
 * (x0, y0), and merge them into `out` (w × h, initialised with the job's layout; merged into,
 * not cleared). The rectangle is split into sub-tiles of opt->tile_size² pixels handed to
 * opt->threads threads; each sub-tile renders into private accumulators merged into `out`
 * once, so every pixel of `out` gets exactly one merge and the bits do not depend on the thread
 * count, the sub-tile size or the timing. Counters are added to *cnt (may be NULL); `ranges` and
 * its arrays are borrowed for the call. Everything is checked before anything is rendered.
 * Errors: MCS_ERR_INVALID_ARGUMENT (the rectangle leaves the frame, `out` is not w × h or has
 * another layout, a sample index would overflow 32 bits, options out of range, more than
 * UINT32_MAX sub-tiles), MCS_ERR_OUT_OF_MEMORY, MCS_ERR_INTERNAL (a thread could not start:
 * `out` then holds only the sub-tiles merged before).
 */
mcs_result render_rect(const struct render_job *job, uint32_t x0, uint32_t y0, uint32_t w,
                       uint32_t h, const struct render_range *ranges,
                       const struct render_options *opt, struct mcs_stats *out,
                       struct render_counters *cnt);

/**
 * Render samples [first, first + count) of every pixel of the frame and merge them into
 * `frame` (initialised with the job's layout and the camera's size; merged into, not cleared):
 * render_rect over the whole frame with one uniform range. Counters are added to *cnt (may be
 * NULL). Errors: those of render_rect.
 */
mcs_result render_frame(const struct render_job *job, uint32_t first, uint32_t count,
                        const struct render_options *opt, struct mcs_stats *frame,
                        struct render_counters *cnt);

/* The environment variable that picks the integrator loop, and the default loop. */
#define RENDER_LOOP_ENV     "MCSTAT_RENDER_LOOP"
#define RENDER_LOOP_DEFAULT "wave-simd" /* RESULTS.md "Render": 1.4-1.8x single rays */

/** How to set a job up from a loaded scene (render_setup_init). */
struct render_params {
    uint32_t width, height;          /* film in pixels; 0, 0 = the scene's Film */
    int32_t maxdepth;                /* bounces; < 0 = the scene's Integrator "maxdepth" */
    uint64_t seed;                   /* job seed */
    const struct mcs_layout *layout; /* finished layout (borrowed, copied) */
    uint32_t build_threads;          /* Embree BVH build threads; 0 = Embree's default */
    enum lights_select select;       /* light selection strategy */
};

/** A job together with what it owns: the Embree scene and the lights. */
struct render_setup {
    struct embree_scene *es;    /* owned */
    struct lights lights;       /* owned */
    struct bsdf *lambert;       /* owned: job.integ.lambert (integrator_lambert_table) */
    struct integrator_tri *tri; /* owned: job.integ.tri (integrator_tri_table) */
    struct render_job job;      /* points into the above and the borrowed scene */
};

/**
 * Build the Embree scene, the lights and the camera of `sc` (borrowed: it must outlive the
 * setup) for the parameters p. A film size other than the scene's keeps the fov on the
 * shorter axis of the new size (the scene's own screen window is used only at its own size).
 * The integrator loop is RENDER_LOOP_DEFAULT's, or the one $MCSTAT_RENDER_LOOP names
 * (RENDER_LOOP_ENV: "single", "packets", "wave" or "wave-simd"; single rays and waves give the
 * same bits, packets too but for rare hits on shared edges, wave-simd the same distribution
 * with other last bits (integrator_sample_wave_simd), so the variable chooses a speed, for
 * benchmarks). On failure *rs is zeroed and err (may be NULL) says
 * why. Errors: those of embree_scene_create, lights_init and camera_init;
 * MCS_ERR_INVALID_ARGUMENT (also an unknown $MCSTAT_RENDER_LOOP).
 */
mcs_result render_setup_init(struct render_setup *rs, const struct scene *sc,
                             const struct render_params *p, char err[MCS_ERR_LEN]);

/** Release what render_setup_init built and zero *rs; safe on a zeroed struct and twice. */
void render_setup_fini(struct render_setup *rs);

/** Online processor count (≥ 1). */
uint32_t render_online_cores(void);

#endif
