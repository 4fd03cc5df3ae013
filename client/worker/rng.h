/*
 * rng: the render worker's counter-based random numbers (Philox-4x32-10, Salmon et al.,
 * "Parallel random numbers: as easy as 1, 2, 3", SC 2011).
 *
 * Why counter-based: sample k of pixel p must draw the same numbers whichever worker renders
 * it, in whatever order and in whatever split of the pixel's sample range (DESIGN.md "Work").
 * A counter-based generator is a keyed bijection of a 128-bit counter, so every random number
 * is a pure function of (job seed, pixel, sample, dimension) and no state carries over from
 * one sample to the next.
 *
 * Keying: key = the 64-bit job seed; counter = {pixel index, sample index, dimension / 4,
 * RNG_DOMAIN_PATH}. One Philox block yields four 32-bit words, which serve dimensions
 * 4b .. 4b+3. The pixel index is y·width + x in the full frame, so it does not depend on the
 * tile. Floats are the top 24 bits scaled by 2^-24: uniform on {0, 2^-24, …, 1 − 2^-24} ⊂ [0, 1).
 *
 * Everything is static inline and allocation-free; a struct rng_stream is a small value owned by
 * one thread.
 */
#ifndef MCS_WORKER_RNG_H
#define MCS_WORKER_RNG_H

#include <stdint.h>

#define RNG_PHILOX_M0       0xD2511F53u /* Philox-4x32 round multipliers (Salmon et al. 2011) */
#define RNG_PHILOX_M1       0xCD9E8D57u
#define RNG_PHILOX_W0       0x9E3779B9u /* Weyl key increments: golden ratio, sqrt(3) − 1 */
#define RNG_PHILOX_W1       0xBB67AE85u
#define RNG_PHILOX_ROUNDS   10         /* the recommended, Crush-resistant round count */
#define RNG_WORDS_PER_BLOCK 4          /* 32-bit outputs per Philox call */
#define RNG_FLOAT_BITS      24         /* mantissa bits of a float in [0, 1) */
#define RNG_FLOAT_SCALE     0x1p-24f   /* 2^-RNG_FLOAT_BITS */
#define RNG_DOMAIN_PATH     0u         /* counter word 3 of camera-path streams */
#define RNG_BLOCK_NONE      UINT32_MAX /* no block cached yet */

/** Philox-4x32-10: out = bijection_key(ctr). Matches Random123's known-answer vectors. */
static inline void rng_philox4x32(const uint32_t ctr[4], const uint32_t key[2], uint32_t out[4])
{
    uint32_t c0 = ctr[0], c1 = ctr[1], c2 = ctr[2], c3 = ctr[3];
    uint32_t k0 = key[0], k1 = key[1];
    for (int r = 0; r < RNG_PHILOX_ROUNDS; r++) {
        uint64_t p0 = (uint64_t)RNG_PHILOX_M0 * c0;
        uint64_t p1 = (uint64_t)RNG_PHILOX_M1 * c2;
        uint32_t n0 = (uint32_t)(p1 >> 32) ^ c1 ^ k0;
        uint32_t n2 = (uint32_t)(p0 >> 32) ^ c3 ^ k1;
        c0 = n0;
        c1 = (uint32_t)p1;
        c2 = n2;
        c3 = (uint32_t)p0;
        k0 += RNG_PHILOX_W0;
        k1 += RNG_PHILOX_W1;
    }
    out[0] = c0;
    out[1] = c1;
    out[2] = c2;
    out[3] = c3;
}

/** The random stream of one camera sample: random access by dimension, one block cached. */
struct rng_stream {
    uint32_t key[2];                     /* job seed, low and high word */
    uint32_t ctr[4];                     /* pixel, sample, block (set per draw), domain */
    uint32_t block;                      /* block index cached in `words`, or RNG_BLOCK_NONE */
    uint32_t words[RNG_WORDS_PER_BLOCK]; /* Philox output of `block` */
};

/** Start the stream of sample `sample` of frame pixel `pixel` for job seed `seed`. */
static inline void rng_stream_init(struct rng_stream *s, uint64_t seed, uint32_t pixel,
                                   uint32_t sample)
{
    s->key[0] = (uint32_t)seed;
    s->key[1] = (uint32_t)(seed >> 32);
    s->ctr[0] = pixel;
    s->ctr[1] = sample;
    s->ctr[2] = 0;
    s->ctr[3] = RNG_DOMAIN_PATH;
    s->block = RNG_BLOCK_NONE;
}

/** The 32-bit word of dimension `dim`: a pure function of (seed, pixel, sample, dim). */
static inline uint32_t rng_u32(struct rng_stream *s, uint32_t dim)
{
    uint32_t block = dim / RNG_WORDS_PER_BLOCK;
    if (block != s->block) {
        s->ctr[2] = block;
        rng_philox4x32(s->ctr, s->key, s->words);
        s->block = block;
    }
    return s->words[dim % RNG_WORDS_PER_BLOCK];
}

/** Uniform float in [0, 1) of dimension `dim` (never 1: callers may use it as an index). */
static inline float rng_float(struct rng_stream *s, uint32_t dim)
{
    return (float)(rng_u32(s, dim) >> (32 - RNG_FLOAT_BITS)) * RNG_FLOAT_SCALE;
}

#endif
