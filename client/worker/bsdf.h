/*
 * bsdf: the render worker's scattering functions, one small value per shading point.
 *
 * A struct bsdf is built from already-evaluated material parameters (textures looked up by the
 * caller) and holds at most BSDF_MAX_LOBES lobes. It never allocates and does not know the scene
 * description. Every direction is in the local shading frame: z is the shading normal, x/y the
 * tangents (anisotropic roughness alpha_u runs along x). The caller maps world <-> local with
 * v3_basis(n) and rejects light leaks through the geometric normal as it sees fit. v3_basis's
 * tangent is arbitrary, which is right for every isotropic lobe (all the shared scenes have
 * uroughness = vroughness); an anisotropic one needs x along the surface's dp/du, as in pbrt-v3.
 *
 * Conventions (pbrt-v3 / pbrt-v4, TransportMode::Radiance):
 *  - wo points towards the viewer, wi towards the light; both unit, both leaving the surface.
 *  - Opaque lobes are two-sided: a wo below the surface (wo.z < 0) sees the mirrored lobe, as in
 *    pbrt-v3, so a mesh with inward normals still shades. wi on the other side of wo gives 0.
 *  - Dielectrics are one interface: z > 0 is the outside (index 1), z < 0 the inside (index
 *    eta). Transmitted radiance is scaled by 1/eta'^2 (eta' = index ratio across the boundary),
 *    so f(wo, wi) / eta_i^2 = f(wi, wo) / eta_o^2 (Veach 1997 §5.2) instead of plain reciprocity.
 *  - bsdf_eval returns f only: the caller multiplies by |cos theta_i| = |wi.z|.
 *  - Delta lobes (smooth mirror, smooth glass, smooth metal, pass-through) have no density:
 *    bsdf_eval and bsdf_pdf ignore them, and only bsdf_sample can produce them.
 *  - Nothing here returns NaN or Inf: grazing angles, zero-length vectors, wo on the wrong side
 *    or parameters out of range give f = 0 and pdf = 0.
 *
 * Families (the pbrt-v3 material each constructor stands for):
 *   matte     bsdf_init_lambert      Kd/pi
 *   metal     bsdf_init_conductor    GGX + exact complex Fresnel (eta, k per channel)
 *   glass     bsdf_init_dielectric   smooth Fresnel specular, or rough GGX (Walter et al. 2007)
 *   substrate bsdf_init_substrate    Ashikhmin-Shirley 2000 (pbrt-v3 FresnelBlend) with GGX
 *   plastic   bsdf_init_plastic      Lambert + GGX reflection with dielectric Fresnel (1 -> 1.5)
 *   mirror    bsdf_init_mirror       perfect specular reflection tinted by Kr, no Fresnel
 *   uber      bsdf_init_uber         pbrt-v3 UberMaterial: opacity pass-through, Lambert, GGX
 *                                    reflection and a smooth dielectric (Kr, Kt), all optional
 * Microfacet details (GGX, Smith height-correlated G, visible-normal sampling) are in
 * microfacet.h; Fresnel formulas in fresnel.h.
 *
 * Albedo (bsdf_albedo, the G-buffer of ALGORITHM.md §3.1): a texture-evaluated, view-dependent
 * estimate of the directional reflectance (reflection + transmission), each lobe contributing
 * its own term, summed and clamped to [0, 1] per channel. F_d(c) is the dielectric Fresnel at
 * cosine c = |wo.z|, F_c(c) the conductor's, S(c) = Ks + (1 - Ks)(1 - c)^5 (Schlick):
 *   matte      Kd
 *   metal      F_c(c)                     (the single-scattering GGX albedo is a little lower:
 *                                          bsdf_directional_albedo gives it, too slow per sample)
 *   glass      Kr F_d(c) + Kt (1 - F_d(c)) (the transmitted part counts: glass is not black)
 *   substrate  Kd (1 - Ks) + S(c)
 *   plastic    Kd + Ks F_d(c)
 *   mirror     Kr
 *   uber       opacity (Kd + Ks F_d(c) + Kr F_d(c) + Kt (1 - F_d(c))); the see-through part
 *              (1 - opacity) is not reflectance and contributes 0, as in the reference.
 *
 * Multi-lobe sampling (one-sample MIS model, Veach 1997 §9.2.4): lobe i is picked with
 * probability w_i / sum(w), w_i = the mean of the lobe's RGB tint (Kd, Ks, Kr + Kt, 1 for metal,
 * 1 - opacity for the pass-through). For a non-delta pick, bsdf_sample returns the sum of every
 * non-delta lobe's f and the combined pdf sum_i p_i pdf_i, i.e. exactly bsdf_eval/bsdf_pdf at the
 * sampled wi. For a delta pick it returns that lobe's delta weight and p_i times the lobe's own
 * discrete probability (e.g. the Fresnel reflect/refract choice).
 *
 * Thread-safety: all functions are pure; a struct bsdf may be read by any number of threads.
 */
#ifndef MCS_WORKER_BSDF_H
#define MCS_WORKER_BSDF_H

