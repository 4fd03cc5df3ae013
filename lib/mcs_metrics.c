/*
 * mcs_metrics: relMSE, MSE, RMSE, SMAPE of planar RGB images (contract in mcs_metrics.h).
 *
 * One pass over the pixels; each metric's terms are computed in double and summed with
 * Neumaier's variant of Kahan summation (Neumaier 1974), whose error does not grow with the
 * number of terms, so a 16-megapixel image gives the same digits as a long-double two-pass sum.
 * The pass is serial on purpose: the result must not depend on a thread count.
 */
#include "mcs_metrics.h"

#include <stdio.h>

#include <math.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "mcs_exr.h"
#include "mcs_exr_schema.h"
#include "mcs_frame.h"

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

/* Load the reference variance of pixel i into v[3]: 0 for a reference pixel that loaded as
 * 0 (ref_ok false) or without a variance; returns 0 when a finite pixel's variance had a
 * channel that is not finite and ≥ 0 (it then loads as 0 too). */
static int load_var(const float *var, size_t np, size_t i, int ref_ok,
                    double v[MCS_METRICS_CHANNELS])
{
    int valid = 1;
    for (int c = 0; c < MCS_METRICS_CHANNELS; c++) {
        v[c] = var && ref_ok ? var[(size_t)c * np + i] : 0.0;
        valid &= isfinite(v[c]) && v[c] >= 0.0;
    }
    if (!valid)
        for (int c = 0; c < MCS_METRICS_CHANNELS; c++)
            v[c] = 0.0;
    return valid;
}

struct sums {
    struct ksum sq;       /* Σ (x − r)² */
    struct ksum rel;      /* Σ (x − r)² / (r² + ε) */
    struct ksum smape;    /* Σ |x − r| / (|x| + |r| + ε) */
    struct ksum sq_less;  /* Σ [(x − r)² − v_r] */
    struct ksum rel_less; /* Σ [(x − r)² − v_r] / (r² + ε) */
    struct ksum ref_sq;   /* Σ v_r */
    struct ksum ref_rel;  /* Σ v_r / (r² + ε) */
};

static void add_value(struct sums *s, double x, double r, double v)
{
    const double d = x - r;
    const double d2 = d * d;
    const double den = r * r + MCS_METRICS_RELMSE_EPS;
    ksum_add(&s->sq, d2);
    ksum_add(&s->rel, d2 / den);
    ksum_add(&s->smape, fabs(d) / (fabs(x) + fabs(r) + MCS_METRICS_SMAPE_EPS));
    ksum_add(&s->sq_less, d2 - v);
    ksum_add(&s->rel_less, (d2 - v) / den);
    ksum_add(&s->ref_sq, v);
    ksum_add(&s->ref_rel, v / den);
}

/* The means of s over `values` into out; the reference-noise figures only when known. */
static void store_means(const struct sums *s, uint64_t values, int var_known,
                        struct mcs_metrics *out)
{
    const double nv = (double)values;
    out->mse = ksum_value(&s->sq) / nv;
    out->rmse = sqrt(out->mse);
    out->relmse = ksum_value(&s->rel) / nv;
    out->smape = ksum_value(&s->smape) / nv;
    out->mse_less_ref = var_known ? ksum_value(&s->sq_less) / nv : NAN;
    out->relmse_less_ref = var_known ? ksum_value(&s->rel_less) / nv : NAN;
    out->ref_mse = var_known ? ksum_value(&s->ref_sq) / nv : NAN;
    out->ref_relmse = var_known ? ksum_value(&s->ref_rel) / nv : NAN;
    out->values = values;
}

mcs_result mcs_metrics_compute_refvar(const float *test, const float *ref, const float *ref_var,
                                      uint32_t width, uint32_t height, struct mcs_metrics *out)
{
    if (!test || !ref || !out)
        return MCS_ERR_MISSING_CONTEXT;
    size_t np;
    mcs_result rc = plane_pixels(width, height, &np);
    if (rc != MCS_OK)
        return rc;
    struct sums s;
    memset(&s, 0, sizeof s);
    uint64_t test_bad = 0, ref_bad = 0, var_bad = 0;
    for (size_t i = 0; i < np; i++) {
        double x[MCS_METRICS_CHANNELS], r[MCS_METRICS_CHANNELS], v[MCS_METRICS_CHANNELS];
        test_bad += !load_pixel(test, np, i, x);
        const int ref_ok = load_pixel(ref, np, i, r);
        ref_bad += !ref_ok;
        var_bad += !load_var(ref_var, np, i, ref_ok, v);
        for (int c = 0; c < MCS_METRICS_CHANNELS; c++)
            add_value(&s, x[c], r[c], v[c]);
    }
    store_means(&s, (uint64_t)np * MCS_METRICS_CHANNELS, ref_var != NULL, out);
    out->test_nonfinite = test_bad;
    out->ref_nonfinite = ref_bad;
    out->ref_var_invalid = var_bad;
    return MCS_OK;
}

