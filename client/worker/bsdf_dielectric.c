/*
 * bsdf_dielectric: a dielectric interface, smooth (Fresnel-weighted delta reflection and
 * refraction, pbrt-v3 FresnelSpecular) or rough (Walter, Marschner, Li & Torrance 2007,
 * "Microfacet Models for Refraction through Rough Surfaces", eqs. 15-21, with GGX and the
 * height-correlated Smith G2).
 *
 * Sides: z > 0 is outside (index 1), z < 0 inside (index eta). eta' is the ratio of the index
 * on wi's side to wo's side. Transmission is scaled by 1/eta'^2 (radiance transport: the
 * solid angle compresses entering a denser medium, Veach 1997 §5.2). Reflection versus
 * transmission is chosen with probability proportional to F·mean(Kr) : (1 - F)·mean(Kt), F taken
 * at the sampled microfacet, so the lobe pdf is that mixture (evaluated again by *_pdf).
 */
#include "bsdf_internal.h"
#include "fresnel.h"
#include "microfacet.h"

/* eta' for a transmission leaving wo's side (cos_o > 0: outside -> inside). */
static float eta_across(float eta, float cos_o)
{
    return cos_o > 0.0f ? eta : 1.0f / eta;
}

/* Refract wo about the microfacet normal m (any orientation); false under TIR. */
static bool refract(struct vec3 wo, struct vec3 m, float eta, struct vec3 *wi, float *etap)
{
    float c = v3_dot(wo, m);
    float cos_t = fresnel_cos_transmitted(c, eta);
    if (cos_t < 0.0f)
        return false;
    float ep = eta_across(eta, c);
    struct vec3 n = c < 0.0f ? v3_neg(m) : m; /* normal on wo's side */
    /* Snell in vector form: the tangential part shrinks by 1/eta', the normal part is -cos_t. */
    *wi = v3_add(v3_scale(wo, -1.0f / ep), v3_scale(n, fabsf(c) / ep - cos_t));
    *etap = ep;
    return true;
}

/* Probability of choosing reflection given Fresnel F; false when neither branch has weight. */
static bool reflect_prob(const struct bsdf_lobe *l, float F, float *pr)
{
    float r = F * bsdf_mean3(l->r), t = (1.0f - F) * bsdf_mean3(l->t);
    if (!(r + t > 0.0f))
        return false;
    *pr = r / (r + t);
    return true;
}

struct vec3 bsdf_dielectric_albedo(const struct bsdf_lobe *l, float cos_o)
{
    float F = fresnel_dielectric(cos_o, l->eta.x);
    return v3_add(v3_scale(l->r, F), v3_scale(l->t, 1.0f - F));
}

/* The microfacet configuration of a (wo, wi) pair, shared by eval and pdf. */
struct walter_pair {
    struct vec3 m; /* generalised half vector, m.z > 0 */
    float cos_o;   /* wo.z */
    float cos_i;   /* wi.z */
    float mo, mi;  /* wo·m, wi·m */
    float etap;    /* eta' (1 for reflection) */
    float F;       /* Fresnel at wo·m */
    bool reflect;  /* wi on wo's side */
};

/* Walter eq. 16: m ∝ wo + eta' wi; false for grazing or back-facing configurations. */
static bool walter_pair(const struct bsdf_lobe *l, struct vec3 wo, struct vec3 wi,
                        struct walter_pair *p)
{
    p->cos_o = wo.z;
    p->cos_i = wi.z;
    if (!(fabsf(p->cos_o) > BSDF_COS_EPS && fabsf(p->cos_i) > BSDF_COS_EPS))
        return false;
    p->reflect = p->cos_o * p->cos_i > 0.0f;
    p->etap = p->reflect ? 1.0f : eta_across(l->eta.x, p->cos_o);
    struct vec3 m = v3_add(wo, v3_scale(wi, p->etap));
    if (!(v3_dot(m, m) > BSDF_LEN2_EPS))
        return false;
    m = v3_normalize(m);
    p->m = m.z < 0.0f ? v3_neg(m) : m;
    p->mo = v3_dot(wo, p->m);
    p->mi = v3_dot(wi, p->m);
    /* Each direction must see the facet from its own side of the macro-surface. */
    if (!(p->mo * p->cos_o > 0.0f && p->mi * p->cos_i > 0.0f))
        return false;
    /*
     * Fresnel at the outside cosine: equal to F(wo·m) analytically, and the same float value
     * whichever of the pair is wo, so f stays reciprocal next to total internal reflection.
     */
    p->F = fresnel_dielectric(p->reflect || p->cos_o > 0.0f ? p->mo : p->mi, l->eta.x);
    return true;
}

