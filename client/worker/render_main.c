/*
 * mcstat-render: render a pbrt-v3 scene into a statistics EXR (DESIGN.md "Statistics EXR").
 *
 * `mcstat render ...` runs this executable git-style. Flow: parse options, load the scene,
 * build the job (Embree scene, lights, camera), render every pixel's samples [first,
 * first + spp) on a thread pool, finalize (mcs_frame_from_stats with the frame's mean-luminance
 * scale) and write the EXR atomically: mcs_exr writes a temporary file beside the output and
 * renames it over the output only when complete, so a crash never leaves a half-written file
 * under the output name.
 *
 * `--describe SCENE [--json]` loads the scene only and prints its film, maxdepth, film scale,
 * integrator and content hash (render_describe.h), for `mcstat submit`.
 *
 * Everything that can be refused is refused before the render: options (getopt_long, the
 * style of every mcstat command), the output path (mcs_outfile_precheck: its directory exists
 * and is writable, it is not the scene), the film size against the EXR writer's limit.
 *
 * Exit status: 0 success, 1 failure (scene, render, write), 2 bad usage.
 */
#include <errno.h>
#include <getopt.h>
#include <inttypes.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "mcs_exr.h"
#include "mcs_exr_schema.h"
#include "mcs_frame.h"
#include "mcs_layout.h"
#include "mcs_log.h"
#include "mcs_opt.h"
#include "mcs_outfile.h"
#include "mcs_stats.h"
#include "render.h"
#include "render_describe.h"
#include "scene.h"

#define RENDER_MAIN_DEFAULT_SPP    16                      /* samples per pixel */
#define RENDER_MAIN_DEFAULT_SEED   1                       /* job seed */
#define RENDER_MAIN_DEFAULT_LAYOUT "mcl"                   /* variant whose layout is rendered */
#define RENDER_MAIN_MAX_RES        MCS_EXR_DEFAULT_MAX_DIM /* pixels per side: the EXR writer's */
#define RENDER_MAIN_MAX_DEPTH      100000                  /* bounces accepted by --maxdepth */
#define RENDER_MAIN_PROG           "mcstat-render"
#define RENDER_MAIN_EXIT_OK        0
#define RENDER_MAIN_EXIT_FAIL      1
#define RENDER_MAIN_EXIT_USAGE     2
#define RENDER_MAIN_BAR_WIDTH      40  /* characters of the terminal progress bar */
#define RENDER_MAIN_TTY_PERIOD_S   0.1 /* seconds between terminal bar updates */
#define RENDER_MAIN_LINE_STEP      10  /* percent between plain progress lines */
#define RENDER_MAIN_PERCENT        100
#define RENDER_MAIN_MEGA           1e6
#define RENDER_MAIN_NS             1e-9 /* seconds per nanosecond */

struct render_main_opts {
    const char *scene_path;
    const char *out_path;
    uint32_t spp, first;
    uint32_t width, height; /* 0: the scene's */
    const char *layout;
    uint32_t threads; /* 0: online cores */
    uint64_t seed;
    int32_t maxdepth; /* < 0: the scene's */
    uint32_t tile;
    enum lights_select select;
    bool quiet;
    bool describe, json; /* --describe [--json]: print the scene summary, render nothing */
};

