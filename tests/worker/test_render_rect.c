/*
 * test_render_rect: the threaded rectangle renderer (render_rect), the networked worker's entry.
 *
 *  - A rectangle inside the frame with per-pixel ranges (counts from 0 to thousands, first
 *    indices that differ per pixel) gives the same bits for 1, 2 and 3 threads and sub-tile
 *    sizes 1, 4, 5, 7 and 64, and equals render_tile of the same ranges on one thread.
 *  - Arrays with a row stride wider than the rectangle give the same bits as packed arrays.
 *  - Counts, rejected counters and samples match the ranges.
 *  - Refused before anything is rendered (out left all zero): a range whose last pixel would
 *    index a sample beyond 32 bits (render_rect and render_tile), a rectangle leaving the
 *    frame, an output of the wrong size, and a frame whose sub-tile count needs more than 32 bits
 *    (it used to wrap to 0 tiles and render nothing with success).
 *  - render_frame equals render_rect over the whole frame with a uniform range.
 * The scene is tests/scenes/caustic at 23 × 17.
 */
#include <math.h>

#include "render_test.h"

#define RECT_FRAME_W     23 /* film, pixels */
#define RECT_FRAME_H     17
#define RECT_X0          5 /* the rectangle inside the film */
#define RECT_Y0          3
#define RECT_W           13
#define RECT_H           11
#define RECT_NPX         (RECT_W * RECT_H)
#define RECT_SEED        11
#define RECT_HEAVY       1500       /* samples of the few heavy pixels */
#define RECT_HEAVY_EVERY 47         /* every 47th pixel is heavy */
#define RECT_LIGHT_MOD   7          /* the others get i % 7 samples: 0 … 6 */
#define RECT_FIRST_MOD   5          /* first index i % 5 */
#define RECT_STRIDE_PAD  4          /* extra elements per row of the strided arrays */
#define RECT_HUGE_SIDE   (1u << 20) /* film side whose 1-pixel sub-tile count needs 40 bits */
#define RECT_FRAME_SPP   3

static uint32_t rect_first[RECT_NPX], rect_count[RECT_NPX];

static void rect_ranges(void)
{
    for (uint32_t i = 0; i < RECT_NPX; i++) {
        rect_first[i] = i % RECT_FIRST_MOD;
        rect_count[i] = i % RECT_HEAVY_EVERY == 1 ? RECT_HEAVY : i % RECT_LIGHT_MOD;
    }
}

static void rect_render(struct render_test_job *j, const struct render_range *r, uint32_t threads,
                        uint32_t tile, struct mcs_stats *st, struct render_counters *cnt)
{
    assert_int_equal(mcs_stats_init(st, &j->layout, RECT_W, RECT_H), MCS_OK);
    struct render_options o = {.threads = threads, .tile_size = tile};
    assert_int_equal(render_rect(&j->rs.job, RECT_X0, RECT_Y0, RECT_W, RECT_H, r, &o, st, cnt),
                     MCS_OK);
}

static void rect_assert_same(const struct mcs_stats *a, const struct mcs_stats *b)
{
    size_t npx = (size_t)a->width * a->height;
    assert_int_equal(a->width, b->width);
    assert_int_equal(a->height, b->height);
    assert_memory_equal(a->acc, b->acc, npx * a->layout.nplanes * sizeof(double));
    assert_memory_equal(a->count, b->count, npx * sizeof(uint64_t));
    assert_memory_equal(a->rejected, b->rejected, sizeof a->rejected);
}

static bool rect_all_zero(const struct mcs_stats *st)
{
    size_t npx = (size_t)st->width * st->height;
    for (size_t i = 0; i < npx; i++)
        if (st->count[i] != 0)
            return false;
    for (size_t i = 0; i < npx * st->layout.nplanes; i++)
        if (st->acc[i] != 0.0)
            return false;
    return st->rejected[MCS_REJECT_NONFINITE] == 0 && st->rejected[MCS_REJECT_NEGATIVE] == 0;
}

static void test_rect_bits_any_threads_and_tiles(void **state)
{
    (void)state;
    struct render_test_job j;
    render_test_open(&j, "caustic/scene.pbrt", RECT_FRAME_W, RECT_FRAME_H, -1, RECT_SEED, "mcl");
    rect_ranges();
    struct render_range r = {.first_px = rect_first, .count_px = rect_count};

    /* The reference: one render_tile on this thread. */
    struct mcs_stats ref;
    assert_int_equal(mcs_stats_init(&ref, &j.layout, RECT_W, RECT_H), MCS_OK);
    assert_int_equal(render_tile(&j.rs.job, RECT_X0, RECT_Y0, &r, &ref, NULL), MCS_OK);
    uint64_t want = 0;
    for (uint32_t i = 0; i < RECT_NPX; i++) {
        assert_int_equal(ref.count[i], rect_count[i]);
        want += rect_count[i];
    }

    static const uint32_t threads[] = {1, 2, 3};
    static const uint32_t tiles[] = {1, 4, 5, 7, 64};
    for (size_t t = 0; t < sizeof threads / sizeof *threads; t++) {
        for (size_t s = 0; s < sizeof tiles / sizeof *tiles; s++) {
            struct mcs_stats st;
            struct render_counters cnt = {0};
            rect_render(&j, &r, threads[t], tiles[s], &st, &cnt);
            rect_assert_same(&ref, &st);
            assert_int_equal(cnt.samples, want);
            mcs_stats_fini(&st);
        }
    }

    /* Arrays with a wider row stride: the same bits. */
    static uint32_t first_s[RECT_H * (RECT_W + RECT_STRIDE_PAD)];
    static uint32_t count_s[RECT_H * (RECT_W + RECT_STRIDE_PAD)];
    for (uint32_t y = 0; y < RECT_H; y++)
        for (uint32_t x = 0; x < RECT_W; x++) {
            first_s[y * (RECT_W + RECT_STRIDE_PAD) + x] = rect_first[y * RECT_W + x];
            count_s[y * (RECT_W + RECT_STRIDE_PAD) + x] = rect_count[y * RECT_W + x];
        }
    struct render_range rs = {
        .first_px = first_s, .count_px = count_s, .stride = RECT_W + RECT_STRIDE_PAD};
    struct mcs_stats st;
    rect_render(&j, &rs, 2, 5, &st, NULL);
    rect_assert_same(&ref, &st);
    mcs_stats_fini(&st);
    printf("render_rect %ux%u at (%u,%u), %llu samples (0 to %u per pixel): identical for 1-3 "
           "threads and sub-tiles 1, 4, 5, 7, 64\n",
           RECT_W, RECT_H, RECT_X0, RECT_Y0, (unsigned long long)want, RECT_HEAVY);
    mcs_stats_fini(&ref);
    render_test_close(&j);
}

