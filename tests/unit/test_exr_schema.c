/*
 * test_exr_schema: the statistics and result EXR schemas (lib/EXR_SCHEMA.md).
 *
 * Frames of several layouts (noisy, m, mcl, mt5 with depth, a custom one with an empty
 * transform) round-trip bit for bit, 64-bit attributes included, and their layout is rebuilt
 * equal to the one written. Files edited to lack a channel or an attribute, or to carry an
 * inconsistent one, give MCS_ERR_FILE_FORMAT naming it. Result images round-trip with any set
 * of layers; non-finite values are written as 0 and counted. A uint32 Z is refused. Results of
 * radiance 1e30 and 1e-30, assembled by mcs_result_image_copy_frame, keep their variances
 * (stored divided by mcstat.scale²). A statistics file written with default options carries
 * compression NONE (the measured choice), read from the file's own header bytes; asked for ZIP,
 * it carries ZIP.
 */
#include "mcs_test.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "mcs_exr.h"
#include "mcs_exr_schema.h"

#define TEST_W       19 /* odd: a short last ZIP chunk */
#define TEST_H       21
#define PATH_BYTES   4096
#define RNG_SEED     0x243f6a8885a308d3ull
#define BIG_SEED     (UINT64_MAX - 5) /* above 2^63: must survive as a string */
#define BIG_COUNT    ((uint64_t)1 << 40)
#define RESULT_SCALE 0.0625 /* mcstat.scale of the result round trips */
#define HUGE_SCALE   1e30   /* radiance whose s² overflows float32 */
#define TINY_SCALE   1e-30  /* radiance whose s² underflows float32 */
#define VAR_REL_TOL  1e-6   /* float32 rounding of a variance, relative */

static struct mcs_test_rng rng = {RNG_SEED};

static void fill_float(float *p, size_t n)
{
    for (size_t i = 0; p && i < n; i++) {
        uint32_t bits = mcs_test_rng_u32(&rng);
        if (((bits >> 23) & 0xffu) == 0xffu)
            bits &= ~(1u << 30);
        memcpy(&p[i], &bits, sizeof bits);
    }
}

static void fill_frame(struct mcs_frame *f)
{
    const size_t px = (size_t)f->width * f->height;
    for (size_t i = 0; i < px; i++)
        f->n[i] = mcs_test_rng_u32(&rng);
    fill_float(f->rgb, 3 * px);
    for (uint32_t k = 0; k < MCS_LAYOUT_MAX_TRANSFORMS; k++)
        for (int s = 0; s < MCS_STAT_COUNT; s++)
            fill_float(f->plane[k][s], 3 * px);
    fill_float(f->albedo, 3 * px);
    fill_float(f->normal, 3 * px);
    fill_float(f->depth, px);
    f->scale = 0.1234567890123;
    f->seed = BIG_SEED;
    f->spp = BIG_COUNT + 1;
    f->rejected[MCS_REJECT_NONFINITE] = BIG_COUNT + 2;
    f->rejected[MCS_REJECT_NEGATIVE] = UINT64_MAX;
}

static void assert_layout_equal(const struct mcs_layout *a, const struct mcs_layout *b)
{
    assert_int_equal(a->ntransforms, b->ntransforms);
    for (uint32_t k = 0; k < a->ntransforms; k++) {
        assert_true(a->lambda[k] == b->lambda[k]);
        assert_int_equal(a->stats[k], b->stats[k]);
    }
    assert_int_equal(a->features, b->features);
    assert_string_equal(a->name, b->name);
    assert_int_equal(a->nplanes, b->nplanes);
    assert_memory_equal(a->plane, b->plane, sizeof a->plane);
    assert_int_equal(a->plane_su, b->plane_su);
    assert_int_equal(a->plane_sv, b->plane_sv);
    assert_int_equal(a->plane_albedo, b->plane_albedo);
    assert_int_equal(a->plane_normal, b->plane_normal);
    assert_int_equal(a->plane_depth, b->plane_depth);
}

