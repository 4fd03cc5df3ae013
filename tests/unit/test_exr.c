/*
 * test_exr: lib/mcs_exr round trips and robustness.
 *
 * Bit-exact round trips of float32, uint32 and half channels for every lossless compression,
 * scanline and tiled (odd sizes, so edge tiles and short last chunks occur); attributes;
 * name-sorted channel storage; the RGB convenience reader (planar, interleaved, grey, RGBA);
 * the caps; and damaged input: truncation at many offsets, garbage, bad magic, an empty file,
 * a missing file, flipped bytes. Damaged input must give a typed error, never a crash or a
 * leak (the ASan build runs this too). Files live in a fresh directory under $TMPDIR.
 */
#include "mcs_test.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "mcs_exr.h"

#define TEST_W           37 /* odd sizes: partial tiles and a short last ZIP chunk */
#define TEST_H           23
#define TEST_TILE        16      /* pixels */
#define HALF_MANTISSA    1024.0f /* 2^10: k / 1024 is exact in half for |k| < 2048 */
#define HALF_STEPS       2047
#define PATH_BYTES       4096
#define TRUNCATION_STEPS 97 /* offsets tried between 0 and the file size */
#define FLIP_TRIALS      200
#define RNG_SEED         0x9e3779b97f4a7c15ull

static struct mcs_test_rng rng = {RNG_SEED};

/* Random finite float bit patterns of every exponent, signs and denormals included. */
static void fill_float(float *p, size_t n)
{
    for (size_t i = 0; i < n; i++) {
        uint32_t bits = mcs_test_rng_u32(&rng);
        if (((bits >> 23) & 0xffu) == 0xffu)
            bits &= ~(1u << 30); /* keep it finite */
        memcpy(&p[i], &bits, sizeof bits);
    }
}

static void fill_half_exact(float *p, size_t n)
{
    for (size_t i = 0; i < n; i++)
        p[i] = (float)((int32_t)(mcs_test_rng_u32(&rng) % (2 * HALF_STEPS + 1)) - HALF_STEPS) /
               HALF_MANTISSA;
}

static void fill_uint(uint32_t *p, size_t n)
{
    for (size_t i = 0; i < n; i++)
        p[i] = mcs_test_rng_u32(&rng);
}

/* An image with one channel of each type; data owned by the image. */
static void make_image(struct mcs_exr_image *img, uint32_t w, uint32_t h)
{
    struct mcs_exr_channel *ch;
    const size_t n = (size_t)w * h;
    assert_int_equal(mcs_exr_image_init(img, w, h, NULL), MCS_OK);
    assert_int_equal(mcs_exr_image_add_channel(img, "f", MCS_EXR_FLOAT, NULL, &ch, NULL), MCS_OK);
    fill_float(ch->data, n);
    assert_int_equal(mcs_exr_image_add_channel(img, "h", MCS_EXR_HALF, NULL, &ch, NULL), MCS_OK);
    fill_half_exact(ch->data, n);
    assert_int_equal(mcs_exr_image_add_channel(img, "u", MCS_EXR_UINT, NULL, &ch, NULL), MCS_OK);
    fill_uint(ch->data, n);
}

static void assert_same_pixels(const struct mcs_exr_image *a, const struct mcs_exr_image *b)
{
    assert_int_equal(a->width, b->width);
    assert_int_equal(a->height, b->height);
    assert_int_equal(a->nchannels, b->nchannels);
    for (uint32_t i = 0; i < a->nchannels; i++) {
        const struct mcs_exr_channel *ca = &a->channels[i];
        const struct mcs_exr_channel *cb = mcs_exr_image_find(b, ca->name);
        assert_non_null(cb);
        assert_int_equal(ca->type, cb->type);
        assert_memory_equal(ca->data, cb->data, (size_t)a->width * a->height * sizeof(float));
    }
}

static void roundtrip(const struct mcs_exr_write_opts *opts)
{
    struct mcs_exr_image img, back;
    char err[MCS_ERR_LEN] = "";
    make_image(&img, TEST_W, TEST_H);
    const char *path = mcs_test_tmp_path("rt.exr");
    assert_int_equal(mcs_exr_write(path, &img, opts, err), MCS_OK);
    mcs_result r = mcs_exr_read(path, NULL, &back, err);
    if (r != MCS_OK)
        fail_msg("%s: %s", opts ? mcs_exr_compression_name(opts->compression) : "default", err);
    assert_same_pixels(&img, &back);
    mcs_exr_image_fini(&back);
    mcs_exr_image_fini(&img);
}

