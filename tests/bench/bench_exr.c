/*
 * bench_exr: write and read time of lib/mcs_exr on a statistics-sized file.
 *
 * One 1024 × 1024 image with 40 float32 channels (160 MB raw, the size of a 1-megapixel
 * statistics EXR of a rich layout), written and read with ZIP (the default), NONE and PIZ. The
 * pixel data imitates finalized statistics: smooth per-channel structure times a noise factor,
 * so every float carries noisy low mantissa bits (ZIP gains little on real Monte Carlo data).
 * Reads decode into preallocated planes through the reader API (no allocation timed). Each
 * write and read runs once on one thread (the sequential baseline) and once on one thread per
 * online CPU (chunk-parallel compression / decompression, mcs_exr.c).
 *
 * Wall time (CLOCK_MONOTONIC: the work is I/O plus compression on several threads), median,
 * min and max of several runs after one warm-up, and the median process CPU time (all
 * threads: the work itself, which a busy shared machine does not inflate). The file lives in
 * $TMPDIR (default /tmp), so reads come from the page cache: this measures the codec, not the disk.
 * Usage: bench_exr [runs]  (default 5).
 *
 * bench_exr --frame STATS.exr [runs]: the statistics file's compression chosen by measurement
 * on a real file (DESIGN.md: ZIP unless another measures better). The frame is read once, then
 * written as a statistics EXR (mcs_exr_schema_write_frame) with ZIP, ZIPS, RLE and NONE, one
 * thread and all, and read back (mcs_exr_schema_read_frame, what `mcstat denoise` does):
 * size, write and read time, interleaved run by run.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include "mcs_bench.h"
#include "mcs_exr.h"
#include "mcs_exr_schema.h"
#include "mcs_frame.h"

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
            const double smooth = 1.5 + sin(2.0 * M_PI * fx * u) * cos(2.0 * M_PI * fy * v);
            const double noise = 1.0 + NOISE_REL * (2.0 * erand48(seed) - 1.0);
            p[y * BENCH_W + x] = (float)(smooth * noise);
        }
}

_Noreturn static void bench_die(const char *err)
{
    fprintf(stderr, "bench_exr: %s\n", err);
    exit(EXIT_FAILURE);
}

static void make_image(struct mcs_exr_image *img)
{
    unsigned short seed[3] = {0x3e, 0x11, 0x7a};
    char err[MCS_ERR_LEN];
    if (mcs_exr_image_init(img, BENCH_W, BENCH_H, err) != MCS_OK)
        bench_die(err);
    for (int c = 0; c < BENCH_CHANNELS; c++) {
        char name[NAME_BYTES];
        struct mcs_exr_channel *ch;
        snprintf(name, sizeof name, "t%d.var.%c", c / 3, "RGB"[c % 3]);
        if (mcs_exr_image_add_channel(img, name, MCS_EXR_FLOAT, NULL, &ch, err) != MCS_OK)
            bench_die(err);
        fill_plane(ch->data, c, seed);
    }
}

/* Process CPU seconds (all threads): the work done, whatever else the shared machine runs. */
static double process_cpu_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return (double)ts.tv_sec + (double)ts.tv_nsec / MCS_BENCH_NS_PER_S;
}

/* Wall and CPU seconds of each timed run of one case. */
struct timings {
    double wall[RUNS_MAX], cpu[RUNS_MAX];
};

static void time_write(const char *path, const struct mcs_exr_image *img,
                       enum mcs_exr_compression comp, uint32_t threads, struct timings *t, int i)
{
    const struct mcs_exr_write_opts o = {.compression = comp, .threads = threads};
    char err[MCS_ERR_LEN];
    const double w0 = mcs_bench_wall_s(), c0 = process_cpu_s();
    if (mcs_exr_write(path, img, &o, err) != MCS_OK)
        bench_die(err);
    t->wall[i] = mcs_bench_wall_s() - w0;
    t->cpu[i] = process_cpu_s() - c0;
}

