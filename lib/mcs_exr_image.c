/*
 * mcs_exr_image: struct mcs_exr_image (mcs_exr.h): channel and attribute lists.
 */
#include "mcs_exr_internal.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* ---- images and attributes --------------------------------------------------------------- */

mcs_result mcs_exr_image_init(struct mcs_exr_image *img, uint32_t width, uint32_t height,
                              char err[MCS_ERR_LEN])
{
    if (!img)
        return MCS_ERR_MISSING_CONTEXT;
    memset(img, 0, sizeof *img);
    if (width < 1 || height < 1)
        return mcs_fail(err, MCS_ERR_INVALID_ARGUMENT, "image size %ux%u is empty", width, height);
    if (width > MCS_EXR_DEFAULT_MAX_DIM || height > MCS_EXR_DEFAULT_MAX_DIM)
        return mcs_fail(err, MCS_ERR_TOO_BIG, "image size %ux%u exceeds %u per side", width, height,
                        MCS_EXR_DEFAULT_MAX_DIM);
    img->width = width;
    img->height = height;
    return MCS_OK;
}

void mcs_exr_image_fini(struct mcs_exr_image *img)
{
    if (!img)
        return;
    for (uint32_t i = 0; i < img->nchannels; i++)
        if (img->channels[i].owned)
            free(img->channels[i].data);
    for (uint32_t i = 0; i < img->nattrs; i++)
        free(img->attrs[i].s);
    free(img->channels);
    free(img->attrs);
    memset(img, 0, sizeof *img);
}

struct mcs_exr_channel *mcs_exr_image_find(const struct mcs_exr_image *img, const char *name)
{
    if (!img || !name)
        return NULL;
    for (uint32_t i = 0; i < img->nchannels; i++)
        if (strcmp(img->channels[i].name, name) == 0)
            return &img->channels[i];
    return NULL;
}

/* Grow an array of `size`-byte entries to hold one more, doubling up to `limit` entries. */
static mcs_result grow(void **arr, uint32_t *cap, uint32_t used, uint32_t limit, size_t size)
{
    enum { FIRST_CAPACITY = 8 };
    if (used < *cap)
        return MCS_OK;
    if (used >= limit)
        return MCS_ERR_TOO_BIG;
    uint32_t ncap = *cap ? *cap * 2 : FIRST_CAPACITY;
    if (ncap > limit)
        ncap = limit;
    void *p = realloc(*arr, (size_t)ncap * size);
    if (!p)
        return MCS_ERR_OUT_OF_MEMORY;
    *arr = p;
    *cap = ncap;
    return MCS_OK;
}

mcs_result mcs_exr_image_add_channel(struct mcs_exr_image *img, const char *name,
                                     enum mcs_exr_pixel type, void *data,
                                     struct mcs_exr_channel **out, char err[MCS_ERR_LEN])
{
    if (!img)
        return MCS_ERR_MISSING_CONTEXT;
    if (!mcs_exr_valid_name(name) || (unsigned)type > MCS_EXR_UINT)
        return mcs_fail(err, MCS_ERR_INVALID_ARGUMENT, "invalid channel name or type");
    if (mcs_exr_image_find(img, name))
        return mcs_fail(err, MCS_ERR_INVALID_ARGUMENT, "channel %s added twice", name);
    void *arr = img->channels;
    mcs_result r = grow(&arr, &img->channel_cap, img->nchannels, MCS_EXR_DEFAULT_MAX_CHANNELS,
                        sizeof *img->channels);
    img->channels = arr;
    if (r != MCS_OK)
        return mcs_fail(err, r, "channel %s: more than %u channels or out of memory", name,
                        MCS_EXR_DEFAULT_MAX_CHANNELS);
    bool owned = false;
    if (!data) {
        data = calloc(mcs_exr_plane_elems(img), EXR_ELEM_BYTES);
        if (!data)
            return mcs_fail(err, MCS_ERR_OUT_OF_MEMORY, "channel %s: out of memory", name);
        owned = true;
    }
    struct mcs_exr_channel *ch = &img->channels[img->nchannels++];
    memset(ch, 0, sizeof *ch);
    snprintf(ch->name, sizeof ch->name, "%s", name);
    ch->type = type;
    ch->data = data;
    ch->owned = owned;
    if (out)
        *out = ch;
    return MCS_OK;
}

