/*
 * test_budget_radius: the budget's variance pass over a smaller window than the image's
 * (mcs_denoise_packed_window, mcs_denoise_engine_set_budget_radius; the daemon's
 * budget_radius), on both devices: the C reference ("cpu") and OpenCL.
 *
 * Checked: cutting a packed frame's window keeps exactly the offsets within r, in pack's
 * order, with pack's spatial exponents, and r = MCS_DENOISE_RADIUS keeps all of them; bad
 * radii and plans with more than pass U are refused and change nothing; the engine's variance
 * entry at radius r equals the reference's pass U over the cut window bit for bit on both
 * devices (OpenCL through its own budget program), differs from the radius-20 variance, and
 * returns to the radius-20 bits when set back; the image's run is untouched by the budget
 * radius; the setter refuses radii out of range and keeps its radius.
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

#define W        44 /* px: not a multiple of 16 */
#define H        36
#define SEED     4242u
#define MAX_SPP  24
#define EDGE_X   (W / 3)
#define DARK     0.4
#define BRIGHT   2.5
#define NDEVICES 2
#define R_SMALL  5
#define R_MID    7
#define R_BAD    (MCS_DENOISE_RADIUS + 1)

static struct mcs_denoise_engine *engines[NDEVICES]; /* [0] cpu, [1] opencl */
static const char *const device_names[NDEVICES] = {"cpu", "opencl"};

/* An edge between a dark and a bright region with skewed noise, albedo changing at it. */
static void sample_edge(const void *ctx, uint32_t x, uint32_t y, uint32_t k, struct fx_rng *r,
                        struct mcs_sample *s)
{
    (void)ctx;
    (void)k;
    const bool right = x + y / 4 >= EDGE_X;
    s->u = fx_uniform(r);
    s->v = fx_uniform(r);
    for (int c = 0; c < FX_RGB; c++) {
        const double e = -log(1.0 - fx_uniform(r));
        s->rgb[c] = (right ? BRIGHT : DARK) * e * (1.0 + 0.2 * c);
        s->albedo[c] = right ? 0.6f : 0.2f;
    }
    s->normal[2] = FX_NORMAL_Z;
}

static void frame_edge(struct mcs_frame *f)
{
    uint32_t *spp = malloc(sizeof *spp * W * H);
    assert_non_null(spp);
    struct fx_rng r = {SEED};
    for (uint32_t i = 0; i < W * H; i++)
        spp[i] = 3 + (uint32_t)(fx_uniform(&r) * MAX_SPP);
    fx_frame_sampled(f, W, H, spp, 0, sample_edge, NULL, 1.0, SEED);
    free(spp);
}

static float *planes_alloc(void)
{
    float *p = calloc((size_t)FX_RGB * W * H, sizeof *p);
    assert_non_null(p);
    return p;
}

/* Values of a and b whose bits differ. */
static size_t count_differing(const float *a, const float *b, size_t n)
{
    size_t d = 0;
    for (size_t i = 0; i < n; i++) {
        uint32_t x, y;
        memcpy(&x, &a[i], sizeof x);
        memcpy(&y, &b[i], sizeof y);
        d += x != y;
    }
    return d;
}

/* f packed for asm+mcl's budget, its plan cut to pass U. */
static void pack_budget(const struct mcs_frame *f, struct mcs_denoise_packed *pk)
{
    const struct mcs_denoise_opts o = {.budget_only = true};
    assert_int_equal(mcs_denoise_pack(f, MCS_VARIANT_ASM_MCL, &o, pk), MCS_OK);
    assert_int_equal(mcs_denoise_plan_variance_only(&pk->plan), MCS_OK);
}

/* The reference's pass U over pk's window, stored on the frame's scale like the engine's. */
static void reference_variance(struct mcs_denoise_packed *pk, float *out)
{
    for (uint32_t p = 0; p < pk->plan.npasses; p++)
        assert_int_equal(mcs_denoise_ref_pass(pk, &pk->plan.pass[p], 0, 0, W, H), MCS_OK);
    assert_int_equal(mcs_denoise_ref_store_variance(pk, 0, 0, W, H, out, NULL), MCS_OK);
}

static void variance_ok(struct mcs_denoise_engine *e, const struct mcs_frame *f, float *var)
{
    char err[MCS_ERR_LEN] = "";
    const mcs_result rc = mcs_denoise_engine_variance(e, f, MCS_VARIANT_ASM_MCL, var, NULL, err);
    if (rc != MCS_OK)
        fail_msg("variance on %s: %s", mcs_denoise_engine_info(e)->device, err);
}

