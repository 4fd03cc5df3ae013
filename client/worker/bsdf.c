/*
 * bsdf: constructors of the pbrt-v3 material families, the multi-lobe dispatch (one-sample MIS
 * over lobes), the G-buffer albedo and the numerically integrated directional albedo.
 *
 * Layout: helpers; the simple lobes (Lambert, mirror, pass-through) inline here; lobe dispatch;
 * public queries; constructors. The GGX lobes live in bsdf_microfacet.c and the dielectric in
 * bsdf_dielectric.c. Definitions of the albedo and of the sampling weights: bsdf.h.
 */
#include "bsdf_internal.h"
#include "fresnel.h"
#include "sampling.h"

#include <string.h>

#define BSDF_PLASTIC_ETA       1.5f  /* pbrt-v3 PlasticMaterial's coat index */
#define BSDF_CONDUCTOR_ETA_MIN 1e-4f /* keeps the complex index away from 0 + 0i */
#define BSDF_CONDUCTOR_K_MAX   1e4f  /* beyond this the conductor is a perfect mirror */
/* pbrt-v3 RoughnessToAlpha: alpha = sum_i c_i x^i, x = ln(roughness) (a published fit). */
static const float bsdf_remap_coef[] = {1.62142f, 0.819955f, 0.1734f, 0.0171201f, 0.000640711f};
#define BSDF_REMAP_TERMS (sizeof(bsdf_remap_coef) / sizeof(bsdf_remap_coef[0]))
/*
 * R3 low-discrepancy sequence (Roberts 2018, "The unreasonable effectiveness of quasirandom
 * sequences"): x_i = frac(1/2 + i / g^(d+1)), g the plastic number's 3-D analogue. Deterministic
 * and well spread in the three dimensions bsdf_sample consumes.
 */
#define BSDF_R3_G      1.2207440846057594754
#define BSDF_R3_OFFSET 0.5

/* --- helpers ---------------------------------------------------------------------------- */

static float clamp01(float x)
{
    return x > 0.0f ? (x < 1.0f ? x : 1.0f) : 0.0f; /* NaN -> 0 */
}

static struct vec3 clamp01_v(struct vec3 v)
{
    return v3(clamp01(v.x), clamp01(v.y), clamp01(v.z));
}

static float finite_nonneg(float x)
{
    return (x > 0.0f && isfinite(x)) ? x : 0.0f;
}

static struct vec3 sanitize(struct vec3 v)
{
    return v3(finite_nonneg(v.x), finite_nonneg(v.y), finite_nonneg(v.z));
}

static bool usable_dir(struct vec3 w)
{
    float l2 = v3_dot(w, w);
    return l2 > 0.0f && isfinite(l2);
}

static struct vec3 flip_z(struct vec3 w)
{
    return v3(w.x, w.y, -w.z);
}

static bool two_sided(const struct bsdf_lobe *l)
{
    return l->kind != BSDF_LOBE_DIELECTRIC && l->kind != BSDF_LOBE_PASSTHROUGH;
}

/* --- lobe dispatch ---------------------------------------------------------------------- */

/*
 * f (without the cosine) and solid-angle pdf of one lobe for the pair (wo, wi), in one pass:
 * the renderer always wants both, and they share the side flip and, for the microfacet lobes,
 * the half vector.
 */
static struct vec3 lobe_eval_pdf(const struct bsdf_lobe *l, struct vec3 wo, struct vec3 wi,
                                 float *pdf)
{
    struct vec3 zero = v3(0.0f, 0.0f, 0.0f);
    *pdf = 0.0f;
    if (l->flags & BSDF_SPECULAR)
        return zero;
    if (two_sided(l) && wo.z < 0.0f) {
        wo = flip_z(wo);
        wi = flip_z(wi);
    }
    switch (l->kind) {
    case BSDF_LOBE_LAMBERT:
        if (!(wo.z > BSDF_COS_EPS && wi.z > BSDF_COS_EPS))
            return zero;
        *pdf = sample_cosine_hemisphere_pdf(wi.z);
        return v3_scale(l->r, (float)VM_INV_PI);
    case BSDF_LOBE_DIELECTRIC:
        *pdf = bsdf_dielectric_pdf(l, wo, wi);
        return bsdf_dielectric_eval(l, wo, wi);
    default:
        return bsdf_microfacet_eval_pdf(l, wo, wi, pdf);
    }
}