static void render_main_usage(FILE *f)
{
    fprintf(f,
            "usage: mcstat render SCENE.pbrt -o OUT.exr [options]\n"
            "       mcstat-render --describe SCENE.pbrt [--json]\n"
            "\n"
            "Render a pbrt-v3 scene into a statistics EXR (the input of `mcstat denoise`).\n"
            "\n"
            "options:\n"
            "  -o, --output PATH   statistics EXR to write (required; written atomically; its\n"
            "                      directory must exist and it must not be the scene)\n"
            "  --spp N             samples per pixel (default %d)\n"
            "  --first K           first sample index of every pixel (default 0): renders\n"
            "                      samples [K, K + N), e.g. to continue an earlier render\n"
            "  --res WxH           film size in pixels, at most %d per side (default: the\n"
            "                      scene's Film); the fov stays on the shorter image axis\n"
            "  --layout NAME       statistics layout of a variant (default %s): noisy, moon,\n"
            "                      statmc, m, mc, mcl, asm+m, asm+mc, asm+mcl, asn+mcl, mt1..mt5\n"
            "  --threads T         render threads (default: the online cores, here %u)\n"
            "  --seed S            job seed of the random streams (default %d)\n"
            "  --maxdepth D        path bounces (default: the scene's Integrator maxdepth,\n"
            "                      else %d)\n"
            "  --tile N            tile side in pixels (default %d)\n"
            "  --light-select S    light selection: power (default) or uniform\n"
            "  --describe          load the scene only and print its film size, maxdepth, film\n"
            "                      scale, integrator and content hash (no render, no -o)\n"
            "  --json              with --describe: one JSON object\n"
            "  --log-level L       error, warn, info (default), debug\n"
            "  -q, --quiet         no progress output\n"
            "  -V, --version       print the version\n"
            "  -h, --help          this text\n"
            "\n"
            "exit status: 0 success, 1 failure (scene, render, output), 2 bad usage\n",
            RENDER_MAIN_DEFAULT_SPP, RENDER_MAIN_MAX_RES, RENDER_MAIN_DEFAULT_LAYOUT,
            (unsigned)render_online_cores(), RENDER_MAIN_DEFAULT_SEED, SCENE_DEFAULT_MAXDEPTH,
            RENDER_TILE_DEFAULT);
}

/* Parse a decimal unsigned integer in [lo, hi]; false (with a message) otherwise. */
static bool render_main_uint(const char *opt, const char *s, uint64_t lo, uint64_t hi,
                             uint64_t *out)
{
    char *end = NULL;
    errno = 0;
    if (!s || !*s || *s == '-' || *s == '+') {
        mcs_log_error("%s: expected a number, got '%s'", opt, s ? s : "");
        return false;
    }
    unsigned long long v = strtoull(s, &end, 10);
    if (errno != 0 || *end != '\0' || v < lo || v > hi) {
        mcs_log_error("%s: '%s' is not an integer in [%" PRIu64 ", %" PRIu64 "]", opt, s, lo, hi);
        return false;
    }
    *out = v;
    return true;
}

static bool render_main_res(const char *s, uint32_t *w, uint32_t *h)
{
    const char *x = s ? strchr(s, 'x') : NULL;
    if (!x || x == s) {
        mcs_log_error("--res: expected WxH (e.g. 512x512), got '%s'", s ? s : "");
        return false;
    }
    char wbuf[32];
    size_t n = (size_t)(x - s);
    if (n >= sizeof wbuf) {
        mcs_log_error("--res: '%s' is too long", s);
        return false;
    }
    memcpy(wbuf, s, n);
    wbuf[n] = '\0';
    uint64_t a, b;
    if (!render_main_uint("--res", wbuf, 1, RENDER_MAIN_MAX_RES, &a) ||
        !render_main_uint("--res", x + 1, 1, RENDER_MAIN_MAX_RES, &b))
        return false;
    *w = (uint32_t)a;
    *h = (uint32_t)b;
    return true;
}

enum {
    RENDER_OPT_SPP = 256, /* long options without a short form */
    RENDER_OPT_FIRST,
    RENDER_OPT_RES,
    RENDER_OPT_LAYOUT,
    RENDER_OPT_THREADS,
    RENDER_OPT_SEED,
    RENDER_OPT_MAXDEPTH,
    RENDER_OPT_TILE,
    RENDER_OPT_LIGHT_SELECT,
    RENDER_OPT_DESCRIBE,
    RENDER_OPT_JSON,
    RENDER_OPT_LOG_LEVEL,
};

