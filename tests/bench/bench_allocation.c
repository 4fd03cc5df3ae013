/*
 * bench_allocation: the adaptive loop of ALGORITHM.md §7 with the absolute allocation (§7.2,
 * the default) against the relative one (mcs_budget_compute_relative), and uniform sampling,
 * on the same sample streams, offline and in one process.
 *
 * Per scene at RES² and variant asm+mcl, the loop runs the way daemon/iteration.c runs it: a
 * uniform first iteration of Δ = 32 spp, then per iteration the frame's statistics
 * (mcs_frame_from_stats at mcs_frame_choose_scale), the variance pass of the plan cut to the
 * budget's (mcs_denoise_plan_variance_only, the C reference passes), mcs_budget and the next
 * iteration's per-pixel sample ranges [n_j, n_j + n*_j) rendered by the worker's threaded
 * rect renderer. Every pixel's samples are a pure function of (seed, pixel, index), so the
 * modes share their first iteration and every sample index they both draw. At mean spp
 * 32·2^k the frame is denoised whole (mcs_denoise_ref_run: asm+mcl for the adaptive modes,
 * mcl for the uniform one) and both images are measured against the reference (relMSE,
 * lib/mcs_metrics.h). Times are process CPU seconds of the render and the budget's passes (the
 * measurements' mean passes are not charged; the machine is shared, CPU time disturbs less).
 *
 * Scenes: the repository's Cornell box and caustic (strongly non-uniform variance) and the
 * shared cornell-box, veach-mis, veach-bidir ($MCSTAT_SHARED_DIR, else ../shared). A scene
 * whose file or reference is absent is SKIPPED with the reason.
 * Usage (from the repository root): bench_allocation REFDIR [max_spp [threads [seed]]]
 * REFDIR holds the references made by `mcstat reference` at RES² (names in `scenes` below).
 * MCSTAT_BUDGET_RADIUS=R runs the budget's pass U over the window of radius R (the daemon's
 * budget_radius, mcs_denoise_packed_window); unset: the image's radius.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "mcs_bench.h"
#include "mcs_budget.h"
#include "mcs_denoise.h"
#include "mcs_denoise_ref.h"
#include "mcs_exr.h"
#include "mcs_frame.h"
#include "mcs_layout.h"
#include "mcs_metrics.h"
#include "mcs_stats.h"
#include "render.h"
#include "scene.h"

#define RES             128                    /* film side, pixels */
#define DELTA           MCS_BUDGET_DEFAULT_SPP /* spp per iteration (ALGORITHM.md §7.1) */
#define MAX_SPP_DEFAULT 256
#define MAX_SPP_LIMIT   65536
#define SEED_DEFAULT    1 /* job seed; the references use another */
#define PATH_LEN        4096
#define NCH             3

enum mode { MODE_UNIFORM, MODE_ABSOLUTE, MODE_RELATIVE, MODE_COUNT };
static const char *const mode_name[MODE_COUNT] = {"uniform mcl", "asm+mcl absolute",
                                                  "asm+mcl relative"};

struct bench_scene {
    const char *name;  /* printed */
    const char *where; /* "repo" (tests/scenes) or "shared" (SHARED/scenes) */
    const char *entry; /* scene file under that directory */
    const char *ref;   /* reference file under REFDIR */
};

static const struct bench_scene scenes[] = {
    {"cornell-box (repo)", "repo", "cornell-box/scene.pbrt", "tests-cornell-box-128-4096.exr"},
    {"caustic (repo)", "repo", "caustic/scene.pbrt", "tests-caustic-128-4096.exr"},
    {"cornell-box", "shared", "cornell-box/scene.pbrt", "cornell-box-128-8192.exr"},
    {"veach-mis", "shared", "veach-mis/scene.pbrt", "veach-mis-128-8192.exr"},
    {"veach-bidir", "shared", "veach-bidir/scene.pbrt", "veach-bidir-128-8192.exr"},
};

/* One measurement point of one mode. */
struct point {
    uint32_t spp;
    double relmse_noisy, relmse_denoised, cpu_s;
};

#define MAX_POINTS 16

struct run {
    struct point pt[MAX_POINTS];
    int npt;
    uint64_t nmin, nmax; /* samples per pixel at the end */
};

/* Everything one scene's runs share. */
struct ctx {
    struct render_setup rs;
    struct mcs_layout layout;
    float *ref;
    uint32_t ref_w, ref_h, threads, max_spp, seed;
};

static void die(const char *what, mcs_result rc)
{
    fprintf(stderr, "bench_allocation: %s: %s\n", what, mcs_strerror(rc));
    exit(1);
}

