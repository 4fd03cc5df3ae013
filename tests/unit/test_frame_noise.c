/*
 * test_frame_noise: mcs_frame_from_stats_noise makes the frame mcs_frame_from_stats makes, bit
 * for bit, and a noise estimate bit-identical to a separate loop over mcs_stats_moments in
 * pixel order (the daemon's relMSE estimate before it was fused into finalize): for RGB and
 * grey-mode accumulators with empty, one-sample and many-sample pixels; and its argument errors.
 */
#include "mcs_test.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "mcs_frame.h"

#define W       5
#define H       4
#define SPP_MAX 40
#define EPS     0.01 /* the daemon's μ² + 0.01 */
#define EMPTY_I 0u   /* pixel without samples */
#define ONE_I   1u   /* pixel with one sample */
#define GREY_I  2u   /* pixel that stays grey in grey mode */

static struct mcs_layout layout_of(const char *name)
{
    struct mcs_layout l;
    assert_int_equal(mcs_layout_from_name(name, &l), MCS_OK);
    assert_int_equal(mcs_layout_finish(&l, NULL), MCS_OK);
    return l;
}

static int pixel_spp(uint32_t i)
{
    if (i == EMPTY_I)
        return 0;
    if (i == ONE_I)
        return 1;
    return 2 + (int)(i * 7 % (SPP_MAX - 2));
}

/* Heavy-tailed samples with zeros; in grey mode every pixel but GREY_I gets colour. */
static void fill(struct mcs_stats *st, bool grey)
{
    unsigned short seed[3] = {2, 7, 1};
    for (uint32_t i = 0; i < W * H; i++)
        for (int k = 0; k < pixel_spp(i); k++) {
            struct mcs_sample s = {.u = erand48(seed), .v = erand48(seed)};
            const double v = erand48(seed) < 0.1 ? 0.0 : -log(1.0 - erand48(seed));
            for (int c = 0; c < MCS_CHANNELS; c++)
                s.rgb[c] = grey && i == GREY_I ? v : v * (1.0 + c * erand48(seed));
            mcs_stats_add(st, i % W, i / W, &s);
        }
}

/* The reference: the estimate as its own pass over the accumulators. */
static double noise_reference(const struct mcs_stats *st)
{
    long double sum = 0;
    for (uint32_t y = 0; y < st->height; y++)
        for (uint32_t x = 0; x < st->width; x++) {
            uint64_t n = st->count[(size_t)y * st->width + x];
            for (uint32_t c = 0; c < MCS_CHANNELS && n > 0; c++) {
                struct mcs_moments m;
                mcs_stats_moments(st, x, y, 0, c, &m);
                sum += m.var / ((double)n * (m.mean * m.mean + EPS));
            }
        }
    return (double)(sum / ((long double)st->width * st->height * MCS_CHANNELS));
}

static void assert_same_plane(const float *a, const float *b, size_t count)
{
    assert_true((a == NULL) == (b == NULL));
    if (a)
        assert_memory_equal(a, b, count * sizeof *a);
}

static void assert_same_frame(const struct mcs_frame *a, const struct mcs_frame *b)
{
    const size_t px = (size_t)a->width * a->height;
    assert_true(a->scale == b->scale);
    assert_memory_equal(a->n, b->n, px * sizeof *a->n);
    assert_memory_equal(a->rejected, b->rejected, sizeof a->rejected);
    assert_same_plane(a->rgb, b->rgb, px * MCS_CHANNELS);
    for (uint32_t k = 0; k < MCS_LAYOUT_MAX_TRANSFORMS; k++)
        for (int s = 0; s < MCS_STAT_COUNT; s++)
            assert_same_plane(a->plane[k][s], b->plane[k][s], px * MCS_CHANNELS);
    assert_same_plane(a->albedo, b->albedo, px * MCS_CHANNELS);
    assert_same_plane(a->normal, b->normal, px * MCS_CHANNELS);
    assert_same_plane(a->depth, b->depth, px);
}

static void check_layout(const char *name, bool grey)
{
    const struct mcs_layout l = layout_of(name);
    struct mcs_stats st;
    assert_int_equal(mcs_stats_init(&st, &l, W, H), MCS_OK);
    if (grey)
        assert_int_equal(mcs_stats_grey_begin(&st), MCS_OK);
    fill(&st, grey);
    const double scale = mcs_frame_choose_scale(&st);
    struct mcs_frame plain, fused;
    assert_int_equal(mcs_frame_init(&plain, &l, W, H), MCS_OK);
    assert_int_equal(mcs_frame_init(&fused, &l, W, H), MCS_OK);
    assert_int_equal(mcs_frame_from_stats(&st, scale, &plain), MCS_OK);
    double noise = -1.0;
    assert_int_equal(mcs_frame_from_stats_noise(&st, scale, EPS, &fused, &noise), MCS_OK);
    const double ref = noise_reference(&st);
    assert_true(l.plane[0][MCS_STAT_M2] == MCS_LAYOUT_NO_PLANE ? ref == 0.0 : ref > 0.0);
    assert_memory_equal(&noise, &ref, sizeof noise); /* the same bits, not just close */
    assert_same_frame(&plain, &fused);
    /* Finalizing into a frame that already holds values overwrites every one of them. */
    assert_int_equal(mcs_frame_from_stats_noise(&st, scale, EPS, &fused, &noise), MCS_OK);
    assert_memory_equal(&noise, &ref, sizeof noise);
    assert_same_frame(&plain, &fused);
    mcs_frame_fini(&plain);
    mcs_frame_fini(&fused);
    mcs_stats_fini(&st);
}

static void test_rgb_layouts(void **state)
{
    (void)state;
    static const char *const names[] = {"noisy", "m", "mc", "mcl", "statmc", "mt5"};
    for (size_t i = 0; i < sizeof names / sizeof names[0]; i++)
        check_layout(names[i], false);
}

static void test_grey_mode(void **state)
{
    (void)state;
    check_layout("mcl", true);
}

static void test_errors(void **state)
{
    (void)state;
    const struct mcs_layout l = layout_of("m");
    struct mcs_stats st;
    struct mcs_frame f, small;
    assert_int_equal(mcs_stats_init(&st, &l, W, H), MCS_OK);
    fill(&st, false);
    assert_int_equal(mcs_frame_init(&f, &l, W, H), MCS_OK);
    assert_int_equal(mcs_frame_init(&small, &l, W - 1, H), MCS_OK);
    double noise = -1.0;
    assert_int_equal(mcs_frame_from_stats_noise(&st, 1.0, EPS, &f, NULL),
                     MCS_ERR_MISSING_CONTEXT);
    assert_int_equal(mcs_frame_from_stats_noise(NULL, 1.0, EPS, &f, &noise),
                     MCS_ERR_MISSING_CONTEXT);
    assert_int_equal(mcs_frame_from_stats_noise(&st, 1.0, EPS, &small, &noise), MCS_ERR_MISMATCH);
    assert_int_equal(mcs_frame_from_stats_noise(&st, NAN, EPS, &f, &noise),
                     MCS_ERR_INVALID_ARGUMENT);
    assert_true(noise == -1.0); /* set only on success */
    mcs_frame_fini(&f);
    mcs_frame_fini(&small);
    mcs_stats_fini(&st);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_rgb_layouts),
        cmocka_unit_test(test_grey_mode),
        cmocka_unit_test(test_errors),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