static const struct option render_main_longopts[] = {
    {"output", required_argument, NULL, 'o'},
    {"spp", required_argument, NULL, RENDER_OPT_SPP},
    {"first", required_argument, NULL, RENDER_OPT_FIRST},
    {"res", required_argument, NULL, RENDER_OPT_RES},
    {"layout", required_argument, NULL, RENDER_OPT_LAYOUT},
    {"threads", required_argument, NULL, RENDER_OPT_THREADS},
    {"seed", required_argument, NULL, RENDER_OPT_SEED},
    {"maxdepth", required_argument, NULL, RENDER_OPT_MAXDEPTH},
    {"tile", required_argument, NULL, RENDER_OPT_TILE},
    {"light-select", required_argument, NULL, RENDER_OPT_LIGHT_SELECT},
    {"describe", no_argument, NULL, RENDER_OPT_DESCRIBE},
    {"json", no_argument, NULL, RENDER_OPT_JSON},
    {"log-level", required_argument, NULL, RENDER_OPT_LOG_LEVEL},
    {"quiet", no_argument, NULL, 'q'},
    {"version", no_argument, NULL, 'V'},
    {"help", no_argument, NULL, 'h'},
    {NULL, 0, NULL, 0}};

/* getopt_long's '?' (unknown option) or ':' (missing value), named as the user wrote it. */
static bool render_main_light_select(const char *v, enum lights_select *out)
{
    if (!strcmp(v, "power"))
        *out = LIGHTS_SELECT_POWER;
    else if (!strcmp(v, "uniform"))
        *out = LIGHTS_SELECT_UNIFORM;
    else {
        mcs_log_error("--light-select: expected power or uniform, got '%s'", v);
        return false;
    }
    return true;
}

static bool render_main_log_level(const char *v)
{
    int lvl = mcs_log_level_parse(v);
    if (lvl < 0) {
        mcs_log_error("--log-level: expected error, warn, info or debug, got '%s'", v);
        return false;
    }
    mcs_log_set_level((enum mcs_log_level)lvl);
    return true;
}

/* One option with its value; false (with a message) when the value is bad. */
static bool render_main_option(struct render_main_opts *o, int ch, const char *v)
{
    uint64_t n = 0;
    bool ok = true;
    switch (ch) {
    case 'o':
        o->out_path = v;
        break;
    case 'q':
        o->quiet = true;
        break;
    case RENDER_OPT_SPP:
        ok = render_main_uint("--spp", v, 1, UINT32_MAX, &n);
        o->spp = (uint32_t)n;
        break;
    case RENDER_OPT_FIRST:
        ok = render_main_uint("--first", v, 0, UINT32_MAX - 1, &n);
        o->first = (uint32_t)n;
        break;
    case RENDER_OPT_RES:
        ok = render_main_res(v, &o->width, &o->height);
        break;
    case RENDER_OPT_LAYOUT:
        o->layout = v;
        break;
    case RENDER_OPT_THREADS:
        ok = render_main_uint("--threads", v, 1, RENDER_THREADS_MAX, &n);
        o->threads = (uint32_t)n;
        break;
    case RENDER_OPT_SEED:
        ok = render_main_uint("--seed", v, 0, UINT64_MAX, &n);
        o->seed = n;
        break;
    case RENDER_OPT_MAXDEPTH:
        ok = render_main_uint("--maxdepth", v, 0, RENDER_MAIN_MAX_DEPTH, &n);
        o->maxdepth = (int32_t)n;
        break;
    case RENDER_OPT_TILE:
        ok = render_main_uint("--tile", v, 1, RENDER_TILE_MAX, &n);
        o->tile = (uint32_t)n;
        break;
    case RENDER_OPT_LIGHT_SELECT:
        ok = render_main_light_select(v, &o->select);
        break;
    case RENDER_OPT_DESCRIBE:
        o->describe = true;
        break;
    case RENDER_OPT_JSON:
        o->json = true;
        break;
    case RENDER_OPT_LOG_LEVEL:
        ok = render_main_log_level(v);
        break;
    default:
        ok = false;
        break;
    }
    return ok;
}

