/*
 * pbrt_shapes: the Shape directive (trianglemesh, plymesh, sphere).
 *
 * Meshes are built in object space (inline arrays or ply_read_file) as a struct ply_mesh, then
 * moved to world space with the CTM and appended to the scene with the current material, area
 * light and orientation. Spheres keep their object-to-world matrix. Other shape types are
 * skipped with a warning.
 */
#include "pbrt_parser.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "ply.h"

#define SHAPES_TRI_VERTS       3
#define SHAPES_UV_DIM          2
#define SHAPES_SIMILARITY_TOL  1e-5 /* relative: a sphere transform is "uniform" within this */
#define SHAPES_FULL_PHIMAX_DEG 360.0f

/* ---- meshes -------------------------------------------------------------------------------- */

static double shapes_det3(const struct mat4 *m)
{
    const double(*a)[4] = m->m;
    return a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1]) -
           a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0]) +
           a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0]);
}

/* Move an object-space mesh into the scene (the scene takes its arrays; *m is zeroed). */
static mcs_result shapes_add_mesh(struct pbrt_parser *p, struct ply_mesh *m)
{
    struct scene *s = p->scene;
    if (m->num_triangles == 0) {
        pbrt_warn(p, "mesh without triangles skipped");
        ply_mesh_fini(m);
        return MCS_OK;
    }
    struct mat4 inv;
    if (!m4_inverse(&p->gs.ctm, &inv)) {
        ply_mesh_fini(m);
        return pbrt_error(p, MCS_ERR_SCENE_SEMANTIC, "the shape's transform is singular");
    }
    mcs_result r = pbrt_reserve(p, (void **)&s->meshes, &p->meshes_cap, s->num_meshes,
                                sizeof(*s->meshes), PBRT_MAX_MESHES, "meshes");
    if (r != MCS_OK) {
        ply_mesh_fini(m);
        return r;
    }
    for (uint32_t i = 0; i < m->num_vertices; i++)
        m->positions[i] = m4_point(&p->gs.ctm, m->positions[i]);
    for (uint32_t i = 0; m->normals && i < m->num_vertices; i++)
        m->normals[i] = v3_normalize(m4_normal(&inv, m->normals[i]));
    struct scene_mesh *sm = &s->meshes[s->num_meshes++];
    sm->num_vertices = m->num_vertices;
    sm->num_triangles = m->num_triangles;
    sm->positions = m->positions;
    sm->normals = m->normals;
    sm->uvs = m->uvs;
    sm->indices = m->indices;
    sm->material = p->gs.material;
    sm->emission = p->gs.area;
    sm->reverse_orientation = p->gs.reverse_orientation;
    sm->swaps_handedness = shapes_det3(&p->gs.ctm) < 0.0;
    sm->flip_normal = sm->reverse_orientation != sm->swaps_handedness;
    s->num_triangles += m->num_triangles;
    s->num_area_emitters += sm->emission.present ? 1u : 0u;
    memset(m, 0, sizeof(*m));
    return MCS_OK;
}

/* "integer indices": integral, in [0, nverts); multiple of 3. */
static mcs_result shapes_indices(struct pbrt_parser *p, struct pbrt_params *ps, uint32_t nverts,
                                 struct ply_mesh *m)
{
    const double *idx = NULL;
    size_t n = 0;
    mcs_result r = pbrt_param_array(ps, "indices", SHAPES_TRI_VERTS, &idx, &n, p->err, p->err_len);
    if (r != MCS_OK)
        return r;
    if (!idx && nverts == SHAPES_TRI_VERTS) { /* pbrt-v3: one triangle needs no indices */
        static const double one[SHAPES_TRI_VERTS] = {0, 1, 2};
        idx = one;
        n = SHAPES_TRI_VERTS;
    }
    if (!idx)
        return pbrt_error(p, MCS_ERR_SCENE_SEMANTIC, "trianglemesh without \"integer indices\"");
    if (n / SHAPES_TRI_VERTS > PBRT_MAX_MESH_TRIANGLES)
        return pbrt_error(p, MCS_ERR_TOO_BIG, "trianglemesh with more than %u triangles",
                          PBRT_MAX_MESH_TRIANGLES);
    m->indices = malloc((n ? n : 1) * sizeof(uint32_t));
    if (!m->indices)
        return MCS_ERR_OUT_OF_MEMORY;
    for (size_t i = 0; i < n; i++) {
        if (!(idx[i] >= 0 && idx[i] < (double)nverts && idx[i] == floor(idx[i])))
            return pbrt_error(p, MCS_ERR_SCENE_SEMANTIC,
                              "trianglemesh index %zu (%g) is not a vertex in [0, %u)", i, idx[i],
                              nverts);
        m->indices[i] = (uint32_t)idx[i];
    }
    m->num_triangles = (uint32_t)(n / SHAPES_TRI_VERTS);
    return MCS_OK;
}