static void assert_plane_equal(const float *a, const float *b, size_t n)
{
    assert_true((a == NULL) == (b == NULL));
    if (a)
        assert_memory_equal(a, b, n * sizeof *a);
}

static void assert_frame_equal(const struct mcs_frame *a, const struct mcs_frame *b)
{
    const size_t px = (size_t)a->width * a->height;
    assert_layout_equal(&a->layout, &b->layout);
    assert_int_equal(a->width, b->width);
    assert_int_equal(a->height, b->height);
    assert_true(a->scale == b->scale);
    assert_true(a->seed == b->seed);
    assert_true(a->spp == b->spp);
    assert_memory_equal(a->rejected, b->rejected, sizeof a->rejected);
    assert_memory_equal(a->n, b->n, px * sizeof *a->n);
    assert_plane_equal(a->rgb, b->rgb, 3 * px);
    for (uint32_t k = 0; k < MCS_LAYOUT_MAX_TRANSFORMS; k++)
        for (int s = 0; s < MCS_STAT_COUNT; s++)
            assert_plane_equal(a->plane[k][s], b->plane[k][s], 3 * px);
    assert_plane_equal(a->albedo, b->albedo, 3 * px);
    assert_plane_equal(a->normal, b->normal, 3 * px);
    assert_plane_equal(a->depth, b->depth, px);
}

static void frame_roundtrip(const struct mcs_layout *l)
{
    struct mcs_frame f, back;
    char err[MCS_ERR_LEN] = "";
    assert_int_equal(mcs_frame_init(&f, l, TEST_W, TEST_H), MCS_OK);
    fill_frame(&f);
    assert_int_equal(mcs_exr_schema_write_frame(mcs_test_tmp_path("stats.exr"), &f, NULL, err),
                     MCS_OK);
    mcs_result r = mcs_exr_schema_read_frame(mcs_test_tmp_path("stats.exr"), NULL, &back, err);
    if (r != MCS_OK)
        fail_msg("%s: %s", l->name, err);
    assert_frame_equal(&f, &back);
    mcs_frame_fini(&back);
    mcs_frame_fini(&f);
}

static void test_frame_variants(void **state)
{
    (void)state;
    static const char *const names[] = {"noisy", "m", "mcl", "statmc", "asm+mcl", "mt3-jb"};
    for (size_t i = 0; i < sizeof names / sizeof names[0]; i++) {
        struct mcs_layout l;
        assert_int_equal(mcs_layout_from_name(names[i], &l), MCS_OK);
        frame_roundtrip(&l);
    }
    struct mcs_layout mt5;
    assert_int_equal(
        mcs_layout_for_variant(MCS_VARIANT_MT5, MCS_FEATURES_DEFAULT | MCS_FEATURE_DEPTH, &mt5),
        MCS_OK);
    assert_true(mt5.ntransforms > 2);
    frame_roundtrip(&mt5);
}

/* The header's "compression" attribute, from the file's bytes (OpenEXR: name, type, int32
 * size, value; one byte of the codec number), independent of the library's reader. */
#define HEADER_BYTES      65536 /* the test frames' headers are far shorter */
#define EXR_CODEC_NONE    0     /* OpenEXR's compression numbers */
#define EXR_CODEC_ZIP     3
#define ATTR_SIZE_BYTES   4
static int file_compression(const char *path)
{
    static const char key[] = "compression\0compression"; /* name, then type, NUL-ended */
    static unsigned char buf[HEADER_BYTES];
    FILE *fp = fopen(path, "rb");
    assert_non_null(fp);
    const size_t n = fread(buf, 1, sizeof buf, fp);
    fclose(fp);
    for (size_t i = 0; i + sizeof key + ATTR_SIZE_BYTES < n; i++) {
        if (memcmp(buf + i, key, sizeof key) != 0)
            continue;
        const unsigned char *size = buf + i + sizeof key;
        assert_int_equal(size[0], 1); /* little-endian int32 1 */
        assert_int_equal(size[1] | size[2] | size[3], 0);
        return size[ATTR_SIZE_BYTES];
    }
    fail_msg("%s: no compression attribute", path);
    return -1;
}

