/*
 * scene_needs: the feature analysis of a scene description (see scene_needs.h).
 */
#include "scene_needs.h"

#include <math.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "mcs_layout.h"

#define NEEDS_MAX_TRIANGLES 1000000u /* a larger mesh is not checked for closure (memory) */
#define NEEDS_PARITY_EPS    1e-12    /* determinant below which a triangle is parallel */

/* The constant albedo of material m, false when it has none (textured or not matte/mirror). */
static bool material_albedo(const struct scene_material *m, struct vec3 *a)
{
    const struct texture_ref *r = m->type == SCENE_MATERIAL_MATTE    ? &m->kd
                                  : m->type == SCENE_MATERIAL_MIRROR ? &m->kr
                                                                     : NULL;
    if (!r || r->texture != TEXTURE_NONE)
        return false;
    *a = r->value;
    return true;
}

/* True when every shape's material has the same constant albedo. */
static bool one_albedo(const struct scene *sc)
{
    struct vec3 first = {0}, a;
    bool have = false;
    for (uint32_t k = 0; k < sc->num_meshes + sc->num_spheres; k++) {
        uint32_t mi = k < sc->num_meshes ? sc->meshes[k].material
                                         : sc->spheres[k - sc->num_meshes].material;
        if (mi >= sc->num_materials || !material_albedo(&sc->materials[mi], &a))
            return false;
        if (have && (a.x != first.x || a.y != first.y || a.z != first.z))
            return false;
        first = a;
        have = true;
    }
    return have;
}

static int edge_cmp(const void *pa, const void *pb)
{
    const uint64_t a = *(const uint64_t *)pa, b = *(const uint64_t *)pb;
    return a < b ? -1 : a > b;
}

/* True when every undirected edge of mesh m belongs to exactly two of its triangles. */
static bool mesh_closed(const struct scene_mesh *m)
{
    if (m->num_triangles == 0 || m->num_triangles > NEEDS_MAX_TRIANGLES)
        return false;
    const size_t nedges = (size_t)m->num_triangles * 3;
    uint64_t *e = malloc(nedges * sizeof *e);
    if (!e)
        return false;
    for (size_t t = 0; t < m->num_triangles; t++)
        for (size_t k = 0; k < 3; k++) {
            uint64_t a = m->indices[3 * t + k], b = m->indices[3 * t + (k + 1) % 3];
            e[3 * t + k] = a < b ? a << 32 | b : b << 32 | a;
        }
    qsort(e, nedges, sizeof *e, edge_cmp);
    bool closed = nedges % 2 == 0;
    for (size_t k = 0; closed && k < nedges; k += 2)
        closed = e[k] == e[k + 1] && (k + 2 >= nedges || e[k + 2] != e[k]);
    free(e);
    return closed;
}

/* True when the ray o + t·d (t > 0) crosses triangle (a, b, c) (Möller–Trumbore, double). */
static bool ray_crosses(const double o[3], const double d[3], struct vec3 a, struct vec3 b,
                        struct vec3 c)
{
    const double e1[3] = {b.x - a.x, b.y - a.y, b.z - a.z};
    const double e2[3] = {c.x - a.x, c.y - a.y, c.z - a.z};
    const double p[3] = {d[1] * e2[2] - d[2] * e2[1], d[2] * e2[0] - d[0] * e2[2],
                         d[0] * e2[1] - d[1] * e2[0]};
    const double det = e1[0] * p[0] + e1[1] * p[1] + e1[2] * p[2];
    if (fabs(det) < NEEDS_PARITY_EPS)
        return false;
    const double s[3] = {o[0] - a.x, o[1] - a.y, o[2] - a.z};
    const double u = (s[0] * p[0] + s[1] * p[1] + s[2] * p[2]) / det;
    const double q[3] = {s[1] * e1[2] - s[2] * e1[1], s[2] * e1[0] - s[0] * e1[2],
                         s[0] * e1[1] - s[1] * e1[0]};
    const double v = (d[0] * q[0] + d[1] * q[1] + d[2] * q[2]) / det;
    const double t = (e2[0] * q[0] + e2[1] * q[1] + e2[2] * q[2]) / det;
    return u >= 0 && v >= 0 && u + v <= 1 && t > 0;
}

