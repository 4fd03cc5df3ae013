/*
 * texture: the textures of a loaded scene (constant, image map, 2-D checkerboard) and their
 * evaluation at a surface point's (u, v), following pbrt-v3.
 *
 * A material parameter is a `struct texture_ref` (RGB) or `struct texture_fref` (float): either
 * a constant or the index of a texture in the scene's texture array. Evaluation is read-only and
 * thread-safe; it never allocates. Images are decoded once at load time into linear RGB float
 * (8-bit PNG/TGA through the sRGB curve, as pbrt-v3 does for those extensions; EXR as stored).
 *
 * Conventions (pbrt-v3's UVMapping2D and MIPMap level 0):
 *   s = uscale·u + udelta,  t = vscale·v + vdelta;  wrap: repeat;  filter: bilinear, texel
 *   centres at half-integers. pbrt-v3 flips images in y on load so that t = 0 is the *bottom*
 *   row of the file; we keep file order (row 0 = top) and look up row (1 − t)·height − 0.5.
 *   No MIP-mapping: pbrt-v3 would resample non-power-of-two images and filter by ray
 *   differentials; level-0 bilinear is what an unfiltered lookup gives.
 */
#ifndef MCS_WORKER_TEXTURE_H
#define MCS_WORKER_TEXTURE_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "mcs_result.h"
#include "vecmath.h"

/** Largest image accepted as a texture or environment map (per side, pixels). */
#define TEXTURE_MAX_IMAGE_SIDE 32768
/** Largest image accepted (pixels in total): 256 Mpixel = 3 GiB of float RGB. */
#define TEXTURE_MAX_IMAGE_PIXELS (256u * 1024u * 1024u)
/** Texture index meaning "no texture: use the constant value". */
#define TEXTURE_NONE (-1)

/** A decoded image: linear RGB float, row-major, row 0 = top row of the file. */
struct texture_image {
    int width;  /* pixels, ≥ 1 */
    int height; /* pixels, ≥ 1 */
    float *rgb; /* width·height·3 floats, owned (freed by texture_image_destroy) */
};

/** An RGB material parameter: a texture index, or a constant when texture == TEXTURE_NONE. */
struct texture_ref {
    int32_t texture;   /* index into scene->textures, or TEXTURE_NONE */
    struct vec3 value; /* the constant (linear RGB, unitless reflectance or as documented) */
};

/** A float material parameter: a texture index, or a constant when texture == TEXTURE_NONE. */
struct texture_fref {
    int32_t texture; /* index into scene->textures (a float texture), or TEXTURE_NONE */
    float value;     /* the constant */
};

enum texture_type {
    TEXTURE_CONSTANT = 0,     /* "constant": `value` */
    TEXTURE_IMAGEMAP = 1,     /* "imagemap": `image` × `scale` (an image map nothing references
                                 is loaded as a TEXTURE_CONSTANT, never decoded) */
    TEXTURE_CHECKERBOARD = 2, /* "checkerboard" (dimension 2): tex1 where ⌊s⌋+⌊t⌋ is even */
};

/** One texture (an element of scene->textures, owned by the scene). A float texture stores its
 *  constant in all three components of `value`; texture_eval_float() reduces an RGB image map
 *  to luminance, as pbrt-v3 converts RGB to float. */
struct texture {
    enum texture_type type;
    bool is_float; /* declared "float" (else "spectrum"/"color": RGB) */
    char *name;    /* the Texture directive's name, owned */
    /* (u, v) → (s, t) mapping, pbrt-v3 "uv" mapping (others are rejected at load) */
    float uscale, vscale; /* default 1 (checkerboard: also 1; the scenes give 20) */
    float udelta, vdelta; /* default 0 */
    /* TEXTURE_CONSTANT */
    struct vec3 value; /* float textures: all three components equal */
    /* TEXTURE_IMAGEMAP */
    struct texture_image *image; /* owned; never NULL for an image map */
    float scale;                 /* "scale" multiplier, default 1 */
    /* TEXTURE_CHECKERBOARD: each is a constant or an *earlier* texture (no cycles) */
    struct texture_ref tex1; /* default 1 */
    struct texture_ref tex2; /* default 0 */
};

/**
 * Decode an image file into linear RGB float. .png/.tga (and anything else stb reads) go
 * through stb_image; 8-bit data is converted from sRGB to linear when `srgb` is true
 * (pbrt-v3's "gamma", default true for .png/.tga). .exr goes through lib/mcs_exr (linear,
 * `srgb` ignored). Grey images are expanded to RGB; alpha is dropped.
 * On success *out is owned by the caller (texture_image_destroy). Errors: MCS_ERR_NOT_FOUND,
 * MCS_ERR_FILE_FORMAT, MCS_ERR_FILE_CORRUPT, MCS_ERR_TOO_BIG, MCS_ERR_OUT_OF_MEMORY; a
 * message is written to err (err_len bytes) when err is not NULL.
 */
mcs_result texture_image_load(const char *path, bool srgb, struct texture_image **out, char *err,
                              size_t err_len);

/** Free an image and set *img to NULL; NULL and *img == NULL are no-ops. */
void texture_image_destroy(struct texture_image **img);

/** Bilinear, repeat-wrapped lookup at (s, t) in pbrt-v3 texture space (t = 0 is the bottom). */
struct vec3 texture_image_lookup(const struct texture_image *img, float s, float t);

/** Bilinear lookup of a lat-long environment map at (s, t) = (φ/2π, θ/π): row 0 is θ = 0
 *  (+z in light space), no flip (pbrt-v3's InfiniteAreaLight). */
struct vec3 texture_image_lookup_latlong(const struct texture_image *img, float s, float t);

/** Evaluate an RGB parameter at (u, v). `textures` is scene->textures. */
struct vec3 texture_eval(const struct texture *textures, struct texture_ref ref, struct vec2 uv);

/** Evaluate a float parameter at (u, v): a float image map gives the luminance of its texel
 *  (pbrt-v3 converts RGB to float by y()), a constant its value. */
float texture_eval_float(const struct texture *textures, struct texture_fref ref, struct vec2 uv);

/** The sRGB electro-optical transfer function (8-bit decode): [0,1] → linear [0,1]. */
float texture_srgb_to_linear(float v);

/** Free what a texture owns (name, image); the struct itself is the caller's. */
void texture_fini(struct texture *tex);

/** A constant reference (texture = TEXTURE_NONE). */
static inline struct texture_ref texture_ref_const(float r, float g, float b)
{
    struct texture_ref ref = {TEXTURE_NONE, {r, g, b}};
    return ref;
}

static inline struct texture_fref texture_fref_const(float v)
{
    struct texture_fref ref = {TEXTURE_NONE, v};
    return ref;
}

#endif
