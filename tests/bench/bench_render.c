/*
 * bench_render: render-worker throughput on shared scenes (issue 3 targets).
 *
 * For each scene (veach-bidir, cornell-box, classroom from ../shared/scenes) at BENCH_RES²
 * with the MCL layout, on all online cores:
 *   render   samples/s, Mrays/s of rtcIntersect1 (camera + continuation rays) and of
 *            rtcOccluded1 (shadow rays), each the median of `runs` renders of BENCH_SPP spp;
 *   raw      the incoherent rtcIntersect1 and rtcOccluded1 rates of the same Embree scene in
 *            the same process and thread count: origins uniform in the scene's bounding box,
 *            directions uniform on the sphere (ECOSYSTEM.md §2's benchmark rays), median too;
 *   ratios   render rtcIntersect1 rate / raw rtcIntersect1 rate (target ≥ 0.5 on
 *            veach-bidir), and the time share of pure traversal in the render,
 *            (rays/raw_i + shadow/raw_o)/wall, which also counts the shadow rays;
 *   stats    time in mcs_stats_add (MCL) as a share of the render's thread time (target
 *            ≤ 10 %), measured inside the renderer in thread CPU time per batch of
 *            RENDER_BATCH samples (render_job.time_stats);
 *   packets  the same renders with job.integ.packets (integrator_sample_packet: the same bits,
 *            rays traced in Embree packets), and their rate against single rays;
 *   waves    the same with job.integ.wave (integrator_sample_wave: the same bits, a tile's
 *            samples in waves of 64 across pixels, Philox vectorised); every round renders
 *            the loops in turn (interleaved), ratios are medians of per-round ratios;
 *   wave-simd the same with job.integ.wave_simd (integrator_sample_wave_simd: the diffuse
 *            vertices shaded eight at a time in AVX2; same distribution, other last bits).
 * Every rate is given twice: per wall-clock second on all threads, and per CPU second of the
 * process (CLOCK_PROCESS_CPUTIME_ID), which a shared machine disturbs much less; the ratios
 * and the statistics share are computed from CPU time.
 * Usage: bench_render [runs [threads [scene]]]   (default RUNS_DEFAULT, all online cores, all
 * three scenes; `scene` keeps those whose directory starts with it); the shared data is found
 * through $MCSTAT_SHARED_DIR, else ../shared; absent → a message and exit 0.
 */
#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "mcs_bench.h"
#include "mcs_layout.h"
#include "mcs_stats.h"
#include "render.h"
#include "rng.h"
#include "scene.h"

#define RUNS_DEFAULT      5
#define RUNS_MAX          51
#define BENCH_RES         512 /* film side, pixels */
#define BENCH_SPP         8 /* samples per pixel per timed render: one timed stats batch per pixel */
#define RAW_RAYS          (1u << 19) /* random rays per thread per raw run */
#define RAW_SEED          12345      /* Philox key of the raw rays */
#define BENCH_PATH_MAX    4096
#define BENCH_MEGA        1e6
#define BENCH_PERCENT     100.0
#define BENCH_THREADS_MAX 256

#define CLOCK_CALIBRATION 100000 /* empty timed intervals averaged for the clock's own cost */

/* Mean thread-CPU time of an empty interval: what each timed stats batch holds besides work. */
static double bench_clock_overhead_ns(void)
{
    double sum = 0.0;
    for (int i = 0; i < CLOCK_CALIBRATION; i++) {
        struct timespec a, b;
        clock_gettime(CLOCK_THREAD_CPUTIME_ID, &a);
        clock_gettime(CLOCK_THREAD_CPUTIME_ID, &b);
        sum += (double)(b.tv_sec - a.tv_sec) * MCS_BENCH_NS_PER_S + (double)(b.tv_nsec - a.tv_nsec);
    }
    return sum / CLOCK_CALIBRATION;
}

static double bench_cpu_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return (double)ts.tv_sec + (double)ts.tv_nsec / MCS_BENCH_NS_PER_S;
}

struct bench_rays {
    float *org, *dir; /* 3·RAW_RAYS each */
};

