/*
 * bench_allocation: the adaptive loop of ALGORITHM.md §7 under several allocation rules (the
 * paper's absolute one of §7.2, the relative one of mcs_budget_compute_relative and variants of
 * it: its ε, where σ comes from, the minimum of new samples, the uniform start, the effective
 * number of neighbours the denoiser averages) against uniform sampling, on the same sample
 * streams, offline and in one process.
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
 * Usage (from the repository root):
 *   bench_allocation REFDIR [max_spp [threads [seed [MODES [SCENES]]]]]
 * REFDIR holds the references made by `mcstat reference` at RES² (names in `scenes` below).
 * MCSTAT_BUDGET_RADIUS=R runs the budget's pass U over the window of radius R (the daemon's
 * budget_radius, mcs_denoise_packed_window); unset: the image's radius.
 * MODES: comma-separated keys of `modes` below (default uniform,absolute,relative); SCENES:
 * comma-separated scene keys (default all). Ratios are printed against the first mode.
 *
 * The effective number of neighbours k_j (modes "...-k"): the mean pass averages
 * x̃_j = Σ_i w_ji μ_i / Σ_i w_ji, whose variance for independent pixels of equal variance v is
 * v·Σw²/(Σw)² = v/k_j. The pass exposes no weight sums, so k_j is probed: the whole pipeline's
 * tests run (passes U, L, the discriminators), then the mean pass once more with its
 * accumulated planes replaced by independent ±1 values z (one per pixel and channel, a plane
 * the mean pass does not read otherwise): E[x̃²] = Σw²/(Σw)² = 1/k_j, estimated from the three
 * channels and smoothed over 3×3 pixels. It costs the full denoise (every pass but with the
 * probe instead of μ) per iteration instead of pass U alone.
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

#define MAX_MODES      16
#define MODES_DEFAULT  "uniform,absolute,relative"
#define PROBE_SMOOTH_R 1 /* the k_j probe's box radius, pixels (3×3) */

enum rule { RULE_UNIFORM, RULE_ABSOLUTE, RULE_RELATIVE };
enum sigma_src { SRC_MAX, SRC_NOISY, SRC_DENOISED }; /* max(σ̂², σ̃²), σ̂² alone, σ̃² alone */

/* One allocation rule under test. */
struct mode {
    const char *key;
    enum rule rule;
    double eps;        /* relative: ε of relMSE, radiance² */
    enum sigma_src src;
    uint32_t min_new;  /* new samples every pixel gets at least */
    uint32_t start;    /* spp of the uniform first iteration (≤ DELTA) */
    int per_k;         /* relative: σ_j² divided by the effective neighbours k_j */
    double power;      /* the allocation follows σ_j^power (1: Neyman) */
    int doubling;      /* 1: each iteration doubles the mean spp (32, 64, 128, ...) */
    int oracle_mu;     /* relative: μ_j from the reference instead of the noisy mean (a bound
                          on what a better μ could give, not a rule a job can run) */
};

