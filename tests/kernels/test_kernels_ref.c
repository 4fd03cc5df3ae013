/*
 * test_kernels_ref: the OpenCL kernels against the plain-C reference (lib/mcs_denoise_ref).
 *
 * Both backends of the engine run every variant on the same packed frames; every work plane
 * (denoised variances, discriminators, the denoised image, padding included) and both outputs
 * must agree bit for bit: the kernels replicate the reference's float operations in order
 * (daemon/denoise/kernels/README.md). The statement checked and printed is "max |diff| = 0,
 * max rel diff = 0" over sampled frames with structure (regions, edge, in-pixel ramp,
 * firefly), adaptive sample counts (n = 1 and 2 included), radiance scaled by 1e-10 and 1e10,
 * constant (zero-variance) pixels and non-finite statistics, and the repo's own scenes rendered
 * by mcstat-render (tests/scenes; that test fails when mcstat-render was not built);
 * tiled runs equal whole-frame runs. Frames stay ≤ 128² so the sanitizer run stays fast.
 *
 * SKIPPED (exit 77, before cmocka starts) when no OpenCL device exists, unless
 * MCSTAT_REQUIRE_OPENCL is exactly "1" (mcs_denoise_opencl_required: then it fails).
 */
#include <float.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "../unit/denoise_fixture.h"
#include "engine.h"
#include "mcs_exr_schema.h"

#define W                37 /* px: not a multiple of 16, so partial runs of centres are exercised */
#define H                29
#define SPP              12
#define SEED             77u
#define TILE_ODD         13 /* px: tiles that cut the 16-centre runs anywhere */
#define TILE_EVEN        32
#define FIREFLY          5.0e3 /* × the region's radiance */
#define ZERO_SAMPLE_P    0.25
#define SCALE_TINY       1e-10
#define SCALE_HUGE       1e10
#define ADAPTIVE_MAX_SPP 40
#define SCENE_RES        "40x28" /* rendered test frames: small, not a multiple of 16 wide */
#define SCENE_SPP        "8"
#define PATH_BYTES       4096
#define CMD_BYTES        (3 * PATH_BYTES)
#define LABEL_BYTES      64 /* a printed case label */

static struct mcs_denoise_engine *eng_cl[2];  /* OpenCL, variance_out false / true */
static struct mcs_denoise_engine *eng_ref[2]; /* the C reference through the same driver */
static const char *bin_dir, *source_dir;      /* set by ctest; looked up before cmocka runs */

/* ---- frames ---- */

struct scene {
    uint32_t w, h;
};

/* Left third dark and rough, middle third an in-pixel ramp, right third bright; albedo and
 * normal change between thirds; one firefly; a share of exact-zero samples. */
static void sample_scene(const void *ctx, uint32_t x, uint32_t y, uint32_t k, struct fx_rng *r,
                         struct mcs_sample *s)
{
    const struct scene *sc = ctx;
    const uint32_t third = x * 3 / sc->w;
    const double base = third == 0 ? 0.3 : third == 1 ? 1.0 : 4.0;
    s->u = fx_uniform(r);
    s->v = fx_uniform(r);
    for (int c = 0; c < FX_RGB; c++) {
        const double e = -log(1.0 - fx_uniform(r)); /* exponential noise: skewed, heavy-ish */
        const double ramp = third == 1 ? 2.0 * s->u : 1.0;
        s->rgb[c] = fx_uniform(r) < ZERO_SAMPLE_P ? 0.0 : base * ramp * e * (1.0 + 0.2 * c);
        s->albedo[c] = (float)(0.2 + 0.25 * third + 0.01 * fx_uniform(r));
    }
    s->normal[0] = (float)(third == 2 ? 0.6 : 0.0);
    s->normal[1] = (float)(0.05 * fx_uniform(r));
    s->normal[2] = (float)(third == 2 ? 0.8 : 1.0);
    if (x == sc->w / 2 && y == sc->h / 2 && k == 0)
        for (int c = 0; c < FX_RGB; c++)
            s->rgb[c] = FIREFLY * base;
    if (y < 3 && x < 4) /* a constant corner: zero variance in every transform */
        for (int c = 0; c < FX_RGB; c++)
            s->rgb[c] = 0.5;
}

