/*
 * bench_denoise: the denoise engine's figures for tests/bench/RESULTS.md ("Denoise").
 *
 *   peak      fp32 FMA peak of this machine, all online cores (12 independent AVX-512 FMA
 *             chains per thread; AVX2 when AVX-512 is absent), best of several tries, measured
 *             before and after the kernels in the same run;
 *   start-up  engine creation in a fresh process with an empty and then a warm PoCL cache:
 *             platform + context, program build, kernel creation and the warm-up launches
 *             (PoCL compiles each kernel at its first launch), for MCL alone and all variants;
 *   kernels   MCL and StatMC on an N² frame (default 1024², radius 20) through the OpenCL
 *             engine and through the C reference (OpenMP) in the same run: milliseconds per
 *             megapixel per pass (median of the timed runs), the floating-point operations the
 *             kernels execute (counted from kernels/filter.cl), their share of the FMA peak, the
 *             reference/OpenCL ratio, and a bit-for-bit check of the two outputs;
 *   sweep     (--sweep) the same MCL run with other OpenCL build options;
 *   A/B       (--ab-vec N and/or --ab-kernel-dir DIR) MCL and StatMC on two OpenCL engines,
 *             the default one (A) and one with N lanes per work-item or kernels from DIR (B),
 *             run after run interleaved: median process CPU and wall ms per megapixel of the
 *             passes, B/A, and how many output values differ. --ab-fuse: A runs passes U and
 *             L as two kernels, B as one fused kernel (the default), both with the result
 *             EXR's variance (as mcstat denoise and the daemon run them), MCL and asm+mcl.
 *   budget    (--budget) the daemon's variance entry for asm+mcl (pack, pass U, total), then
 *             the whole-pipeline and the budget's pack alone, interleaved; --pack-only: those
 *             two packs alone, wall and process CPU, without an engine (to profile pack).
 *
 * Wall-clock times: the engine uses every core. The machine is shared, so medians and ratios
 * within one run are what to quote. Usage:
 *   bench_denoise [--size N | --input STATS.exr] [--runs R] [--ref-runs R] [--no-ref] [--sweep]
 *                 [--no-startup] [--kernel-dir DIR] [--ab-vec N] [--ab-kernel-dir DIR]
 *                 [--budget] [--ab-fuse] [--pack-only]
 *   bench_denoise --alternatives WORKDIR --shared SHARED_DIR     (ALGORITHM.md §12.1 study)
 */
#include <errno.h>
#include <ftw.h>
#include <immintrin.h>
#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "dn_kernels.h"
#include "engine.h"
#include "mcs_bench.h"
#include "mcs_exr_schema.h"
#include "mcs_frame.h"
#include "mcs_log.h"
#include "mcs_metrics.h"
#include "mcs_stats.h"

#define SIZE_DEFAULT     1024
#define SIZE_MAX_PX      4096
#define RUNS_DEFAULT     3
#define RUNS_MAX         25
#define REF_RUNS_DEFAULT 1
#define SPP              8
#define SEED             0x5eedu
#define PEAK_TRIES       3
#define PEAK_ITERS       40000000L /* per thread and try: ≈0.2 s at 3 GHz */
#define FMA_CHAINS       12        /* independent accumulators: hide the FMA latency */
#define FMA_FLOPS        2         /* a fused multiply-add counts two operations */
#define AVX512_LANES     16
#define AVX2_LANES       8
#define MAX_THREADS      256
#define PX_PER_MPX       1e6
#define MS_PER_S         1e3
#define FLOP_PER_GFLOP   1e9
#define LINE_BYTES       512
#define FIREFLY_P        0.002
#define FIREFLY          200.0
#define ZERO_P           0.2
#define NOPEN_FILES      16   /* nftw descriptors */
#define REL_FLOOR        1e-6 /* radiance below which relative differences are not reported */

/* ---- FMA peak ---- */

struct peak_job {
    long iters;
    float sink;
    double cpu_s; /* the thread's own CPU time */
};

__attribute__((target("avx512f"))) static void *fma512(void *arg)
{
    struct peak_job *j = arg;
    __m512 a[FMA_CHAINS];
    const __m512 b = _mm512_set1_ps(0.999999f), c = _mm512_set1_ps(1e-7f);
    for (int i = 0; i < FMA_CHAINS; i++)
        a[i] = _mm512_set1_ps(1.0f + (float)i);
    const double c0 = mcs_bench_cpu_s();
    for (long k = 0; k < j->iters; k++)
        for (int i = 0; i < FMA_CHAINS; i++)
            a[i] = _mm512_fmadd_ps(a[i], b, c);
    for (int i = 1; i < FMA_CHAINS; i++)
        a[0] = _mm512_add_ps(a[0], a[i]);
    j->sink = _mm512_reduce_add_ps(a[0]);
    j->cpu_s = mcs_bench_cpu_s() - c0;
    return NULL;
}

__attribute__((target("avx2,fma"))) static void *fma256(void *arg)
{
    struct peak_job *j = arg;
    __m256 a[FMA_CHAINS];
    const __m256 b = _mm256_set1_ps(0.999999f), c = _mm256_set1_ps(1e-7f);
    for (int i = 0; i < FMA_CHAINS; i++)
        a[i] = _mm256_set1_ps(1.0f + (float)i);
    const double c0 = mcs_bench_cpu_s();
    for (long k = 0; k < j->iters; k++)
        for (int i = 0; i < FMA_CHAINS; i++)
            a[i] = _mm256_fmadd_ps(a[i], b, c);
    j->cpu_s = mcs_bench_cpu_s() - c0;
    float out[AVX2_LANES];
    for (int i = 1; i < FMA_CHAINS; i++)
        a[0] = _mm256_add_ps(a[0], a[i]);
    _mm256_storeu_ps(out, a[0]);
    j->sink = out[0];
    return NULL;
}

/* The peak of `threads` threads running FMA chains, best of PEAK_TRIES: in wall time (what
 * the machine gave us now) and per CPU-second of each thread times the threads (what the cores
 * do when they run: the figure a shared machine can still measure). */
struct peak {
    double wall, cpu; /* GFLOP/s */
    const char *isa;
};

