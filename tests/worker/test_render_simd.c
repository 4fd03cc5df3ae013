/*
 * test_render_simd: the wave loop with SIMD shading (integrator_sample_wave_simd,
 * job.integ.wave_simd; "wave-simd" of $MCSTAT_RENDER_LOOP).
 *
 * Its vector sin/cos is not libm's, so it is checked against the reference in distribution, not
 * in bits:
 *  - the Cornell box's mean image agrees with the single-ray loop's within noise: independent
 *    seeds, per pixel and channel z = (m1 − m2) / sqrt(s1²/n + s2²/n); the sum of z² over the
 *    pixels with variance is a chi-square with that many degrees of freedom, and must stay
 *    below its mean plus SIMD_CHI2_SIGMAS standard deviations; each channel's image mean must
 *    agree within SIMD_MEAN_SIGMAS of its standard error;
 *  - its bits do not depend on the tile split or the thread count (render_tile of the whole
 *    film, render_rect on 2 threads with sub-tiles of 5 and on 3 threads with sub-tiles of 3);
 *  - where the CPU has AVX2 its bits differ from the scalar wave loop's (the vector kernel ran);
 *  - its hit surfaces (embree_scene_surfaces: triangles eight at a time) are
 *    embree_scene_intersect's bit for bit, on scenes with and without vertex normals and on a
 *    textured one (uv interpolated, from the mesh's uvs and from the default ones);
 *  - sample by sample it follows the reference's path: the same random numbers give the same
 *    first-hit G-buffers bit for bit and the same radiance up to rounding (relative
 *    SIMD_FOLLOW_TOL) in all but SIMD_FOLLOW_ODD_MAX of the samples (a direction rounded
 *    otherwise can graze past another edge), on the Cornell box (its matte hits take the fused
 *    path: hits built in structure of arrays at the flush, no embree_surface), on a scene with
 *    vertex normals and glass, one with a point light, one with an environment map and one with
 *    a texture;
 *  - $MCSTAT_RENDER_LOOP=wave-simd selects it.
 * The furnace, light and Tungsten tests run on it as the default loop (RENDER_LOOP_DEFAULT), and
 * on the single-ray reference in test_render_*_single.c.
 */
#include <math.h>

#include "integrator_simd.h"
#include "render_test.h"

#define SIMD_RES            24 /* film side for the mean image, pixels */
#define SIMD_SPP            (256 / RENDER_TEST_WORK_DIV)
#define SIMD_DEPTH          5
#define SIMD_SEED_REF       1
#define SIMD_SEED_SIMD      2 /* independent of the reference's samples */
#define SIMD_CHI2_SIGMAS    5.0
#define SIMD_MEAN_SIGMAS    5.0
#define SIMD_W              9 /* film of the tile-split check, pixels */
#define SIMD_H              7
#define SIMD_NPX            (SIMD_W * SIMD_H)
#define SIMD_COUNT_MOD      41 /* pixel i renders i * 3 % 41 samples: 0 … 40 */
#define SIMD_COUNT_MUL      3
#define SIMD_FIRST_MOD      7
#define SIMD_SPLIT_SEED     23
#define SIMD_THREADS_A      2
#define SIMD_TILE_A         5
#define SIMD_THREADS_B      3
#define SIMD_TILE_B         3
#define SIMD_FOLLOW_RES     16   /* film side of the per-sample check */
#define SIMD_FOLLOW_SPP     4    /* samples per pixel there */
#define SIMD_FOLLOW_TOL     1e-3 /* relative radiance difference counted as rounding */
#define SIMD_FOLLOW_FLOOR   1e-6 /* absolute part of that tolerance */
#define SIMD_FOLLOW_ODD_MAX 0.01 /* share of samples allowed beyond it */
#define SIMD_FOLLOW_LIT_MIN 0.25 /* share of samples that must carry light */
#define SIMD_FOLLOW_SEED    31

static void simd_use(struct render_test_job *j, bool simd)
{
    j->rs.job.integ.packets = false;
    j->rs.job.integ.wave = simd;
    j->rs.job.integ.wave_simd = simd;
}

