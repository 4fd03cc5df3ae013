/*
 * mcs_png: tone-mapped previews and heat maps as PNG (stb_image_write, Debian's libstb).
 */
#include "mcs_png.h"

#include <inttypes.h>
#include <math.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <stb_image_write.h>

#include "mcs_outfile.h"

#define RGB            3 /* bytes per PNG pixel */
#define BYTE_MAX_F     255.0f
#define SRGB_LINEAR_LO 0.0031308f /* IEC 61966-2-1: linear segment below this */
#define SRGB_SLOPE     12.92f
#define SRGB_GAIN      1.055f
#define SRGB_OFFSET    0.055f
#define SRGB_GAMMA     (1.0f / 2.4f)

/* PNG container (ISO/IEC 15948): signature, then IHDR (length, type, 13 data bytes, CRC). */
#define PNG_SIG_BYTES   8
#define PNG_CHUNK_FIXED 12 /* length + type + CRC */
#define PNG_IHDR_DATA   13
#define PNG_TEXT_AT     (PNG_SIG_BYTES + PNG_CHUNK_FIXED + PNG_IHDR_DATA)
#define PNG_TYPE_BYTES  4
#define CRC32_POLY      0xEDB88320u /* reflected CRC-32 of PNG and zlib */
#define CRC32_INIT      0xFFFFFFFFu
#define TEXT_VALUE_MAX  32 /* bytes of a printed count, NUL included */
#define BITS_PER_BYTE   8

/* Colour bar rows below the frame (MCS_PNG_BAR_ROWS in all). */
#define BAR_GRADIENT_TOP 2
#define BAR_GRADIENT_END 8
#define BAR_LABEL_TOP    10
#define GLYPH_W          3
#define GLYPH_H          5
#define GLYPH_ADVANCE    4 /* glyph width plus one column of space */
#define LABEL_MARGIN     1 /* columns left of the min label and right of the max label */
#define LABEL_BYTE       255
_Static_assert(BAR_LABEL_TOP + GLYPH_H < MCS_PNG_BAR_ROWS, "labels fit in the bar");

/* Viridis (matplotlib's, by van der Walt and Smith) at five evenly spaced stops. */
static const uint8_t viridis[][RGB] = {
    {68, 1, 84}, {59, 82, 139}, {33, 145, 140}, {94, 201, 98}, {253, 231, 37}};
#define VIRIDIS_STOPS (sizeof viridis / sizeof viridis[0])

/* Digits 0-9 in a 3×5 bitmap, one row per 3-bit number (bit 2 is the left column). */
static const uint8_t digits[10][GLYPH_H] = {
    {7, 5, 5, 5, 7}, {2, 6, 2, 2, 7}, {7, 1, 7, 4, 7}, {7, 1, 7, 1, 7}, {5, 5, 7, 1, 1},
    {7, 4, 7, 1, 7}, {7, 4, 7, 5, 7}, {7, 1, 1, 1, 1}, {7, 5, 7, 5, 7}, {7, 5, 7, 1, 7}};

uint8_t mcs_png_srgb8(float linear)
{
    float v = linear > 0.0f ? linear : 0.0f; /* NaN compares false: 0 */
    if (v > 1.0f)
        v = 1.0f;
    float e = v <= SRGB_LINEAR_LO ? SRGB_SLOPE * v : SRGB_GAIN * powf(v, SRGB_GAMMA) - SRGB_OFFSET;
    return (uint8_t)lrintf(e * BYTE_MAX_F);
}

static mcs_result check_size(uint32_t w, uint32_t h, char err[MCS_ERR_LEN])
{
    if (w == 0 || h == 0)
        return mcs_fail(err, MCS_ERR_INVALID_ARGUMENT, "empty image %ux%u", w, h);
    if (w > MCS_PNG_MAX_SIDE || h > MCS_PNG_MAX_SIDE)
        return mcs_fail(err, MCS_ERR_TOO_BIG, "image %ux%u over %d pixels per side", w, h,
                        MCS_PNG_MAX_SIDE);
    return MCS_OK;
}

static uint32_t crc32_update(uint32_t crc, const uint8_t *p, size_t n)
{
    for (size_t i = 0; i < n; i++) {
        crc ^= p[i];
        for (int b = 0; b < BITS_PER_BYTE; b++)
            crc = (crc >> 1) ^ (CRC32_POLY & (0u - (crc & 1u)));
    }
    return crc;
}