#define EPS MCS_BUDGET_RELATIVE_EPS
#define MN  MCS_BUDGET_DEFAULT_MIN_NEW
static const struct mode modes[] = {
    {"uniform", RULE_UNIFORM, EPS, SRC_MAX, MN, DELTA, 0, 1.0, 0, 0},
    {"absolute", RULE_ABSOLUTE, EPS, SRC_MAX, MN, DELTA, 0, 1.0, 0, 0},
    {"relative", RULE_RELATIVE, EPS, SRC_MAX, MN, DELTA, 0, 1.0, 0, 0},
    {"rel-eps1e-4", RULE_RELATIVE, 1e-4, SRC_MAX, MN, DELTA, 0, 1.0, 0, 0},
    {"rel-eps1e-3", RULE_RELATIVE, 1e-3, SRC_MAX, MN, DELTA, 0, 1.0, 0, 0},
    {"rel-eps1e-1", RULE_RELATIVE, 1e-1, SRC_MAX, MN, DELTA, 0, 1.0, 0, 0},
    {"rel-eps3e-1", RULE_RELATIVE, 3e-1, SRC_MAX, MN, DELTA, 0, 1.0, 0, 0},
    {"rel-eps1", RULE_RELATIVE, 1.0, SRC_MAX, MN, DELTA, 0, 1.0, 0, 0},
    {"rel-noisy", RULE_RELATIVE, EPS, SRC_NOISY, MN, DELTA, 0, 1.0, 0, 0},
    {"rel-denoised", RULE_RELATIVE, EPS, SRC_DENOISED, MN, DELTA, 0, 1.0, 0, 0},
    {"rel-min1", RULE_RELATIVE, EPS, SRC_MAX, 1, DELTA, 0, 1.0, 0, 0},
    {"rel-min2", RULE_RELATIVE, EPS, SRC_MAX, 2, DELTA, 0, 1.0, 0, 0},
    {"rel-start8", RULE_RELATIVE, EPS, SRC_MAX, MN, 8, 0, 1.0, 0, 0},
    {"rel-start16", RULE_RELATIVE, EPS, SRC_MAX, MN, 16, 0, 1.0, 0, 0},
    {"rel-k", RULE_RELATIVE, EPS, SRC_MAX, MN, DELTA, 1, 1.0, 0, 0},
    {"rel-k-min1", RULE_RELATIVE, EPS, SRC_MAX, 1, DELTA, 1, 1.0, 0, 0},
    {"rel-k-start8", RULE_RELATIVE, EPS, SRC_MAX, MN, 8, 1, 1.0, 0, 0},
    {"rel-p0.75", RULE_RELATIVE, EPS, SRC_MAX, MN, DELTA, 0, 0.75, 0, 0},
    {"rel-p1.5", RULE_RELATIVE, EPS, SRC_MAX, MN, DELTA, 0, 1.5, 0, 0},
    {"rel-double", RULE_RELATIVE, EPS, SRC_MAX, MN, DELTA, 0, 1.0, 1, 0},
    {"rel-double-min1", RULE_RELATIVE, EPS, SRC_MAX, 1, DELTA, 0, 1.0, 1, 0},
    {"rel-double-eps1e-1", RULE_RELATIVE, 1e-1, SRC_MAX, MN, DELTA, 0, 1.0, 1, 0},
    {"uniform-double", RULE_UNIFORM, EPS, SRC_MAX, MN, DELTA, 0, 1.0, 1, 0},
    {"rel-oracle-mu", RULE_RELATIVE, EPS, SRC_MAX, MN, DELTA, 0, 1.0, 0, 1},
};
#define NMODES (sizeof modes / sizeof modes[0])

struct bench_scene {
    const char *key;   /* command-line name */
    const char *name;  /* printed */
    const char *where; /* "repo" (tests/scenes) or "shared" (SHARED/scenes) */
    const char *entry; /* scene file under that directory */
    const char *ref;   /* reference file under REFDIR */
};