/* The statistics file defaults to NONE (measured: RESULTS.md "Denoise"); ZIP on request. */
static void test_frame_compression(void **state)
{
    (void)state;
    struct mcs_layout l;
    assert_int_equal(mcs_layout_from_name("mcl", &l), MCS_OK);
    struct mcs_frame f;
    char err[MCS_ERR_LEN] = "";
    assert_int_equal(mcs_frame_init(&f, &l, TEST_W, TEST_H), MCS_OK);
    fill_frame(&f);
    const char *path = mcs_test_tmp_path("stats_codec.exr");
    assert_int_equal(mcs_exr_schema_write_frame(path, &f, NULL, err), MCS_OK);
    assert_int_equal(file_compression(path), EXR_CODEC_NONE);
    const struct mcs_exr_write_opts zip = {.compression = MCS_EXR_COMPRESSION_ZIP};
    assert_int_equal(mcs_exr_schema_write_frame(path, &f, &zip, err), MCS_OK);
    assert_int_equal(file_compression(path), EXR_CODEC_ZIP);
    mcs_frame_fini(&f);
}

/* A hand-made layout: an empty middle transform, λ with long decimal forms, normals only. */
static void test_frame_custom(void **state)
{
    (void)state;
    struct mcs_layout l = {0};
    l.ntransforms = 3;
    l.lambda[0] = 1.0;
    l.lambda[1] = 0.1;
    l.lambda[2] = 1.0 / 3.0;
    l.stats[0] = MCS_STATS_FULL;
    l.stats[1] = 0;
    l.stats[2] = MCS_STATS_STATMC;
    l.features = MCS_FEATURE_NORMAL;
    snprintf(l.name, sizeof l.name, "custom");
    assert_int_equal(mcs_layout_finish(&l, NULL), MCS_OK);
    frame_roundtrip(&l);
}

/* ---- damaged statistics files ------------------------------------------------------------ */

enum edit_kind { EDIT_NONE, EDIT_ATTR_DROP, EDIT_ATTR_STRING, EDIT_ATTR_INT, EDIT_CHANNEL_ADD };

struct edit {
    const char *drop_channel; /* channel left out, or NULL */
    enum edit_kind kind;
    const char *name;  /* attribute or channel */
    const char *value; /* string value */
    int32_t ivalue;
    enum mcs_exr_pixel type; /* of an added channel (FLOAT by default) */
};

/* Copy src to dst with one edit, through the generic image API. */
static void rewrite(const char *src, const char *dst, const struct edit *e)
{
    struct mcs_exr_image in, out;
    assert_int_equal(mcs_exr_read(src, NULL, &in, NULL), MCS_OK);
    assert_int_equal(mcs_exr_image_init(&out, in.width, in.height, NULL), MCS_OK);
    for (uint32_t i = 0; i < in.nchannels; i++) {
        const struct mcs_exr_channel *c = &in.channels[i];
        if (!e->drop_channel || strcmp(c->name, e->drop_channel) != 0)
            assert_int_equal(mcs_exr_image_add_channel(&out, c->name, c->type, c->data, NULL, NULL),
                             MCS_OK);
    }
    for (uint32_t i = 0; i < in.nattrs; i++) {
        const struct mcs_exr_attr *a = &in.attrs[i];
        if (e->kind == EDIT_ATTR_DROP && strcmp(a->name, e->name) == 0)
            continue;
        if (a->type == MCS_EXR_ATTR_STRING)
            assert_int_equal(mcs_exr_image_set_string(&out, a->name, a->s), MCS_OK);
        else if (a->type == MCS_EXR_ATTR_INT)
            assert_int_equal(mcs_exr_image_set_int(&out, a->name, a->i), MCS_OK);
        else
            assert_int_equal(mcs_exr_image_set_double(&out, a->name, a->d), MCS_OK);
    }
    if (e->kind == EDIT_ATTR_STRING)
        assert_int_equal(mcs_exr_image_set_string(&out, e->name, e->value), MCS_OK);
    if (e->kind == EDIT_ATTR_INT)
        assert_int_equal(mcs_exr_image_set_int(&out, e->name, e->ivalue), MCS_OK);
    if (e->kind == EDIT_CHANNEL_ADD)
        assert_int_equal(mcs_exr_image_add_channel(&out, e->name, e->type, NULL, NULL, NULL),
                         MCS_OK);
    assert_int_equal(mcs_exr_write(dst, &out, NULL, NULL), MCS_OK);
    mcs_exr_image_fini(&out);
    mcs_exr_image_fini(&in);
}

