/*
 * test_layout: statistics layouts of lib/mcs_layout: bytes per pixel of every variant against
 * ALGORITHM.md §8.2 (float32 EXR size, double wire size), plane order, containment (which
 * variants a layout serves), validation of hand-made layouts, the λ list string, and the wire
 * form of a layout (round trip, canonical encoding, every bad field refused).
 */
#include "mcs_test.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "mcs_layout.h"

#define POSITION_SUM_BYTES 8 /* S_u, S_v as float32 where covariances are carried */
#define LAMBDA_BUF         128

/* §8.2 "Total incl. G-buf" (which already counts the 4-byte n), per variant. */
struct bytes_row {
    enum mcs_variant v;
    size_t table_bytes; /* §8.2 total */
    int covariances;    /* + S_u, S_v */
};

static const struct bytes_row bytes_rows[] = {
    {MCS_VARIANT_NOISY, 12 + MCS_LAYOUT_COUNT_BYTES, 0}, /* §8.2 omits n for "noisy" */
    {MCS_VARIANT_MOON, 52, 0},
    {MCS_VARIANT_STATMC, 76, 0},
    {MCS_VARIANT_M, 76, 0},
    {MCS_VARIANT_MC, 124, 0},
    {MCS_VARIANT_ASM_M, 124, 0},
    {MCS_VARIANT_ASM_MC, 124, 0},
    {MCS_VARIANT_MCL, 196, 1},
    {MCS_VARIANT_ASM_MCL, 196, 1},
    {MCS_VARIANT_ASN_MCL, 196, 1},
    {MCS_VARIANT_MT1, 124, 1},
    {MCS_VARIANT_MT2, 208, 1},
    {MCS_VARIANT_MT3, 196, 1},
    {MCS_VARIANT_MT4, 364, 1},
    {MCS_VARIANT_MT5, 532, 1},
    {MCS_VARIANT_MT1_JB, 124, 1},
    {MCS_VARIANT_MT2_JB, 208, 1},
    {MCS_VARIANT_MT3_JB, 196, 1},
    {MCS_VARIANT_MT4_JB, 364, 1},
    {MCS_VARIANT_MT5_JB, 532, 1},
};

static struct mcs_layout named(const char *name)
{
    struct mcs_layout l;
    assert_int_equal(mcs_layout_from_name(name, &l), MCS_OK);
    return l;
}

static void test_bytes_per_variant(void **state)
{
    (void)state;
    assert_int_equal(sizeof bytes_rows / sizeof bytes_rows[0], MCS_VARIANT_COUNT);
    for (size_t i = 0; i < sizeof bytes_rows / sizeof bytes_rows[0]; i++) {
        const struct bytes_row *r = &bytes_rows[i];
        struct mcs_layout l;
        assert_int_equal(mcs_layout_for_variant(r->v, MCS_FEATURES_DEFAULT, &l), MCS_OK);
        const size_t want = r->table_bytes + (r->covariances ? POSITION_SUM_BYTES : 0);
        if (mcs_layout_bytes_f32(&l) != want)
            print_error("%s: %zu bytes, §8.2 says %zu\n", mcs_variant_name(r->v),
                        mcs_layout_bytes_f32(&l), want);
        assert_int_equal(mcs_layout_bytes_f32(&l), want);
        assert_int_equal(mcs_layout_has_covariance(&l), r->covariances);
    }
}