static void put_be32(uint8_t *p, uint32_t v)
{
    for (int i = 0; i < PNG_TYPE_BYTES; i++)
        p[i] = (uint8_t)(v >> (BITS_PER_BYTE * (PNG_TYPE_BYTES - 1 - i)));
}

/* One tEXt chunk "key\0value" at out (PNG_CHUNK_FIXED + strlen(key) + 1 + strlen(value)). */
static size_t text_chunk(uint8_t *out, const char *key, const char *value)
{
    size_t kl = strlen(key), vl = strlen(value), n = kl + 1 + vl;
    put_be32(out, (uint32_t)n);
    memcpy(out + PNG_TYPE_BYTES, "tEXt", PNG_TYPE_BYTES);
    memcpy(out + 2 * PNG_TYPE_BYTES, key, kl + 1);
    memcpy(out + 2 * PNG_TYPE_BYTES + kl + 1, value, vl);
    uint32_t crc = crc32_update(CRC32_INIT, out + PNG_TYPE_BYTES, PNG_TYPE_BYTES + n) ^ CRC32_INIT;
    put_be32(out + 2 * PNG_TYPE_BYTES + n, crc);
    return PNG_CHUNK_FIXED + n;
}

/* The encoder's output, collected by membuf_put. */
struct membuf {
    uint8_t *data;
    size_t len, cap;
    bool failed;
};

static void membuf_put(void *ctx, void *data, int size)
{
    struct membuf *mb = ctx;
    size_t n = size > 0 ? (size_t)size : 0;
    if (mb->failed || n == 0)
        return;
    if (mb->len + n > mb->cap) {
        size_t cap = 2 * (mb->len + n);
        uint8_t *grown = realloc(mb->data, cap);
        if (!grown) {
            mb->failed = true;
            return;
        }
        mb->data = grown;
        mb->cap = cap;
    }
    memcpy(mb->data + mb->len, data, n);
    mb->len += n;
}

/*
 * Encode pixels (w × h RGB) and write them atomically, with the nkeys tEXt chunks after IHDR
 * (allowed anywhere before IEND; early, so a reader stopping at the header still finds them).
 */
static mcs_result encode_write(const char *path, const uint8_t *pixels, uint32_t w, uint32_t h,
                               const char *const *keys, const char *const *values, int nkeys,
                               char err[MCS_ERR_LEN])
{
    struct membuf mb = {0};
    int ok = stbi_write_png_to_func(membuf_put, &mb, (int)w, (int)h, RGB, pixels, (int)(w * RGB));
    uint8_t *png = mb.data;
    size_t len = mb.len;
    if (!ok || mb.failed || len < PNG_TEXT_AT) {
        free(png);
        return mcs_fail(err, MCS_ERR_OUT_OF_MEMORY, "cannot encode %s", path);
    }
    size_t extra = 0;
    for (int k = 0; k < nkeys; k++)
        extra += PNG_CHUNK_FIXED + strlen(keys[k]) + 1 + strlen(values[k]);
    uint8_t *out = malloc(len + extra);
    if (!out) {
        free(png);
        return mcs_fail(err, MCS_ERR_OUT_OF_MEMORY, "cannot encode %s", path);
    }
    memcpy(out, png, PNG_TEXT_AT);
    size_t at = PNG_TEXT_AT;
    for (int k = 0; k < nkeys; k++)
        at += text_chunk(out + at, keys[k], values[k]);
    memcpy(out + at, png + PNG_TEXT_AT, len - PNG_TEXT_AT);
    free(png);
    mcs_result rc = mcs_outfile_write_all(path, out, at + len - PNG_TEXT_AT, err);
    free(out);
    return rc;
}

mcs_result mcs_png_write_preview(const char *path, const float *rgb, uint32_t w, uint32_t h,
                                 char err[MCS_ERR_LEN])
{
    mcs_result rc = check_size(w, h, err);
    if (rc != MCS_OK)
        return rc;
    size_t npix = (size_t)w * h;
    uint8_t *px = malloc(npix * RGB);
    if (!px)
        return mcs_fail(err, MCS_ERR_OUT_OF_MEMORY, "no memory for %s", path);
    for (size_t p = 0; p < npix; p++)
        for (size_t c = 0; c < RGB; c++)
            px[p * RGB + c] = mcs_png_srgb8(rgb[c * npix + p]);
    rc = encode_write(path, px, w, h, NULL, NULL, 0, err);
    free(px);
    return rc;
}

