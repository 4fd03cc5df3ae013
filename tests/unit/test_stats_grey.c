/*
 * test_stats_grey: grey mode of lib/mcs_stats loses nothing. For the noisy, mcl and mt5 layouts
 * (and a custom one on the generic path), grey-mode accumulators fed grey samples, with a
 * coloured sample part way through some pixels (first, middle, last, never), hold exactly the
 * bits plain RGB accumulators of the same samples hold: records (grey pixels expanded), counts,
 * rejected counters and finalized moments of every channel. Merges of grey-mode partials into
 * grey-mode and plain accumulators give the bits of plain merges.
 */
#include "mcs_test.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "mcs_stats.h"

#define TILE_W        6
#define TILE_H        5
#define SPP           24
#define SEED          0x9e3779b97f4a7c15ull
#define NEVER         (-1) /* a pixel whose samples are all grey */
#define ZERO_SHARE    0.1  /* grey samples that are exactly 0 (missed lights) */
#define HEAVY_SHARE   0.05 /* heavy-tailed grey samples */
#define HEAVY_POWER   (-1.5)
#define COLOUR_SHARE  0.5 /* coloured samples after the first coloured one */
#define SPLIT         10  /* samples of the first partial in the merge tests */

/* Sample k of pixel i: the first coloured sample of pixel i comes at break_at(i). */
static int break_at(uint32_t i)
{
    static const int at[] = {NEVER, 0, 1, SPP / 2, SPP - 1, NEVER, 3};
    return at[i % (sizeof at / sizeof at[0])];
}

static double grey_value(struct mcs_test_rng *r)
{
    const double u = mcs_test_rng_uniform(r);
    if (u < ZERO_SHARE)
        return 0.0;
    if (u < ZERO_SHARE + HEAVY_SHARE)
        return pow(mcs_test_rng_uniform(r) + 1e-3, HEAVY_POWER);
    return mcs_test_rng_uniform(r) * 2.0;
}

static struct mcs_sample make_sample(struct mcs_test_rng *r, uint32_t i, int k)
{
    struct mcs_sample s = {.u = mcs_test_rng_uniform(r), .v = mcs_test_rng_uniform(r)};
    const double g = grey_value(r);
    s.rgb[0] = s.rgb[1] = s.rgb[2] = g;
    if (k == 7 && i % 2)
        s.rgb[0] = s.rgb[1] = s.rgb[2] = -g; /* grey after clamping to 0 */
    if (k == 9 && i % 3 == 0)
        s.rgb[1] = NAN; /* the whole sample enters as 0: grey */
    const int b = break_at(i);
    if (b != NEVER && (k == b || (k > b && mcs_test_rng_uniform(r) < COLOUR_SHARE)))
        s.rgb[1 + (k % 2)] = g * 0.5 + 0.25; /* coloured */
    for (int c = 0; c < 3; c++) {
        s.albedo[c] = (float)mcs_test_rng_uniform(r);
        s.normal[c] = (float)mcs_test_rng_uniform(r);
    }
    s.depth = (float)(1.0 + mcs_test_rng_uniform(r));
    return s;
}

/* Samples [k0, k1) of every pixel into plain (RGB) and grey-mode accumulators. */
static void feed(struct mcs_stats *plain, struct mcs_stats *grey, int k0, int k1, uint64_t seed)
{
    struct mcs_test_rng r = {seed};
    for (int k = 0; k < SPP; k++)
        for (uint32_t i = 0; i < TILE_W * TILE_H; i++) {
            struct mcs_sample s = make_sample(&r, i, k);
            if (k < k0 || k >= k1)
                continue;
            if (plain)
                mcs_stats_add(plain, i % TILE_W, i / TILE_W, &s);
            if (grey)
                mcs_stats_add(grey, i % TILE_W, i / TILE_W, &s);
        }
}

static void init_pair(const struct mcs_layout *l, struct mcs_stats *plain, struct mcs_stats *grey)
{
    assert_int_equal(mcs_stats_init(plain, l, TILE_W, TILE_H), MCS_OK);
    assert_int_equal(mcs_stats_init(grey, l, TILE_W, TILE_H), MCS_OK);
    assert_int_equal(mcs_stats_grey_begin(grey), MCS_OK);
}

