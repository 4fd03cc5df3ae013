/*
 * bench_stats: throughput of lib/mcs_stats' two hot paths.
 *
 *   add    ns per sample, per layout: a worker-sized tile, every pixel receiving its samples in
 *          a row (as the tile renderer hands them over), samples drawn from a pre-generated
 *          pool so that no random-number cost is timed.
 *   merge  GB/s of source accumulator data (uint64 count + record doubles per pixel) merged
 *          into a frame: tiles into a frame that does not fit in cache (the daemon's case),
 *          and one cache-resident tile into another (the arithmetic alone).
 *   finalize  ns per pixel of mcs_frame_from_stats (every plane of the layout to float32), and
 *          of mcs_stats_moments + mcs_moments_derive over every transform and channel.
 *
 * Each figure is the median of several timed runs after one warm-up run, in thread CPU time;
 * min and max are printed too because the machine is shared.
 * Usage: bench_stats [runs]   (default RUNS_DEFAULT)
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "mcs_bench.h"
#include "mcs_frame.h"
#include "mcs_stats.h"

#define RUNS_DEFAULT     9
#define RUNS_MAX         101
#define TILE_PX          64   /* tile edge, pixels (a worker lease's tile) */
#define ADD_SPP          64   /* samples per pixel per timed run */
#define POOL_SAMPLES     4096 /* pre-generated samples (a power of two) */
#define POOL_ZERO        0.15 /* share of zero-radiance samples in the pool */
#define POOL_FIREFLY     0.01 /* share of fireflies */
#define FIREFLY_SCALE    1e4
#define FRAME_W          1024 /* merge target: 1024 × 512 MCL pixels ≈ 214 MB, out of cache */
#define FRAME_H          512
#define MERGE_INNER_REPS 64 /* cache-resident merges per timed run */
#define BYTES_PER_GB     1e9
#define FINAL_PX         256 /* finalize benchmark: 256 × 256 pixels */
#define FINAL_SPP        8

static void fill_pool(struct mcs_sample *pool)
{
    unsigned short seed[3] = {0xbe, 0x9c, 0x42};
    for (int i = 0; i < POOL_SAMPLES; i++) {
        struct mcs_sample *s = &pool[i];
        const double p = erand48(seed);
        for (int c = 0; c < MCS_CHANNELS; c++) {
            const double e = -log(1.0 - erand48(seed));
            s->rgb[c] = p < POOL_ZERO ? 0.0 : p < POOL_ZERO + POOL_FIREFLY ? FIREFLY_SCALE * e : e;
        }
        s->u = erand48(seed);
        s->v = erand48(seed);
        for (int c = 0; c < 3; c++) {
            s->albedo[c] = (float)erand48(seed);
            s->normal[c] = (float)(2.0 * erand48(seed) - 1.0);
        }
        s->depth = (float)(100.0 * erand48(seed));
    }
}

/* One pass of ADD_SPP samples into every pixel of the tile; returns seconds. */
static double add_pass(struct mcs_stats *st, const struct mcs_sample *pool)
{
    uint32_t next = 0;
    mcs_stats_clear(st);
    const double t0 = mcs_bench_cpu_s();
    for (uint32_t y = 0; y < TILE_PX; y++)
        for (uint32_t x = 0; x < TILE_PX; x++)
            for (int k = 0; k < ADD_SPP; k++)
                mcs_stats_add(st, x, y, &pool[next++ & (POOL_SAMPLES - 1)]);
    return mcs_bench_cpu_s() - t0;
}

static int bench_add(const char *name, const struct mcs_sample *pool, int runs)
{
    struct mcs_layout l;
    struct mcs_stats st;
    double ns[RUNS_MAX];
    if (mcs_layout_from_name(name, &l) != MCS_OK || mcs_stats_init(&st, &l, TILE_PX, TILE_PX))
        return 1;
    add_pass(&st, pool); /* warm-up: page faults, caches */
    for (int r = 0; r < runs; r++)
        ns[r] = add_pass(&st, pool) * MCS_BENCH_NS_PER_S / ((double)TILE_PX * TILE_PX * ADD_SPP);
    const struct mcs_bench_summary s = mcs_bench_summarise(ns, runs);
    printf("add    %-8s %3u planes  %6.1f ns/sample  (min %.1f, max %.1f)\n", name, l.nplanes,
           s.median, s.min, s.max);
    mcs_stats_fini(&st);
    return 0;
}

