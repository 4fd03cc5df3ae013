/*
 * denoise_fixture: synthetic frames for the reference-denoiser tests (test_denoise_*.c).
 *
 * Two ways to build a struct mcs_frame: by hand (fx_set_pixel writes consistent moments for
 * every transform of the layout by the delta method: μ_λ = m^λ/λ, s²_λ = s²·m^{2λ−2}), or from
 * samples through lib/mcs_stats and mcs_frame_from_stats (fx_frame_sampled), exactly as a
 * render would. Both use the mt5 layout, which serves every variant. Header-only (static
 * inline) so each test executable takes what it uses.
 */
#ifndef DENOISE_FIXTURE_H
#define DENOISE_FIXTURE_H

#include <math.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "mcs_denoise.h"
#include "mcs_denoise_ref.h"
#include "mcs_frame.h"
#include "mcs_stats.h"
#include "mcs_test.h"

#define FX_SPP         32   /* samples per pixel of the sampled frames */
#define FX_ALBEDO      0.5f /* constant G-buffers: only the statistical tests separate pixels */
#define FX_NORMAL_Z    1.0f
#define FX_RGB         3
#define FX_MAD_NORMAL  0.7978845608028654 /* E|x − μ|/σ = sqrt(2/π) for a normal */
#define FX_KURT_NORMAL 3.0

struct fx_rng {
    uint64_t s;
};

static inline uint64_t fx_next(struct fx_rng *r)
{
    uint64_t z = (r->s += 0x9E3779B97F4A7C15ull); /* splitmix64 */
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}

static inline double fx_uniform(struct fx_rng *r)
{
    return (double)(fx_next(r) >> 11) * 0x1.0p-53;
}

static inline void fx_layout(struct mcs_layout *l)
{
    assert_int_equal(mcs_layout_for_variant(MCS_VARIANT_MT5, MCS_FEATURES_DEFAULT, l), MCS_OK);
}

/** A hand-built pixel: n, per-channel mean and variance, shape and covariances. */
struct fx_pixel {
    uint32_t n;
    double mean[FX_RGB];
    double var[FX_RGB];
    double skew, kurt; /* the same in every transform */
    double cx, cy;     /* Cx/(n−1) of the untransformed data (scaled by dμ_λ/dm) */
};

static inline struct fx_pixel fx_pixel_gray(uint32_t n, double mean, double var)
{
    struct fx_pixel p = {.n = n, .skew = 0.0, .kurt = FX_KURT_NORMAL};
    for (int c = 0; c < FX_RGB; c++) {
        p.mean[c] = mean;
        p.var[c] = var;
    }
    return p;
}

/** A zeroed hand-built frame with layout l, constant features, scale 1. */
static inline void fx_frame_init_layout(struct mcs_frame *f, const struct mcs_layout *l, uint32_t w,
                                        uint32_t h)
{
    assert_int_equal(mcs_frame_init(f, l, w, h), MCS_OK);
    const size_t npix = (size_t)w * h;
    for (size_t i = 0; i < npix && f->albedo && f->normal; i++) {
        for (int c = 0; c < FX_RGB; c++) {
            f->albedo[c * npix + i] = FX_ALBEDO;
            f->normal[c * npix + i] = c == 2 ? FX_NORMAL_Z : 0.0f;
        }
    }
}

/** A zeroed hand-built frame with the mt5 layout (serves every variant). */
static inline void fx_frame_init(struct mcs_frame *f, uint32_t w, uint32_t h)
{
    struct mcs_layout l;
    fx_layout(&l);
    fx_frame_init_layout(f, &l, w, h);
}

static inline float *fx_plane(const struct mcs_frame *f, uint32_t k, enum mcs_stat s, int c)
{
    return f->plane[k][s] + (size_t)c * f->width * f->height;
}

/* Store v into plane (k, s, c) at pixel i when the layout carries that statistic. */
static inline void fx_put(const struct mcs_frame *f, uint32_t k, enum mcs_stat s, int c, size_t i,
                          double v)
{
    if (f->plane[k][s])
        fx_plane(f, k, s, c)[i] = (float)v;
}

static inline void fx_set_pixel(struct mcs_frame *f, uint32_t x, uint32_t y,
                                const struct fx_pixel *p)
{
    const size_t i = (size_t)y * f->width + x, npix = (size_t)f->width * f->height;
    f->n[i] = p->n;
    for (uint32_t k = 0; k < f->layout.ntransforms; k++) {
        const double lam = f->layout.lambda[k];
        for (int c = 0; c < FX_RGB; c++) {
            const double m = p->mean[c];
            /* dμ_λ/dm; a zero mean (all samples 0) has no spread in any transform. */
            const double dm = lam == 1.0 ? 1.0 : m > 0.0 ? pow(m, lam - 1.0) : 0.0;
            const double v = p->var[c] * dm * dm;
            fx_put(f, k, MCS_STAT_MEAN, c, i, lam == 1.0 ? m : pow(m, lam) / lam);
            fx_put(f, k, MCS_STAT_M2, c, i, v);
            fx_put(f, k, MCS_STAT_M3, c, i, p->skew);
            fx_put(f, k, MCS_STAT_M4, c, i, p->kurt);
            fx_put(f, k, MCS_STAT_CX, c, i, p->cx * dm);
            fx_put(f, k, MCS_STAT_CY, c, i, p->cy * dm);
            fx_put(f, k, MCS_STAT_M1, c, i, FX_MAD_NORMAL * sqrt(v));
        }
    }
    for (int c = 0; c < FX_RGB; c++)
        f->rgb[c * npix + i] = (float)p->mean[c];
}