static void test_simd_mean_cornell(void **state)
{
    (void)state;
    struct render_test_job a, b;
    render_test_open(&a, "cornell-box/scene.pbrt", SIMD_RES, SIMD_RES, SIMD_DEPTH, SIMD_SEED_REF,
                     "m");
    render_test_open(&b, "cornell-box/scene.pbrt", SIMD_RES, SIMD_RES, SIMD_DEPTH, SIMD_SEED_SIMD,
                     "m");
    simd_use(&a, false);
    simd_use(&b, true);
    struct mcs_stats sa, sb;
    render_test_frame(&a, 0, SIMD_SPP, 0, 0, &sa, NULL);
    render_test_frame(&b, 0, SIMD_SPP, 0, 0, &sb, NULL);
    double chi2 = 0.0, dof = 0.0, sum[2][3] = {{0}}, var[2][3] = {{0}};
    for (uint32_t y = 0; y < SIMD_RES; y++)
        for (uint32_t x = 0; x < SIMD_RES; x++)
            for (uint32_t c = 0; c < 3; c++) {
                struct mcs_moments ma, mb;
                mcs_stats_moments(&sa, x, y, 0, c, &ma);
                mcs_stats_moments(&sb, x, y, 0, c, &mb);
                double v = (ma.var + mb.var) / SIMD_SPP;
                sum[0][c] += ma.mean;
                sum[1][c] += mb.mean;
                var[0][c] += ma.var / SIMD_SPP;
                var[1][c] += mb.var / SIMD_SPP;
                if (!(v > 0.0))
                    continue;
                chi2 += (ma.mean - mb.mean) * (ma.mean - mb.mean) / v;
                dof += 1.0;
            }
    double bound = dof + SIMD_CHI2_SIGMAS * sqrt(2.0 * dof);
    printf("cornell-box %d² at %d spp: chi2 %.1f over %.0f pixel-channels (bound %.1f)\n", SIMD_RES,
           SIMD_SPP, chi2, dof, bound);
    assert_true(dof > 0.0);
    assert_true(chi2 <= bound);
    for (int c = 0; c < 3; c++) {
        double z = (sum[0][c] - sum[1][c]) / sqrt(var[0][c] + var[1][c]);
        printf("  %c: single %.5f, wave-simd %.5f (z %+.2f)\n", "RGB"[c],
               sum[0][c] / (SIMD_RES * SIMD_RES), sum[1][c] / (SIMD_RES * SIMD_RES), z);
        assert_true(fabs(z) <= SIMD_MEAN_SIGMAS);
    }
    mcs_stats_fini(&sa);
    mcs_stats_fini(&sb);
    render_test_close(&a);
    render_test_close(&b);
}

static void simd_assert_same(const struct mcs_stats *a, const struct mcs_stats *b)
{
    size_t npx = (size_t)a->width * a->height;
    assert_memory_equal(a->acc, b->acc, npx * a->layout.nplanes * sizeof(double));
    assert_memory_equal(a->count, b->count, npx * sizeof(uint64_t));
}

static void simd_rect(struct render_test_job *j, const struct render_range *r, uint32_t threads,
                      uint32_t tile, struct mcs_stats *st)
{
    assert_int_equal(mcs_stats_init(st, &j->layout, SIMD_W, SIMD_H), MCS_OK);
    struct render_options o = {.threads = threads, .tile_size = tile};
    assert_int_equal(render_rect(&j->rs.job, 0, 0, SIMD_W, SIMD_H, r, &o, st, NULL), MCS_OK);
}

static void test_simd_tile_split(void **state)
{
    (void)state;
    static uint32_t first[SIMD_NPX], count[SIMD_NPX];
    for (uint32_t i = 0; i < SIMD_NPX; i++) {
        first[i] = i % SIMD_FIRST_MOD;
        count[i] = i * SIMD_COUNT_MUL % SIMD_COUNT_MOD;
    }
    struct render_range r = {.first_px = first, .count_px = count};
    struct render_test_job j;
    render_test_open(&j, "cornell-box/scene.pbrt", SIMD_W, SIMD_H, SIMD_DEPTH, SIMD_SPLIT_SEED,
                     "mcl");
    simd_use(&j, true);
    struct mcs_stats whole, a, b, scalar;
    assert_int_equal(mcs_stats_init(&whole, &j.layout, SIMD_W, SIMD_H), MCS_OK);
    assert_int_equal(render_tile(&j.rs.job, 0, 0, &r, &whole, NULL), MCS_OK);
    simd_rect(&j, &r, SIMD_THREADS_A, SIMD_TILE_A, &a);
    simd_rect(&j, &r, SIMD_THREADS_B, SIMD_TILE_B, &b);
    simd_assert_same(&whole, &a);
    simd_assert_same(&whole, &b);
    j.rs.job.integ.wave_simd = false; /* the scalar wave loop */
    simd_rect(&j, &r, SIMD_THREADS_A, SIMD_TILE_A, &scalar);
    size_t bytes = (size_t)SIMD_NPX * j.layout.nplanes * sizeof(double);
    bool differs = memcmp(whole.acc, scalar.acc, bytes) != 0;
    printf("wave-simd: same bits for 1, %d and %d threads; %s the scalar wave loop's\n",
           SIMD_THREADS_A, SIMD_THREADS_B, differs ? "other than" : "the same as");
    if (integrator_simd_available())
        assert_true(differs);
    else
        assert_false(differs); /* without AVX2 it is the scalar wave loop */
    mcs_stats_fini(&whole);
    mcs_stats_fini(&a);
    mcs_stats_fini(&b);
    mcs_stats_fini(&scalar);
    render_test_close(&j);
}

