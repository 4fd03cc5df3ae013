/*
 * fresnel: Fresnel reflectance of smooth dielectric and conducting interfaces.
 *
 * The dielectric form is the real one (Born & Wolf §1.5.2, eqs. 21a/b); the conductor form
 * evaluates the same amplitude ratios with a complex index eta + i k and a complex refracted
 * cosine (Born & Wolf §14.2), which is exact for unpolarised light and reduces to the dielectric
 * one at k = 0 (tests/worker/test_microfacet.c checks both limits).
 */
#include "fresnel.h"

#include <complex.h>
#include <math.h>

static float clamp_unit(float c)
{
    return fminf(1.0f, fmaxf(-1.0f, c));
}

/* A usable relative index: non-positive or non-finite values mean "no interface". */
static float sane_eta(float eta)
{
    return (eta > 0.0f && isfinite(eta)) ? eta : 1.0f;
}

float fresnel_cos_transmitted(float cos_i, float eta)
{
    eta = sane_eta(eta);
    cos_i = clamp_unit(cos_i);
    if (cos_i < 0.0f) {
        eta = 1.0f / eta;
        cos_i = -cos_i;
    }
    float sin2_t = (1.0f - cos_i * cos_i) / (eta * eta); /* Snell: sin_t = sin_i / eta */
    if (sin2_t >= 1.0f)
        return -1.0f;
    return sqrtf(1.0f - sin2_t);
}

float fresnel_dielectric(float cos_i, float eta)
{
    eta = sane_eta(eta);
    cos_i = clamp_unit(cos_i);
    float cos_t = fresnel_cos_transmitted(cos_i, eta);
    if (cos_t < 0.0f)
        return 1.0f; /* total internal reflection */
    if (cos_i < 0.0f) {
        eta = 1.0f / eta;
        cos_i = -cos_i;
    }
    /* Both denominators are > 0: cos_t > 0 unless sin_t = 1, which is TIR, handled above. */
    float r_par = (eta * cos_i - cos_t) / (eta * cos_i + cos_t);
    float r_perp = (cos_i - eta * cos_t) / (cos_i + eta * cos_t);
    return 0.5f * (r_par * r_par + r_perp * r_perp);
}

/* |num/den|^2, with the grazing limit 1 where the ratio is 0/0 (n = 1 exactly at cos_i = 0). */
static float abs2_ratio(float complex num, float complex den)
{
    float d = crealf(den) * crealf(den) + cimagf(den) * cimagf(den);
    if (!(d > 0.0f))
        return 1.0f;
    float n = crealf(num) * crealf(num) + cimagf(num) * cimagf(num);
    return fminf(1.0f, n / d);
}

float fresnel_conductor(float cos_i, float eta, float k)
{
    float c = fabsf(clamp_unit(cos_i));
    if (!isfinite(eta) || !isfinite(k))
        return 1.0f;
    float complex n = eta + k * I;
    float sin2_i = 1.0f - c * c;
    /* Complex Snell: cos_t = sqrt(1 - sin_i^2 / n^2), principal branch (Im >= 0 damps). */
    float complex cos_t = csqrtf(1.0f - sin2_i / (n * n));
    float rs = abs2_ratio(c - n * cos_t, c + n * cos_t);
    float rp = abs2_ratio(n * c - cos_t, n * c + cos_t);
    return 0.5f * (rs + rp);
}

struct vec3 fresnel_conductor_rgb(float cos_i, struct vec3 eta, struct vec3 k)
{
    return v3(fresnel_conductor(cos_i, eta.x, k.x), fresnel_conductor(cos_i, eta.y, k.y),
              fresnel_conductor(cos_i, eta.z, k.z));
}

#define FRESNEL_SCHLICK_POWER 5 /* Schlick 1994, eq. 24 */

struct vec3 fresnel_schlick_rgb(float cos_i, struct vec3 r0)
{
    float m = 1.0f - fminf(1.0f, fabsf(cos_i));
    float w = 1.0f;
    for (int i = 0; i < FRESNEL_SCHLICK_POWER; i++)
        w *= m;
    return v3(r0.x + (1.0f - r0.x) * w, r0.y + (1.0f - r0.y) * w, r0.z + (1.0f - r0.z) * w);
}
