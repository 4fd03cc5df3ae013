/*
 * mcs_cpu: the library's one switch between its AVX2 loops and their baseline twins.
 *
 * The build has no -march flag: a loop that has an AVX2 form is compiled twice, once with
 * target("avx2") and once for baseline x86-64, and mcs_cpu_avx2() picks one at each call. Both
 * forms compute the same bits (lane arithmetic is scalar arithmetic, and the AVX2 target does
 * not enable FMA contraction), so the baseline form can be checked on a CPU that has AVX2:
 * $MCSTAT_NO_AVX2 (the worker's switch too) or mcs_cpu_force_baseline selects it.
 *
 * Thread-safety: both functions are; the answer is an atomic decided once.
 */
#ifndef MCS_CPU_H
#define MCS_CPU_H

#include <stdbool.h>

/* Set, and neither empty nor "0", at the first mcs_cpu_avx2 call: the baseline loops run even
   where the CPU has AVX2. */
#define MCS_CPU_NO_AVX2_ENV "MCSTAT_NO_AVX2"

/** True when the AVX2 loops run: this CPU (and its OS) has AVX2, $MCSTAT_NO_AVX2 was unset at
    the first call, and mcs_cpu_force_baseline(true) is not in effect. An atomic load once
    decided: cheap enough to make per tile. */
bool mcs_cpu_avx2(void);

/** true: every later mcs_cpu_avx2 answers false (the baseline loops, for tests); false: the
    next call decides again from the CPU and the environment. Not while another thread runs
    the loops it selects: their results do not depend on it, their speed does. */
void mcs_cpu_force_baseline(bool baseline);

#endif
