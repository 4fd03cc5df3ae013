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

void scene_needs_analyse(const struct scene *sc, struct scene_needs *out)
{
    memset(out, 0, sizeof *out);
    out->features = MCS_FEATURES_DEFAULT;
    if (one_albedo(sc) && camera_enclosed(sc)) {
        out->features &= ~(uint32_t)MCS_FEATURE_ALBEDO;
        snprintf(out->why, sizeof out->why,
                 "albedo: every material has one constant albedo and the camera is enclosed");
    }
}