/* True when point o is inside closed mesh m: an odd number of crossings along a skew ray. */
static bool inside_mesh(const struct scene_mesh *m, const double o[3])
{
    /* A direction no axis-aligned wall or edge is likely to contain. */
    const double d[3] = {0.5773, 0.5779, 0.5769};
    uint32_t crossings = 0;
    for (size_t t = 0; t < m->num_triangles; t++)
        crossings += ray_crosses(o, d, m->positions[m->indices[3 * t]],
                                 m->positions[m->indices[3 * t + 1]],
                                 m->positions[m->indices[3 * t + 2]]);
    return crossings % 2 == 1;
}

/* True when every camera ray hits a surface: no environment, camera inside a closed mesh. */
static bool camera_enclosed(const struct scene *sc)
{
    if (sc->flags & SCENE_HAS_INFINITE_LIGHT)
        return false;
    const struct vec3 c = m4_point(&sc->camera.camera_to_world, v3(0.0f, 0.0f, 0.0f));
    const double o[3] = {c.x, c.y, c.z};
    for (uint32_t k = 0; k < sc->num_meshes; k++)
        if (mesh_closed(&sc->meshes[k]) && inside_mesh(&sc->meshes[k], o))
            return true;
    return false;
}

/* ---- grey ---------------------------------------------------------------------------------- */

static bool v3_grey(struct vec3 v)
{
    return v.x == v.y && v.x == v.z;
}

static enum scene_grey grey_if(bool grey)
{
    return grey ? SCENE_GREY_YES : SCENE_GREY_NO;
}

/* An image's greyness: every texel R = G = B, else "maybe" (the samples tell). */
static enum scene_grey image_grey(const struct texture_image *im)
{
    const size_t n = (size_t)im->width * im->height;
    for (size_t i = 0; i < n; i++) {
        const float *t = im->rgb + 3 * i;
        if (t[0] != t[1] || t[0] != t[2])
            return SCENE_GREY_MAYBE;
    }
    return SCENE_GREY_YES;
}

/* The less grey of two answers: no < maybe < yes. */
static enum scene_grey grey_min(enum scene_grey a, enum scene_grey b)
{
    if (a == SCENE_GREY_NO || b == SCENE_GREY_NO)
        return SCENE_GREY_NO;
    return a == SCENE_GREY_MAYBE || b == SCENE_GREY_MAYBE ? SCENE_GREY_MAYBE : SCENE_GREY_YES;
}

/* A texture refers only to earlier ones (texture.h): the recursion ends. */
static enum scene_grey ref_grey(const struct scene *sc, const struct texture_ref *r)
{
    if (r->texture == TEXTURE_NONE)
        return grey_if(v3_grey(r->value));
    if (r->texture < 0 || (uint32_t)r->texture >= sc->num_textures)
        return SCENE_GREY_NO;
    const struct texture *t = &sc->textures[r->texture];
    switch (t->type) {
    case TEXTURE_CONSTANT:
        return grey_if(v3_grey(t->value));
    case TEXTURE_IMAGEMAP:
        return t->image ? image_grey(t->image) : SCENE_GREY_NO;
    case TEXTURE_CHECKERBOARD:
        return grey_min(ref_grey(sc, &t->tex1), ref_grey(sc, &t->tex2));
    }
    return SCENE_GREY_NO;
}

#define MATERIAL_RGB_MAX 5 /* RGB parameters of the uber material, the most of any type */