static void test_roundtrip_lossless(void **state)
{
    (void)state;
    static const enum mcs_exr_compression lossless[] = {
        MCS_EXR_COMPRESSION_ZIP, MCS_EXR_COMPRESSION_NONE, MCS_EXR_COMPRESSION_RLE,
        MCS_EXR_COMPRESSION_ZIPS, MCS_EXR_COMPRESSION_PIZ};
    for (size_t i = 0; i < sizeof lossless / sizeof lossless[0]; i++) {
        struct mcs_exr_write_opts scan = {.compression = lossless[i]};
        struct mcs_exr_write_opts tiled = {.compression = lossless[i], .tile_size = TEST_TILE};
        roundtrip(&scan);
        roundtrip(&tiled);
    }
    roundtrip(NULL);
}

static uint8_t *slurp(const char *path, size_t *size)
{
    uint8_t *data = (uint8_t *)mcs_test_read_file_len(path, size);
    assert_true(*size > 0);
    return data;
}

static void spit(const char *path, const uint8_t *buf, size_t size)
{
    FILE *f = fopen(path, "wb");
    assert_non_null(f);
    assert_int_equal(fwrite(buf, 1, size, f), size);
    fclose(f);
}

/* Chunk-parallel writing: the file's bytes do not depend on the thread count. */
static void test_threads_same_bytes(void **state)
{
    (void)state;
    static const enum mcs_exr_compression comps[] = {MCS_EXR_COMPRESSION_ZIPS,
                                                     MCS_EXR_COMPRESSION_NONE};
    struct mcs_exr_image img;
    char err[MCS_ERR_LEN];
    make_image(&img, TEST_W, TEST_H);
    for (size_t i = 0; i < sizeof comps / sizeof comps[0]; i++) {
        const struct mcs_exr_write_opts one = {.compression = comps[i], .threads = 1};
        const struct mcs_exr_write_opts many = {.compression = comps[i], .threads = 5};
        size_t n1, n5;
        assert_int_equal(mcs_exr_write(mcs_test_tmp_path("t1.exr"), &img, &one, err), MCS_OK);
        assert_int_equal(mcs_exr_write(mcs_test_tmp_path("t5.exr"), &img, &many, err), MCS_OK);
        uint8_t *b1 = slurp(mcs_test_tmp_path("t1.exr"), &n1),
                *b5 = slurp(mcs_test_tmp_path("t5.exr"), &n5);
        assert_int_equal(n1, n5);
        assert_memory_equal(b1, b5, n1);
        free(b1);
        free(b5);
        /* Decoding on several threads gives the same pixels. */
        const struct mcs_exr_limits lim = {.max_threads = 3};
        struct mcs_exr_image back;
        assert_int_equal(mcs_exr_read(mcs_test_tmp_path("t5.exr"), &lim, &back, err), MCS_OK);
        assert_same_pixels(&img, &back);
        mcs_exr_image_fini(&back);
    }
    const struct mcs_exr_write_opts absurd = {.threads = MCS_EXR_MAX_THREADS + 1};
    assert_int_equal(mcs_exr_write(mcs_test_tmp_path("t.exr"), &img, &absurd, err),
                     MCS_ERR_INVALID_ARGUMENT);
    mcs_exr_image_fini(&img);
}

/* Half channels round to nearest: a value between two halves comes back as one of them. */
static void test_half_rounding(void **state)
{
    (void)state;
    static const float in[] = {1.0f / 3.0f, 65504.0f, 1e-3f, -2.5f, 0.0f};
    static const float want[] = {0.333251953125f, 65504.0f, 0.0010004043579101562f, -2.5f, 0.0f};
    const uint32_t n = sizeof in / sizeof in[0];
    struct mcs_exr_image img, back;
    assert_int_equal(mcs_exr_image_init(&img, n, 1, NULL), MCS_OK);
    assert_int_equal(mcs_exr_image_add_channel(&img, "Y", MCS_EXR_HALF, (void *)in, NULL, NULL),
                     MCS_OK);
    assert_int_equal(mcs_exr_write(mcs_test_tmp_path("half.exr"), &img, NULL, NULL), MCS_OK);
    assert_int_equal(mcs_exr_read(mcs_test_tmp_path("half.exr"), NULL, &back, NULL), MCS_OK);
    const float *got = back.channels[0].data;
    for (uint32_t i = 0; i < n; i++)
        assert_true(got[i] == want[i]);
    mcs_exr_image_fini(&back);
    mcs_exr_image_fini(&img);
}