#define SIMD_RAYS_X 40 /* camera rays of the surface check: a grid over the film */
#define SIMD_RAYS_Y 30
#define SIMD_RAYS   (SIMD_RAYS_X * SIMD_RAYS_Y)

static void simd_same_vec3(struct vec3 a, struct vec3 b)
{
    assert_memory_equal(&a, &b, sizeof a);
}

/* embree_scene_surfaces against embree_scene_intersect for a grid of camera rays of one scene. */
static void simd_surfaces_scene(const char *rel)
{
    struct render_test_job j;
    render_test_open(&j, rel, SIMD_RAYS_X, SIMD_RAYS_Y, SIMD_DEPTH, SIMD_SEED_REF, "mcl");
    static struct vec3 org[SIMD_RAYS], dir[SIMD_RAYS];
    static struct embree_hit h[SIMD_RAYS];
    static struct embree_surface ref[SIMD_RAYS], got[SIMD_RAYS];
    static bool hit[SIMD_RAYS], hit_ref[SIMD_RAYS];
    static uint32_t lane[SIMD_RAYS];
    uint32_t hits = 0;
    for (uint32_t i = 0; i < SIMD_RAYS; i++) {
        camera_ray(&j.rs.job.camera, (float)(i % SIMD_RAYS_X) + 0.5f,
                   (float)(i / SIMD_RAYS_X) + 0.5f, &org[i], &dir[i]);
        hit_ref[i] = embree_scene_intersect(j.rs.es, org[i], dir[i], INFINITY, true, &ref[i]);
        hit[i] = embree_scene_intersect_hit(j.rs.es, org[i], dir[i], INFINITY, true, &h[i]);
        lane[i] = SIMD_RAYS - 1 - i; /* any order of lanes */
        hits += hit[i];
    }
    embree_scene_surfaces(j.rs.es, SIMD_RAYS, lane, org, dir, h, hit, got);
    for (uint32_t i = 0; i < SIMD_RAYS; i++) {
        assert_int_equal(hit[i], hit_ref[i]);
        if (!hit[i])
            continue;
        simd_same_vec3(got[i].p, ref[i].p);
        simd_same_vec3(got[i].ng, ref[i].ng);
        simd_same_vec3(got[i].ns, ref[i].ns);
        simd_same_vec3(got[i].dpdu, ref[i].dpdu);
        assert_memory_equal(&got[i].uv, &ref[i].uv, sizeof got[i].uv);
        assert_memory_equal(&got[i].t, &ref[i].t, sizeof got[i].t);
        assert_memory_equal(&got[i].offset, &ref[i].offset, sizeof got[i].offset);
        assert_int_equal(got[i].geom, ref[i].geom);
        assert_int_equal(got[i].prim, ref[i].prim);
        assert_int_equal(got[i].material, ref[i].material);
        assert_ptr_equal(got[i].emission, ref[i].emission);
    }
    printf("%s: %u of %d camera rays hit, surfaces identical\n", rel, (unsigned)hits, SIMD_RAYS);
    assert_true(hits > 0);
    render_test_close(&j);
}

static void test_simd_surfaces(void **state)
{
    (void)state;
    simd_surfaces_scene("cornell-box/scene.pbrt"); /* no vertex normals */
    simd_surfaces_scene("caustic/scene.pbrt");     /* vertex normals */
    simd_surfaces_scene("envsphere/scene.pbrt");
    simd_surfaces_scene("grey/patch.pbrt"); /* a texture: uv, with and without mesh uvs */
}

#define SIMD_FOLLOW_N (SIMD_FOLLOW_RES * SIMD_FOLLOW_RES * SIMD_FOLLOW_SPP)

/* The first-hit G-buffers of two samples, bit for bit. */
static void simd_same_features(const struct mcs_sample *a, const struct mcs_sample *b)
{
    assert_memory_equal(a->albedo, b->albedo, sizeof a->albedo);
    assert_memory_equal(a->normal, b->normal, sizeof a->normal);
    assert_memory_equal(&a->depth, &b->depth, sizeof a->depth);
}

/* Whether two radiances agree up to rounding. */
static bool simd_close(const struct mcs_sample *a, const struct mcs_sample *b)
{
    for (int c = 0; c < MCS_CHANNELS; c++)
        if (fabs(a->rgb[c] - b->rgb[c]) >
            SIMD_FOLLOW_TOL * fmax(fabs(a->rgb[c]), fabs(b->rgb[c])) + SIMD_FOLLOW_FLOOR)
            return false;
    return true;
}

