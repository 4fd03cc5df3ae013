/*
 * mcs_clock: clock_gettime in milliseconds (mcs_clock.h).
 */
#include "mcs_clock.h"

#include <time.h>

#define MS_PER_S  1e3
#define NS_PER_MS 1e6

static double clock_ms(clockid_t id)
{
    struct timespec ts;
    clock_gettime(id, &ts);
    return (double)ts.tv_sec * MS_PER_S + (double)ts.tv_nsec / NS_PER_MS;
}

double mcs_clock_now_ms(void)
{
    return clock_ms(CLOCK_MONOTONIC);
}

double mcs_clock_cpu_ms(void)
{
    return clock_ms(CLOCK_PROCESS_CPUTIME_ID);
}

double mcs_clock_thread_cpu_ms(void)
{
    return clock_ms(CLOCK_THREAD_CPUTIME_ID);
}
