/*
 * test_frame: the float32 hand-over frame of lib/mcs_frame: planes allocated exactly where the
 * layout carries them, from_stats scaling (radiance × 1e-10 or × 1e10 gives the same frame when
 * the scale follows), neutral values for empty, single-sample and constant pixels, saturation,
 * the frame scale, and argument errors.
 */
#include "mcs_test.h"

#include <float.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "mcs_frame.h"

#define W         4
#define H         3
#define SPP_MAX   48
#define TOL_F32   (8 * FLT_EPSILON)   /* a few float32 roundings: inputs and stored values */
#define POS_SIGMA 0.28867513459481287 /* sqrt(1/12): the scale of a co-moment per unit s.d. */

static struct mcs_layout layout_with(const char *name, uint32_t extra_features)
{
    struct mcs_layout l;
    assert_int_equal(mcs_layout_from_name(name, &l), MCS_OK);
    l.features |= extra_features;
    assert_int_equal(mcs_layout_finish(&l, NULL), MCS_OK);
    return l;
}

static void check_planes_match_layout(const struct mcs_frame *f)
{
    const struct mcs_layout *l = &f->layout;
    assert_non_null(f->n);
    assert_non_null(f->rgb);
    for (uint32_t k = 0; k < MCS_LAYOUT_MAX_TRANSFORMS; k++)
        for (int s = 0; s < MCS_STAT_COUNT; s++)
            assert_int_equal(f->plane[k][s] != NULL, l->plane[k][s] != MCS_LAYOUT_NO_PLANE);
    assert_int_equal(f->albedo != NULL, l->plane_albedo != MCS_LAYOUT_NO_PLANE);
    assert_int_equal(f->normal != NULL, l->plane_normal != MCS_LAYOUT_NO_PLANE);
    assert_int_equal(f->depth != NULL, l->plane_depth != MCS_LAYOUT_NO_PLANE);
}

static void test_init_planes(void **state)
{
    (void)state;
    static const char *const names[] = {"noisy", "m", "mc", "mcl", "statmc", "mt5"};
    for (size_t i = 0; i < sizeof names / sizeof names[0]; i++) {
        struct mcs_frame f;
        const struct mcs_layout l = layout_with(names[i], 0);
        assert_int_equal(mcs_frame_init(&f, &l, W, H), MCS_OK);
        check_planes_match_layout(&f);
        assert_true(f.scale == 1.0);
        mcs_frame_fini(&f);
        mcs_frame_fini(&f); /* twice is safe */
        assert_null(f.rgb);
    }
    /* spot checks of "not carried → NULL" */
    struct mcs_frame f;
    const struct mcs_layout m = layout_with("m", MCS_FEATURE_DEPTH);
    assert_int_equal(mcs_frame_init(&f, &m, W, H), MCS_OK);
    assert_non_null(f.plane[1][MCS_STAT_M2]);
    assert_null(f.plane[1][MCS_STAT_M3]);
    assert_null(f.plane[0][MCS_STAT_CX]);
    assert_null(f.plane[2][MCS_STAT_MEAN]);
    assert_non_null(f.depth);
    mcs_frame_fini(&f);
    const struct mcs_layout noisy = layout_with("noisy", 0);
    assert_int_equal(mcs_frame_init(&f, &noisy, W, H), MCS_OK);
    assert_null(f.albedo);
    assert_null(f.plane[0][MCS_STAT_M2]);
    mcs_frame_fini(&f);
    assert_int_equal(mcs_frame_init(&f, &noisy, 0, H), MCS_ERR_INVALID_ARGUMENT);
    assert_null(f.n);
    assert_int_equal(mcs_frame_init(NULL, &noisy, W, H), MCS_ERR_MISSING_CONTEXT);
}

/* Deterministic per-pixel sample counts covering the edge cases: 0, 1, 2 and more. */
static int pixel_spp(uint32_t i)
{
    static const int fixed[] = {0, 1, 2, 3};
    return i < sizeof fixed / sizeof fixed[0] ? fixed[i] : 8 + (int)(i * 7 % (SPP_MAX - 8));
}

/* The same samples scaled by `factor` (positions and features unchanged). */
static void fill_stats(struct mcs_stats *st, double factor)
{
    unsigned short seed[3] = {3, 1, 4};
    for (uint32_t i = 0; i < W * H; i++) {
        for (int k = 0; k < pixel_spp(i); k++) {
            struct mcs_sample s = {.u = erand48(seed), .v = erand48(seed)};
            for (int c = 0; c < MCS_CHANNELS; c++) {
                const double p = erand48(seed);
                s.rgb[c] = factor * (p < 0.1 ? 0.0 : -log(1.0 - erand48(seed)) * (1.0 + c));
            }
            for (int c = 0; c < 3; c++) {
                s.albedo[c] = (float)erand48(seed);
                s.normal[c] = (float)(2.0 * erand48(seed) - 1.0);
            }
            s.depth = (float)(5.0 * erand48(seed));
            mcs_stats_add(st, i % W, i / W, &s);
        }
    }
}