/* MCL: S_u, S_v; t0 7-set; t1 (λ = 0.25) 7-set; albedo; normal (mcs_layout.h plane order). */
static void test_plane_order_mcl(void **state)
{
    (void)state;
    const struct mcs_layout l = named("MCL");
    assert_int_equal(l.ntransforms, 2);
    assert_true(l.lambda[0] == 1.0 && l.lambda[1] == 0.25);
    assert_int_equal(l.plane_su, 0);
    assert_int_equal(l.plane_sv, 1);
    for (uint32_t k = 0; k < 2; k++)
        for (int s = 0; s < MCS_STAT_COUNT; s++)
            assert_int_equal(l.plane[k][s], 2 + (k * MCS_STAT_COUNT + (uint32_t)s) * 3);
    assert_int_equal(l.plane_albedo, 44);
    assert_int_equal(l.plane_normal, 47);
    assert_int_equal(l.plane_depth, MCS_LAYOUT_NO_PLANE);
    assert_int_equal(l.nplanes, 50);
    assert_int_equal(l.plane[2][MCS_STAT_MEAN], MCS_LAYOUT_NO_PLANE);
    assert_int_equal(mcs_layout_find_lambda(&l, 0.25), 1);
    assert_int_equal(mcs_layout_find_lambda(&l, 0.5), -1);
}

/* Transform 0 is λ = 1, then Λ in the variant's order; MT1/MT2 carry only the film mean at λ = 1.
 */
static void test_transform_order(void **state)
{
    (void)state;
    const struct mcs_layout mt5 = named("mt5");
    const double want[] = {1.0, 0.01, 0.25, 0.5, 0.75, 3.0};
    assert_int_equal(mt5.ntransforms, 6);
    for (uint32_t k = 0; k < 6; k++) {
        assert_true(mt5.lambda[k] == want[k]);
        assert_int_equal(mt5.stats[k], MCS_STATS_FULL);
    }
    const struct mcs_layout mt1 = named("mt1");
    assert_int_equal(mt1.stats[0], MCS_STAT_BIT(MCS_STAT_MEAN));
    assert_true(mt1.lambda[1] == 0.5);
    const struct mcs_layout asm_m = named("asm+m");
    assert_int_equal(asm_m.stats[0], MCS_STATS_MOMENTS);
    const struct mcs_layout noisy = named("noisy");
    assert_int_equal(noisy.features, 0);
    assert_int_equal(noisy.nplanes, 3);
}

static uint32_t bit(enum mcs_variant v)
{
    return 1u << v;
}

static void test_containment(void **state)
{
    (void)state;
    const uint32_t all = (1u << MCS_VARIANT_COUNT) - 1u;
    const struct mcs_layout mt5 = named("mt5"), mcl = named("mcl"), m = named("m");
    const struct mcs_layout noisy = named("noisy"), mc = named("mc"), statmc = named("statmc");

    /* MT5 carries λ ∈ {1, .01, .25, .5, .75, 3} with every statistic: it serves everything */
    assert_int_equal(mcs_layout_served_variants(&mt5), all);
    assert_true(mcs_layout_contains(&mt5, &mcl));
    assert_true(mcs_layout_contains(&mt5, &statmc));

    const uint32_t mcl_serves = bit(MCS_VARIANT_NOISY) | bit(MCS_VARIANT_MOON) |
                                bit(MCS_VARIANT_M) | bit(MCS_VARIANT_MC) | bit(MCS_VARIANT_MCL) |
                                bit(MCS_VARIANT_ASM_M) | bit(MCS_VARIANT_ASM_MC) |
                                bit(MCS_VARIANT_ASM_MCL) | bit(MCS_VARIANT_ASN_MCL) |
                                bit(MCS_VARIANT_MT3) | bit(MCS_VARIANT_MT3_JB);
    assert_int_equal(mcs_layout_served_variants(&mcl), mcl_serves);
    assert_false(mcs_layout_serves(&mcl, MCS_VARIANT_STATMC)); /* no λ = 0.5 */
    assert_false(mcs_layout_serves(&mcl, MCS_VARIANT_MT4));

    /* M has only {μ, M2}: no MCL, no MC, no adaptive M (which needs M3, M4 of λ = 1) */
    assert_false(mcs_layout_serves(&m, MCS_VARIANT_MCL));
    assert_false(mcs_layout_serves(&m, MCS_VARIANT_MC));
    assert_false(mcs_layout_serves(&m, MCS_VARIANT_ASM_M));
    assert_true(mcs_layout_serves(&m, MCS_VARIANT_MOON));
    assert_false(mcs_layout_contains(&m, &mcl));
    assert_true(mcs_layout_contains(&mcl, &m));
    assert_true(mcs_layout_contains(&mc, &m));
    assert_false(mcs_layout_contains(&mc, &mcl));

    assert_int_equal(mcs_layout_served_variants(&noisy), bit(MCS_VARIANT_NOISY));

    /* equality: same planes in the same order, whatever the name */
    struct mcs_layout mt3 = named("mt3"), renamed = mcl;
    snprintf(renamed.name, sizeof renamed.name, "custom");
    assert_true(mcs_layout_equal(&mcl, &mt3));
    assert_true(mcs_layout_equal(&mcl, &renamed));
    assert_false(mcs_layout_equal(&mcl, &mc));
    assert_false(mcs_layout_equal(&mcl, &mt5));

    /* G-buffer features are guides a job may leave out: the statistics decide what it serves */
    struct mcs_layout bare = mcl;
    bare.features = 0;
    assert_int_equal(mcs_layout_finish(&bare, NULL), MCS_OK);
    assert_int_equal(mcs_layout_served_variants(&bare), mcl_serves);
    assert_int_equal(mcs_layout_bytes_f32(&bare), mcs_layout_bytes_f32(&mcl) - 24);
}