/* Returns -1 to go on, else the exit status. */
static int render_main_parse(struct render_main_opts *o, int argc, char **argv)
{
    *o = (struct render_main_opts){.spp = RENDER_MAIN_DEFAULT_SPP,
                                   .layout = RENDER_MAIN_DEFAULT_LAYOUT,
                                   .seed = RENDER_MAIN_DEFAULT_SEED,
                                   .maxdepth = -1};
    opterr = 0; /* the messages are ours: program name, the word as written */
    for (;;) {
        int ch = getopt_long(argc, argv, ":o:qVh", render_main_longopts, NULL);
        if (ch == -1)
            break;
        if (ch == '?' || ch == ':') {
            mcs_opt_report_error(ch, argv, render_main_longopts, "--help");
            return RENDER_MAIN_EXIT_USAGE;
        }
        if (ch == 'h') {
            render_main_usage(stdout);
            return RENDER_MAIN_EXIT_OK;
        }
        if (ch == 'V') {
            printf("%s %s\n", RENDER_MAIN_PROG, MCSTAT_VERSION);
            return RENDER_MAIN_EXIT_OK;
        }
        if (!render_main_option(o, ch, optarg))
            return RENDER_MAIN_EXIT_USAGE;
    }
    if (optind < argc)
        o->scene_path = argv[optind++];
    if (optind < argc) {
        mcs_log_error("unexpected argument '%s' (one scene per run)", argv[optind]);
        return RENDER_MAIN_EXIT_USAGE;
    }
    if (o->json && !o->describe) {
        mcs_log_error("--json goes with --describe (see --help)");
        return RENDER_MAIN_EXIT_USAGE;
    }
    if (!o->scene_path || (!o->out_path && !o->describe)) {
        mcs_log_error("%s (see --help)",
                      !o->scene_path ? "no scene given" : "no output given (-o)");
        return RENDER_MAIN_EXIT_USAGE;
    }
    if ((uint64_t)o->first + o->spp > UINT32_MAX) {
        mcs_log_error("--first + --spp exceeds the 32-bit sample index");
        return RENDER_MAIN_EXIT_USAGE;
    }
    return -1;
}

/* ---- progress ------------------------------------------------------------------------------ */

struct render_main_progress {
    bool tty, quiet;
    double start, last; /* seconds */
    int last_step;      /* last plain-line percentage printed */
};

static double render_main_seconds(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + (double)ts.tv_nsec * RENDER_MAIN_NS;
}

static void render_main_progress_cb(void *user, uint64_t done, uint64_t total)
{
    struct render_main_progress *pr = user;
    if (pr->quiet || total == 0)
        return;
    double now = render_main_seconds();
    int pct = (int)(RENDER_MAIN_PERCENT * done / total);
    if (pr->tty) {
        if (done != total && now - pr->last < RENDER_MAIN_TTY_PERIOD_S)
            return;
        pr->last = now;
        char bar[RENDER_MAIN_BAR_WIDTH + 1];
        int fill = (int)(RENDER_MAIN_BAR_WIDTH * done / total);
        for (int i = 0; i < RENDER_MAIN_BAR_WIDTH; i++)
            bar[i] = i < fill ? '#' : '.';
        bar[RENDER_MAIN_BAR_WIDTH] = '\0';
        fprintf(stderr, "\r[%s] %3d%%  %" PRIu64 "/%" PRIu64 " tiles  %.1f s", bar, pct, done,
                total, now - pr->start);
        if (done == total)
            fputc('\n', stderr);
    } else if (pct >= pr->last_step + RENDER_MAIN_LINE_STEP || done == total) {
        pr->last_step = pct - pct % RENDER_MAIN_LINE_STEP;
        fprintf(stderr, "mcstat-render: %d%% (%" PRIu64 "/%" PRIu64 " tiles, %.1f s)\n", pct, done,
                total, now - pr->start);
    }
    fflush(stderr);
}

