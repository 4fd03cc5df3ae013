/*
 * embree_scene: Embree 3 device, scene build and hit reconstruction (see embree_scene.h).
 *
 * Divisions: device and error callback; geometry (meshes sharing the scene's buffers, similarity
 * spheres as SPHERE_POINT, other spheres as user geometry intersected in object space in
 * double); tracing; surface reconstruction from a hit (pbrt-v3's normal and uv conventions).
 * Nothing is built that the scene does not use: no user geometry callbacks without
 * non-similarity spheres, no sphere geometry without spheres.
 */
#include "embree_scene.h"

#include <math.h>
#include <pmmintrin.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <xmmintrin.h>

#include <embree3/rtcore.h>

#include "mcs_log.h"
#include "simd8.h"

#define EMBREE_CONFIG_MAX    64          /* bytes of the rtcNewDevice configuration string */
#define EMBREE_MASK_ALL      0xFFFFFFFFu /* ray mask that sees every geometry */
#define EMBREE_SPHERE_FLOATS 4           /* x, y, z, radius of one SPHERE_POINT vertex */
#define EMBREE_UV_DET_MIN    1e-12f      /* |uv Jacobian| below which dpdu is left undefined */

struct embree_scene {
    RTCDevice device;
    RTCScene scene;
    const struct scene *sc; /* borrowed */
    struct vec3 center;     /* bounding sphere of the geometry */
    float radius;
    float offset_floor;        /* EMBREE_RAY_OFFSET_SCENE_FRAC·radius */
    uint32_t need;             /* enum embree_need: what hits must compute */
    struct vec3 **mesh_ng;     /* per mesh, per triangle: the unit geometric normal of
                                  embree_surface_triangle, computed once (NULL: none) */
    atomic_int error;          /* first enum RTCError reported by the callback */
    char message[MCS_ERR_LEN]; /* its text (written once, before `error` is set) */
};

/* ---- device and error callback ------------------------------------------------------------ */

static void embree_error_callback(void *user, enum RTCError code, const char *str)
{
    struct embree_scene *es = user;
    int expected = RTC_ERROR_NONE;
    if (atomic_load(&es->error) == RTC_ERROR_NONE)
        snprintf(es->message, sizeof es->message, "Embree error %d: %s", (int)code,
                 str ? str : "(no message)");
    atomic_compare_exchange_strong(&es->error, &expected, (int)code);
    mcs_log_error("Embree error %d: %s", (int)code, str ? str : "(no message)");
}

void embree_thread_init(void)
{
    _MM_SET_FLUSH_ZERO_MODE(_MM_FLUSH_ZERO_ON);
    _MM_SET_DENORMALS_ZERO_MODE(_MM_DENORMALS_ZERO_ON);
}

/* ---- user geometry: spheres whose transform is not a similarity -------------------------- */

static void embree_sphere_bounds(const struct RTCBoundsFunctionArguments *args)
{
    const struct scene_sphere *sp = args->geometryUserPtr;
    /* Bound the transformed unit cube corners: a box that contains the ellipsoid. */
    float lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
    for (int c = 0; c < 8; c++) {
        struct vec3 q = v3(c & 1 ? sp->radius : -sp->radius, c & 2 ? sp->radius : -sp->radius,
                           c & 4 ? sp->radius : -sp->radius);
        struct vec3 w = m4_point(&sp->object_to_world, q);
        float a[3] = {w.x, w.y, w.z};
        for (int k = 0; k < 3; k++) {
            lo[k] = fminf(lo[k], a[k]);
            hi[k] = fmaxf(hi[k], a[k]);
        }
    }
    struct RTCBounds *b = args->bounds_o;
    b->lower_x = lo[0];
    b->lower_y = lo[1];
    b->lower_z = lo[2];
    b->upper_x = hi[0];
    b->upper_y = hi[1];
    b->upper_z = hi[2];
}

/* Nearest root of |o + t·d|² = r² in (tnear, tfar), in object space and double; false if none. */
static bool embree_sphere_root(const struct scene_sphere *sp, const float org[3],
                               const float dir[3], float tnear, float tfar, double *t_out)
{
    const struct mat4 *m = &sp->world_to_object;
    double o[3], d[3];
    for (int i = 0; i < 3; i++) {
        o[i] = m->m[i][0] * org[0] + m->m[i][1] * org[1] + m->m[i][2] * org[2] + m->m[i][3];
        d[i] = m->m[i][0] * dir[0] + m->m[i][1] * dir[1] + m->m[i][2] * dir[2];
    }
    double a = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
    double b = 2.0 * (o[0] * d[0] + o[1] * d[1] + o[2] * d[2]);
    double c = o[0] * o[0] + o[1] * o[1] + o[2] * o[2] - (double)sp->radius * sp->radius;
    double disc = b * b - 4.0 * a * c;
    if (!(a > 0.0) || disc < 0.0)
        return false;
    /* Numerically stable pair of roots (no cancellation in either) */
    double q = b < 0.0 ? -0.5 * (b - sqrt(disc)) : -0.5 * (b + sqrt(disc));
    double t0 = q / a, t1 = q != 0.0 ? c / q : t0;
    if (t0 > t1) {
        double tmp = t0;
        t0 = t1;
        t1 = tmp;
    }
    if (t0 > tnear && t0 < tfar)
        *t_out = t0;
    else if (t1 > tnear && t1 < tfar)
        *t_out = t1;
    else
        return false;
    return true;
}

