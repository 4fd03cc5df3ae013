/*
 * pbrt_transform: the transform directives and the block stack of the pbrt-v3 interpreter.
 *
 * pbrt-v3 semantics: Translate/Scale/Rotate/LookAt/ConcatTransform post-multiply the current
 * transformation matrix (CTM = CTM · M); Transform *replaces* it; the 16 numbers of Transform
 * and ConcatTransform are column-major (translation in elements 12–14). AttributeBegin saves
 * the whole graphics state, TransformBegin only the CTM; each End must close its own kind.
 */
#include "pbrt_parser.h"

#include <float.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#define TRANSFORM_NUM_ELEMS 16 /* numbers of a 4×4 matrix */
#define LOOKAT_NUM_ELEMS    9  /* eye, look, up */

/* A CTM entry beyond FLT_MAX becomes Inf in the float geometry: refuse it at its directive
   (numbers are each finite floats, but a product of transforms can still overflow). */
static mcs_result transform_set(struct pbrt_parser *p, const struct mat4 *m)
{
    for (int row = 0; row < 4; row++)
        for (int col = 0; col < 4; col++)
            if (!(fabs(m->m[row][col]) <= FLT_MAX))
                return pbrt_error(p, MCS_ERR_SCENE_SEMANTIC,
                                  "the transformation matrix leaves the float range "
                                  "(element [%d][%d] = %g)",
                                  row, col, m->m[row][col]);
    p->gs.ctm = *m;
    return MCS_OK;
}

static mcs_result transform_post(struct pbrt_parser *p, const struct mat4 *m)
{
    struct mat4 product = m4_mul(&p->gs.ctm, m);
    return transform_set(p, &product);
}

mcs_result pbrt_dir_identity(struct pbrt_parser *p)
{
    p->gs.ctm = m4_identity();
    return MCS_OK;
}

/* Translate and Scale: three numbers into a matrix, post-multiplied. */
static mcs_result transform_vec3_op(struct pbrt_parser *p,
                                    struct mat4 (*make)(double x, double y, double z))
{
    double v[3];
    mcs_result r = pbrt_expect_numbers(p, 3, v);
    if (r != MCS_OK)
        return r;
    struct mat4 m = make(v[0], v[1], v[2]);
    return transform_post(p, &m);
}

mcs_result pbrt_dir_translate(struct pbrt_parser *p)
{
    return transform_vec3_op(p, m4_translate);
}

mcs_result pbrt_dir_scale(struct pbrt_parser *p)
{
    return transform_vec3_op(p, m4_scale);
}

mcs_result pbrt_dir_rotate(struct pbrt_parser *p)
{
    double v[4];
    mcs_result r = pbrt_expect_numbers(p, 4, v);
    if (r != MCS_OK)
        return r;
    struct mat4 m = m4_rotate(v[0], v[1], v[2], v[3]);
    return transform_post(p, &m);
}

/* pbrt-v3 LookAt: a camera at `eye` looking at `look`, +y towards `up`; the matrix is the
 * inverse of the camera-to-world frame (columns right, up', dir, eye). */
mcs_result pbrt_dir_look_at(struct pbrt_parser *p)
{
    double v[LOOKAT_NUM_ELEMS];
    mcs_result r = pbrt_expect_numbers(p, LOOKAT_NUM_ELEMS, v);
    if (r != MCS_OK)
        return r;
    struct vec3 eye = v3((float)v[0], (float)v[1], (float)v[2]);
    struct vec3 look = v3((float)v[3], (float)v[4], (float)v[5]);
    struct vec3 up = v3_normalize(v3((float)v[6], (float)v[7], (float)v[8]));
    struct vec3 dir = v3_normalize(v3_sub(look, eye));
    struct vec3 right = v3_cross(up, dir);
    if (v3_length(right) == 0.0f) {
        pbrt_warn(p, "LookAt: 'up' is parallel to the viewing direction; ignored");
        return MCS_OK;
    }
    right = v3_normalize(right);
    struct vec3 new_up = v3_cross(dir, right);
    struct vec3 cols[4] = {right, new_up, dir, eye};
    struct mat4 cam_to_world = m4_identity(), world_to_cam;
    for (int c = 0; c < 4; c++) {
        cam_to_world.m[0][c] = cols[c].x;
        cam_to_world.m[1][c] = cols[c].y;
        cam_to_world.m[2][c] = cols[c].z;
    }
    if (!m4_inverse(&cam_to_world, &world_to_cam))
        return pbrt_error(p, MCS_ERR_SCENE_SEMANTIC, "LookAt gives a singular matrix");
    return transform_post(p, &world_to_cam);
}

