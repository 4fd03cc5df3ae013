/*
 * test_layout_wire_grey: tile results of a grey scene on the wire. A tile whose pixels are all
 * grey travels with channel mask R and channel-0 planes only: it decodes to the RGB records of
 * plain accumulators of the same samples bit for bit, and its accumulator block is smaller by
 * exactly the G and B planes of every statistic. A tile with one coloured pixel travels as RGB
 * and decodes to the same bits too. Channel masks other than RGB (0) and R (1) are refused.
 * The grey frame's bytes are kept in tests/proto/golden/tile_result_grey.bin
 * (`test_layout_wire_grey --write FILE` writes it).
 */
#include "mcs_test.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "mcs_stats.h"
#include "mcs_wire.h"

#define TILE_SIDE      16
#define SPP            4
#define SEED           0x51ed270b27bd5e4bull
#define BUF_MAX        (64u << 20)
#define CHANNEL_AT     40 /* payload offset of the layout's channel byte: rect 16, ids 16, iter 4,
                             layout length 2, ntransforms 1, features 1 */
#define GOLDEN_PATH    "tests/proto/golden/tile_result_grey.bin"
#define GOLDEN_SIDE    2
#define GOLDEN_MAX     (1u << 16)
#define HEADER_SLACK   64 /* bytes besides the accumulator block that may differ */

/* Plain and grey-mode accumulators of the same samples; coloured pixel `coloured` (or none). */
static void make_tiles(const char *layout, uint32_t side, long coloured, struct mcs_stats *plain,
                       struct mcs_stats *grey)
{
    struct mcs_layout l;
    assert_int_equal(mcs_layout_from_name(layout, &l), MCS_OK);
    l.channels = MCS_LAYOUT_CHANNELS_R;
    assert_int_equal(mcs_stats_init(plain, &l, side, side), MCS_OK);
    assert_int_equal(mcs_stats_init(grey, &l, side, side), MCS_OK);
    assert_int_equal(mcs_stats_grey_begin(grey), MCS_OK);
    struct mcs_test_rng r = {SEED};
    for (uint32_t i = 0; i < side * side; i++)
        for (int k = 0; k < SPP; k++) {
            const double g = mcs_test_rng_uniform(&r);
            struct mcs_sample s = {{g, g, g}, mcs_test_rng_uniform(&r),
                                   mcs_test_rng_uniform(&r), {0.5f, 0.5f, 0.5f}, {0, 0, 1},
                                   1.0f};
            s.albedo[0] = (float)mcs_test_rng_uniform(&r);
            if ((long)i == coloured && k == SPP / 2)
                s.rgb[2] = g + 1.0;
            mcs_stats_add(plain, i % side, i / side, &s);
            mcs_stats_add(grey, i % side, i / side, &s);
        }
}

static void encode(const struct mcs_stats *st, bool raw, struct mcs_buf *b)
{
    static struct mcs_msg m;
    memset(&m, 0, sizeof m);
    m.type = MCS_MSG_TILE_RESULT;
    m.u.tile_result.tile = (struct mcs_msg_rect){0, 0, st->width, st->height};
    m.u.tile_result.job_id = 1;
    m.u.tile_result.lease_id = 2;
    m.u.tile_result.raw_blocks = raw;
    m.u.tile_result.stats = *st; /* borrowed: not freed here */
    char err[MCS_ERR_LEN];
    b->len = 0;
    if (mcs_wire_encode(b, 1, 0, &m, err) != MCS_OK)
        fail_msg("encode: %s", err);
}

static mcs_result decode(const struct mcs_buf *b, struct mcs_msg *out)
{
    char err[MCS_ERR_LEN];
    return mcs_wire_decode(MCS_MSG_TILE_RESULT, b->data + MCS_PROTO_HEADER_SIZE,
                           b->len - MCS_PROTO_HEADER_SIZE, out, err);
}

static void assert_decodes_to(const struct mcs_buf *b, const struct mcs_stats *plain)
{
    struct mcs_msg d;
    assert_int_equal(decode(b, &d), MCS_OK);
    const struct mcs_stats *st = &d.u.tile_result.stats;
    const size_t n = (size_t)plain->width * plain->height;
    assert_null(st->grey);
    assert_int_equal(st->layout.channels, MCS_LAYOUT_CHANNELS_RGB);
    assert_memory_equal(st->count, plain->count, n * sizeof *st->count);
    assert_memory_equal(st->acc, plain->acc, n * plain->layout.nplanes * sizeof *st->acc);
    assert_memory_equal(st->rejected, plain->rejected, sizeof st->rejected);
    mcs_msg_free(&d);
}