static struct peak fma_peak(int threads)
{
    const int avx512 = __builtin_cpu_supports("avx512f");
    void *(*fn)(void *) = avx512 ? fma512 : fma256;
    const int lanes = avx512 ? AVX512_LANES : AVX2_LANES;
    struct peak pk = {0.0, 0.0, avx512 ? "AVX-512" : "AVX2"};
    pthread_t tid[MAX_THREADS];
    struct peak_job job[MAX_THREADS];
    const double flop1 = (double)PEAK_ITERS * FMA_CHAINS * lanes * FMA_FLOPS; /* per thread */
    for (int t = 0; t < PEAK_TRIES; t++) {
        const double t0 = mcs_bench_wall_s();
        for (int i = 0; i < threads; i++) {
            job[i].iters = PEAK_ITERS;
            pthread_create(&tid[i], NULL, fn, &job[i]);
        }
        double per_core = 0.0;
        for (int i = 0; i < threads; i++) {
            pthread_join(tid[i], NULL);
            per_core += flop1 / job[i].cpu_s / threads;
        }
        const double s = mcs_bench_wall_s() - t0;
        pk.wall = fmax(pk.wall, threads * flop1 / s / FLOP_PER_GFLOP);
        pk.cpu = fmax(pk.cpu, per_core * threads / FLOP_PER_GFLOP);
    }
    return pk;
}

/* ---- the frame ---- */

/* A sampled frame with structure: three regions (features change between them), an in-pixel
 * ramp, fireflies, exact-zero samples; λ ∈ {1, 0.25, 0.5} full sets serve MCL and StatMC. */
static void frame_make(struct mcs_frame *f, uint32_t n)
{
    struct mcs_layout l;
    memset(&l, 0, sizeof l);
    l.ntransforms = 3;
    const double lambdas[] = {1.0, 0.25, 0.5};
    for (uint32_t k = 0; k < l.ntransforms; k++) {
        l.lambda[k] = lambdas[k];
        l.stats[k] = MCS_STATS_FULL;
    }
    l.features = MCS_FEATURES_DEFAULT;
    snprintf(l.name, sizeof l.name, "custom");
    struct mcs_stats st;
    if (mcs_layout_finish(&l, NULL) != MCS_OK || mcs_stats_init(&st, &l, n, n) != MCS_OK)
        exit(EXIT_FAILURE);
    unsigned short seed[3] = {SEED & 0xffff, SEED >> 8, 7};
    for (uint32_t y = 0; y < n; y++) {
        for (uint32_t x = 0; x < n; x++) {
            const uint32_t region = (x * 3 / n + y * 2 / n) % 3;
            const double base = region == 0 ? 0.2 : region == 1 ? 1.0 : 3.0;
            for (int k = 0; k < SPP; k++) {
                struct mcs_sample s;
                memset(&s, 0, sizeof s);
                s.u = erand48(seed);
                s.v = erand48(seed);
                const double p = erand48(seed);
                for (int c = 0; c < MCS_CHANNELS; c++) {
                    const double e = -log(1.0 - erand48(seed));
                    const double ramp = region == 1 ? 2.0 * s.u : 1.0;
                    s.rgb[c] =
                        p < ZERO_P ? 0.0 : base * ramp * e * (p > 1 - FIREFLY_P ? FIREFLY : 1);
                    s.albedo[c] = (float)(0.2 + 0.3 * region + 0.01 * erand48(seed));
                }
                s.normal[0] = (float)(region == 2 ? 0.6 : 0.0);
                s.normal[2] = (float)(region == 2 ? 0.8 : 1.0);
                mcs_stats_add(&st, x, y, &s);
            }
        }
    }
    if (mcs_frame_init(f, &l, n, n) != MCS_OK ||
        mcs_frame_from_stats(&st, mcs_frame_choose_scale(&st), f) != MCS_OK)
        exit(EXIT_FAILURE);
    mcs_stats_fini(&st);
}

/* ---- operation counts (kernels/filter.cl, per pair and lane) ---- */

#define OPS_FEATURE  3  /* sub, mul, add */
#define OPS_EXPONENT 2  /* es − g, floor compare */
#define OPS_EXP      23 /* fmax, 7 for reduction and rounding, 13 polynomial, 2^k product */
#define OPS_TEST     4  /* sub, mul, add, compare (Moon: no add) */
#define OPS_JB       2  /* add, compare (the first test: add only) */
#define OPS_ACCUM    2  /* mul, add */

static double ops_per_pair(const struct mcs_denoise_pass *ps)
{
    if (ps->kind == MCS_DENOISE_PASS_DISC)
        return 0.0;
    const double test = ps->nb != 0.0f ? OPS_TEST : OPS_TEST - 1;
    double ops = OPS_FEATURE * MCS_DENOISE_MAX_FEATURES + OPS_EXPONENT + OPS_EXP;
    ops += test * ps->ntests * MCS_CHANNELS;
    if (ps->select == MCS_DENOISE_SELECT_JB)
        ops += OPS_JB * ps->ntests - 1;
    ops += ps->factor_mode == MCS_DENOISE_FACTOR_MIN ? 2 : 1; /* min, factor product */
    ops += 1 + OPS_ACCUM * ps->naccum;                        /* W += w', sums */
    return ops;
}

/* ---- timed runs ---- */

struct run_figures {
    double total_ms, pass_ms[MCS_DENOISE_MAX_PASSES];
    double pass_cpu_ms[MCS_DENOISE_MAX_PASSES]; /* process CPU time */
    enum mcs_denoise_pass_kind kind[MCS_DENOISE_MAX_PASSES];
    double ops[MCS_DENOISE_MAX_PASSES]; /* operations per pass */
    uint32_t npasses;
};

static const char *kind_name(enum mcs_denoise_pass_kind k)
{
    static const char *const names[] = {"variance U", "variance L", "discriminator", "mean"};
    return (unsigned)k < sizeof names / sizeof names[0] ? names[k] : "?";
}

static void plan_ops(const struct mcs_frame *f, enum mcs_variant v, struct run_figures *r)
{
    struct mcs_denoise_plan plan;
    if (mcs_denoise_plan_init(v, &f->layout, NULL, &plan) != MCS_OK)
        exit(EXIT_FAILURE);
    const double pairs = (double)f->width * f->height * dn_kernels_window_offsets();
    for (uint32_t p = 0; p < plan.npasses; p++)
        r->ops[p] = pairs * ops_per_pair(&plan.pass[p]);
}