static void set_radius_ok(struct mcs_denoise_engine *e, uint32_t r)
{
    char err[MCS_ERR_LEN] = "";
    const mcs_result rc = mcs_denoise_engine_set_budget_radius(e, r, err);
    if (rc != MCS_OK)
        fail_msg("budget radius %u on %s: %s", (unsigned)r, mcs_denoise_engine_info(e)->device,
                 err);
    assert_int_equal(mcs_denoise_engine_budget_radius(e), r);
}

/* The cut window: the offsets within r in pack's order with pack's exponents; r = 20 is all. */
static void test_window_cut(void **state)
{
    (void)state;
    struct mcs_frame f;
    frame_edge(&f);
    struct mcs_denoise_packed full, cut;
    pack_budget(&f, &full);
    pack_budget(&f, &cut);
    assert_int_equal(mcs_denoise_packed_window(&cut, MCS_DENOISE_RADIUS), MCS_OK);
    assert_int_equal(cut.noffsets, full.noffsets);
    assert_int_equal(cut.plan.radius, MCS_DENOISE_RADIUS);
    assert_int_equal(mcs_denoise_packed_window(&cut, R_SMALL), MCS_OK);
    const int32_t r2 = R_SMALL * R_SMALL;
    uint32_t n = 0;
    for (uint32_t o = 0; o < full.noffsets; o++) {
        const int32_t dx = full.off_dx[o], dy = full.off_dy[o];
        if (dx * dx + dy * dy > r2)
            continue;
        assert_true(n < cut.noffsets);
        assert_int_equal(cut.off_dx[n], dx);
        assert_int_equal(cut.off_dy[n], dy);
        assert_memory_equal(&cut.es[n], &full.es[o], sizeof cut.es[n]);
        n++;
    }
    printf("  radius %d: %u of %u offsets\n", R_SMALL, cut.noffsets, full.noffsets);
    assert_int_equal(cut.noffsets, n);
    assert_int_equal(cut.plan.radius, R_SMALL);
    assert_int_equal(cut.plan.halo, R_SMALL);
    /* Refused, and nothing changes: radii out of range; a plan with the image's passes. */
    assert_int_equal(mcs_denoise_packed_window(&cut, 0), MCS_ERR_INVALID_ARGUMENT);
    assert_int_equal(mcs_denoise_packed_window(&cut, R_BAD), MCS_ERR_INVALID_ARGUMENT);
    assert_int_equal(mcs_denoise_packed_window(NULL, R_SMALL), MCS_ERR_INVALID_ARGUMENT);
    assert_int_equal(cut.noffsets, n);
    struct mcs_denoise_packed whole;
    assert_int_equal(mcs_denoise_pack(&f, MCS_VARIANT_ASM_MCL, NULL, &whole), MCS_OK);
    const uint32_t all = whole.noffsets;
    assert_int_equal(mcs_denoise_packed_window(&whole, R_SMALL), MCS_ERR_INVALID_ARGUMENT);
    assert_int_equal(whole.noffsets, all);
    mcs_denoise_packed_fini(&whole);
    mcs_denoise_packed_fini(&cut);
    mcs_denoise_packed_fini(&full);
    mcs_frame_fini(&f);
}

/* The engine at a budget radius: the reference's bits over the cut window on both devices,
 * not the radius-20 bits, and the radius-20 bits again when set back. */
static void test_engine_radius(void **state)
{
    (void)state;
    struct mcs_frame f;
    frame_edge(&f);
    const size_t n = (size_t)FX_RGB * W * H;
    float *at20 = planes_alloc(), *got = planes_alloc();
    const uint32_t radii[] = {R_SMALL, R_MID};
    for (size_t i = 0; i < sizeof radii / sizeof radii[0]; i++) {
        struct mcs_denoise_packed pk;
        pack_budget(&f, &pk);
        assert_int_equal(mcs_denoise_packed_window(&pk, radii[i]), MCS_OK);
        float *want = planes_alloc();
        reference_variance(&pk, want);
        mcs_denoise_packed_fini(&pk);
        for (int d = 0; d < NDEVICES; d++) {
            set_radius_ok(engines[d], MCS_DENOISE_RADIUS);
            variance_ok(engines[d], &f, at20);
            set_radius_ok(engines[d], radii[i]);
            variance_ok(engines[d], &f, got);
            const size_t dref = count_differing(want, got, n);
            const size_t d20 = count_differing(at20, got, n);
            printf("  %-6s radius %u: %zu of %zu values differ from the reference's, %zu from "
                   "radius %d's\n",
                   device_names[d], (unsigned)radii[i], dref, n, d20, MCS_DENOISE_RADIUS);
            assert_int_equal(dref, 0);
            assert_true(d20 > n / 2);
            set_radius_ok(engines[d], MCS_DENOISE_RADIUS);
            variance_ok(engines[d], &f, got);
            assert_int_equal(count_differing(at20, got, n), 0);
        }
        free(want);
    }
    free(at20);
    free(got);
    mcs_frame_fini(&f);
}

