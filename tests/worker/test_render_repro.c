/*
 * test_render_repro: reproducible sampling (issue 3, item 5).
 *
 *  - Philox-4x32-10 matches Random123's known-answer vectors; its floats are uniform (χ² over
 *    bins, in one dimension and in pairs of dimensions, across pixels and sample indices).
 *  - A tile rendered as one sample range equals the same tile rendered as two ranges and
 *    merged: μ, M2, M3, M4, Cx, Cy and the features within 1e-12 of each statistic's natural
 *    magnitude; M1 within the bound documented at block_merge() in lib/mcs_stats.c.
 *  - Two ranges added to the same accumulators in order equal one range bit for bit.
 *  - The same job with the same seed gives the same statistics bit for bit, whatever the
 *    thread count or tile size; a different seed gives different numbers.
 *  - Per-pixel sample ranges (an adaptive lease) give each pixel exactly the bits of its own
 *    range rendered alone; a tile outside the frame is refused.
 * The scene is tests/scenes/caustic (glass, an area light, diffuse interreflection) at 12 × 12.
 */
#include <math.h>

#include "render_test.h"
#include "rng.h"

#define REPRO_RES     12 /* film side, pixels */
#define REPRO_SPP_A   3  /* first range: [0, 3) */
#define REPRO_SPP     8  /* whole range: [0, 8) */
#define REPRO_SEED    7
#define REPRO_REL_TOL 1e-12  /* merge vs one stream, relative to the natural magnitude */
#define REPRO_SLACK   1e-9   /* relative slack on the documented M1 bound */
#define CHI_DRAWS     200000 /* draws of the χ² uniformity tests */
#define CHI_BINS      64     /* bins of the 1-D test */
#define CHI_BINS_2D   16     /* bins per axis of the 2-D test */
/* χ² critical values at p = 1e-4 (Wilson–Hilferty) for 63 and 255 degrees of freedom */
#define CHI_CRIT_63  115.0
#define CHI_CRIT_255 345.0

static void test_philox_known_answers(void **state)
{
    (void)state;
    static const uint32_t ctr[3][4] = {{0, 0, 0, 0},
                                       {0xffffffffu, 0xffffffffu, 0xffffffffu, 0xffffffffu},
                                       {0x243f6a88u, 0x85a308d3u, 0x13198a2eu, 0x03707344u}};
    static const uint32_t key[3][2] = {
        {0, 0}, {0xffffffffu, 0xffffffffu}, {0xa4093822u, 0x299f31d0u}};
    static const uint32_t want[3][4] = {{0x6627e8d5u, 0xe169c58du, 0xbc57ac4cu, 0x9b00dbd8u},
                                        {0x408f276du, 0x41c83b0eu, 0xa20bc7c6u, 0x6d5451fdu},
                                        {0xd16cfe09u, 0x94fdccebu, 0x5001e420u, 0x24126ea1u}};
    for (int i = 0; i < 3; i++) {
        uint32_t out[4];
        rng_philox4x32(ctr[i], key[i], out);
        for (int k = 0; k < 4; k++)
            assert_int_equal(out[k], want[i][k]);
    }
}

static void test_rng_uniform(void **state)
{
    (void)state;
    static double bins[CHI_BINS], bins2[CHI_BINS_2D * CHI_BINS_2D];
    memset(bins, 0, sizeof bins);
    memset(bins2, 0, sizeof bins2);
    for (uint32_t i = 0; i < CHI_DRAWS; i++) {
        /* Walk pixels, samples and dimensions the way the renderer does. */
        struct rng_stream s;
        rng_stream_init(&s, REPRO_SEED, i / 16, i % 16);
        uint32_t dim = i % 29;
        float a = rng_float(&s, dim), b = rng_float(&s, dim + 1);
        assert_true(a >= 0.0f && a < 1.0f);
        bins[(int)(a * CHI_BINS)] += 1.0;
        bins2[(int)(a * CHI_BINS_2D) * CHI_BINS_2D + (int)(b * CHI_BINS_2D)] += 1.0;
    }
    double chi = 0.0, chi2 = 0.0;
    double e1 = (double)CHI_DRAWS / CHI_BINS, e2 = (double)CHI_DRAWS / (CHI_BINS_2D * CHI_BINS_2D);
    for (int k = 0; k < CHI_BINS; k++)
        chi += (bins[k] - e1) * (bins[k] - e1) / e1;
    for (int k = 0; k < CHI_BINS_2D * CHI_BINS_2D; k++)
        chi2 += (bins2[k] - e2) * (bins2[k] - e2) / e2;
    printf("rng uniformity: chi2 = %.1f (63 dof, critical %.0f), pairs chi2 = %.1f (255 dof, "
           "critical %.0f)\n",
           chi, CHI_CRIT_63, chi2, CHI_CRIT_255);
    assert_true(chi < CHI_CRIT_63);
    assert_true(chi2 < CHI_CRIT_255);

    /* Random access: a dimension's value does not depend on what was drawn before. */
    struct rng_stream s1, s2;
    rng_stream_init(&s1, REPRO_SEED, 5, 3);
    rng_stream_init(&s2, REPRO_SEED, 5, 3);
    float late = rng_float(&s1, 37);
    for (uint32_t d = 0; d < 37; d++)
        (void)rng_float(&s2, d);
    assert_true(rng_float(&s2, 37) == late);
}