/* integrator_sample_wave_simd against integrator_sample, sample by sample, on one scene. */
static void simd_follow_scene(const char *rel)
{
    struct render_test_job j;
    render_test_open(&j, rel, SIMD_FOLLOW_RES, SIMD_FOLLOW_RES, SIMD_DEPTH, SIMD_FOLLOW_SEED,
                     "mcl");
    struct integrator it = j.rs.job.integ;
    it.features |= MCS_FEATURE_ALBEDO;
    static struct vec3 org[SIMD_FOLLOW_N], dir[SIMD_FOLLOW_N];
    static struct rng_stream ra[SIMD_FOLLOW_N], rb[SIMD_FOLLOW_N];
    static struct mcs_sample ref[SIMD_FOLLOW_N], got[SIMD_FOLLOW_N];
    struct integrator_counters ca = {0}, cb = {0};
    for (uint32_t i = 0; i < SIMD_FOLLOW_N; i++) {
        uint32_t px = i / SIMD_FOLLOW_SPP;
        rng_stream_init(&ra[i], SIMD_FOLLOW_SEED, px, i % SIMD_FOLLOW_SPP);
        rb[i] = ra[i];
        camera_ray(&j.rs.job.camera,
                   (float)(px % SIMD_FOLLOW_RES) + rng_float(&ra[i], INTEGRATOR_DIM_PIXEL_X),
                   (float)(px / SIMD_FOLLOW_RES) + rng_float(&ra[i], INTEGRATOR_DIM_PIXEL_Y),
                   &org[i], &dir[i]);
        integrator_sample(&it, org[i], dir[i], &ra[i], &ref[i], &ca);
    }
    for (uint32_t k = 0; k < SIMD_FOLLOW_N; k += INTEGRATOR_WAVE)
        integrator_sample_wave_simd(&it, INTEGRATOR_WAVE, org + k, dir + k, rb + k, got + k, &cb);
    uint32_t odd = 0, lit = 0;
    for (uint32_t i = 0; i < SIMD_FOLLOW_N; i++) {
        simd_same_features(&got[i], &ref[i]);
        odd += !simd_close(&got[i], &ref[i]);
        lit += ref[i].rgb[0] + ref[i].rgb[1] + ref[i].rgb[2] > 0.0;
    }
    printf("%s: %u of %d samples beyond rounding, %u carry light; rays %llu / %llu\n", rel, odd,
           SIMD_FOLLOW_N, lit, (unsigned long long)cb.rays, (unsigned long long)ca.rays);
    assert_true(odd <= SIMD_FOLLOW_ODD_MAX * SIMD_FOLLOW_N);
    assert_true(lit >= SIMD_FOLLOW_LIT_MIN * SIMD_FOLLOW_N);
    render_test_close(&j);
}

static void test_simd_follows_reference(void **state)
{
    (void)state;
    simd_follow_scene("cornell-box/scene.pbrt");
    simd_follow_scene("caustic/scene.pbrt");
    simd_follow_scene("one-albedo/scene.pbrt"); /* a point light, sampled once p is built */
    simd_follow_scene("envsphere/scene.pbrt");  /* an environment map, spheres */
    simd_follow_scene("grey/patch.pbrt");       /* a texture: hits with uv */
}

static void test_simd_from_environment(void **state)
{
    (void)state;
    assert_int_equal(setenv(RENDER_LOOP_ENV, "wave-simd", 1), 0);
    struct render_test_job j;
    render_test_open(&j, "cornell-box/scene.pbrt", SIMD_W, SIMD_H, SIMD_DEPTH, SIMD_SPLIT_SEED,
                     "mcl");
    assert_true(j.rs.job.integ.wave);
    assert_true(j.rs.job.integ.wave_simd);
    assert_false(j.rs.job.integ.packets);
    render_setup_fini(&j.rs);
    assert_int_equal(setenv(RENDER_LOOP_ENV, "wave", 1), 0);
    render_test_setup(&j, SIMD_W, SIMD_H, SIMD_DEPTH, SIMD_SPLIT_SEED, "mcl");
    assert_true(j.rs.job.integ.wave);
    assert_false(j.rs.job.integ.wave_simd);
    assert_int_equal(unsetenv(RENDER_LOOP_ENV), 0);
    render_test_close(&j);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_simd_mean_cornell),     cmocka_unit_test(test_simd_tile_split),
        cmocka_unit_test(test_simd_surfaces),         cmocka_unit_test(test_simd_follows_reference),
        cmocka_unit_test(test_simd_from_environment),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
