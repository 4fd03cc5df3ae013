/*
 * microfacet: anisotropic GGX (Trowbridge-Reitz) normal distribution, Smith masking and
 * visible-normal sampling.
 *
 * Formulas: D and Lambda from Heitz 2014, "Understanding the Masking-Shadowing Function in
 * Microfacet-Based BRDFs" (JCGT 3(2)), eqs. 85 and 86 with the anisotropic alpha of §5.3;
 * sampling from Heitz 2018, "Sampling the GGX Distribution of Visible Normals" (JCGT 7(4)):
 * stretch the view vector into the alpha = 1 configuration, sample the projected hemisphere
 * there, and unstretch the normal.
 */
#include "microfacet.h"

#include <float.h>

struct microfacet microfacet_init(float alpha_x, float alpha_y)
{
    struct microfacet md;
    /* fmaxf also maps NaN to the minimum. */
    md.alpha_x = fminf(fmaxf(alpha_x, MICROFACET_ALPHA_MIN), MICROFACET_ALPHA_MAX);
    md.alpha_y = fminf(fmaxf(alpha_y, MICROFACET_ALPHA_MIN), MICROFACET_ALPHA_MAX);
    return md;
}

bool microfacet_is_smooth(float alpha_x, float alpha_y)
{
    /* Written as !(a >= min) so that NaN alphas count as smooth rather than poisoning D. */
    return !(alpha_x >= MICROFACET_ALPHA_MIN) && !(alpha_y >= MICROFACET_ALPHA_MIN);
}

float microfacet_d(const struct microfacet *md, struct vec3 m)
{
    if (!(m.z > 0.0f))
        return 0.0f;
    float ax = md->alpha_x, ay = md->alpha_y;
    /* D = 1 / (pi ax ay (x^2/ax^2 + y^2/ay^2 + z^2)^2) for unit m: the stretched ellipsoid. */
    float e = (m.x * m.x) / (ax * ax) + (m.y * m.y) / (ay * ay) + m.z * m.z;
    float denom = (float)VM_PI * ax * ay * e * e;
    return denom > 0.0f ? 1.0f / denom : 0.0f;
}

float microfacet_lambda(const struct microfacet *md, struct vec3 w)
{
    float z = fabsf(w.z);
    if (!(z > 0.0f))
        return FLT_MAX; /* grazing: fully masked */
    float a2 = md->alpha_x * md->alpha_x * w.x * w.x + md->alpha_y * md->alpha_y * w.y * w.y;
    /*
     * Lambda = (sqrt(1 + a2/z^2) - 1) / 2, rewritten as a2 / (2 z (sqrt(z^2 + a2) + z)) to avoid
     * the cancellation near normal incidence and the overflow of a2/z^2 near grazing.
     */
    float l = a2 / (2.0f * z * (sqrtf(z * z + a2) + z));
    return isfinite(l) ? l : FLT_MAX;
}

float microfacet_g1(const struct microfacet *md, struct vec3 w)
{
    return 1.0f / (1.0f + microfacet_lambda(md, w));
}

float microfacet_g(const struct microfacet *md, struct vec3 wo, struct vec3 wi)
{
    /*
     * Each Lambda is at most FLT_MAX, so the sum is at most +inf and 1/(1 + inf) = 0. Adding the
     * two Lambdas first makes G bitwise symmetric (IEEE addition commutes, it does not associate).
     */
    float sum = microfacet_lambda(md, wo) + microfacet_lambda(md, wi);
    return 1.0f / (1.0f + sum);
}

static struct vec3 upper(struct vec3 w)
{
    return w.z < 0.0f ? v3_neg(w) : w;
}

float microfacet_pdf_visible(const struct microfacet *md, struct vec3 w, struct vec3 m)
{
    w = upper(w);
    if (!(w.z > 0.0f))
        return 0.0f;
    float cos_wm = v3_dot(w, m);
    if (!(cos_wm > 0.0f))
        return 0.0f;
    float p = microfacet_g1(md, w) * cos_wm * microfacet_d(md, m) / w.z;
    return isfinite(p) ? p : 0.0f;
}

struct vec3 microfacet_sample_visible(const struct microfacet *md, struct vec3 w, const float u[2])
{
    w = upper(w);
    /* Stretch: in this space the distribution is the alpha = 1 hemisphere of normals. */
    struct vec3 vh = v3_normalize(v3(md->alpha_x * w.x, md->alpha_y * w.y, w.z));
    float len2 = vh.x * vh.x + vh.y * vh.y;
    struct vec3 t1 =
        len2 > 0.0f ? v3_scale(v3(-vh.y, vh.x, 0.0f), 1.0f / sqrtf(len2)) : v3(1.0f, 0.0f, 0.0f);
    struct vec3 t2 = v3_cross(vh, t1);
    /* A uniform disk point, then squash its half hidden behind the view-facing half-disk. */
    float r = sqrtf(u[0]);
    float phi = (float)(2.0 * VM_PI) * u[1];
    float p1 = r * cosf(phi);
    float p2 = r * sinf(phi);
    float s = 0.5f * (1.0f + vh.z);
    p2 = (1.0f - s) * sqrtf(fmaxf(0.0f, 1.0f - p1 * p1)) + s * p2;
    float p3 = sqrtf(fmaxf(0.0f, 1.0f - p1 * p1 - p2 * p2));
    struct vec3 nh = v3_add(v3_add(v3_scale(t1, p1), v3_scale(t2, p2)), v3_scale(vh, p3));
    /* Unstretch; the normal transforms with the inverse transpose of the stretch. */
    return v3_normalize(v3(md->alpha_x * nh.x, md->alpha_y * nh.y, fmaxf(0.0f, nh.z)));
}
