/*
 * lights: every light of a scene as one flat list, light selection, light sampling for
 * next-event estimation and the densities multiple importance sampling needs.
 *
 * Kinds: diffuse area lights, one entry per emitting triangle (pbrt-v3 makes one light per
 * triangle too) and one per emitting sphere; point, spot, distant; infinite (constant radiance,
 * or a lat-long map with importance sampling).
 *
 * Selection: proportional to each light's power (luminance of its emitted flux; pbrt-v3's
 * "power" strategy), LIGHTS_SELECT_UNIFORM on request or when every power is 0. One light
 * needs no table and none is built. Only what the scene uses is built: the env-map
 * distribution exists only for an infinite light with a map.
 *
 * Sampling: a triangle by area (uniform barycentrics), a sphere seen from outside by the solid
 * angle of its cone (uniform inside the cone), from inside — or when its transform is not a
 * similarity — by area in object space; a constant environment uniformly over the sphere, a
 * map by its luminance·sin θ table; delta lights deterministically. Densities are per unit
 * solid angle at the shading point and exclude the selection probability.
 *
 * After lights_init the struct is read-only and shared by all render threads.
 */
#ifndef MCS_WORKER_LIGHTS_H
#define MCS_WORKER_LIGHTS_H

#include <stdbool.h>
#include <stdint.h>

#include "embree_scene.h"
#include "mcs_result.h"
#include "sampling.h"
#include "scene.h"
#include "vecmath.h"

#define LIGHTS_NONE UINT32_MAX /* "no light" index */

enum lights_kind {
    LIGHTS_TRIANGLE = 0, /* shape = mesh index, prim = triangle */
    LIGHTS_SPHERE = 1,   /* shape = sphere index */
    LIGHTS_POINT = 2,    /* shape = scene light index (for all four below) */
    LIGHTS_SPOT = 3,
    LIGHTS_DISTANT = 4,
    LIGHTS_INFINITE = 5, /* env = index into lights.env */
};

enum lights_select {
    LIGHTS_SELECT_POWER = 0,   /* default */
    LIGHTS_SELECT_UNIFORM = 1, /* every light equally likely */
};

struct lights_light {
    uint8_t kind;   /* enum lights_kind */
    uint32_t shape; /* see enum lights_kind */
    uint32_t prim;  /* triangle index for LIGHTS_TRIANGLE */
    uint32_t env;   /* LIGHTS_INFINITE: index into lights.env */
    float area;     /* world-space area (triangles, spheres), scene units² */
    float power;    /* luminance of the emitted flux (selection weight), W */
};

/** The sampling table of one infinite light. */
struct lights_env {
    const struct scene_light *light; /* borrowed from the scene */
    bool has_map;                    /* importance sampled through `dist` */
    struct distrib2d dist;           /* over (φ/2π, θ/π) of luminance·sin θ; zeroed if none */
};

struct lights {
    const struct scene *sc;    /* borrowed */
    struct lights_light *list; /* [count] (owned) */
    uint32_t count;
    float *pmf;              /* [count] selection probabilities (owned) */
    struct distrib1d select; /* power table; zeroed when not needed (count ≤ 1, uniform) */
    bool use_table;          /* pick through `select` */
    uint32_t *mesh_first;    /* [num_meshes]: light of triangle 0, or LIGHTS_NONE (owned) */
    uint32_t *sphere_light;  /* [num_spheres]: light index or LIGHTS_NONE (owned) */
    struct lights_env *env;  /* [num_env] (owned) */
    uint32_t *env_light;     /* [num_env]: light index of each infinite light (owned) */
    uint32_t num_env;
    float *sphere_det;  /* [num_spheres]: |det| of the 3×3 object→world (owned) */
    struct vec3 center; /* scene bounding sphere (for distant/infinite power) */
    float radius;
};

/** One light sample as seen from a shading point. */
struct lights_sample {
    struct vec3 wi; /* unit direction from the shading point towards the light */
    float dist;     /* distance to the sampled point; INFINITY for distant and infinite */
    struct vec3 Li; /* incident radiance (delta lights: intensity / dist² or irradiance) */
    float pdf;      /* solid-angle density (1 for delta lights), selection excluded */
    bool delta;     /* point, spot or distant: no MIS */
};

/**
 * Build the lights of `sc` (borrowed; must outlive *L). `center`/`radius` bound the scene
 * (embree_scene_bounds). On failure *L is zeroed and nothing is allocated. Errors:
 * MCS_ERR_OUT_OF_MEMORY, MCS_ERR_TOO_BIG (more than UINT32_MAX - 1 lights), errors of
 * distrib1d_init / distrib2d_init.
 */
mcs_result lights_init(struct lights *L, const struct scene *sc, struct vec3 center, float radius,
                       enum lights_select strategy);

/** Free what lights_init allocated and zero *L; safe on a zeroed struct and twice. */
void lights_fini(struct lights *L);

/** Pick a light with u in [0, 1); *pmf its probability. LIGHTS_NONE when there is none. */
uint32_t lights_pick(const struct lights *L, float u, float *pmf);

/** Selection probability of light i. */
static inline float lights_pmf(const struct lights *L, uint32_t i)
{
    return L->pmf[i];
}

/**
 * Sample light i from shading point p with u in [0, 1)². Returns false when the sample carries
 * no light (back side of a one-sided emitter, outside a spot cone, zero density).
 */
bool lights_sample(const struct lights *L, uint32_t i, struct vec3 p, const float u[2],
                   struct lights_sample *out);

/** Light index of the emitter hit at s (LIGHTS_NONE when the shape does not emit). */
uint32_t lights_of_surface(const struct lights *L, const struct embree_surface *s);

/**
 * Radiance an area emitter at surface s sends towards w (unit, from s towards the viewer):
 * its L where it emits (one-sided: dot(ng, w) > 0) and 0 elsewhere.
 */
struct vec3 lights_area_radiance(const struct embree_surface *s, struct vec3 w);

/**
 * Solid-angle density with which lights_sample(i, p, ·) would produce the point of surface s
 * (an emitter hit from p along the unit direction wi).
 */
float lights_area_pdf(const struct lights *L, uint32_t i, struct vec3 p,
                      const struct embree_surface *s, struct vec3 wi);

/** Radiance of infinite light k (0 ≤ k < num_env) along the unit world direction w (escaping). */
struct vec3 lights_env_radiance(const struct lights *L, uint32_t k, struct vec3 w);

/** Solid-angle density of sampling direction w from infinite light k. */
float lights_env_pdf(const struct lights *L, uint32_t k, struct vec3 w);

#endif
