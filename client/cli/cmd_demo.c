/*
 * mcstat demo: the main job of the README — the service end to end on one machine.
 *
 * Starts mcstatd and N mcstat-worker processes on a Unix socket in a fresh temporary
 * directory, submits the repository's Cornell box (ASM+MCL by default) with the shipped
 * reference, prints each finished iteration (mean spp, wall time, estimated relMSE), fetches
 * the outputs into --out, prints the error per iteration against the reference (the daemon's
 * convergence.csv: noisy and denoised where an image was written) and the final error, and
 * stops everything it started — also on SIGTERM, SIGINT, SIGHUP and on errors, after which
 * it dies of the signal. It fails when the denoised error is not below the noisy one.
 */
#include <errno.h>
#include <getopt.h>
#include <limits.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "cli.h"
#include "cli_child.h"
#include "cli_job.h"
#include "cli_service.h"
#include "mcs_exr.h"
#include "mcs_log.h"
#include "mcs_metrics.h"
#include "mcs_variant.h"

#define DEMO_SCENE_REL       "cornell-box/scene.pbrt"    /* under MCSTAT_SCENES_DIR */
#define DEMO_REFERENCE_REL   "cornell-box/reference.exr" /* rendered by make_reference.sh */
#define DEMO_DEFAULT_OUT     "out/demo"
#define DEMO_DEFAULT_SPP     "64" /* 32 uniform + 32 adaptive: well under 2 min on 2 cores */
#define DEMO_DEFAULT_VAR     "asm+mcl"
#define DEMO_DEFAULT_WORKERS 2
#define DEMO_MAX_WORKERS     CLI_SERVICE_MAX_WORKERS
#define DEMO_MAX_THREADS     1024
#define DEMO_PATH_MAX        4096
#define DEMO_MAX_WAIT_S      900.0 /* the job ends within this, or the demo gives up */
#define DEMO_NODE            "mcstat demo"
#define DEMO_ROUNDING_MARGIN 1e-5 /* relative relMSE change that float32 rounding can cause */
#define DEMO_CSV_LINE        1024
/* Columns of the daemon's convergence.csv (daemon/outputs.c) the demo prints. */
#define DEMO_CSV_WALL     1
#define DEMO_CSV_SPP      8
#define DEMO_CSV_NOISY    10
#define DEMO_CSV_DENOISED 11
#define NS_PER_S          1e9

struct demo_opts {
    const char *scene, *reference, *out, *spp, *time, *variant, *device;
    uint64_t workers, threads; /* threads 0: the online cores shared among the workers */
    bool keep, spp_given;
};

/* What the demo started, for the cleanup on every path. */
struct demo_run {
    struct cli_service svc;
    double t0;
};

static void demo_usage(FILE *f)
{
    fprintf(f,
            "usage: mcstat demo [options]\n\n"
            "Run the service on this machine: mcstatd and worker processes on a Unix socket in\n"
            "a temporary directory render the repository's Cornell box with adaptive\n"
            "sampling and denoising; print each iteration, the error of the noisy and the\n"
            "denoised image against the shipped reference, and where the outputs are.\n\n"
            "options:\n"
            "  --out DIR         where the outputs are fetched (default " DEMO_DEFAULT_OUT ")\n"
            "  --spp N           stop at N samples per pixel, mean (default " DEMO_DEFAULT_SPP ")\n"
            "  --time S          stop after S seconds of wall time instead\n"
            "  --variant NAME    denoising variant (default " DEMO_DEFAULT_VAR ")\n"
            "  --workers N       worker processes (default %d)\n"
            "  --threads N       render threads per worker (default: the cores shared out)\n"
            "  --device DEV      daemon's denoise device: auto (default), cpu, opencl[:P:D]\n"
            "  --scene FILE      another pbrt-v3 scene (default: the Cornell box)\n"
            "  --reference FILE  reference EXR to measure against ('none' to skip)\n"
            "  --keep            keep the temporary directory (daemon state and logs)\n"
            "  -h, --help        this help\n\n"
            "The demo fails when the denoised image's relMSE is not below the noisy one's\n"
            "(by more than float rounding). On SIGTERM, SIGINT or SIGHUP it stops every\n"
            "process it started, then dies of that signal.\n\n" CLI_EXIT_HELP(
                "failure (a step failed, or denoising did not reduce the error)"),
            DEMO_DEFAULT_WORKERS);
}

