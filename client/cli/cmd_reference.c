/*
 * mcstat reference: a long uniform render of a scene into a reference EXR, resumable.
 *
 * An embedded mcstatd and its workers (cli_service) render the scene with variant `m` at a
 * fixed spp per iteration: uniform like `noisy`, but its layout keeps M2, so the daemon's
 * per-iteration estimate of the noisy mean's relMSE (mean over pixels and channels of
 * σ̂²/(n(μ²+0.01))) is the reference's own remaining error. A progress bar on stderr shows
 * mean spp against the target, elapsed time, ETA and that estimate.
 *
 * Resumable: the daemon's state directory is OUT.state/daemon, beside the output, with the
 * logs and a manifest (scene, content hash, resolution, spp, seed). After an interruption the
 * same command starts the daemon on that state, which resumes the job from its last
 * double-precision checkpoint bit for bit; a state made for other options is refused. The
 * output is the job's statistics EXR (its default layer is the noisy mean; the other layers
 * are its statistics), written atomically; a finished run removes OUT.state.
 */
#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <getopt.h>
#include <limits.h>
#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include "cli.h"
#include "cli_child.h"
#include "cli_job.h"
#include "cli_service.h"
#include "mcs_log.h"
#include "mcs_outfile.h"

#define REF_DEFAULT_SPP     16384 /* the references of the shared scenes */
#define REF_DEFAULT_WORKERS 2
#define REF_ITERATIONS      16 /* the render is cut into this many iterations (checkpoints) */
#define REF_VARIANT         "m" /* uniform, and its layout keeps M2 for the estimate */
#define REF_MAX_RES         65536
#define REF_MAX_THREADS     1024
#define REF_STATE_SUFFIX    ".state"
#define REF_MANIFEST        "reference.txt"
#define REF_LOCK            "lock"
#define REF_MANIFEST_MAX    (2 * MCS_PROTO_PATH_MAX)
#define REF_PATH_MAX        4096
#define REF_NODE            "mcstat reference"
#define REF_BAR_WIDTH       24
#define REF_DIR_MODE        0700
#define REF_LOCK_MODE       0600
#define NS_PER_S            1e9

struct ref_opts {
    const char *scene, *out, *device;
    uint64_t spp, seed, workers, threads;
    uint32_t width, height; /* 0: the scene's film */
};

/* The run: the service, the state paths and the progress line's memory. */
struct ref_run {
    struct cli_service svc;
    char state[REF_PATH_MAX], daemon_state[REF_PATH_MAX];
    uint64_t target;
    double spp0, elapsed0; /* at this process's first status: the ETA's rate starts there */
    bool have0, tty;
};

static void ref_usage(FILE *f)
{
    fprintf(f,
            "usage: mcstat reference SCENE -o OUT.exr [options]\n\n"
            "Render SCENE uniformly to a high sample count as a reference image, with a\n"
            "progress bar and the render's own estimated relMSE (from its variances) on\n"
            "stderr. OUT's default layer is the noisy mean; `mcstat metrics` and\n"
            "`mcstat submit --reference` read it. The daemon's state sits in OUT.state/: when\n"
            "the run is interrupted, the same command resumes from its last checkpoint, bit\n"
            "for bit; a finished run removes OUT.state/.\n\n"
            "options:\n"
            "  -o, --out FILE   the reference EXR (required)\n"
            "  --spp N          mean samples per pixel (default %d)\n"
            "  --res WxH        resolution (default: the scene's film)\n"
            "  --seed S         sampler seed (default %d)\n"
            "  --workers N      worker processes (default %d)\n"
            "  --threads N      render threads per worker (default: the cores shared out)\n"
            "  --device DEV     daemon's denoise device: auto (default), cpu, opencl[:P:D]\n"
            "  -h, --help       this help\n\n" CLI_EXIT_HELP(
                "failure (a missing scene, a state made for other options, a failed render)"),
            REF_DEFAULT_SPP, CLI_JOB_DEFAULT_SEED, REF_DEFAULT_WORKERS);
}