static void test_grey_tile_round_trip(void **state)
{
    (void)state;
    const char *const names[] = {"noisy", "mcl", "mt5"};
    struct mcs_buf b, full;
    mcs_buf_init(&b, BUF_MAX);
    mcs_buf_init(&full, BUF_MAX);
    for (size_t v = 0; v < sizeof names / sizeof names[0]; v++) {
        struct mcs_stats plain, grey;
        make_tiles(names[v], TILE_SIDE, -1, &plain, &grey);
        encode(&plain, true, &full);
        for (int raw = 1; raw >= 0; raw--) {
            encode(&grey, raw, &b);
            assert_int_equal(b.data[MCS_PROTO_HEADER_SIZE + CHANNEL_AT], MCS_LAYOUT_CHANNELS_R);
            assert_decodes_to(&b, &plain);
        }
        encode(&grey, true, &b);
        const size_t n = (size_t)TILE_SIDE * TILE_SIDE;
        const size_t left_out = n * sizeof(double) *
                                (plain.layout.nplanes -
                                 mcs_layout_planes_on(&plain.layout, MCS_LAYOUT_CHANNELS_R));
        print_message("%s: raw tile %zu bytes as RGB, %zu grey (%.1f%%)\n", names[v], full.len,
                      b.len, 100.0 * (double)b.len / (double)full.len);
        assert_int_equal(full.len - b.len, left_out);
        mcs_stats_fini(&plain);
        mcs_stats_fini(&grey);
    }
    mcs_buf_fini(&b);
    mcs_buf_fini(&full);
}

static void test_coloured_pixel_goes_rgb(void **state)
{
    (void)state;
    struct mcs_stats plain, grey;
    make_tiles("mcl", TILE_SIDE, TILE_SIDE + 3, &plain, &grey);
    assert_false(mcs_stats_all_grey(&grey));
    struct mcs_buf b;
    mcs_buf_init(&b, BUF_MAX);
    encode(&grey, false, &b);
    assert_int_equal(b.data[MCS_PROTO_HEADER_SIZE + CHANNEL_AT], 0);
    assert_decodes_to(&b, &plain);
    mcs_stats_fini(&plain);
    mcs_stats_fini(&grey);
    mcs_buf_fini(&b);
}

static void test_bad_channel_masks(void **state)
{
    (void)state;
    struct mcs_stats plain, grey;
    make_tiles("mcl", GOLDEN_SIDE, -1, &plain, &grey);
    struct mcs_buf b;
    mcs_buf_init(&b, BUF_MAX);
    encode(&plain, true, &b); /* sizes of an RGB tile: only the mask can make it fail */
    const uint8_t bad[] = {0x2, 0x5, 0x7, 0x3, 0xff};
    for (size_t i = 0; i < sizeof bad; i++) {
        b.data[MCS_PROTO_HEADER_SIZE + CHANNEL_AT] = bad[i];
        struct mcs_msg d;
        assert_int_equal(decode(&b, &d), MCS_ERR_PROTO_MALFORMED);
    }
    mcs_stats_fini(&plain);
    mcs_stats_fini(&grey);
    mcs_buf_fini(&b);
}

/* The fixed grey frame: a 2×2 mcl tile, raw blocks (no zstd: bytes independent of its build). */
static void golden_frame(struct mcs_buf *b, struct mcs_stats *plain)
{
    struct mcs_stats grey;
    make_tiles("mcl", GOLDEN_SIDE, -1, plain, &grey);
    encode(&grey, true, b);
    mcs_stats_fini(&grey);
}

static void test_golden_grey_frame(void **state)
{
    (void)state;
    char path[4096];
    snprintf(path, sizeof path, "%.3000s/%s", mcs_test_source_dir(), GOLDEN_PATH);
    FILE *f = fopen(path, "rb");
    if (!f)
        fail_msg("%s missing", path);
    uint8_t *golden = malloc(GOLDEN_MAX);
    assert_non_null(golden);
    const size_t len = fread(golden, 1, GOLDEN_MAX, f);
    fclose(f);
    struct mcs_buf b;
    struct mcs_stats plain;
    mcs_buf_init(&b, BUF_MAX);
    golden_frame(&b, &plain);
    assert_int_equal(b.len, len);
    assert_memory_equal(b.data, golden, len);
    assert_decodes_to(&b, &plain);
    free(golden);
    mcs_stats_fini(&plain);
    mcs_buf_fini(&b);
}

int main(int argc, char **argv)
{
    if (argc == 3 && strcmp(argv[1], "--write") == 0) {
        struct mcs_buf b;
        struct mcs_stats plain;
        mcs_buf_init(&b, BUF_MAX);
        golden_frame(&b, &plain);
        FILE *f = fopen(argv[2], "wb");
        const int ok = f && fwrite(b.data, 1, b.len, f) == b.len && fclose(f) == 0;
        mcs_stats_fini(&plain);
        mcs_buf_fini(&b);
        return ok ? 0 : 1;
    }
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_grey_tile_round_trip),
        cmocka_unit_test(test_coloured_pixel_goes_rgb),
        cmocka_unit_test(test_bad_channel_masks),
        cmocka_unit_test(test_golden_grey_frame),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
