/*
 * engine: the denoise engine of mcstat, linked by the daemon and by `mcstat denoise`.
 *
 * One engine owns one device: an OpenCL device (PoCL's CPU device by default) whose programs
 * are built once, at creation, or the plain-C reference of lib/mcs_denoise_ref (the CPU
 * fallback). Both run the same per-variant pipeline (lib/mcs_denoise.h: pack on the host,
 * then the plan's passes, then the unscaled outputs), whole-frame or tile by tile; on one
 * device the tiled image equals the whole-frame image bit for bit, and the OpenCL kernels
 * compute the reference's floats (daemon/denoise/kernels/README.md).
 *
 * Devices (DESIGN.md "Devices"): "auto" = OpenCL when a platform has a usable device, else
 * the reference with a warning (an error when MCSTAT_REQUIRE_OPENCL=1); "opencl" or
 * "opencl:PLATFORM:DEVICE" (indices as clinfo lists them; an error when unavailable); "cpu".
 *
 * Thread-safety: one engine is used by one thread at a time (the daemon's denoise worker);
 * distinct engines are independent.
 */
#ifndef ENGINE_H
#define ENGINE_H

#include <stdbool.h>
#include <stdint.h>

#include "mcs_denoise.h"
#include "mcs_denoise_ref.h"
#include "mcs_exr_schema.h"
#include "mcs_frame.h"
#include "mcs_result.h"
#include "mcs_variant.h"

#define MCS_DENOISE_ENGINE_ALL_VARIANTS ((1u << MCS_VARIANT_COUNT) - 1u)
#define MCS_DENOISE_ENGINE_DESC_MAX     256 /* bytes of a device description, NUL included */
#define MCS_DENOISE_ENGINE_HASH_MAX     96  /* bytes of the kernels' hash string, NUL included */
#define MCS_DENOISE_REQUIRE_ENV         "MCSTAT_REQUIRE_OPENCL" /* see mcs_denoise_opencl_required */

struct mcs_denoise_engine; /* opaque */

struct mcs_denoise_engine_options {
    const char *device;        /* "auto" (also NULL or ""), "cpu", "opencl", "opencl:P:D" */
    const char *kernel_dir;    /* development: read kernels/ (*.cl) from here; NULL: embedded */
    uint32_t variants;         /* 1u << enum mcs_variant mask to build kernels for; 0 = all */
    uint32_t tile;             /* tile edge in px (tile + halo per pass); 0 = whole frame */
    bool variance_out;         /* denoise the λ = 1 variance for the result EXR (pass U) */
    bool guard_off;            /* runs without the guard (lib/DENOISE.md "Guard"); false, the
                                  default: guarded. mcs_denoise_engine_set_guard changes it */
    const char *build_options; /* extra OpenCL build options (benchmarks); NULL: none */
    uint32_t kernel_vec;       /* centres per filter work-item, 8 or 16 (benchmarks); 0: 16.
                                  Same bits either way */
    bool no_fuse;              /* run passes U and L as two sweeps (benchmarks); false, the
                                  default: one fused sweep (mcs_denoise_plan_fusable). Same bits
                                  either way */
};

/** Where the time of one run went, in milliseconds. */
struct mcs_denoise_timings {
    double pack_ms;                             /* mcs_denoise_pack on the host */
    double pass_ms[MCS_DENOISE_MAX_PASSES];     /* by plan pass index, all tiles summed */
    double pass_cpu_ms[MCS_DENOISE_MAX_PASSES]; /* the same in process CPU time (every thread):
                                                   on a shared machine, the work itself */
    enum mcs_denoise_pass_kind pass_kind[MCS_DENOISE_MAX_PASSES];
    bool pass_fused[MCS_DENOISE_MAX_PASSES]; /* pass p ran in one sweep with pass p + 1: both
                                                times are counted in p + 1's, p's are 0 */
    uint32_t npasses;
    double store_ms; /* read-back and unscaling */
    double total_ms; /* the whole run */
};

/** What the engine runs on, for logs and the result EXR's mcstat.device. */
struct mcs_denoise_engine_info {
    bool opencl;                                   /* false: the C reference */
    char device[MCS_DENOISE_ENGINE_DESC_MAX];      /* e.g. "opencl:0:0 pthread-… (PoCL 3.1…)" */
    char source_hash[MCS_DENOISE_ENGINE_HASH_MAX]; /* kernels, "sha256:…"; "" for the reference */
    double open_ms;                                /* platform, context and queue */
    double build_ms;                               /* program build, kernels, warm-up launches */
    double warm_ms; /* of which the warm-up (PoCL compiles per kernel) */
};

/**
 * True when $MCSTAT_REQUIRE_OPENCL is exactly "1" (what .ci/run exports): then "auto" without
 * an OpenCL device is an error instead of the reference, and the OpenCL tests fail instead of
 * skipping. Any other value, or none, leaves it off. The one reader of the variable: tests
 * call it too, so engine and tests cannot disagree.
 */
bool mcs_denoise_opencl_required(void);

/**
 * Create an engine. err (may be NULL) receives the reason of a failure. Errors:
 * MCS_ERR_INVALID_ARGUMENT (bad device string), MCS_ERR_CL_PLATFORM (no device where one is
 * required), MCS_ERR_CL_BUILD (build log printed), other MCS_ERR_CL_*, MCS_ERR_OUT_OF_MEMORY.
 * On success mcs_denoise_engine_destroy is mandatory; on failure *out is NULL.
 */
mcs_result mcs_denoise_engine_create(const struct mcs_denoise_engine_options *opts,
                                     struct mcs_denoise_engine **out, char err[MCS_ERR_LEN]);

