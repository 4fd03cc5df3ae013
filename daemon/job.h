/*
 * job: one frame being rendered by the farm — its specification, layout, accumulators,
 * per-pixel budgets, tiles and iteration state.
 *
 * Invariants:
 *   - acc holds the merged statistics of every finished iteration plus, during iteration k,
 *     the tiles of k already accepted. Tiles are disjoint rectangles, and a tile is merged
 *     at most once per iteration (the first valid result wins), so every pixel receives
 *     exactly one merge per iteration: dst ← dst ⊕ (that tile's partial). The bits of a pixel
 *     therefore depend only on the sequence of its own partials, never on the order in which
 *     tiles arrive or on how many workers rendered them.
 *   - budget[p] is the number of new samples pixel p renders in the current iteration; its
 *     sample range is [acc.count[p], acc.count[p] + budget[p]).
 *   - While state is JOB_ITERATING the end-of-iteration work owns acc and budget (it runs on
 *     libuv's thread pool); the loop reads only the scalar fields.
 * The loop thread owns everything else.
 *
 * Lagged budgets (spec.lagged_budget = 1, adaptive variants): iteration k + 1 is leased as soon
 * as iteration k's last tile is merged, with budgets computed at the end of iteration k − 1,
 * while the end of k runs on the pool on a copy of the accumulators (lag_snap; the job stays
 * JOB_RUNNING and keeps merging k + 1's tiles into acc). The budget of every iteration is
 * fixed by its number, never by timing: iterations 1 and 2 are uniform (JOB_ADAPTIVE_SPP; 2
 * has no finished adaptive end before it), iteration i ≥ 3 renders mcs_budget of the
 * statistics after iteration i − 2. An iteration whose last tile arrives while the previous
 * end still runs waits for it (lag_waiting). Non-adaptive variants ignore the option.
 */
#ifndef JOB_H
#define JOB_H

#include <stdbool.h>
#include <stdint.h>

#include "mcs_frame.h"
#include "mcs_layout.h"
#include "mcs_proto.h"
#include "mcs_result.h"
#include "mcs_stats.h"
#include "mcs_wire.h"
#include "mcs_variant.h"

#define JOB_PATH_MAX        1024                /* bytes of a path in a job spec, NUL included */
#define JOB_HASH_MAX        MCS_PROTO_HASH_SIZE /* bytes of a scene content hash, NUL included */
#define JOB_ADAPTIVE_SPP    32 /* spp of the uniform first iteration and mean per later one */
#define JOB_EXP_FIRST_SPP   4  /* first iteration of the exponential schedule (§7.1) */
#define JOB_IMAGE_FIRST_SPP 32 /* images are written at 32·2^k mean spp (§7.1) */
#define JOB_WHY_MAX         MCS_PROTO_OPTION_STR_MAX /* bytes of features_why, NUL included */

enum job_state {
    JOB_RUNNING = 0, /* tiles of the current iteration are leased */
    JOB_ITERATING,   /* every tile is in; the end of the iteration runs off the loop */
    JOB_DONE,        /* outputs written */
    JOB_FAILED,      /* the end of an iteration failed; reason in job.error */
    JOB_CANCELLED,
};

/** What a submit asks for; stored verbatim in every checkpoint. */
struct job_spec {
    char scene[JOB_PATH_MAX];      /* scene path as workers open it */
    char scene_hash[JOB_HASH_MAX]; /* content hash workers verify */
    char reference[JOB_PATH_MAX];  /* reference EXR for convergence.csv; "" none */
    enum mcs_variant variant;
    uint32_t width, height; /* pixels */
    uint32_t maxdepth;
    double film_scale;
    uint64_t seed;
    uint64_t stop_spp;              /* stop at this mean spp; 0: no limit */
    double stop_seconds;            /* stop after this wall time; 0: no limit */
    double stop_threshold;          /* stop when the estimated relMSE falls below; 0: none */
    uint32_t fixed_spp;             /* non-adaptive: spp per iteration; 0: exponential */
    uint32_t eval_every;            /* with a reference, also measure every K-th iteration (a
                                       mean pass each); 0: only where an image is written */
    uint32_t guard_off;             /* 1: the denoiser without its guard (lib/DENOISE.md
                                       "Guard"); 0: guarded, the default */
    uint32_t features_off;          /* MCS_FEATURES_DEFAULT bits the job leaves out (option
                                       features); 0: every default feature */
    char features_why[JOB_WHY_MAX]; /* why they are left out (option features_why); "" none */
    uint32_t channels;              /* radiance channels the workers compute and send: 0 or
                                       MCS_LAYOUT_CHANNELS_RGB all three, MCS_LAYOUT_CHANNELS_R
                                       channel 0 for all three (a grey scene; option channels) */
    char channels_why[JOB_WHY_MAX]; /* why colour is left out (option channels_why); "" none */
    uint32_t lagged_budget;         /* 1: the lagged-budget schedule (see "Lagged budgets"
                                       below; option lagged_budget); 0: synchronous */
    uint32_t allocation;            /* enum job_allocation (option allocation) */
};

