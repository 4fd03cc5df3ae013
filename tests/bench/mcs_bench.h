/*
 * mcs_bench: what every benchmark in tests/bench needs: clocks, the median of repeated runs,
 * and the run-count argument. Linked into every bench_*.c by tests/bench/CMakeLists.txt.
 */
#ifndef MCS_BENCH_H
#define MCS_BENCH_H

#define MCS_BENCH_NS_PER_S 1e9

/** Wall-clock seconds (CLOCK_MONOTONIC): for benchmarks that include I/O or several threads. */
double mcs_bench_wall_s(void);

/**
 * CPU seconds of the calling thread (CLOCK_THREAD_CPUTIME_ID): for single-threaded compute
 * benchmarks on a shared machine, where time spent descheduled is not time the code took.
 */
double mcs_bench_cpu_s(void);

struct mcs_bench_summary {
    double median, min, max;
};

/** Median, min and max of v[0..n) (n ≥ 1); sorts v in place. */
struct mcs_bench_summary mcs_bench_summarise(double *v, int n);

/**
 * The optional first argument: a run count in 1..max; `fallback` when absent. Prints a usage
 * line and returns 0 when the argument is not such a number, else returns 1.
 */
int mcs_bench_runs(int argc, char **argv, int fallback, int max, int *runs);

#endif
