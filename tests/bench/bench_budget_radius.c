/*
 * bench_budget_radius: the cost of the budget's variance pass (mcs_denoise_engine_variance,
 * pass U alone) against its window radius, for tests/bench/RESULTS.md ("Service").
 *
 * One engine per radius on the same device, each set to its radius once (the OpenCL budget
 * program is built before timing), then runs interleaved radius after radius so that the
 * shared machine's load falls on every radius alike. Per radius: median process CPU and wall
 * milliseconds per megapixel of pass U, of the pack and of the whole call, the CPU ratio to
 * the first radius given, and how far the budget's σ moves from that first radius's: the
 * median and the 99th percentile over pixels and channels of |σ_r / σ_first − 1| (pixels
 * where both are 0 are left out).
 *
 * Usage: bench_budget_radius STATS.exr [--runs R] [--device D] [R1 R2 ...]
 *   STATS.exr  a statistics EXR with an asm+mcl-serving layout (mcstat render --layout asm+mcl)
 *   defaults   3 runs, device auto, radii 20 10 7 5
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "engine.h"
#include "mcs_bench.h"
#include "mcs_exr_schema.h"
#include "mcs_frame.h"

#define RUNS_DEFAULT 3
#define RUNS_MAX     25
#define RADII_MAX    8
#define PX_PER_MPX   1e6
#define PCT_HIGH     0.99 /* the upper quantile of the σ shift */

static const uint32_t radii_default[] = {20, 10, 7, 5};

struct args {
    const char *input, *device;
    int runs;
    uint32_t radius[RADII_MAX];
    int nradii;
};

static int usage(const char *self)
{
    fprintf(stderr, "usage: %s STATS.exr [--runs 1..%d] [--device D] [RADIUS %d..%d ...]\n", self,
            RUNS_MAX, MCS_DENOISE_BUDGET_RADIUS_MIN, MCS_DENOISE_RADIUS);
    return 2;
}

static int parse_int(const char *s, long lo, long hi, long *out)
{
    char *end;
    const long v = strtol(s, &end, 10);
    if (end == s || *end || v < lo || v > hi)
        return 0;
    *out = v;
    return 1;
}

static int parse_args(int argc, char **argv, struct args *a)
{
    a->device = "auto";
    a->runs = RUNS_DEFAULT;
    a->nradii = 0;
    a->input = NULL;
    for (int i = 1; i < argc; i++) {
        long v;
        if (strcmp(argv[i], "--runs") == 0 && i + 1 < argc) {
            if (!parse_int(argv[++i], 1, RUNS_MAX, &v))
                return 0;
            a->runs = (int)v;
        } else if (strcmp(argv[i], "--device") == 0 && i + 1 < argc) {
            a->device = argv[++i];
        } else if (!a->input && argv[i][0] != '-') {
            a->input = argv[i];
        } else if (a->nradii < RADII_MAX &&
                   parse_int(argv[i], MCS_DENOISE_BUDGET_RADIUS_MIN, MCS_DENOISE_RADIUS, &v)) {
            a->radius[a->nradii++] = (uint32_t)v;
        } else {
            return 0;
        }
    }
    for (int i = 0; a->nradii == 0 && i < (int)(sizeof radii_default / sizeof radii_default[0]);
         i++)
        a->radius[i] = radii_default[i];
    if (a->nradii == 0)
        a->nradii = (int)(sizeof radii_default / sizeof radii_default[0]);
    return a->input != NULL;
}

static struct mcs_denoise_engine *engine_for(const char *device, uint32_t r)
{
    const struct mcs_denoise_engine_options o = {.device = device,
                                                 .variants = 1u << MCS_VARIANT_ASM_MCL};
    struct mcs_denoise_engine *e = NULL;
    char err[MCS_ERR_LEN] = "";
    if (mcs_denoise_engine_create(&o, &e, err) != MCS_OK ||
        mcs_denoise_engine_set_budget_radius(e, r, err) != MCS_OK) {
        fprintf(stderr, "bench_budget_radius: engine %s, radius %u: %s\n", device, (unsigned)r,
                err);
        mcs_denoise_engine_destroy(&e);
        return NULL;
    }
    return e;
}

