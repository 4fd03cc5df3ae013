/*
 * mcstat submit: send a scene to mcstatd as a job (JOB_SUBMIT) and print its id.
 *
 * The thin CLI never parses a scene: `mcstat-render --describe SCENE --json` (beside mcstat)
 * gives the film size, maxdepth, film scale and content hash the workers verify. The scene
 * and reference paths are sent absolute, as the workers and the daemon will open them. With
 * --wait the command follows the job (JOB_STATUS every CLI_JOB_POLL_MS), prints a progress
 * line on stderr per finished iteration and exits 0 only when the job is done.
 */
#include <getopt.h>
#include <limits.h>
#include <stdio.h>
#include <string.h>

#include "cli.h"
#include "cli_job.h"
#include "mcs_log.h"
#include "mcs_variant.h"

#define SUBMIT_DEFAULT_SPP 256 /* stop condition when none is given */
#define SUBMIT_MAX_SIDE    MCS_PROTO_MAX_FILM_SIDE
#define SUBMIT_NODE        "mcstat submit"

struct submit_opts {
    const char *scene, *addr;
    struct cli_job_spec spec;
    int nstops; /* stop conditions given (at most one) */
    bool wait;
};

static void submit_usage(FILE *f)
{
    fprintf(f,
            "usage: mcstat submit SCENE.pbrt --variant V [--spp N | --time S | --threshold T]\n"
            "                     [--reference REF.exr] [--seed N] [--res WxH]\n"
            "                     [--spp-per-iteration N] [--eval-every K] [--guard on|off]\n"
            "                     [--features auto|all] [--lagged-budget]\n"
            "                     [--allocation relative|absolute]\n"
            "                     [--connect ADDR] [--wait]\n\n"
            "Submit a pbrt-v3 scene to mcstatd as a job and print the job id on stdout.\n"
            "The workers render it; 'mcstat status' follows it, 'mcstat fetch' downloads it.\n\n"
            "options:\n"
            "  --variant V            denoising variant (mcl, asm+mcl, ...; see DESIGN.md)\n"
            "  --spp N                stop at N samples per pixel, mean over the frame\n"
            "                         (default %d when no stop condition is given)\n"
            "  --time S               stop after S seconds of wall time\n"
            "  --threshold T          stop when the estimated relMSE of the noisy mean < T\n"
            "  --reference REF.exr    measure the error per iteration (convergence.csv)\n"
            "  --seed N               job seed of the random streams (default %d)\n"
            "  --res WxH              film size (default: the scene's)\n"
            "  --spp-per-iteration N  uniform variants: N spp each iteration instead of the\n"
            "                         exponential schedule\n"
            "  --eval-every K         with --reference, also measure every K-th iteration\n"
            "                         (each costs a mean pass; default: where images are)\n"
            "  --guard on|off         the denoiser's guard against heavy-tailed pixels\n"
            "                         (default on; off: the unguarded method)\n"
            "  --features auto|all    auto (default): leave out what the scene does not\n"
            "                         need: constant G-buffer features, and colour on a\n"
            "                         grey scene (mcstat-render --describe says which and\n"
            "                         why); all: carry every default feature and channel\n"
            "  --lagged-budget        adaptive variants: lease the next iteration at once,\n"
            "                         with the budgets of the one before (workers do not\n"
            "                         wait for the budget; iterations 1 and 2 uniform)\n"
            "  --allocation R         adaptive variants: relative (default; samples where\n"
            "                         the relative error gains most) or absolute (the\n"
            "                         paper's rule, on the absolute variance)\n"
            "  --connect ADDR         HOST:PORT or unix:PATH (default $" CLI_CONN_ENV
            ", else " CLI_CONN_DEFAULT_ADDR ")\n"
            "  --wait                 follow the job until it ends (progress on stderr)\n"
            "  -h, --help             this help\n\n" CLI_EXIT_HELP(
                "failure (no scene, no daemon, job refused, or with --wait: the job failed)"),
            SUBMIT_DEFAULT_SPP, CLI_JOB_DEFAULT_SEED);
}