static void test_attributes(void **state)
{
    (void)state;
    struct mcs_exr_image img, back;
    char err[MCS_ERR_LEN];
    make_image(&img, 4, 3);
    assert_int_equal(mcs_exr_image_set_string(&img, "note", "first"), MCS_OK);
    assert_int_equal(mcs_exr_image_set_string(&img, "note", "héllo, world"), MCS_OK);
    assert_int_equal(mcs_exr_image_set_string(&img, "big", "18446744073709551615"), MCS_OK);
    assert_int_equal(mcs_exr_image_set_int(&img, "count", -2147483647 - 1), MCS_OK);
    assert_int_equal(mcs_exr_image_set_double(&img, "third", 1.0 / 3.0), MCS_OK);
    assert_int_equal(mcs_exr_image_set_double(&img, "tiny", 4.9406564584124654e-324), MCS_OK);
    /* The core owns these names. */
    assert_int_equal(mcs_exr_image_set_string(&img, "compression", "x"), MCS_ERR_INVALID_ARGUMENT);
    assert_int_equal(mcs_exr_image_set_int(&img, "", 1), MCS_ERR_INVALID_ARGUMENT);
    assert_int_equal(mcs_exr_write(mcs_test_tmp_path("attr.exr"), &img, NULL, err), MCS_OK);
    assert_int_equal(mcs_exr_read(mcs_test_tmp_path("attr.exr"), NULL, &back, err), MCS_OK);

    const char *s = NULL;
    int32_t i = 0;
    double d = 0;
    assert_int_equal(mcs_exr_image_get_string(&back, "note", &s), MCS_OK);
    assert_string_equal(s, "héllo, world");
    assert_int_equal(mcs_exr_image_get_string(&back, "big", &s), MCS_OK);
    assert_string_equal(s, "18446744073709551615");
    assert_int_equal(mcs_exr_image_get_int(&back, "count", &i), MCS_OK);
    assert_int_equal(i, -2147483647 - 1);
    assert_int_equal(mcs_exr_image_get_double(&back, "third", &d), MCS_OK);
    assert_true(d == 1.0 / 3.0);
    assert_int_equal(mcs_exr_image_get_double(&back, "tiny", &d), MCS_OK);
    assert_true(d == 4.9406564584124654e-324);
    assert_int_equal(mcs_exr_image_get_int(&back, "note", &i), MCS_ERR_FILE_FORMAT);
    assert_int_equal(mcs_exr_image_get_int(&back, "absent", &i), MCS_ERR_NOT_FOUND);
    /* The core's own attributes stay out of the list. */
    assert_int_equal(mcs_exr_image_get_string(&back, "name", &s), MCS_ERR_NOT_FOUND);
    mcs_exr_image_fini(&back);
    mcs_exr_image_fini(&img);
}

/* EXR stores channels sorted by name; we add them in another order and match by name. */
static void test_channel_order(void **state)
{
    (void)state;
    static const char *const names[] = {"Z", "b", "B", "A.x", "t1.var.G", "t0.mean.R", "N.X"};
    const size_t nn = sizeof names / sizeof names[0];
    struct mcs_exr_image img, back;
    assert_int_equal(mcs_exr_image_init(&img, 5, 4, NULL), MCS_OK);
    for (size_t c = 0; c < nn; c++) {
        struct mcs_exr_channel *ch;
        assert_int_equal(mcs_exr_image_add_channel(&img, names[c], MCS_EXR_FLOAT, NULL, &ch, NULL),
                         MCS_OK);
        float *p = ch->data;
        for (int i = 0; i < 20; i++)
            p[i] = (float)(c * 100 + (size_t)i);
    }
    assert_int_equal(mcs_exr_image_add_channel(&img, "Z", MCS_EXR_FLOAT, NULL, NULL, NULL),
                     MCS_ERR_INVALID_ARGUMENT);
    assert_int_equal(mcs_exr_write(mcs_test_tmp_path("order.exr"), &img, NULL, NULL), MCS_OK);
    assert_int_equal(mcs_exr_read(mcs_test_tmp_path("order.exr"), NULL, &back, NULL), MCS_OK);
    assert_same_pixels(&img, &back);
    /* The file order is the sorted order. */
    for (uint32_t i = 1; i < back.nchannels; i++)
        assert_true(strcmp(back.channels[i - 1].name, back.channels[i].name) < 0);
    mcs_exr_image_fini(&back);
    mcs_exr_image_fini(&img);
}