enum ref_opt {
    OPT_SPP = UCHAR_MAX + 1,
    OPT_RES,
    OPT_SEED,
    OPT_WORKERS,
    OPT_THREADS,
    OPT_DEVICE,
};

/* "WxH" into the options; 0, or -1 (reported). */
static int parse_res(const char *s, struct ref_opts *o)
{
    char *end = NULL;
    errno = 0;
    unsigned long w = strtoul(s, &end, 10), h = 0;
    bool ok = errno == 0 && end != s && (*end == 'x' || *end == 'X') && s[0] != '-';
    if (ok) {
        const char *hs = end + 1;
        h = strtoul(hs, &end, 10);
        ok = errno == 0 && end != hs && *end == '\0' && hs[0] != '-';
    }
    if (!ok || w == 0 || h == 0 || w > REF_MAX_RES || h > REF_MAX_RES) {
        mcs_log_error("invalid value '%s' for '--res' (WxH, each 1..%d)", s, REF_MAX_RES);
        return -1;
    }
    o->width = (uint32_t)w;
    o->height = (uint32_t)h;
    return 0;
}

/* One option; 0 or -1 (reported). */
static int take_option(struct ref_opts *o, int ch, char **argv, const struct option *longopts)
{
    switch (ch) {
    case 'o':
        o->out = optarg;
        return 0;
    case OPT_SPP:
        return cli_parse_u64("--spp", optarg, 1, UINT32_MAX, &o->spp);
    case OPT_RES:
        return parse_res(optarg, o);
    case OPT_SEED:
        return cli_parse_u64("--seed", optarg, 0, UINT64_MAX, &o->seed);
    case OPT_WORKERS:
        return cli_parse_u64("--workers", optarg, 1, CLI_SERVICE_MAX_WORKERS, &o->workers);
    case OPT_THREADS:
        return cli_parse_u64("--threads", optarg, 1, REF_MAX_THREADS, &o->threads);
    case OPT_DEVICE:
        o->device = optarg;
        return 0;
    default:
        cli_option_error("reference", ch, argv, longopts);
        return -1;
    }
}

/* 1: help printed; 0: parsed; -1: usage error (reported). */
static int parse_args(int argc, char **argv, struct ref_opts *o)
{
    static const struct option longopts[] = {{"out", required_argument, NULL, 'o'},
                                             {"spp", required_argument, NULL, OPT_SPP},
                                             {"res", required_argument, NULL, OPT_RES},
                                             {"seed", required_argument, NULL, OPT_SEED},
                                             {"workers", required_argument, NULL, OPT_WORKERS},
                                             {"threads", required_argument, NULL, OPT_THREADS},
                                             {"device", required_argument, NULL, OPT_DEVICE},
                                             {"help", no_argument, NULL, 'h'},
                                             {NULL, 0, NULL, 0}};
    *o = (struct ref_opts){.device = "auto",
                           .spp = REF_DEFAULT_SPP,
                           .seed = CLI_JOB_DEFAULT_SEED,
                           .workers = REF_DEFAULT_WORKERS};
    opterr = 0;
    optind = 1;
    for (int ch; (ch = getopt_long(argc, argv, ":ho:", longopts, NULL)) != -1;) {
        if (ch == 'h') {
            ref_usage(stdout);
            return 1;
        }
        if (take_option(o, ch, argv, longopts) != 0)
            return -1;
    }
    if (optind >= argc) {
        mcs_log_error("missing SCENE (see 'mcstat reference --help')");
        return -1;
    }
    if (optind + 1 < argc) {
        mcs_log_error("unexpected argument '%s' (see 'mcstat reference --help')",
                      argv[optind + 1]);
        return -1;
    }
    o->scene = argv[optind];
    if (!o->out || !o->out[0]) {
        mcs_log_error("missing -o OUT.exr (see 'mcstat reference --help')");
        return -1;
    }
    return 0;
}