/* grey (any mode) holds exactly plain's statistics. */
static void assert_same_bits(const struct mcs_stats *plain, const struct mcs_stats *grey)
{
    const size_t pixels = (size_t)TILE_W * TILE_H, np = plain->layout.nplanes;
    double *full = malloc(pixels * np * sizeof *full);
    assert_non_null(full);
    mcs_stats_records_full(grey, full);
    assert_memory_equal(full, plain->acc, pixels * np * sizeof *full);
    free(full);
    assert_memory_equal(grey->count, plain->count, pixels * sizeof *grey->count);
    assert_memory_equal(grey->rejected, plain->rejected, sizeof grey->rejected);
    for (uint32_t i = 0; i < pixels; i++)
        for (uint32_t k = 0; k < plain->layout.ntransforms; k++)
            for (uint32_t c = 0; c < MCS_CHANNELS; c++) {
                struct mcs_moments a, b;
                mcs_stats_moments(plain, i % TILE_W, i / TILE_W, k, c, &a);
                mcs_stats_moments(grey, i % TILE_W, i / TILE_W, k, c, &b);
                assert_memory_equal(&a, &b, sizeof a);
            }
}

static struct mcs_layout named(const char *name)
{
    struct mcs_layout l;
    assert_int_equal(mcs_layout_from_name(name, &l), MCS_OK);
    return l;
}

/* A layout on the generic (non-prefix mask) path with a pow() transform and depth. */
static struct mcs_layout generic(void)
{
    struct mcs_layout l = {.ntransforms = 2, .lambda = {1.0, 0.75}, .features = MCS_FEATURE_DEPTH};
    l.stats[0] = MCS_STATS_MOMENTS | MCS_STAT_BIT(MCS_STAT_CX) | MCS_STAT_BIT(MCS_STAT_M1);
    l.stats[1] = MCS_STATS_MEAN_M2 | MCS_STAT_BIT(MCS_STAT_CY);
    assert_int_equal(mcs_layout_finish(&l, NULL), MCS_OK);
    return l;
}

static void check_layout(const struct mcs_layout *l)
{
    struct mcs_stats plain, grey;
    init_pair(l, &plain, &grey);
    feed(&plain, &grey, 0, SPP, SEED);
    assert_same_bits(&plain, &grey);
    int grey_pixels = 0;
    for (uint32_t i = 0; i < TILE_W * TILE_H; i++) {
        const int still = mcs_stats_pixel_grey(&grey, i % TILE_W, i / TILE_W);
        assert_int_equal(still, break_at(i) == NEVER);
        grey_pixels += still;
    }
    assert_true(grey_pixels > 0);
    assert_false(mcs_stats_all_grey(&grey));
    mcs_stats_fini(&plain);
    mcs_stats_fini(&grey);
}

static void test_fallback_bit_identical(void **state)
{
    (void)state;
    const char *const names[] = {"noisy", "mcl", "mt5"};
    for (size_t i = 0; i < sizeof names / sizeof names[0]; i++) {
        const struct mcs_layout l = named(names[i]);
        check_layout(&l);
    }
    const struct mcs_layout g = generic();
    check_layout(&g);
}

/* Partials of samples [0, SPLIT) and [SPLIT, SPP), grey mode or plain, merged either way. */
static void check_merge(const struct mcs_layout *l, int dst_grey, int src_grey)
{
    struct mcs_stats ref, ref_b, dst, src;
    init_pair(l, &ref, &dst);
    init_pair(l, &ref_b, &src);
    if (!dst_grey) {
        mcs_stats_fini(&dst);
        assert_int_equal(mcs_stats_init(&dst, l, TILE_W, TILE_H), MCS_OK);
    }
    if (!src_grey) {
        mcs_stats_fini(&src);
        assert_int_equal(mcs_stats_init(&src, l, TILE_W, TILE_H), MCS_OK);
    }
    feed(&ref, &dst, 0, SPLIT, SEED);
    feed(&ref_b, &src, SPLIT, SPP, SEED);
    assert_int_equal(mcs_stats_merge(&ref, 0, 0, &ref_b), MCS_OK);
    assert_int_equal(mcs_stats_merge(&dst, 0, 0, &src), MCS_OK);
    assert_same_bits(&ref, &dst);
    mcs_stats_fini(&ref);
    mcs_stats_fini(&ref_b);
    mcs_stats_fini(&dst);
    mcs_stats_fini(&src);
}