/* Optional per-vertex N and uv (or st): a count that does not match P is warned and dropped. */
static mcs_result shapes_attributes(struct pbrt_parser *p, struct pbrt_params *ps,
                                    struct ply_mesh *m)
{
    const double *v = NULL;
    size_t n = 0;
    uint32_t nv = m->num_vertices;
    mcs_result r = pbrt_param_array(ps, "N", SHAPES_TRI_VERTS, &v, &n, p->err, p->err_len);
    if (r != MCS_OK)
        return r;
    if (v && n != (size_t)nv * SHAPES_TRI_VERTS) {
        pbrt_warn(p, "trianglemesh \"N\" has %zu values for %u vertices; ignored", n, nv);
    } else if (v) {
        m->normals = malloc((size_t)nv * sizeof(*m->normals));
        if (!m->normals)
            return MCS_ERR_OUT_OF_MEMORY;
        for (uint32_t i = 0; i < nv; i++)
            m->normals[i] = v3((float)v[3 * i], (float)v[3 * i + 1], (float)v[3 * i + 2]);
    }
    const char *uv_name = pbrt_params_find(ps, "uv") ? "uv" : "st";
    r = pbrt_param_array(ps, uv_name, SHAPES_UV_DIM, &v, &n, p->err, p->err_len);
    if (r != MCS_OK)
        return r;
    if (v && n != (size_t)nv * SHAPES_UV_DIM) {
        pbrt_warn(p, "trianglemesh \"%s\" has %zu values for %u vertices; ignored", uv_name, n, nv);
    } else if (v) {
        m->uvs = malloc((size_t)nv * sizeof(*m->uvs));
        if (!m->uvs)
            return MCS_ERR_OUT_OF_MEMORY;
        for (uint32_t i = 0; i < nv; i++) {
            m->uvs[i].x = (float)v[2 * i];
            m->uvs[i].y = (float)v[2 * i + 1];
        }
    }
    pbrt_params_find(ps, "S"); /* tangents: the renderer derives its own frame */
    return MCS_OK;
}

static mcs_result shapes_trianglemesh(struct pbrt_parser *p, struct pbrt_params *ps)
{
    const double *pts = NULL;
    size_t n = 0;
    struct ply_mesh m;
    memset(&m, 0, sizeof(m));
    mcs_result r = pbrt_param_array(ps, "P", SHAPES_TRI_VERTS, &pts, &n, p->err, p->err_len);
    if (r != MCS_OK)
        return r;
    if (!pts)
        return pbrt_error(p, MCS_ERR_SCENE_SEMANTIC, "trianglemesh without \"point P\"");
    if (n / SHAPES_TRI_VERTS > PBRT_MAX_MESH_VERTICES)
        return pbrt_error(p, MCS_ERR_TOO_BIG, "trianglemesh with more than %u vertices",
                          PBRT_MAX_MESH_VERTICES);
    m.num_vertices = (uint32_t)(n / SHAPES_TRI_VERTS);
    m.positions = calloc((size_t)m.num_vertices + 1, sizeof(*m.positions)); /* +1: Embree pad */
    if (!m.positions)
        return MCS_ERR_OUT_OF_MEMORY;
    for (uint32_t i = 0; i < m.num_vertices; i++)
        m.positions[i] = v3((float)pts[3 * i], (float)pts[3 * i + 1], (float)pts[3 * i + 2]);
    r = shapes_indices(p, ps, m.num_vertices, &m);
    if (r == MCS_OK)
        r = shapes_attributes(p, ps, &m);
    if (r != MCS_OK) {
        ply_mesh_fini(&m);
        return r;
    }
    return shapes_add_mesh(p, &m);
}

static mcs_result shapes_plymesh(struct pbrt_parser *p, struct pbrt_params *ps)
{
    const char *file = NULL;
    mcs_result r = pbrt_param_string(ps, "filename", &file, p->err, p->err_len);
    if (r != MCS_OK)
        return r;
    if (!file)
        return pbrt_error(p, MCS_ERR_SCENE_SEMANTIC, "plymesh without \"string filename\"");
    char path[PBRT_MAX_PATH], msg[SCENE_ERR_LEN] = "";
    r = pbrt_resolve_path(p, file, path);
    if (r != MCS_OK)
        return r;
    struct ply_mesh m;
    r = ply_read_file(path, &m, msg, sizeof(msg));
    if (r != MCS_OK)
        return pbrt_error(p, r, "plymesh: %s", msg[0] ? msg : mcs_strerror(r));
    r = pbrt_record_file(p, path);
    if (r != MCS_OK) {
        ply_mesh_fini(&m);
        return r;
    }
    if (m.num_dropped_faces > 0)
        pbrt_warn(p, "plymesh \"%s\": %u faces with fewer than 3 vertices dropped", file,
                  m.num_dropped_faces);
    return shapes_add_mesh(p, &m);
}

