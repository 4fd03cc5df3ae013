/*
 * bench_bytes: bytes per pixel that each variant's layout costs on the wire and on disk, per
 * scene, with real rendered tiles, beside the float32 figures of ALGORITHM.md §8.2.
 *
 * Per scene, the worker's own decision (scene_needs_analyse: the G-buffer features and the
 * radiance channels the scene needs) picks the layout of every variant (mcs_layout_for_variant
 * with those features; channel mask R for a grey scene, whose tiles then accumulate in grey
 * mode, mcs_stats_grey_begin). The frame (RES², SPP spp, seed 1) is rendered tile by tile
 * (TILE², the daemon's default tile) and each tile is encoded as a whole TILE_RESULT frame
 * (mcs_wire_encode, header included) twice: raw blocks only, and with shuffle+zstd, the
 * default. The merged frame is written as the job's stats.exr (mcs_exr_schema_write_frame,
 * ZIP). Columns, bytes per pixel:
 *   f32      mcs_layout_bytes_f32 (float32 planes + 4-byte count: the EXR's and kernels' size)
 *   §8.2     ALGORITHM.md §8.2's total (float32, G-buffer included), "-" where it has none
 *   f64      mcs_layout_bytes_f64 (double planes + uint32 count: a raw wire record)
 *   raw      TILE_RESULT frames with raw blocks, per pixel
 *   zstd     TILE_RESULT frames with shuffle+zstd, per pixel, and zstd/raw
 *   exr      stats.exr file size per pixel
 * Usage (from the repository root): bench_bytes [spp]
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "mcs_exr_schema.h"
#include "mcs_frame.h"
#include "mcs_layout.h"
#include "mcs_stats.h"
#include "mcs_variant.h"
#include "mcs_wire.h"
#include "render.h"
#include "scene.h"
#include "scene_needs.h"

#define RES         128 /* film side, pixels */
#define TILE        64  /* the daemon's default tile_size */
#define SPP_DEFAULT 32  /* one adaptive iteration's mean spp */
#define SPP_MAX     4096
#define SEED        1
#define BUF_MAX     (size_t)(1u << 30)
#define PATH_LEN    4096
#define NO_FIGURE   0 /* §8.2 gives no total for this variant */

struct bench_scene {
    const char *label, *path;
};

static const struct bench_scene scenes[] = {
    {"grey (furnace)", "tests/scenes/furnace/scene.pbrt"},
    {"constant albedo (one-albedo)", "tests/scenes/one-albedo/scene.pbrt"},
    {"all varying (one-albedo/varied)", "tests/scenes/one-albedo/varied.pbrt"},
};

/* ALGORITHM.md §8.2's "Total incl. G-buf" column (float32, bytes per pixel), by variant. */
static unsigned paper_total(enum mcs_variant v)
{
    switch (v) {
    case MCS_VARIANT_NOISY:
        return 12;
    case MCS_VARIANT_MOON:
        return 52;
    case MCS_VARIANT_STATMC:
    case MCS_VARIANT_M:
        return 76;
    case MCS_VARIANT_MC:
    case MCS_VARIANT_ASM_M:
    case MCS_VARIANT_ASM_MC:
        return 124;
    case MCS_VARIANT_MCL:
    case MCS_VARIANT_ASM_MCL:
    case MCS_VARIANT_ASN_MCL:
    case MCS_VARIANT_MT3:
    case MCS_VARIANT_MT3_JB:
        return 196;
    case MCS_VARIANT_MT1:
        return 124;
    case MCS_VARIANT_MT2:
        return 208;
    case MCS_VARIANT_MT4:
        return 364;
    case MCS_VARIANT_MT5:
        return 532;
    default:
        return NO_FIGURE;
    }
}

static void die(const char *what, const char *why)
{
    fprintf(stderr, "bench_bytes: %s: %s\n", what, why);
    exit(1);
}

/* Bytes of one encoded TILE_RESULT frame of st. */
static size_t frame_bytes(const struct mcs_stats *st, uint32_t x0, uint32_t y0, bool raw)
{
    struct mcs_buf b;
    mcs_buf_init(&b, BUF_MAX);
    struct mcs_msg m = {.type = MCS_MSG_TILE_RESULT};
    m.u.tile_result.tile = (struct mcs_msg_rect){x0, y0, st->width, st->height};
    m.u.tile_result.stats = *st;
    m.u.tile_result.raw_blocks = raw;
    char err[MCS_ERR_LEN] = "";
    if (mcs_wire_encode(&b, 1, 0, &m, err) != MCS_OK)
        die("encode", err);
    const size_t n = b.len;
    mcs_buf_fini(&b);
    return n;
}

struct sizes {
    size_t raw, zstd, exr;
};