struct bench_raw_thread {
    RTCScene scene;
    const struct bench_rays *rays;
    int occluded; /* 0: rtcIntersect1, 1: rtcOccluded1 */
    unsigned hits;
    pthread_t id;
};

static void bench_make_rays(RTCScene scene, uint32_t thread, struct bench_rays *r)
{
    struct RTCBounds b;
    rtcGetSceneBounds(scene, &b);
    float lo[3] = {b.lower_x, b.lower_y, b.lower_z}, hi[3] = {b.upper_x, b.upper_y, b.upper_z};
    r->org = malloc(3 * RAW_RAYS * sizeof(float));
    r->dir = malloc(3 * RAW_RAYS * sizeof(float));
    if (!r->org || !r->dir) {
        fprintf(stderr, "bench_render: out of memory\n");
        exit(1);
    }
    for (uint32_t i = 0; i < RAW_RAYS; i++) {
        struct rng_stream s;
        rng_stream_init(&s, RAW_SEED, thread, i);
        float z = 1.0f - 2.0f * rng_float(&s, 3), phi = 2.0f * (float)VM_PI * rng_float(&s, 4);
        float rr = sqrtf(fmaxf(0.0f, 1.0f - z * z));
        float d[3] = {rr * cosf(phi), rr * sinf(phi), z};
        for (int k = 0; k < 3; k++) {
            r->org[3 * i + k] = lo[k] + (hi[k] - lo[k]) * rng_float(&s, (uint32_t)k);
            r->dir[3 * i + k] = d[k];
        }
    }
}

static void *bench_raw_worker(void *arg)
{
    struct bench_raw_thread *t = arg;
    embree_thread_init();
    struct RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    unsigned hits = 0;
    for (uint32_t i = 0; i < RAW_RAYS; i++) {
        struct RTCRayHit rh;
        const float *o = t->rays->org + 3 * i, *d = t->rays->dir + 3 * i;
        rh.ray.org_x = o[0];
        rh.ray.org_y = o[1];
        rh.ray.org_z = o[2];
        rh.ray.dir_x = d[0];
        rh.ray.dir_y = d[1];
        rh.ray.dir_z = d[2];
        rh.ray.tnear = 0.0f;
        rh.ray.tfar = INFINITY;
        rh.ray.time = 0.0f;
        rh.ray.mask = 0xFFFFFFFFu;
        rh.ray.id = 0;
        rh.ray.flags = 0;
        rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
        rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
        if (t->occluded) {
            rtcOccluded1(t->scene, &ctx, &rh.ray);
            hits += rh.ray.tfar < 0.0f;
        } else {
            rtcIntersect1(t->scene, &ctx, &rh);
            hits += rh.hit.geomID != RTC_INVALID_GEOMETRY_ID;
        }
    }
    t->hits = hits;
    return NULL;
}

/* Rays per wall second of `threads` threads tracing RAW_RAYS each; *per_cpu per CPU second. */
static double bench_raw_rate(RTCScene scene, const struct bench_rays *rays, uint32_t threads,
                             int occluded, double *per_cpu)
{
    struct bench_raw_thread th[BENCH_THREADS_MAX];
    double t0 = mcs_bench_wall_s(), c0 = bench_cpu_s();
    for (uint32_t i = 0; i < threads; i++) {
        th[i] = (struct bench_raw_thread){.scene = scene, .rays = &rays[i], .occluded = occluded};
        if (pthread_create(&th[i].id, NULL, bench_raw_worker, &th[i]) != 0) {
            fprintf(stderr, "bench_render: pthread_create failed\n");
            exit(1);
        }
    }
    for (uint32_t i = 0; i < threads; i++)
        pthread_join(th[i].id, NULL);
    double n = (double)threads * RAW_RAYS;
    *per_cpu = n / (bench_cpu_s() - c0);
    return n / (mcs_bench_wall_s() - t0);
}

/* Fields of one timed render (bench_render_once). */
enum bench_field { F_SPS, F_RAYS, F_SHADOW, F_SPC, F_RAYC, F_SHADOWC, F_SHARE, BENCH_FIELDS };