/* Delta reflection about z (mirror) or straight through (pass-through); wo.z != 0. */
static bool delta_sample(const struct bsdf_lobe *l, struct vec3 wo, struct bsdf_sample *s)
{
    if (l->kind == BSDF_LOBE_MIRROR) {
        s->wi = v3(-wo.x, -wo.y, wo.z);
        s->flags = BSDF_SPECULAR | BSDF_REFLECTION;
    } else {
        s->wi = v3_neg(wo);
        s->flags = BSDF_SPECULAR | BSDF_TRANSMISSION;
    }
    s->f = v3_scale(l->r, 1.0f / fabsf(wo.z));
    s->pdf = 1.0f;
    return true;
}

static bool lobe_sample(const struct bsdf_lobe *l, struct vec3 wo, float uc, const float u2[2],
                        struct bsdf_sample *s)
{
    bool flip = two_sided(l) && wo.z < 0.0f;
    bool ok;
    if (flip)
        wo = flip_z(wo);
    switch (l->kind) {
    case BSDF_LOBE_LAMBERT:
        s->wi = sample_cosine_hemisphere(u2);
        s->flags = BSDF_DIFFUSE | BSDF_REFLECTION;
        ok = wo.z > BSDF_COS_EPS && s->wi.z > BSDF_COS_EPS;
        break;
    case BSDF_LOBE_MIRROR:
    case BSDF_LOBE_PASSTHROUGH:
        ok = fabsf(wo.z) > BSDF_COS_EPS && delta_sample(l, wo, s);
        break;
    case BSDF_LOBE_DIELECTRIC:
        ok = bsdf_dielectric_sample(l, wo, uc, u2, s);
        break;
    default:
        ok = bsdf_microfacet_sample(l, wo, uc, u2, s);
        break;
    }
    if (flip)
        s->wi = flip_z(s->wi);
    return ok;
}

static struct vec3 lobe_albedo(const struct bsdf_lobe *l, struct vec3 wo)
{
    float c = l->kind == BSDF_LOBE_DIELECTRIC ? wo.z : fabsf(wo.z);
    switch (l->kind) {
    case BSDF_LOBE_LAMBERT:
    case BSDF_LOBE_MIRROR:
        return l->r;
    case BSDF_LOBE_PASSTHROUGH:
        return v3(0.0f, 0.0f, 0.0f); /* see-through is not reflectance (bsdf.h) */
    case BSDF_LOBE_DIELECTRIC:
        return bsdf_dielectric_albedo(l, c);
    default:
        return bsdf_microfacet_albedo(l, c);
    }
}

/* --- queries ---------------------------------------------------------------------------- */

struct vec3 bsdf_eval_pdf(const struct bsdf *b, struct vec3 wo, struct vec3 wi, float *pdf)
{
    struct vec3 f = v3(0.0f, 0.0f, 0.0f);
    *pdf = 0.0f;
    if (!b || !usable_dir(wo) || !usable_dir(wi))
        return f;
    float p = 0.0f;
    for (int i = 0; i < b->nlobes; i++) {
        float pi;
        f = v3_add(f, lobe_eval_pdf(&b->lobe[i], wo, wi, &pi));
        p += b->lobe[i].weight * pi;
    }
    if (b->nlobes > 0)
        *pdf = finite_nonneg(p / b->weight_sum);
    return sanitize(f);
}

struct vec3 bsdf_eval(const struct bsdf *b, struct vec3 wo, struct vec3 wi)
{
    float pdf;
    return bsdf_eval_pdf(b, wo, wi, &pdf);
}