/*
 * How an adaptive job spreads an iteration's samples (lib/mcs_budget.h). Relative is the
 * default: measured with tests/bench/bench_allocation.c (RESULTS.md "Error against time",
 * allocation study) it gave the lower denoised relMSE on 3 of 5 scenes with both seeds
 * (0.54x the absolute rule's on veach-mis, where the absolute rule is worse than uniform).
 */
enum job_allocation {
    JOB_ALLOCATION_RELATIVE = 0, /* σ_j weighted by 1/(μ_j² + ε): the metric's own weights */
    JOB_ALLOCATION_ABSOLUTE = 1, /* the paper's σ_j (ALGORITHM.md §7.2) */
};

enum tile_state { TILE_PENDING = 0, TILE_LEASED, TILE_DONE };

struct tile {
    uint32_t x0, y0, w, h; /* rectangle in pixels */
    enum tile_state state;
    uint32_t holders;      /* live leases on it */
    uint64_t leased_at_ms; /* when its oldest live lease was granted */
};

/** Figures of one finished iteration (one convergence.csv row). */
struct job_iter_row {
    uint32_t iteration;
    double wall_s;     /* job wall time at the end of the iteration */
    double render_s;   /* iteration opened → last tile in */
    double transfer_s; /* receiving and decoding its tile results, summed */
    double merge_s;    /* validating and merging them, summed */
    double denoise_s;  /* variance (and, at image points, mean) passes */
    double budget_s;   /* mcs_budget */
    double checkpoint_s;
    double mean_spp;
    double relmse_est;   /* estimated relMSE of the noisy mean (the threshold's measure) */
    double relmse_noisy; /* against the reference; < 0 when not measured */
    double relmse_denoised;
    double mse_noisy, mse_denoised;     /* radiance², against the reference; < 0: not measured */
    double smape_noisy, smape_denoised; /* against the reference; < 0 when not measured */
};

struct job {
    uint64_t id;
    struct job_spec spec;
    struct mcs_layout layout;
    enum job_state state;
    char error[MCS_ERR_LEN];
    char dir[JOB_PATH_MAX]; /* job directory under the state directory */
    uint32_t iteration;     /* current iteration, 1-based */
    struct mcs_stats acc;   /* frame accumulators */
    uint32_t *budget;       /* [w·h] new samples this iteration */
    uint64_t iter_samples;  /* Σ budget */
    struct tile *tiles;
    uint32_t ntiles, tiles_done, tile_size, tiles_x;
    uint32_t leases_out;     /* live leases of this job (current iteration) */
    uint64_t sched_seq;      /* when the scheduler last served it (fair share) */
    uint64_t next_image_spp; /* write an image when the mean spp reaches this */
    double wall_before_s;    /* wall time spent before this daemon process resumed it */
    double resumed_at_ms;    /* mcs clock when this process started or resumed it */
    double iter_open_ms, last_tile_ms;
    double transfer_ms, merge_ms; /* current iteration, summed */
    uint64_t duplicates;          /* results dropped as duplicates */
    uint64_t wire_bytes;          /* TILE_RESULT payload bytes of the merged results */
    uint64_t wire_pixel_results;  /* pixels those results covered (one per pixel and merge) */
    uint32_t *budget_ahead;       /* lagged: budgets of iteration + 1, made by the end of
                                     iteration − 1; NULL until that end is done (owned) */
    bool lag_last;                /* lagged: a stop condition held at the end of iteration − 1,
                                     so this iteration is the last */
    bool lag_end_running;         /* lagged: the end of iteration − 1 runs on the pool */
    bool lag_waiting;             /* lagged: every tile is in; the end waits for that one */
    struct mcs_stats lag_snap;    /* lagged: the accumulators an end on the pool reads (a copy
                                     of acc when its iteration ended), allocated at the first
                                     lagged end and reused by every later one (its pages are
                                     faulted in once); zeroed when none; freed by
                                     job_release_end_buffers */
    struct mcs_frame *frame;      /* the finalized frame of the last end, reused by the next
                                     (iteration.c: its pages faulted in once); NULL before the
                                     first end and after the last (owned) */
    struct job_iter_row *rows;    /* finished iterations (owned) */
    double ref_relmse, ref_mse;   /* the reference's own error from its variances (mcs_metrics
                                     ref_relmse, ref_mse): NaN until measured, or when its file
                                     has none; not checkpointed, measured again after a restart */
    bool ref_why_said;            /* the reason it has none was logged */
    uint32_t nrows, rows_cap;
    struct job *next; /* in struct mcstatd's job list */
};

/**
 * Create a job from a validated spec: layout for the variant (its channel mask that of
 * job_spec_channels), zeroed accumulators, the
 * tiling and the first iteration's budgets. dir is the job directory (borrowed, copied).
 * Errors: MCS_ERR_INVALID_ARGUMENT (err says which field), MCS_ERR_OUT_OF_MEMORY, MCS_ERR_TOO_BIG.
 * On success job_destroy is mandatory.
 */