/* ---- output -------------------------------------------------------------------------------- */

/* mcs_exr writes "<path>.tmp" and renames it over the output when complete (lib/mcs_exr.h). */
static int render_main_write(const struct render_main_opts *o, const struct mcs_stats *st)
{
    struct mcs_frame f;
    mcs_result r = mcs_frame_init(&f, &st->layout, st->width, st->height);
    if (r != MCS_OK) {
        mcs_log_error("allocating the frame: %s", mcs_strerror(r));
        return RENDER_MAIN_EXIT_FAIL;
    }
    r = mcs_frame_from_stats(st, mcs_frame_choose_scale(st), &f);
    f.seed = o->seed;
    f.spp = o->spp;
    char err[MCS_ERR_LEN] = "";
    if (r == MCS_OK)
        r = mcs_exr_schema_write_frame(o->out_path, &f, NULL, err);
    mcs_frame_fini(&f);
    if (r != MCS_OK) {
        mcs_log_error("writing %s: %s%s%s", o->out_path, mcs_strerror(r), *err ? ": " : "", err);
        return RENDER_MAIN_EXIT_FAIL;
    }
    return 0;
}

static void render_main_report(const struct render_counters *c, double seconds, bool quiet,
                               const struct mcs_stats *st)
{
    double s = seconds > 0.0 ? seconds : 1.0;
    uint64_t nonfinite = st->rejected[MCS_REJECT_NONFINITE];
    uint64_t negative = st->rejected[MCS_REJECT_NEGATIVE];
    if (!quiet)
        fprintf(stderr,
                RENDER_MAIN_PROG
                ": %" PRIu64 " samples in %.2f s: %.0f samples/s, %.2f Mrays/s "
                "(rtcIntersect1), %.2f M shadow rays/s (rtcOccluded1); rejected samples: %" PRIu64
                " non-finite, %" PRIu64 " negative\n",
                c->samples, seconds, (double)c->samples / s, (double)c->rays / s / RENDER_MAIN_MEGA,
                (double)c->shadow_rays / s / RENDER_MAIN_MEGA, nonfinite, negative);
    /* Even when quiet: such samples entered the statistics as 0 (ALGORITHM.md §12.1). */
    if (nonfinite > 0 || negative > 0)
        mcs_log_warn("%" PRIu64 " of %" PRIu64 " samples rejected (%" PRIu64 " non-finite, entered "
                     "as 0; %" PRIu64 " with negative components, clamped to 0)",
                     nonfinite + negative, c->samples, nonfinite, negative);
}

/* ---- main ------------------------------------------------------------------------------------ */