static struct mcs_exr_attr *find_attr(const struct mcs_exr_image *img, const char *name)
{
    for (uint32_t i = 0; i < img->nattrs; i++)
        if (strcmp(img->attrs[i].name, name) == 0)
            return &img->attrs[i];
    return NULL;
}

/* The entry for `name`, emptied (string freed), or a new one; NULL when full or invalid. */
static struct mcs_exr_attr *slot_attr(struct mcs_exr_image *img, const char *name, mcs_result *r)
{
    *r = MCS_ERR_INVALID_ARGUMENT;
    if (!img || !mcs_exr_valid_name(name) || mcs_exr_reserved_attr(name))
        return NULL;
    struct mcs_exr_attr *a = find_attr(img, name);
    if (!a) {
        void *arr = img->attrs;
        *r = grow(&arr, &img->attr_cap, img->nattrs, MCS_EXR_MAX_ATTRS, sizeof *img->attrs);
        img->attrs = arr;
        if (*r != MCS_OK)
            return NULL;
        a = &img->attrs[img->nattrs++];
        memset(a, 0, sizeof *a);
        snprintf(a->name, sizeof a->name, "%s", name);
    }
    free(a->s);
    a->s = NULL;
    *r = MCS_OK;
    return a;
}

mcs_result mcs_exr_image_set_string(struct mcs_exr_image *img, const char *name, const char *value)
{
    if (!value || strnlen(value, MCS_EXR_ATTR_STRING_MAX) >= MCS_EXR_ATTR_STRING_MAX)
        return MCS_ERR_INVALID_ARGUMENT;
    char *copy = strdup(value);
    if (!copy)
        return MCS_ERR_OUT_OF_MEMORY;
    mcs_result r;
    struct mcs_exr_attr *a = slot_attr(img, name, &r);
    if (!a) {
        free(copy);
        return r;
    }
    a->type = MCS_EXR_ATTR_STRING;
    a->s = copy;
    return MCS_OK;
}

mcs_result mcs_exr_image_set_int(struct mcs_exr_image *img, const char *name, int32_t value)
{
    mcs_result r;
    struct mcs_exr_attr *a = slot_attr(img, name, &r);
    if (a) {
        a->type = MCS_EXR_ATTR_INT;
        a->i = value;
    }
    return r;
}

mcs_result mcs_exr_image_set_double(struct mcs_exr_image *img, const char *name, double value)
{
    mcs_result r;
    struct mcs_exr_attr *a = slot_attr(img, name, &r);
    if (a) {
        a->type = MCS_EXR_ATTR_DOUBLE;
        a->d = value;
    }
    return r;
}

static const struct mcs_exr_attr *typed_attr(const struct mcs_exr_image *img, const char *name,
                                             enum mcs_exr_attr_type type, mcs_result *r)
{
    const struct mcs_exr_attr *a = img && name ? find_attr(img, name) : NULL;
    *r = !a ? MCS_ERR_NOT_FOUND : a->type != type ? MCS_ERR_FILE_FORMAT : MCS_OK;
    return *r == MCS_OK ? a : NULL;
}

mcs_result mcs_exr_image_get_string(const struct mcs_exr_image *img, const char *name,
                                    const char **value)
{
    mcs_result r;
    const struct mcs_exr_attr *a = typed_attr(img, name, MCS_EXR_ATTR_STRING, &r);
    if (a)
        *value = a->s;
    return r;
}

mcs_result mcs_exr_image_get_int(const struct mcs_exr_image *img, const char *name, int32_t *value)
{
    mcs_result r;
    const struct mcs_exr_attr *a = typed_attr(img, name, MCS_EXR_ATTR_INT, &r);
    if (a)
        *value = a->i;
    return r;
}

mcs_result mcs_exr_image_get_double(const struct mcs_exr_image *img, const char *name,
                                    double *value)
{
    mcs_result r;
    const struct mcs_exr_attr *a = typed_attr(img, name, MCS_EXR_ATTR_DOUBLE, &r);
    if (a)
        *value = a->d;
    return r;
}