/* Decode every channel into the (preallocated) planes of dst. */
static void time_read(const char *path, struct mcs_exr_image *dst, uint32_t threads,
                      struct timings *t, int i)
{
    const struct mcs_exr_limits lim = {.max_threads = threads};
    struct mcs_exr_reader *r = NULL;
    char err[MCS_ERR_LEN];
    const double w0 = mcs_bench_wall_s(), c0 = process_cpu_s();
    mcs_result res = mcs_exr_open(&r, path, &lim, err);
    for (uint32_t k = 0; k < dst->nchannels && res == MCS_OK; k++)
        res = mcs_exr_reader_set_target(r, dst->channels[k].name, dst->channels[k].data, 0, 0, err);
    if (res == MCS_OK)
        res = mcs_exr_reader_decode(r, err);
    mcs_exr_close(&r);
    if (res != MCS_OK)
        bench_die(err);
    t->wall[i] = mcs_bench_wall_s() - w0;
    t->cpu[i] = process_cpu_s() - c0;
}

static void report(const char *what, uint32_t threads, struct timings *t, int runs, double raw_mb)
{
    const struct mcs_bench_summary w = mcs_bench_summarise(t->wall, runs);
    const struct mcs_bench_summary c = mcs_bench_summarise(t->cpu, runs);
    printf(
        "  %-6s %2u thr: wall median %7.1f ms (min %7.1f, max %7.1f), %6.0f MB/s; cpu %7.1f ms\n",
        what, threads, 1e3 * w.median, 1e3 * w.min, 1e3 * w.max, raw_mb / w.median, 1e3 * c.median);
}

static void bench_compression(const char *path, struct mcs_exr_image *img,
                              struct mcs_exr_image *back, enum mcs_exr_compression comp, int runs)
{
    const double raw_mb = (double)BENCH_W * BENCH_H * BENCH_CHANNELS * sizeof(float) / BYTES_PER_MB;
    static struct timings tw1, twn, tr1, trn, warm;
    const long cpus = sysconf(_SC_NPROCESSORS_ONLN);
    const uint32_t threads = cpus > 1 ? (uint32_t)cpus : 1;
    time_write(path, img, comp, threads, &warm, 0);
    time_read(path, back, threads, &warm, 0);
    for (int i = 0; i < runs; i++) {
        time_write(path, img, comp, 1, &tw1, i);
        time_read(path, back, 1, &tr1, i);
        time_write(path, img, comp, threads, &twn, i);
        time_read(path, back, threads, &trn, i);
    }
    struct stat sb;
    const double file_mb = stat(path, &sb) == 0 ? (double)sb.st_size / BYTES_PER_MB : 0.0;
    if (memcmp(img->channels[0].data, back->channels[0].data, (size_t)BENCH_W * BENCH_H * 4))
        bench_die("read back differs");
    printf("%s: file %.1f MB (ratio %.2f)\n", mcs_exr_compression_name(comp), file_mb,
           file_mb > 0 ? raw_mb / file_mb : 0.0);
    report("write", 1, &tw1, runs, raw_mb);
    report("write", threads, &twn, runs, raw_mb);
    report("read", 1, &tr1, runs, raw_mb);
    report("read", threads, &trn, runs, raw_mb);
}

/* ---- a real statistics frame ---- */

#define FRAME_CODECS 4

static const enum mcs_exr_compression frame_codecs[FRAME_CODECS] = {
    MCS_EXR_COMPRESSION_ZIP, MCS_EXR_COMPRESSION_ZIPS, MCS_EXR_COMPRESSION_RLE,
    MCS_EXR_COMPRESSION_NONE};

static void frame_write(const char *path, const struct mcs_frame *f, enum mcs_exr_compression c,
                        uint32_t threads, struct timings *t, int i)
{
    const struct mcs_exr_write_opts o = {.compression = c, .threads = threads};
    char err[MCS_ERR_LEN];
    const double w0 = mcs_bench_wall_s(), c0 = process_cpu_s();
    if (mcs_exr_schema_write_frame(path, f, &o, err) != MCS_OK)
        bench_die(err);
    t->wall[i] = mcs_bench_wall_s() - w0;
    t->cpu[i] = process_cpu_s() - c0;
}

static void frame_read(const char *path, uint32_t threads, struct timings *t, int i)
{
    const struct mcs_exr_limits lim = {.max_threads = threads};
    struct mcs_frame f;
    char err[MCS_ERR_LEN];
    const double w0 = mcs_bench_wall_s(), c0 = process_cpu_s();
    if (mcs_exr_schema_read_frame(path, &lim, &f, err) != MCS_OK)
        bench_die(err);
    t->wall[i] = mcs_bench_wall_s() - w0;
    t->cpu[i] = process_cpu_s() - c0;
    mcs_frame_fini(&f);
}