static void *xcalloc(size_t n, size_t size)
{
    void *p = calloc(n, size);
    if (!p)
        die("allocation", MCS_ERR_OUT_OF_MEMORY);
    return p;
}

/* The budget's window radius: $BUDGET_RADIUS_ENV when set (the daemon's budget_radius),
 * else the image's. */
#define BUDGET_RADIUS_ENV "MCSTAT_BUDGET_RADIUS"
static uint32_t budget_radius(void)
{
    const char *s = getenv(BUDGET_RADIUS_ENV);
    char *end = NULL;
    const long r = s && *s ? strtol(s, &end, 10) : MCS_DENOISE_RADIUS;
    if ((end && *end) || r < MCS_DENOISE_BUDGET_RADIUS_MIN || r > MCS_DENOISE_RADIUS) {
        fprintf(stderr, "bench_allocation: %s=%s: expected %d..%d\n", BUDGET_RADIUS_ENV, s,
                MCS_DENOISE_BUDGET_RADIUS_MIN, MCS_DENOISE_RADIUS);
        exit(2);
    }
    return (uint32_t)r;
}

/* The denoised variance of the budget (pass U alone), on the frame's variance scale. */
static void variance_passes(const struct mcs_frame *f, float *den)
{
    struct mcs_denoise_packed pk;
    mcs_result rc = mcs_denoise_pack(f, MCS_VARIANT_ASM_MCL, NULL, &pk);
    if (rc == MCS_OK)
        rc = mcs_denoise_plan_variance_only(&pk.plan);
    if (rc == MCS_OK)
        rc = mcs_denoise_packed_window(&pk, budget_radius());
    for (uint32_t p = 0; rc == MCS_OK && p < pk.plan.npasses; p++)
        rc = mcs_denoise_ref_pass(&pk, &pk.plan.pass[p], 0, 0, f->width, f->height);
    if (rc == MCS_OK)
        rc = mcs_denoise_ref_store_variance(&pk, 0, 0, f->width, f->height, den, NULL);
    mcs_denoise_packed_fini(&pk);
    if (rc != MCS_OK)
        die("variance passes", rc);
}

/* n* for the next iteration by the mode's rule (uniform: Δ everywhere). */
static void next_budget(enum mode m, const struct mcs_stats *st, const struct mcs_frame *f,
                        uint32_t *nstar)
{
    const size_t npix = (size_t)f->width * f->height;
    if (m == MODE_UNIFORM) {
        for (size_t j = 0; j < npix; j++)
            nstar[j] = DELTA;
        return;
    }
    float *den = xcalloc(NCH * npix, sizeof *den);
    variance_passes(f, den);
    const float *var = f->plane[0][MCS_STAT_M2]; /* transform 0 is λ = 1 */
    mcs_result rc;
    if (m == MODE_ABSOLUTE) {
        rc = mcs_budget_compute(NULL, st->count, var, den, npix, npix, nstar, NULL);
    } else {
        float *mean = xcalloc(NCH * npix, sizeof *mean); /* noisy mean on the variances' scale */
        for (size_t i = 0; i < NCH * npix; i++)
            mean[i] = (float)(f->rgb[i] / f->scale);
        const double eps = MCS_BUDGET_RELATIVE_EPS / (f->scale * f->scale);
        rc = mcs_budget_compute_relative(NULL, st->count, var, den, mean, eps, npix, npix, nstar,
                                         NULL);
        free(mean);
    }
    free(den);
    if (rc != MCS_OK)
        die("budget", rc);
}

/* Render [n_j, n_j + nstar_j) into st. */
static void render_iteration(const struct ctx *c, struct mcs_stats *st, const uint32_t *nstar)
{
    const size_t npix = (size_t)RES * RES;
    uint32_t *first = xcalloc(npix, sizeof *first);
    for (size_t j = 0; j < npix; j++)
        first[j] = (uint32_t)st->count[j];
    const struct render_range range = {.first_px = first, .count_px = nstar};
    const struct render_options o = {.threads = c->threads};
    const mcs_result rc = render_rect(&c->rs.job, 0, 0, RES, RES, &range, &o, st, NULL);
    free(first);
    if (rc != MCS_OK)
        die("render", rc);
}