#include <stdbool.h>
#include <stdint.h>

#include "microfacet.h"
#include "vecmath.h"

#define BSDF_MAX_LOBES 4 /* uber: pass-through + Lambert + GGX coat + smooth dielectric */

/* Lobe and sample flags (pbrt's BxDFType); a sample carries exactly one of R/T and one of D/G/S. */
enum bsdf_flag {
    BSDF_REFLECTION = 1 << 0,   /* wi on the side of wo */
    BSDF_TRANSMISSION = 1 << 1, /* wi on the other side */
    BSDF_DIFFUSE = 1 << 2,      /* wide lobe (Lambert, substrate) */
    BSDF_GLOSSY = 1 << 3,       /* microfacet lobe with alpha >= MICROFACET_ALPHA_MIN */
    BSDF_SPECULAR = 1 << 4,     /* delta lobe: no pdf, skip MIS and NEE */
};

/* Which formula a lobe evaluates (internal to bsdf*.c; exposed for tests and debugging). */
enum bsdf_lobe_kind {
    BSDF_LOBE_LAMBERT = 0,     /* r = Kd */
    BSDF_LOBE_CONDUCTOR = 1,   /* eta, k per channel; delta when alpha < MICROFACET_ALPHA_MIN */
    BSDF_LOBE_DIELECTRIC = 2,  /* r = Kr, t = Kt, eta.x = index; rough or smooth */
    BSDF_LOBE_COAT = 3,        /* r = Ks, GGX reflection with dielectric Fresnel eta.x */
    BSDF_LOBE_SUBSTRATE = 4,   /* r = Kd, t = Ks (Rs); Ashikhmin-Shirley / FresnelBlend */
    BSDF_LOBE_MIRROR = 5,      /* r = Kr, delta reflection without Fresnel */
    BSDF_LOBE_PASSTHROUGH = 6, /* r = 1 - opacity, delta transmission wi = -wo, eta 1 */
};

/** One lobe: a formula and its parameters. Fields a kind does not use are 0. */
struct bsdf_lobe {
    struct vec3 r;   /* reflective tint (see enum bsdf_lobe_kind), [0, 1] per channel */
    struct vec3 t;   /* transmissive tint / second colour, [0, 1] per channel */
    struct vec3 eta; /* conductor: real index per channel; dielectric/coat: eta.x */
    struct vec3 k;   /* conductor: absorption per channel */
    float alpha_x;   /* GGX alpha along the local x axis (0: smooth) */
    float alpha_y;   /* GGX alpha along y */
    float weight;    /* sampling weight before normalisation, > 0 */
    uint8_t kind;    /* enum bsdf_lobe_kind */
    uint8_t flags;   /* enum bsdf_flag: every flag the lobe can produce */
};

/** A BSDF: up to BSDF_MAX_LOBES lobes. A plain value: copy it, no fini needed. */
struct bsdf {
    struct bsdf_lobe lobe[BSDF_MAX_LOBES];
    float weight_sum; /* sum of lobe[i].weight, > 0 when nlobes > 0 */
    uint8_t nlobes;   /* 0: black (no scattering, bsdf_sample fails) */
    uint8_t flags;    /* union of the lobes' flags */
};

/** What bsdf_sample drew. */
struct bsdf_sample {
    struct vec3 wi; /* sampled incident direction, local frame, unit */
    struct vec3 f;  /* non-delta: bsdf_eval(wo, wi); delta: the delta's weight, so that the
                       throughput factor is always f·|wi.z| / pdf */
    float pdf;      /* non-delta: bsdf_pdf(wo, wi) (solid angle); delta: discrete probability */
    float eta;      /* transmission: ratio of the index on wi's side to wo's side (pbrt-v4's
                       etap; RR etaScale *= eta^2); 1 for reflection */
    uint8_t flags;  /* enum bsdf_flag of the lobe drawn: one of R/T and one of D/G/S */
};

/*
 * Constructors. Colours are clamped to [0, 1]; alphas below MICROFACET_ALPHA_MIN make the lobe
 * smooth (delta); a lobe whose tint is black is not added. The resulting BSDF may have no lobe
 * at all (black): eval/pdf give 0 and sample fails. Never fail, never allocate.
 */

/** matte: Lambertian reflection Kd/pi. */
void bsdf_init_lambert(struct bsdf *b, struct vec3 kd);

/**
 * metal: GGX conductor with exact complex Fresnel of index eta + i·k (relative to vacuum) per
 * channel; smooth when both alphas are below MICROFACET_ALPHA_MIN. Untinted (pbrt-v3 metal).
 */
void bsdf_init_conductor(struct bsdf *b, struct vec3 eta, struct vec3 k, float alpha_u,
                         float alpha_v);

/**
 * glass: dielectric interface of interior index eta (exterior 1), reflection tinted by kr and
 * transmission by kt; smooth (pbrt-v3 FresnelSpecular) when both alphas are below
 * MICROFACET_ALPHA_MIN, otherwise rough (Walter et al. 2007) with both reflection and
 * transmission. eta <= 0 or non-finite is treated as 1 (an index-matched, invisible interface
 * that still reflects nothing and transmits kt).
 */