/* The RGB parameters material m's type reads (scene.h), all grey. */
static enum scene_grey material_grey(const struct scene *sc, const struct scene_material *m)
{
    const struct texture_ref *refs[MATERIAL_RGB_MAX];
    size_t n = 0;
    switch (m->type) {
    case SCENE_MATERIAL_UBER:
        refs[n++] = &m->opacity;
        refs[n++] = &m->kr;
        refs[n++] = &m->kt;
        /* fall through - kd and ks too */
    case SCENE_MATERIAL_PLASTIC:
    case SCENE_MATERIAL_SUBSTRATE:
        refs[n++] = &m->ks;
        /* fall through - kd too */
    case SCENE_MATERIAL_MATTE:
        refs[n++] = &m->kd;
        break;
    case SCENE_MATERIAL_METAL:
        refs[n++] = &m->eta;
        refs[n++] = &m->k;
        break;
    case SCENE_MATERIAL_GLASS:
        refs[n++] = &m->kt;
        /* fall through - kr too */
    case SCENE_MATERIAL_MIRROR:
        refs[n++] = &m->kr;
        break;
    default:
        return SCENE_GREY_NO;
    }
    enum scene_grey g = SCENE_GREY_YES;
    for (size_t i = 0; i < n; i++)
        g = grey_min(g, ref_grey(sc, refs[i]));
    return g;
}

static enum scene_grey light_grey(const struct scene_light *l)
{
    switch (l->type) {
    case SCENE_LIGHT_POINT:
        return grey_if(v3_grey(l->point.I));
    case SCENE_LIGHT_SPOT:
        return grey_if(v3_grey(l->spot.I));
    case SCENE_LIGHT_DISTANT:
        return grey_if(v3_grey(l->distant.L));
    case SCENE_LIGHT_INFINITE:
        if (!v3_grey(l->infinite.L))
            return SCENE_GREY_NO;
        return l->infinite.env_map ? image_grey(l->infinite.env_map) : SCENE_GREY_YES;
    }
    return SCENE_GREY_NO;
}

/* Every shape's material and emission, and every light. */
static enum scene_grey scene_grey(const struct scene *sc)
{
    enum scene_grey g = SCENE_GREY_YES;
    for (uint32_t k = 0; k < sc->num_meshes + sc->num_spheres && g != SCENE_GREY_NO; k++) {
        const bool mesh = k < sc->num_meshes;
        const uint32_t mi = mesh ? sc->meshes[k].material : sc->spheres[k - sc->num_meshes].material;
        const struct scene_emission *e =
            mesh ? &sc->meshes[k].emission : &sc->spheres[k - sc->num_meshes].emission;
        if (mi >= sc->num_materials || (e->present && !v3_grey(e->L)))
            return SCENE_GREY_NO;
        g = grey_min(g, material_grey(sc, &sc->materials[mi]));
    }
    for (uint32_t k = 0; k < sc->num_lights && g != SCENE_GREY_NO; k++)
        g = grey_min(g, light_grey(&sc->lights[k]));
    return g;
}

void scene_needs_analyse(const struct scene *sc, struct scene_needs *out)
{
    memset(out, 0, sizeof *out);
    out->features = MCS_FEATURES_DEFAULT;
    if (one_albedo(sc) && camera_enclosed(sc)) {
        out->features &= ~(uint32_t)MCS_FEATURE_ALBEDO;
        snprintf(out->why, sizeof out->why,
                 "albedo: every material has one constant albedo and the camera is enclosed");
    }
    out->grey = scene_grey(sc);
    out->channels = out->grey == SCENE_GREY_NO ? MCS_LAYOUT_CHANNELS_RGB : MCS_LAYOUT_CHANNELS_R;
    if (out->grey == SCENE_GREY_YES)
        snprintf(out->channels_why, sizeof out->channels_why,
                 "colour: every material, texture and light is grey (R = G = B)");
    else if (out->grey == SCENE_GREY_MAYBE)
        snprintf(out->channels_why, sizeof out->channels_why,
                 "colour: grey but for image texels; every sample is checked, a pixel falls "
                 "back to RGB at its first coloured one");
}
