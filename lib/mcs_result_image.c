/*
 * mcs_result_image: lifecycle of the denoiser's output and its assembly from a frame
 * (mcs_result_image.h).
 */
#include "mcs_result_image.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "mcs_exr.h"

#define RESULT_CHANNELS 3 /* every float layer is a triple */

/* Where each float layer's pointer lives (bit 0: the denoised image). */
static const struct {
    uint32_t bit;
    size_t offset;
} planes[] = {
    {0, offsetof(struct mcs_result_image, rgb)},
    {MCS_RESULT_LAYER_NOISY, offsetof(struct mcs_result_image, noisy)},
    {MCS_RESULT_LAYER_VARIANCE, offsetof(struct mcs_result_image, variance)},
    {MCS_RESULT_LAYER_DENOISED_VARIANCE, offsetof(struct mcs_result_image, denoised_variance)},
    {MCS_RESULT_LAYER_ALBEDO, offsetof(struct mcs_result_image, albedo)},
    {MCS_RESULT_LAYER_NORMAL, offsetof(struct mcs_result_image, normal)},
};
#define N_PLANES (sizeof planes / sizeof planes[0])

static float **plane_at(struct mcs_result_image *img, size_t k)
{
    return (float **)((char *)img + planes[k].offset);
}

static float *plane_value(const struct mcs_result_image *img, size_t k)
{
    return *(float *const *)((const char *)img + planes[k].offset);
}

float *mcs_result_image_layer(const struct mcs_result_image *img, uint32_t layer)
{
    for (size_t k = 0; img && k < N_PLANES; k++)
        if (planes[k].bit == layer)
            return plane_value(img, k);
    return NULL;
}

mcs_result mcs_result_image_init(struct mcs_result_image *img, uint32_t width, uint32_t height,
                                 uint32_t layers)
{
    if (!img)
        return MCS_ERR_MISSING_CONTEXT;
    memset(img, 0, sizeof *img);
    if (width == 0 || height == 0 || (layers & ~MCS_RESULT_LAYERS_ALL))
        return MCS_ERR_INVALID_ARGUMENT;
    if (width > MCS_EXR_DEFAULT_MAX_DIM || height > MCS_EXR_DEFAULT_MAX_DIM)
        return MCS_ERR_TOO_BIG;
    const size_t px = (size_t)width * height;
    img->width = width;
    img->height = height;
    img->scale = 1.0;
    img->denoise_seconds = -1.0;
    bool failed = false;
    for (size_t k = 0; k < N_PLANES; k++) {
        if (planes[k].bit && !(layers & planes[k].bit))
            continue;
        float **p = plane_at(img, k);
        *p = calloc(px * RESULT_CHANNELS, sizeof **p);
        failed |= !*p;
    }
    if (layers & MCS_RESULT_LAYER_COUNT) {
        img->n = calloc(px, sizeof *img->n);
        failed |= !img->n;
    }
    if (failed) {
        mcs_result_image_fini(img);
        return MCS_ERR_OUT_OF_MEMORY;
    }
    return MCS_OK;
}

void mcs_result_image_fini(struct mcs_result_image *img)
{
    if (!img)
        return;
    for (size_t k = 0; k < N_PLANES; k++)
        free(*plane_at(img, k));
    free(img->n);
    memset(img, 0, sizeof *img);
}

uint32_t mcs_result_image_layers(const struct mcs_result_image *img)
{
    uint32_t m = 0;
    for (size_t k = 0; img && k < N_PLANES; k++)
        m |= plane_value(img, k) ? planes[k].bit : 0;
    return img && img->n ? m | MCS_RESULT_LAYER_COUNT : m;
}

double mcs_result_image_variance(const struct mcs_result_image *img, const float *plane, size_t i)
{
    return (double)plane[i] * img->scale * img->scale;
}

uint32_t mcs_result_image_layers_for(const struct mcs_frame *f, bool denoise_variance)
{
    uint32_t layers = MCS_RESULT_LAYER_NOISY | MCS_RESULT_LAYER_COUNT;
    if (f->plane[0][MCS_STAT_M2]) {
        layers |= MCS_RESULT_LAYER_VARIANCE;
        if (denoise_variance)
            layers |= MCS_RESULT_LAYER_DENOISED_VARIANCE;
    }
    if (f->albedo)
        layers |= MCS_RESULT_LAYER_ALBEDO;
    if (f->normal)
        layers |= MCS_RESULT_LAYER_NORMAL;
    return layers;
}

static void copy_plane(float *dst, const float *src, size_t n)
{
    if (dst && src)
        memcpy(dst, src, n * sizeof *dst);
}

mcs_result mcs_result_image_copy_frame(struct mcs_result_image *img, const struct mcs_frame *f)
{
    if (!img || !f)
        return MCS_ERR_MISSING_CONTEXT;
    if (img->width != f->width || img->height != f->height)
        return MCS_ERR_MISMATCH;
    const size_t npix = (size_t)f->width * f->height;
    const size_t nrgb = npix * RESULT_CHANNELS;
    copy_plane(img->noisy, f->rgb, nrgb);
    /* The frame's λ = 1 M2 plane is s² / scale² already: the result keeps that scale. */
    copy_plane(img->variance, f->plane[0][MCS_STAT_M2], nrgb);
    copy_plane(img->albedo, f->albedo, nrgb);
    copy_plane(img->normal, f->normal, nrgb);
    if (img->n && f->n)
        memcpy(img->n, f->n, npix * sizeof *img->n);
    img->scale = f->scale;
    img->spp = f->spp;
    return MCS_OK;
}

uint64_t mcs_result_image_nonfinite_total(const struct mcs_result_image *img)
{
    if (!img)
        return 0;
    const size_t px = (size_t)img->width * img->height;
    uint64_t total = img->nonfinite;
    for (size_t i = 0; i < px; i++) {
        bool bad = false;
        for (size_t k = 0; k < N_PLANES && !bad; k++) {
            const float *p = plane_value(img, k);
            for (int c = 0; p && c < RESULT_CHANNELS; c++)
                bad |= !isfinite(p[(size_t)c * px + i]);
        }
        total += bad;
    }
    return total;
}
