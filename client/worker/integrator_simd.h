/*
 * integrator_simd: the diffuse vertices of a wave, eight at a time with AVX2 (the wave-simd
 * loop of integrator.h, integrator_sample_wave_simd).
 *
 * One call shades ISIMD_LANES path vertices on a single-lobe Lambert surface, structure of
 * arrays: the shading frame from the shading normal (v3_basis's formulas), next-event
 * estimation's BSDF value, density and power-heuristic MIS weight for a light sample drawn by
 * the caller or, for a triangle light, sampled here by area
 * (Heitz's uniform triangle warp, the plane's normal, the one-sided emission test, the solid-
 * angle density: lights.c's lights_sample_triangle), Lambert sampling (concentric disk with an
 * 8-wide sin/cos on [-π/4, π/4], Malley lift), the light-leak test against the geometric normal,
 * the throughput update and both rays' spawn origins. It is integrator_sample's arithmetic for
 * these vertices, lane by lane, except that the sin/cos polynomial is not libm's: the results
 * differ from the reference in the last bits, never in distribution (test_render_simd, and the
 * distribution tests run on the loop). Lanes never interact, so a lane's result does not depend on
 * which lanes share its call: the output does not depend on thread count or tile split.
 *
 * The kernel is compiled with a target attribute (the build has no -march);
 * integrator_simd_available says whether this CPU runs it. Without AVX2 the wave-simd loop
 * shades every vertex with the scalar reference code instead.
 */
#ifndef MCS_WORKER_INTEGRATOR_SIMD_H
#define MCS_WORKER_INTEGRATOR_SIMD_H

#include <stdbool.h>
#include <stdint.h>

#define ISIMD_LANES 8 /* floats per AVX2 vector (S8_LANES of simd8.h) */

struct integrator_tri; /* integrator.h */

/* What the caller's light sample is (lmode). */
enum isimd_light {
    ISIMD_LIGHT_NONE = 0,     /* no light sample (none picked, or it carries no light) */
    ISIMD_LIGHT_AREA = 1,     /* area or infinite light: MIS against the BSDF's density */
    ISIMD_LIGHT_DELTA = 2,    /* point, spot, distant: weight 1 */
    ISIMD_LIGHT_TRIANGLE = 3, /* a triangle light for the kernel to sample (lidx, lu; lpdf the
                                 pmf); it becomes ISIMD_LIGHT_AREA or ISIMD_LIGHT_NONE */
};

/** ISIMD_LANES diffuse vertices: inputs, then outputs. Lanes past the caller's count are
    ignored padding (any finite values). */
struct isimd_diffuse {
    /* In: the surface, the ray that arrived, the material and the path. */
    float n[3][ISIMD_LANES];    /* unit shading normal */
    float ng[3][ISIMD_LANES];   /* unit geometric normal */
    float p[3][ISIMD_LANES];    /* shading point */
    float off[ISIMD_LANES];     /* spawn offset (embree_surface.offset) */
    float wo[3][ISIMD_LANES];   /* unit direction towards the viewer (−ray direction) */
    float kd[3][ISIMD_LANES];   /* Lambert reflectance */
    float beta[3][ISIMD_LANES]; /* throughput; updated in place */
    float u[2][ISIMD_LANES];    /* BSDF sample's two uniforms */
    /* In: the light sample (lights_sample) and its selection. */
    int32_t lmode[ISIMD_LANES]; /* enum isimd_light */
    float lwi[3][ISIMD_LANES];  /* unit direction towards the light */
    float ldist[ISIMD_LANES];   /* distance (INFINITY for distant and infinite lights) */
    float lli[3][ISIMD_LANES];  /* incident radiance */
    float lpdf[ISIMD_LANES];    /* selection pmf × solid-angle density (1·pmf for delta) */
    /* In, ISIMD_LIGHT_TRIANGLE lanes only: the light's entry in tris and its uniforms. The
       kernel gathers the triangle (positions, normals, emitted L, 1 / area, sidedness, flip)
       from the table itself, eight lanes at a time. */
    const struct integrator_tri *tris; /* integrator.tri (integrator.h); set where any lane
                                          is ISIMD_LIGHT_TRIANGLE */
    int32_t lidx[ISIMD_LANES];         /* light index into tris, its entry `on` */
    float lu[2][ISIMD_LANES];
    /* Out: the shadow ray (shadow[i] != 0) and what it adds when unblocked. */
    int32_t shadow[ISIMD_LANES];
    float sorg[3][ISIMD_LANES], stmax[ISIMD_LANES], scontrib[3][ISIMD_LANES];
    /* Out: the continuation (cont[i] != 0: the path goes on along dir from org). */
    int32_t cont[ISIMD_LANES];
    float dir[3][ISIMD_LANES], org[3][ISIMD_LANES];
    float bsdf_pdf[ISIMD_LANES]; /* solid-angle density of the sampled direction */
};

/** True when this CPU runs integrator_simd_diffuse (AVX2). */
bool integrator_simd_available(void);

/** Shade the ISIMD_LANES vertices of *d (see the header comment). Only where
    integrator_simd_available. */
void integrator_simd_diffuse(struct isimd_diffuse *d);

#endif