/* Median over `runs` runs (after one untimed run) of v on e; out holds the last image. */
static void time_runs(struct mcs_denoise_engine *e, const struct mcs_frame *f, enum mcs_variant v,
                      int runs, float *rgb, struct run_figures *r)
{
    struct mcs_result_image img;
    if (mcs_result_image_init(&img, f->width, f->height, 0) != MCS_OK)
        exit(EXIT_FAILURE);
    double total[RUNS_MAX + 1], pass[MCS_DENOISE_MAX_PASSES][RUNS_MAX + 1];
    double cpu[MCS_DENOISE_MAX_PASSES][RUNS_MAX + 1];
    char err[MCS_ERR_LEN] = "";
    for (int i = 0; i <= runs; i++) {
        struct mcs_denoise_timings t;
        if (mcs_denoise_engine_run(e, f, v, &img, &t, err) != MCS_OK) {
            fprintf(stderr, "bench_denoise: %s\n", err);
            exit(EXIT_FAILURE);
        }
        if (i == 0 && runs > 0)
            continue; /* first run: page faults of the packed frame, caches */
        const int at = runs > 0 ? i - 1 : 0;
        total[at] = t.total_ms;
        r->npasses = t.npasses;
        for (uint32_t p = 0; p < t.npasses; p++) {
            pass[p][at] = t.pass_ms[p];
            cpu[p][at] = t.pass_cpu_ms[p];
            r->kind[p] = t.pass_kind[p];
        }
    }
    const int n = runs > 0 ? runs : 1;
    r->total_ms = mcs_bench_summarise(total, n).median;
    for (uint32_t p = 0; p < r->npasses; p++) {
        r->pass_ms[p] = mcs_bench_summarise(pass[p], n).median;
        r->pass_cpu_ms[p] = mcs_bench_summarise(cpu[p], n).median;
    }
    memcpy(rgb, img.rgb, sizeof *rgb * MCS_CHANNELS * f->width * f->height);
    mcs_result_image_fini(&img);
    plan_ops(f, v, r);
}

static const char *kernel_dir; /* --kernel-dir, for every engine of the run */

static struct mcs_denoise_engine *engine_open(const char *device, uint32_t variants,
                                              const char *options)
{
    const struct mcs_denoise_engine_options o = {
        .device = device, .variants = variants, .build_options = options, .kernel_dir = kernel_dir};
    struct mcs_denoise_engine *e = NULL;
    char err[MCS_ERR_LEN] = "";
    const mcs_result rc = mcs_denoise_engine_create(&o, &e, err);
    if (rc != MCS_OK) {
        fprintf(stderr, "bench_denoise: engine %s: %s\n", device, err);
        return NULL;
    }
    return e;
}

/* One row per pass: wall ms/Mpx; CPU ms/Mpx over the cores (the wall time the machine would
 * give with nobody else on it); the operations executed; their rate per CPU-second against
 * the FMA peak per CPU-second (both immune to time spent descheduled). */
static void print_run(const char *label, const struct mcs_frame *f, const struct run_figures *r,
                      const struct peak *pk, int threads)
{
    const double mpx = (double)f->width * f->height / PX_PER_MPX;
    double ops = 0.0, ms = 0.0, cpu = 0.0;
    for (uint32_t p = 0; p < r->npasses; p++) {
        const double gflop = r->ops[p] / FLOP_PER_GFLOP;
        const double cpu_s = r->pass_cpu_ms[p] / MS_PER_S;
        const double share = cpu_s > 0 ? gflop / cpu_s / (pk->cpu / threads) : 0;
        printf("| %s | %s | %.0f | %.0f | %.1f | %.0f %% |\n", label, kind_name(r->kind[p]),
               r->pass_ms[p] / mpx, r->pass_cpu_ms[p] / threads / mpx, gflop / mpx, 100.0 * share);
        ops += r->ops[p];
        ms += r->pass_ms[p];
        cpu += r->pass_cpu_ms[p];
    }
    const double gflop = ops / FLOP_PER_GFLOP;
    printf("| %s | **passes** | **%.0f** | **%.0f** | %.1f | %.0f %% |\n", label, ms / mpx,
           cpu / threads / mpx, gflop / mpx,
           100.0 * gflop / (cpu / MS_PER_S) / (pk->cpu / threads));
    printf("| %s | whole run (pack, passes, store) | %.0f | | | |\n", label, r->total_ms / mpx);
}

static double passes_cpu(const struct run_figures *r)
{
    double cpu = 0.0;
    for (uint32_t p = 0; p < r->npasses; p++)
        cpu += r->pass_cpu_ms[p];
    return cpu;
}

static double passes_wall(const struct run_figures *r)
{
    double ms = 0.0;
    for (uint32_t p = 0; p < r->npasses; p++)
        ms += r->pass_ms[p];
    return ms;
}

/* max |a − b| / |b| over values with |b| above REL_FLOOR (a relative figure for the rest
 * would only measure how close to 0 they are). */
static double max_rel_diff(const float *a, const float *b, size_t n)
{
    double rel = 0.0;
    for (size_t i = 0; i < n; i++)
        if (fabs(b[i]) > REL_FLOOR)
            rel = fmax(rel, fabs((double)a[i] - b[i]) / fabs(b[i]));
    return rel;
}

static size_t count_diff(const float *a, const float *b, size_t n)
{
    size_t d = 0;
    for (size_t i = 0; i < n; i++)
        d += memcmp(&a[i], &b[i], sizeof a[i]) != 0;
    return d;
}

/* ---- start-up in a fresh process ---- */

static int startup_only(uint32_t variants)
{
    const double t0 = mcs_bench_wall_s();
    struct mcs_denoise_engine *e = engine_open("opencl", variants, NULL);
    if (!e)
        return EXIT_FAILURE;
    const struct mcs_denoise_engine_info *in = mcs_denoise_engine_info(e);
    printf("%.1f %.1f %.1f %.1f\n", in->open_ms, in->build_ms - in->warm_ms, in->warm_ms,
           (mcs_bench_wall_s() - t0) * MS_PER_S);
    mcs_denoise_engine_destroy(&e);
    return EXIT_SUCCESS;
}

static void startup_child(const char *self, uint32_t variants, const char *label)
{
    char cmd[LINE_BYTES], line[LINE_BYTES];
    snprintf(cmd, sizeof cmd, "%s --startup-only %u", self, variants);
    FILE *p = popen(cmd, "r");
    double open_ms = -1, build_ms = -1, warm_ms = -1, all_ms = -1;
    if (p && fgets(line, sizeof line, p))
        sscanf(line, "%lf %lf %lf %lf", &open_ms, &build_ms, &warm_ms, &all_ms);
    if (p)
        pclose(p);
    printf("| %s | %.0f | %.0f | %.0f | %.0f |\n", label, open_ms, build_ms, warm_ms, all_ms);
}

static int rm_entry(const char *path, const struct stat *sb, int type, struct FTW *ftw)
{
    (void)sb;
    (void)type;
    (void)ftw;
    return remove(path);
}

static void startup_figures(const char *self)
{
    char dir[] = "/tmp/mcstat-bench-pocl-XXXXXX";
    if (!mkdtemp(dir)) {
        perror("mkdtemp");
        return;
    }
    setenv("POCL_CACHE_DIR", dir, 1); /* before any OpenCL call of this process */
    const uint32_t mcl = 1u << MCS_VARIANT_MCL;
    printf("\n| engine start-up (fresh process) | platform+context ms | clBuildProgram+kernels ms "
           "| warm-up launches ms | create total ms |\n|---|---|---|---|---|\n");
    startup_child(self, mcl, "MCL, empty cache");
    startup_child(self, mcl, "MCL, warm cache");
    startup_child(self, MCS_DENOISE_ENGINE_ALL_VARIANTS, "all variants, empty cache");
    startup_child(self, MCS_DENOISE_ENGINE_ALL_VARIANTS, "all variants, warm cache");
}