static size_t stats_bytes(const struct mcs_stats *st)
{
    return (size_t)st->width * st->height *
           (sizeof(uint64_t) + st->layout.nplanes * sizeof(double));
}

static void fill_tile(struct mcs_stats *tile, const struct mcs_sample *pool, int spp)
{
    uint32_t next = 0;
    for (uint32_t y = 0; y < tile->height; y++)
        for (uint32_t x = 0; x < tile->width; x++)
            for (int k = 0; k < spp; k++)
                mcs_stats_add(tile, x, y, &pool[next++ & (POOL_SAMPLES - 1)]);
}

/* Tiles into a frame out of cache: src bytes merged per second. */
static double merge_frame_pass(struct mcs_stats *frame, const struct mcs_stats *tile)
{
    const double t0 = mcs_bench_cpu_s();
    for (uint32_t y = 0; y < FRAME_H; y += TILE_PX)
        for (uint32_t x = 0; x < FRAME_W; x += TILE_PX)
            if (mcs_stats_merge(frame, x, y, tile) != MCS_OK)
                return -1.0;
    const double dt = mcs_bench_cpu_s() - t0;
    const double tiles = (double)(FRAME_W / TILE_PX) * (FRAME_H / TILE_PX);
    return tiles * (double)stats_bytes(tile) / dt / BYTES_PER_GB;
}

/* One cache-resident tile merged into another, MERGE_INNER_REPS times. */
static double merge_cached_pass(struct mcs_stats *dst, const struct mcs_stats *tile)
{
    const double t0 = mcs_bench_cpu_s();
    for (int r = 0; r < MERGE_INNER_REPS; r++)
        if (mcs_stats_merge(dst, 0, 0, tile) != MCS_OK)
            return -1.0;
    const double dt = mcs_bench_cpu_s() - t0;
    return MERGE_INNER_REPS * (double)stats_bytes(tile) / dt / BYTES_PER_GB;
}

static int bench_merge(const char *name, const struct mcs_sample *pool, int runs)
{
    struct mcs_layout l;
    struct mcs_stats tile, dst, frame;
    double gbs[RUNS_MAX], gbc[RUNS_MAX];
    const int spp = 4;
    if (mcs_layout_from_name(name, &l) != MCS_OK)
        return 1;
    if (mcs_stats_init(&tile, &l, TILE_PX, TILE_PX) || mcs_stats_init(&dst, &l, TILE_PX, TILE_PX))
        return 1;
    if (mcs_stats_init(&frame, &l, FRAME_W, FRAME_H)) {
        fprintf(stderr, "merge: no memory for the frame\n");
        return 1;
    }
    fill_tile(&tile, pool, spp);
    fill_tile(&dst, pool + 1, spp);
    merge_frame_pass(&frame, &tile); /* warm-up: first touch of the frame's pages */
    merge_cached_pass(&dst, &tile);
    for (int r = 0; r < runs; r++) {
        gbs[r] = merge_frame_pass(&frame, &tile);
        gbc[r] = merge_cached_pass(&dst, &tile);
    }
    const struct mcs_bench_summary f = mcs_bench_summarise(gbs, runs),
                                   c = mcs_bench_summarise(gbc, runs);
    printf("merge  %-8s %3zu B/px   frame %5.2f GB/s (min %.2f, max %.2f);  "
           "cached %5.2f GB/s (min %.2f, max %.2f)\n",
           name, stats_bytes(&tile) / ((size_t)TILE_PX * TILE_PX), f.median, f.min, f.max, c.median,
           c.min, c.max);
    mcs_stats_fini(&tile);
    mcs_stats_fini(&dst);
    mcs_stats_fini(&frame);
    return 0;
}