/** Destroy *e and set it to NULL. NULL and *e == NULL are no-ops. */
void mcs_denoise_engine_destroy(struct mcs_denoise_engine **e);

/** The engine's device and start-up figures (borrowed; valid until destroy). */
const struct mcs_denoise_engine_info *mcs_denoise_engine_info(const struct mcs_denoise_engine *e);

/**
 * Denoise frame f (borrowed) with variant v into out, which the caller initialised with
 * mcs_result_image_init for f's size: writes out->rgb (required), out->denoised_variance when
 * non-NULL (the λ = 1 variance, denoised by pass U when the plan runs it, else the noisy s²;
 * divided by s² = f->scale² as struct mcs_result_image holds it, so it survives float32 at
 * any radiance), out->nonfinite, out->variant, out->device and out->denoise_seconds; other layers
 * untouched. t (may be NULL) receives the timings. Errors: MCS_ERR_LAYOUT (f's layout cannot serve
 * v), MCS_ERR_MISMATCH (out's size), MCS_ERR_UNSUPPORTED (v was not in the engine's variants),
 * MCS_ERR_CL_* (device), MCS_ERR_OUT_OF_MEMORY, errors of mcs_denoise_pack.
 */
mcs_result mcs_denoise_engine_run(struct mcs_denoise_engine *e, const struct mcs_frame *f,
                                  enum mcs_variant v, struct mcs_result_image *out,
                                  struct mcs_denoise_timings *t, char err[MCS_ERR_LEN]);

/**
 * The guard setting of the runs that follow (a job's option "guard"): on (the default, unless
 * the options' guard_off) or off (the method without it, bit for bit). The same kernels serve
 * both, so any engine takes either. NULL is a no-op.
 */
void mcs_denoise_engine_set_guard(struct mcs_denoise_engine *e, bool on);

/**
 * The budget's half of a run (ALGORITHM.md §7.2; the daemon calls it at the end of every
 * iteration): pack frame f (borrowed) for variant v and run only the variance passes its
 * adaptive rule needs, i.e. pass U alone (no discriminator, no pass L, no mean pass), then
 * write var_denoised [3·w·h, planar, caller-owned]: the λ = 1 per-sample variance denoised
 * by pass U, flagged non-finite pixels as 0.
 *
 * Scale: var_denoised is on the frame's scale, divided by s² = f->scale² exactly like the
 * noisy variance f->plane[0][MCS_STAT_M2] (struct mcs_frame), so the two go to
 * mcs_budget_sigma side by side; with the budget radius at its default (MCS_DENOISE_RADIUS)
 * it is bit for bit the out->denoised_variance of mcs_denoise_engine_run for the same frame;
 * with a smaller one (mcs_denoise_engine_set_budget_radius) pass U runs over that window.
 * t (may be NULL) lists only the passes that ran (npasses 1, pass_kind[0] VAR_U).
 *
 * Errors: MCS_ERR_UNSUPPORTED (v does not sample by the denoised variance: a non-adaptive
 * variant or ASN, whose rule needs the noisy variance only; or v was not among the engine's
 * variants), MCS_ERR_LAYOUT (f's layout cannot serve v, or lacks the untransformed M2),
 * MCS_ERR_INVALID_ARGUMENT (NULL f or var_denoised, unknown variant), others as
 * mcs_denoise_engine_run.
 */
mcs_result mcs_denoise_engine_variance(struct mcs_denoise_engine *e, const struct mcs_frame *f,
                                       enum mcs_variant v, float *var_denoised,
                                       struct mcs_denoise_timings *t, char err[MCS_ERR_LEN]);

/**
 * The window radius of the budget's variance pass (mcs_denoise_engine_variance) from now on:
 * r in [MCS_DENOISE_BUDGET_RADIUS_MIN, MCS_DENOISE_RADIUS]; MCS_DENOISE_RADIUS, the image's
 * radius, is the default, with which the budget's variance is bit for bit the image's
 * denoised variance. A smaller r runs pass U over the window's offsets within r
 * (mcs_denoise_packed_window): the budget needs only a smoothed σ, and the pass costs about
 * the window's area. The image's passes are never changed. On OpenCL the kernels take the
 * window length at build time, so a new r builds the budget's own program here (once per
 * change, seconds on PoCL; the caller holds the engine). Errors: MCS_ERR_INVALID_ARGUMENT (r
 * out of range; nothing changes), MCS_ERR_CL_* of the build (the radius then stays
 * MCS_DENOISE_RADIUS and the engine stays usable), MCS_ERR_MISSING_CONTEXT for NULL.
 */
mcs_result mcs_denoise_engine_set_budget_radius(struct mcs_denoise_engine *e, uint32_t r,
                                                char err[MCS_ERR_LEN]);

/** The budget's window radius now (0 for NULL). */
uint32_t mcs_denoise_engine_budget_radius(const struct mcs_denoise_engine *e);

/**
 * Run pk's plan over the rectangle [x0, x1) × [y0, y1), tile by tile with the engine's tile
 * size, in place: pk's work planes hold the passes' results afterwards (tests compare them
 * with the reference's), and the rectangle's pixels of rgb and var (frame-sized, planar;
 * var may be NULL) get the unscaled outputs as mcs_denoise_ref_tile writes them. counts (may
 * be NULL) receives the rectangle's figures. Errors as mcs_denoise_engine_run.
 */
mcs_result mcs_denoise_engine_run_packed(struct mcs_denoise_engine *e,
                                         struct mcs_denoise_packed *pk, uint32_t x0, uint32_t y0,
                                         uint32_t x1, uint32_t y1, float *rgb, float *var,
                                         struct mcs_denoise_counts *counts,
                                         struct mcs_denoise_timings *t, char err[MCS_ERR_LEN]);

#endif
