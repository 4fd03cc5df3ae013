/*
 * test_render_packet: the packet integrator (integrator_sample_packet, job.integ.packets) and
 * the wave integrator (integrator_sample_wave, job.integ.wave: a tile's samples in waves across
 * pixels, Philox blocks computed lane-parallel) against the one-ray-at-a-time reference
 * (integrator_sample).
 *
 * Every lane of a packet runs the reference's arithmetic in the reference's order, and
 * Embree's packet kernels find the same hits as rtcIntersect1, so the two must agree bit for
 * bit: per-pixel ranges with counts from 0 to 40 and a few heavy pixels (full packets, partial
 * ones of every size 1..15, and several per RENDER_BATCH) and first indices that differ per
 * pixel give the same statistics (all planes, counts, rejected counters: radiance and the
 * G-buffer features) and the same ray and shadow-ray counts on four scenes: the Cornell box
 * (area light, diffuse), caustic (a dielectric sphere: delta lobes, no shadow ray), furnace
 * (an environment light: paths that escape) and envsphere; and the same through render_rect on
 * two threads with sub-tiles of 5 pixels. $MCSTAT_RENDER_LOOP chooses the loop at set-up and
 * an unknown name is refused.
 */
#include "render_test.h"

#define PACKET_W           9 /* film, pixels */
#define PACKET_H           7
#define PACKET_NPX         (PACKET_W * PACKET_H)
#define PACKET_SEED        23
#define PACKET_COUNT_MOD   41 /* pixel i renders i * 3 % 41 samples: 0 … 40 */
#define PACKET_COUNT_MUL   3
#define PACKET_HEAVY       200 /* samples of every PACKET_HEAVY_EVERY-th pixel */
#define PACKET_HEAVY_EVERY 17
#define PACKET_FIRST_MOD   7 /* first index i % 7 */
#define PACKET_DEPTH       5 /* bounces */
#define PACKET_THREADS     2
#define PACKET_TILE        5

static uint32_t packet_first[PACKET_NPX], packet_count[PACKET_NPX];

static void packet_ranges(void)
{
    for (uint32_t i = 0; i < PACKET_NPX; i++) {
        packet_first[i] = i % PACKET_FIRST_MOD;
        packet_count[i] =
            i % PACKET_HEAVY_EVERY == 2 ? PACKET_HEAVY : i * PACKET_COUNT_MUL % PACKET_COUNT_MOD;
    }
}

static void packet_assert_same(const struct mcs_stats *a, const struct mcs_stats *b)
{
    size_t npx = (size_t)a->width * a->height;
    assert_memory_equal(a->acc, b->acc, npx * a->layout.nplanes * sizeof(double));
    assert_memory_equal(a->count, b->count, npx * sizeof(uint64_t));
    assert_memory_equal(a->rejected, b->rejected, sizeof a->rejected);
}

/* Which loop renders. */
enum packet_mode { PACKET_SINGLE, PACKET_PACKETS, PACKET_WAVE };

static void packet_set_mode(struct render_test_job *j, enum packet_mode m)
{
    j->rs.job.integ.packets = m == PACKET_PACKETS;
    j->rs.job.integ.wave = m == PACKET_WAVE;
    j->rs.job.integ.wave_simd = false; /* not the same bits: test_render_simd */
}

/* One render_tile of the whole film with the given path, into fresh accumulators. */
static void packet_tile(struct render_test_job *j, enum packet_mode m, const struct render_range *r,
                        struct mcs_stats *st, struct render_counters *cnt)
{
    packet_set_mode(j, m);
    assert_int_equal(mcs_stats_init(st, &j->layout, PACKET_W, PACKET_H), MCS_OK);
    assert_int_equal(render_tile(&j->rs.job, 0, 0, r, st, cnt), MCS_OK);
}

