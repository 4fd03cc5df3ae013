/*
 * mcstat demo: the main job of the README, offline for now.
 *
 * Renders the repository's own Cornell box into per-pixel statistics (mcstat-render), denoises
 * them (mcstat-denoise, default variant MCL), and prints where the images are and the error of
 * the noisy and the denoised image against the reference shipped beside the scene. Every step
 * runs the same executables a user would; the demo only chains them and measures.
 */
#include <errno.h>
#include <getopt.h>
#include <limits.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>

#include "cli.h"
#include "mcs_exr.h"
#include "mcs_log.h"
#include "mcs_metrics.h"
#include "mcs_variant.h"

#define DEMO_SCENE_REL       "cornell-box/scene.pbrt"    /* under MCSTAT_SCENES_DIR */
#define DEMO_REFERENCE_REL   "cornell-box/reference.exr" /* rendered by make_reference.sh */
#define DEMO_DEFAULT_OUT     "out/demo"
#define DEMO_DEFAULT_SPP     "64"
#define DEMO_DEFAULT_VAR     "mcl"
#define DEMO_PATH_MAX        4096
#define DEMO_MAX_ARGS        16
#define DEMO_ROUNDING_MARGIN 1e-5 /* relative relMSE change that float32 rounding can cause */

struct demo_opts {
    const char *scene, *reference, *out, *spp, *variant, *device;
};

static void demo_usage(FILE *f)
{
    fprintf(f,
            "usage: mcstat demo [options]\n\n"
            "Render the repository's Cornell box into statistics, denoise them and print the\n"
            "error of the noisy and the denoised image against the shipped reference.\n\n"
            "options:\n"
            "  --out DIR         output directory (default " DEMO_DEFAULT_OUT ")\n"
            "  --spp N           samples per pixel (default " DEMO_DEFAULT_SPP ")\n"
            "  --variant NAME    denoising variant (default " DEMO_DEFAULT_VAR ")\n"
            "  --device DEV      auto (default), cpu, opencl[:PLATFORM:DEVICE]\n"
            "  --scene FILE      another pbrt-v3 scene (default: the Cornell box)\n"
            "  --reference FILE  reference EXR to measure against ('none' to skip)\n"
            "  -h, --help        this help\n\n"
            "The demo fails when the denoised image's relMSE is not below the noisy one's\n"
            "(by more than float rounding).\n"
            "It stops, and stops its running step, on SIGTERM, SIGINT or SIGHUP.\n\n" CLI_EXIT_HELP(
                "failure (a step failed, or denoising did not reduce the error)"));
}

/* Long-only options (vals above UCHAR_MAX, cli.h), in the order of demo_slot's table. */
enum demo_opt {
    OPT_OUT = UCHAR_MAX + 1,
    OPT_SPP,
    OPT_VARIANT,
    OPT_DEVICE,
    OPT_SCENE,
    OPT_REFERENCE,
    OPT_END
};

/* Where the value of option `ch` goes (NULL: not a valued option). */
static const char **demo_slot(struct demo_opts *o, int ch)
{
    const char **slots[] = {&o->out, &o->spp, &o->variant, &o->device, &o->scene, &o->reference};
    _Static_assert(sizeof slots / sizeof slots[0] == OPT_END - OPT_OUT, "one slot per option");
    return ch >= OPT_OUT && ch < OPT_END ? slots[ch - OPT_OUT] : NULL;
}

