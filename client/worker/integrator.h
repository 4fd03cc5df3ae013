/*
 * integrator: the unidirectional path tracer (pbrt-v3 PathIntegrator's estimator).
 *
 * At every vertex: emission seen along the path (full weight after a camera or specular
 * bounce, else MIS-weighted against light sampling with the power heuristic), next-event
 * estimation of one light chosen by lights_pick (MIS-weighted against BSDF sampling; delta
 * lights by NEE alone), then a BSDF sample continues the path. pbrt-v3 traces a separate ray
 * for the BSDF half of its direct-lighting MIS; here the continuation ray serves as that ray,
 * which gives the same estimator with one ray fewer per vertex.
 *
 * Depth: vertex b (b = 0 is the camera ray's hit) adds emission, and stops when b ≥ maxdepth,
 * so maxdepth counts bounces as pbrt-v3 does (maxdepth 1 = direct lighting).
 * Russian roulette (ALGORITHM.md §10.1, pbrt-v3): at vertices b > INTEGRATOR_RR_MIN_BOUNCE,
 * when m = maxcomp(β·etaScale) < INTEGRATOR_RR_THRESHOLD, continue with probability
 * 1 − q, q = max(INTEGRATOR_RR_Q_MIN, 1 − m), and divide β by 1 − q.
 *
 * G-buffers (ALGORITHM.md §3.1): at the first hit (every material of the subset has a BSDF):
 * albedo = bsdf_albedo(wo), the raw shading normal, the hit distance; 0 on a miss.
 *
 * Random numbers: dimension INTEGRATOR_DIM_BOUNCE0 + b·INTEGRATOR_DIMS_PER_BOUNCE + offset of
 * the sample's stream (rng.h), so every decision of vertex b has a fixed dimension whatever
 * happened before (two Philox blocks per vertex).
 */
#ifndef MCS_WORKER_INTEGRATOR_H
#define MCS_WORKER_INTEGRATOR_H

#include <stdbool.h>
#include <stdint.h>

#include "bsdf.h"
#include "embree_scene.h"
#include "lights.h"
#include "mcs_stats.h"
#include "rng.h"
#include "scene.h"

#define INTEGRATOR_RR_MIN_BOUNCE 3     /* roulette only at vertices after this one */
#define INTEGRATOR_RR_THRESHOLD  1.0f  /* pbrt-v3 rrThreshold */
#define INTEGRATOR_RR_Q_MIN      0.05f /* smallest termination probability */

/* Random dimensions: the camera's in block 0, then two blocks per vertex. */
enum integrator_dim {
    INTEGRATOR_DIM_PIXEL_X = 0, /* jitter inside the pixel */
    INTEGRATOR_DIM_PIXEL_Y = 1,
    INTEGRATOR_DIM_BOUNCE0 = 4,    /* first dimension of vertex 0 */
    INTEGRATOR_DIM_LIGHT_PICK = 0, /* offsets within a vertex: */
    INTEGRATOR_DIM_LIGHT_U = 1,    /* 1, 2 */
    INTEGRATOR_DIM_BSDF_LOBE = 3,
    INTEGRATOR_DIM_BSDF_U = 4, /* 4, 5 */
    INTEGRATOR_DIM_RR = 6,
    INTEGRATOR_DIMS_PER_BOUNCE = 8,
};

/** What a path tracer needs; all borrowed, read-only, shared by the render threads. */
struct integrator {
    const struct scene *sc;
    const struct embree_scene *es;
    const struct lights *lights;
    uint32_t maxdepth; /* bounces (scene Integrator "maxdepth" or --maxdepth) */
    uint32_t features; /* enum mcs_feature mask: which G-buffers to fill */
    bool packets;      /* render_tile traces samples in packets (integrator_sample_packet)
                          instead of one at a time (integrator_sample, the reference): the same
                          bits where Embree's packet kernels find rtcIntersect1's hits (not
                          always: RESULTS.md); slower on AVX2 */
    bool wave;         /* render_tile traces a tile's samples in waves (integrator_sample_wave;
                          takes precedence over packets): the same bits, 1.0-1.2x the speed of
                          single rays (RESULTS.md) */
    bool wave_simd;    /* with wave: integrator_sample_wave_simd instead of
                          integrator_sample_wave (not the same bits; same distribution):
                          1.4-1.8x single rays (RESULTS.md); render_setup_init's default */
    const struct bsdf *lambert;       /* NULL, or per material (sc->num_materials entries): the BSDF
                                         material_eval gives at every hit where that is one constant
                                         Lambert lobe, else nlobes = 0 (integrator_lambert_table); the
                                         wave-simd loop then skips material_eval there (same bits) */
    const struct integrator_tri *tri; /* NULL, or per light (lights->count entries): what the
                                         SIMD kernel needs to sample it (integrator_tri_table) */
};

/** A light as the SIMD kernel samples it: a triangle of an emitting mesh, gathered once per job
    instead of at every vertex; the kernel gathers its fields by light index (integrator_simd.h's
    ISIMD_LIGHT_TRIANGLE lanes), so they are all 4-byte words. */
