/*
 * pbrt_parser: the pbrt-v3 directive interpreter that fills a struct scene.
 *
 * The parser keeps pbrt-v3's state machine: options block (camera, film, ...) until
 * WorldBegin, then the world block with its graphics-state stack (AttributeBegin/End saves
 * transform, material, area light, reverse orientation and the named material/texture scope;
 * TransformBegin/End only the transform). Directives are implemented by concept:
 * pbrt_parser.c (driver, errors, includes, transforms, options), pbrt_materials.c (Material,
 * MakeNamedMaterial, NamedMaterial, Texture), pbrt_shapes.c (Shape), pbrt_lights.c
 * (LightSource, AreaLightSource), pbrt_images.c (deferred, parallel image-map decoding). This
 * header is shared by those files only; scene.c calls pbrt_parse().
 */
#ifndef MCS_WORKER_PBRT_PARSER_H
#define MCS_WORKER_PBRT_PARSER_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "mcs_log.h"
#include "mcs_result.h"
#include "pbrt_lexer.h"
#include "pbrt_params.h"
#include "scene.h"

/* Caps (every size the file controls has one; going over is MCS_ERR_TOO_BIG). */
#define PBRT_MAX_INCLUDE_DEPTH  16         /* nested Include files */
#define PBRT_MAX_NESTING        4096       /* open AttributeBegin/TransformBegin blocks */
#define PBRT_MAX_MESHES         (1u << 22) /* triangle meshes in a scene */
#define PBRT_MAX_SPHERES        (1u << 22) /* spheres in a scene */
#define PBRT_MAX_MATERIALS      (1u << 20) /* materials (each Material directive makes one) */
#define PBRT_MAX_TEXTURES       (1u << 16) /* Texture directives */
#define PBRT_MAX_LIGHTS         (1u << 16) /* LightSource directives */
#define PBRT_MAX_FILES          (1u << 16) /* files one scene opens */
#define PBRT_MAX_NAMES          (1u << 20) /* named material/texture/coordinate-system entries */
#define PBRT_MAX_PATH           4096       /* bytes of a resolved file path */
#define PBRT_MAX_MESH_VERTICES  (1u << 27) /* per inline or PLY mesh */
#define PBRT_MAX_MESH_TRIANGLES (1u << 28)

/** Load the scene described by `path` (text == NULL) or by text/len (named `name`, relative
 *  paths against base_dir) into *scene, which the caller zeroed. Errors as scene_load; on
 *  failure *scene may hold partial content that scene_destroy-style cleanup frees. */
mcs_result pbrt_parse(struct scene *scene, const char *path, const char *text, size_t len,
                      const char *base_dir, char *err, size_t err_len);

/* ---- shared by the pbrt_*.c files --------------------------------------------------------- */

/** What AttributeBegin saves (pbrt-v3 GraphicsState plus the CTM). */
struct pbrt_gstate {
    struct mat4 ctm; /* object/light → world inside the world block */
    bool reverse_orientation;
    uint32_t material;          /* index into scene->materials */
    struct scene_emission area; /* AreaLightSource in effect (present = false: none) */
    uint32_t num_names;         /* visible named materials/textures: AttributeEnd forgets
                                   names defined inside the block (pbrt-v3 scoping) */
};

enum pbrt_block_kind {
    PBRT_BLOCK_ATTRIBUTE = 0,
    PBRT_BLOCK_TRANSFORM = 1,
    PBRT_BLOCK_OBJECT = 2, /* ObjectBegin: an attribute block whose shapes are dropped */
};

struct pbrt_block {
    enum pbrt_block_kind kind;
    struct pbrt_gstate saved;
    int line; /* of the Begin directive (for messages) */
};

enum pbrt_name_kind {
    PBRT_NAME_MATERIAL = 0,
    PBRT_NAME_TEXTURE_SPECTRUM = 1,
    PBRT_NAME_TEXTURE_FLOAT = 2,
};

struct pbrt_name {
    enum pbrt_name_kind kind;
    char *name;     /* owned */
    uint32_t index; /* into scene->materials or scene->textures */
};

struct pbrt_coordsys {
    char *name; /* owned */
    struct mat4 m;
};

