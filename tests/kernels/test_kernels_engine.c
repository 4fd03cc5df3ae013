/*
 * test_kernels_engine: the engine's frame entries, mcs_denoise_engine_run (what `mcstat
 * denoise` calls) and mcs_denoise_engine_variance (the budget's variance passes, what the
 * daemon calls every iteration), on both devices: the C reference ("cpu") and OpenCL.
 *
 * Checked: run's image and variance equal the C reference's (mcs_denoise_ref_run) bit for
 * bit and its non-finite count is the number of corrupted pixels; run's error paths (a layout
 * that cannot serve the variant, a result image of another size, a variant the engine was
 * not built for, an unknown variant); the variance entry equals a full run's denoised
 * variance rescaled by s², bit for bit, runs pass U alone (its timings list one pass, and a
 * sabotaged plan would show), refuses variants without a denoised-variance rule; and the
 * budget computed from (noisy, denoised) on the frame's scale does not change when the
 * radiance is scaled by a power of two.
 *
 * SKIPPED (exit 77) when no OpenCL device exists and MCSTAT_REQUIRE_OPENCL is not exactly
 * "1"; with "1" a missing device fails the test.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "../unit/denoise_fixture.h"
#include "engine.h"
#include "mcs_budget.h"

#define W           40 /* px: not a multiple of 16 */
#define H           30
#define SEED        2024u
#define MAX_SPP     40 /* adaptive-looking counts in [1, MAX_SPP] */
#define EDGE_X      (W / 2)
#define DARK        0.25      /* radiance left of the edge */
#define BRIGHT      3.0       /* right of it */
#define POW2_SCALE  1048576.0 /* 2^20: scaling radiance by it changes no bit but the exponent */
#define NDEVICES    2
#define BAD_PIXELS  3
#define SMALLER     1 /* px: a result image this much narrower than the frame */
#define NOT_VARIANT 99

static struct mcs_denoise_engine *engines[NDEVICES]; /* [0] cpu, [1] opencl */
static const char *const device_names[NDEVICES] = {"cpu", "opencl"};

/* ---- frames ---- */

/* A vertical edge between a dark and a bright region, exponential noise (skewed), albedo
 * changing at the edge. */
static void sample_edge(const void *ctx, uint32_t x, uint32_t y, uint32_t k, struct fx_rng *r,
                        struct mcs_sample *s)
{
    (void)ctx;
    (void)y;
    (void)k;
    const bool right = x >= EDGE_X;
    s->u = fx_uniform(r);
    s->v = fx_uniform(r);
    for (int c = 0; c < FX_RGB; c++) {
        const double e = -log(1.0 - fx_uniform(r));
        s->rgb[c] = (right ? BRIGHT : DARK) * e * (1.0 + 0.25 * c);
        s->albedo[c] = right ? 0.7f : 0.3f;
    }
    s->normal[2] = FX_NORMAL_Z;
}

static uint32_t *spp_adaptive(void)
{
    uint32_t *spp = malloc(sizeof *spp * W * H);
    assert_non_null(spp);
    struct fx_rng r = {SEED};
    for (uint32_t i = 0; i < W * H; i++)
        spp[i] = 1 + (uint32_t)(fx_uniform(&r) * MAX_SPP);
    return spp;
}

static void frame_edge(struct mcs_frame *f, double k_scale)
{
    uint32_t *spp = spp_adaptive();
    fx_frame_sampled(f, W, H, spp, 0, sample_edge, NULL, k_scale, SEED);
    free(spp);
}

/* ---- helpers ---- */

static float *planes_alloc(void)
{
    float *p = calloc((size_t)FX_RGB * W * H, sizeof *p);
    assert_non_null(p);
    return p;
}

/* A result image that owns rgb and denoised_variance of w × h pixels. */
static void image_alloc(struct mcs_result_image *img, uint32_t w, uint32_t h)
{
    memset(img, 0, sizeof *img);
    img->width = w;
    img->height = h;
    img->rgb = calloc((size_t)FX_RGB * w * h, sizeof *img->rgb);
    img->denoised_variance = calloc((size_t)FX_RGB * w * h, sizeof *img->denoised_variance);
    assert_non_null(img->rgb);
    assert_non_null(img->denoised_variance);
}