/*
 * RTCRayHitN / RTCRayN are structure-of-arrays blocks of N lanes; the C API has no accessors
 * (they are C++ only), so index them by the documented field order (rtcore_ray.h).
 */
enum embree_ray_field {
    EMBREE_RAY_ORG = 0, /* org_x, org_y, org_z */
    EMBREE_RAY_TNEAR = 3,
    EMBREE_RAY_DIR = 4, /* dir_x, dir_y, dir_z */
    EMBREE_RAY_TFAR = 8,
    EMBREE_RAY_FIELDS = 12, /* the hit block starts here */
    EMBREE_HIT_NG = 0,      /* Ng_x, Ng_y, Ng_z */
    EMBREE_HIT_U = 3,
    EMBREE_HIT_V = 4,
    EMBREE_HIT_PRIM = 5,
    EMBREE_HIT_GEOM = 6,
    EMBREE_HIT_INST = 7,
};

/* Root of lane i of an N-wide ray block (valid lanes only); false when it misses. */
static bool embree_lane_root(const struct scene_sphere *sp, const int *valid, float *ray,
                             unsigned n, unsigned i, double *t)
{
    if (valid[i] != -1)
        return false;
    float org[3], dir[3];
    for (int k = 0; k < 3; k++) {
        org[k] = ray[(EMBREE_RAY_ORG + k) * n + i];
        dir[k] = ray[(EMBREE_RAY_DIR + k) * n + i];
    }
    return embree_sphere_root(sp, org, dir, ray[EMBREE_RAY_TNEAR * n + i],
                              ray[EMBREE_RAY_TFAR * n + i], t);
}

static void embree_sphere_intersect(const struct RTCIntersectFunctionNArguments *args)
{
    float *ray = (float *)args->rayhit;
    unsigned n = args->N;
    float *hit = ray + EMBREE_RAY_FIELDS * n;
    unsigned *uh = (unsigned *)hit;
    for (unsigned i = 0; i < n; i++) {
        double t;
        if (!embree_lane_root(args->geometryUserPtr, args->valid, ray, n, i, &t))
            continue;
        ray[EMBREE_RAY_TFAR * n + i] = (float)t;
        /* Ng is recomputed in embree_surface_sphere; any non-zero value will do here. */
        hit[EMBREE_HIT_NG * n + i] = 0.0f;
        hit[(EMBREE_HIT_NG + 1) * n + i] = 0.0f;
        hit[(EMBREE_HIT_NG + 2) * n + i] = 1.0f;
        hit[EMBREE_HIT_U * n + i] = 0.0f;
        hit[EMBREE_HIT_V * n + i] = 0.0f;
        uh[EMBREE_HIT_PRIM * n + i] = args->primID;
        uh[EMBREE_HIT_GEOM * n + i] = args->geomID;
        uh[EMBREE_HIT_INST * n + i] = args->context->instID[0];
    }
}

static void embree_sphere_occluded(const struct RTCOccludedFunctionNArguments *args)
{
    float *ray = (float *)args->ray;
    unsigned n = args->N;
    for (unsigned i = 0; i < n; i++) {
        double t;
        if (embree_lane_root(args->geometryUserPtr, args->valid, ray, n, i, &t))
            ray[EMBREE_RAY_TFAR * n + i] = -INFINITY; /* Embree's "occluded" marker */
    }
}

/* The unit normal of a triangle's plane, before its orientation (pbrt-v3: dp02 × dp12). */
static struct vec3 embree_triangle_normal(struct vec3 p0, struct vec3 p1, struct vec3 p2)
{
    return v3_normalize(v3_cross(v3_sub(p0, p2), v3_sub(p1, p2)));
}

/* ---- geometry ---------------------------------------------------------------------------- */

static void embree_add_mesh(struct embree_scene *es, const struct scene_mesh *m, unsigned id)
{
    RTCGeometry g = rtcNewGeometry(es->device, RTC_GEOMETRY_TYPE_TRIANGLE);
    /* The loader pads positions by one element, so Embree's 16-byte vertex reads stay inside. */
    rtcSetSharedGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, m->positions, 0,
                               sizeof(struct vec3), m->num_vertices);
    rtcSetSharedGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, m->indices, 0,
                               3 * sizeof(uint32_t), m->num_triangles);
    rtcCommitGeometry(g);
    rtcAttachGeometryByID(es->scene, g, id);
    rtcReleaseGeometry(g);
}