/* Long-only options (vals above UCHAR_MAX, cli.h), in the order of demo_slot's table. */
enum demo_opt {
    OPT_OUT = UCHAR_MAX + 1,
    OPT_SPP,
    OPT_TIME,
    OPT_VARIANT,
    OPT_DEVICE,
    OPT_SCENE,
    OPT_REFERENCE,
    OPT_STR_END, /* the options above take a string; those below are handled one by one */
    OPT_WORKERS,
    OPT_THREADS,
    OPT_KEEP,
};

/* Where the string value of option `ch` goes (NULL: not a string option). */
static const char **demo_slot(struct demo_opts *o, int ch)
{
    const char **slots[] = {&o->out,    &o->spp,   &o->time,     &o->variant,
                            &o->device, &o->scene, &o->reference};
    _Static_assert(sizeof slots / sizeof slots[0] == OPT_STR_END - OPT_OUT, "one slot per option");
    return ch >= OPT_OUT && ch < OPT_STR_END ? slots[ch - OPT_OUT] : NULL;
}

/* One non-string option; 0 or -1 (reported). */
static int take_option(struct demo_opts *o, int ch, char **argv, const struct option *longopts)
{
    if (ch == OPT_KEEP) {
        o->keep = true;
        return 0;
    }
    if (ch == OPT_WORKERS)
        return cli_parse_u64("--workers", optarg, 1, DEMO_MAX_WORKERS, &o->workers);
    if (ch == OPT_THREADS)
        return cli_parse_u64("--threads", optarg, 1, DEMO_MAX_THREADS, &o->threads);
    cli_option_error("demo", ch, argv, longopts);
    return -1;
}

/* Checks after every option is read; 0 or -1 (reported). */
static int check_opts(const struct demo_opts *o)
{
    enum mcs_variant v;
    uint64_t spp;
    double seconds;
    if (!mcs_variant_parse(o->variant, &v)) {
        mcs_log_error("unknown variant '%s' (see 'mcstat demo --help')", o->variant);
        return -1;
    }
    if (o->time && o->spp_given) {
        mcs_log_error("give --spp or --time, not both (see 'mcstat demo --help')");
        return -1;
    }
    if (o->time)
        return cli_parse_positive("--time", o->time, &seconds);
    return cli_parse_u64("--spp", o->spp, 1, UINT32_MAX, &spp);
}

/* 1: help printed; 0: parsed; -1: usage error (reported). */
static int parse_args(int argc, char **argv, struct demo_opts *o)
{
    static const struct option longopts[] = {{"out", required_argument, NULL, OPT_OUT},
                                             {"spp", required_argument, NULL, OPT_SPP},
                                             {"time", required_argument, NULL, OPT_TIME},
                                             {"variant", required_argument, NULL, OPT_VARIANT},
                                             {"device", required_argument, NULL, OPT_DEVICE},
                                             {"scene", required_argument, NULL, OPT_SCENE},
                                             {"reference", required_argument, NULL, OPT_REFERENCE},
                                             {"workers", required_argument, NULL, OPT_WORKERS},
                                             {"threads", required_argument, NULL, OPT_THREADS},
                                             {"keep", no_argument, NULL, OPT_KEEP},
                                             {"help", no_argument, NULL, 'h'},
                                             {NULL, 0, NULL, 0}};
    static char scene[DEMO_PATH_MAX], reference[DEMO_PATH_MAX];
    snprintf(scene, sizeof scene, "%s/%s", MCSTAT_SCENES_DIR, DEMO_SCENE_REL);
    snprintf(reference, sizeof reference, "%s/%s", MCSTAT_SCENES_DIR, DEMO_REFERENCE_REL);
    *o = (struct demo_opts){scene,
                            reference,
                            DEMO_DEFAULT_OUT,
                            DEMO_DEFAULT_SPP,
                            NULL,
                            DEMO_DEFAULT_VAR,
                            "auto",
                            DEMO_DEFAULT_WORKERS,
                            0,
                            false,
                            false};
    opterr = 0;
    optind = 1;
    for (int ch; (ch = getopt_long(argc, argv, ":h", longopts, NULL)) != -1;) {
        const char **slot = demo_slot(o, ch);
        if (ch == 'h') {
            demo_usage(stdout);
            return 1;
        }
        o->spp_given |= ch == OPT_SPP;
        if (slot)
            *slot = optarg;
        else if (take_option(o, ch, argv, longopts) != 0)
            return -1;
    }
    if (optind < argc) {
        mcs_log_error("unexpected argument '%s' (see 'mcstat demo --help')", argv[optind]);
        return -1;
    }
    return check_opts(o);
}

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + (double)ts.tv_nsec / NS_PER_S;
}

/* ---- the job --------------------------------------------------------------------------- */

