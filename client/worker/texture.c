/*
 * texture: image decoding (stb for PNG/TGA, lib/mcs_exr for EXR) and pbrt-v3 texture
 * evaluation: uv mapping, repeat wrap, bilinear level-0 lookup, 2-D checkerboard.
 *
 * Images are stored as loaded (row 0 = top of the file); the lookup does pbrt-v3's y flip.
 * Decoding runs once per file at scene load; evaluation is allocation-free and thread-safe.
 */
#include "texture.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

#include <stb_image.h>

#include "fileio.h"
#include "mcs_exr.h"

#define TEXTURE_RGB               3        /* channels kept per pixel */
#define TEXTURE_U8_MAX            255.0f   /* 8-bit full scale */
#define TEXTURE_SRGB_LINEAR_CUT   0.04045f /* sRGB EOTF: linear segment below this code value */
#define TEXTURE_SRGB_LINEAR_SLOPE 12.92f
#define TEXTURE_SRGB_OFFSET       0.055f
#define TEXTURE_SRGB_GAMMA        2.4f
#define TEXTURE_HALF_TEXEL        0.5f /* texel centres sit at half-integers */
#define TEXTURE_MAX_CHAIN         16   /* checkerboard nesting handled by texture_eval */
#define TEXTURE_MAX_FILE_SIZE     ((size_t)1 << 30) /* bytes of a PNG/TGA file read into memory */

float texture_srgb_to_linear(float v)
{
    if (v <= TEXTURE_SRGB_LINEAR_CUT)
        return v / TEXTURE_SRGB_LINEAR_SLOPE;
    return powf((v + TEXTURE_SRGB_OFFSET) / (1.0f + TEXTURE_SRGB_OFFSET), TEXTURE_SRGB_GAMMA);
}

static mcs_result texture_fail(char *err, size_t err_len, mcs_result r, const char *path,
                               const char *why)
{
    if (err && err_len > 0)
        snprintf(err, err_len, "%s: %s", path, why);
    return r;
}

static bool texture_has_ext(const char *path, const char *ext)
{
    size_t n = strlen(path), e = strlen(ext);
    return n >= e && strcasecmp(path + n - e, ext) == 0;
}

static mcs_result texture_image_alloc(int w, int h, struct texture_image **out)
{
    if (w < 1 || h < 1 || w > TEXTURE_MAX_IMAGE_SIDE || h > TEXTURE_MAX_IMAGE_SIDE ||
        (uint64_t)w * (uint64_t)h > TEXTURE_MAX_IMAGE_PIXELS)
        return MCS_ERR_TOO_BIG;
    struct texture_image *img = calloc(1, sizeof(*img));
    if (!img)
        return MCS_ERR_OUT_OF_MEMORY;
    img->rgb = malloc((size_t)w * (size_t)h * TEXTURE_RGB * sizeof(float));
    if (!img->rgb) {
        free(img);
        return MCS_ERR_OUT_OF_MEMORY;
    }
    img->width = w;
    img->height = h;
    *out = img;
    return MCS_OK;
}

/* EXR through libmcstat (OpenEXR lives only in lib/mcs_exr.c, DESIGN.md). */
static mcs_result texture_load_exr(const char *path, struct texture_image **out, char *err,
                                   size_t err_len)
{
    char exr_err[MCS_ERR_LEN] = "";
    float *rgb = NULL;
    uint32_t w = 0, h = 0;
    mcs_result r = mcs_exr_read_rgb(path, NULL, MCS_EXR_RGB_INTERLEAVED, &rgb, &w, &h, exr_err);
    if (r != MCS_OK)
        return texture_fail(err, err_len, r, path, exr_err[0] ? exr_err : mcs_strerror(r));
    if (w < 1 || h < 1 || w > TEXTURE_MAX_IMAGE_SIDE || h > TEXTURE_MAX_IMAGE_SIDE ||
        (uint64_t)w * h > TEXTURE_MAX_IMAGE_PIXELS) {
        free(rgb);
        return texture_fail(err, err_len, MCS_ERR_TOO_BIG, path, "image too large");
    }
    struct texture_image *img = calloc(1, sizeof(*img));
    if (!img) {
        free(rgb);
        return MCS_ERR_OUT_OF_MEMORY;
    }
    img->width = (int)w;
    img->height = (int)h;
    img->rgb = rgb;
    *out = img;
    return MCS_OK;
}

