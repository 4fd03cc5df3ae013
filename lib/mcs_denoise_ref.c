/*
 * mcs_denoise_ref: the tile driver of the reference denoiser. It runs a plan's passes in
 * order, each on the tile widened by that pass's margin (so the mean pass finds its
 * neighbours' discriminators and denoised variances), and writes the tile's results out of
 * the packed domain: multiplied back by the frame scale, flagged pixels as 0.
 */
#include "mcs_denoise_ref.h"

#include <stdlib.h>

#define RGB 3

/** An image rectangle [x0, x1) × [y0, y1). */
struct rect {
    uint32_t x0, y0, x1, y1;
};

static uint32_t grow_lo(uint32_t v, uint32_t m)
{
    return v > m ? v - m : 0;
}

static uint32_t grow_hi(uint32_t v, uint32_t m, uint32_t limit)
{
    return limit - v > m ? v + m : limit;
}

static struct rect rect_grow(struct rect r, uint32_t m, const struct mcs_denoise_geom *g)
{
    return (struct rect){grow_lo(r.x0, m), grow_lo(r.y0, m), grow_hi(r.x1, m, g->width),
                         grow_hi(r.y1, m, g->height)};
}

/* The tile's results: image × s (when rgb is given), variance × var_factor (s² to unscale
 * the λ = 1 statistics, DESIGN.md; 1 to keep the frame's variance scale); flagged pixels 0. */
static void tile_store(const struct mcs_denoise_packed *pk, struct rect r, float *rgb, float *var,
                       double var_factor, struct mcs_denoise_counts *counts)
{
    const struct mcs_denoise_plan *p = &pk->plan;
    const struct mcs_denoise_geom *g = &pk->geom;
    const size_t npix = (size_t)g->width * g->height;
    const int32_t img =
        p->plane[p->plane[MCS_DENOISE_P_OUT][0] >= 0 ? MCS_DENOISE_P_OUT : MCS_DENOISE_P_MU][0];
    const int32_t vsrc = p->plane[p->var_denoised ? MCS_DENOISE_P_VARD1 : MCS_DENOISE_P_VAR1][0];
    const double s = pk->scale;
    struct mcs_denoise_counts cn = {0, 0, 0};
    for (uint32_t y = r.y0; y < r.y1; y++) {
        for (uint32_t x = r.x0; x < r.x1; x++) {
            const size_t i = (size_t)y * g->width + x;
            const ptrdiff_t at = mcs_denoise_index(g, (int32_t)x, (int32_t)y);
            const uint8_t fl = pk->flags[i];
            const bool bad = (fl & MCS_DENOISE_FLAG_NONFINITE) != 0;
            cn.nonfinite += bad;
            const bool fallback = !bad && (fl & MCS_DENOISE_FLAG_FALLBACK);
            cn.fallback += fallback;
            cn.unfiltered += !bad && !fallback && (fl & MCS_DENOISE_FLAG_NO_MEAN);
            for (int32_t c = 0; c < RGB; c++) {
                if (rgb) {
                    const float vi = mcs_denoise_plane(pk, img + c)[at];
                    rgb[(size_t)c * npix + i] = bad ? 0.0f : (float)(vi * s);
                }
                if (var) {
                    const float vv = mcs_denoise_plane(pk, vsrc + c)[at];
                    var[(size_t)c * npix + i] = bad ? 0.0f : (float)(vv * var_factor);
                }
            }
        }
    }
    if (counts)
        *counts = cn;
}

static bool rect_valid(const struct mcs_denoise_packed *pk, uint32_t x0, uint32_t y0, uint32_t x1,
                       uint32_t y1)
{
    return pk && pk->data && x0 < x1 && y0 < y1 && x1 <= pk->geom.width && y1 <= pk->geom.height;
}

static bool tile_valid(const struct mcs_denoise_packed *pk, uint32_t x0, uint32_t y0, uint32_t x1,
                       uint32_t y1, const float *rgb)
{
    return rgb && rect_valid(pk, x0, y0, x1, y1);
}

mcs_result mcs_denoise_ref_store(const struct mcs_denoise_packed *pk, uint32_t x0, uint32_t y0,
                                 uint32_t x1, uint32_t y1, float *rgb, float *var,
                                 struct mcs_denoise_counts *counts)
{
    if (!tile_valid(pk, x0, y0, x1, y1, rgb))
        return MCS_ERR_INVALID_ARGUMENT;
    tile_store(pk, (struct rect){x0, y0, x1, y1}, rgb, var, pk->scale * pk->scale, counts);
    return MCS_OK;
}

mcs_result mcs_denoise_ref_store_variance(const struct mcs_denoise_packed *pk, uint32_t x0,
                                          uint32_t y0, uint32_t x1, uint32_t y1, float *var,
                                          struct mcs_denoise_counts *counts)
{
    if (!var || !rect_valid(pk, x0, y0, x1, y1))
        return MCS_ERR_INVALID_ARGUMENT;
    tile_store(pk, (struct rect){x0, y0, x1, y1}, NULL, var, 1.0, counts);
    return MCS_OK;
}

mcs_result mcs_denoise_ref_tile(struct mcs_denoise_packed *pk, uint32_t x0, uint32_t y0,
                                uint32_t x1, uint32_t y1, float *rgb, float *var,
                                struct mcs_denoise_counts *counts)
{
    if (!tile_valid(pk, x0, y0, x1, y1, rgb))
        return MCS_ERR_INVALID_ARGUMENT;
    const struct mcs_denoise_plan *p = &pk->plan;
    const struct rect tile = {x0, y0, x1, y1};
    for (uint32_t q = 0; q < p->npasses; q++) {
        const struct rect r = rect_grow(tile, p->margin[q], &pk->geom);
        const bool fused = mcs_denoise_plan_fusable(p, q);
        const mcs_result rc =
            fused ? mcs_denoise_ref_pass_fused(pk, q, r.x0, r.y0, r.x1, r.y1)
                  : mcs_denoise_ref_pass(pk, &p->pass[q], r.x0, r.y0, r.x1, r.y1);
        if (rc != MCS_OK)
            return rc;
        q += fused; /* pass q + 1 ran in the same sweep */
    }
    tile_store(pk, tile, rgb, var, pk->scale * pk->scale, counts);
    return MCS_OK;
}

mcs_result mcs_denoise_ref_frame(struct mcs_denoise_packed *pk, float *rgb, float *var,
                                 struct mcs_denoise_counts *counts)
{
    if (!pk)
        return MCS_ERR_INVALID_ARGUMENT;
    return mcs_denoise_ref_tile(pk, 0, 0, pk->geom.width, pk->geom.height, rgb, var, counts);
}

mcs_result mcs_denoise_ref_run(const struct mcs_frame *f, enum mcs_variant v,
                               const struct mcs_denoise_opts *opts, float *rgb, float *var,
                               struct mcs_denoise_counts *counts)
{
    struct mcs_denoise_packed pk;
    mcs_result rc = mcs_denoise_pack(f, v, opts, &pk);
    if (rc != MCS_OK)
        return rc;
    rc = mcs_denoise_ref_frame(&pk, rgb, var, counts);
    mcs_denoise_packed_fini(&pk);
    return rc;
}