/* Each finished iteration while the job runs; stops the wait on a signal or a dead process. */
static int on_progress(void *user, const struct mcs_msg_job_info *info, bool changed)
{
    struct demo_run *r = user;
    const char *ended = cli_service_ended(&r->svc);
    if (ended)
        mcs_log_error("%s ended while the job ran (logs in %s)", ended, r->svc.tmp);
    if (cli_signal_caught() || ended)
        return -1;
    if (now_s() - r->t0 > DEMO_MAX_WAIT_S) {
        mcs_log_error("the job did not end within %.0f s", DEMO_MAX_WAIT_S);
        return -1;
    }
    if (changed && info->iteration > 0) {
        printf("   iteration %2u  %7.1f spp  %6.1f s  estimated relMSE %.5f\n", info->iteration,
               info->mean_spp, info->elapsed_s, info->relmse_estimate);
        fflush(stdout);
    }
    return 0;
}

static int submit_and_wait(struct demo_run *r, const struct demo_opts *o,
                           const struct cli_scene *sc, uint64_t *id)
{
    struct cli_job_spec spec = {.variant = o->variant, .seed = CLI_JOB_DEFAULT_SEED};
    if (strcmp(o->reference, "none") != 0)
        spec.reference = o->reference;
    if (o->time) {
        spec.stop_kind = MCS_STOP_WALL;
        cli_parse_positive("--time", o->time, &spec.stop_value); /* checked by check_opts */
    } else {
        spec.stop_kind = MCS_STOP_SPP;
        cli_parse_u64("--spp", o->spp, 1, UINT32_MAX, &spec.stop_spp);
    }
    if (cli_job_submit(&r->svc.conn, sc, &spec, id) != 0)
        return CLI_EXIT_FAILURE;
    printf("== Job %llu: %s, %ux%u, %s, stop at %s %s\n", (unsigned long long)*id, sc->path,
           sc->width, sc->height, o->variant, o->time ? o->time : o->spp, o->time ? "s" : "spp");
    fflush(stdout);
    struct mcs_msg_job_info info;
    return cli_job_wait(&r->svc.conn, *id, on_progress, r, &info);
}

/* ---- the error ------------------------------------------------------------------------- */

/* Field k of a CSV line as a number; -1 when empty or absent. */
static double csv_number(const char *line, int k)
{
    for (int i = 0; i < k && line; i++) {
        line = strchr(line, ',');
        line = line ? line + 1 : NULL;
    }
    if (!line || *line == ',' || *line == '\n' || *line == '\0')
        return -1;
    return strtod(line, NULL);
}

static void print_metric(double v)
{
    if (v < 0)
        printf("  %10s", "-");
    else
        printf("  %10.5f", v);
}

/* The daemon's convergence.csv as a table (noisy and denoised error where measured). */
static void print_convergence(const char *path)
{
    FILE *f = fopen(path, "r");
    char line[DEMO_CSV_LINE];
    if (!f || !fgets(line, sizeof line, f)) { /* the header */
        if (f)
            fclose(f);
        return;
    }
    printf("   %9s  %8s  %7s  %10s  %10s\n", "iteration", "mean spp", "time s", "noisy",
           "denoised");
    while (fgets(line, sizeof line, f)) {
        if (!strchr(line, ','))
            continue;
        printf("   %9.0f  %8.1f  %7.1f", csv_number(line, 0), csv_number(line, DEMO_CSV_SPP),
               csv_number(line, DEMO_CSV_WALL));
        print_metric(csv_number(line, DEMO_CSV_NOISY));
        print_metric(csv_number(line, DEMO_CSV_DENOISED));
        printf("\n");
    }
    fclose(f);
}

static int measure(const char *label, const char *path, const float *ref, uint32_t rw, uint32_t rh,
                   double *relmse)
{
    char err[MCS_ERR_LEN];
    float *rgb = NULL;
    uint32_t w, h;
    mcs_result r = mcs_exr_read_rgb(path, NULL, MCS_EXR_RGB_PLANAR, &rgb, &w, &h, err);
    if (r != MCS_OK) {
        mcs_log_error("%s", err);
        return CLI_EXIT_FAILURE;
    }
    struct mcs_metrics m;
    r = mcs_metrics_compare(rgb, w, h, ref, rw, rh, &m);
    free(rgb);
    if (r != MCS_OK) {
        mcs_log_error("cannot compare %s with the reference: %s", path, mcs_strerror(r));
        return CLI_EXIT_FAILURE;
    }
    *relmse = m.relmse;
    printf("   %-9s relMSE %.5f  RMSE %.5f  SMAPE %.5f  %s\n", label, m.relmse, m.rmse, m.smape,
           path);
    return 0;
}