/* ---- the state directory -------------------------------------------------------------- */

/* The manifest's text: what a state was made for, one "key value" per line. */
static void manifest_text(const struct ref_opts *o, const struct cli_scene *sc, char *buf,
                          size_t size)
{
    snprintf(buf, size,
             "format mcstat-reference 1\nscene %s\nhash %s\nres %ux%u\nspp %llu\nseed %llu\n",
             sc->path, sc->hash, o->width ? o->width : sc->width,
             o->height ? o->height : sc->height, (unsigned long long)o->spp,
             (unsigned long long)o->seed);
}

/* Print the first line where the stored manifest and this run differ. */
static void report_mismatch(const char *state, const char *have, const char *want)
{
    for (;;) {
        size_t hl = strcspn(have, "\n"), wl = strcspn(want, "\n");
        if (hl != wl || strncmp(have, want, hl) != 0 || !*want) {
            mcs_log_error("%s was made for '%.*s', this run asks for '%.*s': give the same "
                          "scene, --res, --spp and --seed to resume, or remove %s to start over",
                          state, (int)hl, have, (int)wl, want, state);
            return;
        }
        have += hl + (have[hl] == '\n');
        want += wl + (want[wl] == '\n');
    }
}

/* The stored manifest matches `want`; 0, or CLI_EXIT_FAILURE (reported). */
static int check_manifest(const char *state, const char *want)
{
    char path[REF_PATH_MAX + sizeof REF_MANIFEST], have[REF_MANIFEST_MAX] = "";
    snprintf(path, sizeof path, "%s/" REF_MANIFEST, state);
    FILE *f = fopen(path, "r");
    size_t n = f ? fread(have, 1, sizeof have - 1, f) : 0;
    if (f)
        fclose(f);
    have[n] = '\0';
    if (!f) {
        mcs_log_error("%s exists but holds no %s (%s): not a reference's state; remove it",
                      state, REF_MANIFEST, strerror(errno));
        return CLI_EXIT_FAILURE;
    }
    if (strcmp(have, want) != 0) {
        report_mismatch(state, have, want);
        return CLI_EXIT_FAILURE;
    }
    return 0;
}

/* A fresh state directory with its manifest; 0, or CLI_EXIT_FAILURE (reported). */
static int make_state(const char *state, const char *text)
{
    char path[REF_PATH_MAX + sizeof REF_MANIFEST], err[MCS_ERR_LEN];
    if (mkdir(state, REF_DIR_MODE) != 0) {
        mcs_log_error("cannot create %s: %s", state, strerror(errno));
        return CLI_EXIT_FAILURE;
    }
    snprintf(path, sizeof path, "%s/" REF_MANIFEST, state);
    if (mcs_outfile_write_all(path, text, strlen(text), err) != MCS_OK) {
        mcs_log_error("%s", err);
        return CLI_EXIT_FAILURE;
    }
    return 0;
}

/*
 * Hold the state's lock for the rest of the process. The descriptor is inherited by the
 * daemon and workers, so a state stays locked while any process of the run is alive.
 */
static int lock_state(const char *state)
{
    char path[REF_PATH_MAX + sizeof REF_LOCK];
    snprintf(path, sizeof path, "%s/" REF_LOCK, state);
    int fd = open(path, O_RDWR | O_CREAT, REF_LOCK_MODE);
    if (fd < 0 || flock(fd, LOCK_EX | LOCK_NB) != 0) {
        mcs_log_error("%s is in use by another mcstat reference (or its daemon): %s", state,
                      strerror(errno));
        if (fd >= 0)
            close(fd);
        return CLI_EXIT_FAILURE;
    }
    return 0;
}

