/*
 * test_render_scalar: the scalar fallback of the worker's SIMD paths (s8_cpu_has_avx2 answering
 * false: a CPU without AVX2, or s8_force_scalar / $MCSTAT_NO_AVX2 on one that has it).
 *
 * The fallback is meant to give the scalar reference's bits, not the AVX2 path's: without AVX2
 * the default loop (wave-simd) shades every vertex with the reference code, the hit surfaces are
 * built one by one (the same IEEE operations as the 8-wide builder) and the Philox lanes run the
 * scalar rounds (the same integers). So, with the fallback forced on:
 *  - the default loop's render of a tile with per-pixel sample ranges equals the single-ray
 *    reference's bit for bit (integrator_sample), on a scene without vertex normals (cornell-box)
 *    and one with them and spheres (caustic), through render_tile and render_rect on 2 threads;
 *  - rng_fill_lanes gives rng_u32's words for lane counts that fill and miss the vector width;
 *  - where the CPU has AVX2, the AVX2 render differs from the fallback's (the switch reached the
 *    kernels) and the switch turned back gives the AVX2 bits again; $MCSTAT_NO_AVX2 forces the
 *    fallback at the next decision as s8_force_scalar does.
 */
#include <stdlib.h>

#include "render_test.h"
#include "rng.h"
#include "simd8.h"

#define SCALAR_W          11 /* film of the comparisons, pixels */
#define SCALAR_H          9
#define SCALAR_NPX        (SCALAR_W * SCALAR_H)
#define SCALAR_DEPTH      5
#define SCALAR_SEED       31
#define SCALAR_COUNT_MOD  37 /* pixel i renders i * 5 % 37 samples: 0 … 36 */
#define SCALAR_COUNT_MUL  5
#define SCALAR_FIRST_MOD  6
#define SCALAR_THREADS    2
#define SCALAR_TILE       4
#define SCALAR_LANES_MAX  70 /* rng lanes: more than one 64-lane chunk */
#define SCALAR_RNG_SEED   0x5eed5eed0badcafeull
#define SCALAR_RNG_PIXEL  2654435761u /* spreads lane indices over the pixel word */
#define SCALAR_RNG_BLOCKS 3           /* blocks 0, 1, 2: the camera's and vertex 0's */

static uint32_t scalar_first[SCALAR_NPX], scalar_count[SCALAR_NPX];

static struct render_range scalar_range(void)
{
    for (uint32_t i = 0; i < SCALAR_NPX; i++) {
        scalar_first[i] = i % SCALAR_FIRST_MOD;
        scalar_count[i] = i * SCALAR_COUNT_MUL % SCALAR_COUNT_MOD;
    }
    return (struct render_range){.first_px = scalar_first, .count_px = scalar_count};
}

/* Render the range with render_tile (threads 0) or render_rect on `threads` threads. */
static void scalar_render(struct render_test_job *j, uint32_t threads, struct mcs_stats *st)
{
    struct render_range r = scalar_range();
    assert_int_equal(mcs_stats_init(st, &j->layout, SCALAR_W, SCALAR_H), MCS_OK);
    if (threads == 0) {
        assert_int_equal(render_tile(&j->rs.job, 0, 0, &r, st, NULL), MCS_OK);
        return;
    }
    struct render_options o = {.threads = threads, .tile_size = SCALAR_TILE};
    assert_int_equal(render_rect(&j->rs.job, 0, 0, SCALAR_W, SCALAR_H, &r, &o, st, NULL), MCS_OK);
}

static bool scalar_same(const struct mcs_stats *a, const struct mcs_stats *b)
{
    size_t npx = (size_t)a->width * a->height;
    return memcmp(a->acc, b->acc, npx * a->layout.nplanes * sizeof(double)) == 0 &&
           memcmp(a->count, b->count, npx * sizeof(uint64_t)) == 0;
}

