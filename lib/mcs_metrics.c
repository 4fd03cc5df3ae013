/*
 * mcs_metrics: relMSE, MSE, RMSE, SMAPE of planar RGB images (contract in mcs_metrics.h).
 *
 * One pass over the pixels; each metric's terms are computed in double and summed with
 * Neumaier's variant of Kahan summation (Neumaier 1974), whose error does not grow with the
 * number of terms, so a 16-megapixel image gives the same digits as a long-double two-pass sum.
 * The pass is serial on purpose: the result must not depend on a thread count.
 */
#include "mcs_metrics.h"

#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>

/* ---- helpers ----------------------------------------------------------------------------- */

/* A compensated sum: s + c is the running total, c collects the rounding errors of s. */
struct ksum {
    double s, c;
};

static void ksum_add(struct ksum *k, double v)
{
    const double t = k->s + v;
    if (fabs(k->s) >= fabs(v))
        k->c += (k->s - t) + v;
    else
        k->c += (v - t) + k->s;
    k->s = t;
}

static double ksum_value(const struct ksum *k)
{
    return k->s + k->c;
}

/* Pixels per plane, refusing sizes whose three float planes would not fit size_t. */
static mcs_result plane_pixels(uint32_t width, uint32_t height, size_t *np)
{
    if (width == 0 || height == 0)
        return MCS_ERR_INVALID_ARGUMENT;
    const uint64_t n = (uint64_t)width * height;
    if (n > SIZE_MAX / (MCS_METRICS_CHANNELS * sizeof(float)))
        return MCS_ERR_TOO_BIG;
    *np = (size_t)n;
    return MCS_OK;
}

/* Load pixel i of a planar image into v[3] as double; a non-finite pixel loads as 0 and
 * returns 0 (DESIGN.md: such pixels are written, and therefore measured, as 0). */
static int load_pixel(const float *img, size_t np, size_t i, double v[MCS_METRICS_CHANNELS])
{
    int finite = 1;
    for (int c = 0; c < MCS_METRICS_CHANNELS; c++) {
        v[c] = img[(size_t)c * np + i];
        finite &= isfinite(v[c]) != 0;
    }
    if (!finite)
        for (int c = 0; c < MCS_METRICS_CHANNELS; c++)
            v[c] = 0.0;
    return finite;
}

/* ---- metrics ----------------------------------------------------------------------------- */

struct sums {
    struct ksum sq;    /* Σ (x − r)² */
    struct ksum rel;   /* Σ (x − r)² / (r² + ε) */
    struct ksum smape; /* Σ |x − r| / (|x| + |r| + ε) */
};

static void add_value(struct sums *s, double x, double r)
{
    const double d = x - r;
    const double d2 = d * d;
    ksum_add(&s->sq, d2);
    ksum_add(&s->rel, d2 / (r * r + MCS_METRICS_RELMSE_EPS));
    ksum_add(&s->smape, fabs(d) / (fabs(x) + fabs(r) + MCS_METRICS_SMAPE_EPS));
}

mcs_result mcs_metrics_compute(const float *test, const float *ref, uint32_t width, uint32_t height,
                               struct mcs_metrics *out)
{
    if (!test || !ref || !out)
        return MCS_ERR_MISSING_CONTEXT;
    size_t np;
    mcs_result rc = plane_pixels(width, height, &np);
    if (rc != MCS_OK)
        return rc;
    struct sums s = {{0.0, 0.0}, {0.0, 0.0}, {0.0, 0.0}};
    uint64_t test_bad = 0, ref_bad = 0;
    for (size_t i = 0; i < np; i++) {
        double x[MCS_METRICS_CHANNELS], r[MCS_METRICS_CHANNELS];
        test_bad += !load_pixel(test, np, i, x);
        ref_bad += !load_pixel(ref, np, i, r);
        for (int c = 0; c < MCS_METRICS_CHANNELS; c++)
            add_value(&s, x[c], r[c]);
    }
    const uint64_t values = (uint64_t)np * MCS_METRICS_CHANNELS;
    out->mse = ksum_value(&s.sq) / (double)values;
    out->rmse = sqrt(out->mse);
    out->relmse = ksum_value(&s.rel) / (double)values;
    out->smape = ksum_value(&s.smape) / (double)values;
    out->values = values;
    out->test_nonfinite = test_bad;
    out->ref_nonfinite = ref_bad;
    return MCS_OK;
}

/* ---- resampling -------------------------------------------------------------------------- */

mcs_result mcs_metrics_factors(uint32_t big_w, uint32_t big_h, uint32_t w, uint32_t h, uint32_t *fx,
                               uint32_t *fy)
{
    if (!fx || !fy)
        return MCS_ERR_MISSING_CONTEXT;
    if (big_w == 0 || big_h == 0 || w == 0 || h == 0)
        return MCS_ERR_INVALID_ARGUMENT;
    if (big_w % w != 0 || big_h % h != 0)
        return MCS_ERR_MISMATCH;
    *fx = big_w / w;
    *fy = big_h / h;
    return MCS_OK;
}