/* Natural magnitude of a transform's statistics at one pixel: n·(σ + |μ|)^r for M_r. */
static double repro_scale(double n, double mean, double m2, int power)
{
    double s = sqrt(fmax(m2, 0.0) / fmax(n, 1.0)) + fabs(mean);
    return n * pow(s, power) + 1e-300;
}

static void repro_compare_pixel(const struct mcs_stats *one, const struct mcs_stats *merged,
                                uint32_t x, uint32_t y, uint32_t *m1_checked)
{
    const struct mcs_layout *l = &one->layout;
    const double *a = mcs_stats_record(one, x, y), *b = mcs_stats_record(merged, x, y);
    double n = (double)one->count[(size_t)y * one->width + x];
    assert_int_equal(one->count[(size_t)y * one->width + x],
                     merged->count[(size_t)y * merged->width + x]);
    static const int power[MCS_STAT_COUNT] = {1, 2, 3, 4, 1, 1, 1};
    for (uint32_t k = 0; k < l->ntransforms; k++) {
        for (int c = 0; c < MCS_CHANNELS; c++) {
            double mean = a[l->plane[k][MCS_STAT_MEAN] + c];
            double m2 = l->plane[k][MCS_STAT_M2] == MCS_LAYOUT_NO_PLANE
                            ? 0.0
                            : a[l->plane[k][MCS_STAT_M2] + c];
            for (int s = 0; s < MCS_STAT_COUNT; s++) {
                uint32_t p = l->plane[k][s];
                if (p == MCS_LAYOUT_NO_PLANE || s == MCS_STAT_M1)
                    continue;
                double tol = REPRO_REL_TOL * repro_scale(n, mean, m2, power[s]);
                if (s == MCS_STAT_MEAN)
                    tol /= n;
                mcs_assert_close(b[p + c], a[p + c], 1.0, tol, mcs_stat_exr_name(s));
            }
            (*m1_checked)++;
        }
    }
    const uint32_t feat[2] = {l->plane_albedo, l->plane_normal};
    for (int f = 0; f < 2; f++)
        for (uint32_t c = 0; feat[f] != MCS_LAYOUT_NO_PLANE && c < 3; c++)
            mcs_assert_close(b[feat[f] + c], a[feat[f] + c], REPRO_REL_TOL,
                             fabs(a[feat[f] + c]) + 1e-300, "feature");
}

/*
 * M1 against the bound of lib/mcs_stats.c: with SAD_X = Σ|x − x̄_X| computed from the samples
 * themselves, |M1_AB − SAD_AB| ≤ |M1_A − SAD_A| + |M1_B − SAD_B| + (2·nab + sqrt(nab))·|δ|.
 */
static double repro_sad(const double *x, uint32_t n)
{
    double mean = 0.0, sad = 0.0;
    for (uint32_t i = 0; i < n; i++)
        mean += x[i];
    mean /= n;
    for (uint32_t i = 0; i < n; i++)
        sad += fabs(x[i] - mean);
    return sad;
}

