/*
 * mcs_frame: finalized, scale-free float32 planes of one frame (see mcs_frame.h).
 *
 * from_stats is the only place where accumulators become float32: every value is finalized in
 * double (mcs_stats_moments), divided by the frame scale in double, then rounded once. Values
 * beyond float32's range saturate at ±FLT_MAX (no Inf reaches a kernel); counts beyond
 * UINT32_MAX saturate too.
 */
#include "mcs_frame.h"

#include <float.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#define LUMA_R          0.2126 /* Rec. 709 luminance weights (DESIGN.md "Samples") */
#define LUMA_G          0.7152
#define LUMA_B          0.0722
#define SCALE_NEUTRAL   1.0
#define KURTOSIS_NORMAL 3.0 /* neutral K of struct mcs_moments */
#define ALBEDO_N        3
#define NORMAL_N        3

/* The noise estimate's running sum (mcs_frame_from_stats_noise). */
struct noise_sum {
    long double sum; /* in pixel order, then channel: deterministic */
    double eps;
};

static float *plane_alloc(size_t count, int *failed)
{
    float *p = calloc(count, sizeof *p);
    if (!p)
        *failed = 1;
    return p;
}

mcs_result mcs_frame_init(struct mcs_frame *f, const struct mcs_layout *layout, uint32_t width,
                          uint32_t height)
{
    if (!f)
        return MCS_ERR_MISSING_CONTEXT;
    memset(f, 0, sizeof *f);
    if (!layout || width == 0 || height == 0)
        return MCS_ERR_INVALID_ARGUMENT;
    struct mcs_layout l = *layout;
    mcs_result r = mcs_layout_finish(&l, NULL);
    if (r != MCS_OK)
        return r;
    const size_t px = (size_t)width * height;
    if (px / width != height || px > SIZE_MAX / sizeof(float) / MCS_CHANNELS)
        return MCS_ERR_TOO_BIG;
    f->layout = l;
    f->width = width;
    f->height = height;
    f->scale = SCALE_NEUTRAL;

    int failed = 0;
    f->n = calloc(px, sizeof *f->n);
    failed |= !f->n;
    f->rgb = plane_alloc(px * MCS_CHANNELS, &failed);
    for (uint32_t k = 0; k < l.ntransforms; k++)
        for (int s = 0; s < MCS_STAT_COUNT; s++)
            if (l.plane[k][s] != MCS_LAYOUT_NO_PLANE)
                f->plane[k][s] = plane_alloc(px * MCS_CHANNELS, &failed);
    if (l.plane_albedo != MCS_LAYOUT_NO_PLANE)
        f->albedo = plane_alloc(px * ALBEDO_N, &failed);
    if (l.plane_normal != MCS_LAYOUT_NO_PLANE)
        f->normal = plane_alloc(px * NORMAL_N, &failed);
    if (l.plane_depth != MCS_LAYOUT_NO_PLANE)
        f->depth = plane_alloc(px, &failed);
    if (failed) {
        mcs_frame_fini(f);
        return MCS_ERR_OUT_OF_MEMORY;
    }
    return MCS_OK;
}

void mcs_frame_fini(struct mcs_frame *f)
{
    if (!f)
        return;
    free(f->n);
    free(f->rgb);
    for (int k = 0; k < MCS_LAYOUT_MAX_TRANSFORMS; k++)
        for (int s = 0; s < MCS_STAT_COUNT; s++)
            free(f->plane[k][s]);
    free(f->albedo);
    free(f->normal);
    free(f->depth);
    memset(f, 0, sizeof *f);
}

double mcs_frame_choose_scale(const struct mcs_stats *st)
{
    const uint32_t mean = st->layout.plane[0][MCS_STAT_MEAN];
    const size_t px = (size_t)st->width * st->height;
    double sum = 0.0; /* in pixel order: deterministic */
    for (size_t i = 0; i < px; i++) {
        const double *m = st->acc + i * st->layout.nplanes + mean;
        sum += LUMA_R * m[0] + LUMA_G * m[1] + LUMA_B * m[2];
    }
    const double s = px ? sum / (double)px : 0.0;
    return isfinite(s) && s > 0.0 ? s : SCALE_NEUTRAL;
}

/*
 * Round to float32, saturating at ±FLT_MAX (an out-of-range conversion is undefined in C); a
 * NaN (only 0/0 from a scale so small that s^2λ underflows) becomes 0.
 */
static float to_f32(double v)
{
    if (v > FLT_MAX)
        return FLT_MAX;
    if (v < -FLT_MAX)
        return -FLT_MAX;
    return isnan(v) ? 0.0f : (float)v;
}

/*
 * Multipliers per statistic for transform λ: 1/s^λ for means and first-order terms, 1/s^{2λ}
 * for s²; skewness and kurtosis are scale-free. Reciprocals, formed once per frame, spare a
 * division per stored value.
 */
static void stat_factors(double scale, double lambda, double mul[MCS_STAT_COUNT])
{
    const double s1 = mcs_pow_lambda(scale, lambda); /* the power the transform applied */
    const double inv = 1.0 / s1;
    mul[MCS_STAT_MEAN] = mul[MCS_STAT_CX] = mul[MCS_STAT_CY] = mul[MCS_STAT_M1] = inv;
    mul[MCS_STAT_M2] = 1.0 / (s1 * s1);
    mul[MCS_STAT_M3] = mul[MCS_STAT_M4] = 1.0;
}