static void cleanup_cache(void)
{
    const char *dir = getenv("POCL_CACHE_DIR");
    if (dir && strncmp(dir, "/tmp/mcstat-bench-pocl-", 23) == 0)
        nftw(dir, rm_entry, NOPEN_FILES, FTW_DEPTH | FTW_PHYS);
}

/* ---- ALGORITHM.md §12.1 alternatives (--alternatives WORKDIR --shared DIR) ----
 *
 * Shared scenes rendered by mcstat-render into WORKDIR (kept out of the repo; reused when
 * present): a reference at ALT_REF_SPP and noisy MCL statistics at ALT_SPP_LO / ALT_SPP_HI
 * (other seeds), all at the same reduced resolution. Each alternative edits the packed planes
 * of the MCL pipeline (what pack would have computed under it) and the reference denoiser
 * runs; relMSE and SMAPE against the reference. */

#define ALT_REF_SPP    "2048"
#define ALT_SPP_LO     "16"
#define ALT_SPP_HI     "128"
#define ALT_SEED_REF   "7"
#define ALT_SEED_NOISY "1"
#define ALT_Z_PRECISE  2.807034 /* z_{0.9975} to 7 digits, against the authors' 2.80703 */
#define LEV_TEXTBOOK   12.0     /* Var(b·(u − ½)) = b²/12 = 12·Cov(L, u)² */
#define JB_DIV         6.0
#define JB_KURT_DIV    4.0
#define NORMAL_KURT    3.0

struct alt_scene {
    const char *name, *file, *res;
};

static const struct alt_scene alt_scenes[] = {
    {"cornell-box", "cornell-box/scene.pbrt", "128x128"},
    {"veach-mis", "veach-mis/scene.pbrt", "160x90"},
};

/* Run cb(pk, f, x, y, i, at) over the image pixels of pk that pack did not flag. */
typedef void (*pixel_fn)(struct mcs_denoise_packed *pk, const struct mcs_frame *f, size_t i,
                         ptrdiff_t at);

static void each_pixel(struct mcs_denoise_packed *pk, const struct mcs_frame *f, pixel_fn fn)
{
    for (uint32_t y = 0; y < f->height; y++) {
        for (uint32_t x = 0; x < f->width; x++) {
            const size_t i = (size_t)y * f->width + x;
            if (pk->flags[i] & (MCS_DENOISE_FLAG_NONFINITE | MCS_DENOISE_FLAG_NO_VAR))
                continue;
            fn(pk, f, i, mcs_denoise_index(&pk->geom, (int32_t)x, (int32_t)y));
        }
    }
}

static void refill(struct mcs_denoise_packed *pk, int32_t plane, int32_t count)
{
    for (int32_t p = 0; p < count; p++)
        mcs_denoise_pad_fill(pk, plane + p, 0, 0, pk->geom.width, pk->geom.height);
}

static double bonett_c(uint32_t n)
{
    return (double)n / ((double)n - MCS_DENOISE_Z);
}

/* The 2024 kernel's window: offsets dx = r and dy = r dropped ([−r, r−1]). */
static void alt_window(struct mcs_denoise_packed *pk, const struct mcs_frame *f)
{
    (void)f;
    uint32_t k = 0;
    for (uint32_t o = 0; o < pk->noffsets; o++) {
        if (pk->off_dx[o] == MCS_DENOISE_RADIUS || pk->off_dy[o] == MCS_DENOISE_RADIUS)
            continue;
        pk->off_dx[k] = pk->off_dx[o];
        pk->off_dy[k] = pk->off_dy[o];
        pk->es[k] = pk->es[o];
        k++;
    }
    pk->noffsets = k;
}

static void scale_q(struct mcs_denoise_packed *pk, const struct mcs_frame *f, size_t i,
                    ptrdiff_t at, double by)
{
    (void)f;
    (void)i;
    for (uint32_t k = 0; k < pk->plan.ntests; k++)
        for (int32_t c = 0; c < MCS_CHANNELS; c++)
            mcs_denoise_plane(pk, pk->plan.plane[MCS_DENOISE_P_Q][k] + c)[at] *= (float)by;
}

static void pix_z(struct mcs_denoise_packed *pk, const struct mcs_frame *f, size_t i, ptrdiff_t at)
{
    const double r = ALT_Z_PRECISE / MCS_DENOISE_Z;
    scale_q(pk, f, i, at, r * r);
}

static void pix_c2(struct mcs_denoise_packed *pk, const struct mcs_frame *f, size_t i, ptrdiff_t at)
{
    const double c = bonett_c(f->n[i]);
    scale_q(pk, f, i, at, c * c);
}

static void pix_jb_max(struct mcs_denoise_packed *pk, const struct mcs_frame *f, size_t i,
                       ptrdiff_t at)
{
    const size_t np = (size_t)f->width * f->height;
    for (uint32_t k = 0; k < pk->plan.ntests && pk->plan.plane[MCS_DENOISE_P_JB][k] >= 0; k++) {
        const uint32_t t = pk->plan.transform[k];
        double jb = 0.0;
        for (int c = 0; c < MCS_CHANNELS; c++) {
            const double g1 = f->plane[t][MCS_STAT_M3][c * np + i];
            const double ek = f->plane[t][MCS_STAT_M4][c * np + i] - NORMAL_KURT;
            jb = fmax(jb, f->n[i] / JB_DIV * (g1 * g1 + ek * ek / JB_KURT_DIV));
        }
        mcs_denoise_plane(pk, pk->plan.plane[MCS_DENOISE_P_JB][k])[at] = (float)jb;
    }
}

static void pix_lev(struct mcs_denoise_packed *pk, const struct mcs_frame *f, size_t i,
                    ptrdiff_t at)
{
    const size_t np = (size_t)f->width * f->height;
    for (uint32_t k = 0; k < pk->plan.ntests; k++) {
        const uint32_t t = pk->plan.transform[k];
        for (int c = 0; c < MCS_CHANNELS; c++) {
            const size_t j = c * np + i;
            const double cx = f->plane[t][MCS_STAT_CX][j], cy = f->plane[t][MCS_STAT_CY][j];
            const double v =
                fmax(f->plane[t][MCS_STAT_M2][j] - LEV_TEXTBOOK * (cx * cx + cy * cy), 0);
            mcs_denoise_plane(pk, pk->plan.plane[MCS_DENOISE_P_VARL][k] + c)[at] = (float)v;
            mcs_denoise_plane(pk, pk->plan.plane[MCS_DENOISE_P_LNS2L][k] + c)[at] =
                v > 0 ? (float)log(bonett_c(f->n[i]) * v) : MCS_DENOISE_LNS2_ZERO;
        }
    }
}

