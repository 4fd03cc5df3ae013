/*
 * mcs_clock: the timers of mcstat's timing reports, in milliseconds as double.
 *
 * mcs_clock_now_ms: CLOCK_MONOTONIC (wall time that never jumps; only differences mean
 * anything). mcs_clock_cpu_ms: CLOCK_PROCESS_CPUTIME_ID (CPU time of every thread of the
 * process). mcs_clock_thread_cpu_ms: CLOCK_THREAD_CPUTIME_ID (the calling thread's alone).
 * All are thread-safe and never fail on Linux.
 */
#ifndef MCS_CLOCK_H
#define MCS_CLOCK_H

/** Monotonic wall-clock milliseconds since an arbitrary origin. */
double mcs_clock_now_ms(void);

/** CPU milliseconds used by the whole process so far. */
double mcs_clock_cpu_ms(void);

/** CPU milliseconds used by the calling thread so far. */
double mcs_clock_thread_cpu_ms(void);

#endif