static void embree_add_sphere(struct embree_scene *es, const struct scene_sphere *sp, unsigned id)
{
    RTCGeometry g;
    if (sp->uniform) {
        g = rtcNewGeometry(es->device, RTC_GEOMETRY_TYPE_SPHERE_POINT);
        float *v = rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT4,
                                           EMBREE_SPHERE_FLOATS * sizeof(float), 1);
        if (v) {
            v[0] = sp->center.x;
            v[1] = sp->center.y;
            v[2] = sp->center.z;
            v[3] = sp->world_radius;
        }
    } else {
        g = rtcNewGeometry(es->device, RTC_GEOMETRY_TYPE_USER);
        rtcSetGeometryUserPrimitiveCount(g, 1);
        rtcSetGeometryUserData(g, (void *)sp);
        rtcSetGeometryBoundsFunction(g, embree_sphere_bounds, NULL);
        rtcSetGeometryIntersectFunction(g, embree_sphere_intersect);
        rtcSetGeometryOccludedFunction(g, embree_sphere_occluded);
    }
    rtcCommitGeometry(g);
    rtcAttachGeometryByID(es->scene, g, id);
    rtcReleaseGeometry(g);
}

/* Every triangle's embree_triangle_normal, once: a hit then reads 12 bytes instead of a cross
   product, a square root and a division (the same bits: the same function). */
static mcs_result embree_mesh_normals(struct embree_scene *es)
{
    const struct scene *sc = es->sc;
    if (sc->num_meshes == 0)
        return MCS_OK;
    es->mesh_ng = calloc(sc->num_meshes, sizeof *es->mesh_ng);
    if (!es->mesh_ng)
        return MCS_ERR_OUT_OF_MEMORY;
    for (uint32_t i = 0; i < sc->num_meshes; i++) {
        const struct scene_mesh *m = &sc->meshes[i];
        es->mesh_ng[i] =
            malloc((m->num_triangles > 0 ? m->num_triangles : 1) * sizeof(struct vec3));
        if (!es->mesh_ng[i])
            return MCS_ERR_OUT_OF_MEMORY;
        for (size_t t = 0; t < m->num_triangles; t++) {
            const uint32_t *idx = m->indices + 3 * t;
            es->mesh_ng[i][t] = embree_triangle_normal(m->positions[idx[0]], m->positions[idx[1]],
                                                       m->positions[idx[2]]);
        }
    }
    return MCS_OK;
}

/* uv only for textured scenes, dpdu only where a material's roughness may be anisotropic. */
static uint32_t embree_scene_need(const struct scene *sc)
{
    uint32_t need = (sc->flags & SCENE_HAS_TEXTURES) ? EMBREE_NEED_UV : 0;
    for (uint32_t i = 0; i < sc->num_materials; i++) {
        const struct scene_material *m = &sc->materials[i];
        bool aniso = m->uroughness.texture != TEXTURE_NONE ||
                     m->vroughness.texture != TEXTURE_NONE ||
                     m->uroughness.value != m->vroughness.value;
        if (aniso && m->type != SCENE_MATERIAL_MATTE && m->type != SCENE_MATERIAL_MIRROR)
            need |= EMBREE_NEED_UV | EMBREE_NEED_DPDU;
    }
    return need;
}

static bool embree_failed(struct embree_scene *es, char err[MCS_ERR_LEN])
{
    if (atomic_load(&es->error) == RTC_ERROR_NONE)
        return false;
    if (err)
        snprintf(err, MCS_ERR_LEN, "%s", es->message);
    return true;
}

