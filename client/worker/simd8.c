/*
 * simd8: the worker's one AVX2 test (see simd8.h), with the switch that forces the scalar
 * fallback where the CPU has AVX2 (tests, $MCSTAT_NO_AVX2).
 */
#include "simd8.h"

#include <stdatomic.h>
#include <stdlib.h>
#include <string.h>

/* What s8_cpu_has_avx2 answers; S8_UNKNOWN until its first call after start or a reset. */
enum s8_state { S8_UNKNOWN = 0, S8_AVX2 = 1, S8_SCALAR = 2 };

static atomic_int s8_state = S8_UNKNOWN;

/* $MCSTAT_NO_AVX2 set and neither empty nor "0". */
static bool s8_env_scalar(void)
{
    const char *v = getenv(S8_NO_AVX2_ENV);
    return v && v[0] != '\0' && strcmp(v, "0") != 0;
}

bool s8_cpu_has_avx2(void)
{
    int s = atomic_load_explicit(&s8_state, memory_order_relaxed);
    if (s == S8_UNKNOWN) {
        s = !s8_env_scalar() && __builtin_cpu_supports("avx2") ? S8_AVX2 : S8_SCALAR;
        atomic_store_explicit(&s8_state, s, memory_order_relaxed);
    }
    return s == S8_AVX2;
}

void s8_force_scalar(bool scalar)
{
    atomic_store_explicit(&s8_state, scalar ? S8_SCALAR : S8_UNKNOWN, memory_order_relaxed);
}