void bsdf_init_dielectric(struct bsdf *b, float eta, float alpha_u, float alpha_v, struct vec3 kr,
                          struct vec3 kt);

/** substrate: pbrt-v3 FresnelBlend (Ashikhmin & Shirley 2000) with a GGX specular lobe. */
void bsdf_init_substrate(struct bsdf *b, struct vec3 kd, struct vec3 ks, float alpha_u,
                         float alpha_v);

/**
 * plastic: pbrt-v3 PlasticMaterial, Lambert(kd) + GGX reflection (ks) with the dielectric Fresnel
 * of an air -> 1.5 interface. (pbrt-v3 passes the indices the other way round, which makes its
 * Fresnel total-internal-reflect above 41.8°; we use the physical order.)
 */
void bsdf_init_plastic(struct bsdf *b, struct vec3 kd, struct vec3 ks, float alpha);

/** mirror: perfect specular reflection tinted by kr, no Fresnel (pbrt-v3 MirrorMaterial). */
void bsdf_init_mirror(struct bsdf *b, struct vec3 kr);

/** pbrt-v3 UberMaterial parameters, already texture-evaluated. */
struct bsdf_uber_params {
    struct vec3 kd;      /* diffuse (default 0.25) */
    struct vec3 ks;      /* glossy reflection (default 0.25) */
    struct vec3 kr;      /* smooth specular reflection (default 0) */
    struct vec3 kt;      /* smooth specular transmission (default 0) */
    struct vec3 opacity; /* 1: opaque (default); 1 - opacity passes straight through */
    float alpha_u;       /* GGX alpha of the ks lobe (after any roughness remap) */
    float alpha_v;
    float eta; /* index of the Fresnel of ks, kr, kt (default 1.5; caustic-glass uses 1, which
                  makes F = 0: its ks and kr lobes then reflect nothing, as in pbrt-v3) */
};

/**
 * uber: pbrt-v3 UberMaterial. Lobes: pass-through (1 - opacity), Lambert (opacity·kd), GGX coat
 * (opacity·ks, dielectric Fresnel eta), smooth dielectric (opacity·kr, opacity·kt, eta).
 */
void bsdf_init_uber(struct bsdf *b, const struct bsdf_uber_params *p);

/**
 * pbrt-v3 TrowbridgeReitzDistribution::RoughnessToAlpha: the polynomial fit in log(roughness)
 * that maps a perceptual "roughness" to GGX alpha, for materials with remaproughness true.
 * Roughness is clamped below to MICROFACET_REMAP_MIN first. Non-finite or negative gives 0.
 */
float bsdf_roughness_to_alpha(float roughness);

/*
 * Queries. wo and wi are local, unit; results are finite and non-negative.
 */

/** f(wo, wi) summed over the non-delta lobes, without the cosine; 0 for delta-only BSDFs. */
struct vec3 bsdf_eval(const struct bsdf *b, struct vec3 wo, struct vec3 wi);

/** Solid-angle pdf of bsdf_sample drawing wi from its non-delta lobes (sum_i p_i pdf_i). */
float bsdf_pdf(const struct bsdf *b, struct vec3 wo, struct vec3 wi);

/** bsdf_eval and bsdf_pdf of one pair in one pass (the same values, bit for bit): f returned,
 *  the pdf in *pdf. */
struct vec3 bsdf_eval_pdf(const struct bsdf *b, struct vec3 wo, struct vec3 wi, float *pdf);

/**
 * Draw wi given wo. u1 picks the lobe (and is then reused, rescaled, for discrete choices
 * inside it); u2 drives the direction. All in [0, 1). Returns false (and s->pdf = 0, s->f = 0)
 * when nothing was drawn: black BSDF, grazing wo, or a direction the lobe cannot produce.
 * Usage: beta *= s.f * |s.wi.z| / s.pdf; skip MIS when s.flags & BSDF_SPECULAR.
 */
bool bsdf_sample(const struct bsdf *b, struct vec3 wo, float u1, const float u2[2],
                 struct bsdf_sample *s);

/** True when every lobe is a delta lobe (next-event estimation cannot help). */
bool bsdf_is_delta(const struct bsdf *b);

/** The G-buffer albedo at view direction wo, in [0, 1]^3 (definitions in the file header). */
struct vec3 bsdf_albedo(const struct bsdf *b, struct vec3 wo);

/**
 * Directional albedo rho(wo) = integral of f(wo, wi)|cos theta_i| over the sphere, reflection and
 * transmission together, estimated with n importance samples from bsdf_sample (delta lobes
 * included) on a fixed stratified sequence, so the result is deterministic. This is the value a
 * white-furnace render of the BSDF must reproduce; the standard error is about
 * 1/sqrt(n) times the spread of f·cos/pdf (tiny for Lambert, where f·cos/pdf is constant).
 * Costly: for tests and tools, not per sample.
 */
struct vec3 bsdf_directional_albedo(const struct bsdf *b, struct vec3 wo, uint32_t n);

#endif