static void scalar_scene(const char *rel)
{
    struct render_test_job j;
    render_test_open(&j, rel, SCALAR_W, SCALAR_H, SCALAR_DEPTH, SCALAR_SEED, "mcl");
    assert_true(j.rs.job.integ.wave && j.rs.job.integ.wave_simd); /* the default loop */
    bool avx2 = s8_cpu_has_avx2();
    struct mcs_stats simd, fb_tile, fb_rect, ref, again;
    scalar_render(&j, 0, &simd);
    s8_force_scalar(true);
    assert_false(s8_cpu_has_avx2());
    scalar_render(&j, 0, &fb_tile);
    scalar_render(&j, SCALAR_THREADS, &fb_rect);
    s8_force_scalar(false);
    j.rs.job.integ.wave = j.rs.job.integ.wave_simd = false; /* the single-ray reference */
    scalar_render(&j, 0, &ref);
    j.rs.job.integ.wave = j.rs.job.integ.wave_simd = true;
    scalar_render(&j, 0, &again);
    bool differs = !scalar_same(&simd, &fb_tile);
    printf("%s: fallback %s the reference's bits; AVX2 path (%s) %s\n", rel,
           scalar_same(&fb_tile, &ref) ? "has" : "does NOT have", avx2 ? "present" : "absent",
           differs ? "differs" : "the same");
    assert_true(scalar_same(&fb_tile, &ref));
    assert_true(scalar_same(&fb_rect, &ref));
    assert_true(scalar_same(&again, &simd));
    assert_true(differs == avx2);
    mcs_stats_fini(&simd);
    mcs_stats_fini(&fb_tile);
    mcs_stats_fini(&fb_rect);
    mcs_stats_fini(&ref);
    mcs_stats_fini(&again);
    render_test_close(&j);
}

static void test_fallback_is_reference(void **state)
{
    (void)state;
    scalar_scene("cornell-box/scene.pbrt"); /* triangles without vertex normals */
    scalar_scene("caustic/scene.pbrt");     /* vertex normals */
}

static void test_fallback_rng_lanes(void **state)
{
    (void)state;
    s8_force_scalar(true);
    for (uint32_t n = 1; n <= SCALAR_LANES_MAX; n++) {
        struct rng_stream st[SCALAR_LANES_MAX], *ptr[SCALAR_LANES_MAX];
        for (uint32_t i = 0; i < n; i++) {
            rng_stream_init(&st[i], SCALAR_RNG_SEED + n, i * SCALAR_RNG_PIXEL, i);
            ptr[i] = &st[i];
        }
        for (uint32_t block = 0; block < SCALAR_RNG_BLOCKS; block++) {
            rng_fill_lanes(ptr, n, block);
            for (uint32_t i = 0; i < n; i++) {
                struct rng_stream fresh;
                rng_stream_init(&fresh, SCALAR_RNG_SEED + n, i * SCALAR_RNG_PIXEL, i);
                for (uint32_t w = 0; w < RNG_WORDS_PER_BLOCK; w++)
                    assert_int_equal(st[i].words[block % RNG_SLOTS][w],
                                     rng_u32(&fresh, block * RNG_WORDS_PER_BLOCK + w));
            }
        }
    }
    s8_force_scalar(false);
}

static void test_fallback_from_environment(void **state)
{
    (void)state;
    s8_force_scalar(false);
    bool avx2 = s8_cpu_has_avx2();
    assert_int_equal(setenv(S8_NO_AVX2_ENV, "1", 1), 0);
    s8_force_scalar(false); /* decide again */
    assert_false(s8_cpu_has_avx2());
    assert_int_equal(setenv(S8_NO_AVX2_ENV, "0", 1), 0);
    s8_force_scalar(false);
    assert_int_equal(s8_cpu_has_avx2(), avx2);
    assert_int_equal(unsetenv(S8_NO_AVX2_ENV), 0);
    s8_force_scalar(false);
    assert_int_equal(s8_cpu_has_avx2(), avx2);
}

int main(void)
{
    /* The decision is the CPU's alone here, whatever the caller's environment says. */
    if (unsetenv(S8_NO_AVX2_ENV) != 0)
        return EXIT_FAILURE;
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_fallback_is_reference),
        cmocka_unit_test(test_fallback_rng_lanes),
        cmocka_unit_test(test_fallback_from_environment),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
