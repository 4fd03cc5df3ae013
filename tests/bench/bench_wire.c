/*
 * bench_wire: compression of real tile results on the wire, zstd with the project's own byte
 * shuffle (what lib/mcs_wire sends) against c-blosc (lz4 and zstd inside blosc, its shuffle).
 *
 * Tiles are rendered by the worker library from the shipped Cornell box: 64×64 pixels, layout
 * asm+mcl (the demo's variant), 32 samples per pixel (one adaptive iteration's mean). For each
 * codec the accumulator records (doubles) are compressed and decompressed on one thread; the
 * figures are thread-CPU-time medians, MB/s of raw accumulator bytes, and the ratio raw/coded.
 * The last line times whole TILE_RESULT frames through mcs_wire_encode/frame_scan/decode.
 * Usage: bench_wire [runs]   (MCSTAT_SOURCE_DIR or the working directory must be the tree)
 */
#include <blosc.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <zstd.h>

#include "embree_scene.h"
#include "mcs_bench.h"
#include "mcs_wire.h"
#include "render.h"
#include "scene.h"

#define TILE 64
#define TILES 4
#define SPP 32
#define RUNS_DEFAULT 9
#define RUNS_MAX 100
#define ELEM 8
#define MB 1e6
#define PATH_MAX_LEN 4096
#define SCENE_REL "tests/scenes/cornell-box/scene.pbrt"
#define BUF_MAX (64u << 20)

struct codec {
    const char *name;
    size_t (*enc)(uint8_t *dst, size_t cap, const double *src, size_t n, uint8_t *tmp);
    void (*dec)(double *dst, const uint8_t *src, size_t len, size_t n, uint8_t *tmp);
};

static size_t zstd_enc(uint8_t *dst, size_t cap, const double *src, size_t n, uint8_t *tmp)
{
    const uint8_t *s = (const uint8_t *)src;
    for (size_t i = 0; i < n; i++)
        for (int b = 0; b < ELEM; b++)
            tmp[b * n + i] = s[i * ELEM + b];
    return ZSTD_compress(dst, cap, tmp, n * ELEM, 1);
}

static void zstd_dec(double *dst, const uint8_t *src, size_t len, size_t n, uint8_t *tmp)
{
    ZSTD_decompress(tmp, n * ELEM, src, len);
    uint8_t *d = (uint8_t *)dst;
    for (size_t i = 0; i < n; i++)
        for (int b = 0; b < ELEM; b++)
            d[i * ELEM + b] = tmp[b * n + i];
}

static size_t blosc_enc_with(const char *comp, uint8_t *dst, size_t cap, const double *src,
                             size_t n)
{
    blosc_set_compressor(comp);
    int r = blosc_compress(1, BLOSC_SHUFFLE, ELEM, n * ELEM, src, dst, cap);
    return r > 0 ? (size_t)r : 0;
}

static size_t blosc_lz4_enc(uint8_t *dst, size_t cap, const double *src, size_t n, uint8_t *tmp)
{
    (void)tmp;
    return blosc_enc_with("lz4", dst, cap, src, n);
}

static size_t blosc_zstd_enc(uint8_t *dst, size_t cap, const double *src, size_t n, uint8_t *tmp)
{
    (void)tmp;
    return blosc_enc_with("zstd", dst, cap, src, n);
}

static void blosc_dec(double *dst, const uint8_t *src, size_t len, size_t n, uint8_t *tmp)
{
    (void)tmp;
    (void)len;
    blosc_decompress(src, dst, n * ELEM);
}

static size_t raw_enc(uint8_t *dst, size_t cap, const double *src, size_t n, uint8_t *tmp)
{
    (void)tmp;
    (void)cap;
    memcpy(dst, src, n * ELEM);
    return n * ELEM;
}

static void raw_dec(double *dst, const uint8_t *src, size_t len, size_t n, uint8_t *tmp)
{
    (void)tmp;
    (void)len;
    memcpy(dst, src, n * ELEM);
}

static const struct codec codecs[] = {
    {"raw (memcpy)", raw_enc, raw_dec},
    {"shuffle+zstd-1 (mcs_wire)", zstd_enc, zstd_dec},
    {"blosc lz4-1 shuffle", blosc_lz4_enc, blosc_dec},
    {"blosc zstd-1 shuffle", blosc_zstd_enc, blosc_dec},
};

static int render_tiles(struct mcs_stats tiles[TILES])
{
    const char *src = getenv("MCSTAT_SOURCE_DIR");
    char path[PATH_MAX_LEN], err[SCENE_ERR_LEN] = "";
    snprintf(path, sizeof path, "%s/%s", src ? src : ".", SCENE_REL);
    struct scene *sc = NULL;
    if (scene_load(path, &sc, err) != MCS_OK) {
        fprintf(stderr, "bench_wire: %s\n", err);
        return 1;
    }
    struct mcs_layout layout;
    mcs_layout_from_name("asm+mcl", &layout);
    struct render_params p = {.maxdepth = -1, .seed = 1, .layout = &layout};
    struct render_setup rs;
    char rerr[MCS_ERR_LEN] = "";
    if (render_setup_init(&rs, sc, &p, rerr) != MCS_OK) {
        fprintf(stderr, "bench_wire: %s\n", rerr);
        scene_destroy(&sc);
        return 1;
    }
    struct render_range range = {.first = 0, .count = SPP};
    struct render_options o = {.threads = 0};
    uint32_t fw = rs.job.camera.width, fh = rs.job.camera.height;
    for (int t = 0; t < TILES; t++) {
        /* Tiles spread over the frame: walls, light, boxes. */
        uint32_t x = (uint32_t)(t % 2) * (fw - TILE), y = (uint32_t)(t / 2) * (fh - TILE) / 2;
        mcs_stats_init(&tiles[t], &layout, TILE, TILE);
        if (render_rect(&rs.job, x, y, TILE, TILE, &range, &o, &tiles[t], NULL) != MCS_OK) {
            fprintf(stderr, "bench_wire: render_rect failed\n");
            return 1;
        }
    }
    render_setup_fini(&rs);
    scene_destroy(&sc);
    return 0;
}

