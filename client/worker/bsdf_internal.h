/*
 * bsdf_internal: what bsdf.c shares with the per-family lobe files (bsdf_microfacet.c,
 * bsdf_dielectric.c). Not for the renderer: it uses bsdf.h only.
 *
 * Every lobe function takes wo/wi in the local frame. Two-sided (opaque) lobes are called with
 * wo.z > 0 already: bsdf.c mirrors the configuration when the viewer is below the surface. A
 * lobe's sample function fills wi, flags and eta, and, for delta lobes only, f and pdf (the
 * lobe's own discrete probability); bsdf.c evaluates f and pdf of non-delta samples itself, so
 * that they equal bsdf_eval/bsdf_pdf exactly.
 */
#ifndef MCS_WORKER_BSDF_INTERNAL_H
#define MCS_WORKER_BSDF_INTERNAL_H

#include "bsdf.h"

/*
 * Cosines below this are treated as grazing: f = pdf = 0. At 1e-6 the microfacet terms 1/cos
 * are still far from float overflow and the lost solid angle (2 pi 1e-6 sr) is negligible.
 */
#define BSDF_COS_EPS  1e-6f
#define BSDF_LEN2_EPS 1e-12f /* squared length under which a half vector is degenerate */

static inline struct vec3 bsdf_reflect(struct vec3 w, struct vec3 n)
{
    return v3_sub(v3_scale(n, 2.0f * v3_dot(w, n)), w);
}

static inline float bsdf_mean3(struct vec3 v)
{
    return (v.x + v.y + v.z) * (1.0f / 3.0f);
}

/* conductor, coat and substrate lobes (bsdf_microfacet.c); wo.z > 0 */
/* f (returned) and pdf (*pdf) of the pair together: they share the half vector */
struct vec3 bsdf_microfacet_eval_pdf(const struct bsdf_lobe *l, struct vec3 wo, struct vec3 wi,
                                     float *pdf);
bool bsdf_microfacet_sample(const struct bsdf_lobe *l, struct vec3 wo, float uc, const float u2[2],
                            struct bsdf_sample *s);
/* Fresnel-weighted tint of a conductor or coat lobe at cosine c (for eval and albedo). */
struct vec3 bsdf_microfacet_fresnel(const struct bsdf_lobe *l, float c);
struct vec3 bsdf_microfacet_albedo(const struct bsdf_lobe *l, float c);

/* smooth and rough dielectric lobes (bsdf_dielectric.c); either side */
struct vec3 bsdf_dielectric_eval(const struct bsdf_lobe *l, struct vec3 wo, struct vec3 wi);
float bsdf_dielectric_pdf(const struct bsdf_lobe *l, struct vec3 wo, struct vec3 wi);
bool bsdf_dielectric_sample(const struct bsdf_lobe *l, struct vec3 wo, float uc, const float u2[2],
                            struct bsdf_sample *s);
struct vec3 bsdf_dielectric_albedo(const struct bsdf_lobe *l, float cos_o);

#endif