/* 16 column-major numbers (pbrt-v3 transposes the list it reads). */
static mcs_result transform_read(struct pbrt_parser *p, struct mat4 *m)
{
    double v[TRANSFORM_NUM_ELEMS];
    mcs_result r = pbrt_expect_numbers(p, TRANSFORM_NUM_ELEMS, v);
    if (r != MCS_OK)
        return r;
    for (int row = 0; row < 4; row++)
        for (int col = 0; col < 4; col++)
            m->m[row][col] = v[col * 4 + row];
    return MCS_OK;
}

mcs_result pbrt_dir_transform(struct pbrt_parser *p)
{
    struct mat4 m;
    mcs_result r = transform_read(p, &m);
    return r == MCS_OK ? transform_set(p, &m) : r;
}

mcs_result pbrt_dir_concat_transform(struct pbrt_parser *p)
{
    struct mat4 m;
    mcs_result r = transform_read(p, &m);
    return r == MCS_OK ? transform_post(p, &m) : r;
}

mcs_result pbrt_coordsys_set(struct pbrt_parser *p, const char *name, const struct mat4 *m)
{
    for (uint32_t i = 0; i < p->num_coordsys; i++)
        if (strcmp(p->coordsys[i].name, name) == 0) {
            p->coordsys[i].m = *m;
            return MCS_OK;
        }
    mcs_result r = pbrt_reserve(p, (void **)&p->coordsys, &p->coordsys_cap, p->num_coordsys,
                                sizeof(*p->coordsys), PBRT_MAX_NAMES, "coordinate systems");
    if (r != MCS_OK)
        return r;
    char *copy = strdup(name);
    if (!copy)
        return MCS_ERR_OUT_OF_MEMORY;
    p->coordsys[p->num_coordsys].name = copy;
    p->coordsys[p->num_coordsys].m = *m;
    p->num_coordsys++;
    return MCS_OK;
}

mcs_result pbrt_dir_coordinate_system(struct pbrt_parser *p)
{
    char name[PBRT_MAX_TOKEN_LEN + 1];
    mcs_result r = pbrt_expect_string(p, name, sizeof(name));
    if (r != MCS_OK)
        return r;
    return pbrt_coordsys_set(p, name, &p->gs.ctm);
}

mcs_result pbrt_dir_coord_sys_transform(struct pbrt_parser *p)
{
    char name[PBRT_MAX_TOKEN_LEN + 1];
    mcs_result r = pbrt_expect_string(p, name, sizeof(name));
    if (r != MCS_OK)
        return r;
    for (uint32_t i = 0; i < p->num_coordsys; i++)
        if (strcmp(p->coordsys[i].name, name) == 0) {
            p->gs.ctm = p->coordsys[i].m;
            return MCS_OK;
        }
    pbrt_warn(p, "CoordSysTransform: unknown coordinate system \"%s\"; ignored", name);
    return MCS_OK;
}

mcs_result pbrt_dir_reverse_orientation(struct pbrt_parser *p)
{
    p->gs.reverse_orientation = !p->gs.reverse_orientation;
    return MCS_OK;
}

