/*
 * bench_exr: write and read time of lib/mcs_exr on a statistics-sized file.
 *
 * One 1024 × 1024 image with 40 float32 channels (160 MB raw, the size of a 1-megapixel
 * statistics EXR of a rich layout), written and read with ZIP (the default) and NONE. The
 * pixel data imitates finalized statistics: smooth per-channel structure times a noise factor,
 * so every float carries noisy low mantissa bits (ZIP gains little on real Monte Carlo data).
 * Reads decode into preallocated planes through the reader API (no allocation timed). Each
 * write and read runs once on one OpenMP thread (the sequential baseline) and once on all of
 * them (chunk-parallel compression / decompression, mcs_exr.c).
 *
 * Wall time (CLOCK_MONOTONIC: the work is I/O plus compression on several threads), median,
 * min and max of several runs after one warm-up. The file lives in $TMPDIR (default /tmp), so
 * reads come from the page cache: this measures the codec, not the disk.
 * Usage: bench_exr [runs]  (default 5).
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#ifdef _OPENMP
#include <omp.h>
#endif

#include "mcs_bench.h"
#include "mcs_exr.h"

#define RUNS_DEFAULT   5
#define RUNS_MAX       51
#define BENCH_W        1024
#define BENCH_H        1024
#define BENCH_CHANNELS 40
#define NOISE_REL      0.2 /* relative amplitude of the per-pixel noise factor */
#define BYTES_PER_MB   1e6
#define PATH_BYTES     4096
#define NAME_BYTES     32

static void fill_plane(float *p, int c, unsigned short seed[3])
{
    const double fx = 1.0 + c % 5, fy = 1.0 + c % 3;
    for (size_t y = 0; y < BENCH_H; y++)
        for (size_t x = 0; x < BENCH_W; x++) {
            const double u = (double)x / BENCH_W, v = (double)y / BENCH_H;
            const double smooth = 1.5 + sin(6.283 * fx * u) * cos(6.283 * fy * v);
            const double noise = 1.0 + NOISE_REL * (2.0 * erand48(seed) - 1.0);
            p[y * BENCH_W + x] = (float)(smooth * noise);
        }
}

static int bench_fail(const char *err)
{
    fprintf(stderr, "bench_exr: %s\n", err);
    return -1;
}

static int make_image(struct mcs_exr_image *img)
{
    unsigned short seed[3] = {0x3e, 0x11, 0x7a};
    char err[MCS_ERR_LEN];
    if (mcs_exr_image_init(img, BENCH_W, BENCH_H, err) != MCS_OK)
        return bench_fail(err);
    for (int c = 0; c < BENCH_CHANNELS; c++) {
        char name[NAME_BYTES];
        struct mcs_exr_channel *ch;
        snprintf(name, sizeof name, "t%d.var.%c", c / 3, "RGB"[c % 3]);
        if (mcs_exr_image_add_channel(img, name, MCS_EXR_FLOAT, NULL, &ch, err) != MCS_OK)
            return bench_fail(err);
        fill_plane(ch->data, c, seed);
    }
    return 0;
}

static double time_write(const char *path, const struct mcs_exr_image *img,
                         enum mcs_exr_compression comp)
{
    const struct mcs_exr_write_opts o = {.compression = comp};
    char err[MCS_ERR_LEN];
    const double t0 = mcs_bench_wall_s();
    if (mcs_exr_write(path, img, &o, err) != MCS_OK) {
        fprintf(stderr, "bench_exr: %s\n", err);
        exit(EXIT_FAILURE);
    }
    return mcs_bench_wall_s() - t0;
}

