/*
 * pbrt_images: deferred decoding of image-map textures.
 *
 * pbrt-v3 decodes each image at its Texture directive. Here the directive only checks that the
 * file can be opened (so a missing file is still an error at its line) and queues it; after the
 * whole file is parsed, the images that some material or texture references are decoded in
 * parallel (OpenMP), and unreferenced ones (staircase's bump map, for one) are never decoded.
 * Errors are reported for the first failing texture in file order, at its directive.
 */
#include "pbrt_parser.h"

#include "fileio.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

mcs_result pbrt_image_defer(struct pbrt_parser *p, uint32_t texture, const char *path, bool srgb)
{
    char msg[SCENE_ERR_LEN] = "";
    mcs_result r = fileio_check_regular(path, msg, sizeof msg);
    if (r != MCS_OK)
        return pbrt_error(p, r, "Texture \"%s\": %s", p->scene->textures[texture].name, msg);
    r = pbrt_record_file(p, path);
    if (r != MCS_OK)
        return r;
    r = pbrt_reserve(p, (void **)&p->pending, &p->pending_cap, p->num_pending,
                                sizeof(*p->pending), PBRT_MAX_TEXTURES, "image maps");
    if (r != MCS_OK)
        return r;
    struct pbrt_pending_image *pi = &p->pending[p->num_pending];
    pi->texture = texture;
    pi->srgb = srgb;
    pi->line = p->dir_line;
    pi->column = p->dir_column;
    pi->path = strdup(path);
    pi->file = strdup(pbrt_lx(p)->name); /* the lexer is gone when decoding runs */
    p->num_pending++;
    return pi->path && pi->file ? MCS_OK : MCS_ERR_OUT_OF_MEMORY;
}

mcs_result pbrt_texture_mark_used(struct pbrt_parser *p, uint32_t texture)
{
    if (!p->tex_used) {
        p->tex_used = calloc(PBRT_MAX_TEXTURES, sizeof(*p->tex_used));
        if (!p->tex_used)
            return MCS_ERR_OUT_OF_MEMORY;
    }
    p->tex_used[texture] = true;
    return MCS_OK;
}

void pbrt_images_fini(struct pbrt_parser *p)
{
    for (uint32_t i = 0; i < p->num_pending; i++) {
        free(p->pending[i].path);
        free(p->pending[i].file);
    }
    free(p->pending);
    free(p->tex_used);
    p->pending = NULL;
    p->tex_used = NULL;
    p->num_pending = 0;
}

static bool images_used(const struct pbrt_parser *p, const struct pbrt_pending_image *pi)
{
    return p->tex_used && p->tex_used[pi->texture];
}

/* Hand the decoded images to their textures; the first failure (in file order) is the
 * error. Unreferenced image maps become constants: nothing evaluates them. */
static mcs_result images_assign(struct pbrt_parser *p, struct texture_image **imgs,
                                const mcs_result *res, char (*msgs)[SCENE_ERR_LEN])
{
    mcs_result r = MCS_OK;
    for (uint32_t i = 0; i < p->num_pending; i++) {
        const struct pbrt_pending_image *pi = &p->pending[i];
        struct texture *tex = &p->scene->textures[pi->texture];
        tex->image = imgs[i];
        if (!images_used(p, pi)) {
            tex->type = TEXTURE_CONSTANT;
            mcs_log_debug("%s:%d: Texture \"%s\" is never used; not decoded", pi->file, pi->line,
                          tex->name);
        } else if (res[i] != MCS_OK && r == MCS_OK) {
            r = res[i];
            snprintf(p->err, p->err_len, "%s:%d:%d: error: Texture \"%s\": %s", pi->file, pi->line,
                     pi->column, tex->name, msgs[i][0] ? msgs[i] : mcs_strerror(r));
        }
    }
    return r;
}

mcs_result pbrt_images_decode(struct pbrt_parser *p)
{
    uint32_t n = p->num_pending;
    if (n == 0)
        return MCS_OK;
    struct texture_image **imgs = calloc(n, sizeof(*imgs));
    mcs_result *res = calloc(n, sizeof(*res));
    char(*msgs)[SCENE_ERR_LEN] = calloc(n, sizeof(*msgs));
    mcs_result r = imgs && res && msgs ? MCS_OK : MCS_ERR_OUT_OF_MEMORY;
    if (r == MCS_OK) {
        /* Decoders are independent (stb and mcs_exr keep no shared state per image) */
#pragma omp parallel for schedule(dynamic, 1)
        for (int64_t i = 0; i < (int64_t)n; i++)
            if (images_used(p, &p->pending[i]))
                res[i] = texture_image_load(p->pending[i].path, p->pending[i].srgb, &imgs[i],
                                            msgs[i], SCENE_ERR_LEN);
        r = images_assign(p, imgs, res, msgs);
    }
    free(imgs);
    free(res);
    free(msgs);
    return r;
}