/* The image's passes keep the full window whatever the budget radius; the setter refuses
 * radii out of range and keeps the one it had. */
static void test_image_untouched(void **state)
{
    (void)state;
    struct mcs_frame f;
    frame_edge(&f);
    const size_t n = (size_t)FX_RGB * W * H;
    for (int d = 0; d < NDEVICES; d++) {
        struct mcs_result_image a, b;
        memset(&a, 0, sizeof a);
        memset(&b, 0, sizeof b);
        a.width = b.width = W;
        a.height = b.height = H;
        a.rgb = planes_alloc();
        b.rgb = planes_alloc();
        a.denoised_variance = planes_alloc();
        b.denoised_variance = planes_alloc();
        char err[MCS_ERR_LEN] = "";
        set_radius_ok(engines[d], MCS_DENOISE_RADIUS);
        assert_int_equal(mcs_denoise_engine_run(engines[d], &f, MCS_VARIANT_ASM_MCL, &a, NULL, err),
                         MCS_OK);
        set_radius_ok(engines[d], R_SMALL);
        assert_int_equal(mcs_denoise_engine_run(engines[d], &f, MCS_VARIANT_ASM_MCL, &b, NULL, err),
                         MCS_OK);
        assert_int_equal(count_differing(a.rgb, b.rgb, n), 0);
        assert_int_equal(count_differing(a.denoised_variance, b.denoised_variance, n), 0);
        assert_int_equal(mcs_denoise_engine_set_budget_radius(engines[d], 0, err),
                         MCS_ERR_INVALID_ARGUMENT);
        assert_true(err[0] != '\0');
        assert_int_equal(mcs_denoise_engine_set_budget_radius(engines[d], R_BAD, err),
                         MCS_ERR_INVALID_ARGUMENT);
        assert_int_equal(mcs_denoise_engine_budget_radius(engines[d]), R_SMALL);
        assert_int_equal(mcs_denoise_engine_set_budget_radius(NULL, R_SMALL, err),
                         MCS_ERR_MISSING_CONTEXT);
        set_radius_ok(engines[d], MCS_DENOISE_RADIUS);
        free(a.rgb);
        free(b.rgb);
        free(a.denoised_variance);
        free(b.denoised_variance);
    }
    mcs_frame_fini(&f);
}

/* LeakSanitizer: PoCL 3.1 keeps what LLVM allocates while it compiles a kernel (a cold cache
 * only). Those allocations are PoCL's and LLVM's, not ours. */
const char *__lsan_default_suppressions(void);
const char *__lsan_default_suppressions(void)
{
    return "leak:libpocl.so\nleak:libLLVM-15.so\n";
}

/* The engine on `device`, asm+mcl only; SKIPPED without OpenCL unless it is required (then
 * `opened`, the engine made before, is destroyed first). */
static struct mcs_denoise_engine *engine_or_skip(const char *device,
                                                 struct mcs_denoise_engine *opened)
{
    const struct mcs_denoise_engine_options o = {
        .device = device, .variants = 1u << MCS_VARIANT_ASM_MCL, .variance_out = true};
    struct mcs_denoise_engine *e = NULL;
    char err[MCS_ERR_LEN] = "";
    const mcs_result rc = mcs_denoise_engine_create(&o, &e, err);
    if (rc == MCS_OK)
        return e;
    mcs_denoise_engine_destroy(&opened);
    if (rc == MCS_ERR_CL_PLATFORM && !mcs_denoise_opencl_required())
        mcs_test_skip(err);
    fprintf(stderr, "test_budget_radius: %s engine: %s (%s)\n", device, err, mcs_errname(rc));
    exit(EXIT_FAILURE);
}

int main(void)
{
    engines[0] = engine_or_skip(device_names[0], NULL);
    engines[1] = engine_or_skip(device_names[1], engines[0]);
    printf("devices: %s | %s\n", mcs_denoise_engine_info(engines[0])->device,
           mcs_denoise_engine_info(engines[1])->device);
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_window_cut),
        cmocka_unit_test(test_engine_radius),
        cmocka_unit_test(test_image_untouched),
    };
    const int failed = cmocka_run_group_tests(tests, NULL, NULL);
    mcs_denoise_engine_destroy(&engines[0]);
    mcs_denoise_engine_destroy(&engines[1]);
    return failed;
}