static void bench_codec(const struct codec *c, struct mcs_stats tiles[TILES], int runs)
{
    size_t n = (size_t)TILE * TILE * tiles[0].layout.nplanes;
    size_t cap = n * ELEM * 2 + BLOSC_MAX_OVERHEAD;
    uint8_t *enc = malloc(cap), *tmp = malloc(n * ELEM);
    double *dec = malloc(n * ELEM);
    double *te = malloc(sizeof(double) * runs), *td = malloc(sizeof(double) * runs);
    size_t coded = 0;
    int exact = 1;
    for (int r = 0; r < runs; r++) {
        te[r] = td[r] = 0;
        coded = 0;
        for (int t = 0; t < TILES; t++) {
            double t0 = mcs_bench_cpu_s();
            size_t len = c->enc(enc, cap, tiles[t].acc, n, tmp);
            double t1 = mcs_bench_cpu_s();
            c->dec(dec, enc, len, n, tmp);
            double t2 = mcs_bench_cpu_s();
            te[r] += t1 - t0;
            td[r] += t2 - t1;
            coded += len;
            exact &= memcmp(dec, tiles[t].acc, n * ELEM) == 0;
        }
    }
    double raw = (double)n * ELEM * TILES;
    struct mcs_bench_summary se = mcs_bench_summarise(te, runs);
    struct mcs_bench_summary sd = mcs_bench_summarise(td, runs);
    printf("  %-28s ratio %.3f  encode %7.0f MB/s (min-max %.0f-%.0f)  decode %7.0f MB/s "
           "(%.0f-%.0f)%s\n",
           c->name, raw / (double)coded, raw / se.median / MB, raw / se.max / MB,
           raw / se.min / MB, raw / sd.median / MB, raw / sd.max / MB, raw / sd.min / MB,
           exact ? "" : "  NOT EXACT");
    free(enc);
    free(tmp);
    free(dec);
    free(te);
    free(td);
}

/* Whole TILE_RESULT frames: encode, frame check (checksum), decode into mcs_stats. */
static void bench_frames(struct mcs_stats tiles[TILES], int runs)
{
    double *te = malloc(sizeof(double) * runs), *td = malloc(sizeof(double) * runs);
    struct mcs_buf b;
    mcs_buf_init(&b, BUF_MAX);
    size_t payload = 0;
    char err[MCS_ERR_LEN];
    for (int r = 0; r < runs; r++) {
        te[r] = td[r] = 0;
        payload = 0;
        for (int t = 0; t < TILES; t++) {
            struct mcs_msg m = {.type = MCS_MSG_TILE_RESULT}, d;
            m.u.tile_result.tile = (struct mcs_msg_rect){0, 0, TILE, TILE};
            m.u.tile_result.stats = tiles[t];
            b.len = 0;
            double t0 = mcs_bench_cpu_s();
            mcs_wire_encode(&b, 1, 0, &m, err);
            double t1 = mcs_bench_cpu_s();
            struct mcs_proto_header h;
            size_t n;
            mcs_wire_frame_scan(b.data, b.len, MCS_PROTO_MAX_PAYLOAD, &h, &n, err);
            mcs_wire_decode(h.type, b.data + MCS_PROTO_HEADER_SIZE, h.payload_len, &d, err);
            double t2 = mcs_bench_cpu_s();
            mcs_msg_free(&d);
            te[r] += t1 - t0;
            td[r] += t2 - t1;
            payload += b.len;
        }
    }
    double raw = (double)TILE * TILE * TILES * (tiles[0].layout.nplanes * ELEM + sizeof(uint32_t));
    struct mcs_bench_summary se = mcs_bench_summarise(te, runs);
    struct mcs_bench_summary sd = mcs_bench_summarise(td, runs);
    printf("  TILE_RESULT frames: %.0f bytes each (raw statistics %.0f), encode %.0f MB/s, "
           "scan+decode %.0f MB/s of raw statistics\n",
           (double)payload / TILES, raw / TILES, raw / se.median / MB, raw / sd.median / MB);
    mcs_buf_fini(&b);
    free(te);
    free(td);
}

int main(int argc, char **argv)
{
    int runs;
    if (!mcs_bench_runs(argc, argv, RUNS_DEFAULT, RUNS_MAX, &runs))
        return 2;
    blosc_init();
    blosc_set_nthreads(1);
    struct mcs_stats tiles[TILES];
    if (render_tiles(tiles) != 0)
        return 1;
    printf("bench_wire: %d cornell-box tiles %dx%d, asm+mcl (%u planes), %d spp, %d runs\n",
           TILES, TILE, TILE, (unsigned)tiles[0].layout.nplanes, SPP, runs);
    for (size_t i = 0; i < sizeof(codecs) / sizeof(codecs[0]); i++)
        bench_codec(&codecs[i], tiles, runs);
    bench_frames(tiles, runs);
    for (int t = 0; t < TILES; t++)
        mcs_stats_fini(&tiles[t]);
    blosc_destroy();
    return 0;
}