static void frame_scene(struct mcs_frame *f, uint32_t w, uint32_t h, const uint32_t *spp,
                        double k_scale)
{
    const struct scene sc = {w, h};
    fx_frame_sampled(f, w, h, spp, SPP, sample_scene, &sc, k_scale, SEED);
}

/* Adaptive-looking sample counts, 1 and 2 included (§9's guards). */
static uint32_t *spp_adaptive(uint32_t w, uint32_t h)
{
    uint32_t *spp = malloc(sizeof *spp * w * h);
    assert_non_null(spp);
    struct fx_rng r = {SEED};
    for (uint32_t i = 0; i < w * h; i++)
        spp[i] = 1 + (uint32_t)(fx_uniform(&r) * ADAPTIVE_MAX_SPP);
    spp[0] = 1;
    spp[1] = 2;
    return spp;
}

/* ---- comparison ---- */

struct diff {
    size_t n, mismatched;
    double max_abs, max_rel;
};

static void diff_add(struct diff *d, const float *a, const float *b, size_t n)
{
    for (size_t i = 0; i < n; i++) {
        d->n++;
        if (memcmp(&a[i], &b[i], sizeof a[i]) == 0)
            continue;
        d->mismatched++;
        const double e = fabs((double)a[i] - (double)b[i]);
        const double m = fmax(fabs((double)a[i]), fabs((double)b[i]));
        d->max_abs = fmax(d->max_abs, isnan(e) ? INFINITY : e);
        d->max_rel = fmax(d->max_rel, m > 0 ? e / m : 0.0);
    }
}

/* The padded rows of every work plane (what the passes wrote, padding included). */
static void diff_work(struct diff *d, const struct mcs_denoise_packed *a,
                      const struct mcs_denoise_packed *b)
{
    const struct mcs_denoise_geom *g = &a->geom;
    for (uint32_t p = a->plan.ninput; p < a->plan.nplanes; p++)
        diff_add(d, mcs_denoise_plane(a, (int32_t)p), mcs_denoise_plane(b, (int32_t)p),
                 g->plane_stride);
}

static void diff_print(const char *what, const struct diff *d)
{
    printf("%-28s %9zu values: %zu differ, max |diff| %.3g, max rel diff %.3g\n", what, d->n,
           d->mismatched, d->max_abs, d->max_rel);
}

/* Work planes start out unspecified: give both copies the same bits first. */
static void clear_work(struct mcs_denoise_packed *pk)
{
    const size_t at = (size_t)pk->plan.ninput * pk->geom.plane_stride;
    const size_t n = (size_t)(pk->plan.nplanes - pk->plan.ninput) * pk->geom.plane_stride;
    memset(pk->data + at, 0, n * sizeof *pk->data);
}

struct outputs {
    float *rgb, *var;
    struct mcs_denoise_counts counts;
};

static void outputs_alloc(struct outputs *o, const struct mcs_frame *f)
{
    const size_t n = (size_t)FX_RGB * f->width * f->height;
    o->rgb = calloc(n, sizeof *o->rgb);
    o->var = calloc(n, sizeof *o->var);
    assert_non_null(o->rgb);
    assert_non_null(o->var);
}

static void outputs_free(struct outputs *o)
{
    free(o->rgb);
    free(o->var);
}

/* The guard setting of the packs that follow (default: on). */
static bool g_guard_off;