static void write_colour(const char *path, const char *const *names, int n, enum mcs_exr_pixel t,
                         uint32_t tile, float *planes, uint32_t w, uint32_t h)
{
    struct mcs_exr_image img;
    struct mcs_exr_write_opts o = {.tile_size = tile};
    assert_int_equal(mcs_exr_image_init(&img, w, h, NULL), MCS_OK);
    for (int c = 0; c < n; c++)
        assert_int_equal(
            mcs_exr_image_add_channel(&img, names[c], t, planes + (size_t)c * w * h, NULL, NULL),
            MCS_OK);
    assert_int_equal(mcs_exr_write(path, &img, &o, NULL), MCS_OK);
    mcs_exr_image_fini(&img);
}

static void test_read_rgb(void **state)
{
    (void)state;
    static const char *const rgba[] = {"R", "G", "B", "A"};
    static const char *const grey[] = {"Y"};
    const uint32_t w = TEST_W, h = TEST_H;
    const size_t n = (size_t)w * h;
    float *src = malloc(4 * n * sizeof *src);
    assert_non_null(src);
    fill_half_exact(src, 4 * n);
    float *rgb;
    uint32_t rw, rh;
    /* RGBA half, tiled: A ignored; planar and interleaved agree with the source. */
    write_colour(mcs_test_tmp_path("rgba.exr"), rgba, 4, MCS_EXR_HALF, TEST_TILE, src, w, h);
    assert_int_equal(mcs_exr_read_rgb(mcs_test_tmp_path("rgba.exr"), NULL, MCS_EXR_RGB_PLANAR, &rgb,
                                      &rw, &rh, NULL),
                     MCS_OK);
    assert_int_equal(rw, w);
    assert_int_equal(rh, h);
    assert_memory_equal(rgb, src, 3 * n * sizeof *src);
    free(rgb);
    assert_int_equal(mcs_exr_read_rgb(mcs_test_tmp_path("rgba.exr"), NULL, MCS_EXR_RGB_INTERLEAVED,
                                      &rgb, &rw, &rh, NULL),
                     MCS_OK);
    for (size_t i = 0; i < n; i++)
        for (int c = 0; c < 3; c++)
            assert_true(rgb[3 * i + (size_t)c] == src[(size_t)c * n + i]);
    free(rgb);
    /* Grey: Y replicated. */
    write_colour(mcs_test_tmp_path("grey.exr"), grey, 1, MCS_EXR_FLOAT, 0, src, w, h);
    for (int order = MCS_EXR_RGB_PLANAR; order <= MCS_EXR_RGB_INTERLEAVED; order++) {
        assert_int_equal(
            mcs_exr_read_rgb(mcs_test_tmp_path("grey.exr"), NULL, order, &rgb, &rw, &rh, NULL),
            MCS_OK);
        for (size_t i = 0; i < n; i++)
            for (int c = 0; c < 3; c++) {
                const size_t at =
                    order == MCS_EXR_RGB_PLANAR ? (size_t)c * n + i : 3 * i + (size_t)c;
                assert_true(rgb[at] == src[i]);
            }
        free(rgb);
    }
    /* No colour channel at all. */
    write_colour(mcs_test_tmp_path("nocolour.exr"), rgba + 3, 1, MCS_EXR_FLOAT, 0, src, w, h);
    assert_int_equal(mcs_exr_read_rgb(mcs_test_tmp_path("nocolour.exr"), NULL, MCS_EXR_RGB_PLANAR,
                                      &rgb, &rw, &rh, NULL),
                     MCS_ERR_FILE_FORMAT);
    assert_null(rgb);
    /* write_rgb/read_rgb round trip. */
    assert_int_equal(mcs_exr_write_rgb(mcs_test_tmp_path("w.exr"), src, w, h, MCS_EXR_FLOAT, NULL),
                     MCS_OK);
    assert_int_equal(mcs_exr_read_rgb(mcs_test_tmp_path("w.exr"), NULL, MCS_EXR_RGB_PLANAR, &rgb,
                                      &rw, &rh, NULL),
                     MCS_OK);
    assert_memory_equal(rgb, src, 3 * n * sizeof *src);
    free(rgb);
    free(src);
}