/* ---- blocks -------------------------------------------------------------------------------- */

static const char *block_begin_name(enum pbrt_block_kind k)
{
    return k == PBRT_BLOCK_ATTRIBUTE   ? "AttributeBegin"
           : k == PBRT_BLOCK_TRANSFORM ? "TransformBegin"
                                       : "ObjectBegin";
}

static mcs_result block_push(struct pbrt_parser *p, enum pbrt_block_kind kind)
{
    if (p->num_blocks >= PBRT_MAX_NESTING)
        return pbrt_error(p, MCS_ERR_TOO_BIG, "%s nested deeper than %d blocks",
                          block_begin_name(kind), PBRT_MAX_NESTING);
    mcs_result r = pbrt_reserve(p, (void **)&p->blocks, &p->blocks_cap, p->num_blocks,
                                sizeof(*p->blocks), PBRT_MAX_NESTING, "open blocks");
    if (r != MCS_OK)
        return r;
    struct pbrt_block *b = &p->blocks[p->num_blocks++];
    b->kind = kind;
    b->saved = p->gs;
    b->saved.num_names = p->num_names;
    b->line = p->dir_line;
    return MCS_OK;
}

/* Close the innermost block, which must be of `kind`; restore what its Begin saved. */
static mcs_result block_pop(struct pbrt_parser *p, enum pbrt_block_kind kind, const char *end)
{
    if (p->num_blocks == 0)
        return pbrt_error(p, MCS_ERR_SCENE_SEMANTIC, "%s without a matching %s", end,
                          block_begin_name(kind));
    struct pbrt_block *b = &p->blocks[p->num_blocks - 1];
    if (b->kind != kind)
        return pbrt_error(p, MCS_ERR_SCENE_SEMANTIC, "%s closes the %s of line %d", end,
                          block_begin_name(b->kind), b->line);
    p->num_blocks--;
    if (kind == PBRT_BLOCK_TRANSFORM) {
        p->gs.ctm = b->saved.ctm;
        return MCS_OK;
    }
    /* Names defined inside the block go out of scope (pbrt-v3 GraphicsState maps) */
    while (p->num_names > b->saved.num_names)
        free(p->names[--p->num_names].name);
    p->gs = b->saved;
    return MCS_OK;
}

mcs_result pbrt_dir_attribute_begin(struct pbrt_parser *p)
{
    return block_push(p, PBRT_BLOCK_ATTRIBUTE);
}

mcs_result pbrt_dir_attribute_end(struct pbrt_parser *p)
{
    return block_pop(p, PBRT_BLOCK_ATTRIBUTE, "AttributeEnd");
}

mcs_result pbrt_dir_transform_begin(struct pbrt_parser *p)
{
    return block_push(p, PBRT_BLOCK_TRANSFORM);
}

mcs_result pbrt_dir_transform_end(struct pbrt_parser *p)
{
    return block_pop(p, PBRT_BLOCK_TRANSFORM, "TransformEnd");
}

/* Instancing is not supported: the shapes of an object definition are dropped (rendering them
 * in place would put them where no ObjectInstance asked for them). */
mcs_result pbrt_dir_object_begin(struct pbrt_parser *p)
{
    char name[PBRT_MAX_TOKEN_LEN + 1];
    mcs_result r = pbrt_expect_string(p, name, sizeof(name));
    if (r != MCS_OK)
        return r;
    pbrt_warn(p, "ObjectBegin \"%s\": instancing is not supported; its shapes are dropped", name);
    r = block_push(p, PBRT_BLOCK_OBJECT);
    if (r == MCS_OK)
        p->object_depth++;
    return r;
}

mcs_result pbrt_dir_object_end(struct pbrt_parser *p)
{
    mcs_result r = block_pop(p, PBRT_BLOCK_OBJECT, "ObjectEnd");
    if (r == MCS_OK)
        p->object_depth--;
    return r;
}