/* Decoded stb pixels (TEXTURE_RGB channels) into linear float: the sRGB curve through a
 * 256-entry table (one pow per code value, not per texel), or a plain copy for HDR data. */
static void texture_from_u8(struct texture_image *img, const unsigned char *px, bool srgb)
{
    float lut[UINT8_MAX + 1];
    for (int i = 0; i <= UINT8_MAX; i++) {
        float v = (float)i / TEXTURE_U8_MAX;
        lut[i] = srgb ? texture_srgb_to_linear(v) : v;
    }
    size_t count = (size_t)img->width * (size_t)img->height * TEXTURE_RGB;
    for (size_t i = 0; i < count; i++)
        img->rgb[i] = lut[px[i]];
}

/* PNG, TGA (and whatever else stb reads) from a capped in-memory copy of the file: a special
 * file or a lying header cannot make the decoder read without bound. */
static mcs_result texture_load_stb(const char *path, bool srgb, struct texture_image **out,
                                   char *err, size_t err_len)
{
    char *buf = NULL;
    size_t len = 0;
    mcs_result r = fileio_read_all(path, TEXTURE_MAX_FILE_SIZE, &buf, &len, err, err_len);
    if (r != MCS_OK)
        return r;
    const stbi_uc *mem = (const stbi_uc *)buf;
    int w = 0, h = 0, n = 0;
    struct texture_image *img = NULL;
    if (len > INT32_MAX || !stbi_info_from_memory(mem, (int)len, &w, &h, &n)) {
        r = texture_fail(err, err_len, MCS_ERR_FILE_FORMAT, path, "not a PNG/TGA image");
        goto done;
    }
    r = texture_image_alloc(w, h, &img);
    if (r != MCS_OK) {
        texture_fail(err, err_len, r, path, mcs_strerror(r));
        goto done;
    }
    bool hdr = stbi_is_hdr_from_memory(mem, (int)len);
    void *px = hdr ? (void *)stbi_loadf_from_memory(mem, (int)len, &w, &h, &n, TEXTURE_RGB)
                   : (void *)stbi_load_from_memory(mem, (int)len, &w, &h, &n, TEXTURE_RGB);
    if (!px || w != img->width || h != img->height) {
        stbi_image_free(px);
        texture_image_destroy(&img);
        r = texture_fail(err, err_len, MCS_ERR_FILE_CORRUPT, path, stbi_failure_reason());
        goto done;
    }
    if (hdr)
        memcpy(img->rgb, px, (size_t)w * (size_t)h * TEXTURE_RGB * sizeof(float));
    else
        texture_from_u8(img, px, srgb);
    stbi_image_free(px);
    *out = img;
done:
    free(buf);
    return r;
}

mcs_result texture_image_load(const char *path, bool srgb, struct texture_image **out, char *err,
                              size_t err_len)
{
    if (!path || !out)
        return MCS_ERR_INVALID_ARGUMENT;
    *out = NULL;
    if (texture_has_ext(path, ".exr"))
        return texture_load_exr(path, out, err, err_len);
    return texture_load_stb(path, srgb, out, err, err_len);
}

void texture_image_destroy(struct texture_image **img)
{
    if (!img || !*img)
        return;
    free((*img)->rgb);
    free(*img);
    *img = NULL;
}

void texture_fini(struct texture *tex)
{
    if (!tex)
        return;
    free(tex->name);
    tex->name = NULL;
    texture_image_destroy(&tex->image);
}