static void image_free(struct mcs_result_image *img)
{
    free(img->rgb);
    free(img->denoised_variance);
    memset(img, 0, sizeof *img);
}

static size_t count_differing(const float *a, const float *b, size_t n)
{
    size_t d = 0;
    for (size_t i = 0; i < n; i++)
        d += memcmp(&a[i], &b[i], sizeof a[i]) != 0;
    return d;
}

static void run_ok(struct mcs_denoise_engine *e, const struct mcs_frame *f, enum mcs_variant v,
                   struct mcs_result_image *img, struct mcs_denoise_timings *t)
{
    char err[MCS_ERR_LEN] = "";
    const mcs_result rc = mcs_denoise_engine_run(e, f, v, img, t, err);
    if (rc != MCS_OK)
        fail_msg("run %s on %s: %s", mcs_variant_name(v), mcs_denoise_engine_info(e)->device, err);
}

static void variance_ok(struct mcs_denoise_engine *e, const struct mcs_frame *f, enum mcs_variant v,
                        float *var, struct mcs_denoise_timings *t)
{
    char err[MCS_ERR_LEN] = "";
    const mcs_result rc = mcs_denoise_engine_variance(e, f, v, var, t, err);
    if (rc != MCS_OK)
        fail_msg("variance %s on %s: %s", mcs_variant_name(v), mcs_denoise_engine_info(e)->device,
                 err);
}

/* ---- mcs_denoise_engine_run ---- */

/* Variants covering every kind of pass (U, L, discriminator, mean; Moon, Johnson, JB). */
static const enum mcs_variant run_variants[] = {
    MCS_VARIANT_NOISY, MCS_VARIANT_MOON,    MCS_VARIANT_STATMC,  MCS_VARIANT_MC,
    MCS_VARIANT_MCL,   MCS_VARIANT_ASM_MCL, MCS_VARIANT_ASN_MCL, MCS_VARIANT_MT5_JB};
#define NRUN (sizeof run_variants / sizeof run_variants[0])

/* On both devices, run's outputs are the C reference's bits; the metadata is filled in. */
static void test_run_equals_reference(void **state)
{
    (void)state;
    struct mcs_frame f;
    frame_edge(&f, 1.0);
    const size_t n = (size_t)FX_RGB * W * H;
    /* Guard on (the engines' default), then off through mcs_denoise_engine_set_guard. */
    for (size_t i = 0; i < 2 * NRUN; i++) {
        const bool guard = i < NRUN;
        struct fx_out want;
        fx_run_guard(&f, run_variants[i % NRUN], true, guard, &want);
        for (int d = 0; d < NDEVICES; d++)
            mcs_denoise_engine_set_guard(engines[d], guard);
        for (int d = 0; d < NDEVICES; d++) {
            struct mcs_result_image img;
            image_alloc(&img, W, H);
            run_ok(engines[d], &f, run_variants[i % NRUN], &img, NULL);
            const size_t drgb = count_differing(want.rgb, img.rgb, n);
            /* The image's variance is ÷ s²; the reference's is unscaled (× s² in double). */
            const double s2 = f.scale * f.scale;
            for (size_t j = 0; j < n; j++)
                img.denoised_variance[j] = (float)(img.denoised_variance[j] * s2);
            const size_t dvar = count_differing(want.var, img.denoised_variance, n);
            printf("  %-8s %-6s guard %-3s image: %zu of %zu values differ, variance: %zu differ\n",
                   mcs_variant_name(run_variants[i % NRUN]), device_names[d],
                   guard ? "on" : "off", drgb, n, dvar);
            assert_int_equal(drgb, 0);
            assert_int_equal(dvar, 0);
            assert_int_equal(img.nonfinite, 0);
            assert_string_equal(img.variant, mcs_variant_name(run_variants[i % NRUN]));
            assert_string_equal(img.device, mcs_denoise_engine_info(engines[d])->device);
            assert_true(img.denoise_seconds >= 0.0);
            image_free(&img);
        }
        fx_out_free(&want);
    }
    for (int d = 0; d < NDEVICES; d++)
        mcs_denoise_engine_set_guard(engines[d], true);
    mcs_frame_fini(&f);
}