/* Pack f for v, run it on engine e (whole frame), keep the packed planes in *pk. */
static void run_engine(struct mcs_denoise_engine *e, const struct mcs_frame *f, enum mcs_variant v,
                       bool var_out, struct mcs_denoise_packed *pk, struct outputs *o)
{
    const struct mcs_denoise_opts opts = {.variance_out = var_out, .guard_off = g_guard_off};
    assert_int_equal(mcs_denoise_pack(f, v, &opts, pk), MCS_OK);
    clear_work(pk);
    outputs_alloc(o, f);
    char err[MCS_ERR_LEN] = "";
    const mcs_result rc = mcs_denoise_engine_run_packed(e, pk, 0, 0, f->width, f->height, o->rgb,
                                                        o->var, &o->counts, NULL, err);
    if (rc != MCS_OK)
        fail_msg("%s on %s: %s", mcs_variant_name(v), mcs_denoise_engine_info(e)->device, err);
}

/* Variants that together use every kernel configuration of dn_kernels.c's table (with the
 * result-EXR variance pass): the lighter sweep, so the sanitizer run stays within its time. */
static const enum mcs_variant every_kernel[] = {
    MCS_VARIANT_MOON, MCS_VARIANT_STATMC,  MCS_VARIANT_M,   MCS_VARIANT_MC,
    MCS_VARIANT_MCL,  MCS_VARIANT_ASM_MCL, MCS_VARIANT_MT1, MCS_VARIANT_MT2_JB,
    MCS_VARIANT_MT4,  MCS_VARIANT_MT4_JB,  MCS_VARIANT_MT5, MCS_VARIANT_MT5_JB};

static bool in_sweep(enum mcs_variant v, bool all)
{
    if (all)
        return true;
    for (size_t i = 0; i < sizeof every_kernel / sizeof every_kernel[0]; i++)
        if (every_kernel[i] == v)
            return true;
    return false;
}

/* Every variant the frame's layout serves (all) or those of every_kernel: OpenCL and
 * reference give the same bits. */
static void compare_variants(const struct mcs_frame *f, const char *label, bool var_out,
                             bool all_variants)
{
    struct diff all = {0};
    for (int v = 0; v < MCS_VARIANT_COUNT; v++) {
        if (!mcs_layout_serves(&f->layout, (enum mcs_variant)v) ||
            !in_sweep((enum mcs_variant)v, all_variants))
            continue;
        struct mcs_denoise_packed pa, pb;
        struct outputs oa, ob;
        run_engine(eng_ref[var_out], f, (enum mcs_variant)v, var_out, &pa, &oa);
        run_engine(eng_cl[var_out], f, (enum mcs_variant)v, var_out, &pb, &ob);
        struct diff d = {0};
        diff_work(&d, &pa, &pb);
        const size_t n = (size_t)FX_RGB * f->width * f->height;
        diff_add(&d, oa.rgb, ob.rgb, n);
        diff_add(&d, oa.var, ob.var, n);
        assert_true(fx_all_finite(ob.rgb, n));
        assert_true(fx_all_finite(ob.var, n));
        assert_int_equal(oa.counts.nonfinite, ob.counts.nonfinite);
        char what[LABEL_BYTES];
        snprintf(what, sizeof what, "%s %s%s", label, mcs_variant_name((enum mcs_variant)v),
                 var_out ? " +var" : "");
        if (d.mismatched)
            diff_print(what, &d);
        all.n += d.n;
        all.mismatched += d.mismatched;
        all.max_abs = fmax(all.max_abs, d.max_abs);
        all.max_rel = fmax(all.max_rel, d.max_rel);
        mcs_denoise_packed_fini(&pa);
        mcs_denoise_packed_fini(&pb);
        outputs_free(&oa);
        outputs_free(&ob);
    }
    diff_print(label, &all);
    assert_int_equal(all.mismatched, 0);
}

/* ---- tests ---- */

/* The driver of the engine's reference backend is the reference's own: same outputs. */
static void test_reference_driver(void **state)
{
    (void)state;
    struct mcs_frame f;
    frame_scene(&f, W, H, NULL, 1.0);
    const enum mcs_variant vs[] = {MCS_VARIANT_MCL, MCS_VARIANT_ASM_MCL, MCS_VARIANT_STATMC};
    for (size_t i = 0; i < sizeof vs / sizeof vs[0]; i++) {
        struct fx_out want;
        fx_run_guard(&f, vs[i], true, true, &want); /* the engine's default: guarded */
        struct mcs_denoise_packed pk;
        struct outputs got;
        run_engine(eng_ref[1], &f, vs[i], true, &pk, &got);
        struct diff d = {0};
        const size_t n = (size_t)FX_RGB * W * H;
        diff_add(&d, want.rgb, got.rgb, n);
        diff_add(&d, want.var, got.var, n);
        assert_int_equal(d.mismatched, 0);
        mcs_denoise_packed_fini(&pk);
        outputs_free(&got);
        fx_out_free(&want);
    }
    mcs_frame_fini(&f);
}