static void alt_z(struct mcs_denoise_packed *pk, const struct mcs_frame *f)
{
    each_pixel(pk, f, pix_z);
}

static void alt_c2(struct mcs_denoise_packed *pk, const struct mcs_frame *f)
{
    each_pixel(pk, f, pix_c2);
}

static void alt_jb_max(struct mcs_denoise_packed *pk, const struct mcs_frame *f)
{
    each_pixel(pk, f, pix_jb_max);
}

static void alt_lev(struct mcs_denoise_packed *pk, const struct mcs_frame *f)
{
    each_pixel(pk, f, pix_lev);
}

struct alternative {
    const char *name;
    void (*apply)(struct mcs_denoise_packed *pk, const struct mcs_frame *f);
};

static const struct alternative alternatives[] = {
    {"mcstat default (§12.1)", NULL}, {"window [-r, r-1] (2024 kernel)", alt_window},
    {"z = 2.807034", alt_z},          {"Bonett se2 with c^2", alt_c2},
    {"JB: max over RGB", alt_jb_max}, {"LEV: 12(sx^2 + sy^2)", alt_lev},
};

static void refill_inputs(struct mcs_denoise_packed *pk)
{
    refill(pk, 0, (int32_t)pk->plan.ninput);
}

static int render(const char *bin, const char *shared, const struct alt_scene *sc, const char *spp,
                  const char *seed, const char *layout, const char *out)
{
    if (access(out, R_OK) == 0)
        return 0;
    char cmd[4 * LINE_BYTES];
    snprintf(cmd, sizeof cmd,
             "'%s/mcstat-render' '%s/scenes/%s' -o '%s' --res %s --spp %s --seed %s "
             "--layout %s -q",
             bin, shared, sc->file, out, sc->res, spp, seed, layout);
    printf("rendering %s\n", out);
    return system(cmd) == 0 ? 0 : -1;
}

static void alt_run(const struct mcs_frame *noisy, const struct mcs_frame *ref, const char *label)
{
    const size_t n = (size_t)MCS_CHANNELS * noisy->width * noisy->height;
    float *rgb = malloc(n * sizeof *rgb);
    struct mcs_metrics m0, m;
    if (!rgb || mcs_metrics_compute(noisy->rgb, ref->rgb, noisy->width, noisy->height, &m0))
        exit(EXIT_FAILURE);
    printf("| %s | noisy input | %.5f | %.5f | |\n", label, m0.relmse, m0.smape);
    double base = 0.0;
    for (size_t a = 0; a < sizeof alternatives / sizeof alternatives[0]; a++) {
        struct mcs_denoise_packed pk;
        struct mcs_denoise_counts cn;
        if (mcs_denoise_pack(noisy, MCS_VARIANT_MCL, NULL, &pk) != MCS_OK)
            exit(EXIT_FAILURE);
        if (alternatives[a].apply) {
            alternatives[a].apply(&pk, noisy);
            refill_inputs(&pk);
        }
        if (mcs_denoise_ref_frame(&pk, rgb, NULL, &cn) != MCS_OK ||
            mcs_metrics_compute(rgb, ref->rgb, noisy->width, noisy->height, &m) != MCS_OK)
            exit(EXIT_FAILURE);
        mcs_denoise_packed_fini(&pk);
        if (a == 0)
            base = m.relmse;
        printf("| %s | %s | %.5f | %.5f | %.3f |\n", label, alternatives[a].name, m.relmse, m.smape,
               m.relmse / base);
    }
    free(rgb);
}

static int read_frame(const char *path, struct mcs_frame *f)
{
    char err[MCS_ERR_LEN] = "";
    if (mcs_exr_schema_read_frame(path, NULL, f, err) == MCS_OK)
        return 0;
    fprintf(stderr, "bench_denoise: %s: %s\n", path, err);
    return -1;
}

static int alternatives_study(const char *self_dir, const char *shared, const char *work)
{
    printf("\n| scene, spp | MCL with | relMSE | SMAPE | relMSE / default |\n"
           "|---|---|---|---|---|\n");
    for (size_t s = 0; s < sizeof alt_scenes / sizeof alt_scenes[0]; s++) {
        const struct alt_scene *sc = &alt_scenes[s];
        char ref_path[LINE_BYTES], path[LINE_BYTES], label[LINE_BYTES];
        snprintf(ref_path, sizeof ref_path, "%s/%s-ref.exr", work, sc->name);
        if (render(self_dir, shared, sc, ALT_REF_SPP, ALT_SEED_REF, "noisy", ref_path) != 0)
            return EXIT_FAILURE;
        struct mcs_frame ref;
        if (read_frame(ref_path, &ref) != 0)
            return EXIT_FAILURE;
        const char *spps[] = {ALT_SPP_LO, ALT_SPP_HI};
        for (size_t k = 0; k < sizeof spps / sizeof spps[0]; k++) {
            snprintf(path, sizeof path, "%s/%s-%s.exr", work, sc->name, spps[k]);
            struct mcs_frame f;
            if (render(self_dir, shared, sc, spps[k], ALT_SEED_NOISY, "mcl", path) != 0 ||
                read_frame(path, &f) != 0)
                return EXIT_FAILURE;
            snprintf(label, sizeof label, "%s %s, %s spp", sc->name, sc->res, spps[k]);
            alt_run(&f, &ref, label);
            mcs_frame_fini(&f);
        }
        mcs_frame_fini(&ref);
    }
    printf("\nreferences: %s spp (seed %s); noisy: seed %s\n", ALT_REF_SPP, ALT_SEED_REF,
           ALT_SEED_NOISY);
    return EXIT_SUCCESS;
}

/* ---- main ---- */

struct args {
    uint32_t size;
    int runs, ref_runs, no_ref, sweep;
    const char *input;      /* a statistics EXR instead of the synthetic frame */
    const char *kernel_dir; /* development: kernels from here (engine option) */
    const char *alt_work;   /* --alternatives: the study's render directory */
    const char *shared;     /* --shared: the shared scenes' parent directory */
    int no_startup;         /* skip the fresh-process start-up figures */
    uint32_t ab_vec;        /* --ab-vec: B's lanes per work-item (0: A's) */
    const char *ab_dir;     /* --ab-kernel-dir: B's kernels (NULL: A's) */
    int budget;             /* --budget: the variance entry's figures only */
    int pack_only;          /* --pack-only: pack's figures alone, no engine */
    int ab_fuse;            /* --ab-fuse: A unfused, B fused passes U and L */
};

