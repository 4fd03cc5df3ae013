/*
 * simd8: eight-lane float vectors of three components (AVX2), shared by the worker's SIMD
 * kernels (integrator_simd.c, embree_scene.c's surface builder).
 *
 * Every function but s8_cpu_has_avx2 and s8_force_scalar carries target("avx2"): include this
 * only in code that is itself compiled for AVX2 through the same attribute and run after
 * s8_cpu_has_avx2() (the build has no -march). Arrays are structure of arrays: a[c][lane],
 * component c of lane `lane`.
 */
#ifndef MCS_WORKER_SIMD8_H
#define MCS_WORKER_SIMD8_H

#include <immintrin.h>
#include <stdbool.h>

#define S8_LANES  8 /* floats per AVX2 vector */
#define S8_TARGET __attribute__((target("avx2"))) static inline

/* Set (neither empty nor "0") at the first call of s8_cpu_has_avx2: the scalar fallback runs
   even where the CPU has AVX2 (its bits are the scalar reference's: integrator_simd.h). */
#define S8_NO_AVX2_ENV "MCSTAT_NO_AVX2"

/** True when the SIMD paths run: this CPU has AVX2, $MCSTAT_NO_AVX2 was unset at the first call
    and s8_force_scalar(true) is not in effect. The one test every SIMD path of the worker makes
    (simd8.c; an atomic load once decided, cheap enough to make per call). Thread-safe. */
bool s8_cpu_has_avx2(void);

/** true: every later s8_cpu_has_avx2 answers false (the scalar fallback, for tests); false: the
    next call decides again from the CPU and the environment. Not while a render runs: a render
    that saw both answers would mix the two paths' bits. */
void s8_force_scalar(bool scalar);

/** Eight 3-vectors, one __m256 per component. */
typedef struct {
    __m256 x, y, z;
} s8_v3;

S8_TARGET s8_v3 s8_load3(float a[3][S8_LANES])
{
    return (s8_v3){_mm256_loadu_ps(a[0]), _mm256_loadu_ps(a[1]), _mm256_loadu_ps(a[2])};
}

S8_TARGET void s8_store3(float a[3][S8_LANES], s8_v3 v)
{
    _mm256_storeu_ps(a[0], v.x);
    _mm256_storeu_ps(a[1], v.y);
    _mm256_storeu_ps(a[2], v.z);
}

/** (a.x·b.x + a.y·b.y) + a.z·b.z: v3_dot's order. */
S8_TARGET __m256 s8_dot(s8_v3 a, s8_v3 b)
{
    return _mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(a.x, b.x), _mm256_mul_ps(a.y, b.y)),
                         _mm256_mul_ps(a.z, b.z));
}

/** mask ? a : b per lane. */
S8_TARGET s8_v3 s8_sel3(__m256 mask, s8_v3 a, s8_v3 b)
{
    return (s8_v3){_mm256_blendv_ps(b.x, a.x, mask), _mm256_blendv_ps(b.y, a.y, mask),
                   _mm256_blendv_ps(b.z, a.z, mask)};
}

#endif