/* A statistic's natural magnitude at pixel i of frame a (so near-zero values compare sanely). */
static double natural(const struct mcs_frame *a, uint32_t i, uint32_t k, uint32_t c, int s)
{
    struct mcs_moments m;
    mcs_frame_moments(a, i, k, c, &m);
    const double sd = sqrt(m.var);
    switch (s) {
    case MCS_STAT_MEAN:
        return fabs(m.mean) + sd;
    case MCS_STAT_M2:
        return m.var;
    case MCS_STAT_M3:
        return 1.0 + fabs(m.skew);
    case MCS_STAT_M4:
        return m.kurt;
    case MCS_STAT_M1:
        return sd + m.mad;
    default:
        return sd * POS_SIGMA;
    }
}

static void compare_frames(const struct mcs_frame *a, const struct mcs_frame *b, double rgb_factor)
{
    const size_t px = (size_t)W * H;
    const struct mcs_layout *l = &a->layout;
    for (uint32_t i = 0; i < px; i++) {
        assert_int_equal(a->n[i], b->n[i]);
        for (uint32_t c = 0; c < MCS_CHANNELS; c++) {
            const double ra = a->rgb[c * px + i];
            mcs_assert_close(b->rgb[c * px + i], ra * rgb_factor, TOL_F32, ra * rgb_factor,
                             "rgb scales with the radiance");
            for (uint32_t k = 0; k < l->ntransforms; k++)
                for (int s = 0; s < MCS_STAT_COUNT; s++) {
                    if (!a->plane[k][s])
                        continue;
                    const double va = a->plane[k][s][c * px + i];
                    const double vb = b->plane[k][s][c * px + i];
                    mcs_assert_close(vb, va, TOL_F32, natural(a, i, k, c, s), mcs_stat_exr_name(s));
                }
        }
        for (uint32_t c = 0; c < 3; c++) {
            assert_true(a->albedo[c * px + i] == b->albedo[c * px + i]);
            assert_true(a->normal[c * px + i] == b->normal[c * px + i]);
        }
        assert_true(a->depth[i] == b->depth[i]);
    }
}

static void test_scale_invariance(void **state)
{
    (void)state;
    static const double factors[] = {1e-10, 1e10};
    const struct mcs_layout l = layout_with("mt4", MCS_FEATURE_DEPTH); /* λ 1, .25, .5, .75 */
    struct mcs_stats sa;
    struct mcs_frame fa;
    assert_int_equal(mcs_stats_init(&sa, &l, W, H), MCS_OK);
    fill_stats(&sa, 1.0);
    const double scale_a = mcs_frame_choose_scale(&sa);
    assert_int_equal(mcs_frame_init(&fa, &l, W, H), MCS_OK);
    assert_int_equal(mcs_frame_from_stats(&sa, scale_a, &fa), MCS_OK);
    assert_true(fa.scale == scale_a);
    for (size_t j = 0; j < sizeof factors / sizeof factors[0]; j++) {
        struct mcs_stats sb;
        struct mcs_frame fb;
        assert_int_equal(mcs_stats_init(&sb, &l, W, H), MCS_OK);
        fill_stats(&sb, factors[j]);
        const double scale_b = mcs_frame_choose_scale(&sb);
        mcs_assert_close(scale_b, scale_a * factors[j], 1e-14, scale_a * factors[j], "scale");
        assert_int_equal(mcs_frame_init(&fb, &l, W, H), MCS_OK);
        assert_int_equal(mcs_frame_from_stats(&sb, scale_b, &fb), MCS_OK);
        compare_frames(&fa, &fb, factors[j]);
        mcs_frame_fini(&fb);
        mcs_stats_fini(&sb);
    }
    mcs_frame_fini(&fa);
    mcs_stats_fini(&sa);
}