static int render_main_run(const struct render_main_opts *o, const struct scene *sc)
{
    struct mcs_layout layout;
    if (mcs_layout_from_name(o->layout, &layout) != MCS_OK) {
        mcs_log_error("--layout: unknown variant '%s' (see --help)", o->layout);
        return RENDER_MAIN_EXIT_USAGE;
    }
    uint32_t threads = o->threads ? o->threads : render_online_cores();
    struct render_params p = {.width = o->width,
                              .height = o->height,
                              .maxdepth = o->maxdepth,
                              .seed = o->seed,
                              .layout = &layout,
                              .build_threads = threads,
                              .select = o->select};
    struct render_setup rs;
    char err[MCS_ERR_LEN] = "";
    mcs_result r = render_setup_init(&rs, sc, &p, err);
    if (r != MCS_OK) {
        mcs_log_error("%s: %s", o->scene_path, *err ? err : mcs_strerror(r));
        return RENDER_MAIN_EXIT_FAIL;
    }
    if (rs.job.camera.width > RENDER_MAIN_MAX_RES || rs.job.camera.height > RENDER_MAIN_MAX_RES) {
        /* Before the render: the EXR writer would refuse the finished frame. */
        mcs_log_error("%s: film %ux%u is larger than the EXR writer takes (%d per side); "
                      "use --res",
                      o->scene_path, (unsigned)rs.job.camera.width, (unsigned)rs.job.camera.height,
                      RENDER_MAIN_MAX_RES);
        render_setup_fini(&rs);
        return RENDER_MAIN_EXIT_FAIL;
    }
    struct mcs_stats st;
    r = mcs_stats_init(&st, &layout, rs.job.camera.width, rs.job.camera.height);
    if (r != MCS_OK) {
        mcs_log_error("allocating statistics for %ux%u pixels: %s", (unsigned)rs.job.camera.width,
                      (unsigned)rs.job.camera.height, mcs_strerror(r));
        render_setup_fini(&rs);
        return RENDER_MAIN_EXIT_FAIL;
    }
    struct render_main_progress pr = {.tty = isatty(STDERR_FILENO) == 1,
                                      .quiet = o->quiet,
                                      .start = render_main_seconds(),
                                      .last_step = 0};
    if (!o->quiet)
        fprintf(stderr, "mcstat-render: %s: %ux%u, %u spp, layout %s, maxdepth %u, %u threads\n",
                o->scene_path, (unsigned)rs.job.camera.width, (unsigned)rs.job.camera.height,
                (unsigned)o->spp, layout.name, (unsigned)rs.job.integ.maxdepth, (unsigned)threads);
    struct render_options ro = {.threads = threads,
                                .tile_size = o->tile,
                                .progress = render_main_progress_cb,
                                .progress_user = &pr};
    struct render_counters cnt = {0};
    r = render_frame(&rs.job, o->first, o->spp, &ro, &st, &cnt);
    double seconds = render_main_seconds() - pr.start;
    int rc = 0;
    if (r != MCS_OK) {
        mcs_log_error("rendering failed: %s", mcs_strerror(r));
        rc = RENDER_MAIN_EXIT_FAIL;
    } else {
        render_main_report(&cnt, seconds, o->quiet, &st);
        rc = render_main_write(o, &st);
    }
    mcs_stats_fini(&st);
    render_setup_fini(&rs);
    return rc;
}

/* --describe: the scene summary on stdout (render_describe.h). */
static int render_main_describe(const struct render_main_opts *o, const struct scene *sc)
{
    char err[SCENE_ERR_LEN] = "";
    mcs_result r = render_describe(sc, o->json, stdout, err);
    if (r != MCS_OK) {
        mcs_log_error("%s: %s", o->scene_path, *err ? err : mcs_strerror(r));
        return RENDER_MAIN_EXIT_FAIL;
    }
    return RENDER_MAIN_EXIT_OK;
}

int main(int argc, char **argv)
{
    mcs_log_set_prefix(RENDER_MAIN_PROG);
    struct render_main_opts o;
    int rc = render_main_parse(&o, argc, argv);
    if (rc >= 0)
        return rc;
    if (!o.describe) {
        /* Output checks first: a missing directory or -o SCENE must not cost a render. */
        char oerr[MCS_ERR_LEN] = "";
        const char *inputs[] = {o.scene_path};
        mcs_result pr = mcs_outfile_precheck(o.out_path, inputs, 1, oerr);
        if (pr != MCS_OK) {
            mcs_log_error("%s", *oerr ? oerr : mcs_strerror(pr));
            return RENDER_MAIN_EXIT_FAIL;
        }
    }
    struct scene *sc = NULL;
    char err[SCENE_ERR_LEN] = "";
    mcs_result r = scene_load(o.scene_path, &sc, err);
    if (r != MCS_OK) {
        /* The loader's message is compiler-style ("file:line:column: error: ..."), complete. */
        if (*err)
            fprintf(stderr, RENDER_MAIN_PROG ": %s\n", err);
        else
            mcs_log_error("%s: %s", o.scene_path, mcs_strerror(r));
        return RENDER_MAIN_EXIT_FAIL;
    }
    rc = o.describe ? render_main_describe(&o, sc) : render_main_run(&o, sc);
    scene_destroy(&sc);
    return rc;
}