/* Corrupted noisy means: the count is the number of corrupted pixels, on both devices, the
 * same as the reference's, and those pixels come out 0 and nothing non-finite comes out. A
 * corrupted variance only makes its pixel keep its noisy mean (not 0, not counted). */
static void test_run_nonfinite_count(void **state)
{
    (void)state;
    struct mcs_frame f;
    frame_edge(&f, 1.0);
    const size_t npix = (size_t)W * H, n = FX_RGB * npix;
    const size_t bad[BAD_PIXELS] = {5 * W + 7, 11 * W + EDGE_X, (H - 1) * W + W - 1};
    f.plane[0][MCS_STAT_MEAN][bad[0]] = NAN;
    f.plane[0][MCS_STAT_MEAN][npix + bad[1]] = INFINITY;
    const size_t kept = 20 * W + 9;
    f.plane[0][MCS_STAT_M2][kept] = NAN;
    f.rgb[2 * npix + bad[2]] = -INFINITY;
    struct fx_out want;
    fx_run_guard(&f, MCS_VARIANT_MCL, true, true, &want);
    assert_int_equal(want.counts.nonfinite, BAD_PIXELS);
    for (int d = 0; d < NDEVICES; d++) {
        struct mcs_result_image img;
        image_alloc(&img, W, H);
        run_ok(engines[d], &f, MCS_VARIANT_MCL, &img, NULL);
        printf("  %-6s non-finite pixels: %llu\n", device_names[d],
               (unsigned long long)img.nonfinite);
        assert_int_equal(img.nonfinite, BAD_PIXELS);
        assert_int_equal(count_differing(want.rgb, img.rgb, n), 0);
        assert_true(fx_all_finite(img.rgb, n));
        assert_true(fx_all_finite(img.denoised_variance, n));
        for (int b = 0; b < BAD_PIXELS; b++)
            for (int c = 0; c < FX_RGB; c++)
                assert_true(img.rgb[(size_t)c * npix + bad[b]] == 0.0f);
        for (int c = 0; c < FX_RGB; c++)
            mcs_assert_close(img.rgb[(size_t)c * npix + kept], f.rgb[(size_t)c * npix + kept],
                             1e-6, f.rgb[(size_t)c * npix + kept], "kept noisy mean");
        image_free(&img);
    }
    fx_out_free(&want);
    mcs_frame_fini(&f);
}

static void expect_error(mcs_result got, mcs_result want, const char *err, const char *what)
{
    printf("  %-34s -> %s: %s\n", what, mcs_errname(got), err);
    assert_int_equal(got, want);
    assert_true(err[0] != '\0');
}

/* Each bad request gets its typed error and a message; nothing is written. */
static void test_run_errors(void **state)
{
    (void)state;
    struct mcs_frame f;
    frame_edge(&f, 1.0);
    struct mcs_layout small;
    assert_int_equal(mcs_layout_for_variant(MCS_VARIANT_M, MCS_FEATURES_DEFAULT, &small), MCS_OK);
    assert_false(mcs_layout_serves(&small, MCS_VARIANT_MT5));
    struct mcs_frame fs;
    fx_frame_init_layout(&fs, &small, W, H);
    const struct mcs_denoise_engine_options only_mcl = {.device = "cpu",
                                                        .variants = 1u << MCS_VARIANT_MCL};
    struct mcs_denoise_engine *e_mcl = NULL;
    char err[MCS_ERR_LEN] = "";
    assert_int_equal(mcs_denoise_engine_create(&only_mcl, &e_mcl, err), MCS_OK);
    for (int d = 0; d < NDEVICES; d++) {
        struct mcs_result_image img, narrow;
        image_alloc(&img, W, H);
        image_alloc(&narrow, W - SMALLER, H);
        err[0] = '\0';
        expect_error(mcs_denoise_engine_run(engines[d], &fs, MCS_VARIANT_MT5, &img, NULL, err),
                     MCS_ERR_LAYOUT, err, "layout m, variant mt5");
        err[0] = '\0';
        expect_error(mcs_denoise_engine_run(engines[d], &f, MCS_VARIANT_MCL, &narrow, NULL, err),
                     MCS_ERR_MISMATCH, err, "result image 1 px narrower");
        err[0] = '\0';
        expect_error(
            mcs_denoise_engine_run(engines[d], &f, (enum mcs_variant)NOT_VARIANT, &img, NULL, err),
            MCS_ERR_INVALID_ARGUMENT, err, "variant number 99");
        for (size_t i = 0; i < (size_t)FX_RGB * W * H; i++)
            assert_true(img.rgb[i] == 0.0f);
        image_free(&img);
        image_free(&narrow);
    }
    struct mcs_result_image img;
    image_alloc(&img, W, H);
    err[0] = '\0';
    expect_error(mcs_denoise_engine_run(e_mcl, &f, MCS_VARIANT_MC, &img, NULL, err),
                 MCS_ERR_UNSUPPORTED, err, "mc on an engine built for mcl");
    run_ok(e_mcl, &f, MCS_VARIANT_MCL, &img, NULL);
    image_free(&img);
    mcs_denoise_engine_destroy(&e_mcl);
    mcs_frame_fini(&fs);
    mcs_frame_fini(&f);
}