mcs_result embree_scene_create(const struct scene *sc, uint32_t threads, struct embree_scene **out,
                               char err[MCS_ERR_LEN])
{
    if (!out)
        return MCS_ERR_INVALID_ARGUMENT;
    *out = NULL;
    if (!sc)
        return MCS_ERR_INVALID_ARGUMENT;
    struct embree_scene *es = calloc(1, sizeof *es);
    if (!es)
        return MCS_ERR_OUT_OF_MEMORY;
    atomic_init(&es->error, RTC_ERROR_NONE);
    es->sc = sc;

    char config[EMBREE_CONFIG_MAX] = "";
    if (threads > 0)
        snprintf(config, sizeof config, "threads=%u", (unsigned)threads);
    es->device = rtcNewDevice(config);
    if (!es->device) {
        if (err)
            snprintf(err, MCS_ERR_LEN, "rtcNewDevice failed (Embree error %d)",
                     (int)rtcGetDeviceError(NULL));
        free(es);
        return MCS_ERR_EMBREE;
    }
    rtcSetDeviceErrorFunction(es->device, embree_error_callback, es);

    es->scene = rtcNewScene(es->device);
    if (es->scene) {
        /* A static scene traced millions of times: spend build time on a better BVH. */
        rtcSetSceneBuildQuality(es->scene, RTC_BUILD_QUALITY_HIGH);
        for (uint32_t i = 0; i < sc->num_meshes; i++)
            if (sc->meshes[i].num_triangles > 0)
                embree_add_mesh(es, &sc->meshes[i], i);
        for (uint32_t j = 0; j < sc->num_spheres; j++)
            embree_add_sphere(es, &sc->spheres[j], sc->num_meshes + j);
        rtcCommitScene(es->scene);
    }
    if (!es->scene || embree_failed(es, err)) {
        embree_scene_destroy(&es);
        return MCS_ERR_EMBREE;
    }

    struct RTCBounds b;
    rtcGetSceneBounds(es->scene, &b);
    if (b.lower_x <= b.upper_x) {
        es->center = v3(0.5f * (b.lower_x + b.upper_x), 0.5f * (b.lower_y + b.upper_y),
                        0.5f * (b.lower_z + b.upper_z));
        es->radius = 0.5f * v3_length(v3(b.upper_x - b.lower_x, b.upper_y - b.lower_y,
                                         b.upper_z - b.lower_z));
    }
    es->offset_floor = EMBREE_RAY_OFFSET_SCENE_FRAC * es->radius;
    es->need = embree_scene_need(sc);
    mcs_result r = embree_mesh_normals(es);
    if (r != MCS_OK) {
        embree_scene_destroy(&es);
        return r;
    }
    *out = es;
    return MCS_OK;
}

void embree_scene_destroy(struct embree_scene **es)
{
    if (!es || !*es)
        return;
    if ((*es)->scene)
        rtcReleaseScene((*es)->scene);
    if ((*es)->device)
        rtcReleaseDevice((*es)->device);
    if ((*es)->mesh_ng)
        for (uint32_t i = 0; i < (*es)->sc->num_meshes; i++)
            free((*es)->mesh_ng[i]);
    free((*es)->mesh_ng);
    free(*es);
    *es = NULL;
}

RTCScene embree_scene_rtc(const struct embree_scene *es)
{
    return es->scene;
}

void embree_scene_bounds(const struct embree_scene *es, struct vec3 *center, float *radius)
{
    *center = es->center;
    *radius = es->radius;
}

/* ---- surfaces ------------------------------------------------------------------------------ */

static float embree_offset(const struct embree_scene *es, struct vec3 p)
{
    float m = fmaxf(fabsf(p.x), fmaxf(fabsf(p.y), fabsf(p.z)));
    return EMBREE_RAY_OFFSET_REL * fmaxf(m, es->offset_floor);
}

/* embree_surface_triangle with the plane's unit normal ng given (embree_triangle_normal). */
static inline void embree_surface_triangle_ng(const struct scene_mesh *m, uint32_t prim, float b1,
                                              float b2, uint32_t need, struct vec3 ng,
                                              struct embree_surface *s)
{
    const uint32_t *idx = m->indices + 3 * (size_t)prim;
    struct vec3 p0 = m->positions[idx[0]], p1 = m->positions[idx[1]], p2 = m->positions[idx[2]];
    float b0 = 1.0f - b1 - b2;
    s->p = v3_add(v3_add(v3_scale(p0, b0), v3_scale(p1, b1)), v3_scale(p2, b2));
    struct vec3 dp02 = v3_sub(p0, p2), dp12 = v3_sub(p1, p2);
    s->ng = ng;

    s->uv.x = s->uv.y = 0.0f;
    s->dpdu = v3(0, 0, 0);
    if (need) {
        struct vec2 t0 = {0, 0}, t1 = {1, 0}, t2 = {1, 1}; /* pbrt-v3's default triangle uvs */
        if (m->uvs) {
            t0 = m->uvs[idx[0]];
            t1 = m->uvs[idx[1]];
            t2 = m->uvs[idx[2]];
        }
        s->uv.x = b0 * t0.x + b1 * t1.x + b2 * t2.x;
        s->uv.y = b0 * t0.y + b1 * t1.y + b2 * t2.y;
        float du02 = t0.x - t2.x, dv02 = t0.y - t2.y, du12 = t1.x - t2.x, dv12 = t1.y - t2.y;
        float det = du02 * dv12 - dv02 * du12;
        if ((need & EMBREE_NEED_DPDU) && fabsf(det) >= EMBREE_UV_DET_MIN)
            s->dpdu = v3_scale(v3_sub(v3_scale(dp02, dv12), v3_scale(dp12, dv02)), 1.0f / det);
    }

    if (m->normals) {
        struct vec3 n0 = m->normals[idx[0]], n1 = m->normals[idx[1]], n2 = m->normals[idx[2]];
        struct vec3 ns = v3_add(v3_add(v3_scale(n0, b0), v3_scale(n1, b1)), v3_scale(n2, b2));
        ns = v3_normalize(ns);
        if (v3_is_black(ns))
            ns = s->ng;
        s->ng = v3_face_forward(s->ng, ns);
        s->ns = ns;
    } else {
        if (m->flip_normal)
            s->ng = v3_neg(s->ng);
        s->ns = s->ng;
    }
    s->material = m->material;
    s->emission = &m->emission;
}

