/*
 * fresnel: unpolarised Fresnel reflectance of smooth interfaces (Born & Wolf, "Principles of
 * Optics", §1.5.2 for dielectrics and §14.2 for absorbing media).
 *
 * Indices are relative: eta = n_inside / n_outside for a dielectric whose outside is z > 0;
 * eta + i k is the conductor's complex index relative to the outside medium. cos_i is the
 * cosine between the incident direction and the normal of the outside (its sign picks the side
 * for dielectrics). Pure functions; results in [0, 1].
 */
#ifndef MCS_WORKER_FRESNEL_H
#define MCS_WORKER_FRESNEL_H

#include "vecmath.h"

/**
 * Dielectric reflectance for light arriving at cosine cos_i (> 0: from outside, < 0: from
 * inside, where the index ratio is 1/eta). 1 under total internal reflection; eta <= 0 or
 * non-finite is treated as 1 (reflectance 0).
 */
float fresnel_dielectric(float cos_i, float eta);

/**
 * The refracted cosine: |cos theta_t| for light at cos_i (side as above), or -1 under total
 * internal reflection. Shares the Snell computation with fresnel_dielectric's callers.
 */
float fresnel_cos_transmitted(float cos_i, float eta);

/** Conductor reflectance for |cos_i| with complex index eta + i k (one channel, exact). */
float fresnel_conductor(float cos_i, float eta, float k);

/** fresnel_conductor per RGB channel. */
struct vec3 fresnel_conductor_rgb(float cos_i, struct vec3 eta, struct vec3 k);

/** Schlick's approximation r0 + (1 - r0)(1 - |cos_i|)^5 per channel (for FresnelBlend). */
struct vec3 fresnel_schlick_rgb(float cos_i, struct vec3 r0);

#endif
