/*
 * embree_scene: the Embree 3 acceleration structure of a loaded scene, and what a hit means.
 *
 * One RTCDevice and one RTCScene per job. Geometry IDs are fixed so a hit maps back to the
 * scene without a lookup table: mesh i is geometry i (RTC_GEOMETRY_TYPE_TRIANGLE sharing the
 * scene's vertex and index arrays), sphere j is geometry num_meshes + j (an Embree
 * RTC_GEOMETRY_TYPE_SPHERE_POINT when its transform is a similarity, else a user geometry that
 * intersects in object space). Embree's error callback is installed right after rtcNewDevice;
 * any error it reports fails the build with MCS_ERR_EMBREE.
 *
 * After embree_scene_create the structure is read-only: rays may be traced from any number of
 * threads. The scene passed in is borrowed and must outlive the embree_scene. Render threads
 * must enable FTZ/DAZ themselves (embree_thread_init) — Embree warns of a severe slowdown
 * otherwise.
 */
#ifndef MCS_WORKER_EMBREE_SCENE_H
#define MCS_WORKER_EMBREE_SCENE_H

#include <stdbool.h>
#include <stdint.h>

#include <embree3/rtcore.h>

#include "mcs_result.h"
#include "scene.h"
#include "vecmath.h"

/*
 * Ray origins are pushed off the surface along the geometric normal by this fraction of the
 * hit point's largest absolute coordinate, or of EMBREE_RAY_OFFSET_SCENE_FRAC times the scene's
 * bounding radius when that is larger (points near the origin still carry the rounding of
 * vertices far from it). It covers the float rounding of the barycentric interpolation
 * (≈ 7 ulp = 4e-7 relative) with a wide margin and stays far below the feature sizes of the
 * scenes (a 1 km scene gets ~1 cm).
 */
#define EMBREE_RAY_OFFSET_REL        1e-5f
#define EMBREE_RAY_OFFSET_SCENE_FRAC 0.1f
/* Shadow rays stop this fraction short of the light sample so they do not hit the emitter. */
#define EMBREE_SHADOW_SHORTEN 1e-4f

/** A surface point hit by a ray, in world space. */
struct embree_surface {
    struct vec3 p;     /* hit point */
    struct vec3 ng;    /* unit geometric normal, pbrt-v3 orientation (scene.h header) */
    struct vec3 ns;    /* unit shading normal (interpolated N, else ng) */
    struct vec3 dpdu;  /* tangent along u (not unit; may be zero: then any tangent will do) */
    struct vec2 uv;    /* surface parameterisation (scene.h header) */
    float t;           /* ray distance to the hit */
    float offset;      /* distance to push spawned rays off the surface */
    uint32_t geom;     /* geometry ID: mesh index, or num_meshes + sphere index */
    uint32_t prim;     /* triangle index within the mesh (0 for spheres) */
    uint32_t material; /* index into scene->materials */
    const struct scene_emission *emission; /* the shape's emission (emission->present may be
                                              false), borrowed from the scene */
};

struct embree_scene; /* opaque */

/**
 * Build the Embree scene for `sc` (borrowed; must outlive the result). `threads` caps Embree's
 * own build threads (0 = Embree's default). On success *out is the caller's
 * (embree_scene_destroy). Errors: MCS_ERR_EMBREE (device or build failure, message in err),
 * MCS_ERR_OUT_OF_MEMORY, MCS_ERR_INVALID_ARGUMENT.
 */
mcs_result embree_scene_create(const struct scene *sc, uint32_t threads, struct embree_scene **out,
                               char err[MCS_ERR_LEN]);

/** Release everything and set *es to NULL; NULL and *es == NULL are no-ops. */
void embree_scene_destroy(struct embree_scene **es);

/** Enable flush-to-zero and denormals-are-zero on the calling thread (each render thread). */
void embree_thread_init(void);

/**
 * Closest hit of the ray org + t·dir, t in (0, tmax] (dir need not be unit; t is in its units).
 * On a hit fills *s and returns true. `coherent` hints a camera ray. Thread-safe.
 */
bool embree_scene_intersect(const struct embree_scene *es, struct vec3 org, struct vec3 dir,
                            float tmax, bool coherent, struct embree_surface *s);

/** A closest hit before its surface is built (embree_scene_intersect_hit). */
struct embree_hit {
    uint32_t geom, prim; /* as in struct embree_surface */
    float u, v, t;       /* Embree's barycentrics and distance */
};

/** embree_scene_intersect's trace without the surface: true and *h on a hit. Thread-safe. */
bool embree_scene_intersect_hit(const struct embree_scene *es, struct vec3 org, struct vec3 dir,
                                float tmax, bool coherent, struct embree_hit *h);

/**
 * The surfaces s[i] of the hits h[i] (rays org[i] + t·dir[i]) of the listed lanes i = lane[k],
 * k < n, that have hit[i], exactly as embree_scene_intersect fills them, bit for bit: triangle
 * hits of scenes that need no dpdu are built eight at a time with AVX2 (the same IEEE operations
 * in the same order) where the CPU has it, the others one by one. Thread-safe.
 */
void embree_scene_surfaces(const struct embree_scene *es, uint32_t n, const uint32_t *lane,
                           const struct vec3 *org, const struct vec3 *dir,
                           const struct embree_hit *h, const bool *hit, struct embree_surface *s);

/*
 * The 8-wide triangle builder of embree_scene_surfaces, for callers that keep hits in structure
 * of arrays (the wave-simd loop): slot j gets a triangle hit with embree_tri8_put, then
 * embree_tri8_build writes every slot's p, ng, ns, spawn offset and, in scenes that need uv,
 * uv: the bits embree_scene_intersect gives that hit (material, emission, dpdu = 0, t, geom and
 * prim are the caller's to take from the hit and its mesh; uv is 0 in scenes that need none).
 * Only where embree_scene_tri8_ok; slots never filled are built from whatever finite values they
 * hold (a zeroed batch is fine).
 */