/* The fast loop `m` against the reference on one scene: render_tile, then render_rect. */
static void packet_compare(struct render_test_job *j, enum packet_mode m,
                           const struct render_range *r, const struct mcs_stats *ref,
                           const struct render_counters *cref)
{
    struct mcs_stats pk;
    struct render_counters cpk = {0};
    packet_tile(j, m, r, &pk, &cpk);
    packet_assert_same(ref, &pk);
    assert_int_equal(cref->samples, cpk.samples);
    assert_int_equal(cref->rays, cpk.rays);
    assert_int_equal(cref->shadow_rays, cpk.shadow_rays);

    /* The threaded rectangle renderer: the same bits again. */
    packet_set_mode(j, m);
    struct mcs_stats st;
    assert_int_equal(mcs_stats_init(&st, &j->layout, PACKET_W, PACKET_H), MCS_OK);
    struct render_options o = {.threads = PACKET_THREADS, .tile_size = PACKET_TILE};
    assert_int_equal(render_rect(&j->rs.job, 0, 0, PACKET_W, PACKET_H, r, &o, &st, NULL), MCS_OK);
    packet_assert_same(ref, &st);
    mcs_stats_fini(&st);
    mcs_stats_fini(&pk);
}

static void packet_scene(const char *rel)
{
    struct render_test_job j;
    render_test_open(&j, rel, PACKET_W, PACKET_H, PACKET_DEPTH, PACKET_SEED, "mcl");
    packet_ranges();
    struct render_range r = {.first_px = packet_first, .count_px = packet_count};
    struct mcs_stats ref;
    struct render_counters cref = {0};
    packet_tile(&j, PACKET_SINGLE, &r, &ref, &cref);
    assert_true(cref.rays > cref.samples); /* paths bounce: the lockstep loops are exercised */
    packet_compare(&j, PACKET_PACKETS, &r, &ref, &cref);
    packet_compare(&j, PACKET_WAVE, &r, &ref, &cref);
    printf("%s: %llu samples, %llu rays, %llu shadow rays: packets and waves identical to "
           "single rays\n",
           rel, (unsigned long long)cref.samples, (unsigned long long)cref.rays,
           (unsigned long long)cref.shadow_rays);
    mcs_stats_fini(&ref);
    render_test_close(&j);
}

static void test_packet_cornell(void **state)
{
    (void)state;
    packet_scene("cornell-box/scene.pbrt");
}

static void test_packet_caustic(void **state)
{
    (void)state;
    packet_scene("caustic/scene.pbrt");
}

static void test_packet_furnace(void **state)
{
    (void)state;
    packet_scene("furnace/scene.pbrt");
}

static void test_packet_envsphere(void **state)
{
    (void)state;
    packet_scene("envsphere/scene.pbrt");
}

/*
 * $MCSTAT_RENDER_LOOP picks the loop at set-up, RENDER_LOOP_DEFAULT without it; an unknown name
 * is refused and named.
 */
static void test_loop_from_environment(void **state)
{
    (void)state;
    struct render_test_job j;
    render_test_open(&j, "cornell-box/scene.pbrt", PACKET_W, PACKET_H, PACKET_DEPTH, PACKET_SEED,
                     "mcl");
    render_setup_fini(&j.rs);
    assert_int_equal(setenv(RENDER_LOOP_ENV, "wave", 1), 0);
    render_test_setup(&j, PACKET_W, PACKET_H, PACKET_DEPTH, PACKET_SEED, "mcl");
    assert_true(j.rs.job.integ.wave);
    assert_false(j.rs.job.integ.packets);
    render_setup_fini(&j.rs);
    assert_int_equal(setenv(RENDER_LOOP_ENV, "wavefront", 1), 0);
    struct render_params p = {.width = PACKET_W, .height = PACKET_H, .layout = &j.layout};
    char err[MCS_ERR_LEN] = "";
    assert_int_equal(render_setup_init(&j.rs, j.sc, &p, err), MCS_ERR_INVALID_ARGUMENT);
    assert_non_null(strstr(err, RENDER_LOOP_ENV "=wavefront"));
    assert_int_equal(unsetenv(RENDER_LOOP_ENV), 0);
    render_test_setup(&j, PACKET_W, PACKET_H, PACKET_DEPTH, PACKET_SEED, "mcl");
    assert_int_equal(j.rs.job.integ.wave,
                     strncmp(RENDER_LOOP_DEFAULT, "wave", strlen("wave")) == 0);
    assert_int_equal(j.rs.job.integ.wave_simd, strcmp(RENDER_LOOP_DEFAULT, "wave-simd") == 0);
    assert_int_equal(j.rs.job.integ.packets, strcmp(RENDER_LOOP_DEFAULT, "packets") == 0);
    render_test_close(&j);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_packet_cornell),        cmocka_unit_test(test_packet_caustic),
        cmocka_unit_test(test_packet_furnace),        cmocka_unit_test(test_packet_envsphere),
        cmocka_unit_test(test_loop_from_environment),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