/* Medians over the runs; *_cpu per CPU second, the others per wall second. */
struct bench_result {
    double samples_s, rays_s, shadow_s;
    double samples_cpu, rays_cpu, shadow_cpu;
    double stats_share;           /* mcs_stats_add time / render CPU time */
    double raw_i, raw_o;          /* raw rtcIntersect1 / rtcOccluded1 rays per wall second */
    double raw_i_cpu, raw_o_cpu;  /* ... per CPU second */
    struct mcs_bench_summary sps; /* samples per wall second: median, min, max */
};

/* The loops compared: the reference, packets, waves, SIMD waves (render_job.integ flags). */
enum bench_mode { BENCH_SINGLE, BENCH_PACKETS, BENCH_WAVE, BENCH_WAVE_SIMD, BENCH_MODES };

static void bench_set_mode(struct render_setup *rs, enum bench_mode m)
{
    rs->job.integ.packets = m == BENCH_PACKETS;
    rs->job.integ.wave = m == BENCH_WAVE || m == BENCH_WAVE_SIMD;
    rs->job.integ.wave_simd = m == BENCH_WAVE_SIMD;
}

/* One timed render of mode m: samples, rays and the statistics share per wall and CPU second. */
static void bench_render_once(struct render_setup *rs, const struct mcs_layout *layout,
                              uint32_t threads, double overhead_ns, double out[BENCH_FIELDS])
{
    struct mcs_stats st;
    if (mcs_stats_init(&st, layout, BENCH_RES, BENCH_RES) != MCS_OK) {
        fprintf(stderr, "bench_render: out of memory\n");
        exit(1);
    }
    struct render_options o = {.threads = threads};
    struct render_counters c = {0};
    double t0 = mcs_bench_wall_s(), c0 = bench_cpu_s();
    mcs_result res = render_frame(&rs->job, 0, BENCH_SPP, &o, &st, &c);
    double wall = mcs_bench_wall_s() - t0, cpu = bench_cpu_s() - c0;
    mcs_stats_fini(&st);
    if (res != MCS_OK) {
        fprintf(stderr, "bench_render: render failed: %s\n", mcs_strerror(res));
        exit(1);
    }
    out[F_SPS] = (double)c.samples / wall;
    out[F_RAYS] = (double)c.rays / wall;
    out[F_SHADOW] = (double)c.shadow_rays / wall;
    out[F_SPC] = (double)c.samples / cpu;
    out[F_RAYC] = (double)c.rays / cpu;
    out[F_SHADOWC] = (double)c.shadow_rays / cpu;
    double stats_ns = (double)c.stats_ns - overhead_ns * (double)c.stats_batches;
    out[F_SHARE] = fmax(stats_ns, 0.0) / MCS_BENCH_NS_PER_S / cpu;
}

/*
 * `runs` rounds, each rendering once in every mode in turn (interleaved, so a change of the
 * machine's load falls on all modes alike); medians per mode into out[mode]. The ratio of
 * each mode to the reference is the median of the per-round ratios.
 */