static void test_reader_targets(void **state)
{
    (void)state;
    struct mcs_exr_image img;
    struct mcs_exr_reader *r = NULL;
    char err[MCS_ERR_LEN];
    make_image(&img, TEST_W, TEST_H);
    assert_int_equal(mcs_exr_write(mcs_test_tmp_path("tg.exr"), &img, NULL, NULL), MCS_OK);
    assert_int_equal(mcs_exr_open(&r, mcs_test_tmp_path("tg.exr"), NULL, err), MCS_OK);
    const struct mcs_exr_image *h = mcs_exr_reader_header(r);
    assert_int_equal(h->width, TEST_W);
    assert_int_equal(h->nchannels, 3);
    assert_null(h->channels[0].data);
    assert_int_equal(mcs_exr_reader_set_target(r, "nope", NULL, 0, 0, err), MCS_ERR_NOT_FOUND);
    float one;
    assert_int_equal(mcs_exr_reader_set_target(r, "f", &one, 2, 0, err), MCS_ERR_INVALID_ARGUMENT);
    assert_int_equal(mcs_exr_reader_set_target(r, "f", &one, 4, (size_t)1 << 40, err),
                     MCS_ERR_INVALID_ARGUMENT);
    /* Decode only "u", into a padded buffer: 2 elements per pixel, 1 spare row. */
    const size_t px = 2 * sizeof(uint32_t), line = px * TEST_W;
    uint32_t *dst = calloc((TEST_H + 1) * TEST_W * 2, sizeof *dst);
    assert_non_null(dst);
    assert_int_equal(mcs_exr_reader_set_target(r, "u", dst, px, line, err), MCS_OK);
    assert_int_equal(mcs_exr_reader_decode(r, err), MCS_OK);
    const uint32_t *u = mcs_exr_image_find(&img, "u")->data;
    for (size_t i = 0; i < (size_t)TEST_W * TEST_H; i++) {
        assert_int_equal(dst[2 * i], u[i]);
        assert_int_equal(dst[2 * i + 1], 0);
    }
    free(dst);
    mcs_exr_close(&r);
    assert_null(r);
    mcs_exr_close(&r);
    mcs_exr_image_fini(&img);
}

static void test_caps(void **state)
{
    (void)state;
    struct mcs_exr_image img, back;
    char err[MCS_ERR_LEN] = "";
    make_image(&img, TEST_W, TEST_H);
    assert_int_equal(mcs_exr_write(mcs_test_tmp_path("caps.exr"), &img, NULL, NULL), MCS_OK);
    const struct mcs_exr_limits narrow = {.max_width = TEST_W - 1};
    const struct mcs_exr_limits low = {.max_height = TEST_H - 1};
    const struct mcs_exr_limits few = {.max_channels = 2};
    const struct mcs_exr_limits small = {.max_bytes = 3ull * TEST_W * TEST_H * 4 - 1};
    const struct mcs_exr_limits exact = {.max_width = TEST_W,
                                         .max_height = TEST_H,
                                         .max_channels = 3,
                                         .max_bytes = 3ull * TEST_W * TEST_H * 4,
                                         .max_threads = 1};
    const struct mcs_exr_limits *over[] = {&narrow, &low, &few, &small};
    for (size_t i = 0; i < sizeof over / sizeof over[0]; i++) {
        err[0] = '\0';
        assert_int_equal(mcs_exr_read(mcs_test_tmp_path("caps.exr"), over[i], &back, err),
                         MCS_ERR_TOO_BIG);
        assert_true(strlen(err) > 0);
        assert_int_equal(back.nchannels, 0);
    }
    assert_int_equal(mcs_exr_read(mcs_test_tmp_path("caps.exr"), &exact, &back, err), MCS_OK);
    mcs_exr_image_fini(&back);
    struct mcs_exr_image big;
    assert_int_equal(mcs_exr_image_init(&big, MCS_EXR_DEFAULT_MAX_DIM + 1, 1, NULL),
                     MCS_ERR_TOO_BIG);
    assert_int_equal(mcs_exr_image_init(&big, 0, 1, NULL), MCS_ERR_INVALID_ARGUMENT);
    mcs_exr_image_fini(&img);
}

