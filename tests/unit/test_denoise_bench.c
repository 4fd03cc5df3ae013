/*
 * test_denoise_bench: speed of the reference denoiser on a 1024² synthetic frame (ECOSYSTEM.md
 * §8's workload: radius 20, albedo + normal weights, most pairs accepted), one and two
 * threads. Not part of the default run: it skips unless MCSTAT_DENOISE_BENCH is set (its
 * value: a variant name, "mcl" when empty or "1"). The figures go to stdout.
 */
#include <omp.h>
#include <stdio.h>
#include <time.h>

#include "denoise_fixture.h"

#ifndef SIDE
#define SIDE 1024 /* px (-DSIDE=… for quick runs) */
#endif
#define BENCH_SPP   64
#define BENCH_VAR   0.05 /* per-sample variance of the synthetic radiance */
#define MAX_THREADS 2
#define ALBEDO_WAVE 97.0 /* px: slow albedo variation, a few edges in the window */
#define MEAN_WAVE_X 37.0
#define MEAN_WAVE_Y 23.0

static double clock_s(clockid_t id)
{
    struct timespec ts;
    clock_gettime(id, &ts);
    return ts.tv_sec + ts.tv_nsec * 1e-9;
}

/* Wall time, and the process's CPU time: on a shared machine the CPU time of a one-thread
 * run is the steadier figure (wall time includes waiting for a core). */
struct stamp {
    double wall, cpu;
};

static struct stamp stamp_now(void)
{
    return (struct stamp){clock_s(CLOCK_MONOTONIC), clock_s(CLOCK_PROCESS_CPUTIME_ID)};
}

static struct stamp stamp_since(struct stamp t0)
{
    const struct stamp t = stamp_now();
    return (struct stamp){t.wall - t0.wall, t.cpu - t0.cpu};
}

static void build(struct mcs_frame *f, enum mcs_variant v)
{
    struct mcs_layout l;
    assert_int_equal(mcs_layout_for_variant(v, MCS_FEATURES_DEFAULT, &l), MCS_OK);
    fx_frame_init_layout(f, &l, SIDE, SIDE);
    struct fx_rng r = {1};
    const size_t npix = (size_t)SIDE * SIDE;
    for (uint32_t y = 0; y < SIDE; y++) {
        for (uint32_t x = 0; x < SIDE; x++) {
            const double m = 1.0 + 0.5 * sin(x / MEAN_WAVE_X) * cos(y / MEAN_WAVE_Y);
            const double noise = sqrt(BENCH_VAR / BENCH_SPP) * (fx_uniform(&r) - 0.5) * 3.46;
            struct fx_pixel p = fx_pixel_gray(BENCH_SPP, m + noise, BENCH_VAR);
            p.kurt = 2.5 + fx_uniform(&r);
            p.cx = 0.02 * (fx_uniform(&r) - 0.5);
            fx_set_pixel(f, x, y, &p);
            f->albedo[y * SIDE + x] = (float)(0.5 + 0.01 * floor(x / ALBEDO_WAVE));
            (void)npix;
        }
    }
}

static void test_bench(void **state)
{
    (void)state;
    const char *name = getenv("MCSTAT_DENOISE_BENCH");
    enum mcs_variant v = MCS_VARIANT_MCL;
    if (name && *name && !(name[0] == '1' && !name[1]))
        assert_true(mcs_variant_parse(name, &v));
    struct mcs_frame f;
    build(&f, v);
    const size_t n = (size_t)FX_RGB * SIDE * SIDE;
    float *rgb = malloc(n * sizeof *rgb), *var = malloc(n * sizeof *var);
    assert_non_null(rgb);
    assert_non_null(var);
    for (int threads = 1; threads <= MAX_THREADS; threads++) {
        omp_set_num_threads(threads);
        struct mcs_denoise_packed pk;
        struct stamp t0 = stamp_now();
        assert_int_equal(mcs_denoise_pack(&f, v, NULL, &pk), MCS_OK);
        const struct stamp t_pack = stamp_since(t0);
        printf("%s %d² %d thread(s), wall (cpu) s: pack %.3f (%.3f)", mcs_variant_name(v), SIDE,
               threads, t_pack.wall, t_pack.cpu);
        const struct mcs_denoise_plan *p = &pk.plan;
        struct stamp total = {0, 0};
        for (uint32_t q = 0; q < p->npasses; q++) {
            t0 = stamp_now();
            assert_int_equal(mcs_denoise_ref_pass(&pk, &p->pass[q], 0, 0, SIDE, SIDE), MCS_OK);
            const struct stamp t = stamp_since(t0);
            total.wall += t.wall;
            total.cpu += t.cpu;
            printf(", pass %u %.3f (%.3f)", q, t.wall, t.cpu);
        }
        t0 = stamp_now();
        assert_int_equal(mcs_denoise_ref_frame(&pk, rgb, var, NULL), MCS_OK);
        const struct stamp t_frame = stamp_since(t0);
        printf(", all passes %.3f (%.3f); mcs_denoise_ref_frame %.3f (%.3f)\n", total.wall,
               total.cpu, t_frame.wall, t_frame.cpu);
        mcs_denoise_packed_fini(&pk);
    }
    free(rgb);
    free(var);
    mcs_frame_fini(&f);
}

int main(void)
{
    if (!getenv("MCSTAT_DENOISE_BENCH"))
        mcs_test_skip("set MCSTAT_DENOISE_BENCH=1 (or a variant name) to time the reference");
    const struct CMUnitTest tests[] = {cmocka_unit_test(test_bench)};
    return cmocka_run_group_tests(tests, NULL, NULL);
}