static void test_merge_modes(void **state)
{
    (void)state;
    const char *const names[] = {"noisy", "mcl", "mt5"};
    for (size_t i = 0; i < sizeof names / sizeof names[0]; i++) {
        const struct mcs_layout l = named(names[i]);
        check_merge(&l, 1, 1);
        check_merge(&l, 0, 1);
        check_merge(&l, 1, 0);
    }
}

/* A partial merged into an empty grey-mode rectangle (a thread's sub-tile) keeps its mode. */
static void test_init_like_and_clear(void **state)
{
    (void)state;
    const struct mcs_layout l = named("mcl");
    struct mcs_stats plain, grey, part;
    init_pair(&l, &plain, &grey);
    assert_int_equal(mcs_stats_init_like(&part, &grey, TILE_W, TILE_H), MCS_OK);
    assert_non_null(part.grey);
    feed(NULL, &part, 0, SPP, SEED);
    mcs_stats_clear(&part); /* grey again everywhere */
    assert_true(mcs_stats_all_grey(&part));
    feed(&plain, &part, 0, SPP, SEED);
    assert_int_equal(mcs_stats_merge(&grey, 0, 0, &part), MCS_OK);
    assert_same_bits(&plain, &grey);
    /* Grey mode starts only on empty accumulators. */
    assert_int_equal(mcs_stats_grey_begin(&plain), MCS_ERR_INVALID_ARGUMENT);
    mcs_stats_fini(&plain);
    mcs_stats_fini(&grey);
    mcs_stats_fini(&part);
}

/* Channel-0 records expand back to the records they came from. */
static void test_grey_records_expand(void **state)
{
    (void)state;
    const struct mcs_layout l = named("mt5");
    struct mcs_stats plain, grey;
    init_pair(&l, &plain, &grey);
    struct mcs_test_rng r = {SEED};
    for (uint32_t i = 0; i < TILE_W * TILE_H; i++)
        for (int k = 0; k < SPP; k++) {
            struct mcs_sample s = make_sample(&r, 0, k); /* pixel 0's kind: never coloured */
            mcs_stats_add(&plain, i % TILE_W, i / TILE_W, &s);
            mcs_stats_add(&grey, i % TILE_W, i / TILE_W, &s);
        }
    assert_true(mcs_stats_all_grey(&grey));
    const uint32_t ng = mcs_layout_planes_on(&l, MCS_LAYOUT_CHANNELS_R);
    uint32_t stats = 0; /* statistics carried: each has MCS_CHANNELS planes in a record */
    for (uint32_t k = 0; k < l.ntransforms; k++)
        stats += (uint32_t)__builtin_popcount(l.stats[k]);
    assert_int_equal(ng, l.nplanes - (MCS_CHANNELS - 1) * stats);
    struct mcs_stats back;
    assert_int_equal(mcs_stats_init(&back, &l, TILE_W, TILE_H), MCS_OK);
    mcs_stats_records_grey(&grey, back.acc);
    memcpy(back.count, grey.count, (size_t)TILE_W * TILE_H * sizeof *back.count);
    memcpy(back.rejected, grey.rejected, sizeof back.rejected);
    mcs_stats_expand_grey_records(&back);
    assert_null(back.grey);
    assert_memory_equal(back.acc, plain.acc, (size_t)TILE_W * TILE_H * l.nplanes * sizeof(double));
    mcs_stats_fini(&plain);
    mcs_stats_fini(&grey);
    mcs_stats_fini(&back);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_fallback_bit_identical),
        cmocka_unit_test(test_merge_modes),
        cmocka_unit_test(test_init_like_and_clear),
        cmocka_unit_test(test_grey_records_expand),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
