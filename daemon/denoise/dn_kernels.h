/*
 * dn_kernels: the one table of the engine's OpenCL kernels, the program built from it, and one
 * typed host wrapper per kernel (the only code that knows argument indices and work sizes).
 *
 * Kernels: the filter pass of lib/mcs_denoise.h (kernels/filter.cl, instantiated once per
 * configuration of the table: tests K, accumulated planes, JB choice, factor mode, Moon's
 * centre-only limit), the discriminator pass and the padding fill (kernels/pixel.cl). The
 * program holds the configurations the engine's variants need, built once at start-up.
 */
#ifndef DN_KERNELS_H
#define DN_KERNELS_H

#include <stdbool.h>
#include <stdint.h>

#include "dn_device.h"
#include "dn_sources.h"
#include "mcs_denoise.h"
#include "mcs_result.h"

#define DN_KERNELS_FILTERS   19 /* filter configurations in the table (dn_kernels.c) */
#define DN_KERNELS_TABLE_MAX 96 /* ints of the longest pass table: ≥ 2 + 4·K + 2·accum */
/* Centres per filter work-item (float8 or float16 lanes); both divide MCS_DENOISE_VEC, the
 * packed geometry's alignment, and compute the same bits. */
#define DN_KERNELS_VEC_NARROW 8
#define DN_KERNELS_VEC_WIDE   16

/**
 * The engine's program and its kernels on one device (borrowed: it outlives them); a kernel
 * is NULL where its configuration was not built.
 */
struct dn_kernels {
    struct dn_device *dev;
    cl_program program;                   /* every kernel of the engine, built once */
    cl_kernel filter[DN_KERNELS_FILTERS]; /* indexed like dn_kernels.c's filter table */
    cl_kernel disc;                       /* mcs_disc */
    cl_kernel pad;                        /* mcs_pad */
    char source_hash[DN_HASH_MAX];        /* the sources' hash (struct dn_sources.hash) */
    uint32_t vec;                         /* centres per filter work-item (MCS_VEC) */
    uint32_t radius;                      /* window radius the filters loop over (MCS_R) */
    double build_ms;                      /* clBuildProgram, kernels and warm-up launches */
    double warm_ms;                       /* of which the warm-up (PoCL compiles per kernel) */
};

/** A packed frame as the device sees it (lib/mcs_denoise.h geometry). */
struct dn_frame {
    cl_mem data;     /* every plane: nplanes · plane_stride floats */
    cl_mem flags;    /* [width·height] uint8 enum mcs_denoise_flag */
    cl_mem es;       /* [noffsets] spatial exponents, the window's loop order */
    cl_mem delta;    /* [noffsets] int dy·pitch + dx, the same order */
    cl_long pstride; /* floats per plane */
    cl_int pitch;    /* floats per padded row */
    cl_int origin;   /* index of image pixel (0, 0) inside a plane */
    cl_int width, height;
    cl_int xoff, pad; /* padding columns left of / rows above the image */
};

/** An image rectangle [x0, x1) × [y0, y1). */
struct dn_rect {
    uint32_t x0, y0, x1, y1;
};

/**
 * Build the program for the variants in variant_mask (bit 1u << enum mcs_variant) with the
 * given pass options: the configurations their plans use (on each variant's own layout, and
 * the budget's plan of the adaptive ones; with `fuse`, fusable pass pairs as one fused
 * configuration, dn_kernels_fused_index), plus the per-pixel kernels; create the kernels. Sources from kernel_dir when not NULL/"".
 * extra_options are appended to the build options (NULL: none). vec: centres per filter
 * work-item, DN_KERNELS_VEC_NARROW, or anything else for DN_KERNELS_VEC_WIDE (the faster on
 * AVX2 and AVX-512 alike, kernels/README.md). On failure the build log
 * has been printed; MCS_ERR_UNSUPPORTED when a plan needs a configuration the table lacks.
 */
mcs_result dn_kernels_build(struct dn_kernels *kn, struct dn_device *dev, uint32_t variant_mask,
                            const struct mcs_denoise_opts *opts, bool fuse, const char *kernel_dir,
                            const char *extra_options, uint32_t vec, char err[MCS_ERR_LEN]);

/**
 * Build the budget's program: only the filter configurations of the budget's pass U of the
 * adaptive variants in variant_mask (mcs_denoise_plan_variance_only), for a window of radius
 * r (mcs_denoise_packed_window; MCS_DENOISE_BUDGET_RADIUS_MIN ≤ r ≤ MCS_DENOISE_RADIUS), plus
 * the per-pixel kernels. The kernels take the window length at build time, so each radius is
 * its own program; the image's program (dn_kernels_build) is untouched. Errors as
 * dn_kernels_build, MCS_ERR_INVALID_ARGUMENT for r out of range.
 */