void embree_surface_triangle(const struct scene_mesh *m, uint32_t prim, float b1, float b2,
                             uint32_t need, struct embree_surface *s)
{
    const uint32_t *idx = m->indices + 3 * (size_t)prim;
    struct vec3 ng =
        embree_triangle_normal(m->positions[idx[0]], m->positions[idx[1]], m->positions[idx[2]]);
    embree_surface_triangle_ng(m, prim, b1, b2, need, ng, s);
}

static void embree_surface_sphere(const struct scene_sphere *sp, struct vec3 org, struct vec3 dir,
                                  float t, uint32_t need, struct embree_surface *s)
{
    struct vec3 pw = v3_add(org, v3_scale(dir, t));
    struct vec3 po = m4_point(&sp->world_to_object, pw);
    float len = v3_length(po);
    /* Reproject onto the surface: the hit distance carries the intersection's rounding. */
    po = len > 0.0f ? v3_scale(po, sp->radius / len) : v3(0, 0, sp->radius);
    s->p = m4_point(&sp->object_to_world, po);
    struct vec3 n = v3_normalize(m4_normal(&sp->world_to_object, po));
    s->ng = sp->reverse_orientation ? v3_neg(n) : n;
    s->ns = s->ng;
    s->material = sp->material;
    s->emission = &sp->emission;
    s->uv.x = s->uv.y = 0.0f;
    s->dpdu = v3(0, 0, 0);
    if (!need)
        return;
    float phi = atan2f(po.y, po.x);
    if (phi < 0.0f)
        phi += (float)(2.0 * VM_PI);
    float cos_theta = fminf(1.0f, fmaxf(-1.0f, po.z / sp->radius));
    s->uv.x = phi * (float)VM_INV_2PI;
    s->uv.y = 1.0f - acosf(cos_theta) * (float)VM_INV_PI;
    if (need & EMBREE_NEED_DPDU)
        s->dpdu = m4_vector(&sp->object_to_world,
                            v3((float)(-2.0 * VM_PI) * po.y, (float)(2.0 * VM_PI) * po.x, 0.0f));
}

/* ---- tracing ------------------------------------------------------------------------------- */

static void embree_ray_init(struct RTCRay *r, struct vec3 org, struct vec3 dir, float tmax)
{
    r->org_x = org.x;
    r->org_y = org.y;
    r->org_z = org.z;
    r->tnear = 0.0f;
    r->dir_x = dir.x;
    r->dir_y = dir.y;
    r->dir_z = dir.z;
    r->time = 0.0f;
    r->tfar = tmax;
    r->mask = EMBREE_MASK_ALL;
    r->id = 0;
    r->flags = 0;
}

/* The surface of a hit (geometry geom, primitive prim, barycentrics u, v, distance t). */
static void embree_hit_surface(const struct embree_scene *es, struct vec3 org, struct vec3 dir,
                               uint32_t geom, uint32_t prim, float u, float v, float t,
                               struct embree_surface *s)
{
    const struct scene *sc = es->sc;
    if (geom < sc->num_meshes)
        embree_surface_triangle_ng(&sc->meshes[geom], prim, u, v, es->need, es->mesh_ng[geom][prim],
                                   s);
    else
        embree_surface_sphere(&sc->spheres[geom - sc->num_meshes], org, dir, t, es->need, s);
    s->t = t;
    s->geom = geom;
    s->prim = prim;
    s->offset = embree_offset(es, s->p);
}

static void embree_context_init(struct RTCIntersectContext *ctx, bool coherent)
{
    rtcInitIntersectContext(ctx);
    ctx->flags =
        coherent ? RTC_INTERSECT_CONTEXT_FLAG_COHERENT : RTC_INTERSECT_CONTEXT_FLAG_INCOHERENT;
}

bool embree_scene_intersect_hit(const struct embree_scene *es, struct vec3 org, struct vec3 dir,
                                float tmax, bool coherent, struct embree_hit *h)
{
    struct RTCIntersectContext ctx;
    embree_context_init(&ctx, coherent);
    struct RTCRayHit rh;
    embree_ray_init(&rh.ray, org, dir, tmax);
    rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
    rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
    rtcIntersect1(es->scene, &ctx, &rh);
    if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID)
        return false;
    *h = (struct embree_hit){.geom = rh.hit.geomID,
                             .prim = rh.hit.primID,
                             .u = rh.hit.u,
                             .v = rh.hit.v,
                             .t = rh.ray.tfar};
    return true;
}