static int cmp_double(const void *a, const void *b)
{
    const double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

/* Median and upper quantile of |σ_r/σ_0 − 1| over the values where either σ is nonzero. */
static void sigma_shift(const float *v0, const float *v, size_t n, double *median, double *high)
{
    double *d = malloc(n * sizeof *d);
    size_t m = 0;
    for (size_t i = 0; d && i < n; i++) {
        const double s0 = sqrt(fmax(v0[i], 0.0f)), s = sqrt(fmax(v[i], 0.0f));
        if (s0 > 0.0)
            d[m++] = fabs(s / s0 - 1.0);
        else if (s > 0.0)
            d[m++] = INFINITY;
    }
    *median = *high = NAN;
    if (d && m > 0) {
        qsort(d, m, sizeof *d, cmp_double);
        *median = d[m / 2];
        *high = d[(size_t)(PCT_HIGH * (double)(m - 1))];
    }
    free(d);
}

struct radius_runs {
    struct mcs_denoise_engine *e;
    float *var;
    double pass_cpu[RUNS_MAX], pass_wall[RUNS_MAX], pack[RUNS_MAX], total[RUNS_MAX];
};

/* One timed call of radius k's engine (run < 0: the untimed first one). */
static int run_once(struct radius_runs *rr, const struct mcs_frame *f, int run)
{
    struct mcs_denoise_timings t;
    char err[MCS_ERR_LEN] = "";
    if (mcs_denoise_engine_variance(rr->e, f, MCS_VARIANT_ASM_MCL, rr->var, &t, err) != MCS_OK) {
        fprintf(stderr, "bench_budget_radius: %s\n", err);
        return -1;
    }
    if (run >= 0) {
        rr->pass_cpu[run] = t.pass_cpu_ms[0];
        rr->pass_wall[run] = t.pass_ms[0];
        rr->pack[run] = t.pack_ms;
        rr->total[run] = t.total_ms;
    }
    return 0;
}

static void print_table(const struct args *a, const struct mcs_frame *f, struct radius_runs *rr)
{
    const double mpx = (double)f->width * f->height / PX_PER_MPX;
    const size_t nv = (size_t)MCS_CHANNELS * f->width * f->height;
    const double cpu0 = mcs_bench_summarise(rr[0].pass_cpu, a->runs).median;
    printf("budget's pass U (asm+mcl), %ux%u, device %s, medians of %d runs, ms per Mpx\n",
           (unsigned)f->width, (unsigned)f->height,
           mcs_denoise_engine_info(rr[0].e)->device, a->runs);
    printf("| radius | offsets | pass U CPU | pass U wall | pack wall | call wall | CPU / r=%u "
           "| σ shift median | σ shift p99 |\n|---|---|---|---|---|---|---|---|---|\n",
           (unsigned)a->radius[0]);
    for (int k = 0; k < a->nradii; k++) {
        double med = 0.0, high = 0.0;
        sigma_shift(rr[0].var, rr[k].var, nv, &med, &high);
        const double cpu = mcs_bench_summarise(rr[k].pass_cpu, a->runs).median;
        int noff = 0;
        const int r = (int)a->radius[k];
        for (int dy = -r; dy <= r; dy++)
            for (int dx = -r; dx <= r; dx++)
                noff += dx * dx + dy * dy <= r * r;
        printf("| %u | %d | %.0f | %.0f | %.0f | %.0f | %.3f | %.4f | %.4f |\n", (unsigned)r, noff,
               cpu / mpx, mcs_bench_summarise(rr[k].pass_wall, a->runs).median / mpx,
               mcs_bench_summarise(rr[k].pack, a->runs).median / mpx,
               mcs_bench_summarise(rr[k].total, a->runs).median / mpx, cpu / cpu0, med, high);
    }
}

int main(int argc, char **argv)
{
    struct args a;
    if (!parse_args(argc, argv, &a))
        return usage(argv[0]);
    struct mcs_frame f;
    char err[MCS_ERR_LEN] = "";
    if (mcs_exr_schema_read_frame(a.input, NULL, &f, err) != MCS_OK) {
        fprintf(stderr, "bench_budget_radius: %s: %s\n", a.input, err);
        return 1;
    }
    struct radius_runs *rr = calloc((size_t)a.nradii, sizeof *rr);
    const size_t nv = (size_t)MCS_CHANNELS * f.width * f.height;
    int rc = rr ? 0 : -1;
    for (int k = 0; rc == 0 && k < a.nradii; k++) {
        rr[k].e = engine_for(a.device, a.radius[k]);
        rr[k].var = malloc(nv * sizeof *rr[k].var);
        rc = rr[k].e && rr[k].var ? 0 : -1;
    }
    for (int run = -1; rc == 0 && run < a.runs; run++)
        for (int k = 0; rc == 0 && k < a.nradii; k++)
            rc = run_once(&rr[k], &f, run);
    if (rc == 0)
        print_table(&a, &f, rr);
    for (int k = 0; rr && k < a.nradii; k++) {
        mcs_denoise_engine_destroy(&rr[k].e);
        free(rr[k].var);
    }
    free(rr);
    mcs_frame_fini(&f);
    return rc == 0 ? 0 : 1;
}
