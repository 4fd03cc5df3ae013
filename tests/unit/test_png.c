/*
 * test_png: lib/mcs_png's pictures decode (stb_image) to what they claim — the preview at the
 * image's size with the sRGB codes of the "clip" tone map, the heat map with its colour bar
 * rows, its min and max in tEXt chunks, min and max pixels at the two ends of the scale — and
 * bad sizes are refused with a reason.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <stb_image.h>

#include "mcs_png.h"
#include "mcs_test.h"

#define W        5
#define H        3
#define RGB      3
#define DARK_MAX 90  /* viridis at min is dark violet: every channel below this */
#define GOLD_MIN 200 /* viridis at max is yellow: red and green above this */

static void test_srgb_codes(void **state)
{
    (void)state;
    assert_int_equal(mcs_png_srgb8(0.0f), 0);
    assert_int_equal(mcs_png_srgb8(-1.0f), 0);
    assert_int_equal(mcs_png_srgb8(NAN), 0);
    assert_int_equal(mcs_png_srgb8(1.0f), 255);
    assert_int_equal(mcs_png_srgb8(INFINITY), 255);
    assert_int_equal(mcs_png_srgb8(0.5f), 188); /* 1.055·0.5^(1/2.4) − 0.055 = 0.7354 */
    assert_int_equal(mcs_png_srgb8(0.002f), 7); /* linear segment: 12.92·0.002·255 = 6.6 */
}

static void test_preview_decodes(void **state)
{
    (void)state;
    float rgb[RGB * W * H];
    for (int i = 0; i < RGB * W * H; i++)
        rgb[i] = (float)i / (RGB * W * H - 1);
    char err[MCS_ERR_LEN];
    const char *path = mcs_test_tmp_path("preview.png");
    assert_int_equal(mcs_png_write_preview(path, rgb, W, H, err), MCS_OK);
    int w = 0, h = 0, n = 0;
    unsigned char *px = stbi_load(path, &w, &h, &n, RGB);
    assert_non_null(px);
    assert_int_equal(w, W);
    assert_int_equal(h, H);
    for (int p = 0; p < W * H; p++)
        for (int c = 0; c < RGB; c++)
            assert_int_equal(px[p * RGB + c], mcs_png_srgb8(rgb[c * W * H + p]));
    stbi_image_free(px);
}

/* The value of tEXt keyword `key` in the PNG text, or -1. */
static long text_value(const char *png, size_t len, const char *key)
{
    size_t kl = strlen(key);
    for (size_t i = 0; i + 4 + kl + 1 < len; i++)
        if (memcmp(png + i, "tEXt", 4) == 0 && memcmp(png + i + 4, key, kl + 1) == 0)
            return strtol(png + i + 4 + kl + 1, NULL, 10);
    return -1;
}

static void test_heatmap_scale(void **state)
{
    (void)state;
    uint64_t n[W * H];
    for (int p = 0; p < W * H; p++)
        n[p] = 32 + (uint64_t)p;
    char err[MCS_ERR_LEN];
    const char *path = mcs_test_tmp_path("spp.png");
    assert_int_equal(mcs_png_write_heatmap(path, n, W, H, err), MCS_OK);
    int w = 0, h = 0, c = 0;
    unsigned char *px = stbi_load(path, &w, &h, &c, RGB);
    assert_non_null(px);
    assert_int_equal(w, W);
    assert_int_equal(h, H + MCS_PNG_BAR_ROWS);
    const unsigned char *lo = px, *hi = px + (W * H - 1) * RGB;
    for (int k = 0; k < RGB; k++)
        assert_true(lo[k] < DARK_MAX);
    assert_true(hi[0] > GOLD_MIN && hi[1] > GOLD_MIN);
    stbi_image_free(px);
    char *text = mcs_test_read_file(path); /* binary; the chunk keys are searched bytewise */
    FILE *f = fopen(path, "rb");
    assert_non_null(f);
    fseek(f, 0, SEEK_END);
    size_t len = (size_t)ftell(f);
    fclose(f);
    assert_int_equal(text_value(text, len, MCS_PNG_KEY_MIN), 32);
    assert_int_equal(text_value(text, len, MCS_PNG_KEY_MAX), 32 + W * H - 1);
    free(text);
}

static void test_bad_sizes(void **state)
{
    (void)state;
    float rgb[RGB] = {0};
    uint64_t n[1] = {0};
    char err[MCS_ERR_LEN] = "";
    assert_int_equal(mcs_png_write_preview(mcs_test_tmp_path("a.png"), rgb, 0, 1, err),
                     MCS_ERR_INVALID_ARGUMENT);
    assert_non_null(strstr(err, "empty image"));
    assert_int_equal(
        mcs_png_write_heatmap(mcs_test_tmp_path("b.png"), n, 1, MCS_PNG_MAX_SIDE + 1, err),
        MCS_ERR_TOO_BIG);
    assert_false(mcs_test_exists(mcs_test_tmp_path("a.png")));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_srgb_codes),
        cmocka_unit_test(test_preview_decodes),
        cmocka_unit_test(test_heatmap_scale),
        cmocka_unit_test(test_bad_sizes),
    };
    return mcs_test_run_in_tmpdir("png", tests, sizeof tests / sizeof tests[0]);
}