/* ---- mcs_denoise_engine_variance ---- */

static const enum mcs_variant asm_variants[] = {MCS_VARIANT_ASM_M, MCS_VARIANT_ASM_MC,
                                                MCS_VARIANT_ASM_MCL};
#define NASM (sizeof asm_variants / sizeof asm_variants[0])

/* The variance entry is a full run's denoised variance (both on the frame's scale, ÷ s²), bit
 * for bit, and it runs pass U alone. */
static void test_variance_equals_run(void **state)
{
    (void)state;
    struct mcs_frame f;
    frame_edge(&f, 1.0);
    const size_t n = (size_t)FX_RGB * W * H;
    for (size_t i = 0; i < NASM; i++) {
        for (int d = 0; d < NDEVICES; d++) {
            struct mcs_result_image img;
            image_alloc(&img, W, H);
            struct mcs_denoise_timings full, only;
            run_ok(engines[d], &f, asm_variants[i], &img, &full);
            float *vd = planes_alloc();
            variance_ok(engines[d], &f, asm_variants[i], vd, &only);
            const size_t differ = count_differing(vd, img.denoised_variance, n);
            /* The pass did something: the denoised variance is not the noisy one. */
            const size_t changed = count_differing(vd, f.plane[0][MCS_STAT_M2], n);
            printf("  %-8s %-6s passes %u of %u (%.2f of %.2f ms): %zu of %zu differ from the run, "
                   "%zu differ from the noisy variance\n",
                   mcs_variant_name(asm_variants[i]), device_names[d], only.npasses, full.npasses,
                   only.total_ms, full.total_ms, differ, n, changed);
            assert_int_equal(differ, 0);
            assert_true(changed > n / 2);
            assert_int_equal(only.npasses, 1);
            assert_int_equal(only.pass_kind[0], MCS_DENOISE_PASS_VAR_U);
            assert_true(full.npasses > 1 &&
                        full.pass_kind[full.npasses - 1] == MCS_DENOISE_PASS_MEAN);
            free(vd);
            image_free(&img);
        }
    }
    mcs_frame_fini(&f);
}

/* The budget from (noisy, denoised), both on the frame's scale, is the same for radiance
 * scaled by 2^20 (a denoised variance left unscaled would be 2^40 too large against the noisy
 * one there and move the σ of every pixel where it wins). */
static void test_variance_budget_scale_invariant(void **state)
{
    (void)state;
    const double k[] = {1.0, POW2_SCALE};
    const size_t npix = (size_t)W * H;
    double *sigma[2];
    uint32_t *nstar[2];
    for (int s = 0; s < 2; s++) {
        struct mcs_frame f;
        frame_edge(&f, k[s]);
        float *vd = planes_alloc();
        variance_ok(engines[1], &f, MCS_VARIANT_ASM_MCL, vd, NULL);
        sigma[s] = calloc(npix, sizeof *sigma[s]);
        nstar[s] = calloc(npix, sizeof *nstar[s]);
        uint64_t *n = calloc(npix, sizeof *n);
        assert_non_null(sigma[s]);
        assert_non_null(nstar[s]);
        assert_non_null(n);
        for (size_t i = 0; i < npix; i++)
            n[i] = f.n[i];
        assert_int_equal(mcs_budget_sigma(f.plane[0][MCS_STAT_M2], vd, npix, npix, sigma[s], NULL),
                         MCS_OK);
        assert_int_equal(mcs_budget_allocate(NULL, n, sigma[s], npix, nstar[s], NULL), MCS_OK);
        printf("  radiance x %-9g scale %.6g\n", k[s], f.scale);
        free(n);
        free(vd);
        mcs_frame_fini(&f);
    }
    size_t sdiff = 0, ndiff = 0;
    for (size_t i = 0; i < npix; i++) {
        sdiff += sigma[0][i] != sigma[1][i];
        ndiff += nstar[0][i] != nstar[1][i];
    }
    printf("  sigma: %zu of %zu pixels differ; budget: %zu differ\n", sdiff, npix, ndiff);
    assert_int_equal(sdiff, 0);
    assert_int_equal(ndiff, 0);
    for (int s = 0; s < 2; s++) {
        free(sigma[s]);
        free(nstar[s]);
    }
}