mcs_result dn_kernels_build_budget(struct dn_kernels *kn, struct dn_device *dev,
                                   uint32_t variant_mask, const struct mcs_denoise_opts *opts,
                                   uint32_t r, const char *kernel_dir, const char *extra_options,
                                   uint32_t vec, char err[MCS_ERR_LEN]);

/** Offsets of the circular window (1257 for r = 20). */
int dn_kernels_window_offsets(void);

/** Offsets of the circular window of radius r (dx² + dy² ≤ r²), and its slots (even). */
int dn_kernels_radius_offsets(uint32_t r);
int dn_kernels_radius_slots(uint32_t r);

/** Window slots the filter loops over, two at a time: the offsets rounded up to even (the
 * kernels' MCS_NOFF2); the pad slot has delta 0 and es DN_KERNELS_ES_PAD, which no pair
 * passes. The es and delta buffers hold this many entries. */
int dn_kernels_window_slots(void);
#define DN_KERNELS_ES_PAD (-1.0e30f)

/** Release every kernel and the program, and zero *k (safe on a zeroed struct and twice). */
void dn_kernels_release(struct dn_kernels *k);

/** Table index of the configuration that runs filter pass ps, or -1 when none does. */
int dn_kernels_filter_index(const struct mcs_denoise_pass *ps);

/**
 * Table index of the fused configuration that runs passes q and q + 1 of plan in one kernel
 * (mcs_denoise_plan_fusable and a matching entry: passes U and L), or -1.
 */
int dn_kernels_fused_index(const struct mcs_denoise_plan *plan, uint32_t q);

/** Whether kn holds the fused kernel of passes q and q + 1 of plan. */
bool dn_kernels_fused_ready(const struct dn_kernels *kn, const struct mcs_denoise_plan *plan,
                            uint32_t q);

/** Name of filter configuration i ("?" when out of range). */
const char *dn_kernels_filter_name(int i);

/**
 * Plane table of a pass, as its kernel reads it: filter passes
 * [feat, factor, V_k…, T_k…, JB_k…, C_k…, X_q…, Y_q…]; the discriminator
 * [tn, (s2t, vden, disc)_k…].
 * Writes at most `cap` ints into out and returns the count (0 when cap is too small).
 */
uint32_t dn_kernels_pass_table(const struct mcs_denoise_plan *plan,
                               const struct mcs_denoise_pass *ps, cl_int *out, uint32_t cap);

/**
 * Plane table of the fused kernel of passes q and q + 1: pass q's filter table, then pass
 * q + 1's V_k…, X_q…, Y_q…. Writes at most `cap` ints; returns the count (0 when cap is too
 * small or the passes have no fused configuration).
 */
uint32_t dn_kernels_fused_table(const struct mcs_denoise_plan *plan, uint32_t q, cl_int *out,
                                uint32_t cap);

/** Planes a pass writes (filter: Y_q; discriminator: each disc triple), for the
 * padding. */
uint32_t dn_kernels_pass_outputs(const struct mcs_denoise_pass *ps, cl_int *out, uint32_t cap);

/**
 * Enqueue filter pass ps over the centres of r (inside the image). `table` holds
 * dn_kernels_pass_table's ints. MCS_ERR_UNSUPPORTED when its configuration was not built.
 */
mcs_result dn_kernels_filter(const struct dn_kernels *kn, const struct dn_frame *f,
                             const struct mcs_denoise_pass *ps, cl_mem table, struct dn_rect r);

/**
 * Enqueue passes q and q + 1 of plan as their fused kernel over the centres of r; `table`
 * holds dn_kernels_fused_table's ints. MCS_ERR_UNSUPPORTED when that kernel was not built.
 */
mcs_result dn_kernels_filter_fused(const struct dn_kernels *kn, const struct dn_frame *f,
                                   const struct mcs_denoise_plan *plan, uint32_t q, cl_mem table,
                                   struct dn_rect r);

/** Enqueue the discriminator pass (all ps->ntests tests) over r. */
mcs_result dn_kernels_disc(const struct dn_kernels *kn, const struct dn_frame *f,
                           const struct mcs_denoise_pass *ps, cl_mem table, struct dn_rect r);

/**
 * Enqueue the padding fill of `nplanes` planes (indices in `planes`) for the padding cells
 * whose clamp-to-edge source lies in r: mcs_denoise_pad_fill's semantics, on the device.
 */
mcs_result dn_kernels_pad(const struct dn_kernels *kn, const struct dn_frame *f, cl_mem planes,
                          uint32_t nplanes, struct dn_rect r);

#endif