/* Every transform and channel of every pixel through moments + derive; returns seconds. */
static double derive_pass(const struct mcs_stats *st, double *sink)
{
    const int has_cov = mcs_layout_has_covariance(&st->layout);
    const double t0 = mcs_bench_cpu_s();
    for (uint32_t y = 0; y < st->height; y++)
        for (uint32_t x = 0; x < st->width; x++)
            for (uint32_t k = 0; k < st->layout.ntransforms; k++)
                for (uint32_t c = 0; c < MCS_CHANNELS; c++) {
                    struct mcs_moments m;
                    struct mcs_derived d;
                    mcs_stats_moments(st, x, y, k, c, &m);
                    mcs_moments_derive(st->count[y * st->width + x], &m, has_cov, &d);
                    *sink += d.jb + d.se2; /* keep the work observable */
                }
    return mcs_bench_cpu_s() - t0;
}

static int bench_finalize(const char *name, const struct mcs_sample *pool, int runs)
{
    struct mcs_layout l;
    struct mcs_stats st;
    struct mcs_frame f;
    double tf[RUNS_MAX], td[RUNS_MAX], sink = 0.0;
    const double px = (double)FINAL_PX * FINAL_PX;
    if (mcs_layout_from_name(name, &l) != MCS_OK || mcs_stats_init(&st, &l, FINAL_PX, FINAL_PX))
        return 1;
    if (mcs_frame_init(&f, &l, FINAL_PX, FINAL_PX) != MCS_OK) {
        mcs_stats_fini(&st);
        return 1;
    }
    fill_tile(&st, pool, FINAL_SPP);
    const double scale = mcs_frame_choose_scale(&st);
    for (int r = 0; r <= runs; r++) { /* run 0 is the warm-up */
        const double t0 = mcs_bench_cpu_s();
        if (mcs_frame_from_stats(&st, scale, &f) != MCS_OK)
            return 1;
        const double dt = mcs_bench_cpu_s() - t0;
        const double dd = derive_pass(&st, &sink);
        if (r > 0) {
            tf[r - 1] = dt * MCS_BENCH_NS_PER_S / px;
            td[r - 1] = dd * MCS_BENCH_NS_PER_S / px;
        }
    }
    const struct mcs_bench_summary a = mcs_bench_summarise(tf, runs);
    const struct mcs_bench_summary b = mcs_bench_summarise(td, runs);
    printf("final  %-8s from_stats %6.1f ns/px (min %.1f);  moments+derive %6.1f ns/px (min %.1f)"
           "%s\n",
           name, a.median, a.min, b.median, b.min, sink == 0.0 ? " (?)" : "");
    mcs_frame_fini(&f);
    mcs_stats_fini(&st);
    return 0;
}

int main(int argc, char **argv)
{
    static const char *const add_layouts[] = {"mcl", "noisy", "m", "mc", "statmc", "mt5"};
    static const char *const merge_layouts[] = {"mcl", "mt5"};
    int runs;
    if (!mcs_bench_runs(argc, argv, RUNS_DEFAULT, RUNS_MAX, &runs))
        return 2;
    struct mcs_sample *pool = calloc(POOL_SAMPLES + 1, sizeof *pool);
    if (!pool)
        return 1;
    fill_pool(pool);
    pool[POOL_SAMPLES] = pool[0];
    printf("bench_stats: median of %d runs (thread CPU time); tile %dx%d, %d spp per add run\n",
           runs, TILE_PX, TILE_PX, ADD_SPP);
    int rc = 0;
    for (size_t i = 0; i < sizeof add_layouts / sizeof add_layouts[0]; i++)
        rc |= bench_add(add_layouts[i], pool, runs);
    for (size_t i = 0; i < sizeof merge_layouts / sizeof merge_layouts[0]; i++)
        rc |= bench_merge(merge_layouts[i], pool, runs);
    for (size_t i = 0; i < sizeof merge_layouts / sizeof merge_layouts[0]; i++)
        rc |= bench_finalize(merge_layouts[i], pool, runs);
    free(pool);
    return rc;
}