#define HEAVY_VAR_FACTOR 1e4f /* s² of a heavy-tailed pixel: the guard's caps bite */
#define HEAVY_EVERY      37   /* one pixel in this many is made heavy-tailed */

/* Pixels whose variance (every transform) is HEAVY_VAR_FACTOR times their own, so the guard's
 * caps decide some pairs. */
static void make_heavy(struct mcs_frame *f)
{
    const size_t npix = (size_t)f->width * f->height;
    for (uint32_t t = 0; t < f->layout.ntransforms; t++)
        for (size_t i = 0; i < (size_t)FX_RGB * npix; i += HEAVY_EVERY)
            if (f->plane[t][MCS_STAT_M2])
                f->plane[t][MCS_STAT_M2][i] *= HEAVY_VAR_FACTOR;
}

static void test_sampled(void **state)
{
    (void)state;
    struct mcs_frame f;
    frame_scene(&f, W, H, NULL, 1.0);
    compare_variants(&f, "sampled", false, true);
    compare_variants(&f, "sampled", true, false);
    make_heavy(&f);
    compare_variants(&f, "sampled, heavy tails", true, false);
    g_guard_off = true;
    compare_variants(&f, "sampled, heavy tails, guard off", false, true);
    compare_variants(&f, "sampled, heavy tails, guard off", true, false);
    g_guard_off = false;
    mcs_frame_fini(&f);
}

static void test_adaptive_counts(void **state)
{
    (void)state;
    uint32_t *spp = spp_adaptive(W, H);
    struct mcs_frame f;
    frame_scene(&f, W, H, spp, 1.0);
    compare_variants(&f, "adaptive n", true, false);
    mcs_frame_fini(&f);
    free(spp);
}

static void test_scaled(void **state)
{
    (void)state;
    const double scales[] = {SCALE_TINY, SCALE_HUGE};
    for (size_t i = 0; i < sizeof scales / sizeof scales[0]; i++) {
        struct mcs_frame f;
        frame_scene(&f, W, H, NULL, scales[i]);
        compare_variants(&f, i == 0 ? "radiance x1e-10" : "radiance x1e10", true, false);
        mcs_frame_fini(&f);
    }
}

/* True when variant v's own layout lacks the untransformed M2 that the (mt5) test frame has:
 * there the result EXR's variance pass adds kernel configurations v's own layout never needs. */
static bool own_layout_lacks_m2(enum mcs_variant v)
{
    struct mcs_layout own;
    assert_int_equal(mcs_layout_for_variant(v, MCS_FEATURES_DEFAULT, &own), MCS_OK);
    return v != MCS_VARIANT_NOISY && !(own.stats[0] & MCS_STAT_BIT(MCS_STAT_M2));
}

/* An engine built for one variant, as `mcstat denoise` builds it, runs that variant on any
 * layout that serves it (statmc or mt2 on an mt5 file) and matches the reference. */