static void expect_frame_error(const struct edit *e, mcs_result want, const char *needle)
{
    struct mcs_frame f;
    char err[MCS_ERR_LEN] = "";
    rewrite(mcs_test_tmp_path("good.exr"), mcs_test_tmp_path("edited.exr"), e);
    mcs_result r = mcs_exr_schema_read_frame(mcs_test_tmp_path("edited.exr"), NULL, &f, err);
    if (r != want || !strstr(err, needle))
        fail_msg("want %s naming \"%s\", got %s: %s", mcs_errname(want), needle, mcs_errname(r),
                 err);
    assert_null(f.rgb);
}

static void test_frame_damaged(void **state)
{
    (void)state;
    struct mcs_layout l;
    struct mcs_frame f;
    assert_int_equal(mcs_layout_from_name("mcl", &l), MCS_OK);
    assert_int_equal(mcs_frame_init(&f, &l, TEST_W, TEST_H), MCS_OK);
    fill_frame(&f);
    assert_int_equal(mcs_exr_schema_write_frame(mcs_test_tmp_path("good.exr"), &f, NULL, NULL),
                     MCS_OK);
    mcs_frame_fini(&f);

    const struct edit untouched = {0};
    struct mcs_frame ok;
    rewrite(mcs_test_tmp_path("good.exr"), mcs_test_tmp_path("edited.exr"), &untouched);
    assert_int_equal(mcs_exr_schema_read_frame(mcs_test_tmp_path("edited.exr"), NULL, &ok, NULL),
                     MCS_OK);
    mcs_frame_fini(&ok);

    const struct {
        struct edit e;
        mcs_result want;
        const char *needle;
    } cases[] = {
        {{.drop_channel = "t1.var.G"}, MCS_ERR_FILE_FORMAT, "t1.var.G"},
        {{.drop_channel = "t0.mean.R"}, MCS_ERR_FILE_FORMAT, "t0.mean.R"},
        {{.drop_channel = "n"}, MCS_ERR_FILE_FORMAT, "channel n"},
        {{.drop_channel = "G"}, MCS_ERR_FILE_FORMAT, "channel G"},
        {{.drop_channel = "N.Y"}, MCS_ERR_FILE_FORMAT, "N.Y"},
        {{.kind = EDIT_CHANNEL_ADD, .name = "t2.var.R"}, MCS_ERR_FILE_FORMAT, "t2.var.R"},
        {{.kind = EDIT_CHANNEL_ADD, .name = "t0.bogus.R"}, MCS_ERR_FILE_FORMAT, "t0.bogus.R"},
        {{.kind = EDIT_CHANNEL_ADD, .name = "t0.var.A"}, MCS_ERR_FILE_FORMAT, "t0.var.A"},
        {{.drop_channel = "Z", .kind = EDIT_CHANNEL_ADD, .name = "Z", .type = MCS_EXR_UINT},
         MCS_ERR_FILE_FORMAT,
         "integer channel Z"},
        {{.kind = EDIT_ATTR_DROP, .name = "mcstat.lambdas"}, MCS_ERR_FILE_FORMAT, "lambdas"},
        {{.kind = EDIT_ATTR_DROP, .name = "mcstat.scale"}, MCS_ERR_FILE_FORMAT, "scale"},
        {{.kind = EDIT_ATTR_DROP, .name = "mcstat.version"}, MCS_ERR_FILE_FORMAT, "version"},
        {{.kind = EDIT_ATTR_INT, .name = "mcstat.version", .ivalue = 2},
         MCS_ERR_UNSUPPORTED,
         "version 2"},
        {{.kind = EDIT_ATTR_STRING, .name = "mcstat.kind", .value = "result"},
         MCS_ERR_FILE_FORMAT,
         "statistics"},
        {{.kind = EDIT_ATTR_STRING, .name = "mcstat.lambdas", .value = "1,x"},
         MCS_ERR_FILE_FORMAT,
         "1,x"},
        {{.kind = EDIT_ATTR_STRING, .name = "mcstat.lambdas", .value = "0.5,1"},
         MCS_ERR_FILE_FORMAT,
         "identity"},
        {{.kind = EDIT_ATTR_STRING, .name = "mcstat.seed", .value = "-1"},
         MCS_ERR_FILE_FORMAT,
         "mcstat.seed"},
        {{.kind = EDIT_ATTR_STRING, .name = "mcstat.spp", .value = "99999999999999999999"},
         MCS_ERR_FILE_FORMAT,
         "mcstat.spp"},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++)
        expect_frame_error(&cases[i].e, cases[i].want, cases[i].needle);

    /* Extra foreign channels are ignored; a byte cap below the frame's size refuses it. */
    const struct edit extra = {.kind = EDIT_CHANNEL_ADD, .name = "beauty.R"};
    const struct mcs_exr_limits tight = {.max_bytes = (uint64_t)TEST_W * TEST_H * 4 * 30};
    char err[MCS_ERR_LEN];
    rewrite(mcs_test_tmp_path("good.exr"), mcs_test_tmp_path("edited.exr"), &extra);
    assert_int_equal(mcs_exr_schema_read_frame(mcs_test_tmp_path("edited.exr"), NULL, &ok, err),
                     MCS_OK);
    mcs_frame_fini(&ok);
    assert_int_equal(mcs_exr_schema_read_frame(mcs_test_tmp_path("edited.exr"), &tight, &ok, err),
                     MCS_ERR_TOO_BIG);
    assert_int_equal(mcs_exr_schema_read_frame(mcs_test_tmp_path("absent.exr"), NULL, &ok, err),
                     MCS_ERR_NOT_FOUND);
}

