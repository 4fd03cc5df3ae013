/*
 * material_eval: a scene material, with its textures looked up at a hit, as a struct bsdf.
 *
 * The one place that maps pbrt-v3 material parameters to the BSDF constructors of bsdf.h:
 * textures evaluated at the hit's (u, v), roughness remapped with pbrt-v3's RoughnessToAlpha
 * where the material's remaproughness is true, uber's opacity and dielectric index passed on.
 * Matte's Oren-Nayar σ is not modelled (Lambert): the shared scenes use σ = 0. Pure and
 * thread-safe; never allocates.
 */
#ifndef MCS_WORKER_MATERIAL_EVAL_H
#define MCS_WORKER_MATERIAL_EVAL_H

#include <stdint.h>

#include "bsdf.h"
#include "scene.h"
#include "vecmath.h"

/**
 * Build the BSDF of material `material` (an index into sc->materials, < num_materials) at
 * surface parameter uv. An out-of-range index gives a black BSDF.
 */
void material_eval(const struct scene *sc, uint32_t material, struct vec2 uv, struct bsdf *out);

#endif
