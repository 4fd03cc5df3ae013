/*
 * simd8: eight-lane float vectors of three components (AVX2), shared by the worker's SIMD
 * kernels (integrator_simd.c, embree_scene.c's surface builder).
 *
 * Every function but s8_cpu_has_avx2 carries target("avx2"): include this only in code that is
 * itself compiled for AVX2 through the same attribute and run after s8_cpu_has_avx2() (the
 * build has no -march). Arrays are structure of arrays: a[c][lane], component c of lane `lane`.
 */
#ifndef MCS_WORKER_SIMD8_H
#define MCS_WORKER_SIMD8_H

#include <immintrin.h>
#include <stdbool.h>

#define S8_LANES  8 /* floats per AVX2 vector */
#define S8_TARGET __attribute__((target("avx2"))) static inline

/** True when this CPU runs AVX2 code: the one test every SIMD path of the worker makes (it
    reads libgcc's CPU model: a load and a test, cheap enough to make per call). */
static inline bool s8_cpu_has_avx2(void)
{
    return __builtin_cpu_supports("avx2");
}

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