/** An image map waiting to be decoded (pbrt_images.c). */
struct pbrt_pending_image {
    uint32_t texture; /* index into scene->textures */
    bool srgb;        /* decode 8-bit data through the sRGB curve */
    char *path;       /* resolved file path, owned */
    char *file;       /* the scene file of the Texture directive (messages), owned */
    int line, column; /* of the Texture directive */
};

/** Camera settings remembered until the film size is known (the end of the file). */
struct pbrt_camera_opts {
    bool seen;
    float fov_deg;
    float frame_aspect; /* "frameaspectratio", 0 = xres/yres */
    bool has_window;
    float window[4]; /* "screenwindow" */
};

struct pbrt_parser {
    struct scene *scene;
    struct pbrt_lexer *lexers;          /* PBRT_MAX_INCLUDE_DEPTH entries; [0] = entry file */
    char *dirs[PBRT_MAX_INCLUDE_DEPTH]; /* directory of each open file, owned */
    int depth;                          /* open lexers */
    char *err;                          /* SCENE-style message buffer, err_len bytes */
    size_t err_len;

    bool in_world, world_ended;
    struct pbrt_gstate gs;
    struct pbrt_block *blocks; /* open Attribute/Transform/Object blocks */
    uint32_t num_blocks, blocks_cap;
    uint32_t object_depth; /* open ObjectBegin blocks: shapes inside are dropped */

    struct pbrt_name *names; /* visible named materials and textures (scoped) */
    uint32_t num_names, names_cap;
    struct pbrt_coordsys *coordsys;
    uint32_t num_coordsys, coordsys_cap;
    struct pbrt_camera_opts camera;

    struct pbrt_pending_image *pending; /* image maps to decode after parsing */
    uint32_t num_pending, pending_cap;
    bool *tex_used; /* PBRT_MAX_TEXTURES flags: referenced by a material or texture; NULL until
                       the first reference */

    /* capacities of the scene arrays */
    uint32_t meshes_cap, spheres_cap, materials_cap, textures_cap, lights_cap, files_cap;

    /* position of the directive being processed (for warnings and errors) */
    int dir_line, dir_column;
};

/** The lexer of the file being read. */
static inline struct pbrt_lexer *pbrt_lx(struct pbrt_parser *p)
{
    return &p->lexers[p->depth - 1];
}

/** Error at (line, column) of the current file: writes "file:line:column: error: ..." and
 *  returns r. */
mcs_result pbrt_error_at(struct pbrt_parser *p, int line, int column, mcs_result r, const char *fmt,
                         ...) MCS_PRINTF(5, 6);
/** Error at the current directive. */
mcs_result pbrt_error(struct pbrt_parser *p, mcs_result r, const char *fmt, ...) MCS_PRINTF(3, 4);
/** Warning "file:line: ..." (mcs_log adds "warning:") at the current directive, counted in the
 * scene. */
void pbrt_warn(struct pbrt_parser *p, const char *fmt, ...) MCS_PRINTF(2, 3);
/** Count and print the unused parameters of a directive. */
void pbrt_warn_unused(struct pbrt_parser *p, const struct pbrt_params *ps, const char *what);

/** Resolve `rel` against the current file's directory into out (PBRT_MAX_PATH bytes). */
mcs_result pbrt_resolve_path(struct pbrt_parser *p, const char *rel, char *out);

/** Append `path` (a file the loader opens: scene text, PLY, image) to the scene's files, in
 *  open order (scene_content_hash hashes them). */
mcs_result pbrt_record_file(struct pbrt_parser *p, const char *path);

/** Read the directive's string argument (a copy into out, cap bytes). */
mcs_result pbrt_expect_string(struct pbrt_parser *p, char *out, size_t cap);

/** Grow a scene array so that element `count` fits (capacity doubles, at most `max`). */
mcs_result pbrt_reserve(struct pbrt_parser *p, void **array, uint32_t *cap, uint32_t count,
                        size_t elem_size, uint32_t max, const char *what);

/** Define a scoped name (material or texture); a later definition shadows an earlier one. */
mcs_result pbrt_name_add(struct pbrt_parser *p, enum pbrt_name_kind kind, const char *name,
                         uint32_t index);
/** Find a visible name; false when absent. */
bool pbrt_name_find(const struct pbrt_parser *p, enum pbrt_name_kind kind, const char *name,
                    uint32_t *index);