/* Variants whose rule needs no denoised variance, and bad arguments, are refused. */
static void test_variance_errors(void **state)
{
    (void)state;
    struct mcs_frame f;
    frame_edge(&f, 1.0);
    float *vd = planes_alloc();
    const enum mcs_variant refused[] = {MCS_VARIANT_MCL, MCS_VARIANT_ASN_MCL, MCS_VARIANT_NOISY,
                                        MCS_VARIANT_MT5_JB};
    for (int d = 0; d < NDEVICES; d++) {
        char err[MCS_ERR_LEN] = "";
        for (size_t i = 0; i < sizeof refused / sizeof refused[0]; i++) {
            err[0] = '\0';
            expect_error(mcs_denoise_engine_variance(engines[d], &f, refused[i], vd, NULL, err),
                         MCS_ERR_UNSUPPORTED, err, mcs_variant_name(refused[i]));
        }
        assert_int_equal(
            mcs_denoise_engine_variance(engines[d], &f, MCS_VARIANT_ASM_MCL, NULL, NULL, err),
            MCS_ERR_INVALID_ARGUMENT);
        assert_int_equal(mcs_denoise_engine_variance(NULL, &f, MCS_VARIANT_ASM_MCL, vd, NULL, err),
                         MCS_ERR_MISSING_CONTEXT);
    }
    for (size_t i = 0; i < (size_t)FX_RGB * W * H; i++)
        assert_true(vd[i] == 0.0f);
    free(vd);
    mcs_frame_fini(&f);
}

/* ---- set-up ---- */

/* LeakSanitizer: PoCL 3.1 keeps what LLVM allocates while it compiles a kernel (a cold cache
 * only). Those allocations are PoCL's and LLVM's, not ours. */
const char *__lsan_default_suppressions(void);
const char *__lsan_default_suppressions(void)
{
    return "leak:libpocl.so\nleak:libLLVM-15.so\n";
}

static void open_engines(void)
{
    for (int d = 0; d < NDEVICES; d++) {
        char err[MCS_ERR_LEN] = "";
        const struct mcs_denoise_engine_options o = {.device = device_names[d],
                                                     .variance_out = true};
        const mcs_result rc = mcs_denoise_engine_create(&o, &engines[d], err);
        if (rc == MCS_ERR_CL_PLATFORM && !mcs_denoise_opencl_required()) {
            mcs_denoise_engine_destroy(&engines[0]);
            mcs_test_skip(err);
        }
        if (rc != MCS_OK) {
            fprintf(stderr, "test_kernels_engine: %s engine: %s (%s)\n", device_names[d], err,
                    mcs_errname(rc));
            exit(EXIT_FAILURE);
        }
    }
    printf("devices: %s | %s\n", mcs_denoise_engine_info(engines[0])->device,
           mcs_denoise_engine_info(engines[1])->device);
}

int main(void)
{
    open_engines();
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_run_equals_reference),
        cmocka_unit_test(test_run_nonfinite_count),
        cmocka_unit_test(test_run_errors),
        cmocka_unit_test(test_variance_equals_run),
        cmocka_unit_test(test_variance_budget_scale_invariant),
        cmocka_unit_test(test_variance_errors),
    };
    const int failed = cmocka_run_group_tests(tests, NULL, NULL);
    for (int d = 0; d < NDEVICES; d++)
        mcs_denoise_engine_destroy(&engines[d]);
    return failed;
}