static int parse_args(int argc, char **argv, struct args *a)
{
    a->size = SIZE_DEFAULT;
    a->runs = RUNS_DEFAULT;
    a->ref_runs = REF_RUNS_DEFAULT;
    for (int i = 1; i < argc; i++) {
        const int more = i + 1 < argc;
        long v = more ? strtol(argv[i + 1], NULL, 10) : 0;
        if (strcmp(argv[i], "--size") == 0 && more && v >= 64 && v <= SIZE_MAX_PX) {
            a->size = (uint32_t)v;
            i++;
        } else if (strcmp(argv[i], "--runs") == 0 && more && v >= 1 && v <= RUNS_MAX) {
            a->runs = (int)v;
            i++;
        } else if (strcmp(argv[i], "--ref-runs") == 0 && more && v >= 0 && v <= RUNS_MAX) {
            a->ref_runs = (int)v;
            i++;
        } else if (strcmp(argv[i], "--input") == 0 && more) {
            a->input = argv[++i];
        } else if (strcmp(argv[i], "--alternatives") == 0 && more) {
            a->alt_work = argv[++i];
        } else if (strcmp(argv[i], "--shared") == 0 && more) {
            a->shared = argv[++i];
        } else if (strcmp(argv[i], "--kernel-dir") == 0 && more) {
            a->kernel_dir = argv[++i];
        } else if (strcmp(argv[i], "--ab-vec") == 0 && more && (v == 8 || v == 16)) {
            a->ab_vec = (uint32_t)v;
            i++;
        } else if (strcmp(argv[i], "--ab-kernel-dir") == 0 && more) {
            a->ab_dir = argv[++i];
        } else if (strcmp(argv[i], "--ab-fuse") == 0) {
            a->ab_fuse = 1;
        } else if (strcmp(argv[i], "--budget") == 0) {
            a->budget = 1;
        } else if (strcmp(argv[i], "--pack-only") == 0) {
            a->pack_only = 1;
        } else if (strcmp(argv[i], "--no-startup") == 0) {
            a->no_startup = 1;
        } else if (strcmp(argv[i], "--no-ref") == 0) {
            a->no_ref = 1;
        } else if (strcmp(argv[i], "--sweep") == 0) {
            a->sweep = 1;
        } else {
            fprintf(stderr, "usage: bench_denoise [--size N | --input STATS.exr] [--runs R] "
                            "[--ref-runs R] [--no-ref] [--sweep] [--no-startup] "
                            "[--kernel-dir DIR] [--ab-vec 8|16] [--ab-kernel-dir DIR] "
                            "[--ab-fuse] [--budget] [--pack-only]\n"
                            "       bench_denoise --alternatives WORKDIR "
                            "--shared SHARED_DIR\n");
            return -1;
        }
    }
    return 0;
}

static void bench_variant(struct mcs_denoise_engine *dev, struct mcs_denoise_engine *ref,
                          const struct mcs_frame *f, enum mcs_variant v, const struct args *a,
                          const struct peak *pk, int threads)
{
    const size_t n = (size_t)MCS_CHANNELS * f->width * f->height;
    float *out_cl = malloc(n * sizeof *out_cl), *out_ref = malloc(n * sizeof *out_ref);
    if (!out_cl || !out_ref)
        exit(EXIT_FAILURE);
    struct run_figures rc = {0}, rr = {0};
    char label[LINE_BYTES];
    snprintf(label, sizeof label, "%s OpenCL", mcs_variant_name(v));
    time_runs(dev, f, v, a->runs, out_cl, &rc);
    print_run(label, f, &rc, pk, threads);
    if (ref && !a->no_ref) {
        snprintf(label, sizeof label, "%s C reference", mcs_variant_name(v));
        time_runs(ref, f, v, a->ref_runs, out_ref, &rr);
        print_run(label, f, &rr, pk, threads);
        printf("| %s | reference / OpenCL, passes | %.2f | %.2f | | outputs differing: %zu of "
               "%zu |\n",
               mcs_variant_name(v), passes_wall(&rr) / passes_wall(&rc),
               passes_cpu(&rr) / passes_cpu(&rc), count_diff(out_cl, out_ref, n), n);
    }
    free(out_cl);
    free(out_ref);
}

/* Other build options: their time, and how far their output is from the exact build's. */
static void sweep(const struct mcs_frame *f, const struct peak *pk, int threads,
                  const struct args *a)
{
    static const char *const options[] = {NULL, "-cl-mad-enable", "-cl-fast-relaxed-math",
                                          "-cl-denorms-are-zero"};
    const size_t n = (size_t)MCS_CHANNELS * f->width * f->height;
    float *exact = malloc(n * sizeof *exact), *out = malloc(n * sizeof *out);
    if (!exact || !out)
        exit(EXIT_FAILURE);
    for (size_t i = 0; i < sizeof options / sizeof options[0]; i++) {
        struct mcs_denoise_engine *e = engine_open("opencl", 1u << MCS_VARIANT_MCL, options[i]);
        if (!e)
            continue;
        struct run_figures r = {0};
        time_runs(e, f, MCS_VARIANT_MCL, a->runs, i == 0 ? exact : out, &r);
        const char *label = options[i] ? options[i] : "exact (default)";
        print_run(label, f, &r, pk, threads);
        if (i > 0)
            printf("| %s | outputs differing from the exact build | %zu of %zu | max rel diff "
                   "%.3g | | |\n",
                   label, count_diff(out, exact, n), n, max_rel_diff(out, exact, n));
        mcs_denoise_engine_destroy(&e);
    }
    free(exact);
    free(out);
}

/* Process CPU seconds (every thread: pack runs on OpenMP's). */
static double process_cpu_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return (double)ts.tv_sec + (double)ts.tv_nsec / MCS_BENCH_NS_PER_S;
}

/* One pack of f for asm+mcl, whole pipeline or the budget's: wall and process CPU ms. */
struct pack_time {
    double wall_ms, cpu_ms;
};

static struct pack_time pack_ms(const struct mcs_frame *f, bool budget)
{
    const struct mcs_denoise_opts o = {.budget_only = budget};
    struct mcs_denoise_packed pk;
    const double t0 = mcs_bench_wall_s(), c0 = process_cpu_s();
    if (mcs_denoise_pack(f, MCS_VARIANT_ASM_MCL, &o, &pk) != MCS_OK)
        exit(EXIT_FAILURE);
    const struct pack_time t = {(mcs_bench_wall_s() - t0) * MS_PER_S,
                                (process_cpu_s() - c0) * MS_PER_S};
    mcs_denoise_packed_fini(&pk);
    return t;
}