/* ---- result images ----------------------------------------------------------------------- */

static void fill_result(struct mcs_result_image *ri)
{
    const size_t px = (size_t)ri->width * ri->height;
    fill_float(ri->rgb, 3 * px);
    fill_float(ri->noisy, 3 * px);
    fill_float(ri->variance, 3 * px);
    fill_float(ri->denoised_variance, 3 * px);
    fill_float(ri->albedo, 3 * px);
    fill_float(ri->normal, 3 * px);
    for (size_t i = 0; ri->n && i < px; i++)
        ri->n[i] = mcs_test_rng_u32(&rng);
    snprintf(ri->variant, sizeof ri->variant, "asm+mcl");
    snprintf(ri->device, sizeof ri->device, "opencl:0:0 pthread-skylake-avx512");
    ri->denoise_seconds = 0.731;
    ri->scale = RESULT_SCALE;
    ri->nonfinite = BIG_COUNT;
    ri->spp = 1024;
}

static void assert_result_equal(const struct mcs_result_image *a, const struct mcs_result_image *b)
{
    const size_t px = (size_t)a->width * a->height;
    assert_int_equal(mcs_result_image_layers(a), mcs_result_image_layers(b));
    assert_plane_equal(a->rgb, b->rgb, 3 * px);
    assert_plane_equal(a->noisy, b->noisy, 3 * px);
    assert_plane_equal(a->variance, b->variance, 3 * px);
    assert_plane_equal(a->denoised_variance, b->denoised_variance, 3 * px);
    assert_plane_equal(a->albedo, b->albedo, 3 * px);
    assert_plane_equal(a->normal, b->normal, 3 * px);
    assert_true((a->n == NULL) == (b->n == NULL));
    if (a->n)
        assert_memory_equal(a->n, b->n, px * sizeof *a->n);
    assert_string_equal(a->variant, b->variant);
    assert_string_equal(a->device, b->device);
    assert_true(a->denoise_seconds == b->denoise_seconds);
    assert_true(a->scale == b->scale);
    assert_true(a->nonfinite == b->nonfinite);
    assert_true(a->spp == b->spp);
}