static void test_single_variant_engines(void **state)
{
    (void)state;
    struct mcs_frame f;
    frame_scene(&f, W, H, NULL, 1.0);
    for (int v = 0; v < MCS_VARIANT_COUNT; v++) {
        if (!mcs_layout_serves(&f.layout, (enum mcs_variant)v) ||
            !own_layout_lacks_m2((enum mcs_variant)v))
            continue;
        const struct mcs_denoise_engine_options o = {
            .device = "opencl", .variance_out = true, .variants = 1u << v};
        struct mcs_denoise_engine *e = NULL;
        char err[MCS_ERR_LEN] = "";
        if (mcs_denoise_engine_create(&o, &e, err) != MCS_OK)
            fail_msg("engine for %s only: %s", mcs_variant_name((enum mcs_variant)v), err);
        struct mcs_denoise_packed pa, pb;
        struct outputs oa, ob;
        run_engine(eng_ref[1], &f, (enum mcs_variant)v, true, &pa, &oa);
        run_engine(e, &f, (enum mcs_variant)v, true, &pb, &ob);
        struct diff d = {0};
        const size_t n = (size_t)FX_RGB * f.width * f.height;
        diff_add(&d, oa.rgb, ob.rgb, n);
        diff_add(&d, oa.var, ob.var, n);
        printf("  %-7s engine for this variant only: %zu values, %zu differ\n",
               mcs_variant_name((enum mcs_variant)v), d.n, d.mismatched);
        assert_int_equal(d.mismatched, 0);
        mcs_denoise_packed_fini(&pa);
        mcs_denoise_packed_fini(&pb);
        outputs_free(&oa);
        outputs_free(&ob);
        mcs_denoise_engine_destroy(&e);
    }
    mcs_frame_fini(&f);
}

/* Non-finite and out-of-range statistics: flagged by pack, zero in the outputs, never a
 * neighbour; both backends agree and nothing non-finite comes out. */
static void test_nonfinite(void **state)
{
    (void)state;
    struct mcs_frame f;
    frame_scene(&f, W, H, NULL, 1.0);
    const size_t npix = (size_t)W * H;
    f.plane[1][MCS_STAT_M2][5 * W + 7] = NAN;
    f.plane[0][MCS_STAT_MEAN][npix + 9 * W + 30] = INFINITY;
    f.rgb[2 * npix + 20 * W + 20] = -INFINITY;
    f.plane[0][MCS_STAT_M4][(H - 1) * W + W - 2] = NAN; /* near a corner */
    f.plane[2][MCS_STAT_MEAN][2 * W + W - 1] = 1e30f;   /* beyond MCS_DENOISE_MAX_MEAN */
    f.albedo[npix + (H - 4) * W + 3] = NAN;
    compare_variants(&f, "non-finite", true, false);
    g_guard_off = true;
    compare_variants(&f, "non-finite, guard off", true, false);
    g_guard_off = false;
    mcs_frame_fini(&f);
}

/* Tiles with halos give the whole frame's bits on the OpenCL device. */
static void test_tiled(void **state)
{
    (void)state;
    struct mcs_frame f;
    frame_scene(&f, W, H, NULL, 1.0);
    const enum mcs_variant vs[] = {MCS_VARIANT_MCL, MCS_VARIANT_ASM_MCL, MCS_VARIANT_MT5_JB,
                                   MCS_VARIANT_MC,  MCS_VARIANT_MOON,    MCS_VARIANT_STATMC};
    const uint32_t tiles[] = {TILE_ODD, TILE_EVEN};
    for (size_t t = 0; t < sizeof tiles / sizeof tiles[0]; t++) {
        const struct mcs_denoise_engine_options o = {
            .device = "opencl", .tile = tiles[t], .variance_out = true};
        struct mcs_denoise_engine *tiled = NULL;
        char err[MCS_ERR_LEN] = "";
        assert_int_equal(mcs_denoise_engine_create(&o, &tiled, err), MCS_OK);
        for (size_t i = 0; i < sizeof vs / sizeof vs[0]; i++) {
            struct mcs_denoise_packed pa, pb;
            struct outputs oa, ob;
            run_engine(eng_cl[1], &f, vs[i], true, &pa, &oa);
            run_engine(tiled, &f, vs[i], true, &pb, &ob);
            struct diff d = {0};
            const size_t n = (size_t)FX_RGB * W * H;
            diff_add(&d, oa.rgb, ob.rgb, n);
            diff_add(&d, oa.var, ob.var, n);
            if (d.mismatched)
                diff_print(mcs_variant_name(vs[i]), &d);
            assert_int_equal(d.mismatched, 0);
            mcs_denoise_packed_fini(&pa);
            mcs_denoise_packed_fini(&pb);
            outputs_free(&oa);
            outputs_free(&ob);
        }
        mcs_denoise_engine_destroy(&tiled);
    }
    mcs_frame_fini(&f);
}

