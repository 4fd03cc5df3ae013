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
 * Everything is static inline and allocation-free (but rng_fill_lanes, rng_lanes.c); a struct
 * rng_stream is a small value owned by one thread.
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
#define RNG_SLOTS           2          /* blocks cached per stream (rng_prefetch2) */

/* One Philox-4x32 round on c[4] with round key (k0, k1). */
static inline void rng_philox_round(uint32_t c[4], uint32_t k0, uint32_t k1)
{
    uint64_t p0 = (uint64_t)RNG_PHILOX_M0 * c[0];
    uint64_t p1 = (uint64_t)RNG_PHILOX_M1 * c[2];
    c[0] = (uint32_t)(p1 >> 32) ^ c[1] ^ k0;
    c[1] = (uint32_t)p1;
    c[2] = (uint32_t)(p0 >> 32) ^ c[3] ^ k1;
    c[3] = (uint32_t)p0;
}

/** Philox-4x32-10: out = bijection_key(ctr). Matches Random123's known-answer vectors. */
static inline void rng_philox4x32(const uint32_t ctr[4], const uint32_t key[2], uint32_t out[4])
{
    uint32_t c[4] = {ctr[0], ctr[1], ctr[2], ctr[3]};
    uint32_t k0 = key[0], k1 = key[1];
    for (int r = 0; r < RNG_PHILOX_ROUNDS; r++) {
        rng_philox_round(c, k0, k1);
        k0 += RNG_PHILOX_W0;
        k1 += RNG_PHILOX_W1;
    }
    for (int i = 0; i < RNG_WORDS_PER_BLOCK; i++)
        out[i] = c[i];
}

/*
 * Two Philox-4x32-10 blocks, counters a and b, in one loop: the rounds of one block are a
 * serial chain of multiply latencies, so interleaving two independent chains costs little more
 * than one. Bit-identical to two rng_philox4x32 calls.
 */
static inline void rng_philox4x32_x2(const uint32_t a[4], const uint32_t b[4],
                                     const uint32_t key[2], uint32_t out_a[4], uint32_t out_b[4])
{
    uint32_t ca[4] = {a[0], a[1], a[2], a[3]}, cb[4] = {b[0], b[1], b[2], b[3]};
    uint32_t k0 = key[0], k1 = key[1];
    for (int r = 0; r < RNG_PHILOX_ROUNDS; r++) {
        rng_philox_round(ca, k0, k1);
        rng_philox_round(cb, k0, k1);
        k0 += RNG_PHILOX_W0;
        k1 += RNG_PHILOX_W1;
    }
    for (int i = 0; i < RNG_WORDS_PER_BLOCK; i++) {
        out_a[i] = ca[i];
        out_b[i] = cb[i];
    }
}

/*
 * The random stream of one camera sample: random access by dimension. Two blocks are cached,
 * block b in slot b % RNG_SLOTS, so that a consumer reading the dimensions of two adjacent
 * blocks (a path vertex: integrator.h) can have both computed at once (rng_prefetch2).
 */
struct rng_stream {
    uint32_t key[2];           /* job seed, low and high word */
    uint32_t ctr[4];           /* pixel, sample, block (set per draw), domain */
    uint32_t block[RNG_SLOTS]; /* block index cached per slot, or RNG_BLOCK_NONE */
    uint32_t words[RNG_SLOTS][RNG_WORDS_PER_BLOCK]; /* Philox output of each slot's block */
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
    for (int i = 0; i < RNG_SLOTS; i++)
        s->block[i] = RNG_BLOCK_NONE;
}

/**
 * Compute the blocks of dimension `dim` and of the RNG_WORDS_PER_BLOCK dimensions after it
 * together (two interleaved Philox chains) and cache both. Only a speed hint: what rng_u32
 * returns does not depend on it.
 */
static inline void rng_prefetch2(struct rng_stream *s, uint32_t dim)
{
    uint32_t b0 = dim / RNG_WORDS_PER_BLOCK, b1 = b0 + 1;
    if (s->block[b0 % RNG_SLOTS] == b0 && s->block[b1 % RNG_SLOTS] == b1)
        return;
    uint32_t c1[4] = {s->ctr[0], s->ctr[1], b1, s->ctr[3]};
    s->ctr[2] = b0;
    rng_philox4x32_x2(s->ctr, c1, s->key, s->words[b0 % RNG_SLOTS], s->words[b1 % RNG_SLOTS]);
    s->block[b0 % RNG_SLOTS] = b0;
    s->block[b1 % RNG_SLOTS] = b1;
}

/** The 32-bit word of dimension `dim`: a pure function of (seed, pixel, sample, dim). */
static inline uint32_t rng_u32(struct rng_stream *s, uint32_t dim)
{
    uint32_t block = dim / RNG_WORDS_PER_BLOCK, slot = block % RNG_SLOTS;
    if (block != s->block[slot]) {
        s->ctr[2] = block;
        rng_philox4x32(s->ctr, s->key, s->words[slot]);
        s->block[slot] = block;
    }
    return s->words[slot][dim % RNG_WORDS_PER_BLOCK];
}

/**
 * Compute block `block` of the n streams s[0..n) together (vectorised where the CPU has AVX2)
 * and cache it in each stream's slot block % RNG_SLOTS, as rng_u32 would. Every stream must
 * have the same key and domain (one job's camera paths); pixel and sample may differ. Only a
 * speed hint: what rng_u32 returns does not depend on it.
 */
void rng_fill_lanes(struct rng_stream *const *s, uint32_t n, uint32_t block);

/** Uniform float in [0, 1) of dimension `dim` (never 1: callers may use it as an index). */
static inline float rng_float(struct rng_stream *s, uint32_t dim)
{
    return (float)(rng_u32(s, dim) >> (32 - RNG_FLOAT_BITS)) * RNG_FLOAT_SCALE;
}

#endif