static void test_result_roundtrip(void **state)
{
    (void)state;
    static const uint32_t layer_sets[] = {
        MCS_RESULT_LAYERS_ALL, 0, MCS_RESULT_LAYER_NOISY | MCS_RESULT_LAYER_COUNT,
        MCS_RESULT_LAYER_VARIANCE | MCS_RESULT_LAYER_DENOISED_VARIANCE | MCS_RESULT_LAYER_NORMAL};
    for (size_t i = 0; i < sizeof layer_sets / sizeof layer_sets[0]; i++) {
        struct mcs_result_image ri, back;
        char err[MCS_ERR_LEN] = "";
        assert_int_equal(mcs_result_image_init(&ri, TEST_W, TEST_H, layer_sets[i]), MCS_OK);
        assert_int_equal(mcs_result_image_layers(&ri), layer_sets[i]);
        fill_result(&ri);
        assert_int_equal(mcs_exr_schema_write_result(mcs_test_tmp_path("res.exr"), &ri, NULL, err),
                         MCS_OK);
        mcs_result r = mcs_exr_schema_read_result(mcs_test_tmp_path("res.exr"), NULL, &back, err);
        if (r != MCS_OK)
            fail_msg("layers 0x%x: %s", layer_sets[i], err);
        assert_result_equal(&ri, &back);
        mcs_result_image_fini(&back);
        mcs_result_image_fini(&ri);
    }
}

static void test_result_nonfinite(void **state)
{
    (void)state;
    struct mcs_result_image ri, back;
    const size_t px = (size_t)TEST_W * TEST_H;
    assert_int_equal(mcs_result_image_init(&ri, TEST_W, TEST_H,
                                           MCS_RESULT_LAYER_VARIANCE | MCS_RESULT_LAYER_NOISY),
                     MCS_OK);
    fill_result(&ri);
    ri.nonfinite = 5; /* already zeroed by the denoiser */
    ri.rgb[3] = NAN;
    ri.rgb[2 * px + 3] = INFINITY; /* same pixel, another channel: counted once */
    ri.variance[px + 7] = -INFINITY;
    assert_int_equal(mcs_exr_schema_write_result(mcs_test_tmp_path("nf.exr"), &ri, NULL, NULL),
                     MCS_OK);
    assert_true(isnan(ri.rgb[3])); /* the caller's planes are left alone */
    assert_int_equal(mcs_exr_schema_read_result(mcs_test_tmp_path("nf.exr"), NULL, &back, NULL),
                     MCS_OK);
    assert_true(back.nonfinite == 5 + 2);
    assert_true(back.rgb[3] == 0.0f && back.rgb[2 * px + 3] == 0.0f);
    assert_true(back.variance[px + 7] == 0.0f);
    assert_true(back.rgb[4] == ri.rgb[4] && back.noisy[3] == ri.noisy[3]);
    mcs_result_image_fini(&back);
    mcs_result_image_fini(&ri);
}

/* A frame of radiance ~scale through the lib's assembly, the writer and the reader: the
 * variances come back as s² (≈ scale² · frame M2) in double, none zero, none non-finite. */