/* The field of struct mcs_moments that plane statistic s holds (mcs_frame.h's mapping). */
static double *moment_slot(struct mcs_moments *m, int s)
{
    double *const slot[MCS_STAT_COUNT] = {&m->mean, &m->var, &m->skew, &m->kurt,
                                          &m->cx,   &m->cy,  &m->mad};
    return slot[s];
}

/* Transform k of pixel (x, y) into f; for k = 0, noise (when set) gains s²/(n·(μ² + eps)) of
 * each channel, unscaled and in double (the pixel has n > 0 samples). */
static void store_transform(const struct mcs_stats *st, uint32_t x, uint32_t y, uint32_t k,
                            const double mul[MCS_STAT_COUNT], struct mcs_frame *f,
                            struct noise_sum *noise)
{
    const size_t px = (size_t)f->width * f->height;
    const size_t i = (size_t)y * f->width + x;
    const uint64_t n = st->count[i];
    for (uint32_t c = 0; c < MCS_CHANNELS; c++) {
        struct mcs_moments m;
        mcs_stats_moments(st, x, y, k, c, &m);
        for (int s = 0; s < MCS_STAT_COUNT; s++)
            if (f->plane[k][s])
                f->plane[k][s][c * px + i] = to_f32(*moment_slot(&m, s) * mul[s]);
        if (k == 0)
            f->rgb[c * px + i] = to_f32(m.mean);
        if (k == 0 && noise && n > 0)
            noise->sum += m.var / ((double)n * (m.mean * m.mean + noise->eps));
    }
}

static void store_features(const struct mcs_stats *st, uint32_t x, uint32_t y, struct mcs_frame *f)
{
    const size_t px = (size_t)f->width * f->height;
    const size_t i = (size_t)y * f->width + x;
    float albedo[ALBEDO_N], normal[NORMAL_N], depth;
    mcs_stats_features(st, x, y, albedo, normal, &depth);
    for (int c = 0; c < ALBEDO_N; c++)
        if (f->albedo)
            f->albedo[c * px + i] = albedo[c];
    for (int c = 0; c < NORMAL_N; c++)
        if (f->normal)
            f->normal[c * px + i] = normal[c];
    if (f->depth)
        f->depth[i] = depth;
}

static mcs_result finalize(const struct mcs_stats *st, double scale, struct mcs_frame *f,
                           struct noise_sum *noise)
{
    if (!st || !f)
        return MCS_ERR_MISSING_CONTEXT;
    if (st->width != f->width || st->height != f->height ||
        !mcs_layout_equal(&st->layout, &f->layout))
        return MCS_ERR_MISMATCH;
    if (!isfinite(scale) || !(scale > 0.0))
        return MCS_ERR_INVALID_ARGUMENT;
    const struct mcs_layout *l = &st->layout;
    double mul[MCS_LAYOUT_MAX_TRANSFORMS][MCS_STAT_COUNT];
    for (uint32_t k = 0; k < l->ntransforms; k++)
        stat_factors(scale, l->lambda[k], mul[k]);

    f->scale = scale;
    memcpy(f->rejected, st->rejected, sizeof f->rejected);
    for (uint32_t y = 0; y < st->height; y++) {
        for (uint32_t x = 0; x < st->width; x++) {
            const size_t i = (size_t)y * st->width + x;
            const uint64_t n = st->count[i];
            f->n[i] = n > UINT32_MAX ? UINT32_MAX : (uint32_t)n;
            for (uint32_t k = 0; k < l->ntransforms; k++)
                store_transform(st, x, y, k, mul[k], f, noise);
            store_features(st, x, y, f);
        }
    }
    return MCS_OK;
}

mcs_result mcs_frame_from_stats(const struct mcs_stats *st, double scale, struct mcs_frame *f)
{
    return finalize(st, scale, f, NULL);
}

mcs_result mcs_frame_from_stats_noise(const struct mcs_stats *st, double scale, double eps,
                                      struct mcs_frame *f, double *noise)
{
    if (!noise)
        return MCS_ERR_MISSING_CONTEXT;
    struct noise_sum acc = {.sum = 0, .eps = eps};
    mcs_result rc = finalize(st, scale, f, &acc);
    if (rc == MCS_OK)
        *noise = (double)(acc.sum / ((long double)st->width * st->height * MCS_CHANNELS));
    return rc;
}

void mcs_frame_moments(const struct mcs_frame *f, uint32_t i, uint32_t k, uint32_t c,
                       struct mcs_moments *out)
{
    *out = (struct mcs_moments){.kurt = KURTOSIS_NORMAL};
    if (k >= f->layout.ntransforms || c >= MCS_CHANNELS)
        return;
    const size_t at = (size_t)c * f->width * f->height + i;
    for (int s = 0; s < MCS_STAT_COUNT; s++)
        if (f->plane[k][s])
            *moment_slot(out, s) = f->plane[k][s][at];
}
