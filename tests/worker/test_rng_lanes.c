/*
 * test_rng_lanes: rng_fill_lanes (Philox blocks of many streams at once, AVX2 where present)
 * gives every stream the words rng_u32 computes one block at a time.
 *
 * Lane counts 1 … 140 cover the scalar tail after every multiple of the 8-wide vector and more
 * than one 64-lane chunk; pixels and samples vary per lane, seeds have both key words non-zero,
 * blocks are 0, a vertex's and a large one. Each stream is then read through rng_u32 (cached
 * words) and compared with a fresh stream's rng_u32 (computed by rng_philox4x32).
 */
#include "mcs_test.h"

#include "rng.h"

#define LANES_MAX       140
#define LANES_SEED      0x8badf00d12345678ull
#define LANES_PIXEL_MUL 2654435761u /* spreads lane indices over the pixel word */
#define LANES_SAMPLE    977u        /* sample index of lane i: i * LANES_SAMPLE */
#define LANES_BLOCK_BIG 0x3fffffffu /* the last block whose dimensions fit 32 bits */

static void lanes_check(uint32_t n, uint32_t block, uint64_t seed)
{
    struct rng_stream st[LANES_MAX], *ptr[LANES_MAX];
    for (uint32_t i = 0; i < n; i++) {
        rng_stream_init(&st[i], seed, i * LANES_PIXEL_MUL, i * LANES_SAMPLE);
        ptr[i] = &st[i];
    }
    rng_fill_lanes(ptr, n, block);
    for (uint32_t i = 0; i < n; i++) {
        uint32_t slot = block % RNG_SLOTS;
        assert_int_equal(st[i].block[slot], block);
        struct rng_stream fresh;
        rng_stream_init(&fresh, seed, i * LANES_PIXEL_MUL, i * LANES_SAMPLE);
        for (uint32_t w = 0; w < RNG_WORDS_PER_BLOCK; w++) {
            uint32_t dim = block * RNG_WORDS_PER_BLOCK + w;
            assert_int_equal(st[i].words[slot][w], rng_u32(&fresh, dim));
        }
    }
}

static void test_lanes_match_single(void **state)
{
    (void)state;
    const uint32_t blocks[] = {0, 1, 2, 9, LANES_BLOCK_BIG};
    for (uint32_t n = 1; n <= LANES_MAX; n++)
        for (size_t b = 0; b < sizeof blocks / sizeof blocks[0]; b++)
            lanes_check(n, blocks[b], LANES_SEED + n);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_lanes_match_single),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