mcs_result mcs_metrics_compute(const float *test, const float *ref, uint32_t width, uint32_t height,
                               struct mcs_metrics *out)
{
    return mcs_metrics_compute_refvar(test, ref, NULL, width, height, out);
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

/* The factors from big_w × big_h down to w × h, the small size's pixels per plane *np, and a
 * new buffer *small of its three planes (freed by the caller). */
static mcs_result small_planes(uint32_t big_w, uint32_t big_h, uint32_t w, uint32_t h,
                               uint32_t f[2], size_t *np, float **small)
{
    mcs_result rc = mcs_metrics_factors(big_w, big_h, w, h, &f[0], &f[1]);
    if (rc == MCS_OK)
        rc = plane_pixels(w, h, np);
    if (rc != MCS_OK)
        return rc;
    *small = malloc(*np * MCS_METRICS_CHANNELS * sizeof **small);
    return *small ? MCS_OK : MCS_ERR_OUT_OF_MEMORY;
}

/* Downsample `big` to w × h into a new buffer *small (freed by the caller). */
static mcs_result shrink(const float *big, uint32_t big_w, uint32_t big_h, uint32_t w, uint32_t h,
                         float **small, uint64_t *nonfinite)
{
    uint32_t f[2];
    size_t np;
    mcs_result rc = small_planes(big_w, big_h, w, h, f, &np, small);
    if (rc == MCS_OK)
        rc = mcs_metrics_box_downsample(big, big_w, big_h, f[0], f[1], *small, nonfinite);
    if (rc != MCS_OK) {
        free(*small);
        *small = NULL;
    }
    return rc;
}

/* The variance of the mean of the fx × fy reference block at (x0, y0) into dst pixel o:
 * Σ v / (fx·fy)² over independent pixels, each entered as load_var does; returns how many of
 * the block's finite pixels had an invalid variance. */
static uint64_t box_block_var(const float *ref, const float *var, uint32_t width, size_t np,
                              const uint32_t at[2], const uint32_t f[2], float *dst, size_t dst_np,
                              size_t o)
{
    double acc[MCS_METRICS_CHANNELS] = {0.0, 0.0, 0.0};
    uint64_t bad = 0;
    for (uint32_t y = at[1]; y < at[1] + f[1]; y++) {
        for (uint32_t x = at[0]; x < at[0] + f[0]; x++) {
            const size_t i = (size_t)y * width + x;
            double r[MCS_METRICS_CHANNELS], v[MCS_METRICS_CHANNELS];
            bad += !load_var(var, np, i, load_pixel(ref, np, i, r), v);
            for (int c = 0; c < MCS_METRICS_CHANNELS; c++)
                acc[c] += v[c];
        }
    }
    const double k = (double)f[0] * f[1];
    for (int c = 0; c < MCS_METRICS_CHANNELS; c++)
        dst[(size_t)c * dst_np + o] = (float)(acc[c] / (k * k));
    return bad;
}

/* Downsample the reference variance (big_w × big_h, beside its image ref) to w × h into a new
 * buffer *small (freed by the caller); *invalid: source pixels with an invalid variance. */
static mcs_result shrink_var(const float *ref, const float *var, uint32_t big_w, uint32_t big_h,
                             uint32_t w, uint32_t h, float **small, uint64_t *invalid)
{
    uint32_t f[2];
    size_t np, big_np;
    mcs_result rc = plane_pixels(big_w, big_h, &big_np);
    if (rc == MCS_OK)
        rc = small_planes(big_w, big_h, w, h, f, &np, small);
    if (rc != MCS_OK)
        return rc; /* compare_big_ref frees *small */
    uint64_t bad = 0;
    for (uint32_t oy = 0; oy < h; oy++)
        for (uint32_t ox = 0; ox < w; ox++) {
            const uint32_t at[2] = {ox * f[0], oy * f[1]};
            bad += box_block_var(ref, var, big_w, big_np, at, f, *small, np, (size_t)oy * w + ox);
        }
    *invalid = bad;
    return MCS_OK;
}

/* The reference (and its variance, when given) shrunk to the test's size, then compared. */
static mcs_result compare_big_ref(const float *test, uint32_t w, uint32_t h, const float *ref,
                                  const float *ref_var, uint32_t ref_w, uint32_t ref_h,
                                  struct mcs_metrics *m)
{
    float *small = NULL, *small_var = NULL;
    uint64_t bad = 0, var_bad = 0;
    mcs_result rc = shrink(ref, ref_w, ref_h, w, h, &small, &bad);
    if (rc == MCS_OK && ref_var)
        rc = shrink_var(ref, ref_var, ref_w, ref_h, w, h, &small_var, &var_bad);
    if (rc == MCS_OK)
        rc = mcs_metrics_compute_refvar(test, small, small_var, w, h, m);
    free(small);
    free(small_var);
    /* the shrunk planes are finite by construction: count their pixels at source resolution */
    m->ref_nonfinite = bad;
    m->ref_var_invalid = var_bad;
    return rc;
}

mcs_result mcs_metrics_compare_refvar(const float *test, uint32_t test_w, uint32_t test_h,
                                      const float *ref, const float *ref_var, uint32_t ref_w,
                                      uint32_t ref_h, struct mcs_metrics *out)
{
    if (!test || !ref || !out)
        return MCS_ERR_MISSING_CONTEXT;
    if (test_w == ref_w && test_h == ref_h)
        return mcs_metrics_compute_refvar(test, ref, ref_var, test_w, test_h, out);
    const int test_big = test_w >= ref_w && test_h >= ref_h;
    const int ref_big = ref_w >= test_w && ref_h >= test_h;
    if (!test_big && !ref_big)
        return MCS_ERR_MISMATCH;
    struct mcs_metrics m;
    mcs_result rc;
    if (ref_big) {
        rc = compare_big_ref(test, test_w, test_h, ref, ref_var, ref_w, ref_h, &m);
    } else {
        float *small = NULL;
        uint64_t bad = 0;
        rc = shrink(test, test_w, test_h, ref_w, ref_h, &small, &bad);
        if (rc == MCS_OK)
            rc = mcs_metrics_compute_refvar(small, ref, ref_var, ref_w, ref_h, &m);
        free(small);
        m.test_nonfinite = bad; /* counted at source resolution, as the reference's */
    }
    if (rc != MCS_OK)
        return rc;
    *out = m;
    return MCS_OK;
}

mcs_result mcs_metrics_compare(const float *test, uint32_t test_w, uint32_t test_h,
                               const float *ref, uint32_t ref_w, uint32_t ref_h,
                               struct mcs_metrics *out)
{
    return mcs_metrics_compare_refvar(test, test_w, test_h, ref, NULL, ref_w, ref_h, out);
}

/* ---- reading a reference ------------------------------------------------------------------ */

/* The variance of each mean of frame f into a new [3·w·h] array: t0.var · scale² / n. */
static mcs_result frame_mean_var(const struct mcs_frame *f, float **out)
{
    const float *var = f->plane[0][MCS_STAT_M2];
    const size_t np = (size_t)f->width * f->height;
    float *v = malloc(np * MCS_METRICS_CHANNELS * sizeof *v);
    if (!v)
        return MCS_ERR_OUT_OF_MEMORY;
    const double s2 = f->scale * f->scale;
    for (int c = 0; c < MCS_METRICS_CHANNELS; c++)
        for (size_t i = 0; i < np; i++)
            v[(size_t)c * np + i] =
                f->n[i] ? (float)(var[(size_t)c * np + i] * s2 / f->n[i]) : (float)NAN;
    *out = v;
    return MCS_OK;
}

/* The reason a reference carries no variances, truncated to fit. */
static void no_var(struct mcs_metrics_reference *out, const char *fmt, ...) MCS_RESULT_PRINTF(2, 3);
static void no_var(struct mcs_metrics_reference *out, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(out->why_no_var, sizeof out->why_no_var, fmt, ap);
    va_end(ap);
}

/* out->var from path when it is a statistics EXR with transform 0's variance; else the
 * reason in out->why_no_var. Only running out of memory is an error. */
static mcs_result read_mean_var(const char *path, struct mcs_metrics_reference *out)
{
    char why[MCS_ERR_LEN] = "";
    struct mcs_frame f;
    if (mcs_exr_schema_read_frame(path, NULL, &f, why) != MCS_OK) {
        no_var(out, "the reference carries no variances: %s", why); /* why names the file */
        return MCS_OK;
    }
    mcs_result rc = MCS_OK;
    if (!f.plane[0][MCS_STAT_M2])
        no_var(out, "%s carries no variances (its layout %s has no t0.var)", path, f.layout.name);
    else if (f.width != out->width || f.height != out->height)
        no_var(out, "%s: its statistics (%ux%u) are not the size of its image", path, f.width,
               f.height);
    else
        rc = frame_mean_var(&f, &out->var);
    mcs_frame_fini(&f);
    return rc;
}

mcs_result mcs_metrics_reference_read(const char *path, struct mcs_metrics_reference *out,
                                      char err[MCS_ERR_LEN])
{
    if (!path || !out)
        return MCS_ERR_MISSING_CONTEXT;
    memset(out, 0, sizeof *out);
    mcs_result rc =
        mcs_exr_read_rgb(path, NULL, MCS_EXR_RGB_PLANAR, &out->rgb, &out->width, &out->height, err);
    if (rc == MCS_OK)
        rc = read_mean_var(path, out);
    if (rc != MCS_OK)
        mcs_metrics_reference_fini(out);
    return rc;
}

void mcs_metrics_reference_fini(struct mcs_metrics_reference *r)
{
    if (!r)
        return;
    free(r->rgb);
    free(r->var);
    memset(r, 0, sizeof *r);
}
