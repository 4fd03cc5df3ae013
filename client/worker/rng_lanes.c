/*
 * rng_lanes: Philox-4x32-10 blocks of many streams at once (see rng.h, rng_fill_lanes).
 *
 * Eight lanes per AVX2 vector (GCC does not vectorise the 32 × 32 → 64-bit products of the
 * scalar rounds itself: written with intrinsics, two vpmuludq per product). The build has no
 * -march: the AVX2 kernel is compiled with a target attribute and chosen at run time by
 * s8_cpu_has_avx2 (simd8.h), so the binary still runs where AVX2 is absent. Integer arithmetic
 * only: both kernels give rng_philox4x32's bits.
 */
#include "rng.h"

#include <immintrin.h>

#include "simd8.h"

/* Lanes computed per pass: the SoA scratch lives on the stack. */
#define RNG_LANES_CHUNK 64
#define RNG_AVX2_LANES  8    /* 32-bit lanes of a __m256i */
#define RNG_HI_LANES    0xAA /* _mm256_blend_epi32 mask of the odd 32-bit lanes */
#define RNG_HALF_BITS   32

/* Lanes [0, n) in scalar code (the tail of the vector loop, and CPUs without AVX2). */
static void rng_philox_soa_scalar(uint32_t i, uint32_t n, const uint32_t *c0, const uint32_t *c1,
                                  uint32_t c2, uint32_t c3, const uint32_t key[2], uint32_t **o)
{
    for (; i < n; i++) {
        uint32_t ctr[4] = {c0[i], c1[i], c2, c3}, out[4];
        rng_philox4x32(ctr, key, out);
        for (int w = 0; w < RNG_WORDS_PER_BLOCK; w++)
            o[w][i] = out[w];
    }
}

/* x · m per 32-bit lane: the high words into *hi, the low words returned (vpmuludq twice). */
__attribute__((target("avx2"))) static inline __m256i rng_mul_hilo(__m256i x, __m256i m,
                                                                   __m256i *hi)
{
    __m256i even = _mm256_mul_epu32(x, m);
    __m256i odd = _mm256_mul_epu32(_mm256_srli_epi64(x, RNG_HALF_BITS), m);
    *hi = _mm256_blend_epi32(_mm256_srli_epi64(even, RNG_HALF_BITS), odd, RNG_HI_LANES);
    return _mm256_blend_epi32(even, _mm256_slli_epi64(odd, RNG_HALF_BITS), RNG_HI_LANES);
}

/* rng_philox4x32 on 8 lanes at a time: the same rounds (rng_philox_round) on vectors. */
__attribute__((target("avx2"))) static void rng_philox_soa_avx2(uint32_t n, const uint32_t *c0,
                                                                const uint32_t *c1, uint32_t c2,
                                                                uint32_t c3, const uint32_t key[2],
                                                                uint32_t **o)
{
    const __m256i m0 = _mm256_set1_epi32((int)RNG_PHILOX_M0);
    const __m256i m1 = _mm256_set1_epi32((int)RNG_PHILOX_M1);
    uint32_t i = 0;
    for (; i + RNG_AVX2_LANES <= n; i += RNG_AVX2_LANES) {
        __m256i x0 = _mm256_loadu_si256((const __m256i *)(c0 + i));
        __m256i x1 = _mm256_loadu_si256((const __m256i *)(c1 + i));
        __m256i x2 = _mm256_set1_epi32((int)c2), x3 = _mm256_set1_epi32((int)c3);
        uint32_t k0 = key[0], k1 = key[1];
        for (int r = 0; r < RNG_PHILOX_ROUNDS; r++) {
            __m256i hi0, hi1;
            __m256i lo0 = rng_mul_hilo(x0, m0, &hi0);
            __m256i lo1 = rng_mul_hilo(x2, m1, &hi1);
            x0 = _mm256_xor_si256(_mm256_xor_si256(hi1, x1), _mm256_set1_epi32((int)k0));
            x1 = lo1;
            x2 = _mm256_xor_si256(_mm256_xor_si256(hi0, x3), _mm256_set1_epi32((int)k1));
            x3 = lo0;
            k0 += RNG_PHILOX_W0;
            k1 += RNG_PHILOX_W1;
        }
        _mm256_storeu_si256((__m256i *)(o[0] + i), x0);
        _mm256_storeu_si256((__m256i *)(o[1] + i), x1);
        _mm256_storeu_si256((__m256i *)(o[2] + i), x2);
        _mm256_storeu_si256((__m256i *)(o[3] + i), x3);
    }
    /* Clean upper halves before the scalar tail and the SSE code after it: GCC emits no
       vzeroupper here, and dirty upper state made the callers' libm calls 4x slower. */
    _mm256_zeroupper();
    rng_philox_soa_scalar(i, n, c0, c1, c2, c3, key, o);
}

/* The AVX2 kernel where the CPU has it. */
static void rng_philox_soa(uint32_t n, const uint32_t *c0, const uint32_t *c1, uint32_t c2,
                           uint32_t c3, const uint32_t key[2], uint32_t **o)
{
    if (s8_cpu_has_avx2())
        rng_philox_soa_avx2(n, c0, c1, c2, c3, key, o);
    else
        rng_philox_soa_scalar(0, n, c0, c1, c2, c3, key, o);
}

/* Lanes [0, n) of s, n ≤ RNG_LANES_CHUNK. */
static void rng_fill_chunk(struct rng_stream *const *s, uint32_t n, uint32_t block)
{
    uint32_t c0[RNG_LANES_CHUNK], c1[RNG_LANES_CHUNK];
    uint32_t o[RNG_WORDS_PER_BLOCK][RNG_LANES_CHUNK];
    for (uint32_t i = 0; i < n; i++) {
        c0[i] = s[i]->ctr[0];
        c1[i] = s[i]->ctr[1];
    }
    uint32_t *op[RNG_WORDS_PER_BLOCK] = {o[0], o[1], o[2], o[3]};
    rng_philox_soa(n, c0, c1, block, s[0]->ctr[3], s[0]->key, op);
    uint32_t slot = block % RNG_SLOTS;
    for (uint32_t i = 0; i < n; i++) {
        for (int w = 0; w < RNG_WORDS_PER_BLOCK; w++)
            s[i]->words[slot][w] = o[w][i];
        s[i]->block[slot] = block;
    }
}

void rng_fill_lanes(struct rng_stream *const *s, uint32_t n, uint32_t block)
{
    for (uint32_t i = 0; i < n; i += RNG_LANES_CHUNK) {
        uint32_t m = n - i < RNG_LANES_CHUNK ? n - i : RNG_LANES_CHUNK;
        rng_fill_chunk(s + i, m, block);
    }
}