/* Start from a valid custom layout and break one rule at a time. */
static struct mcs_layout custom_valid(void)
{
    struct mcs_layout l;
    memset(&l, 0, sizeof l);
    l.ntransforms = 2;
    l.lambda[0] = 1.0;
    l.lambda[1] = 0.5;
    l.stats[0] = MCS_STATS_FULL;
    l.stats[1] = MCS_STATS_MOMENTS;
    l.features = MCS_FEATURE_DEPTH;
    return l;
}

static void expect_invalid(struct mcs_layout l, const char *why)
{
    char err[MCS_ERR_LEN] = "";
    const mcs_result r = mcs_layout_finish(&l, err);
    if (r != MCS_ERR_LAYOUT)
        print_error("accepted an invalid layout: %s\n", why);
    assert_int_equal(r, MCS_ERR_LAYOUT);
    assert_true(strlen(err) > 0);
}

static void test_invalid_layouts(void **state)
{
    (void)state;
    struct mcs_layout l = custom_valid();
    assert_int_equal(mcs_layout_finish(&l, NULL), MCS_OK);
    assert_int_equal(l.plane_depth, l.nplanes - 1);
    assert_int_equal(mcs_layout_finish(NULL, NULL), MCS_ERR_MISSING_CONTEXT);

    l = custom_valid();
    l.ntransforms = 0;
    expect_invalid(l, "no transform");
    l.ntransforms = MCS_LAYOUT_MAX_TRANSFORMS + 1;
    expect_invalid(l, "too many transforms");
    l = custom_valid();
    l.lambda[0] = 0.5;
    l.lambda[1] = 1.0;
    expect_invalid(l, "transform 0 not the identity");
    l = custom_valid();
    l.lambda[1] = 1.0;
    expect_invalid(l, "duplicate lambda");
    l.lambda[1] = 0.0;
    expect_invalid(l, "lambda 0");
    l.lambda[1] = -0.5;
    expect_invalid(l, "negative lambda");
    l.lambda[1] = NAN;
    expect_invalid(l, "NaN lambda");
    l = custom_valid();
    l.stats[0] = MCS_STAT_BIT(MCS_STAT_M2);
    expect_invalid(l, "transform 0 without mean");
    l = custom_valid();
    l.stats[1] = MCS_STAT_BIT(MCS_STAT_M2);
    expect_invalid(l, "statistic without mean");
    l.stats[1] = MCS_STAT_BIT(MCS_STAT_MEAN) | MCS_STAT_BIT(MCS_STAT_M3);
    expect_invalid(l, "M3 without M2");
    l.stats[1] = MCS_STATS_MEAN_M2 | MCS_STAT_BIT(MCS_STAT_M4);
    expect_invalid(l, "M4 without M3");
    l.stats[1] = MCS_STATS_FULL | MCS_STAT_BIT(MCS_STAT_COUNT);
    expect_invalid(l, "unknown statistic bit");
    l = custom_valid();
    l.features |= 1u << 7;
    expect_invalid(l, "unknown feature bit");
}