/* Create or check the state directory and lock it; *resuming says which. */
static int open_state(struct ref_run *r, const struct ref_opts *o, const struct cli_scene *sc,
                      bool *resuming)
{
    char want[REF_MANIFEST_MAX];
    manifest_text(o, sc, want, sizeof want);
    if ((size_t)snprintf(r->state, sizeof r->state, "%s" REF_STATE_SUFFIX, o->out) >=
            sizeof r->state ||
        (size_t)snprintf(r->daemon_state, sizeof r->daemon_state, "%s/daemon", r->state) >=
            sizeof r->daemon_state) {
        mcs_log_error("output path %s is too long", o->out);
        return CLI_EXIT_FAILURE;
    }
    struct stat st;
    *resuming = stat(r->state, &st) == 0;
    int rc = *resuming ? check_manifest(r->state, want) : make_state(r->state, want);
    return rc != 0 ? rc : lock_state(r->state);
}

/* The job the state's daemon holds (its only job directory), or 0 for none. */
static uint64_t state_job(const struct ref_run *r)
{
    char jobs[REF_PATH_MAX + sizeof "/jobs"];
    snprintf(jobs, sizeof jobs, "%s/jobs", r->daemon_state);
    DIR *dp = opendir(jobs);
    uint64_t id = 0;
    for (struct dirent *e; dp && (e = readdir(dp)) != NULL;) {
        char *end = NULL;
        unsigned long long v = strtoull(e->d_name, &end, 10);
        if (e->d_name[0] != '.' && *end == '\0' && v > id)
            id = v;
    }
    if (dp)
        closedir(dp);
    return id;
}

/* ---- the progress bar ------------------------------------------------------------------ */

static void print_progress(struct ref_run *r, const struct mcs_msg_job_info *info)
{
    if (!r->have0) {
        r->spp0 = info->mean_spp;
        r->elapsed0 = info->elapsed_s;
        r->have0 = true;
    }
    const double frac = fmin(1.0, info->mean_spp / (double)r->target);
    char bar[REF_BAR_WIDTH + 1], eta[sizeof "ETA 12345678.9 s"] = "ETA -";
    const int filled = (int)(frac * REF_BAR_WIDTH);
    for (int i = 0; i < REF_BAR_WIDTH; i++)
        bar[i] = i < filled ? '#' : '.';
    bar[REF_BAR_WIDTH] = '\0';
    const double done = info->mean_spp - r->spp0, spent = info->elapsed_s - r->elapsed0;
    if (done > 0 && spent > 0)
        snprintf(eta, sizeof eta, "ETA %.1f s",
                 fmax(0.0, ((double)r->target - info->mean_spp) * spent / done));
    fprintf(stderr, "%s[%s] %.1f/%llu spp  %.1f s  %s  est. relMSE ", r->tty ? "\r" : "", bar,
            info->mean_spp, (unsigned long long)r->target, info->elapsed_s, eta);
    if (isfinite(info->relmse_estimate))
        fprintf(stderr, "%.3e", info->relmse_estimate);
    else
        fprintf(stderr, "-");
    fprintf(stderr, r->tty ? "   " : "\n");
    fflush(stderr);
}

/* Each status while the job runs: redraw (a terminal) or one line per iteration (a file). */
static int on_progress(void *user, const struct mcs_msg_job_info *info, bool changed)
{
    struct ref_run *r = user;
    const char *ended = cli_service_ended(&r->svc);
    if (ended)
        mcs_log_error("%s ended while the reference rendered (logs in %s)", ended, r->state);
    if (cli_signal_caught() || ended)
        return -1;
    if (r->tty || changed)
        print_progress(r, info);
    return 0;
}

/* ---- the run --------------------------------------------------------------------------- */

static int submit(struct ref_run *r, const struct ref_opts *o, const struct cli_scene *sc,
                  uint64_t *id)
{
    const struct cli_job_spec spec = {
        .variant = REF_VARIANT,
        .stop_kind = MCS_STOP_SPP,
        .stop_spp = o->spp,
        .seed = o->seed,
        .width = o->width,
        .height = o->height,
        .spp_per_iter = (o->spp + REF_ITERATIONS - 1) / REF_ITERATIONS,
    };
    return cli_job_submit(&r->svc.conn, sc, &spec, id);
}