float bsdf_pdf(const struct bsdf *b, struct vec3 wo, struct vec3 wi)
{
    float pdf;
    bsdf_eval_pdf(b, wo, wi, &pdf);
    return pdf;
}

/* Pick a lobe with probability weight / weight_sum; *uc gets u1 rescaled within the pick. */
static int pick_lobe(const struct bsdf *b, float u1, float *uc)
{
    float x = u1 * b->weight_sum, acc = 0.0f;
    int i = 0;
    while (i + 1 < b->nlobes && x >= acc + b->lobe[i].weight) {
        acc += b->lobe[i].weight;
        i++;
    }
    float r = (x - acc) / b->lobe[i].weight;
    *uc = fminf(fmaxf(r, 0.0f), SAMPLE_ONE_MINUS_EPSILON);
    return i;
}

static bool sample_fail(struct bsdf_sample *s)
{
    memset(s, 0, sizeof(*s));
    s->eta = 1.0f;
    return false;
}

bool bsdf_sample(const struct bsdf *b, struct vec3 wo, float u1, const float u2[2],
                 struct bsdf_sample *s)
{
    sample_fail(s);
    if (!b || b->nlobes == 0 || !usable_dir(wo))
        return false;
    float uc;
    int i = pick_lobe(b, u1, &uc);
    const struct bsdf_lobe *l = &b->lobe[i];
    if (!lobe_sample(l, wo, uc, u2, s) || !usable_dir(s->wi))
        return sample_fail(s);
    if (l->flags & BSDF_SPECULAR) {
        s->pdf = finite_nonneg(s->pdf * l->weight / b->weight_sum);
        s->f = sanitize(s->f);
    } else {
        s->f = bsdf_eval_pdf(b, wo, s->wi, &s->pdf);
    }
    if (!(s->pdf > 0.0f))
        return sample_fail(s);
    return true;
}

bool bsdf_is_delta(const struct bsdf *b)
{
    if (!b || b->nlobes == 0)
        return false;
    return !(b->flags & (BSDF_DIFFUSE | BSDF_GLOSSY));
}

struct vec3 bsdf_albedo(const struct bsdf *b, struct vec3 wo)
{
    struct vec3 a = v3(0.0f, 0.0f, 0.0f);
    if (!b || !usable_dir(wo))
        return a;
    for (int i = 0; i < b->nlobes; i++)
        a = v3_add(a, lobe_albedo(&b->lobe[i], wo));
    return clamp01_v(a);
}

static float frac(double x)
{
    return (float)fmin(x - floor(x), (double)SAMPLE_ONE_MINUS_EPSILON);
}

struct vec3 bsdf_directional_albedo(const struct bsdf *b, struct vec3 wo, uint32_t n)
{
    double g = BSDF_R3_G, a1 = 1.0 / g, a2 = a1 / g, a3 = a2 / g;
    double sum[3] = {0.0, 0.0, 0.0};
    for (uint32_t i = 0; i < n; i++) {
        float u2[2] = {frac(BSDF_R3_OFFSET + a2 * i), frac(BSDF_R3_OFFSET + a3 * i)};
        struct bsdf_sample s;
        if (!bsdf_sample(b, wo, frac(BSDF_R3_OFFSET + a1 * i), u2, &s))
            continue;
        double w = fabs((double)s.wi.z) / s.pdf;
        sum[0] += s.f.x * w;
        sum[1] += s.f.y * w;
        sum[2] += s.f.z * w;
    }
    double inv = n > 0 ? 1.0 / n : 0.0;
    return v3((float)(sum[0] * inv), (float)(sum[1] * inv), (float)(sum[2] * inv));
}

float bsdf_roughness_to_alpha(float roughness)
{
    if (!(roughness >= 0.0f) || !isfinite(roughness))
        return 0.0f;
    float x = logf(fmaxf(roughness, MICROFACET_REMAP_MIN)), a = 0.0f;
    for (size_t i = BSDF_REMAP_TERMS; i-- > 0;)
        a = a * x + bsdf_remap_coef[i]; /* Horner */
    return a;
}