/* Wall and process CPU ms of the whole-pipeline (f) and budget's (b) packs, per run. */
struct pack_series {
    double fw[RUNS_MAX], fc[RUNS_MAX], bw[RUNS_MAX], bc[RUNS_MAX];
};

/* Run i of the interleaved packs: one of each; run 0 is untimed (page faults, caches). */
static void pack_pair(const struct mcs_frame *f, int i, struct pack_series *s)
{
    const struct pack_time a = pack_ms(f, false), b = pack_ms(f, true);
    if (i == 0)
        return;
    s->fw[i - 1] = a.wall_ms;
    s->fc[i - 1] = a.cpu_ms;
    s->bw[i - 1] = b.wall_ms;
    s->bc[i - 1] = b.cpu_ms;
}

/* --pack-only: whole-pipeline and budget packs alternated (one untimed pair first), no
 * engine: the figures of pack alone, and a clean process to profile. */
static int pack_figures(const struct mcs_frame *f, int runs)
{
    struct pack_series s;
    for (int i = 0; i <= runs; i++)
        pack_pair(f, i, &s);
    const double mpx = (double)f->width * f->height / PX_PER_MPX;
    printf("\npack (asm+mcl) ms / Mpx, medians of %d, interleaved: whole pipeline wall %.0f, "
           "process CPU %.0f; budget's (budget_only) wall %.0f, process CPU %.0f\n",
           runs, mcs_bench_summarise(s.fw, runs).median / mpx,
           mcs_bench_summarise(s.fc, runs).median / mpx,
           mcs_bench_summarise(s.bw, runs).median / mpx,
           mcs_bench_summarise(s.bc, runs).median / mpx);
    return EXIT_SUCCESS;
}

static int budget_figures(const struct mcs_frame *f, int runs)
{
    struct mcs_denoise_engine *e = engine_open("opencl", 1u << MCS_VARIANT_ASM_MCL, NULL);
    float *vd = malloc(sizeof *vd * MCS_CHANNELS * f->width * f->height);
    if (!e || !vd)
        return EXIT_FAILURE;
    double pk[RUNS_MAX + 1], pu[RUNS_MAX + 1], tot[RUNS_MAX + 1];
    struct pack_series s;
    char err[MCS_ERR_LEN] = "";
    for (int i = 0; i <= runs; i++) {
        struct mcs_denoise_timings t;
        if (mcs_denoise_engine_variance(e, f, MCS_VARIANT_ASM_MCL, vd, &t, err) != MCS_OK) {
            fprintf(stderr, "bench_denoise: %s\n", err);
            return EXIT_FAILURE;
        }
        pack_pair(f, i, &s);
        if (i == 0)
            continue;
        pk[i - 1] = t.pack_ms;
        pu[i - 1] = t.pass_ms[0];
        tot[i - 1] = t.total_ms;
    }
    const double mpx = (double)f->width * f->height / PX_PER_MPX;
    printf("\nmcs_denoise_engine_variance (asm+mcl), wall ms / Mpx, medians of %d: pack %.0f, "
           "pass U %.0f, total %.0f\npack alone, interleaved: whole pipeline %.0f, budget's "
           "(budget_only) %.0f (process CPU %.0f)\n",
           runs, mcs_bench_summarise(pk, runs).median / mpx,
           mcs_bench_summarise(pu, runs).median / mpx, mcs_bench_summarise(tot, runs).median / mpx,
           mcs_bench_summarise(s.fw, runs).median / mpx,
           mcs_bench_summarise(s.bw, runs).median / mpx,
           mcs_bench_summarise(s.bc, runs).median / mpx);
    free(vd);
    mcs_denoise_engine_destroy(&e);
    return EXIT_SUCCESS;
}

/* An engine of the A/B runs: A's but with `vec` lanes or kernels from `dir`, or with the
 * result EXR's variance and passes U and L fused or not. */
struct ab_engine {
    uint32_t vec;
    const char *dir;
    bool variance_out, no_fuse;
};

static struct mcs_denoise_engine *engine_open_b(uint32_t variants, const struct ab_engine *b)
{
    const struct mcs_denoise_engine_options o = {.device = "opencl",
                                                 .variants = variants,
                                                 .kernel_vec = b->vec,
                                                 .kernel_dir = b->dir ? b->dir : kernel_dir,
                                                 .variance_out = b->variance_out,
                                                 .no_fuse = b->no_fuse};
    struct mcs_denoise_engine *e = NULL;
    char err[MCS_ERR_LEN] = "";
    if (mcs_denoise_engine_create(&o, &e, err) != MCS_OK) {
        fprintf(stderr, "bench_denoise: engine B: %s\n", err);
        return NULL;
    }
    return e;
}

/* v on engines A and B, run after run interleaved (one untimed run each first). */
static void ab_variant(struct mcs_denoise_engine *ea, struct mcs_denoise_engine *eb,
                       const struct mcs_frame *f, enum mcs_variant v, int runs)
{
    const size_t n = (size_t)MCS_CHANNELS * f->width * f->height;
    float *oa = malloc(n * sizeof *oa), *ob = malloc(n * sizeof *ob);
    if (!oa || !ob)
        exit(EXIT_FAILURE);
    double cpu[2][RUNS_MAX + 1], wall[2][RUNS_MAX + 1];
    for (int i = 0; i <= runs; i++) {
        struct run_figures ra = {0}, rb = {0};
        time_runs(ea, f, v, 0, oa, &ra);
        time_runs(eb, f, v, 0, ob, &rb);
        if (i == 0)
            continue;
        cpu[0][i - 1] = passes_cpu(&ra);
        cpu[1][i - 1] = passes_cpu(&rb);
        wall[0][i - 1] = passes_wall(&ra);
        wall[1][i - 1] = passes_wall(&rb);
    }
    const double mpx = (double)f->width * f->height / PX_PER_MPX;
    const double ca = mcs_bench_summarise(cpu[0], runs).median / mpx;
    const double cb = mcs_bench_summarise(cpu[1], runs).median / mpx;
    const double wa = mcs_bench_summarise(wall[0], runs).median / mpx;
    const double wb = mcs_bench_summarise(wall[1], runs).median / mpx;
    printf("| %s | %.0f | %.0f | %.0f | %.0f | %.3f | %zu of %zu |\n", mcs_variant_name(v), ca, cb,
           wa, wb, cb / ca, count_diff(ob, oa, n), n);
    free(oa);
    free(ob);
}