/* The frame holds mcs_stats_moments divided by s^λ (s^2λ for var), for every plane. */
static void test_values_and_read_back(void **state)
{
    (void)state;
    const double scale = 2.5;
    const struct mcs_layout l = layout_with("mt4", 0);
    struct mcs_stats st;
    struct mcs_frame f;
    assert_int_equal(mcs_stats_init(&st, &l, W, H), MCS_OK);
    fill_stats(&st, 1.0);
    st.rejected[MCS_REJECT_NONFINITE] = 7;
    st.rejected[MCS_REJECT_NEGATIVE] = 3;
    assert_int_equal(mcs_frame_init(&f, &l, W, H), MCS_OK);
    assert_int_equal(mcs_frame_from_stats(&st, scale, &f), MCS_OK);
    assert_int_equal(f.rejected[MCS_REJECT_NONFINITE], 7);
    assert_int_equal(f.rejected[MCS_REJECT_NEGATIVE], 3);
    for (uint32_t i = 0; i < W * H; i++) {
        assert_int_equal(f.n[i], pixel_spp(i));
        for (uint32_t k = 0; k < l.ntransforms; k++) {
            const double s1 = pow(scale, l.lambda[k]);
            for (uint32_t c = 0; c < MCS_CHANNELS; c++) {
                struct mcs_moments m, r;
                mcs_stats_moments(&st, i % W, i / W, k, c, &m);
                mcs_frame_moments(&f, i, k, c, &r);
                mcs_assert_close(r.mean, m.mean / s1, FLT_EPSILON, fabs(m.mean / s1), "mean");
                mcs_assert_close(r.var, m.var / (s1 * s1), FLT_EPSILON, m.var / (s1 * s1), "var");
                mcs_assert_close(r.skew, m.skew, FLT_EPSILON, fabs(m.skew), "skew");
                mcs_assert_close(r.kurt, m.kurt, FLT_EPSILON, m.kurt, "kurt");
                mcs_assert_close(r.cx, m.cx / s1, FLT_EPSILON, fabs(m.cx / s1), "cx");
                mcs_assert_close(r.cy, m.cy / s1, FLT_EPSILON, fabs(m.cy / s1), "cy");
                mcs_assert_close(r.mad, m.mad / s1, FLT_EPSILON, m.mad / s1, "mad");
                if (k == 0)
                    mcs_assert_close(f.rgb[c * W * H + i], m.mean, FLT_EPSILON, m.mean, "rgb");
            }
        }
    }
    /* transform indices past the layout read back neutral */
    struct mcs_moments r;
    mcs_frame_moments(&f, 0, l.ntransforms, 0, &r);
    assert_true(r.mean == 0.0 && r.var == 0.0 && r.kurt == 3.0);
    mcs_frame_fini(&f);
    mcs_stats_fini(&st);
}

static void check_neutral_shape(const struct mcs_moments *m)
{
    assert_true(m->var == 0.0);
    assert_true(m->skew == 0.0);
    assert_true(m->kurt == 3.0);
    assert_true(m->cx == 0.0 && m->cy == 0.0);
}

/* Empty, single-sample and constant pixels; statistics the layout does not carry. */
static void test_neutral_values(void **state)
{
    (void)state;
    const struct mcs_layout mcl = layout_with("mcl", 0), m = layout_with("m", 0);
    struct mcs_stats st, sm;
    struct mcs_frame f, fm;
    assert_int_equal(mcs_stats_init(&st, &mcl, 3, 1), MCS_OK);
    assert_int_equal(mcs_stats_init(&sm, &m, 3, 1), MCS_OK);
    struct mcs_sample one = {.rgb = {2.0, 3.0, 4.0}, .u = 0.2, .v = 0.7};
    mcs_stats_add(&st, 1, 0, &one); /* pixel 0 empty, pixel 1 one sample */
    mcs_stats_add(&sm, 1, 0, &one);
    for (int i = 0; i < 50; i++) { /* pixel 2 constant */
        one.u = i / 50.0;
        mcs_stats_add(&st, 2, 0, &one);
        mcs_stats_add(&sm, 2, 0, &one);
    }
    assert_int_equal(mcs_frame_init(&f, &mcl, 3, 1), MCS_OK);
    assert_int_equal(mcs_frame_init(&fm, &m, 3, 1), MCS_OK);
    assert_int_equal(mcs_frame_from_stats(&st, 1.0, &f), MCS_OK);
    assert_int_equal(mcs_frame_from_stats(&sm, 1.0, &fm), MCS_OK);
    for (uint32_t i = 0; i < 3; i++) {
        for (uint32_t k = 0; k < 2; k++) {
            for (uint32_t c = 0; c < MCS_CHANNELS; c++) {
                struct mcs_moments r, q;
                mcs_frame_moments(&f, i, k, c, &r);
                mcs_frame_moments(&fm, i, k, c, &q);
                check_neutral_shape(&r);
                check_neutral_shape(&q);
                assert_true(q.mad == 0.0); /* not carried by M */
                assert_true(r.mad == 0.0);
                const double x = one.rgb[c], t = k == 0 ? x : pow(x, 0.25) / 0.25;
                mcs_assert_close(r.mean, i == 0 ? 0.0 : t, FLT_EPSILON, t, "mean");
            }
        }
        assert_int_equal(f.n[i], i == 0 ? 0 : i == 1 ? 1 : 50);
    }
    mcs_frame_fini(&f);
    mcs_frame_fini(&fm);
    mcs_stats_fini(&st);
    mcs_stats_fini(&sm);
}