/* (wi·m + wo·m / eta')^2: Walter's eq. 17 denominator divided by eta_i^2. */
static float refract_denom(const struct walter_pair *p)
{
    float d = p->mi + p->mo / p->etap;
    return d * d;
}

struct vec3 bsdf_dielectric_eval(const struct bsdf_lobe *l, struct vec3 wo, struct vec3 wi)
{
    struct vec3 zero = v3(0.0f, 0.0f, 0.0f);
    struct walter_pair p;
    if ((l->flags & BSDF_SPECULAR) || !walter_pair(l, wo, wi, &p))
        return zero;
    struct microfacet md = microfacet_init(l->alpha_x, l->alpha_y);
    float dg = microfacet_d(&md, p.m) * microfacet_g(&md, wo, wi);
    if (p.reflect)
        return v3_scale(l->r, p.F * dg / (4.0f * fabsf(p.cos_o * p.cos_i)));
    float denom = refract_denom(&p) * fabsf(p.cos_o * p.cos_i) * p.etap * p.etap;
    if (!(denom > 0.0f))
        return zero;
    return v3_scale(l->t, (1.0f - p.F) * dg * fabsf(p.mi * p.mo) / denom);
}

float bsdf_dielectric_pdf(const struct bsdf_lobe *l, struct vec3 wo, struct vec3 wi)
{
    struct walter_pair p;
    float pr;
    if ((l->flags & BSDF_SPECULAR) || !walter_pair(l, wo, wi, &p) || !reflect_prob(l, p.F, &pr))
        return 0.0f;
    struct microfacet md = microfacet_init(l->alpha_x, l->alpha_y);
    float pm = microfacet_pdf_visible(&md, wo, p.m);
    if (p.reflect)
        return pr * pm / (4.0f * fabsf(p.mo));
    /* Walter eq. 17 (Jacobian of the refraction map), normalised by eta_i^2 as above. */
    float denom = refract_denom(&p);
    if (!(denom > 0.0f))
        return 0.0f;
    return (1.0f - pr) * pm * fabsf(p.mi) / denom;
}

static bool smooth_sample(const struct bsdf_lobe *l, struct vec3 wo, float uc,
                          struct bsdf_sample *s)
{
    float F = fresnel_dielectric(wo.z, l->eta.x), pr;
    if (!reflect_prob(l, F, &pr))
        return false;
    float cos_o = fabsf(wo.z);
    if (uc < pr) {
        s->wi = v3(-wo.x, -wo.y, wo.z);
        s->f = v3_scale(l->r, F / cos_o);
        s->pdf = pr;
        s->flags = BSDF_SPECULAR | BSDF_REFLECTION;
        return true;
    }
    float etap;
    if (!refract(wo, v3(0.0f, 0.0f, 1.0f), l->eta.x, &s->wi, &etap) ||
        !(fabsf(s->wi.z) > BSDF_COS_EPS))
        return false;
    s->f = v3_scale(l->t, (1.0f - F) / (fabsf(s->wi.z) * etap * etap));
    s->pdf = 1.0f - pr;
    s->eta = etap;
    s->flags = BSDF_SPECULAR | BSDF_TRANSMISSION;
    return true;
}

bool bsdf_dielectric_sample(const struct bsdf_lobe *l, struct vec3 wo, float uc, const float u2[2],
                            struct bsdf_sample *s)
{
    if (!(fabsf(wo.z) > BSDF_COS_EPS))
        return false;
    if (l->flags & BSDF_SPECULAR)
        return smooth_sample(l, wo, uc, s);
    struct microfacet md = microfacet_init(l->alpha_x, l->alpha_y);
    struct vec3 m = microfacet_sample_visible(&md, wo, u2);
    float mo = v3_dot(wo, m), pr;
    if (!(mo * wo.z > 0.0f) || !reflect_prob(l, fresnel_dielectric(mo, l->eta.x), &pr))
        return false;
    if (uc < pr) {
        s->wi = bsdf_reflect(wo, m);
        s->flags = BSDF_GLOSSY | BSDF_REFLECTION;
        return s->wi.z * wo.z > 0.0f;
    }
    if (!refract(wo, m, l->eta.x, &s->wi, &s->eta))
        return false;
    s->flags = BSDF_GLOSSY | BSDF_TRANSMISSION;
    return s->wi.z * wo.z < 0.0f;
}