/* Viridis at t in [0, 1], linear between the stops. */
static void colour_at(double t, uint8_t out[RGB])
{
    double s = t * (double)(VIRIDIS_STOPS - 1);
    size_t i = s >= (double)(VIRIDIS_STOPS - 1) ? VIRIDIS_STOPS - 2 : (size_t)(s > 0 ? s : 0);
    double f = s - (double)i;
    f = f < 0 ? 0 : f > 1 ? 1 : f;
    for (int c = 0; c < RGB; c++)
        out[c] = (uint8_t)lrint((1.0 - f) * viridis[i][c] + f * viridis[i + 1][c]);
}

/* Print the digits of text with its first column at x0 (clipped to the row's width). */
static void draw_text(uint8_t *rows, uint32_t w, int64_t x0, const char *text)
{
    for (size_t k = 0; text[k]; k++)
        for (int gy = 0; gy < GLYPH_H; gy++)
            for (int gx = 0; gx < GLYPH_W; gx++) {
                int64_t x = x0 + (int64_t)k * GLYPH_ADVANCE + gx;
                unsigned d = (unsigned)(text[k] - '0');
                if (d > 9 || x < 0 || x >= (int64_t)w ||
                    !(digits[d][gy] & (1u << (GLYPH_W - 1 - gx))))
                    continue;
                memset(rows + ((size_t)gy * w + (size_t)x) * RGB, LABEL_BYTE, RGB);
            }
}

/* The colour bar under the frame: gradient, then min at the left and max at the right. */
static void draw_bar(uint8_t *bar, uint32_t w, const char *lo, const char *hi)
{
    memset(bar, 0, (size_t)w * MCS_PNG_BAR_ROWS * RGB);
    for (uint32_t x = 0; x < w; x++) {
        uint8_t c[RGB];
        colour_at(w > 1 ? (double)x / (w - 1) : 0.0, c);
        for (uint32_t y = BAR_GRADIENT_TOP; y < BAR_GRADIENT_END; y++)
            memcpy(bar + ((size_t)y * w + x) * RGB, c, RGB);
    }
    uint8_t *labels = bar + (size_t)BAR_LABEL_TOP * w * RGB;
    int64_t hi_w = (int64_t)strlen(hi) * GLYPH_ADVANCE - 1;
    draw_text(labels, w, LABEL_MARGIN, lo);
    draw_text(labels, w, (int64_t)w - LABEL_MARGIN - hi_w, hi);
}

mcs_result mcs_png_write_heatmap(const char *path, const uint64_t *values, uint32_t w, uint32_t h,
                                 char err[MCS_ERR_LEN])
{
    mcs_result rc = check_size(w, h, err);
    if (rc != MCS_OK)
        return rc;
    size_t npix = (size_t)w * h;
    uint64_t lo = UINT64_MAX, hi = 0;
    for (size_t p = 0; p < npix; p++) {
        lo = values[p] < lo ? values[p] : lo;
        hi = values[p] > hi ? values[p] : hi;
    }
    uint8_t *px = malloc((npix + (size_t)w * MCS_PNG_BAR_ROWS) * RGB);
    if (!px)
        return mcs_fail(err, MCS_ERR_OUT_OF_MEMORY, "no memory for %s", path);
    double span = hi > lo ? (double)(hi - lo) : 1.0;
    for (size_t p = 0; p < npix; p++)
        colour_at((double)(values[p] - lo) / span, px + p * RGB);
    char slo[TEXT_VALUE_MAX], shi[TEXT_VALUE_MAX];
    snprintf(slo, sizeof slo, "%" PRIu64, lo);
    snprintf(shi, sizeof shi, "%" PRIu64, hi);
    draw_bar(px + npix * RGB, w, slo, shi);
    const char *keys[] = {MCS_PNG_KEY_MIN, MCS_PNG_KEY_MAX}, *vals[] = {slo, shi};
    rc = encode_write(path, px, w, h + MCS_PNG_BAR_ROWS, keys, vals, 2, err);
    free(px);
    return rc;
}