struct integrator_tri {
    float p[3][3];     /* vertex k's position, coordinate c at p[k][c] */
    float n[3][3];     /* vertex normals (has_n), else (0, 0, 1) */
    float L[3];        /* emitted radiance */
    float inv_area;    /* 1 / world-space area */
    int32_t has_n;     /* −1: the mesh has vertex normals */
    int32_t two_sided; /* −1: emits on both sides */
    int32_t flip;      /* −1: flip_normal */
    int32_t on;        /* −1: a triangle light with an area and a non-black emission; others
                          (0) are sampled by lights_sample */
};

/**
 * The table of integrator.lambert for sc: *out (the caller's, free()) holds num_materials
 * entries, NULL when the scene has none. A material's entry is its material_eval result when it
 * is a matte material with a constant Kd that gives one Lambert lobe, else a BSDF without lobes.
 * Errors: MCS_ERR_INVALID_ARGUMENT (NULL), MCS_ERR_OUT_OF_MEMORY.
 */
mcs_result integrator_lambert_table(const struct scene *sc, struct bsdf **out);

/**
 * The table of integrator.tri for the lights L of scene sc: *out (the caller's, free()) holds
 * L->count entries, NULL when there are none. Errors: MCS_ERR_INVALID_ARGUMENT (NULL),
 * MCS_ERR_OUT_OF_MEMORY.
 */
mcs_result integrator_tri_table(const struct scene *sc, const struct lights *L,
                                struct integrator_tri **out);

/** Rays traced, per kind (summed per thread, never shared). */
struct integrator_counters {
    uint64_t rays;        /* rtcIntersect1: camera and continuation rays */
    uint64_t shadow_rays; /* rtcOccluded1: next-event visibility */
};

/**
 * Radiance along the camera ray (org, unit dir) into out->rgb and the G-buffer features into
 * out->albedo/normal/depth (u, v are the caller's). Random numbers from *rng. Thread-safe for
 * distinct rng and counters.
 */
void integrator_sample(const struct integrator *it, struct vec3 org, struct vec3 dir,
                       struct rng_stream *rng, struct mcs_sample *out,
                       struct integrator_counters *cnt);

/** Samples traced together by integrator_sample_packet. */
#define INTEGRATOR_PACKET EMBREE_PACKET

/**
 * integrator_sample for n ≤ INTEGRATOR_PACKET camera rays at once: lane i is the sample of
 * (org[i], dir[i], rng[i]) into out[i]. The paths advance in lockstep, one bounce at a time,
 * and their rays (and shadow rays) are traced as Embree packets; every lane runs
 * integrator_sample's arithmetic in its order, so out[i] equals integrator_sample's result
 * whenever the packet kernels find the same hits as rtcIntersect1 (they run the same tests;
 * test_render_packet checks both the bits and the distribution). Thread-safe for distinct rng
 * and counters.
 */
void integrator_sample_packet(const struct integrator *it, uint32_t n, const struct vec3 *org,
                              const struct vec3 *dir, struct rng_stream *rng,
                              struct mcs_sample *out, struct integrator_counters *cnt);

/** Samples traced together by integrator_sample_wave. */
#define INTEGRATOR_WAVE 64

/**
 * integrator_sample for n ≤ INTEGRATOR_WAVE camera rays at once, lane i as in
 * integrator_sample_packet (the lanes may belong to different pixels), with the same bits as
 * integrator_sample. A wave advances bounce by bounce in stages over its live lanes: every
 * closest hit, then every lane's two Philox blocks of the vertex together (rng_fill_lanes:
 * AVX2), then every vertex's shading, then every shadow ray; finished paths leave the wave.
 * Rays are traced one by one (rtcIntersect1 / rtcOccluded1), so the hits are the reference's
 * in every scene. Thread-safe for distinct rng and counters.
 */
void integrator_sample_wave(const struct integrator *it, uint32_t n, const struct vec3 *org,
                            const struct vec3 *dir, struct rng_stream *rng, struct mcs_sample *out,
                            struct integrator_counters *cnt);

/**
 * integrator_sample_wave with the wave's diffuse vertices shaded eight at a time in AVX2
 * (integrator_simd.h): every vertex on a triangle whose BSDF is one Lambert lobe (and that has
 * no tangent, dpdu = 0) below maxdepth; the other vertices run the scalar reference code. The
 * vector sin/cos is not libm's, so the result differs from integrator_sample in the last bits
 * (same distribution: test_render_simd); it does not depend on the wave's other lanes, hence
 * not on thread count or tile split. Without AVX2 it is integrator_sample_wave. Thread-safe for
 * distinct rng and counters.
 */
void integrator_sample_wave_simd(const struct integrator *it, uint32_t n, const struct vec3 *org,
                                 const struct vec3 *dir, struct rng_stream *rng,
                                 struct mcs_sample *out, struct integrator_counters *cnt);

#endif