static void test_names(void **state)
{
    (void)state;
    struct mcs_layout l;
    assert_int_equal(mcs_layout_from_name("ASM+MCL", &l), MCS_OK);
    assert_string_equal(l.name, "asm+mcl");
    assert_int_equal(mcs_layout_from_name("Mt3-Jb", &l), MCS_OK);
    assert_int_equal(mcs_layout_from_name("mt6", &l), MCS_ERR_INVALID_ARGUMENT);
    assert_int_equal(mcs_layout_from_name("", &l), MCS_ERR_INVALID_ARGUMENT);
    assert_int_equal(mcs_layout_from_name(NULL, &l), MCS_ERR_INVALID_ARGUMENT);
    assert_string_equal(mcs_stat_exr_name(MCS_STAT_M2), "var");
    assert_string_equal(mcs_stat_exr_name(MCS_STAT_M1), "mad");
    assert_string_equal(mcs_stat_exr_name(MCS_STAT_COUNT), "?");
}

/* The λ list reads back as the same doubles (shortest round-trip form). */
static void test_lambdas_string(void **state)
{
    (void)state;
    char buf[LAMBDA_BUF];
    const struct mcs_layout mt5 = named("mt5");
    assert_int_equal(mcs_layout_lambdas_string(&mt5, buf, sizeof buf), MCS_OK);
    assert_string_equal(buf, "1,0.01,0.25,0.5,0.75,3");

    struct mcs_layout l = custom_valid();
    l.lambda[1] = 0.1 + 1.0 / 3.0; /* needs 17 significant digits */
    assert_int_equal(mcs_layout_finish(&l, NULL), MCS_OK);
    assert_int_equal(mcs_layout_lambdas_string(&l, buf, sizeof buf), MCS_OK);
    char *end = NULL;
    assert_true(strtod(buf, &end) == 1.0 && *end == ',');
    assert_true(strtod(end + 1, &end) == l.lambda[1] && *end == '\0');

    const struct mcs_layout mcl = named("mcl");
    assert_int_equal(mcs_layout_lambdas_string(&mcl, buf, sizeof buf), MCS_OK);
    assert_string_equal(buf, "1,0.25");
    assert_int_equal(mcs_layout_lambdas_string(&mcl, buf, 6), MCS_ERR_TOO_BIG); /* "1,0.2" */
    assert_int_equal(mcs_layout_lambdas_string(&mcl, buf, 7), MCS_OK);
    assert_int_equal(mcs_layout_lambdas_string(&mcl, buf, 0), MCS_ERR_TOO_BIG);
}

/* Wire records: nplanes doubles + uint32 n, i.e. twice the float32 planes plus the count. */
static void test_bytes_f64(void **state)
{
    (void)state;
    for (int v = 0; v < MCS_VARIANT_COUNT; v++) {
        struct mcs_layout l;
        assert_int_equal(mcs_layout_for_variant((enum mcs_variant)v, MCS_FEATURES_DEFAULT, &l),
                         MCS_OK);
        const size_t planes32 = mcs_layout_bytes_f32(&l) - MCS_LAYOUT_COUNT_BYTES;
        assert_int_equal(mcs_layout_bytes_f64(&l), 2 * planes32 + MCS_LAYOUT_WIRE_COUNT_BYTES);
    }
    assert_int_equal(mcs_layout_bytes_f64(&(struct mcs_layout){.nplanes = 50}), 404);
    assert_int_equal(MCS_LAYOUT_WIRE_COUNT_BYTES, sizeof(uint32_t));
}