/* Values beyond float32's range saturate at FLT_MAX instead of becoming Inf. */
static void test_saturation(void **state)
{
    (void)state;
    const struct mcs_layout l = layout_with("mcl", 0);
    struct mcs_stats st;
    struct mcs_frame f;
    assert_int_equal(mcs_stats_init(&st, &l, 1, 1), MCS_OK);
    struct mcs_sample s = {.u = 0.1, .v = 0.9};
    mcs_stats_add(&st, 0, 0, &s);
    s.rgb[0] = s.rgb[1] = s.rgb[2] = 1e30;
    s.u = 0.8;
    mcs_stats_add(&st, 0, 0, &s);
    assert_int_equal(mcs_frame_init(&f, &l, 1, 1), MCS_OK);
    assert_int_equal(mcs_frame_from_stats(&st, 1.0, &f), MCS_OK);
    assert_true(f.plane[0][MCS_STAT_M2][0] == FLT_MAX); /* s² = 5e59 */
    assert_true(isfinite(f.plane[0][MCS_STAT_MEAN][0]));
    for (uint32_t k = 0; k < l.ntransforms; k++)
        for (int q = 0; q < MCS_STAT_COUNT; q++)
            for (int c = 0; c < MCS_CHANNELS; c++)
                assert_true(isfinite(f.plane[k][q][c]));
    mcs_frame_fini(&f);
    mcs_stats_fini(&st);
}

static void test_choose_scale(void **state)
{
    (void)state;
    const struct mcs_layout l = layout_with("noisy", 0);
    struct mcs_stats st;
    assert_int_equal(mcs_stats_init(&st, &l, 2, 1), MCS_OK);
    assert_true(mcs_frame_choose_scale(&st) == 1.0); /* black image */
    const struct mcs_sample s = {.rgb = {1.0, 2.0, 3.0}};
    mcs_stats_add(&st, 0, 0, &s);
    const double y = 0.2126 * 1.0 + 0.7152 * 2.0 + 0.0722 * 3.0;
    mcs_assert_close(mcs_frame_choose_scale(&st), y / 2.0, 1e-15, y, "mean luminance");
    mcs_stats_fini(&st);
}

static void test_errors(void **state)
{
    (void)state;
    const struct mcs_layout mcl = layout_with("mcl", 0), mc = layout_with("mc", 0);
    struct mcs_stats st;
    struct mcs_frame f, small, other;
    assert_int_equal(mcs_stats_init(&st, &mcl, W, H), MCS_OK);
    assert_int_equal(mcs_frame_init(&f, &mcl, W, H), MCS_OK);
    assert_int_equal(mcs_frame_init(&small, &mcl, W, H - 1), MCS_OK);
    assert_int_equal(mcs_frame_init(&other, &mc, W, H), MCS_OK);
    assert_int_equal(mcs_frame_from_stats(&st, 1.0, &small), MCS_ERR_MISMATCH);
    assert_int_equal(mcs_frame_from_stats(&st, 1.0, &other), MCS_ERR_MISMATCH);
    assert_int_equal(mcs_frame_from_stats(&st, 0.0, &f), MCS_ERR_INVALID_ARGUMENT);
    assert_int_equal(mcs_frame_from_stats(&st, -1.0, &f), MCS_ERR_INVALID_ARGUMENT);
    assert_int_equal(mcs_frame_from_stats(&st, NAN, &f), MCS_ERR_INVALID_ARGUMENT);
    assert_int_equal(mcs_frame_from_stats(&st, HUGE_VAL, &f), MCS_ERR_INVALID_ARGUMENT);
    assert_int_equal(mcs_frame_from_stats(NULL, 1.0, &f), MCS_ERR_MISSING_CONTEXT);
    assert_true(f.scale == 1.0); /* a refused call changes nothing */
    mcs_frame_fini(&f);
    mcs_frame_fini(&small);
    mcs_frame_fini(&other);
    mcs_stats_fini(&st);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_init_planes),
        cmocka_unit_test(test_scale_invariance),
        cmocka_unit_test(test_values_and_read_back),
        cmocka_unit_test(test_neutral_values),
        cmocka_unit_test(test_saturation),
        cmocka_unit_test(test_choose_scale),
        cmocka_unit_test(test_errors),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