static void result_at_scale(double scale)
{
    struct mcs_layout l;
    struct mcs_frame f;
    struct mcs_result_image ri, back;
    char err[MCS_ERR_LEN] = "";
    assert_int_equal(mcs_layout_from_name("mcl", &l), MCS_OK);
    assert_int_equal(mcs_frame_init(&f, &l, TEST_W, TEST_H), MCS_OK);
    f.scale = scale;
    const size_t nrgb = (size_t)TEST_W * TEST_H * MCS_CHANNELS;
    for (size_t i = 0; i < nrgb; i++) {
        const double u = 1.0 + mcs_test_rng_uniform(&rng);
        f.rgb[i] = (float)(u * scale);
        f.plane[0][MCS_STAT_M2][i] = (float)(u * u); /* s² / scale² */
    }
    assert_int_equal(
        mcs_result_image_init(&ri, f.width, f.height, mcs_result_image_layers_for(&f, true)),
        MCS_OK);
    assert_int_equal(mcs_result_image_copy_frame(&ri, &f), MCS_OK);
    memcpy(ri.rgb, ri.noisy, nrgb * sizeof *ri.rgb);
    memcpy(ri.denoised_variance, ri.variance, nrgb * sizeof *ri.variance);
    assert_true(mcs_result_image_nonfinite_total(&ri) == 0);
    assert_int_equal(mcs_exr_schema_write_result(mcs_test_tmp_path("scale.exr"), &ri, NULL, err),
                     MCS_OK);
    assert_int_equal(mcs_exr_schema_read_result(mcs_test_tmp_path("scale.exr"), NULL, &back, err),
                     MCS_OK);
    assert_true(back.scale == scale);
    assert_true(back.nonfinite == 0);
    for (size_t i = 0; i < nrgb; i++) {
        const double want = (double)f.plane[0][MCS_STAT_M2][i] * scale * scale;
        mcs_assert_close(mcs_result_image_variance(&back, back.variance, i), want, VAR_REL_TOL,
                         want, "variance");
        mcs_assert_close(mcs_result_image_variance(&back, back.denoised_variance, i), want,
                         VAR_REL_TOL, want, "denoised variance");
    }
    mcs_result_image_fini(&back);
    mcs_result_image_fini(&ri);
    mcs_frame_fini(&f);
}

static void test_result_extreme_scale(void **state)
{
    (void)state;
    result_at_scale(HUGE_SCALE);
    result_at_scale(TINY_SCALE);
}

static void test_result_damaged(void **state)
{
    (void)state;
    struct mcs_result_image ri, back;
    char err[MCS_ERR_LEN] = "";
    assert_int_equal(mcs_result_image_init(&ri, TEST_W, TEST_H, MCS_RESULT_LAYERS_ALL), MCS_OK);
    fill_result(&ri);
    assert_int_equal(mcs_exr_schema_write_result(mcs_test_tmp_path("good.exr"), &ri, NULL, NULL),
                     MCS_OK);
    mcs_result_image_fini(&ri);
    const struct edit gap = {.drop_channel = "variance.G"};
    rewrite(mcs_test_tmp_path("good.exr"), mcs_test_tmp_path("edited.exr"), &gap);
    assert_int_equal(mcs_exr_schema_read_result(mcs_test_tmp_path("edited.exr"), NULL, &back, err),
                     MCS_ERR_FILE_FORMAT);
    assert_non_null(strstr(err, "variance.G"));
    const struct edit no_r = {.drop_channel = "R"};
    rewrite(mcs_test_tmp_path("good.exr"), mcs_test_tmp_path("edited.exr"), &no_r);
    assert_int_equal(mcs_exr_schema_read_result(mcs_test_tmp_path("edited.exr"), NULL, &back, err),
                     MCS_ERR_FILE_FORMAT);
    assert_non_null(strstr(err, "channel R"));
    /* A statistics file is not a result file, and the other way round. */
    struct mcs_frame f;
    assert_int_equal(mcs_exr_schema_read_frame(mcs_test_tmp_path("good.exr"), NULL, &f, err),
                     MCS_ERR_FILE_FORMAT);
    assert_null(back.rgb);
}

static int setup(void **state)
{
    (void)state;
    return mcs_test_tmpdir_create("exr_schema");
}

static int teardown(void **state)
{
    (void)state;
    return mcs_test_tmpdir_remove();
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_frame_variants),       cmocka_unit_test(test_frame_custom),
        cmocka_unit_test(test_frame_damaged),        cmocka_unit_test(test_result_roundtrip),
        cmocka_unit_test(test_result_nonfinite),     cmocka_unit_test(test_result_damaged),
        cmocka_unit_test(test_result_extreme_scale), cmocka_unit_test(test_frame_compression),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