/* --- constructors ----------------------------------------------------------------------- */

/* An empty BSDF. Only the header: lobes past nlobes are never read, and add_lobe clears each
   lobe it appends (the four lobes are most of the struct's ~300 bytes, cleared per hit). */
static void bsdf_clear(struct bsdf *b)
{
    b->weight_sum = 0.0f;
    b->nlobes = 0;
    b->flags = 0;
}

/* Append a lobe (if there is room and its weight is positive) and return it, else NULL. */
static struct bsdf_lobe *add_lobe(struct bsdf *b, enum bsdf_lobe_kind kind, uint8_t flags,
                                  float weight)
{
    if (b->nlobes >= BSDF_MAX_LOBES || !(weight > 0.0f))
        return NULL;
    struct bsdf_lobe *l = &b->lobe[b->nlobes++];
    memset(l, 0, sizeof(*l));
    l->kind = (uint8_t)kind;
    l->flags = flags;
    l->weight = weight;
    b->weight_sum += weight;
    b->flags |= flags;
    return l;
}

static void add_lambert(struct bsdf *b, struct vec3 kd)
{
    struct bsdf_lobe *l =
        add_lobe(b, BSDF_LOBE_LAMBERT, BSDF_DIFFUSE | BSDF_REFLECTION, bsdf_mean3(kd));
    if (l)
        l->r = kd;
}

/* flags of a reflection lobe that is a delta when both alphas are tiny */
static uint8_t reflect_flags(float alpha_u, float alpha_v)
{
    return (uint8_t)(BSDF_REFLECTION |
                     (microfacet_is_smooth(alpha_u, alpha_v) ? BSDF_SPECULAR : BSDF_GLOSSY));
}

static void set_alpha(struct bsdf_lobe *l, float alpha_u, float alpha_v)
{
    struct microfacet md = microfacet_init(alpha_u, alpha_v);
    l->alpha_x = md.alpha_x;
    l->alpha_y = md.alpha_y;
}

static void add_coat(struct bsdf *b, struct vec3 ks, float eta, float alpha_u, float alpha_v)
{
    if (!(eta > 0.0f) || eta == 1.0f || !isfinite(eta))
        return; /* an index-matched coat reflects nothing (F = 0): no lobe to waste samples on */
    struct bsdf_lobe *l =
        add_lobe(b, BSDF_LOBE_COAT, reflect_flags(alpha_u, alpha_v), bsdf_mean3(ks));
    if (!l)
        return;
    l->r = ks;
    l->eta = v3(eta, eta, eta);
    set_alpha(l, alpha_u, alpha_v);
}

static void add_dielectric(struct bsdf *b, float eta, float alpha_u, float alpha_v, struct vec3 kr,
                           struct vec3 kt)
{
    if (!(eta > 0.0f) || !isfinite(eta))
        eta = 1.0f;
    /* eta = 1 bends nothing: rough transmission would be a delta anyway (pbrt-v4 does this). */
    bool smooth = microfacet_is_smooth(alpha_u, alpha_v) || eta == 1.0f;
    uint8_t flags =
        (uint8_t)((smooth ? BSDF_SPECULAR : BSDF_GLOSSY) | (v3_is_black(kr) ? 0 : BSDF_REFLECTION) |
                  (v3_is_black(kt) ? 0 : BSDF_TRANSMISSION));
    struct bsdf_lobe *l = add_lobe(b, BSDF_LOBE_DIELECTRIC, flags, bsdf_mean3(kr) + bsdf_mean3(kt));
    if (!l)
        return;
    l->r = kr;
    l->t = kt;
    l->eta = v3(eta, eta, eta);
    if (!smooth)
        set_alpha(l, alpha_u, alpha_v);
}