/** Draws sample k of pixel (x, y); fills rgb and u, v (features are set by the fixture). */
typedef void (*fx_sampler)(const void *ctx, uint32_t x, uint32_t y, uint32_t k, struct fx_rng *r,
                           struct mcs_sample *s);

/**
 * A frame from samples: spp[i] samples of pixel i (uniform `spp_uniform` when spp is NULL),
 * radiance multiplied by k_scale, statistics through mcs_stats, frame scale `scale`, or the
 * one mcs_frame_choose_scale chooses when scale is 0. Deterministic in seed.
 */
static inline void fx_frame_sampled_at(struct mcs_frame *f, uint32_t w, uint32_t h,
                                       const uint32_t *spp, uint32_t spp_uniform, fx_sampler fn,
                                       const void *ctx, double k_scale, uint64_t seed, double scale)
{
    struct mcs_layout l;
    fx_layout(&l);
    struct mcs_stats st;
    assert_int_equal(mcs_stats_init(&st, &l, w, h), MCS_OK);
    for (uint32_t y = 0; y < h; y++) {
        for (uint32_t x = 0; x < w; x++) {
            struct fx_rng r = {seed * 0x100000001B3ull + (uint64_t)y * w + x};
            const uint32_t n = spp ? spp[(size_t)y * w + x] : spp_uniform;
            for (uint32_t k = 0; k < n; k++) {
                struct mcs_sample s;
                memset(&s, 0, sizeof s);
                s.albedo[0] = s.albedo[1] = s.albedo[2] = FX_ALBEDO;
                s.normal[2] = FX_NORMAL_Z;
                fn(ctx, x, y, k, &r, &s);
                for (int c = 0; c < FX_RGB; c++)
                    s.rgb[c] *= k_scale;
                mcs_stats_add(&st, x, y, &s);
            }
        }
    }
    assert_int_equal(mcs_frame_init(f, &l, w, h), MCS_OK);
    const double s = scale > 0.0 ? scale : mcs_frame_choose_scale(&st);
    assert_int_equal(mcs_frame_from_stats(&st, s, f), MCS_OK);
    mcs_stats_fini(&st);
}

/** fx_frame_sampled_at with the scale mcs_frame_choose_scale chooses. */
static inline void fx_frame_sampled(struct mcs_frame *f, uint32_t w, uint32_t h,
                                    const uint32_t *spp, uint32_t spp_uniform, fx_sampler fn,
                                    const void *ctx, double k_scale, uint64_t seed)
{
    fx_frame_sampled_at(f, w, h, spp, spp_uniform, fn, ctx, k_scale, seed, 0.0);
}

/** Denoised outputs of one run (frame-sized, planar). */
struct fx_out {
    float *rgb, *var;
    struct mcs_denoise_counts counts;
};

/** Denoise f with v, the guard on or off (the method without it, bit for bit). */
static inline void fx_run_guard(const struct mcs_frame *f, enum mcs_variant v, bool var_out,
                                bool guard, struct fx_out *o)
{
    const size_t n = (size_t)FX_RGB * f->width * f->height;
    o->rgb = calloc(n, sizeof *o->rgb);
    o->var = calloc(n, sizeof *o->var);
    assert_non_null(o->rgb);
    assert_non_null(o->var);
    const struct mcs_denoise_opts opts = {.variance_out = var_out, .guard_off = !guard};
    assert_int_equal(mcs_denoise_ref_run(f, v, &opts, o->rgb, o->var, &o->counts), MCS_OK);
}

/** Denoise f with v with the guard off: the exact predictions of the unguarded method. */
static inline void fx_run(const struct mcs_frame *f, enum mcs_variant v, bool var_out,
                          struct fx_out *o)
{
    fx_run_guard(f, v, var_out, false, o);
}

static inline void fx_out_free(struct fx_out *o)
{
    free(o->rgb);
    free(o->var);
    o->rgb = o->var = NULL;
}

/** Channel c of pixel (x, y) of a planar frame-sized array. */
static inline float fx_at(const float *a, const struct mcs_frame *f, int c, uint32_t x, uint32_t y)
{
    return a[(size_t)c * f->width * f->height + (size_t)y * f->width + x];
}

static inline bool fx_all_finite(const float *a, size_t n)
{
    for (size_t i = 0; i < n; i++)
        if (!isfinite(a[i]))
            return false;
    return true;
}

#endif