/* ---- spheres ------------------------------------------------------------------------------- */

/* Columns of the 3×3 part orthogonal and of equal length, no projective row. */
static bool shapes_is_similarity(const struct mat4 *m, double *scale)
{
    double len[3], dots[3];
    for (int c = 0; c < 3; c++)
        len[c] = sqrt(m->m[0][c] * m->m[0][c] + m->m[1][c] * m->m[1][c] + m->m[2][c] * m->m[2][c]);
    for (int c = 0; c < 3; c++) {
        int d = (c + 1) % 3;
        dots[c] = m->m[0][c] * m->m[0][d] + m->m[1][c] * m->m[1][d] + m->m[2][c] * m->m[2][d];
    }
    *scale = (len[0] + len[1] + len[2]) / 3.0;
    double tol = SHAPES_SIMILARITY_TOL * *scale;
    bool ok = fabs(len[0] - len[1]) <= tol && fabs(len[0] - len[2]) <= tol;
    for (int c = 0; c < 3; c++)
        ok = ok && fabs(dots[c]) <= tol * *scale;
    return ok && m->m[3][0] == 0.0 && m->m[3][1] == 0.0 && m->m[3][2] == 0.0 && m->m[3][3] == 1.0;
}

static mcs_result shapes_sphere(struct pbrt_parser *p, struct pbrt_params *ps)
{
    float radius = 1.0f, zmin = -INFINITY, zmax = INFINITY, phimax = SHAPES_FULL_PHIMAX_DEG;
    mcs_result r = pbrt_param_float(ps, "radius", &radius, p->err, p->err_len);
    if (r == MCS_OK)
        r = pbrt_param_float(ps, "zmin", &zmin, p->err, p->err_len);
    if (r == MCS_OK)
        r = pbrt_param_float(ps, "zmax", &zmax, p->err, p->err_len);
    if (r == MCS_OK)
        r = pbrt_param_float(ps, "phimax", &phimax, p->err, p->err_len);
    if (r != MCS_OK)
        return r;
    if (!(radius > 0.0f) || !isfinite(radius))
        return pbrt_error(p, MCS_ERR_SCENE_SEMANTIC, "sphere radius must be > 0");
    if (zmin > -radius || zmax < radius || phimax < SHAPES_FULL_PHIMAX_DEG)
        pbrt_warn(p, "partial spheres (zmin/zmax/phimax) are not supported; full sphere used");
    struct scene *s = p->scene;
    struct mat4 inv;
    if (!m4_inverse(&p->gs.ctm, &inv))
        return pbrt_error(p, MCS_ERR_SCENE_SEMANTIC, "the shape's transform is singular");
    r = pbrt_reserve(p, (void **)&s->spheres, &p->spheres_cap, s->num_spheres, sizeof(*s->spheres),
                     PBRT_MAX_SPHERES, "spheres");
    if (r != MCS_OK)
        return r;
    struct scene_sphere *sp = &s->spheres[s->num_spheres++];
    double scale = 1.0;
    sp->object_to_world = p->gs.ctm;
    sp->world_to_object = inv;
    sp->radius = radius;
    sp->center = m4_point(&p->gs.ctm, v3(0, 0, 0));
    sp->uniform = shapes_is_similarity(&p->gs.ctm, &scale);
    sp->world_radius = (float)(radius * scale);
    sp->material = p->gs.material;
    sp->emission = p->gs.area;
    sp->reverse_orientation = p->gs.reverse_orientation;
    s->num_area_emitters += sp->emission.present ? 1u : 0u;
    return MCS_OK;
}

/* ---- directive ----------------------------------------------------------------------------- */

mcs_result pbrt_dir_shape(struct pbrt_parser *p)
{
    char type[PBRT_MAX_TOKEN_LEN + 1];
    struct pbrt_params ps;
    mcs_result r = pbrt_expect_typed(p, type, sizeof(type), &ps);
    if (r != MCS_OK)
        return r;
    bool known = true;
    if (p->object_depth > 0) /* inside ObjectBegin: dropped (warned there) */
        known = false;
    else if (strcmp(type, "trianglemesh") == 0)
        r = shapes_trianglemesh(p, &ps);
    else if (strcmp(type, "plymesh") == 0)
        r = shapes_plymesh(p, &ps);
    else if (strcmp(type, "sphere") == 0)
        r = shapes_sphere(p, &ps);
    else {
        pbrt_warn(p, "Shape \"%s\" is not supported; skipped", type);
        known = false;
    }
    if (r == MCS_OK && known)
        pbrt_warn_unused(p, &ps, "Shape");
    pbrt_params_fini(&ps);
    return r;
}