/** Read exactly n numbers, bare or inside [ ] (Translate 1 2 3, Transform [ 16 ]). */
mcs_result pbrt_expect_numbers(struct pbrt_parser *p, size_t n, double *out);

/** Parse the directive's parameter list into ps (finalised on failure). */
mcs_result pbrt_parse_params(struct pbrt_parser *p, struct pbrt_params *ps);

/** The common "Directive "type" params..." form: the string into type, then the params. */
mcs_result pbrt_expect_typed(struct pbrt_parser *p, char *type, size_t cap, struct pbrt_params *ps);

/* Directive handlers, one per pbrt directive, implemented by concept (see file header).
 * Each reads its own arguments from pbrt_lx(p). */
mcs_result pbrt_dir_identity(struct pbrt_parser *p);
mcs_result pbrt_dir_translate(struct pbrt_parser *p);
mcs_result pbrt_dir_scale(struct pbrt_parser *p);
mcs_result pbrt_dir_rotate(struct pbrt_parser *p);
mcs_result pbrt_dir_look_at(struct pbrt_parser *p);
mcs_result pbrt_dir_transform(struct pbrt_parser *p);
mcs_result pbrt_dir_concat_transform(struct pbrt_parser *p);
mcs_result pbrt_dir_coordinate_system(struct pbrt_parser *p);
mcs_result pbrt_dir_coord_sys_transform(struct pbrt_parser *p);
mcs_result pbrt_dir_reverse_orientation(struct pbrt_parser *p);
mcs_result pbrt_dir_attribute_begin(struct pbrt_parser *p);
mcs_result pbrt_dir_attribute_end(struct pbrt_parser *p);
mcs_result pbrt_dir_transform_begin(struct pbrt_parser *p);
mcs_result pbrt_dir_transform_end(struct pbrt_parser *p);
mcs_result pbrt_dir_object_begin(struct pbrt_parser *p);
mcs_result pbrt_dir_object_end(struct pbrt_parser *p);
mcs_result pbrt_dir_camera(struct pbrt_parser *p);
mcs_result pbrt_dir_film(struct pbrt_parser *p);
mcs_result pbrt_dir_integrator(struct pbrt_parser *p);
mcs_result pbrt_dir_sampler(struct pbrt_parser *p);
mcs_result pbrt_dir_ignored_options(struct pbrt_parser *p); /* PixelFilter, Accelerator */
mcs_result pbrt_dir_world_begin(struct pbrt_parser *p);
mcs_result pbrt_dir_world_end(struct pbrt_parser *p);
/** Set a named coordinate system (CoordinateSystem, and "camera"/"world" implicitly). */
mcs_result pbrt_coordsys_set(struct pbrt_parser *p, const char *name, const struct mat4 *m);
/** Close the options: default camera, screen window, film checks (end of parse). */
mcs_result pbrt_finish_options(struct pbrt_parser *p);

mcs_result pbrt_material(struct pbrt_parser *p, const char *type, struct pbrt_params *ps,
                         const char *name, uint32_t *index);
mcs_result pbrt_dir_material(struct pbrt_parser *p);
mcs_result pbrt_dir_make_named_material(struct pbrt_parser *p);
mcs_result pbrt_dir_named_material(struct pbrt_parser *p);
mcs_result pbrt_dir_texture(struct pbrt_parser *p);
mcs_result pbrt_dir_shape(struct pbrt_parser *p);
mcs_result pbrt_dir_light_source(struct pbrt_parser *p);
mcs_result pbrt_dir_area_light_source(struct pbrt_parser *p);

/** Queue the image of texture `texture` (its file must open now) for pbrt_images_decode. */
mcs_result pbrt_image_defer(struct pbrt_parser *p, uint32_t texture, const char *path, bool srgb);
/** Note that a material or texture references texture `texture`. */
mcs_result pbrt_texture_mark_used(struct pbrt_parser *p, uint32_t texture);
/** Decode the referenced queued images in parallel (end of parse). */
mcs_result pbrt_images_decode(struct pbrt_parser *p);
void pbrt_images_fini(struct pbrt_parser *p);

/** Create pbrt-v3's default material (matte, Kd 0.5) as scene->materials[0]. */
mcs_result pbrt_default_material(struct pbrt_parser *p);

#endif