/* Render the frame tile by tile, encode every tile both ways, write the merged stats.exr. */
static void measure(const struct render_job *job, const struct mcs_layout *l, uint32_t spp,
                    const char *exr_path, struct sizes *out)
{
    struct mcs_stats frame;
    if (mcs_stats_init(&frame, l, RES, RES) != MCS_OK)
        die("accumulators", "out of memory");
    const struct render_range range = {.first = 0, .count = spp};
    const struct render_options o = {0};
    *out = (struct sizes){0};
    for (uint32_t y = 0; y < RES; y += TILE)
        for (uint32_t x = 0; x < RES; x += TILE) {
            struct mcs_stats t;
            mcs_result rc = mcs_stats_init(&t, l, TILE, TILE);
            if (rc == MCS_OK && l->channels == MCS_LAYOUT_CHANNELS_R)
                rc = mcs_stats_grey_begin(&t);
            if (rc == MCS_OK)
                rc = render_rect(job, x, y, TILE, TILE, &range, &o, &t, NULL);
            if (rc != MCS_OK)
                die("render", mcs_strerror(rc));
            out->raw += frame_bytes(&t, x, y, true);
            out->zstd += frame_bytes(&t, x, y, false);
            rc = mcs_stats_merge(&frame, x, y, &t);
            mcs_stats_fini(&t);
            if (rc != MCS_OK)
                die("merge", mcs_strerror(rc));
        }
    struct mcs_frame f;
    char err[MCS_ERR_LEN] = "";
    mcs_result rc = mcs_frame_init(&f, l, RES, RES);
    if (rc == MCS_OK)
        rc = mcs_frame_from_stats(&frame, mcs_frame_choose_scale(&frame), &f);
    if (rc == MCS_OK)
        rc = mcs_exr_schema_write_frame(exr_path, &f, NULL, err);
    struct stat sb;
    if (rc != MCS_OK || stat(exr_path, &sb) != 0)
        die("stats.exr", err[0] ? err : mcs_strerror(rc));
    out->exr = (size_t)sb.st_size;
    unlink(exr_path);
    mcs_frame_fini(&f);
    mcs_stats_fini(&frame);
}

/* The layout of variant v on a scene that needs `needs`. 0 when the variant has none. */
static int scene_layout(enum mcs_variant v, const struct scene_needs *needs, struct mcs_layout *l)
{
    if (mcs_layout_for_variant(v, needs->features, l) != MCS_OK)
        return 0;
    l->channels = needs->channels;
    char err[MCS_ERR_LEN] = "";
    if (mcs_layout_finish(l, err) != MCS_OK)
        die("layout", err);
    return 1;
}

static void bench_scene(const struct bench_scene *s, uint32_t spp, const char *exr_path)
{
    char err[SCENE_ERR_LEN] = "";
    struct scene *sc = NULL;
    if (access(s->path, R_OK) != 0 || scene_load(s->path, &sc, err) != MCS_OK) {
        printf("%s: SKIPPED (%s)\n", s->label, err[0] ? err : "absent");
        return;
    }
    struct scene_needs needs;
    scene_needs_analyse(sc, &needs);
    printf("%s: %s, %dx%d, %u spp, tiles %d²; features%s%s; channels %s%s%s\n", s->label, s->path,
           RES, RES, (unsigned)spp, TILE, needs.features & MCS_FEATURE_ALBEDO ? " albedo" : "",
           needs.features & MCS_FEATURE_NORMAL ? " normal" : "",
           needs.channels == MCS_LAYOUT_CHANNELS_R ? "R" : "RGB",
           needs.why[0] ? "; left out: " : "", needs.why);
    printf("  %-9s %5s %5s %5s %8s %8s %6s %8s\n", "variant", "f32", "§8.2", "f64", "raw", "zstd",
           "z/raw", "exr");
    for (int v = 0; v < MCS_VARIANT_COUNT; v++) {
        struct mcs_layout l;
        if (!scene_layout((enum mcs_variant)v, &needs, &l))
            continue;
        struct render_setup rs;
        const struct render_params p = {
            .width = RES, .height = RES, .maxdepth = -1, .seed = SEED, .layout = &l};
        char rerr[MCS_ERR_LEN] = "";
        if (render_setup_init(&rs, sc, &p, rerr) != MCS_OK)
            die(s->path, rerr);
        struct sizes z;
        measure(&rs.job, &l, spp, exr_path, &z);
        render_setup_fini(&rs);
        const double px = (double)RES * RES;
        const unsigned paper = paper_total((enum mcs_variant)v);
        char paper_s[16] = "-";
        if (paper != NO_FIGURE)
            snprintf(paper_s, sizeof paper_s, "%u", paper);
        printf("  %-9s %5zu %5s %5zu %8.1f %8.1f %6.3f %8.1f\n",
               mcs_variant_name((enum mcs_variant)v), mcs_layout_bytes_f32(&l), paper_s,
               mcs_layout_bytes_f64(&l), (double)z.raw / px, (double)z.zstd / px,
               (double)z.zstd / (double)z.raw, (double)z.exr / px);
        fflush(stdout);
    }
    scene_destroy(&sc);
}

int main(int argc, char **argv)
{
    uint32_t spp = SPP_DEFAULT;
    if (argc > 1) {
        char *end;
        const long v = strtol(argv[1], &end, 10);
        if (*end || end == argv[1] || v < 1 || v > SPP_MAX) {
            fprintf(stderr, "usage: %s [spp 1..%d]\n", argv[0], SPP_MAX);
            return 2;
        }
        spp = (uint32_t)v;
    }
    char exr_path[PATH_LEN];
    const char *tmp = getenv("TMPDIR");
    snprintf(exr_path, sizeof exr_path, "%s/bench_bytes_%ld.exr", tmp && *tmp ? tmp : "/tmp",
             (long)getpid());
    for (size_t i = 0; i < sizeof scenes / sizeof scenes[0]; i++)
        bench_scene(&scenes[i], spp, exr_path);
    return 0;
}