bool embree_scene_intersect(const struct embree_scene *es, struct vec3 org, struct vec3 dir,
                            float tmax, bool coherent, struct embree_surface *s)
{
    struct embree_hit h;
    if (!embree_scene_intersect_hit(es, org, dir, tmax, coherent, &h))
        return false;
    embree_hit_surface(es, org, dir, h.geom, h.prim, h.u, h.v, h.t, s);
    return true;
}

/* Lane i of a 16-wide ray block: the fields of embree_ray_init. */
static void embree_ray16_lane(struct RTCRay16 *r, unsigned i, struct vec3 org, struct vec3 dir,
                              float tmax)
{
    r->org_x[i] = org.x;
    r->org_y[i] = org.y;
    r->org_z[i] = org.z;
    r->tnear[i] = 0.0f;
    r->dir_x[i] = dir.x;
    r->dir_y[i] = dir.y;
    r->dir_z[i] = dir.z;
    r->time[i] = 0.0f;
    r->tfar[i] = tmax;
    r->mask[i] = EMBREE_MASK_ALL;
    r->id[i] = 0;
    r->flags[i] = 0;
}

void embree_scene_intersect16(const struct embree_scene *es, const int *valid,
                              const struct vec3 *org, const struct vec3 *dir, bool coherent,
                              bool *hit, struct embree_surface *s)
{
    if (es->sc->num_spheres > 0) {
        for (unsigned i = 0; i < EMBREE_PACKET; i++)
            hit[i] = valid[i] == EMBREE_LANE_ON &&
                     embree_scene_intersect(es, org[i], dir[i], INFINITY, coherent, &s[i]);
        return;
    }
    struct RTCIntersectContext ctx;
    embree_context_init(&ctx, coherent);
    struct RTCRayHit16 rh;
    for (unsigned i = 0; i < EMBREE_PACKET; i++) {
        if (valid[i] == EMBREE_LANE_ON)
            embree_ray16_lane(&rh.ray, i, org[i], dir[i], INFINITY);
        else
            embree_ray16_lane(&rh.ray, i, v3(0, 0, 0), v3(0, 0, 1), 0.0f);
        rh.hit.geomID[i] = RTC_INVALID_GEOMETRY_ID;
        rh.hit.instID[0][i] = RTC_INVALID_GEOMETRY_ID;
    }
    rtcIntersect16(valid, es->scene, &ctx, &rh);
    for (unsigned i = 0; i < EMBREE_PACKET; i++) {
        hit[i] = valid[i] == EMBREE_LANE_ON && rh.hit.geomID[i] != RTC_INVALID_GEOMETRY_ID;
        if (hit[i])
            embree_hit_surface(es, org[i], dir[i], rh.hit.geomID[i], rh.hit.primID[i], rh.hit.u[i],
                               rh.hit.v[i], rh.ray.tfar[i], &s[i]);
    }
}

void embree_scene_occluded16(const struct embree_scene *es, const int *valid,
                             const struct vec3 *org, const struct vec3 *dir, const float *tmax,
                             bool *occluded)
{
    if (es->sc->num_spheres > 0) {
        for (unsigned i = 0; i < EMBREE_PACKET; i++)
            occluded[i] =
                valid[i] == EMBREE_LANE_ON && embree_scene_occluded(es, org[i], dir[i], tmax[i]);
        return;
    }
    struct RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    struct RTCRay16 r;
    for (unsigned i = 0; i < EMBREE_PACKET; i++)
        embree_ray16_lane(&r, i, valid[i] == EMBREE_LANE_ON ? org[i] : v3(0, 0, 0),
                          valid[i] == EMBREE_LANE_ON ? dir[i] : v3(0, 0, 1),
                          valid[i] == EMBREE_LANE_ON ? tmax[i] : 0.0f);
    rtcOccluded16(valid, es->scene, &ctx, &r);
    for (unsigned i = 0; i < EMBREE_PACKET; i++)
        occluded[i] = valid[i] == EMBREE_LANE_ON && r.tfar[i] < 0.0f;
}

bool embree_scene_occluded(const struct embree_scene *es, struct vec3 org, struct vec3 dir,
                           float tmax)
{
    struct RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    struct RTCRay r;
    embree_ray_init(&r, org, dir, tmax);
    rtcOccluded1(es->scene, &ctx, &r);
    return r.tfar < 0.0f;
}

/* ---- surfaces of many hits: triangles eight at a time -------------------------------------- */

#define EMBREE_SIMD_TARGET __attribute__((target("avx2"))) static inline

/** A batch of embree_scene_surfaces: the builder's slots and the lane of each. */
struct embree_soa {
    struct embree_tri8 t;
    uint32_t lane[EMBREE_TRI8_LANES];
    uint32_t count;
};