/* Passes U and L as two kernels (A) against one fused kernel (B), with the variance. */
static int ab_fuse(const struct mcs_frame *f, int runs)
{
    const uint32_t want = (1u << MCS_VARIANT_MCL) | (1u << MCS_VARIANT_ASM_MCL);
    const struct ab_engine two = {.variance_out = true, .no_fuse = true};
    const struct ab_engine one = {.variance_out = true};
    struct mcs_denoise_engine *ea = engine_open_b(want, &two);
    struct mcs_denoise_engine *eb = engine_open_b(want, &one);
    if (!ea || !eb)
        return EXIT_FAILURE;
    printf("\nA: %s, passes U and L as two kernels\nB: one fused kernel; both with the "
           "result EXR's variance (pass U)\n\n| variant | A CPU ms / Mpx | B CPU ms / Mpx | "
           "A wall ms / Mpx | B wall ms / Mpx | B / A (CPU) | outputs differing |\n"
           "|---|---|---|---|---|---|---|\n",
           mcs_denoise_engine_info(ea)->device);
    ab_variant(ea, eb, f, MCS_VARIANT_MCL, runs);
    ab_variant(ea, eb, f, MCS_VARIANT_ASM_MCL, runs);
    mcs_denoise_engine_destroy(&ea);
    mcs_denoise_engine_destroy(&eb);
    return EXIT_SUCCESS;
}

static int ab_compare(const struct mcs_frame *f, const struct args *a)
{
    const uint32_t want = (1u << MCS_VARIANT_MCL) | (1u << MCS_VARIANT_STATMC);
    struct mcs_denoise_engine *ea = engine_open("opencl", want, NULL);
    const struct ab_engine b = {.vec = a->ab_vec, .dir = a->ab_dir};
    struct mcs_denoise_engine *eb = engine_open_b(want, &b);
    if (!ea || !eb)
        return EXIT_FAILURE;
    printf("\nA: %s (default lanes, %s)\nB: %s lanes, %s\n\n| variant | A CPU ms / Mpx | "
           "B CPU ms / Mpx | A wall ms / Mpx | B wall ms / Mpx | B / A (CPU) | outputs "
           "differing |\n|---|---|---|---|---|---|---|\n",
           mcs_denoise_engine_info(ea)->device, kernel_dir ? kernel_dir : "embedded kernels",
           a->ab_vec ? (a->ab_vec == 8 ? "8" : "16") : "default",
           a->ab_dir ? a->ab_dir : "A's kernels");
    ab_variant(ea, eb, f, MCS_VARIANT_MCL, a->runs);
    ab_variant(ea, eb, f, MCS_VARIANT_STATMC, a->runs);
    mcs_denoise_engine_destroy(&ea);
    mcs_denoise_engine_destroy(&eb);
    return EXIT_SUCCESS;
}

int main(int argc, char **argv)
{
    if (argc == 3 && strcmp(argv[1], "--startup-only") == 0)
        return startup_only((uint32_t)strtoul(argv[2], NULL, 10));
    struct args a;
    memset(&a, 0, sizeof a);
    setvbuf(stdout, NULL, _IOLBF, 0); /* progress shows in a log file */
    if (parse_args(argc, argv, &a) != 0)
        return EXIT_FAILURE;
    mcs_log_set_prefix("bench_denoise");
    char self[LINE_BYTES];
    const ssize_t len = readlink("/proc/self/exe", self, sizeof self - 1);
    if (len <= 0)
        return EXIT_FAILURE;
    self[len] = '\0';
    kernel_dir = a.kernel_dir;
    if (a.alt_work) {
        char dir[LINE_BYTES];
        snprintf(dir, sizeof dir, "%s", self);
        char *slash = strrchr(dir, '/');
        const char *shared = a.shared ? a.shared : getenv("MCSTAT_SHARED_DIR");
        if (!slash || !shared) {
            fprintf(stderr, "bench_denoise: --alternatives needs --shared DIR\n");
            return EXIT_FAILURE;
        }
        *slash = '\0';
        return alternatives_study(dir, shared, a.alt_work);
    }
    const int threads = (int)sysconf(_SC_NPROCESSORS_ONLN);
    const struct peak peak0 = fma_peak(threads);
    printf("# bench_denoise: radius %d, %d timed runs (reference %d)\n", MCS_DENOISE_RADIUS, a.runs,
           a.ref_runs);
    if (!a.no_startup)
        startup_figures(self);
    struct mcs_frame f;
    if (a.input) {
        char err[MCS_ERR_LEN] = "";
        if (mcs_exr_schema_read_frame(a.input, NULL, &f, err) != MCS_OK) {
            fprintf(stderr, "bench_denoise: %s: %s\n", a.input, err);
            return EXIT_FAILURE;
        }
        printf("\ninput: %s (%u x %u, layout %s)\n", a.input, f.width, f.height, f.layout.name);
    } else {
        frame_make(&f, a.size);
        printf("\ninput: synthetic %u x %u, %d spp\n", a.size, a.size, SPP);
    }
    if (a.pack_only) {
        const int rc = pack_figures(&f, a.runs);
        mcs_frame_fini(&f);
        return rc;
    }
    if (a.budget) {
        const int rc = budget_figures(&f, a.runs);
        mcs_frame_fini(&f);
        return rc;
    }
    if (a.ab_fuse) {
        const int rc = ab_fuse(&f, a.runs);
        mcs_frame_fini(&f);
        return rc;
    }
    if (a.ab_vec || a.ab_dir) {
        const int rc = ab_compare(&f, &a);
        mcs_frame_fini(&f);
        return rc;
    }
    const uint32_t want = (1u << MCS_VARIANT_MCL) | (1u << MCS_VARIANT_STATMC);
    struct mcs_denoise_engine *dev = engine_open("opencl", want, NULL);
    struct mcs_denoise_engine *ref = engine_open("cpu", want, NULL);
    if (!dev || !ref)
        return EXIT_FAILURE;
    printf("\ndevice: %s\n\n| run | pass | wall ms / Mpx | CPU ms / Mpx / %d cores | GFLOP / Mpx "
           "| share of FMA peak (CPU time) |\n|---|---|---|---|---|---|\n",
           mcs_denoise_engine_info(dev)->device, threads);
    bench_variant(dev, ref, &f, MCS_VARIANT_MCL, &a, &peak0, threads);
    bench_variant(dev, ref, &f, MCS_VARIANT_STATMC, &a, &peak0, threads);
    if (a.sweep)
        sweep(&f, &peak0, threads, &a);
    const struct peak peak1 = fma_peak(threads);
    printf("\nfp32 FMA peak (%s, %d threads): before the kernels %.0f GFLOP/s wall, %.0f per "
           "CPU-second x %d; after %.0f wall, %.0f per CPU-second x %d. Shares use the CPU-time "
           "peak before.\n",
           peak0.isa, threads, peak0.wall, peak0.cpu, threads, peak1.wall, peak1.cpu, threads);
    mcs_denoise_engine_destroy(&dev);
    mcs_denoise_engine_destroy(&ref);
    mcs_frame_fini(&f);
    cleanup_cache();
    return EXIT_SUCCESS;
}