void bsdf_init_lambert(struct bsdf *b, struct vec3 kd)
{
    bsdf_clear(b);
    add_lambert(b, clamp01_v(kd));
}

void bsdf_init_conductor(struct bsdf *b, struct vec3 eta, struct vec3 k, float alpha_u,
                         float alpha_v)
{
    bsdf_clear(b);
    struct bsdf_lobe *l = add_lobe(b, BSDF_LOBE_CONDUCTOR, reflect_flags(alpha_u, alpha_v), 1.0f);
    l->r = v3(1.0f, 1.0f, 1.0f);
    float e[3] = {eta.x, eta.y, eta.z}, kk[3] = {k.x, k.y, k.z};
    for (int c = 0; c < 3; c++) {
        e[c] = isfinite(e[c]) ? fmaxf(e[c], BSDF_CONDUCTOR_ETA_MIN) : 1.0f;
        kk[c] = kk[c] > 0.0f ? fminf(kk[c], BSDF_CONDUCTOR_K_MAX) : 0.0f; /* NaN -> 0 */
    }
    l->eta = v3(e[0], e[1], e[2]);
    l->k = v3(kk[0], kk[1], kk[2]);
    set_alpha(l, alpha_u, alpha_v);
}

void bsdf_init_dielectric(struct bsdf *b, float eta, float alpha_u, float alpha_v, struct vec3 kr,
                          struct vec3 kt)
{
    bsdf_clear(b);
    add_dielectric(b, eta, alpha_u, alpha_v, clamp01_v(kr), clamp01_v(kt));
}

void bsdf_init_substrate(struct bsdf *b, struct vec3 kd, struct vec3 ks, float alpha_u,
                         float alpha_v)
{
    bsdf_clear(b);
    /* Never black: the Schlick term reflects at grazing even for Ks = 0. Never a delta. */
    struct bsdf_lobe *l =
        add_lobe(b, BSDF_LOBE_SUBSTRATE, BSDF_DIFFUSE | BSDF_GLOSSY | BSDF_REFLECTION, 1.0f);
    l->r = clamp01_v(kd);
    l->t = clamp01_v(ks);
    set_alpha(l, alpha_u, alpha_v);
}

void bsdf_init_plastic(struct bsdf *b, struct vec3 kd, struct vec3 ks, float alpha)
{
    bsdf_clear(b);
    add_lambert(b, clamp01_v(kd));
    add_coat(b, clamp01_v(ks), BSDF_PLASTIC_ETA, alpha, alpha);
}

void bsdf_init_mirror(struct bsdf *b, struct vec3 kr)
{
    bsdf_clear(b);
    struct vec3 r = clamp01_v(kr);
    struct bsdf_lobe *l =
        add_lobe(b, BSDF_LOBE_MIRROR, BSDF_SPECULAR | BSDF_REFLECTION, bsdf_mean3(r));
    if (l)
        l->r = r;
}

void bsdf_init_uber(struct bsdf *b, const struct bsdf_uber_params *p)
{
    bsdf_clear(b);
    if (!p)
        return;
    struct vec3 op = clamp01_v(p->opacity);
    struct vec3 see = v3_sub(v3(1.0f, 1.0f, 1.0f), op);
    struct bsdf_lobe *l =
        add_lobe(b, BSDF_LOBE_PASSTHROUGH, BSDF_SPECULAR | BSDF_TRANSMISSION, bsdf_mean3(see));
    if (l)
        l->r = see;
    add_lambert(b, v3_mul(op, clamp01_v(p->kd)));
    add_coat(b, v3_mul(op, clamp01_v(p->ks)), p->eta, p->alpha_u, p->alpha_v);
    struct vec3 kr = v3_mul(op, clamp01_v(p->kr)), kt = v3_mul(op, clamp01_v(p->kt));
    if (!v3_is_black(kr) || !v3_is_black(kt))
        add_dielectric(b, p->eta, 0.0f, 0.0f, kr, kt);
}