static void repro_check_m1(struct render_test_job *j, const struct mcs_stats *sa,
                           const struct mcs_stats *sb, const struct mcs_stats *merged, uint32_t x,
                           uint32_t y)
{
    const struct mcs_layout *l = &j->layout;
    uint32_t pm1 = l->plane[0][MCS_STAT_M1], pmu = l->plane[0][MCS_STAT_MEAN];
    if (pm1 == MCS_LAYOUT_NO_PLANE)
        return;
    /* The individual samples of transform 0 (λ = 1), one render per sample index. */
    double xs[MCS_CHANNELS][REPRO_SPP];
    for (uint32_t k = 0; k < REPRO_SPP; k++) {
        struct mcs_stats one;
        assert_int_equal(mcs_stats_init(&one, l, 1, 1), MCS_OK);
        struct render_range r = {.first = k, .count = 1};
        assert_int_equal(render_tile(&j->rs.job, x, y, &r, &one, NULL), MCS_OK);
        for (int c = 0; c < MCS_CHANNELS; c++)
            xs[c][k] = mcs_stats_record(&one, 0, 0)[pmu + c];
        mcs_stats_fini(&one);
    }
    double na = REPRO_SPP_A, nb = REPRO_SPP - REPRO_SPP_A, nab = na * nb / (na + nb);
    for (int c = 0; c < MCS_CHANNELS; c++) {
        const double *ra = mcs_stats_record(sa, x, y), *rb = mcs_stats_record(sb, x, y);
        double delta = rb[pmu + c] - ra[pmu + c];
        double dev_a = fabs(ra[pm1 + c] - repro_sad(xs[c], REPRO_SPP_A));
        double dev_b = fabs(rb[pm1 + c] - repro_sad(xs[c] + REPRO_SPP_A, REPRO_SPP - REPRO_SPP_A));
        double bound = dev_a + dev_b + (2.0 * nab + sqrt(nab)) * fabs(delta);
        double sad = repro_sad(xs[c], REPRO_SPP);
        double m1 = mcs_stats_record(merged, x, y)[pm1 + c];
        assert_true(fabs(m1 - sad) <= bound * (1.0 + REPRO_SLACK) + REPRO_SLACK * sad + 1e-300);
    }
}

static void repro_tile(struct render_test_job *j, uint32_t first, uint32_t count,
                       struct mcs_stats *st)
{
    assert_int_equal(mcs_stats_init(st, &j->layout, REPRO_RES, REPRO_RES), MCS_OK);
    struct render_range r = {.first = first, .count = count};
    assert_int_equal(render_tile(&j->rs.job, 0, 0, &r, st, NULL), MCS_OK);
}

static void test_split_equals_one_range(void **state)
{
    (void)state;
    struct render_test_job j;
    render_test_open(&j, "caustic/scene.pbrt", REPRO_RES, REPRO_RES, -1, REPRO_SEED, "mcl");
    struct mcs_stats one, a, b, seq;
    repro_tile(&j, 0, REPRO_SPP, &one);
    repro_tile(&j, 0, REPRO_SPP_A, &a);
    repro_tile(&j, REPRO_SPP_A, REPRO_SPP - REPRO_SPP_A, &b);

    /* Sequential: [0, 3) then [3, 8) into the same accumulators is one stream, bit for bit. */
    repro_tile(&j, 0, REPRO_SPP_A, &seq);
    struct render_range rest = {.first = REPRO_SPP_A, .count = REPRO_SPP - REPRO_SPP_A};
    assert_int_equal(render_tile(&j.rs.job, 0, 0, &rest, &seq, NULL), MCS_OK);
    size_t nacc = (size_t)REPRO_RES * REPRO_RES * j.layout.nplanes;
    assert_memory_equal(seq.acc, one.acc, nacc * sizeof(double));

    struct mcs_stats merged;
    assert_int_equal(mcs_stats_init(&merged, &j.layout, REPRO_RES, REPRO_RES), MCS_OK);
    assert_int_equal(mcs_stats_merge(&merged, 0, 0, &a), MCS_OK);
    assert_int_equal(mcs_stats_merge(&merged, 0, 0, &b), MCS_OK);
    uint32_t checked = 0;
    for (uint32_t y = 0; y < REPRO_RES; y++)
        for (uint32_t x = 0; x < REPRO_RES; x++)
            repro_compare_pixel(&one, &merged, x, y, &checked);
    /* M1 on a few pixels (each needs REPRO_SPP one-sample renders) */
    for (uint32_t y = 0; y < REPRO_RES; y += 5)
        for (uint32_t x = 0; x < REPRO_RES; x += 5)
            repro_check_m1(&j, &a, &b, &merged, x, y);
    printf("split [0,%d)+[%d,%d) vs one range: %u pixel-channel-transforms within %.0e\n",
           REPRO_SPP_A, REPRO_SPP_A, REPRO_SPP, (unsigned)checked, REPRO_REL_TOL);
    mcs_stats_fini(&one);
    mcs_stats_fini(&a);
    mcs_stats_fini(&b);
    mcs_stats_fini(&seq);
    mcs_stats_fini(&merged);
    render_test_close(&j);
}