static void bench_render_runs(struct render_setup *rs, const struct mcs_layout *layout, int runs,
                              uint32_t threads, struct bench_result out[BENCH_MODES],
                              double ratio[BENCH_MODES])
{
    double overhead_ns = bench_clock_overhead_ns();
    double v[BENCH_MODES][BENCH_FIELDS][RUNS_MAX], rr[BENCH_MODES][RUNS_MAX];
    for (int r = -1; r < runs; r++) { /* round -1 warms caches and page tables */
        for (int m = 0; m < BENCH_MODES; m++) {
            double f[BENCH_FIELDS];
            bench_set_mode(rs, (enum bench_mode)m);
            bench_render_once(rs, layout, threads, overhead_ns, f);
            for (int k = 0; r >= 0 && k < BENCH_FIELDS; k++)
                v[m][k][r] = f[k];
        }
        for (int m = 0; r >= 0 && m < BENCH_MODES; m++)
            rr[m][r] = v[m][F_SPC][r] / v[BENCH_SINGLE][F_SPC][r];
    }
    bench_set_mode(rs, BENCH_SINGLE);
    for (int m = 0; m < BENCH_MODES; m++) {
        struct bench_result *o = &out[m];
        o->sps = mcs_bench_summarise(v[m][F_SPS], runs);
        o->samples_s = o->sps.median;
        o->rays_s = mcs_bench_summarise(v[m][F_RAYS], runs).median;
        o->shadow_s = mcs_bench_summarise(v[m][F_SHADOW], runs).median;
        o->stats_share = mcs_bench_summarise(v[m][F_SHARE], runs).median;
        o->samples_cpu = mcs_bench_summarise(v[m][F_SPC], runs).median;
        o->rays_cpu = mcs_bench_summarise(v[m][F_RAYC], runs).median;
        o->shadow_cpu = mcs_bench_summarise(v[m][F_SHADOWC], runs).median;
        ratio[m] = mcs_bench_summarise(rr[m], runs).median;
    }
}

static void bench_raw_runs(RTCScene scene, int runs, uint32_t threads, struct bench_result *out)
{
    struct bench_rays rays[BENCH_THREADS_MAX];
    for (uint32_t i = 0; i < threads; i++)
        bench_make_rays(scene, i, &rays[i]);
    double ri[RUNS_MAX], ro[RUNS_MAX], ric[RUNS_MAX], roc[RUNS_MAX], dummy;
    bench_raw_rate(scene, rays, threads, 0, &dummy); /* warm-up */
    for (int r = 0; r < runs; r++) {
        ri[r] = bench_raw_rate(scene, rays, threads, 0, &ric[r]);
        ro[r] = bench_raw_rate(scene, rays, threads, 1, &roc[r]);
    }
    out->raw_i = mcs_bench_summarise(ri, runs).median;
    out->raw_o = mcs_bench_summarise(ro, runs).median;
    out->raw_i_cpu = mcs_bench_summarise(ric, runs).median;
    out->raw_o_cpu = mcs_bench_summarise(roc, runs).median;
    for (uint32_t i = 0; i < threads; i++) {
        free(rays[i].org);
        free(rays[i].dir);
    }
}