/* Statistic numbers are bit positions on the wire: pinned. */
static void test_stat_numbers_pinned(void **state)
{
    (void)state;
    assert_int_equal(MCS_STAT_MEAN, 0);
    assert_int_equal(MCS_STAT_M2, 1);
    assert_int_equal(MCS_STAT_M3, 2);
    assert_int_equal(MCS_STAT_M4, 3);
    assert_int_equal(MCS_STAT_CX, 4);
    assert_int_equal(MCS_STAT_CY, 5);
    assert_int_equal(MCS_STAT_M1, 6);
    assert_int_equal(MCS_STAT_COUNT, 7);
    assert_int_equal(MCS_FEATURE_ALBEDO, 1);
    assert_int_equal(MCS_FEATURE_NORMAL, 2);
    assert_int_equal(MCS_FEATURE_DEPTH, 4);
    assert_int_equal(MCS_LAYOUT_CHANNELS_RGB, 7);
}

static void test_wire_round_trip(void **state)
{
    (void)state;
    const uint32_t feature_sets[] = {0, MCS_FEATURES_DEFAULT, MCS_FEATURE_DEPTH};
    for (int v = 0; v < MCS_VARIANT_COUNT; v++)
        for (size_t f = 0; f < sizeof feature_sets / sizeof feature_sets[0]; f++) {
            struct mcs_layout l, back;
            struct mcs_layout_wire w;
            assert_int_equal(mcs_layout_for_variant((enum mcs_variant)v, feature_sets[f], &l),
                             MCS_OK);
            memset(&w, 0xA5, sizeof w); /* encode must overwrite every field */
            mcs_layout_encode(&l, &w);
            assert_int_equal(w.channels, MCS_LAYOUT_CHANNELS_RGB);
            for (uint32_t k = l.ntransforms; k < MCS_LAYOUT_MAX_TRANSFORMS; k++)
                assert_true(w.stats[k] == 0 && w.lambda[k] == 0.0);
            char err[MCS_ERR_LEN] = "";
            assert_int_equal(mcs_layout_decode(&w, &back, err), MCS_OK);
            assert_true(mcs_layout_equal(&l, &back));
            assert_int_equal(back.nplanes, l.nplanes);
            assert_memory_equal(back.plane, l.plane, sizeof l.plane);
            assert_int_equal(back.plane_albedo, l.plane_albedo);
            assert_int_equal(back.plane_depth, l.plane_depth);
        }
    /* the name is the lowest-numbered variant with that layout (mt3 and asm+mcl are mcl's) */
    struct mcs_layout_wire w;
    struct mcs_layout back;
    const struct mcs_layout mt3 = named("mt3"), mt5 = named("mt5");
    mcs_layout_encode(&mt3, &w);
    assert_int_equal(mcs_layout_decode(&w, &back, NULL), MCS_OK);
    assert_string_equal(back.name, "mcl");
    mcs_layout_encode(&mt5, &w);
    assert_int_equal(mcs_layout_decode(&w, &back, NULL), MCS_OK);
    assert_string_equal(back.name, "mt5");
    struct mcs_layout l = custom_valid();
    assert_int_equal(mcs_layout_finish(&l, NULL), MCS_OK);
    mcs_layout_encode(&l, &w);
    assert_int_equal(mcs_layout_decode(&w, &back, NULL), MCS_OK);
    assert_string_equal(back.name, "custom");
    assert_true(mcs_layout_equal(&l, &back));
    /* a grey scene's layout keeps its channel mask; the planes are the RGB layout's */
    struct mcs_layout grey = named("mcl");
    grey.channels = MCS_LAYOUT_CHANNELS_R;
    assert_int_equal(mcs_layout_finish(&grey, NULL), MCS_OK);
    mcs_layout_encode(&grey, &w);
    assert_int_equal(w.channels, MCS_LAYOUT_CHANNELS_R);
    assert_int_equal(mcs_layout_decode(&w, &back, NULL), MCS_OK);
    assert_int_equal(back.channels, MCS_LAYOUT_CHANNELS_R);
    assert_int_equal(back.nplanes, grey.nplanes);
    assert_true(mcs_layout_equal(&grey, &mt3));
    grey.channels = 0x6;
    assert_int_equal(mcs_layout_finish(&grey, NULL), MCS_ERR_LAYOUT);
}