/* The repo's own scenes (tests/scenes), rendered by mcstat-render with the mt5 layout (it
 * serves every variant): real statistics, every variant, bit for bit. */
static void test_rendered_scenes(void **state)
{
    (void)state;
    const char *bin = bin_dir, *src = source_dir;
    char render[PATH_BYTES], dir[] = "/tmp/mcstat-test-kernels-XXXXXX";
    snprintf(render, sizeof render, "%s/mcstat-render", bin);
    /* The renderer is built with the tests (client/worker): its absence is a failure. */
    if (access(render, X_OK) != 0)
        fail_msg("%s is not an executable: build mcstat-render", render);
    if (!mkdtemp(dir))
        fail_msg("cannot create %s", dir);
    static const char *const scenes[] = {"cornell-box", "caustic", "envsphere", "furnace"};
    for (size_t i = 0; i < sizeof scenes / sizeof scenes[0]; i++) {
        char out[PATH_BYTES], cmd[CMD_BYTES], err[MCS_ERR_LEN] = "";
        snprintf(out, sizeof out, "%s/%s.exr", dir, scenes[i]);
        snprintf(cmd, sizeof cmd,
                 "'%s' '%s/tests/scenes/%s/scene.pbrt' -o '%s' --res " SCENE_RES " --spp " SCENE_SPP
                 " --layout mt5 -q",
                 render, src, scenes[i], out);
        assert_int_equal(system(cmd), 0);
        struct mcs_frame f;
        assert_int_equal(mcs_exr_schema_read_frame(out, NULL, &f, err), MCS_OK);
        compare_variants(&f, scenes[i], true, i == 0);
        mcs_frame_fini(&f);
        remove(out);
    }
    rmdir(dir);
}

/* ---- set-up ---- */

/* Run v on engine e with the result-EXR variance (whole frame); its timings in *t. */
static void run_timed(struct mcs_denoise_engine *e, const struct mcs_frame *f, enum mcs_variant v,
                      struct mcs_denoise_packed *pk, struct outputs *o,
                      struct mcs_denoise_timings *t)
{
    const struct mcs_denoise_opts opts = {.variance_out = true};
    assert_int_equal(mcs_denoise_pack(f, v, &opts, pk), MCS_OK);
    clear_work(pk);
    outputs_alloc(o, f);
    char err[MCS_ERR_LEN] = "";
    if (mcs_denoise_engine_run_packed(e, pk, 0, 0, f->width, f->height, o->rgb, o->var,
                                      &o->counts, t, err) != MCS_OK)
        fail_msg("%s: %s", mcs_variant_name(v), err);
}

/* Passes U and L in one sweep (the default) give the bits of the two sweeps (no_fuse), on
 * OpenCL and on the reference, and the fused sweep is what ran. */