/* Repeat wrap of an integer texel coordinate into [0, n). */
static inline int texture_wrap(int i, int n)
{
    int m = i % n;
    return m < 0 ? m + n : m;
}

static inline struct vec3 texture_texel(const struct texture_image *img, int x, int y)
{
    const float *p = img->rgb + ((size_t)y * (size_t)img->width + (size_t)x) * TEXTURE_RGB;
    return v3(p[0], p[1], p[2]);
}

/* Bilinear lookup at continuous file-space coordinates (x right, y down, in texels). */
static struct vec3 texture_bilerp(const struct texture_image *img, float x, float y)
{
    if (!isfinite(x) || !isfinite(y))
        return v3(0, 0, 0);
    /* Keep the argument of floorf in int range; periodicity keeps the result unchanged
       up to float resolution. */
    x = fmodf(x, (float)img->width);
    y = fmodf(y, (float)img->height);
    float fx = floorf(x), fy = floorf(y);
    float dx = x - fx, dy = y - fy;
    int x0 = texture_wrap((int)fx, img->width), x1 = texture_wrap((int)fx + 1, img->width);
    int y0 = texture_wrap((int)fy, img->height), y1 = texture_wrap((int)fy + 1, img->height);
    struct vec3 top = v3_lerp(dx, texture_texel(img, x0, y0), texture_texel(img, x1, y0));
    struct vec3 bot = v3_lerp(dx, texture_texel(img, x0, y1), texture_texel(img, x1, y1));
    return v3_lerp(dy, top, bot);
}

struct vec3 texture_image_lookup(const struct texture_image *img, float s, float t)
{
    /* pbrt-v3 flips the file so t = 0 is its bottom row: file y = (1 − t)·h − ½ */
    return texture_bilerp(img, s * (float)img->width - TEXTURE_HALF_TEXEL,
                          (1.0f - t) * (float)img->height - TEXTURE_HALF_TEXEL);
}

struct vec3 texture_image_lookup_latlong(const struct texture_image *img, float s, float t)
{
    return texture_bilerp(img, s * (float)img->width - TEXTURE_HALF_TEXEL,
                          t * (float)img->height - TEXTURE_HALF_TEXEL);
}

/* One texture at (u, v); checkerboard children are resolved by the caller's loop. */
static struct vec3 texture_eval_depth(const struct texture *textures, struct texture_ref ref,
                                      struct vec2 uv, int depth)
{
    if (ref.texture < 0 || depth > TEXTURE_MAX_CHAIN)
        return ref.value;
    const struct texture *tex = &textures[ref.texture];
    float s = tex->uscale * uv.x + tex->udelta;
    float t = tex->vscale * uv.y + tex->vdelta;
    switch (tex->type) {
    case TEXTURE_IMAGEMAP:
        return v3_scale(texture_image_lookup(tex->image, s, t), tex->scale);
    case TEXTURE_CHECKERBOARD: {
        /* pbrt-v3 Checkerboard2DTexture without antialiasing ("aamode" "none") */
        /* In float: beyond 2^24 every float is an even integer, and NaN picks tex2 */
        bool even = fmodf(floorf(s) + floorf(t), 2.0f) == 0.0f;
        return texture_eval_depth(textures, even ? tex->tex1 : tex->tex2, uv, depth + 1);
    }
    case TEXTURE_CONSTANT:
    default:
        return tex->value;
    }
}

struct vec3 texture_eval(const struct texture *textures, struct texture_ref ref, struct vec2 uv)
{
    return texture_eval_depth(textures, ref, uv, 0);
}

float texture_eval_float(const struct texture *textures, struct texture_fref ref, struct vec2 uv)
{
    if (ref.texture < 0)
        return ref.value;
    struct texture_ref r = {ref.texture, v3(ref.value, ref.value, ref.value)};
    struct vec3 c = texture_eval(textures, r, uv);
    /* Float textures store equal components except float image maps of RGB files */
    return textures[ref.texture].is_float ? v3_luminance(c) : c.x;
}
