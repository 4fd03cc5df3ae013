/*
 * microfacet: the anisotropic GGX / Trowbridge-Reitz distribution of microfacet normals
 * (Trowbridge & Reitz 1975; Walter et al. 2007), its Smith masking-shadowing and visible-normal
 * sampling (Heitz 2018, "Sampling the GGX Distribution of Visible Normals", JCGT 7(4)).
 *
 * All vectors are in the local shading frame (z = macro-surface normal); microfacet normals m
 * have m.z > 0. alpha_x stretches the distribution along x, alpha_y along y.
 *
 * Masking-shadowing is Smith's *height-correlated* form G2 = 1 / (1 + Lambda(wo) + Lambda(wi))
 * (Heitz 2014, "Understanding the masking-shadowing function", eq. 99), as in pbrt-v3/v4; it is
 * symmetric in (wo, wi), so microfacet BSDFs built on it stay reciprocal.
 *
 * Pure, allocation-free functions; results are finite (0 where a formula would divide by 0).
 */
#ifndef MCS_WORKER_MICROFACET_H
#define MCS_WORKER_MICROFACET_H

#include <stdbool.h>

#include "vecmath.h"

/*
 * Below this alpha a lobe is treated as smooth (delta). A float GGX lobe narrower than this
 * peaks at D = 1/(pi alpha^2) > 3e5 and its samples and evaluations disagree by rounding; pbrt-v4
 * draws the same line.
 */
#define MICROFACET_ALPHA_MIN 1e-3f
#define MICROFACET_ALPHA_MAX 1e2f  /* beyond this the lobe is flat anyway; keeps sampling finite */
#define MICROFACET_REMAP_MIN 1e-3f /* smallest roughness fed to the pbrt-v3 remap polynomial */

/** A GGX distribution; both alphas >= MICROFACET_ALPHA_MIN (see microfacet_init). */
struct microfacet {
    float alpha_x, alpha_y;
};

/** Distribution with the given alphas, each clamped to [MICROFACET_ALPHA_MIN, _MAX] (NaN: MIN). */
struct microfacet microfacet_init(float alpha_x, float alpha_y);

/** True when both alphas are below MICROFACET_ALPHA_MIN: the lobe should be a delta. */
bool microfacet_is_smooth(float alpha_x, float alpha_y);

/** Normal distribution D(m) (per unit projected area, ∫ D(m) m.z dm = 1); 0 for m.z <= 0. */
float microfacet_d(const struct microfacet *md, struct vec3 m);

/** Smith Lambda(w) (Heitz 2014 eq. 72 for GGX); 0 at normal incidence. */
float microfacet_lambda(const struct microfacet *md, struct vec3 w);

/** Smith masking G1(w) = 1 / (1 + Lambda(w)). */
float microfacet_g1(const struct microfacet *md, struct vec3 w);

/** Height-correlated masking-shadowing G2(wo, wi) = 1 / (1 + Lambda(wo) + Lambda(wi)). */
float microfacet_g(const struct microfacet *md, struct vec3 wo, struct vec3 wi);

/**
 * Density of visible normals seen from w: D_w(m) = G1(w) max(0, w·m) D(m) / |w.z| (Heitz 2014
 * eq. 38), evaluated with w mirrored into z > 0; 0 for w.z == 0.
 */
float microfacet_pdf_visible(const struct microfacet *md, struct vec3 w, struct vec3 m);

/**
 * Sample a microfacet normal m (m.z > 0) from D_w for the viewer direction w (mirrored into
 * z > 0 first, as for a dielectric seen from inside); u in [0, 1)^2. Heitz 2018, listing 1.
 */
struct vec3 microfacet_sample_visible(const struct microfacet *md, struct vec3 w, const float u[2]);

#endif