static int report(const struct demo_opts *o, const char *stats, const char *result)
{
    printf("== Final error against the reference %s\n", o->reference);
    char err[MCS_ERR_LEN];
    float *ref = NULL;
    uint32_t rw, rh;
    if (mcs_exr_read_rgb(o->reference, NULL, MCS_EXR_RGB_PLANAR, &ref, &rw, &rh, err) != MCS_OK) {
        mcs_log_error("%s", err);
        return CLI_EXIT_FAILURE;
    }
    double noisy = 0.0, denoised = 0.0;
    int rc = measure("noisy", stats, ref, rw, rh, &noisy);
    if (rc == 0)
        rc = measure("denoised", result, ref, rw, rh, &denoised);
    free(ref);
    if (rc != 0)
        return rc;
    /* The images are stored as float32: a relMSE within their rounding is no reduction (the
     * noisy variant's result differs from its input by 4e-11 relative). */
    if (!(denoised < noisy * (1.0 - DEMO_ROUNDING_MARGIN))) { /* also catches a NaN */
        mcs_log_error("%s did not reduce the error: denoised relMSE %.5f, noisy %.5f", o->variant,
                      denoised, noisy);
        return CLI_EXIT_FAILURE;
    }
    if (denoised > 0.0)
        printf("   relMSE reduced %.1fx by %s\n", noisy / denoised, o->variant);
    return CLI_EXIT_OK;
}

/* Fetch the outputs into --out and report the error. */
static int fetch_and_report(struct demo_run *r, const struct demo_opts *o, uint64_t id)
{
    static const struct cli_fetch_names names = {
        {"denoised.exr", "statistics.exr", "convergence.csv"}};
    char result[DEMO_PATH_MAX], stats[DEMO_PATH_MAX], csv[DEMO_PATH_MAX];
    snprintf(result, sizeof result, "%s/%s", o->out, names.name[MCS_FILE_RESULT_EXR]);
    snprintf(stats, sizeof stats, "%s/%s", o->out, names.name[MCS_FILE_STATS_EXR]);
    snprintf(csv, sizeof csv, "%s/%s", o->out, names.name[MCS_FILE_CONVERGENCE]);
    if (cli_job_fetch(&r->svc.conn, id, o->out, &names, true) != 0)
        return CLI_EXIT_FAILURE;
    printf("== Error per iteration (relMSE against the reference, where an image was written)\n");
    print_convergence(csv);
    int rc = strcmp(o->reference, "none") != 0 ? report(o, stats, result) : 0;
    printf("== Done in %.1f s\n   denoised:    %s\n   statistics:  %s\n   convergence: %s\n",
           now_s() - r->t0, result, stats, csv);
    return rc;
}

int cmd_demo(int argc, char **argv)
{
    mcs_log_set_prefix("mcstat demo");
    struct demo_opts o;
    int rc = parse_args(argc, argv, &o);
    if (rc != 0)
        return rc > 0 ? CLI_EXIT_OK : CLI_EXIT_USAGE;
    static struct cli_scene sc; /* described first: a bad scene fails before anything starts */
    if (cli_scene_describe(o.scene, &sc) != 0)
        return CLI_EXIT_FAILURE;
    cli_signals_catch();
    static struct demo_run r; /* the connection's buffer header and paths */
    cli_service_init(&r.svc);
    r.t0 = now_s();
    printf("== Service: mcstatd + %llu mcstat-worker\n", (unsigned long long)o.workers);
    fflush(stdout);
    uint64_t id = 0;
    const struct cli_service_opts so = {.tmp_prefix = "mcstat-demo",
                                        .device = o.device,
                                        .node = DEMO_NODE,
                                        .workers = o.workers,
                                        .threads = o.threads};
    rc = cli_service_start(&r.svc, &so) == 0 ? 0 : CLI_EXIT_FAILURE;
    if (rc == 0)
        printf("   mcstatd and %llu workers (%llu threads each) on %s\n",
               (unsigned long long)o.workers, (unsigned long long)r.svc.threads, r.svc.sock);
    if (rc == 0)
        rc = submit_and_wait(&r, &o, &sc, &id);
    if (rc == 0 && !cli_signal_caught())
        rc = fetch_and_report(&r, &o, id);
    cli_service_stop(&r.svc, o.keep || (rc != 0 && !cli_signal_caught()));
    if (cli_signal_caught())
        cli_die_of_signal(cli_signal_caught());
    return rc;
}