/* (a·b0 + c·b1) + d·b2, v3_add(v3_add(v3_scale ...)) of embree_surface_triangle_ng. */
EMBREE_SIMD_TARGET s8_v3 embree_interp8(float v[3][3][EMBREE_TRI8_LANES], __m256 b0, __m256 b1,
                                        __m256 b2)
{
    s8_v3 r;
    for (int c = 0; c < 3; c++) {
        __m256 a = _mm256_add_ps(_mm256_mul_ps(_mm256_loadu_ps(v[0][c]), b0),
                                 _mm256_mul_ps(_mm256_loadu_ps(v[1][c]), b1));
        __m256 x = _mm256_add_ps(a, _mm256_mul_ps(_mm256_loadu_ps(v[2][c]), b2));
        if (c == 0)
            r.x = x;
        else if (c == 1)
            r.y = x;
        else
            r.z = x;
    }
    return r;
}

/* The unit shading normal: v3_normalize of the interpolated normals, ng where that is black. */
EMBREE_SIMD_TARGET s8_v3 embree_shading8(struct embree_tri8 *b, __m256 b0, __m256 b1, __m256 b2,
                                         s8_v3 ng)
{
    __m256 z = _mm256_setzero_ps();
    s8_v3 ns = embree_interp8(b->n, b0, b1, b2);
    __m256 len = _mm256_sqrt_ps(s8_dot(ns, ns));
    __m256 inv = _mm256_div_ps(_mm256_set1_ps(1.0f), len);
    __m256 pos = _mm256_cmp_ps(len, z, _CMP_GT_OQ);
    ns = s8_sel3(
        pos, (s8_v3){_mm256_mul_ps(ns.x, inv), _mm256_mul_ps(ns.y, inv), _mm256_mul_ps(ns.z, inv)},
        ns);
    __m256 black = _mm256_and_ps(
        _mm256_and_ps(_mm256_cmp_ps(ns.x, z, _CMP_EQ_OQ), _mm256_cmp_ps(ns.y, z, _CMP_EQ_OQ)),
        _mm256_cmp_ps(ns.z, z, _CMP_EQ_OQ));
    return s8_sel3(black, ng, ns);
}

/* embree_surface_triangle_ng's p, ng, ns (need = 0) and embree_offset for the batch. */
__attribute__((target("avx2"))) static void embree_build8(const struct embree_scene *es,
                                                          struct embree_tri8 *b)
{
    __m256 neg = _mm256_set1_ps(-0.0f), z = _mm256_setzero_ps();
    __m256 b1 = _mm256_loadu_ps(b->b1), b2 = _mm256_loadu_ps(b->b2);
    __m256 b0 = _mm256_sub_ps(_mm256_sub_ps(_mm256_set1_ps(1.0f), b1), b2);
    s8_v3 p = embree_interp8(b->p, b0, b1, b2);
    s8_v3 ng = s8_load3(b->ng);
    __m256 has_n = _mm256_castsi256_ps(_mm256_loadu_si256((const __m256i *)b->has_n));
    __m256 flip = _mm256_castsi256_ps(_mm256_loadu_si256((const __m256i *)b->flip));
    /* Without vertex normals in any lane, ns is ng everywhere: skip the interpolation. */
    s8_v3 ns = _mm256_movemask_ps(has_n) != 0 ? embree_shading8(b, b0, b1, b2, ng) : ng;
    /* With normals: ng = v3_face_forward(ng, ns); without: negated by flip_normal, ns = ng. */
    __m256 back = _mm256_cmp_ps(s8_dot(ng, ns), z, _CMP_LT_OQ);
    __m256 sign = _mm256_and_ps(_mm256_blendv_ps(flip, back, has_n), neg);
    ng = (s8_v3){_mm256_xor_ps(ng.x, sign), _mm256_xor_ps(ng.y, sign), _mm256_xor_ps(ng.z, sign)};
    ns = s8_sel3(has_n, ns, ng);
    __m256 m = _mm256_max_ps(_mm256_andnot_ps(neg, p.x),
                             _mm256_max_ps(_mm256_andnot_ps(neg, p.y), _mm256_andnot_ps(neg, p.z)));
    __m256 off = _mm256_mul_ps(_mm256_set1_ps(EMBREE_RAY_OFFSET_REL),
                               _mm256_max_ps(m, _mm256_set1_ps(es->offset_floor)));
    s8_store3(b->out_p, p);
    s8_store3(b->out_ng, ng);
    s8_store3(b->out_ns, ns);
    _mm256_storeu_ps(b->out_off, off);
    /* uv = b0·t0 + b1·t1 + b2·t2, left to right */
    for (int c = 0; (es->need & EMBREE_NEED_UV) && c < 2; c++) {
        __m256 a = _mm256_add_ps(_mm256_mul_ps(b0, _mm256_loadu_ps(b->t[0][c])),
                                 _mm256_mul_ps(b1, _mm256_loadu_ps(b->t[1][c])));
        _mm256_storeu_ps(b->out_uv[c],
                         _mm256_add_ps(a, _mm256_mul_ps(b2, _mm256_loadu_ps(b->t[2][c]))));
    }
    _mm256_zeroupper();
}