static void test_rect_refuses_before_rendering(void **state)
{
    (void)state;
    struct render_test_job j;
    render_test_open(&j, "caustic/scene.pbrt", RECT_FRAME_W, RECT_FRAME_H, -1, RECT_SEED, "mcl");
    rect_ranges();
    /* The last pixel's range would pass 2³²: nothing at all is rendered. */
    rect_first[RECT_NPX - 1] = UINT32_MAX;
    rect_count[RECT_NPX - 1] = 2;
    struct render_range r = {.first_px = rect_first, .count_px = rect_count};
    struct render_options o = {.threads = 2, .tile_size = 4};
    struct mcs_stats st;
    assert_int_equal(mcs_stats_init(&st, &j.layout, RECT_W, RECT_H), MCS_OK);
    assert_int_equal(render_rect(&j.rs.job, RECT_X0, RECT_Y0, RECT_W, RECT_H, &r, &o, &st, NULL),
                     MCS_ERR_INVALID_ARGUMENT);
    assert_true(rect_all_zero(&st));
    assert_int_equal(render_tile(&j.rs.job, RECT_X0, RECT_Y0, &r, &st, NULL),
                     MCS_ERR_INVALID_ARGUMENT);
    assert_true(rect_all_zero(&st));

    /* A rectangle leaving the frame, an output of another size, a short stride. */
    rect_ranges();
    assert_int_equal(render_rect(&j.rs.job, RECT_FRAME_W - RECT_W + 1, RECT_Y0, RECT_W, RECT_H, &r,
                                 &o, &st, NULL),
                     MCS_ERR_INVALID_ARGUMENT);
    assert_int_equal(
        render_rect(&j.rs.job, RECT_X0, RECT_Y0, RECT_W - 1, RECT_H, &r, &o, &st, NULL),
        MCS_ERR_INVALID_ARGUMENT);
    struct render_range short_stride = r;
    short_stride.stride = RECT_W - 1;
    assert_int_equal(
        render_rect(&j.rs.job, RECT_X0, RECT_Y0, RECT_W, RECT_H, &short_stride, &o, &st, NULL),
        MCS_ERR_INVALID_ARGUMENT);
    assert_true(rect_all_zero(&st));
    mcs_stats_fini(&st);

    /*
     * A film of 2²⁰ × 2²⁰ pixels in sub-tiles of 1 pixel: 2⁴⁰ sub-tiles, refused (a 32-bit count
     * wraps to 0 and renders nothing with success). Refused before the output is touched, so
     * an output that only claims the size (no accumulators) is enough.
     */
    struct render_job huge = j.rs.job;
    huge.camera.width = huge.camera.height = RECT_HUGE_SIDE;
    struct mcs_stats claim = {
        .layout = j.layout, .width = RECT_HUGE_SIDE, .height = RECT_HUGE_SIDE};
    struct render_options one = {.threads = 1, .tile_size = 1};
    assert_int_equal(render_frame(&huge, 0, 1, &one, &claim, NULL), MCS_ERR_INVALID_ARGUMENT);
    render_test_close(&j);
}

static void test_frame_is_whole_rect(void **state)
{
    (void)state;
    struct render_test_job j;
    render_test_open(&j, "caustic/scene.pbrt", RECT_FRAME_W, RECT_FRAME_H, -1, RECT_SEED, "mcl");
    struct mcs_stats frame, rect;
    render_test_frame(&j, 0, RECT_FRAME_SPP, 2, 5, &frame, NULL);
    assert_int_equal(mcs_stats_init(&rect, &j.layout, RECT_FRAME_W, RECT_FRAME_H), MCS_OK);
    struct render_range u = {.first = 0, .count = RECT_FRAME_SPP};
    struct render_options o = {.threads = 3, .tile_size = 7};
    assert_int_equal(render_rect(&j.rs.job, 0, 0, RECT_FRAME_W, RECT_FRAME_H, &u, &o, &rect, NULL),
                     MCS_OK);
    rect_assert_same(&frame, &rect);
    mcs_stats_fini(&frame);
    mcs_stats_fini(&rect);
    render_test_close(&j);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_rect_bits_any_threads_and_tiles),
        cmocka_unit_test(test_rect_refuses_before_rendering),
        cmocka_unit_test(test_frame_is_whole_rect),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