/* Denoise the frame whole and measure noisy and denoised images against the reference. */
static void measure(const struct ctx *c, enum mode m, const struct mcs_frame *f, struct point *p)
{
    const size_t npix = (size_t)f->width * f->height;
    float *rgb = xcalloc(NCH * npix, sizeof *rgb);
    const enum mcs_variant v = m == MODE_UNIFORM ? MCS_VARIANT_MCL : MCS_VARIANT_ASM_MCL;
    mcs_result rc = mcs_denoise_ref_run(f, v, NULL, rgb, NULL, NULL);
    struct mcs_metrics mn, md;
    if (rc == MCS_OK)
        rc = mcs_metrics_compare(f->rgb, f->width, f->height, c->ref, c->ref_w, c->ref_h, &mn);
    if (rc == MCS_OK)
        rc = mcs_metrics_compare(rgb, f->width, f->height, c->ref, c->ref_w, c->ref_h, &md);
    free(rgb);
    if (rc != MCS_OK)
        die("denoise or metrics", rc);
    p->relmse_noisy = mn.relmse;
    p->relmse_denoised = md.relmse;
}

static void count_range(const struct mcs_stats *st, struct run *r)
{
    r->nmin = UINT64_MAX;
    r->nmax = 0;
    for (size_t j = 0; j < (size_t)RES * RES; j++) {
        r->nmin = st->count[j] < r->nmin ? st->count[j] : r->nmin;
        r->nmax = st->count[j] > r->nmax ? st->count[j] : r->nmax;
    }
}

/* One mode: iterations of Δ mean spp up to max_spp, measured at 32·2^k. */
static void run_mode(const struct ctx *c, enum mode m, struct run *r)
{
    const size_t npix = (size_t)RES * RES;
    struct mcs_stats st;
    struct mcs_frame f;
    mcs_result rc = mcs_stats_init(&st, &c->layout, RES, RES);
    if (rc == MCS_OK)
        rc = mcs_frame_init(&f, &c->layout, RES, RES);
    if (rc != MCS_OK)
        die("accumulators", rc);
    uint32_t *nstar = xcalloc(npix, sizeof *nstar);
    for (size_t j = 0; j < npix; j++)
        nstar[j] = DELTA; /* the uniform first iteration */
    const double t0 = mcs_bench_cpu_s();
    double measuring = 0.0; /* CPU s of the measurements' mean passes, not charged */
    uint32_t next_point = DELTA;
    r->npt = 0;
    for (uint32_t spp = DELTA; spp <= c->max_spp; spp += DELTA) {
        render_iteration(c, &st, nstar);
        rc = mcs_frame_from_stats(&st, mcs_frame_choose_scale(&st), &f);
        if (rc != MCS_OK)
            die("frame", rc);
        if (spp == next_point && r->npt < MAX_POINTS) {
            struct point *p = &r->pt[r->npt++];
            p->spp = spp;
            const double t1 = mcs_bench_cpu_s();
            p->cpu_s = t1 - t0 - measuring;
            measure(c, m, &f, p);
            measuring += mcs_bench_cpu_s() - t1;
            next_point *= 2;
        }
        if (spp + DELTA <= c->max_spp)
            next_budget(m, &st, &f, nstar);
    }
    count_range(&st, r);
    free(nstar);
    mcs_frame_fini(&f);
    mcs_stats_fini(&st);
}

static void print_runs(const struct bench_scene *s, uint32_t seed,
                       const struct run runs[MODE_COUNT])
{
    printf("%s, %dx%d, seed %u, Δ = %d spp per iteration, budget radius %u\n", s->name, RES, RES,
           (unsigned)seed, DELTA, (unsigned)budget_radius());
    printf("  %-18s %6s %12s %12s %9s\n", "mode", "spp", "relMSE noisy", "relMSE dn", "CPU s");
    for (int m = 0; m < MODE_COUNT; m++)
        for (int i = 0; i < runs[m].npt; i++)
            printf("  %-18s %6u %12.4e %12.4e %9.1f\n", mode_name[m], runs[m].pt[i].spp,
                   runs[m].pt[i].relmse_noisy, runs[m].pt[i].relmse_denoised, runs[m].pt[i].cpu_s);
    for (int m = 0; m < MODE_COUNT; m++)
        printf("  %-18s samples per pixel at the end: %llu .. %llu\n", mode_name[m],
               (unsigned long long)runs[m].nmin, (unsigned long long)runs[m].nmax);
    const int last = runs[MODE_ABSOLUTE].npt - 1;
    if (last >= 0 && runs[MODE_RELATIVE].npt == last + 1 && runs[MODE_UNIFORM].npt == last + 1)
        printf("  at %u spp, denoised relMSE ratios: relative/absolute %.3f, absolute/uniform "
               "%.3f, relative/uniform %.3f\n",
               runs[MODE_ABSOLUTE].pt[last].spp,
               runs[MODE_RELATIVE].pt[last].relmse_denoised /
                   runs[MODE_ABSOLUTE].pt[last].relmse_denoised,
               runs[MODE_ABSOLUTE].pt[last].relmse_denoised /
                   runs[MODE_UNIFORM].pt[last].relmse_denoised,
               runs[MODE_RELATIVE].pt[last].relmse_denoised /
                   runs[MODE_UNIFORM].pt[last].relmse_denoised);
    fflush(stdout);
}