/* Fetch the statistics EXR to OUT (atomically); 0 or CLI_EXIT_FAILURE (reported). */
static int fetch_output(struct ref_run *r, const char *out, uint64_t id)
{
    char dir[REF_PATH_MAX];
    snprintf(dir, sizeof dir, "%s", out);
    char *slash = strrchr(dir, '/');
    const char *name = slash ? slash + 1 : out;
    if (slash)
        *slash = '\0';
    struct cli_fetch_names names = {{NULL}};
    names.name[MCS_FILE_STATS_EXR] = name;
    if (cli_job_fetch(&r->svc.conn, id, slash ? (dir[0] ? dir : "/") : ".", &names, true) != 0)
        return CLI_EXIT_FAILURE;
    if (access(out, R_OK) != 0) {
        mcs_log_error("job %llu: no statistics EXR was written to %s", (unsigned long long)id,
                      out);
        return CLI_EXIT_FAILURE;
    }
    return 0;
}

/* Submit or find the job, follow it, fetch the output. */
static int render(struct ref_run *r, const struct ref_opts *o, const struct cli_scene *sc,
                  double *relmse)
{
    uint64_t id = state_job(r);
    if (id == 0 && submit(r, o, sc, &id) != 0)
        return CLI_EXIT_FAILURE;
    struct mcs_msg_job_info info;
    if (cli_job_wait(&r->svc.conn, id, on_progress, r, &info) != 0)
        return CLI_EXIT_FAILURE;
    if (r->tty) { /* the last status, drawn in full */
        print_progress(r, &info);
        fprintf(stderr, "\n");
    }
    *relmse = info.relmse_estimate;
    return fetch_output(r, o->out, id);
}

int cmd_reference(int argc, char **argv)
{
    mcs_log_set_prefix("mcstat reference");
    struct ref_opts o;
    int rc = parse_args(argc, argv, &o);
    if (rc != 0)
        return rc > 0 ? CLI_EXIT_OK : CLI_EXIT_USAGE;
    static struct cli_scene sc; /* described first: a bad scene fails before anything starts */
    if (cli_scene_describe(o.scene, &sc) != 0)
        return CLI_EXIT_FAILURE;
    static struct ref_run r; /* the connection's buffer header and paths */
    cli_service_init(&r.svc);
    r.target = o.spp;
    r.tty = isatty(STDERR_FILENO);
    bool resuming = false;
    if (open_state(&r, &o, &sc, &resuming) != 0)
        return CLI_EXIT_FAILURE;
    fprintf(stderr, "mcstat reference: %s %s at %llu spp (state in %s)\n",
            resuming ? "resuming" : "rendering", sc.path, (unsigned long long)o.spp, r.state);
    cli_signals_catch();
    /* A closed stderr (the progress bar piped into a pager that quit) must not kill the
     * run and orphan its daemon: writes then fail with EPIPE instead. */
    signal(SIGPIPE, SIG_IGN);
    const struct cli_service_opts so = {.tmp_prefix = "mcstat-reference",
                                        .state_dir = r.daemon_state,
                                        .log_dir = r.state,
                                        .device = o.device,
                                        .node = REF_NODE,
                                        .workers = o.workers,
                                        .threads = o.threads};
    double relmse = NAN;
    rc = cli_service_start(&r.svc, &so) == 0 ? render(&r, &o, &sc, &relmse) : CLI_EXIT_FAILURE;
    cli_service_stop(&r.svc, false);
    if (rc == 0 && !cli_signal_caught()) {
        cli_remove_tree(r.state);
        printf("wrote %s (%llu spp, estimated relMSE %.3e)\n", o.out, (unsigned long long)o.spp,
               relmse);
        return CLI_EXIT_OK;
    }
    if (r.tty)
        fprintf(stderr, "\n");
    mcs_log_error("stopped; run the same command again to resume from %s", r.state);
    if (cli_signal_caught())
        cli_die_of_signal(cli_signal_caught());
    return CLI_EXIT_FAILURE;
}