bool embree_scene_tri8_ok(const struct embree_scene *es)
{
    return (es->need & EMBREE_NEED_DPDU) == 0 && s8_cpu_has_avx2();
}

void embree_tri8_put(const struct embree_scene *es, struct embree_tri8 *b, uint32_t j,
                     const struct embree_hit *h)
{
    const struct scene_mesh *m = &es->sc->meshes[h->geom];
    const uint32_t *idx = m->indices + 3 * (size_t)h->prim;
    b->b1[j] = h->u;
    b->b2[j] = h->v;
    for (int k = 0; k < 3; k++) {
        struct vec3 v = m->positions[idx[k]];
        b->p[k][0][j] = v.x;
        b->p[k][1][j] = v.y;
        b->p[k][2][j] = v.z;
    }
    /* A lane without normals keeps the slot's earlier (finite) values: build8 ignores them. */
    for (int k = 0; m->normals && k < 3; k++) {
        struct vec3 nv = m->normals[idx[k]];
        b->n[k][0][j] = nv.x;
        b->n[k][1][j] = nv.y;
        b->n[k][2][j] = nv.z;
    }
    struct vec3 ng = es->mesh_ng[h->geom][h->prim];
    b->ng[0][j] = ng.x;
    b->ng[1][j] = ng.y;
    b->ng[2][j] = ng.z;
    b->has_n[j] = m->normals ? -1 : 0;
    b->flip[j] = m->flip_normal ? -1 : 0;
    if (!(es->need & EMBREE_NEED_UV))
        return;
    for (int k = 0; k < 3; k++) {
        /* pbrt-v3's default triangle uvs (0, 0), (1, 0), (1, 1), as embree_surface_triangle */
        struct vec2 t =
            m->uvs ? m->uvs[idx[k]] : (struct vec2){k > 0 ? 1.0f : 0.0f, k > 1 ? 1.0f : 0.0f};
        b->t[k][0][j] = t.x;
        b->t[k][1][j] = t.y;
    }
}

void embree_tri8_build(const struct embree_scene *es, struct embree_tri8 *b)
{
    embree_build8(es, b);
}

/* Triangle hit h of lane i into slot `count` of the batch. */
static void embree_soa_put(const struct embree_scene *es, struct embree_soa *b, uint32_t i,
                           const struct embree_hit *h)
{
    uint32_t j = b->count++;
    b->lane[j] = i;
    embree_tri8_put(es, &b->t, j, h);
}

/* Build the batch's surfaces and write them into s (the fields embree_hit_surface sets). */
static void embree_soa_flush(const struct embree_scene *es, struct embree_soa *b,
                             const struct embree_hit *h, struct embree_surface *s)
{
    if (b->count == 0)
        return;
    const struct embree_tri8 *t = &b->t;
    embree_build8(es, &b->t);
    for (uint32_t j = 0; j < b->count; j++) {
        uint32_t i = b->lane[j];
        const struct scene_mesh *m = &es->sc->meshes[h[i].geom];
        struct embree_surface *o = &s[i];
        o->p = v3(t->out_p[0][j], t->out_p[1][j], t->out_p[2][j]);
        o->ng = v3(t->out_ng[0][j], t->out_ng[1][j], t->out_ng[2][j]);
        o->ns = v3(t->out_ns[0][j], t->out_ns[1][j], t->out_ns[2][j]);
        o->dpdu = v3(0, 0, 0);
        o->uv.x = t->out_uv[0][j]; /* 0 in a zeroed batch of a scene without uv */
        o->uv.y = t->out_uv[1][j];
        o->material = m->material;
        o->emission = &m->emission;
        o->t = h[i].t;
        o->geom = h[i].geom;
        o->prim = h[i].prim;
        o->offset = t->out_off[j];
    }
    b->count = 0;
}

void embree_scene_surfaces(const struct embree_scene *es, uint32_t n, const uint32_t *lane,
                           const struct vec3 *org, const struct vec3 *dir,
                           const struct embree_hit *h, const bool *hit, struct embree_surface *s)
{
    /* Zeroed: the kernel also builds the padding lanes of a short batch. */
    struct embree_soa b = {0};
    bool simd = embree_scene_tri8_ok(es);
    for (uint32_t k = 0; k < n; k++) {
        uint32_t i = lane[k];
        if (!hit[i])
            continue;
        if (!simd || h[i].geom >= es->sc->num_meshes) {
            embree_hit_surface(es, org[i], dir[i], h[i].geom, h[i].prim, h[i].u, h[i].v, h[i].t,
                               &s[i]);
            continue;
        }
        embree_soa_put(es, &b, i, &h[i]);
        if (b.count == EMBREE_TRI8_LANES)
            embree_soa_flush(es, &b, h, s);
    }
    embree_soa_flush(es, &b, h, s);
}