enum submit_opt {
    OPT_VARIANT = UCHAR_MAX + 1,
    OPT_SPP,
    OPT_TIME,
    OPT_THRESHOLD,
    OPT_REFERENCE,
    OPT_SEED,
    OPT_RES,
    OPT_SPP_PER_ITER,
    OPT_EVAL_EVERY,
    OPT_GUARD,
    OPT_FEATURES,
    OPT_LAGGED,
    OPT_ALLOCATION,
    OPT_CONNECT,
    OPT_WAIT,
};

static int parse_res(const char *s, struct cli_job_spec *spec)
{
    char w[sizeof "32768"], h[sizeof "32768"];
    const char *x = strchr(s, 'x');
    uint64_t vw, vh;
    if (!x || (size_t)(x - s) >= sizeof w || strlen(x + 1) >= sizeof h) {
        mcs_log_error("invalid value '%s' for '--res' (want WxH, e.g. 256x256)", s);
        return -1;
    }
    snprintf(w, sizeof w, "%.*s", (int)(x - s), s);
    snprintf(h, sizeof h, "%s", x + 1);
    if (cli_parse_u64("--res", w, 1, SUBMIT_MAX_SIDE, &vw) != 0 ||
        cli_parse_u64("--res", h, 1, SUBMIT_MAX_SIDE, &vh) != 0)
        return -1;
    spec->width = (uint32_t)vw;
    spec->height = (uint32_t)vh;
    return 0;
}

/* One option's value into o; 0 or -1 (reported). */
/* A two-way option: *second = (v is `second`); -1 (reported) for anything else. */
static int parse_choice(const char *opt, const char *v, const char *first, const char *second,
                        bool *is_second)
{
    if (strcmp(v, first) != 0 && strcmp(v, second) != 0) {
        mcs_log_error("%s: expected %s or %s, got '%s'", opt, first, second, v);
        return -1;
    }
    *is_second = strcmp(v, second) == 0;
    return 0;
}

static int take_option(int ch, const char *v, struct submit_opts *o)
{
    struct cli_job_spec *s = &o->spec;
    switch (ch) {
    case OPT_VARIANT:
        s->variant = v;
        return 0;
    case OPT_REFERENCE:
        s->reference = v;
        return 0;
    case OPT_CONNECT:
        o->addr = v;
        return 0;
    case OPT_WAIT:
        o->wait = true;
        return 0;
    case OPT_RES:
        return parse_res(v, s);
    case OPT_SEED:
        return cli_parse_u64("--seed", v, 0, UINT64_MAX, &s->seed);
    case OPT_SPP_PER_ITER:
        return cli_parse_u64("--spp-per-iteration", v, 1, UINT32_MAX, &s->spp_per_iter);
    case OPT_EVAL_EVERY:
        return cli_parse_u64("--eval-every", v, 1, CLI_JOB_EVAL_EVERY_MAX, &s->eval_every);
    case OPT_GUARD:
        return parse_choice("--guard", v, "on", "off", &s->guard_off);
    case OPT_FEATURES:
        return parse_choice("--features", v, "auto", "all", &s->all_features);
    case OPT_ALLOCATION:
        return parse_choice("--allocation", v, "relative", "absolute", &s->absolute_allocation);
    case OPT_LAGGED:
        s->lagged_budget = true;
        return 0;
    case OPT_SPP:
        o->nstops++;
        s->stop_kind = MCS_STOP_SPP;
        return cli_parse_u64("--spp", v, 1, UINT32_MAX, &s->stop_spp);
    case OPT_TIME:
        o->nstops++;
        s->stop_kind = MCS_STOP_WALL;
        return cli_parse_positive("--time", v, &s->stop_value);
    default: /* OPT_THRESHOLD */
        o->nstops++;
        s->stop_kind = MCS_STOP_THRESHOLD;
        return cli_parse_positive("--threshold", v, &s->stop_value);
    }
}

/* Checks after every option is read; 0 or -1 (reported). */
static int check_opts(struct submit_opts *o)
{
    enum mcs_variant v;
    if (!o->scene) {
        mcs_log_error("need a scene (see 'mcstat submit --help')");
        return -1;
    }
    if (!o->spec.variant) {
        mcs_log_error("need --variant (see 'mcstat submit --help')");
        return -1;
    }
    if (!mcs_variant_parse(o->spec.variant, &v)) {
        mcs_log_error("unknown variant '%s' (see 'mcstat submit --help')", o->spec.variant);
        return -1;
    }
    if (o->nstops > 1) {
        mcs_log_error("give one of --spp, --time and --threshold (see 'mcstat submit --help')");
        return -1;
    }
    if (o->nstops == 0) {
        o->spec.stop_kind = MCS_STOP_SPP;
        o->spec.stop_spp = SUBMIT_DEFAULT_SPP;
    }
    return 0;
}