/* Mean of the fx × fy block whose top-left source pixel is (x0, y0), into dst pixel o. */
static uint64_t box_block(const float *src, uint32_t width, size_t np, uint32_t x0, uint32_t y0,
                          uint32_t fx, uint32_t fy, float *dst, size_t dst_np, size_t o)
{
    double acc[MCS_METRICS_CHANNELS] = {0.0, 0.0, 0.0};
    uint64_t bad = 0;
    for (uint32_t y = y0; y < y0 + fy; y++) {
        for (uint32_t x = x0; x < x0 + fx; x++) {
            double v[MCS_METRICS_CHANNELS];
            bad += !load_pixel(src, np, (size_t)y * width + x, v);
            for (int c = 0; c < MCS_METRICS_CHANNELS; c++)
                acc[c] += v[c];
        }
    }
    const double inv = 1.0 / ((double)fx * fy);
    for (int c = 0; c < MCS_METRICS_CHANNELS; c++)
        dst[(size_t)c * dst_np + o] = (float)(acc[c] * inv);
    return bad;
}

mcs_result mcs_metrics_box_downsample(const float *src, uint32_t width, uint32_t height,
                                      uint32_t fx, uint32_t fy, float *dst, uint64_t *nonfinite)
{
    if (!src || !dst)
        return MCS_ERR_MISSING_CONTEXT;
    size_t np;
    mcs_result rc = plane_pixels(width, height, &np);
    if (rc != MCS_OK)
        return rc;
    if (fx == 0 || fy == 0)
        return MCS_ERR_INVALID_ARGUMENT;
    if (width % fx != 0 || height % fy != 0)
        return MCS_ERR_MISMATCH;
    const uint32_t ow = width / fx, oh = height / fy;
    const size_t dst_np = (size_t)ow * oh;
    uint64_t bad = 0;
    for (uint32_t oy = 0; oy < oh; oy++)
        for (uint32_t ox = 0; ox < ow; ox++)
            bad += box_block(src, width, np, ox * fx, oy * fy, fx, fy, dst, dst_np,
                             (size_t)oy * ow + ox);
    if (nonfinite)
        *nonfinite = bad;
    return MCS_OK;
}

/* Downsample `big` to w × h into a new buffer *small (freed by the caller). */
static mcs_result shrink(const float *big, uint32_t big_w, uint32_t big_h, uint32_t w, uint32_t h,
                         float **small, uint64_t *nonfinite)
{
    uint32_t fx, fy;
    size_t np;
    mcs_result rc = mcs_metrics_factors(big_w, big_h, w, h, &fx, &fy);
    if (rc == MCS_OK)
        rc = plane_pixels(w, h, &np);
    if (rc != MCS_OK)
        return rc;
    *small = malloc(np * MCS_METRICS_CHANNELS * sizeof **small);
    if (!*small)
        return MCS_ERR_OUT_OF_MEMORY;
    rc = mcs_metrics_box_downsample(big, big_w, big_h, fx, fy, *small, nonfinite);
    if (rc != MCS_OK) {
        free(*small);
        *small = NULL;
    }
    return rc;
}

mcs_result mcs_metrics_compare(const float *test, uint32_t test_w, uint32_t test_h,
                               const float *ref, uint32_t ref_w, uint32_t ref_h,
                               struct mcs_metrics *out)
{
    if (!test || !ref || !out)
        return MCS_ERR_MISSING_CONTEXT;
    if (test_w == ref_w && test_h == ref_h)
        return mcs_metrics_compute(test, ref, test_w, test_h, out);
    const int test_big = test_w >= ref_w && test_h >= ref_h;
    const int ref_big = ref_w >= test_w && ref_h >= test_h;
    if (!test_big && !ref_big)
        return MCS_ERR_MISMATCH;
    float *small = NULL;
    uint64_t bad = 0;
    mcs_result rc = test_big ? shrink(test, test_w, test_h, ref_w, ref_h, &small, &bad)
                             : shrink(ref, ref_w, ref_h, test_w, test_h, &small, &bad);
    if (rc != MCS_OK)
        return rc;
    struct mcs_metrics m;
    rc = test_big ? mcs_metrics_compute(small, ref, ref_w, ref_h, &m)
                  : mcs_metrics_compute(test, small, test_w, test_h, &m);
    free(small);
    if (rc != MCS_OK)
        return rc;
    /* the shrunk image is finite by construction: count its pixels at source resolution */
    if (test_big)
        m.test_nonfinite = bad;
    else
        m.ref_nonfinite = bad;
    *out = m;
    return MCS_OK;
}