static int frame_bench(const char *in, const char *path, int runs)
{
    struct mcs_frame f;
    char err[MCS_ERR_LEN];
    if (mcs_exr_schema_read_frame(in, NULL, &f, err) != MCS_OK)
        bench_die(err);
    const long cpus = sysconf(_SC_NPROCESSORS_ONLN);
    const uint32_t nthr[2] = {1, cpus > 1 ? (uint32_t)cpus : 1};
    static struct timings tw[FRAME_CODECS][2], tr[FRAME_CODECS][2];
    double mb[FRAME_CODECS] = {0};
    for (int i = 0; i <= runs; i++) { /* run 0 warms up */
        for (int c = 0; c < FRAME_CODECS; c++) {
            for (int h = 0; h < 2; h++) {
                frame_write(path, &f, frame_codecs[c], nthr[h], &tw[c][h], i > 0 ? i - 1 : 0);
                frame_read(path, nthr[h], &tr[c][h], i > 0 ? i - 1 : 0);
            }
            struct stat sb;
            mb[c] = stat(path, &sb) == 0 ? (double)sb.st_size / BYTES_PER_MB : 0.0;
        }
    }
    printf("bench_exr --frame %s: %ux%u, layout %s, %d runs interleaved (medians; CPU: all "
           "threads)\n\n| compression | file MB | write 1 thr wall / CPU s | write %u thr wall "
           "| read 1 thr wall / CPU s | read %u thr wall |\n|---|---|---|---|---|---|\n",
           in, f.width, f.height, f.layout.name, runs, nthr[1], nthr[1]);
    for (int c = 0; c < FRAME_CODECS; c++) {
        const double w1 = mcs_bench_summarise(tw[c][0].wall, runs).median;
        const double c1 = mcs_bench_summarise(tw[c][0].cpu, runs).median;
        const double wn = mcs_bench_summarise(tw[c][1].wall, runs).median;
        const double r1 = mcs_bench_summarise(tr[c][0].wall, runs).median;
        const double rc1 = mcs_bench_summarise(tr[c][0].cpu, runs).median;
        const double rn = mcs_bench_summarise(tr[c][1].wall, runs).median;
        printf("| %s | %.1f | %.2f / %.2f | %.2f | %.2f / %.2f | %.2f |\n",
               mcs_exr_compression_name(frame_codecs[c]), mb[c], w1, c1, wn, r1, rc1, rn);
    }
    unlink(path);
    mcs_frame_fini(&f);
    return EXIT_SUCCESS;
}

int main(int argc, char **argv)
{
    if (argc >= 3 && strcmp(argv[1], "--frame") == 0) {
        int fruns = RUNS_DEFAULT;
        if (argc > 3 && !mcs_bench_runs(argc - 2, argv + 2, RUNS_DEFAULT, RUNS_MAX, &fruns))
            return EXIT_FAILURE;
        const char *tmp = getenv("TMPDIR");
        char path[PATH_BYTES];
        snprintf(path, sizeof path, "%s/bench_exr_%ld.exr", tmp && *tmp ? tmp : "/tmp",
                 (long)getpid());
        return frame_bench(argv[2], path, fruns);
    }
    int runs;
    if (!mcs_bench_runs(argc, argv, RUNS_DEFAULT, RUNS_MAX, &runs))
        return EXIT_FAILURE;
    const char *tmp = getenv("TMPDIR");
    char path[PATH_BYTES];
    snprintf(path, sizeof path, "%s/bench_exr_%ld.exr", tmp && *tmp ? tmp : "/tmp", (long)getpid());
    struct mcs_exr_image img, back;
    make_image(&img);
    make_image(&back);
    printf("bench_exr: %dx%d, %d float32 channels, %d runs (wall: median, min, max; cpu: median of "
           "all threads)\n",
           BENCH_W, BENCH_H, BENCH_CHANNELS, runs);
    bench_compression(path, &img, &back, MCS_EXR_COMPRESSION_ZIP, runs);
    bench_compression(path, &img, &back, MCS_EXR_COMPRESSION_NONE, runs);
    bench_compression(path, &img, &back, MCS_EXR_COMPRESSION_PIZ, runs);
    unlink(path);
    mcs_exr_image_fini(&back);
    mcs_exr_image_fini(&img);
    return EXIT_SUCCESS;
}
