/* mcs_bench: clocks, medians and the run-count argument shared by the benchmarks. */
#include "mcs_bench.h"

#include <stdio.h>
#include <stdlib.h>
#include <time.h>

static double clock_s(clockid_t id)
{
    struct timespec ts;
    clock_gettime(id, &ts);
    return (double)ts.tv_sec + (double)ts.tv_nsec / MCS_BENCH_NS_PER_S;
}

double mcs_bench_wall_s(void)
{
    return clock_s(CLOCK_MONOTONIC);
}

double mcs_bench_cpu_s(void)
{
    return clock_s(CLOCK_THREAD_CPUTIME_ID);
}

static int cmp_double(const void *a, const void *b)
{
    const double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

struct mcs_bench_summary mcs_bench_summarise(double *v, int n)
{
    qsort(v, (size_t)n, sizeof *v, cmp_double);
    return (struct mcs_bench_summary){v[n / 2], v[0], v[n - 1]};
}

int mcs_bench_runs(int argc, char **argv, int fallback, int max, int *runs)
{
    *runs = fallback;
    if (argc < 2)
        return 1;
    char *end;
    const long v = strtol(argv[1], &end, 10);
    if (*end || end == argv[1] || v < 1 || v > max) {
        fprintf(stderr, "usage: %s [runs 1..%d]\n", argv[0], max);
        return 0;
    }
    *runs = (int)v;
    return 1;
}