/* Load the scene and its reference; 0 when it is SKIPPED (the reason is printed). */
static int scene_setup(const struct bench_scene *s, const char *dir, const char *refdir,
                       struct scene **sc, struct ctx *c)
{
    char path[PATH_LEN], ref[PATH_LEN], err[SCENE_ERR_LEN] = "";
    const int np = snprintf(path, sizeof path, "%s/%s", dir, s->entry);
    const int nr = snprintf(ref, sizeof ref, "%s/%s", refdir, s->ref);
    if (np < 0 || nr < 0 || (size_t)np >= sizeof path || (size_t)nr >= sizeof ref) {
        printf("%s: SKIPPED (path too long)\n", s->name);
        return 0;
    }
    if (access(path, R_OK) != 0 || access(ref, R_OK) != 0) {
        printf("%s: SKIPPED (%s is absent)\n", s->name, access(path, R_OK) ? path : ref);
        return 0;
    }
    if (mcs_exr_read_rgb(ref, NULL, MCS_EXR_RGB_PLANAR, &c->ref, &c->ref_w, &c->ref_h, err) !=
        MCS_OK) {
        printf("%s: SKIPPED (reference %s: %s)\n", s->name, ref, err);
        return 0;
    }
    if (scene_load(path, sc, err) != MCS_OK) {
        printf("%s: SKIPPED (%s)\n", s->name, err);
        free(c->ref);
        return 0;
    }
    mcs_layout_for_variant(MCS_VARIANT_ASM_MCL, MCS_FEATURES_DEFAULT, &c->layout);
    const struct render_params p = {
        .width = RES, .height = RES, .maxdepth = -1, .seed = c->seed, .layout = &c->layout};
    char rerr[MCS_ERR_LEN] = "";
    if (render_setup_init(&c->rs, *sc, &p, rerr) != MCS_OK) {
        printf("%s: SKIPPED (%s)\n", s->name, rerr);
        scene_destroy(sc);
        free(c->ref);
        return 0;
    }
    return 1;
}

static int parse_u32(const char *s, uint32_t lo, uint32_t hi, uint32_t *out)
{
    char *end;
    const long v = strtol(s, &end, 10);
    if (*end || end == s || v < (long)lo || v > (long)hi)
        return 0;
    *out = (uint32_t)v;
    return 1;
}

int main(int argc, char **argv)
{
    struct ctx c = {
        .threads = render_online_cores(), .max_spp = MAX_SPP_DEFAULT, .seed = SEED_DEFAULT};
    if (argc < 2 || (argc > 2 && !parse_u32(argv[2], DELTA, MAX_SPP_LIMIT, &c.max_spp)) ||
        (argc > 3 && !parse_u32(argv[3], 1, RENDER_THREADS_MAX, &c.threads)) ||
        (argc > 4 && !parse_u32(argv[4], 0, INT32_MAX, &c.seed))) {
        fprintf(stderr, "usage: %s REFDIR [max_spp %d..%d [threads [seed]]]\n", argv[0], DELTA,
                MAX_SPP_LIMIT);
        return 2;
    }
    const char *shared = getenv("MCSTAT_SHARED_DIR");
    char shared_scenes[PATH_LEN];
    snprintf(shared_scenes, sizeof shared_scenes, "%s/scenes",
             shared && *shared ? shared : "../shared");
    for (size_t i = 0; i < sizeof scenes / sizeof scenes[0]; i++) {
        const struct bench_scene *s = &scenes[i];
        const char *dir = strcmp(s->where, "repo") == 0 ? "tests/scenes" : shared_scenes;
        struct scene *sc = NULL;
        if (!scene_setup(s, dir, argv[1], &sc, &c))
            continue;
        struct run runs[MODE_COUNT];
        for (int m = 0; m < MODE_COUNT; m++)
            run_mode(&c, (enum mode)m, &runs[m]);
        print_runs(s, c.seed, runs);
        render_setup_fini(&c.rs);
        scene_destroy(&sc);
        free(c.ref);
    }
    return 0;
}