/* Decode every channel into the (preallocated) planes of dst. */
static double time_read(const char *path, struct mcs_exr_image *dst)
{
    struct mcs_exr_reader *r = NULL;
    char err[MCS_ERR_LEN];
    const double t0 = mcs_bench_wall_s();
    mcs_result res = mcs_exr_open(&r, path, NULL, err);
    for (uint32_t i = 0; i < dst->nchannels && res == MCS_OK; i++)
        res = mcs_exr_reader_set_target(r, dst->channels[i].name, dst->channels[i].data, 0, 0, err);
    if (res == MCS_OK)
        res = mcs_exr_reader_decode(r, err);
    mcs_exr_close(&r);
    if (res != MCS_OK) {
        fprintf(stderr, "bench_exr: %s\n", err);
        exit(EXIT_FAILURE);
    }
    return mcs_bench_wall_s() - t0;
}

static void report(const char *what, double *t, int runs, double raw_mb)
{
    const struct mcs_bench_summary s = mcs_bench_summarise(t, runs);
    printf("  %-24s median %7.1f ms  (min %7.1f, max %7.1f)  %6.0f MB/s raw\n", what,
           1e3 * s.median, 1e3 * s.min, 1e3 * s.max, raw_mb / s.median);
}

static void set_threads(int n)
{
#ifdef _OPENMP
    omp_set_num_threads(n);
#else
    (void)n;
#endif
}

static void bench_compression(const char *path, struct mcs_exr_image *img,
                              struct mcs_exr_image *back, enum mcs_exr_compression comp, int runs)
{
    const double raw_mb = (double)BENCH_W * BENCH_H * BENCH_CHANNELS * sizeof(float) / BYTES_PER_MB;
    double tw1[RUNS_MAX], twn[RUNS_MAX], tr1[RUNS_MAX], trn[RUNS_MAX];
    int threads = 1;
#ifdef _OPENMP
    threads = omp_get_max_threads();
#endif
    time_write(path, img, comp); /* warm-up */
    time_read(path, back);
    for (int i = 0; i < runs; i++) {
        set_threads(1);
        tw1[i] = time_write(path, img, comp);
        tr1[i] = time_read(path, back);
        set_threads(threads);
        twn[i] = time_write(path, img, comp);
        trn[i] = time_read(path, back);
    }
    struct stat sb;
    const double file_mb = stat(path, &sb) == 0 ? (double)sb.st_size / BYTES_PER_MB : 0.0;
    if (memcmp(img->channels[0].data, back->channels[0].data, (size_t)BENCH_W * BENCH_H * 4)) {
        fprintf(stderr, "bench_exr: read back differs\n");
        exit(EXIT_FAILURE);
    }
    char what[NAME_BYTES * 2];
    printf("%s: file %.1f MB (ratio %.2f)\n", mcs_exr_compression_name(comp), file_mb,
           file_mb > 0 ? raw_mb / file_mb : 0.0);
    report("write, 1 thread", tw1, runs, raw_mb);
    snprintf(what, sizeof what, "write, %d threads", threads);
    report(what, twn, runs, raw_mb);
    report("read, 1 thread", tr1, runs, raw_mb);
    snprintf(what, sizeof what, "read, %d threads", threads);
    report(what, trn, runs, raw_mb);
}

int main(int argc, char **argv)
{
    int runs;
    if (!mcs_bench_runs(argc, argv, RUNS_DEFAULT, RUNS_MAX, &runs))
        return EXIT_FAILURE;
    const char *tmp = getenv("TMPDIR");
    char path[PATH_BYTES];
    snprintf(path, sizeof path, "%s/bench_exr_%ld.exr", tmp && *tmp ? tmp : "/tmp", (long)getpid());
    struct mcs_exr_image img, back;
    if (make_image(&img) != 0 || make_image(&back) != 0)
        return EXIT_FAILURE;
    printf("bench_exr: %dx%d, %d float32 channels, %d runs (median, min, max wall time)\n", BENCH_W,
           BENCH_H, BENCH_CHANNELS, runs);
    bench_compression(path, &img, &back, MCS_EXR_COMPRESSION_ZIP, runs);
    bench_compression(path, &img, &back, MCS_EXR_COMPRESSION_NONE, runs);
    unlink(path);
    mcs_exr_image_fini(&back);
    mcs_exr_image_fini(&img);
    return EXIT_SUCCESS;
}