static void test_same_seed_same_bits(void **state)
{
    (void)state;
    struct render_test_job j;
    render_test_open(&j, "caustic/scene.pbrt", 2 * REPRO_RES + 3, REPRO_RES + 5, -1, REPRO_SEED,
                     "mcl");
    struct mcs_stats s1, s2, s3;
    render_test_frame(&j, 0, REPRO_SPP, 1, 8, &s1, NULL);
    render_test_frame(&j, 0, REPRO_SPP, 2, 5, &s2, NULL);
    render_test_frame(&j, 0, REPRO_SPP, 3, 64, &s3, NULL);
    size_t nacc = (size_t)s1.width * s1.height * j.layout.nplanes;
    assert_memory_equal(s1.acc, s2.acc, nacc * sizeof(double));
    assert_memory_equal(s1.acc, s3.acc, nacc * sizeof(double));
    assert_memory_equal(s1.count, s2.count, (size_t)s1.width * s1.height * sizeof(uint64_t));
    assert_memory_equal(s1.rejected, s3.rejected, sizeof s1.rejected);
    mcs_stats_fini(&s2);
    mcs_stats_fini(&s3);
    render_test_close(&j);

    /* A different seed changes the numbers. */
    render_test_open(&j, "caustic/scene.pbrt", 2 * REPRO_RES + 3, REPRO_RES + 5, -1, REPRO_SEED + 1,
                     "mcl");
    render_test_frame(&j, 0, REPRO_SPP, 2, 8, &s2, NULL);
    assert_true(memcmp(s1.acc, s2.acc, nacc * sizeof(double)) != 0);
    mcs_stats_fini(&s1);
    mcs_stats_fini(&s2);
    render_test_close(&j);
}

/* Per-pixel ranges (an adaptive lease): pixel i renders [i % 3, i % 3 + 1 + i % 5). */
static void test_per_pixel_ranges(void **state)
{
    (void)state;
    struct render_test_job j;
    render_test_open(&j, "caustic/scene.pbrt", REPRO_RES, REPRO_RES, -1, REPRO_SEED, "mcl");
    uint32_t first[REPRO_RES * REPRO_RES], count[REPRO_RES * REPRO_RES];
    for (uint32_t i = 0; i < REPRO_RES * REPRO_RES; i++) {
        first[i] = i % 3;
        count[i] = 1 + i % 5;
    }
    struct mcs_stats st;
    assert_int_equal(mcs_stats_init(&st, &j.layout, REPRO_RES, REPRO_RES), MCS_OK);
    struct render_range r = {.first_px = first, .count_px = count};
    assert_int_equal(render_tile(&j.rs.job, 0, 0, &r, &st, NULL), MCS_OK);
    for (uint32_t i = 0; i < REPRO_RES * REPRO_RES; i++) {
        assert_int_equal(st.count[i], count[i]);
        /* the same pixel rendered alone with its uniform range gives the same bits */
        struct mcs_stats one;
        assert_int_equal(mcs_stats_init(&one, &j.layout, 1, 1), MCS_OK);
        struct render_range u = {.first = first[i], .count = count[i]};
        assert_int_equal(render_tile(&j.rs.job, i % REPRO_RES, i / REPRO_RES, &u, &one, NULL),
                         MCS_OK);
        assert_memory_equal(one.acc, mcs_stats_record(&st, i % REPRO_RES, i / REPRO_RES),
                            j.layout.nplanes * sizeof(double));
        mcs_stats_fini(&one);
    }
    /* a tile leaving the frame is refused */
    struct render_range u = {.first = 0, .count = 1};
    assert_int_equal(render_tile(&j.rs.job, 1, 0, &u, &st, NULL), MCS_ERR_INVALID_ARGUMENT);
    mcs_stats_fini(&st);
    render_test_close(&j);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_philox_known_answers),   cmocka_unit_test(test_rng_uniform),
        cmocka_unit_test(test_split_equals_one_range), cmocka_unit_test(test_same_seed_same_bits),
        cmocka_unit_test(test_per_pixel_ranges),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