static void test_fused_passes(void **state)
{
    (void)state;
    static const enum mcs_variant vs[] = {MCS_VARIANT_MCL, MCS_VARIANT_ASM_MCL, MCS_VARIANT_MT1,
                                          MCS_VARIANT_MT4, MCS_VARIANT_MT5, MCS_VARIANT_MT5_JB};
    static const char *const devices[] = {"opencl", "cpu"};
    struct mcs_frame f;
    frame_scene(&f, W, H, NULL, 1.0);
    make_heavy(&f);
    for (size_t d = 0; d < sizeof devices / sizeof devices[0]; d++) {
        struct mcs_denoise_engine *two = NULL;
        char err[MCS_ERR_LEN] = "";
        const struct mcs_denoise_engine_options o = {
            .device = devices[d], .variance_out = true, .no_fuse = true};
        assert_int_equal(mcs_denoise_engine_create(&o, &two, err), MCS_OK);
        struct mcs_denoise_engine *one = eng_cl[1];
        if (d == 1)
            one = eng_ref[1];
        for (size_t i = 0; i < sizeof vs / sizeof vs[0]; i++) {
            struct mcs_denoise_packed pa, pb;
            struct outputs oa, ob;
            struct mcs_denoise_timings ta, tb;
            run_timed(one, &f, vs[i], &pa, &oa, &ta);
            run_timed(two, &f, vs[i], &pb, &ob, &tb);
            assert_true(mcs_denoise_plan_fusable(&pa.plan, 0));
            assert_true(ta.pass_fused[0]);
            assert_false(tb.pass_fused[0]);
            struct diff df = {0};
            diff_work(&df, &pa, &pb);
            const size_t n = (size_t)FX_RGB * f.width * f.height;
            diff_add(&df, oa.rgb, ob.rgb, n);
            diff_add(&df, oa.var, ob.var, n);
            char what[LABEL_BYTES];
            snprintf(what, sizeof what, "fused %s %s", devices[d], mcs_variant_name(vs[i]));
            diff_print(what, &df);
            assert_int_equal(df.mismatched, 0);
            mcs_denoise_packed_fini(&pa);
            mcs_denoise_packed_fini(&pb);
            outputs_free(&oa);
            outputs_free(&ob);
        }
        mcs_denoise_engine_destroy(&two);
    }
    mcs_frame_fini(&f);
}

/* LeakSanitizer: PoCL 3.1 keeps what LLVM allocates while it compiles a kernel (a cold cache
 * only; a warm one reports nothing). Those allocations are PoCL's and LLVM's, not ours. */
const char *__lsan_default_suppressions(void);
const char *__lsan_default_suppressions(void)
{
    return "leak:libpocl.so\nleak:libLLVM-15.so\n";
}

static void open_engines(void)
{
    for (int i = 0; i < 2; i++) {
        char err[MCS_ERR_LEN] = "";
        const struct mcs_denoise_engine_options dev = {.device = "opencl", .variance_out = i};
        const mcs_result rc = mcs_denoise_engine_create(&dev, &eng_cl[i], err);
        if (rc == MCS_ERR_CL_PLATFORM) {
            if (mcs_denoise_opencl_required()) {
                fprintf(stderr, "no OpenCL device but %s=1: %s\n", MCS_DENOISE_REQUIRE_ENV, err);
                exit(EXIT_FAILURE);
            }
            mcs_test_skip(err);
        }
        if (rc != MCS_OK) {
            fprintf(stderr, "OpenCL engine: %s (%s)\n", err, mcs_errname(rc));
            exit(EXIT_FAILURE);
        }
        const struct mcs_denoise_engine_options ref = {.device = "cpu", .variance_out = i};
        if (mcs_denoise_engine_create(&ref, &eng_ref[i], err) != MCS_OK)
            exit(EXIT_FAILURE);
    }
    printf("device: %s\nkernels: %s, built in %.0f ms\n",
           mcs_denoise_engine_info(eng_cl[0])->device,
           mcs_denoise_engine_info(eng_cl[0])->source_hash,
           mcs_denoise_engine_info(eng_cl[0])->build_ms);
}

int main(void)
{
    bin_dir = mcs_test_bin_dir();
    source_dir = mcs_test_source_dir();
    open_engines();
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_reference_driver), cmocka_unit_test(test_sampled),
        cmocka_unit_test(test_adaptive_counts),  cmocka_unit_test(test_scaled),
        cmocka_unit_test(test_nonfinite),        cmocka_unit_test(test_tiled),
        cmocka_unit_test(test_rendered_scenes),  cmocka_unit_test(test_single_variant_engines),
        cmocka_unit_test(test_fused_passes),
    };
    const int failed = cmocka_run_group_tests(tests, NULL, NULL);
    for (int i = 0; i < 2; i++) {
        mcs_denoise_engine_destroy(&eng_cl[i]);
        mcs_denoise_engine_destroy(&eng_ref[i]);
    }
    return failed;
}