static void test_write_errors(void **state)
{
    (void)state;
    struct mcs_exr_image img;
    char err[MCS_ERR_LEN];
    const struct mcs_exr_write_opts bad_level = {.zip_level = 42};
    const struct mcs_exr_write_opts bad_comp = {.compression = (enum mcs_exr_compression)99};
    make_image(&img, 4, 4);
    assert_int_equal(mcs_exr_write(mcs_test_tmp_path("no/such/dir/x.exr"), &img, NULL, err),
                     MCS_ERR_IO);
    assert_int_equal(mcs_exr_write(mcs_test_tmp_path("x.exr"), &img, &bad_level, err),
                     MCS_ERR_INVALID_ARGUMENT);
    assert_int_equal(mcs_exr_write(mcs_test_tmp_path("x.exr"), &img, &bad_comp, err),
                     MCS_ERR_INVALID_ARGUMENT);
    assert_int_equal(access(mcs_test_tmp_path("x.exr.tmp"), F_OK), -1);
    assert_int_equal(access(mcs_test_tmp_path("x.exr"), F_OK), -1);
    struct mcs_exr_image empty;
    assert_int_equal(mcs_exr_image_init(&empty, 4, 4, NULL), MCS_OK);
    assert_int_equal(mcs_exr_write(mcs_test_tmp_path("x.exr"), &empty, NULL, err),
                     MCS_ERR_INVALID_ARGUMENT);
    mcs_exr_image_fini(&empty);
    mcs_exr_image_fini(&img);
    enum mcs_exr_compression c;
    assert_int_equal(mcs_exr_compression_parse("PIZ", &c), MCS_OK);
    assert_int_equal(c, MCS_EXR_COMPRESSION_PIZ);
    assert_int_equal(mcs_exr_compression_parse("dwaa", &c), MCS_ERR_INVALID_ARGUMENT);
}

/* ---- damaged input ------------------------------------------------------------------------ */

/* Read a damaged file through both sources; returns the (equal) result of the file read. */
static mcs_result read_damaged(const uint8_t *buf, size_t size)
{
    struct mcs_exr_image img;
    struct mcs_exr_reader *r = NULL;
    char err[MCS_ERR_LEN] = "";
    spit(mcs_test_tmp_path("bad.exr"), buf, size);
    mcs_result rf = mcs_exr_read(mcs_test_tmp_path("bad.exr"), NULL, &img, err);
    if (rf == MCS_OK)
        mcs_exr_image_fini(&img);
    else
        assert_true(strlen(err) > 0);
    mcs_result rm = mcs_exr_open_memory(&r, buf, size, NULL, err);
    if (rm == MCS_OK) {
        const struct mcs_exr_image *h = mcs_exr_reader_header(r);
        float *dst = calloc((size_t)h->width * h->height, sizeof *dst);
        assert_non_null(dst);
        for (uint32_t i = 0; i < h->nchannels && rm == MCS_OK; i++)
            rm = mcs_exr_reader_set_target(r, h->channels[i].name, dst, 0, 0, err);
        if (rm == MCS_OK)
            rm = mcs_exr_reader_decode(r, err);
        free(dst);
        mcs_exr_close(&r);
    }
    assert_int_equal(rf, rm);
    return rf;
}

/* A damaged file is corrupt or foreign, or its damaged header claims more than the caps. */
static void assert_file_error(mcs_result r, size_t at)
{
    if (r != MCS_ERR_FILE_CORRUPT && r != MCS_ERR_FILE_FORMAT && r != MCS_ERR_TOO_BIG)
        fail_msg("damaged at %zu: %s", at, mcs_errname(r));
}

static void test_truncated(void **state)
{
    (void)state;
    static const struct mcs_exr_write_opts kinds[] = {
        {.compression = MCS_EXR_COMPRESSION_ZIP},
        {.compression = MCS_EXR_COMPRESSION_NONE, .tile_size = TEST_TILE},
        {.compression = MCS_EXR_COMPRESSION_PIZ}};
    for (size_t k = 0; k < sizeof kinds / sizeof kinds[0]; k++) {
        struct mcs_exr_image img;
        size_t size;
        make_image(&img, TEST_W, TEST_H);
        assert_int_equal(mcs_exr_write(mcs_test_tmp_path("whole.exr"), &img, &kinds[k], NULL),
                         MCS_OK);
        mcs_exr_image_fini(&img);
        uint8_t *buf = slurp(mcs_test_tmp_path("whole.exr"), &size);
        assert_int_equal(read_damaged(buf, size), MCS_OK);
        for (size_t s = 0; s < TRUNCATION_STEPS; s++) {
            const size_t at = size * s / TRUNCATION_STEPS;
            mcs_result r = read_damaged(buf, at);
            /* A prefix of a valid file is a truncated file, not some other format. */
            if (r != MCS_ERR_FILE_CORRUPT)
                fail_msg("truncated at %zu of %zu: %s", at, size, mcs_errname(r));
        }
        assert_int_equal(read_damaged(buf, size - 1), MCS_ERR_FILE_CORRUPT);
        free(buf);
    }
}

