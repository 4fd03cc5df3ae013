/*
 * mcs_cpu: the AVX2 switch (mcs_cpu.h).
 */
#include "mcs_cpu.h"

#include <stdatomic.h>
#include <stdlib.h>
#include <string.h>

/* What mcs_cpu_avx2 answers; CPU_UNDECIDED until its first call after start or a reset. */
enum cpu_choice { CPU_UNDECIDED = 0, CPU_AVX2, CPU_BASELINE };

static atomic_int cpu_choice = CPU_UNDECIDED;

/* The environment asks for the baseline loops: the variable is set, not empty and not "0". */
static bool env_wants_baseline(void)
{
    const char *v = getenv(MCS_CPU_NO_AVX2_ENV);
    return v && v[0] != '\0' && strcmp(v, "0") != 0;
}

/* The CPU's answer; libgcc's feature probe also checks that the OS saves the YMM state. */
static enum cpu_choice cpu_decide(void)
{
    if (env_wants_baseline())
        return CPU_BASELINE;
#if defined(__x86_64__) && defined(__GNUC__)
    if (__builtin_cpu_supports("avx2"))
        return CPU_AVX2;
#endif
    return CPU_BASELINE;
}

bool mcs_cpu_avx2(void)
{
    int c = atomic_load_explicit(&cpu_choice, memory_order_relaxed);
    if (c == CPU_UNDECIDED) {
        c = cpu_decide();
        atomic_store_explicit(&cpu_choice, c, memory_order_relaxed);
    }
    return c == CPU_AVX2;
}

void mcs_cpu_force_baseline(bool baseline)
{
    atomic_store_explicit(&cpu_choice, baseline ? CPU_BASELINE : CPU_UNDECIDED,
                          memory_order_relaxed);
}
