/*
 * bsdf_microfacet: the reflection-only lobes built on GGX: the conductor (pbrt-v3 metal), the
 * dielectric-Fresnel coat (the glossy half of plastic and uber) and the Ashikhmin-Shirley
 * substrate.
 *
 * Conductor and coat are the Torrance-Sparrow / Walter et al. 2007 reflection term
 *   f = F(wo·h) D(h) G2(wo, wi) / (4 cos_o cos_i),  h = normalize(wo + wi),
 * sampled by visible normals (pdf = D_wo(h) / (4 wo·h)); with both alphas below
 * MICROFACET_ALPHA_MIN they become delta reflections of weight F(cos_o). The substrate follows
 * Ashikhmin & Shirley 2000 ("An anisotropic Phong BRDF model", eqs. 4 and 5) with the GGX D in
 * place of their Phong lobe, as pbrt-v3's FresnelBlend does. All of these are called with
 * wo.z > 0 (bsdf.c mirrors a viewer below the surface).
 */
#include "bsdf_internal.h"
#include "fresnel.h"
#include "microfacet.h"
#include "sampling.h"

#define SUBSTRATE_DIFFUSE_NORM (28.0f / (23.0f * (float)VM_PI)) /* A-S 2000 eq. 5 */
#define SUBSTRATE_HALF         0.5f /* the (1 - cos/2)^5 terms of A-S eq. 5 */
#define SUBSTRATE_SPECULAR_P                                                                       \
    0.5f /* chance of sampling the specular lobe (pbrt-v3 FresnelBlend)                            \
          */

static float pow5(float x)
{
    float x2 = x * x;
    return x2 * x2 * x;
}

static struct microfacet lobe_distrib(const struct bsdf_lobe *l)
{
    return microfacet_init(l->alpha_x, l->alpha_y);
}

struct vec3 bsdf_microfacet_fresnel(const struct bsdf_lobe *l, float c)
{
    if (l->kind == BSDF_LOBE_CONDUCTOR)
        return v3_mul(l->r, fresnel_conductor_rgb(c, l->eta, l->k));
    return v3_scale(l->r, fresnel_dielectric(c, l->eta.x));
}

struct vec3 bsdf_microfacet_albedo(const struct bsdf_lobe *l, float c)
{
    if (l->kind != BSDF_LOBE_SUBSTRATE)
        return bsdf_microfacet_fresnel(l, c);
    /* Kd (1 - Ks) + Schlick(Ks, c): the diffuse part under the coat plus the coat. */
    struct vec3 one = v3(1.0f, 1.0f, 1.0f);
    return v3_add(v3_mul(l->r, v3_sub(one, l->t)), fresnel_schlick_rgb(c, l->t));
}

/* The normalised half vector of a reflection pair, or false when it is degenerate. */
static bool half_vector(struct vec3 wo, struct vec3 wi, struct vec3 *h)
{
    struct vec3 s = v3_add(wo, wi);
    if (!(v3_dot(s, s) > BSDF_LEN2_EPS))
        return false;
    *h = v3_normalize(s);
    return true;
}

static struct vec3 substrate_eval(const struct bsdf_lobe *l, const struct microfacet *md,
                                  struct vec3 wo, struct vec3 wi, struct vec3 h)
{
    struct vec3 one = v3(1.0f, 1.0f, 1.0f);
    float shape = SUBSTRATE_DIFFUSE_NORM * (1.0f - pow5(1.0f - SUBSTRATE_HALF * wi.z)) *
                  (1.0f - pow5(1.0f - SUBSTRATE_HALF * wo.z));
    struct vec3 diffuse = v3_scale(v3_mul(l->r, v3_sub(one, l->t)), shape);
    float c = v3_dot(wi, h);
    float denom = 4.0f * c * fmaxf(wi.z, wo.z);
    if (!(denom > 0.0f))
        return diffuse;
    float spec = microfacet_d(md, h) / denom;
    return v3_add(diffuse, v3_scale(fresnel_schlick_rgb(c, l->t), spec));
}

/* Density of wi under visible-normal sampling of the reflected direction. */
static float reflect_pdf(const struct microfacet *md, struct vec3 wo, struct vec3 h)
{
    float c = v3_dot(wo, h);
    if (!(c > 0.0f))
        return 0.0f;
    /* Jacobian of the reflection map: d omega_h / d omega_i = 1 / (4 wo·h). */
    return microfacet_pdf_visible(md, wo, h) / (4.0f * c);
}

struct vec3 bsdf_microfacet_eval_pdf(const struct bsdf_lobe *l, struct vec3 wo, struct vec3 wi,
                                     float *pdf)
{
    struct vec3 h, zero = v3(0.0f, 0.0f, 0.0f);
    *pdf = 0.0f;
    if (!(wo.z > BSDF_COS_EPS && wi.z > BSDF_COS_EPS) || !half_vector(wo, wi, &h))
        return zero;
    struct microfacet md = lobe_distrib(l);
    float p = reflect_pdf(&md, wo, h);
    if (l->kind == BSDF_LOBE_SUBSTRATE) {
        *pdf = SUBSTRATE_SPECULAR_P * p +
               (1.0f - SUBSTRATE_SPECULAR_P) * sample_cosine_hemisphere_pdf(wi.z);
        return substrate_eval(l, &md, wo, wi, h);
    }
    *pdf = p;
    float dg = microfacet_d(&md, h) * microfacet_g(&md, wo, wi);
    struct vec3 f = bsdf_microfacet_fresnel(l, v3_dot(wo, h));
    return v3_scale(f, dg / (4.0f * wo.z * wi.z));
}

static bool smooth_sample(const struct bsdf_lobe *l, struct vec3 wo, struct bsdf_sample *s)
{
    s->wi = v3(-wo.x, -wo.y, wo.z);
    s->f = v3_scale(bsdf_microfacet_fresnel(l, wo.z), 1.0f / wo.z);
    s->pdf = 1.0f;
    s->flags = BSDF_SPECULAR | BSDF_REFLECTION;
    return true;
}

bool bsdf_microfacet_sample(const struct bsdf_lobe *l, struct vec3 wo, float uc, const float u2[2],
                            struct bsdf_sample *s)
{
    if (!(wo.z > BSDF_COS_EPS))
        return false;
    if (l->flags & BSDF_SPECULAR)
        return smooth_sample(l, wo, s);
    if (l->kind == BSDF_LOBE_SUBSTRATE && uc >= SUBSTRATE_SPECULAR_P) {
        s->wi = sample_cosine_hemisphere(u2);
        s->flags = BSDF_DIFFUSE | BSDF_REFLECTION;
    } else {
        struct microfacet md = lobe_distrib(l);
        struct vec3 h = microfacet_sample_visible(&md, wo, u2);
        s->wi = bsdf_reflect(wo, h);
        s->flags = BSDF_GLOSSY | BSDF_REFLECTION;
    }
    return s->wi.z > BSDF_COS_EPS;
}