static void test_garbage(void **state)
{
    (void)state;
    struct mcs_exr_image img;
    size_t size;
    make_image(&img, TEST_W, TEST_H);
    assert_int_equal(mcs_exr_write(mcs_test_tmp_path("whole.exr"), &img, NULL, NULL), MCS_OK);
    mcs_exr_image_fini(&img);
    uint8_t *buf = slurp(mcs_test_tmp_path("whole.exr"), &size);
    uint8_t *bad = malloc(size);
    assert_non_null(bad);
    /* Bad magic */
    memcpy(bad, buf, size);
    bad[0] ^= 0xff;
    assert_int_equal(read_damaged(bad, size), MCS_ERR_FILE_FORMAT);
    /* Garbage */
    for (size_t i = 0; i < size; i++)
        bad[i] = (uint8_t)mcs_test_rng_u32(&rng);
    assert_int_equal(read_damaged(bad, size), MCS_ERR_FILE_FORMAT);
    /* Garbage behind a good magic and version */
    memcpy(bad, buf, 8);
    assert_file_error(read_damaged(bad, size), 8);
    /* Single flipped bytes anywhere: any typed outcome, no crash (ASan watches). */
    for (int t = 0; t < FLIP_TRIALS; t++) {
        memcpy(bad, buf, size);
        const size_t at = mcs_test_rng_u32(&rng) % size;
        bad[at] ^= (uint8_t)(1u + mcs_test_rng_u32(&rng) % 255u);
        mcs_result r = read_damaged(bad, size);
        if (r != MCS_OK)
            assert_file_error(r, at);
    }
    free(bad);
    free(buf);
}

static void test_missing_and_empty(void **state)
{
    (void)state;
    struct mcs_exr_image img;
    char err[MCS_ERR_LEN] = "";
    assert_int_equal(mcs_exr_read(mcs_test_tmp_path("does-not-exist.exr"), NULL, &img, err),
                     MCS_ERR_NOT_FOUND);
    assert_non_null(strstr(err, "does-not-exist.exr"));
    assert_int_equal(mcs_exr_read(mcs_test_tmpdir(), NULL, &img, err), MCS_ERR_IO);
    spit(mcs_test_tmp_path("empty.exr"), (const uint8_t *)"", 0);
    assert_int_equal(mcs_exr_read(mcs_test_tmp_path("empty.exr"), NULL, &img, err),
                     MCS_ERR_FILE_CORRUPT);
    struct mcs_exr_reader *r = (struct mcs_exr_reader *)&img; /* must be reset to NULL */
    assert_int_equal(mcs_exr_open_memory(&r, NULL, 0, NULL, err), MCS_ERR_FILE_CORRUPT);
    assert_null(r);
    float *rgb;
    uint32_t w, h;
    assert_int_equal(mcs_exr_read_rgb(mcs_test_tmp_path("empty.exr"), NULL, MCS_EXR_RGB_PLANAR,
                                      &rgb, &w, &h, NULL),
                     MCS_ERR_FILE_CORRUPT);
}

static int setup(void **state)
{
    (void)state;
    return mcs_test_tmpdir_create("exr");
}

static int teardown(void **state)
{
    (void)state;
    return mcs_test_tmpdir_remove();
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_roundtrip_lossless),
        cmocka_unit_test(test_threads_same_bytes),
        cmocka_unit_test(test_half_rounding),
        cmocka_unit_test(test_attributes),
        cmocka_unit_test(test_channel_order),
        cmocka_unit_test(test_read_rgb),
        cmocka_unit_test(test_reader_targets),
        cmocka_unit_test(test_caps),
        cmocka_unit_test(test_write_errors),
        cmocka_unit_test(test_truncated),
        cmocka_unit_test(test_garbage),
        cmocka_unit_test(test_missing_and_empty),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