static const struct bench_scene scenes[] = {
    {"repo-cornell", "cornell-box (repo)", "repo", "cornell-box/scene.pbrt", "tests-cornell-box-128-4096.exr"},
    {"caustic", "caustic (repo)", "repo", "caustic/scene.pbrt", "tests-caustic-128-4096.exr"},
    {"cornell-box", "cornell-box", "shared", "cornell-box/scene.pbrt", "cornell-box-128-8192.exr"},
    {"veach-mis", "veach-mis", "shared", "veach-mis/scene.pbrt", "veach-mis-128-8192.exr"},
    {"veach-bidir", "veach-bidir", "shared", "veach-bidir/scene.pbrt", "veach-bidir-128-8192.exr"},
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

/* A ±1 value per (iteration, pixel, channel): splitmix64's finaliser of the three. */
static float probe_sign(uint64_t salt, size_t i)
{
    uint64_t z = salt * UINT64_C(0x9E3779B97F4A7C15) + i;
    z = (z ^ (z >> 30)) * UINT64_C(0xBF58476D1CE4E5B9);
    z = (z ^ (z >> 27)) * UINT64_C(0x94D049BB133111EB);
    z ^= z >> 31;
    return (z & 1u) ? 1.0f : -1.0f;
}

/* 1 when the mean pass reads plane p of an RGB triple at q (q, q + 1, q + 2). */
static int mean_pass_reads(const struct mcs_denoise_pass *m, int32_t q)
{
    for (uint32_t k = 0; k < m->ntests; k++) {
        const int32_t r[] = {m->value[k], m->thresh[k], m->cap[k]};
        for (size_t i = 0; i < sizeof r / sizeof r[0]; i++)
            if (r[i] >= 0 && q + 2 >= r[i] && q <= r[i] + 2)
                return 1;
        if (m->jb[k] >= q && m->jb[k] <= q + 2)
            return 1;
    }
    return m->factor >= q && m->factor <= q + 2;
}

/* The plane of the probe: the λ = 1 s² triple, which only the variance passes read. */
static int32_t probe_plane(const struct mcs_denoise_plan *pl)
{
    const struct mcs_denoise_pass *m = &pl->pass[pl->npasses - 1];
    const int32_t q = pl->plane[MCS_DENOISE_P_VAR1][0];
    if (m->kind != MCS_DENOISE_PASS_MEAN || q < 0 || mean_pass_reads(m, q))
        die("k probe (no free plane)", MCS_ERR_UNSUPPORTED);
    return q;
}

/* inv_k[j] = 1/k_j = Σw²/(Σw)² of the mean pass at pixel j (see the header), 3×3-smoothed. */
static void probe_inv_k(const struct mcs_frame *f, uint64_t salt, double *inv_k)
{
    const uint32_t w = f->width, h = f->height;
    struct mcs_denoise_packed pk;
    mcs_result rc = mcs_denoise_pack(f, MCS_VARIANT_ASM_MCL, NULL, &pk);
    if (rc != MCS_OK)
        die("k probe pack", rc);
    for (uint32_t p = 0; rc == MCS_OK && p + 1 < pk.plan.npasses; p++)
        rc = mcs_denoise_ref_pass(&pk, &pk.plan.pass[p], 0, 0, w, h);
    const int32_t q = probe_plane(&pk.plan);
    for (uint32_t c = 0; c < NCH; c++) {
        float *pl = mcs_denoise_plane(&pk, q + (int32_t)c);
        for (uint32_t y = 0; y < h; y++)
            for (uint32_t x = 0; x < w; x++)
                pl[mcs_denoise_index(&pk.geom, (int32_t)x, (int32_t)y)] =
                    probe_sign(salt, ((size_t)c * h + y) * w + x);
        mcs_denoise_pad_fill(&pk, q + (int32_t)c, 0, 0, w, h);
    }
    struct mcs_denoise_pass m = pk.plan.pass[pk.plan.npasses - 1];
    for (uint32_t a = 0; a < m.naccum; a++)
        m.accum_src[a] = q + (int32_t)(a % NCH);
    if (rc == MCS_OK)
        rc = mcs_denoise_ref_pass(&pk, &m, 0, 0, w, h);
    if (rc != MCS_OK)
        die("k probe passes", rc);
    const int32_t out = pk.plan.plane[MCS_DENOISE_P_OUT][0];
    double *raw = xcalloc((size_t)w * h, sizeof *raw);
    for (uint32_t y = 0; y < h; y++)
        for (uint32_t x = 0; x < w; x++) {
            double sum = 0.0;
            for (uint32_t c = 0; c < NCH; c++) {
                const double v = mcs_denoise_plane(&pk, out + (int32_t)c)[mcs_denoise_index(
                    &pk.geom, (int32_t)x, (int32_t)y)];
                sum += v * v;
            }
            raw[(size_t)y * w + x] = sum / NCH;
        }
    mcs_denoise_packed_fini(&pk);
    for (int32_t y = 0; y < (int32_t)h; y++)
        for (int32_t x = 0; x < (int32_t)w; x++) {
            double sum = 0.0;
            int cnt = 0;
            for (int32_t dy = -PROBE_SMOOTH_R; dy <= PROBE_SMOOTH_R; dy++)
                for (int32_t dx = -PROBE_SMOOTH_R; dx <= PROBE_SMOOTH_R; dx++) {
                    const int32_t xx = x + dx, yy = y + dy;
                    if (xx >= 0 && yy >= 0 && xx < (int32_t)w && yy < (int32_t)h) {
                        sum += raw[(size_t)yy * w + xx];
                        cnt++;
                    }
                }
            inv_k[(size_t)y * w + x] = sum / cnt;
        }
    free(raw);
}

/* n* for the next iteration (spp new samples per pixel on average) by the mode's rule. */
static void next_budget(const struct ctx *c, const struct mode *md, const struct mcs_stats *st,
                        const struct mcs_frame *f, uint32_t spp, uint64_t salt, uint32_t *nstar)
{
    const size_t npix = (size_t)f->width * f->height;
    if (md->rule == RULE_UNIFORM) {
        for (size_t j = 0; j < npix; j++)
            nstar[j] = spp;
        return;
    }
    float *den = xcalloc(NCH * npix, sizeof *den);
    variance_passes(f, den);
    const float *var = f->plane[0][MCS_STAT_M2]; /* transform 0 is λ = 1 */
    const float *a = md->src == SRC_DENOISED ? den : var;
    const float *b = md->src == SRC_MAX ? den : NULL;
    double *sigma = xcalloc(npix, sizeof *sigma);
    mcs_result rc;
    if (md->rule == RULE_ABSOLUTE) {
        rc = mcs_budget_sigma(a, b, npix, npix, sigma, NULL);
    } else {
        float *mean = xcalloc(NCH * npix, sizeof *mean); /* noisy mean on the variances' scale */
        const float *mu = md->oracle_mu ? c->ref : f->rgb;
        for (size_t i = 0; i < NCH * npix; i++)
            mean[i] = (float)(mu[i] / f->scale);
        rc = mcs_budget_sigma_relative(a, b, mean, md->eps / (f->scale * f->scale), npix, npix,
                                       sigma, NULL);
        free(mean);
    }
    if (rc == MCS_OK && md->per_k) {
        double *inv_k = xcalloc(npix, sizeof *inv_k);
        probe_inv_k(f, salt, inv_k);
        for (size_t j = 0; j < npix; j++)
            sigma[j] *= sqrt(inv_k[j]);
        free(inv_k);
    }
    if (rc == MCS_OK && md->power != 1.0)
        for (size_t j = 0; j < npix; j++)
            sigma[j] = pow(sigma[j], md->power);
    const struct mcs_budget_params bp = {spp, MCS_BUDGET_DEFAULT_STEPS, md->min_new};
    if (rc == MCS_OK)
        rc = mcs_budget_allocate(&bp, st->count, sigma, npix, nstar, NULL);
    free(sigma);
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
static void measure(const struct ctx *c, const struct mode *mode, const struct mcs_frame *f,
                    struct point *p)
{
    const size_t npix = (size_t)f->width * f->height;
    float *rgb = xcalloc(NCH * npix, sizeof *rgb);
    const enum mcs_variant v =
        mode->rule == RULE_UNIFORM ? MCS_VARIANT_MCL : MCS_VARIANT_ASM_MCL;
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

/* Mean spp after the iteration that follows one ending at spp. */
static uint32_t next_spp(const struct mode *md, uint32_t spp)
{
    return md->doubling && spp >= DELTA ? 2 * spp : (spp / DELTA + 1) * DELTA;
}

/* One mode: a uniform start, then iterations to the next multiples of Δ mean spp up to
 * max_spp, measured at 32·2^k. */
static void run_mode(const struct ctx *c, const struct mode *md, struct run *r)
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
        nstar[j] = md->start; /* the uniform first iteration */
    const double t0 = mcs_bench_cpu_s();
    double measuring = 0.0; /* CPU s of the measurements' mean passes, not charged */
    uint32_t next_point = DELTA;
    r->npt = 0;
    for (uint32_t spp = md->start; spp <= c->max_spp; spp = next_spp(md, spp)) {
        render_iteration(c, &st, nstar);
        rc = mcs_frame_from_stats(&st, mcs_frame_choose_scale(&st), &f);
        if (rc != MCS_OK)
            die("frame", rc);
        if (spp == next_point && r->npt < MAX_POINTS) {
            struct point *p = &r->pt[r->npt++];
            p->spp = spp;
            const double t1 = mcs_bench_cpu_s();
            p->cpu_s = t1 - t0 - measuring;
            measure(c, md, &f, p);
            measuring += mcs_bench_cpu_s() - t1;
            next_point *= 2;
        }
        const uint32_t next = next_spp(md, spp);
        if (next <= c->max_spp)
            next_budget(c, md, &st, &f, next - spp, (uint64_t)c->seed << 32 | spp, nstar);
    }
    count_range(&st, r);
    free(nstar);
    mcs_frame_fini(&f);
    mcs_stats_fini(&st);
}

static void print_runs(const struct bench_scene *s, uint32_t seed, const struct mode *const *md,
                       size_t nmd, const struct run *runs)
{
    printf("%s, %dx%d, seed %u, Δ = %d spp per iteration, budget radius %u\n", s->name, RES, RES,
           (unsigned)seed, DELTA, (unsigned)budget_radius());
    printf("  %-18s %6s %12s %12s %9s %10s\n", "mode", "spp", "relMSE noisy", "relMSE dn",
           "CPU s", "dn/first");
    for (size_t m = 0; m < nmd; m++)
        for (int i = 0; i < runs[m].npt; i++)
            printf("  %-18s %6u %12.4e %12.4e %9.1f %10.3f\n", md[m]->key, runs[m].pt[i].spp,
                   runs[m].pt[i].relmse_noisy, runs[m].pt[i].relmse_denoised, runs[m].pt[i].cpu_s,
                   i < runs[0].npt ? runs[m].pt[i].relmse_denoised / runs[0].pt[i].relmse_denoised
                                   : NAN);
    for (size_t m = 0; m < nmd; m++)
        printf("  %-18s samples per pixel at the end: %llu .. %llu\n", md[m]->key,
               (unsigned long long)runs[m].nmin, (unsigned long long)runs[m].nmax);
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

/* The modes named in the comma-separated list; 0 (and a message) for an unknown key. */
static size_t parse_modes(const char *list, const struct mode **out)
{
    size_t n = 0;
    const char *p = list;
    while (*p) {
        const size_t len = strcspn(p, ",");
        size_t i = 0;
        while (i < NMODES && !(strlen(modes[i].key) == len && strncmp(modes[i].key, p, len) == 0))
            i++;
        if (i == NMODES || n == MAX_MODES) {
            fprintf(stderr, "bench_allocation: mode %.*s: unknown or too many (at most %d)\n",
                    (int)len, p, MAX_MODES);
            return 0;
        }
        out[n++] = &modes[i];
        p += len + (p[len] == ',');
    }
    return n;
}

/* 1 when key is in the comma-separated list (NULL: every scene). */
static int listed(const char *list, const char *key)
{
    const size_t len = strlen(key);
    for (const char *p = list; p && *p;) {
        const size_t l = strcspn(p, ",");
        if (l == len && strncmp(p, key, len) == 0)
            return 1;
        p += l + (p[l] == ',');
    }
    return !list;
}

int main(int argc, char **argv)
{
    struct ctx c = {
        .threads = render_online_cores(), .max_spp = MAX_SPP_DEFAULT, .seed = SEED_DEFAULT};
    const struct mode *md[MAX_MODES];
    const size_t nmd = parse_modes(argc > 5 ? argv[5] : MODES_DEFAULT, md);
    if (argc < 2 || (argc > 2 && !parse_u32(argv[2], DELTA, MAX_SPP_LIMIT, &c.max_spp)) ||
        (argc > 3 && !parse_u32(argv[3], 1, RENDER_THREADS_MAX, &c.threads)) ||
        (argc > 4 && !parse_u32(argv[4], 0, INT32_MAX, &c.seed)) || nmd == 0) {
        fprintf(stderr, "usage: %s REFDIR [max_spp %d..%d [threads [seed [MODES [SCENES]]]]]\n",
                argv[0], DELTA, MAX_SPP_LIMIT);
        fprintf(stderr, "MODES (comma-separated):");
        for (size_t i = 0; i < NMODES; i++)
            fprintf(stderr, " %s", modes[i].key);
        fprintf(stderr, "\nSCENES (comma-separated):");
        for (size_t i = 0; i < sizeof scenes / sizeof scenes[0]; i++)
            fprintf(stderr, " %s", scenes[i].key);
        fprintf(stderr, "\n");
        return 2;
    }
    const char *only = argc > 6 ? argv[6] : NULL;
    const char *shared = getenv("MCSTAT_SHARED_DIR");
    char shared_scenes[PATH_LEN];
    snprintf(shared_scenes, sizeof shared_scenes, "%s/scenes",
             shared && *shared ? shared : "../shared");
    for (size_t i = 0; i < sizeof scenes / sizeof scenes[0]; i++) {
        const struct bench_scene *s = &scenes[i];
        if (!listed(only, s->key))
            continue;
        const char *dir = strcmp(s->where, "repo") == 0 ? "tests/scenes" : shared_scenes;
        struct scene *sc = NULL;
        if (!scene_setup(s, dir, argv[1], &sc, &c))
            continue;
        struct run runs[MAX_MODES];
        for (size_t m = 0; m < nmd; m++)
            run_mode(&c, md[m], &runs[m]);
        print_runs(s, c.seed, md, nmd, runs);
        render_setup_fini(&c.rs);
        scene_destroy(&sc);
        free(c.ref);
    }
    return 0;
}