static void expect_bad_wire(const struct mcs_layout_wire *w, mcs_result want, const char *why)
{
    char err[MCS_ERR_LEN] = "";
    struct mcs_layout l;
    memset(&l, 0x5A, sizeof l);
    const mcs_result r = mcs_layout_decode(w, &l, err);
    if (r != want)
        print_error("%s: got %s, want %s\n", why, mcs_errname(r), mcs_errname(want));
    assert_int_equal(r, want);
    assert_true(strlen(err) > 0);
    assert_int_equal(l.nplanes, 0); /* zeroed on error */
    assert_int_equal(l.ntransforms, 0);
}

static void test_wire_bad(void **state)
{
    (void)state;
    struct mcs_layout_wire good, w;
    const struct mcs_layout mcl = named("mcl");
    mcs_layout_encode(&mcl, &good);
    w = good;
    w.ntransforms = 0;
    expect_bad_wire(&w, MCS_ERR_LAYOUT, "no transform");
    w.ntransforms = MCS_LAYOUT_MAX_TRANSFORMS + 1;
    expect_bad_wire(&w, MCS_ERR_LAYOUT, "too many transforms");
    w.ntransforms = UINT32_MAX;
    expect_bad_wire(&w, MCS_ERR_LAYOUT, "huge transform count");
    w = good;
    w.channels = 0x2;
    expect_bad_wire(&w, MCS_ERR_UNSUPPORTED, "G alone");
    w.channels = 0x5;
    expect_bad_wire(&w, MCS_ERR_UNSUPPORTED, "R and B");
    w.channels = 0;
    expect_bad_wire(&w, MCS_ERR_UNSUPPORTED, "no channel");
    w = good;
    w.stats[2] = MCS_STATS_MEAN_M2;
    expect_bad_wire(&w, MCS_ERR_LAYOUT, "stats in an unused slot");
    w = good;
    w.lambda[MCS_LAYOUT_MAX_TRANSFORMS - 1] = 0.5;
    expect_bad_wire(&w, MCS_ERR_LAYOUT, "lambda in an unused slot");
    w = good;
    w.lambda[2] = -0.0;
    expect_bad_wire(&w, MCS_ERR_LAYOUT, "negative zero in an unused slot");
    w = good;
    w.lambda[1] = NAN;
    expect_bad_wire(&w, MCS_ERR_LAYOUT, "NaN lambda");
    w = good;
    w.lambda[1] = 1.0;
    expect_bad_wire(&w, MCS_ERR_LAYOUT, "duplicate lambda");
    w = good;
    w.lambda[0] = 0.25;
    w.lambda[1] = 1.0;
    expect_bad_wire(&w, MCS_ERR_LAYOUT, "transform 0 not the identity");
    w = good;
    w.stats[1] = MCS_STAT_BIT(MCS_STAT_COUNT);
    expect_bad_wire(&w, MCS_ERR_LAYOUT, "unknown statistic bit");
    w = good;
    w.features = 1u << 31;
    expect_bad_wire(&w, MCS_ERR_LAYOUT, "unknown feature bit");
    struct mcs_layout l;
    assert_int_equal(mcs_layout_decode(NULL, &l, NULL), MCS_ERR_MISSING_CONTEXT);
    assert_int_equal(mcs_layout_decode(&good, NULL, NULL), MCS_ERR_MISSING_CONTEXT);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_bytes_per_variant),
        cmocka_unit_test(test_plane_order_mcl),
        cmocka_unit_test(test_transform_order),
        cmocka_unit_test(test_containment),
        cmocka_unit_test(test_invalid_layouts),
        cmocka_unit_test(test_names),
        cmocka_unit_test(test_lambdas_string),
        cmocka_unit_test(test_bytes_f64),
        cmocka_unit_test(test_stat_numbers_pinned),
        cmocka_unit_test(test_wire_round_trip),
        cmocka_unit_test(test_wire_bad),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