/* 1: help printed; 0: parsed; -1: usage error (reported). */
static int parse_args(int argc, char **argv, struct submit_opts *o)
{
    static const struct option longopts[] = {
        {"variant", required_argument, NULL, OPT_VARIANT},
        {"spp", required_argument, NULL, OPT_SPP},
        {"time", required_argument, NULL, OPT_TIME},
        {"threshold", required_argument, NULL, OPT_THRESHOLD},
        {"reference", required_argument, NULL, OPT_REFERENCE},
        {"seed", required_argument, NULL, OPT_SEED},
        {"res", required_argument, NULL, OPT_RES},
        {"spp-per-iteration", required_argument, NULL, OPT_SPP_PER_ITER},
        {"eval-every", required_argument, NULL, OPT_EVAL_EVERY},
        {"guard", required_argument, NULL, OPT_GUARD},
        {"features", required_argument, NULL, OPT_FEATURES},
        {"lagged-budget", no_argument, NULL, OPT_LAGGED},
        {"allocation", required_argument, NULL, OPT_ALLOCATION},
        {"connect", required_argument, NULL, OPT_CONNECT},
        {"wait", no_argument, NULL, OPT_WAIT},
        {"help", no_argument, NULL, 'h'},
        {NULL, 0, NULL, 0}};
    memset(o, 0, sizeof *o);
    o->spec.seed = CLI_JOB_DEFAULT_SEED;
    opterr = 0;
    optind = 1;
    for (int ch; (ch = getopt_long(argc, argv, ":h", longopts, NULL)) != -1;) {
        if (ch == 'h') {
            submit_usage(stdout);
            return 1;
        }
        if (ch == '?' || ch == ':') {
            cli_option_error("submit", ch, argv, longopts);
            return -1;
        }
        if (take_option(ch, optarg, o) != 0)
            return -1;
    }
    if (optind < argc)
        o->scene = argv[optind++];
    if (optind < argc) {
        mcs_log_error("unexpected argument '%s' (see 'mcstat submit --help')", argv[optind]);
        return -1;
    }
    return check_opts(o);
}

/* --wait: one line per finished iteration. */
static int print_progress(void *user, const struct mcs_msg_job_info *info, bool changed)
{
    (void)user;
    if (changed && info->iteration > 0)
        mcs_log_info("job %llu: iteration %u, %.1f spp (mean), %.1f s",
                     (unsigned long long)info->job_id, info->iteration, info->mean_spp,
                     info->elapsed_s);
    return 0;
}

int cmd_submit(int argc, char **argv)
{
    mcs_log_set_prefix("mcstat submit");
    struct submit_opts o;
    const int parsed = parse_args(argc, argv, &o);
    if (parsed != 0)
        return parsed > 0 ? CLI_EXIT_OK : CLI_EXIT_USAGE;
    struct cli_scene sc;
    if (cli_scene_describe(o.scene, &sc) != 0)
        return CLI_EXIT_FAILURE;
    struct cli_conn c;
    if (cli_connect(o.addr, SUBMIT_NODE, &c) != 0)
        return CLI_EXIT_FAILURE;
    uint64_t id = 0;
    int rc = cli_job_submit(&c, &sc, &o.spec, &id);
    if (rc == 0) {
        printf("%llu\n", (unsigned long long)id);
        rc = fflush(stdout) == 0 ? 0 : CLI_EXIT_FAILURE;
    }
    struct mcs_msg_job_info info;
    if (rc == 0 && o.wait) {
        rc = cli_job_wait(&c, id, print_progress, NULL, &info);
        if (rc == 0)
            mcs_log_info("job %llu done: %u iterations, %.1f spp (mean), %.1f s",
                         (unsigned long long)id, info.iteration, info.mean_spp, info.elapsed_s);
    }
    cli_conn_close(&c);
    return rc;
}