#define EMBREE_TRI8_LANES 8

/** Eight triangle hits in structure of arrays: the inputs, then the built surface. */
struct embree_tri8 {
    float b1[EMBREE_TRI8_LANES], b2[EMBREE_TRI8_LANES];
    float p[3][3][EMBREE_TRI8_LANES]; /* vertex k's coordinate c at p[k][c] */
    float n[3][3][EMBREE_TRI8_LANES]; /* vertex normals (has_n lanes) */
    float ng[3][EMBREE_TRI8_LANES];   /* the plane's unit normal (computed once per triangle) */
    float t[3][2][EMBREE_TRI8_LANES]; /* vertex k's (u, v) at t[k] (scenes that need uv) */
    int32_t has_n[EMBREE_TRI8_LANES]; /* −1: the mesh has vertex normals */
    int32_t flip[EMBREE_TRI8_LANES];  /* −1: flip_normal */
    float out_p[3][EMBREE_TRI8_LANES], out_ng[3][EMBREE_TRI8_LANES], out_ns[3][EMBREE_TRI8_LANES];
    float out_off[EMBREE_TRI8_LANES];
    float out_uv[2][EMBREE_TRI8_LANES]; /* scenes that need uv */
};

/** True when embree_tri8_build serves this scene's triangle hits: they need no dpdu (no
    anisotropic material), and the CPU runs AVX2 (s8_cpu_has_avx2). */
bool embree_scene_tri8_ok(const struct embree_scene *es);

/** Triangle hit h (h->geom a mesh) into slot j < EMBREE_TRI8_LANES of b. */
void embree_tri8_put(const struct embree_scene *es, struct embree_tri8 *b, uint32_t j,
                     const struct embree_hit *h);

/** Build every slot of b (see above). Only where embree_scene_tri8_ok. Thread-safe. */
void embree_tri8_build(const struct embree_scene *es, struct embree_tri8 *b);

/** True when anything blocks org + t·dir for t in (0, tmax). Thread-safe. */
bool embree_scene_occluded(const struct embree_scene *es, struct vec3 org, struct vec3 dir,
                           float tmax);

/*
 * Packets: EMBREE_PACKET rays traced together (rtcIntersect16 / rtcOccluded16). `valid` is
 * Embree's lane mask: EMBREE_LANE_ON traces lane i, EMBREE_LANE_OFF leaves it out; it must be
 * aligned to EMBREE_PACKET_ALIGN bytes (Embree's packet loads fault otherwise); lanes left out
 * are given a harmless ray (Embree's kernels check every lane's ray). Each lane's result is
 * that lane's ray's alone, and the one rtcIntersect1 / rtcOccluded1 give: Embree's triangle
 * packet kernels run the same tests in the same order (test_render_packet compares the bits),
 * but its sphere packet kernels round t differently, so a scene with spheres traces a packet's
 * lanes one by one.
 */
#define EMBREE_PACKET       16
#define EMBREE_PACKET_ALIGN 64
#define EMBREE_LANE_ON      (-1)
#define EMBREE_LANE_OFF     0

/**
 * Closest hits of the valid lanes' rays org[i] + t·dir[i], t in (0, ∞): hit[i] tells whether
 * lane i hit (false for lanes left out), s[i] is filled as embree_scene_intersect fills it.
 * Arrays of EMBREE_PACKET elements. Thread-safe.
 */
void embree_scene_intersect16(const struct embree_scene *es, const int *valid,
                              const struct vec3 *org, const struct vec3 *dir, bool coherent,
                              bool *hit, struct embree_surface *s);

/** occluded[i]: anything blocks org[i] + t·dir[i], t in (0, tmax[i]) (false for lanes off). */
void embree_scene_occluded16(const struct embree_scene *es, const int *valid,
                             const struct vec3 *org, const struct vec3 *dir, const float *tmax,
                             bool *occluded);

/** Origin for a ray leaving surface s towards w: p pushed by s->offset to w's side of ng. */
static inline struct vec3 embree_spawn_origin(const struct embree_surface *s, struct vec3 w)
{
    float side = v3_dot(w, s->ng) >= 0.0f ? s->offset : -s->offset;
    return v3_add(s->p, v3_scale(s->ng, side));
}

/* What embree_surface_triangle computes beyond p, ng, ns, material and emission. */
enum embree_need {
    EMBREE_NEED_UV = 1u << 0,   /* uv: some material is textured */
    EMBREE_NEED_DPDU = 1u << 1, /* dpdu: some material is anisotropic (else dpdu = 0) */
};

/**
 * Surface of triangle `prim` of mesh m at barycentrics (b1, b2) (point = b0·p0 + b1·p1 + b2·p2):
 * p, ng, ns, material and emission, plus uv and dpdu as `need` (enum embree_need) asks (else
 * uv = (0, 0) and dpdu = 0); t, offset, geom and prim are left to the caller. Shared with light
 * sampling so emitters and hits agree on the normal's orientation.
 */
void embree_surface_triangle(const struct scene_mesh *m, uint32_t prim, float b1, float b2,
                             uint32_t need, struct embree_surface *s);

/** The committed RTCScene (borrowed; for benchmarks that trace raw Embree rays). */
RTCScene embree_scene_rtc(const struct embree_scene *es);

/** World-space bounding sphere of all geometry (centre, radius ≥ 0; radius 0 when empty). */
void embree_scene_bounds(const struct embree_scene *es, struct vec3 *center, float *radius);

#endif