mcs_result job_create(uint64_t id, const struct job_spec *spec, uint32_t tile_size, const char *dir,
                      struct job **out, char err[MCS_ERR_LEN]);

/** Free a job and set *j to NULL; NULL is a no-op. */
void job_destroy(struct job **j);

/** Free j's kept frame (j->frame) and set it to NULL; a no-op when there is none. */
void job_drop_frame(struct job *j);

/**
 * A job that no end of iteration will read again (done, failed or cancelled, and no lagged
 * end on the pool): its kept frame and lagged snapshot are freed (about 0.2 and 0.4 GB at
 * 1 Mpx mcl), so a long-lived daemon does not hold them until it exits. A no-op otherwise.
 */
void job_release_end_buffers(struct job *j);

/* JOB_SUBMIT options (typed key/values; PROTOCOL.md "Job options") */
#define JOB_OPTION_SPP_PER_ITERATION "spp_per_iteration" /* u64 ≥ 1: spec.fixed_spp */
#define JOB_OPTION_EVAL_EVERY        "eval_every"        /* u64 ≥ 1: spec.eval_every */
#define JOB_OPTION_GUARD             "guard"             /* bool: the denoiser's guard */
#define JOB_OPTION_FEATURES                                                                        \
    "features"                                 /* u64 ⊆ MCS_FEATURES_DEFAULT: the                \
                                                  G-buffer features the job carries */
#define JOB_OPTION_FEATURES_WHY "features_why" /* string: why the others are left out */
#define JOB_OPTION_CHANNELS                                                                        \
    "channels"                                       /* u64 channel mask: 1 R alone (a             \
                                                        grey scene), 7 R, G, B */
#define JOB_OPTION_CHANNELS_WHY      "channels_why"  /* string: why colour is left out */
#define JOB_OPTION_LAGGED_BUDGET     "lagged_budget" /* bool or u64 0/1: spec.lagged_budget */
#define JOB_OPTION_ALLOCATION        "allocation"    /* string relative|absolute */
#define JOB_ALLOCATION_NAME_RELATIVE "relative"
#define JOB_ALLOCATION_NAME_ABSOLUTE "absolute"
#define JOB_EVAL_EVERY_MAX           1000000 /* a larger K is refused as a mistake */

/**
 * Apply one typed JOB_SUBMIT option to s. An unknown key, a value of the wrong type or out of
 * range is refused (MCS_ERR_UNSUPPORTED, MCS_ERR_INVALID_ARGUMENT, with why in err): a job
 * never runs without an option its submitter asked for.
 */
mcs_result job_spec_option(struct job_spec *s, const struct mcs_msg_option *o,
                           char err[MCS_ERR_LEN]);

/** The G-buffer features job spec s carries: MCS_FEATURES_DEFAULT without features_off. */
uint32_t job_spec_features(const struct job_spec *s);

/**
 * The radiance channel mask of job spec s: MCS_LAYOUT_CHANNELS_R when it asked for a grey
 * scene's single channel, MCS_LAYOUT_CHANNELS_RGB otherwise. job_create puts it in the job's
 * layout, so every lease tells the worker; the daemon's own accumulators stay RGB.
 */
uint32_t job_spec_channels(const struct job_spec *s);

/** Check a spec's fields against the limits (max_pixels); MCS_ERR_INVALID_ARGUMENT with why. */
mcs_result job_spec_validate(const struct job_spec *s, uint64_t max_pixels, char err[MCS_ERR_LEN]);

/** True for asm+* and asn+* variants (ALGORITHM.md §7.1 adaptive schedule). */
bool job_is_adaptive(const struct job *j);

/** True when j runs the lagged-budget schedule: an adaptive variant with spec.lagged_budget. */
bool job_is_lagged(const struct job *j);

/** Mean spp of the accumulated samples (Σ n / P). */
double job_mean_spp(const struct job *j);

/**
 * The uniform spp of iteration `iteration` for a non-adaptive job, or of the first one for an
 * adaptive job, capped so the total does not pass stop_spp. Pure.
 */
uint32_t job_uniform_spp(const struct job *j, uint32_t iteration);

/** Fill budget[] with a uniform count and reset the tiles for a new iteration. */
void job_open_iteration(struct job *j, double now_ms);

/** Reset every tile to pending (no lease) and recompute iter_samples from budget. */
void job_reset_tiles(struct job *j, double now_ms);

/** Samples of tile t this iteration (Σ budget over its pixels). */
uint64_t job_tile_samples(const struct job *j, uint32_t t);

/** Wall time of the job so far, seconds. */
double job_wall_s(const struct job *j, double now_ms);

/** Append a convergence row (MCS_ERR_OUT_OF_MEMORY). */
mcs_result job_add_row(struct job *j, const struct job_iter_row *row);

/** Name of a state for STATUS ("running", ...). */
const char *job_state_name(enum job_state s);

/** "relative" or "absolute" (STATUS, bytes.json). */
const char *job_allocation_name(enum job_allocation a);

#endif