static int bench_scene(const char *shared, const char *entry, int runs, uint32_t threads)
{
    char path[BENCH_PATH_MAX], err[SCENE_ERR_LEN] = "";
    snprintf(path, sizeof path, "%s/scenes/%s", shared, entry);
    struct scene *sc = NULL;
    if (scene_load(path, &sc, err) != MCS_OK) {
        fprintf(stderr, "bench_render: %s\n", err);
        return 1;
    }
    struct mcs_layout layout;
    mcs_layout_from_name("mcl", &layout);
    struct render_params p = {.width = BENCH_RES,
                              .height = BENCH_RES,
                              .maxdepth = -1,
                              .seed = 1,
                              .layout = &layout,
                              .build_threads = threads};
    struct render_setup rs;
    char rerr[MCS_ERR_LEN] = "";
    if (render_setup_init(&rs, sc, &p, rerr) != MCS_OK) {
        fprintf(stderr, "bench_render: %s: %s\n", entry, rerr);
        scene_destroy(&sc);
        return 1;
    }
    rs.job.time_stats = true;
    struct bench_result res[BENCH_MODES];
    double ratio[BENCH_MODES];
    bench_render_runs(&rs, &layout, runs, threads, res, ratio);
    struct bench_result b = res[BENCH_SINGLE];
    bench_raw_runs(embree_scene_rtc(rs.es), runs, threads, &b);
    double traversal = b.rays_cpu / b.raw_i_cpu + b.shadow_cpu / b.raw_o_cpu;
    printf("%s %dx%d, %d spp x %d runs, %u threads, maxdepth %u, %llu triangles\n", entry,
           BENCH_RES, BENCH_RES, BENCH_SPP, runs, (unsigned)threads,
           (unsigned)rs.job.integ.maxdepth, (unsigned long long)sc->num_triangles);
    printf("  render, per wall s: %.0f samples/s (min %.0f, max %.0f), %.2f Mrays/s "
           "rtcIntersect1, %.2f M shadow rays/s rtcOccluded1\n",
           b.samples_s, b.sps.min, b.sps.max, b.rays_s / BENCH_MEGA, b.shadow_s / BENCH_MEGA);
    printf("  render, per CPU s: %.0f samples/s, %.2f Mrays/s rtcIntersect1, %.2f M shadow "
           "rays/s; %.2f rays + %.2f shadow rays per sample\n",
           b.samples_cpu, b.rays_cpu / BENCH_MEGA, b.shadow_cpu / BENCH_MEGA,
           b.rays_cpu / b.samples_cpu, b.shadow_cpu / b.samples_cpu);
    printf("  raw incoherent: %.2f / %.2f Mrays/s rtcIntersect1, %.2f / %.2f Mrays/s "
           "rtcOccluded1 (per wall s / per CPU s)\n",
           b.raw_i / BENCH_MEGA, b.raw_i_cpu / BENCH_MEGA, b.raw_o / BENCH_MEGA,
           b.raw_o_cpu / BENCH_MEGA);
    printf("  ratio render/raw rtcIntersect1: %.3f (CPU time; %.3f by wall time); traversal "
           "share of render time (both ray kinds at raw rates): %.0f %%\n",
           b.rays_cpu / b.raw_i_cpu, b.rays_s / b.raw_i, BENCH_PERCENT * traversal);
    printf("  statistics update (mcl): %.1f %% of render CPU time\n",
           BENCH_PERCENT * b.stats_share);
    const char *names[BENCH_MODES] = {"single rays", "packets of 16 (integ.packets)",
                                      "waves of 64 (integ.wave)",
                                      "waves of 64, SIMD shading (integ.wave_simd)"};
    for (int m = BENCH_PACKETS; m < BENCH_MODES; m++)
        printf("  %s: %.0f samples/s per CPU s, %.3f x single rays (median of the rounds' "
               "ratios); ratio render/raw rtcIntersect1 %.3f; statistics %.1f %%\n",
               names[m], res[m].samples_cpu, ratio[m], res[m].rays_cpu / b.raw_i_cpu,
               BENCH_PERCENT * res[m].stats_share);
    render_setup_fini(&rs);
    scene_destroy(&sc);
    return 0;
}

int main(int argc, char **argv)
{
    int runs;
    if (!mcs_bench_runs(argc, argv, RUNS_DEFAULT, RUNS_MAX, &runs))
        return 1;
    const char *shared = getenv("MCSTAT_SHARED_DIR");
    if (!shared || !*shared)
        shared = "../shared";
    char probe[BENCH_PATH_MAX];
    snprintf(probe, sizeof probe, "%s/scenes/README.md", shared);
    FILE *f = fopen(probe, "r");
    if (!f) {
        printf("bench_render: no shared scenes at %s (set MCSTAT_SHARED_DIR); nothing to do\n",
               shared);
        return 0;
    }
    fclose(f);
    uint32_t threads = render_online_cores();
    if (argc > 2) {
        char *end;
        long v = strtol(argv[2], &end, 10);
        if (*end || end == argv[2] || v < 1 || v > BENCH_THREADS_MAX) {
            fprintf(stderr, "usage: %s [runs [threads 1..%d]]\n", argv[0], BENCH_THREADS_MAX);
            return 1;
        }
        threads = (uint32_t)v;
    }
    if (threads > BENCH_THREADS_MAX)
        threads = BENCH_THREADS_MAX;
    const char *scenes[] = {"veach-bidir/scene.pbrt", "cornell-box/scene.pbrt",
                            "classroom/scene.pbrt"};
    const char *only = argc > 3 ? argv[3] : NULL;
    int rc = 0;
    for (size_t i = 0; i < sizeof scenes / sizeof scenes[0]; i++)
        if (!only || strncmp(scenes[i], only, strlen(only)) == 0)
            rc |= bench_scene(shared, scenes[i], runs, threads);
    return rc;
}