/* 1: help printed; 0: parsed; -1: usage error (reported). */
static int parse_args(int argc, char **argv, struct demo_opts *o)
{
    static const struct option longopts[] = {{"out", required_argument, NULL, OPT_OUT},
                                             {"spp", required_argument, NULL, OPT_SPP},
                                             {"variant", required_argument, NULL, OPT_VARIANT},
                                             {"device", required_argument, NULL, OPT_DEVICE},
                                             {"scene", required_argument, NULL, OPT_SCENE},
                                             {"reference", required_argument, NULL, OPT_REFERENCE},
                                             {"help", no_argument, NULL, 'h'},
                                             {NULL, 0, NULL, 0}};
    static char scene[DEMO_PATH_MAX], reference[DEMO_PATH_MAX];
    snprintf(scene, sizeof scene, "%s/%s", MCSTAT_SCENES_DIR, DEMO_SCENE_REL);
    snprintf(reference, sizeof reference, "%s/%s", MCSTAT_SCENES_DIR, DEMO_REFERENCE_REL);
    *o = (struct demo_opts){scene, reference, DEMO_DEFAULT_OUT, DEMO_DEFAULT_SPP, DEMO_DEFAULT_VAR,
                            "auto"};
    opterr = 0;
    optind = 1;
    for (int ch; (ch = getopt_long(argc, argv, ":h", longopts, NULL)) != -1;) {
        const char **slot = demo_slot(o, ch);
        if (ch == 'h') {
            demo_usage(stdout);
            return 1;
        }
        if (!slot) {
            cli_option_error("demo", ch, argv, longopts);
            return -1;
        }
        *slot = optarg;
    }
    if (optind < argc) {
        mcs_log_error("unexpected argument '%s' (see 'mcstat demo --help')", argv[optind]);
        return -1;
    }
    enum mcs_variant v;
    if (!mcs_variant_parse(o->variant, &v)) {
        mcs_log_error("unknown variant '%s' (see 'mcstat demo --help')", o->variant);
        return -1;
    }
    return 0;
}

/* mkdir -p */
static int make_dirs(const char *path)
{
    char buf[DEMO_PATH_MAX];
    if (snprintf(buf, sizeof buf, "%s", path) >= (int)sizeof buf)
        return -1;
    for (char *p = buf + 1; *p; p++) {
        if (*p != '/')
            continue;
        *p = '\0';
        if (mkdir(buf, 0777) != 0 && errno != EEXIST)
            return -1;
        *p = '/';
    }
    return mkdir(buf, 0777) != 0 && errno != EEXIST ? -1 : 0;
}

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* Run a sibling with a NULL-terminated argument list; prints the step and its wall time. */
static int run_step(const char *title, const char *program, const char *const *args)
{
    char *argv[DEMO_MAX_ARGS + 1];
    int argc = 0;
    argv[argc++] = (char *)program;
    for (const char *const *a = args; *a && argc < DEMO_MAX_ARGS; a++)
        argv[argc++] = (char *)*a;
    argv[argc] = NULL;
    printf("== %s\n", title);
    fflush(stdout);
    const double t0 = now_s();
    const int rc = cli_run_sibling(program, argc, argv);
    if (rc != 0) {
        mcs_log_error("%s failed (exit %d)", program, rc);
        return rc;
    }
    printf("   %.1f s\n", now_s() - t0);
    return 0;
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
    printf("== Error against the reference %s\n", o->reference);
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

int cmd_demo(int argc, char **argv)
{
    mcs_log_set_prefix("mcstat demo");
    struct demo_opts o;
    int rc = parse_args(argc, argv, &o);
    if (rc != 0)
        return rc > 0 ? CLI_EXIT_OK : CLI_EXIT_USAGE;
    if (make_dirs(o.out) != 0) {
        mcs_log_error("cannot create %s: %s", o.out, strerror(errno));
        return CLI_EXIT_FAILURE;
    }
    char stats[DEMO_PATH_MAX], result[DEMO_PATH_MAX];
    snprintf(stats, sizeof stats, "%s/statistics.exr", o.out);
    snprintf(result, sizeof result, "%s/denoised.exr", o.out);

    const double t0 = now_s();
    const char *render_args[] = {o.scene, "--spp", o.spp, "--layout", o.variant, "-o", stats, NULL};
    rc = run_step("Render (mcstat render)", "mcstat-render", render_args);
    if (rc != 0)
        return rc;
    const char *denoise_args[] = {stats,     "-o",       result,   "--variant",
                                  o.variant, "--device", o.device, NULL};
    rc = run_step("Denoise (mcstat denoise)", "mcstat-denoise", denoise_args);
    if (rc != 0)
        return rc;
    if (strcmp(o.reference, "none") != 0) {
        rc = report(&o, stats, result);
        if (rc != 0)
            return rc;
    }
    printf("== Done in %.1f s\n   statistics: %s\n   denoised:   %s\n", now_s() - t0, stats,
           result);
    return CLI_EXIT_OK;
}
