/*
 * mcstat compare: several runs of one scene at equal error. Each DIR is a job's fetched
 * outputs (convergence.csv, result.exr); its curve is the denoised relMSE against wall time
 * (for the noisy variant that is the noisy mean's). Each --image places another image (say a
 * different denoiser's) at its cost --time. The table gives each run's final time, spp and
 * relMSE, the time it reaches the target relMSE (log-log interpolation between measured
 * points) and its speed-up over the baseline at that error; one log-log plot holds them all.
 *
 * Target rule: --target-relmse E, else the final noisy relMSE of the baseline, which is the
 * uniform (non-adaptive) run with the most mean spp, else the run with the most mean spp.
 *
 * Where the reference carries its variances (a statistics EXR given to --reference, or the
 * runs' convergence.csv *_less_ref columns), each final relMSE less the reference's own noise
 * is shown beside the plain one (the ratio of two good runs' plain figures is biased toward 1
 * by the reference's term), and the reference's own relMSE is printed once.
 */
#include <getopt.h>
#include <libgen.h>
#include <limits.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cli.h"
#include "cli_curve.h"
#include "cli_job.h"
#include "mcs_exr.h"
#include "mcs_exr_schema.h"
#include "mcs_log.h"
#include "mcs_metrics.h"
#include "mcs_result_image.h"
#include "mcs_variant.h"

#define CMP_MAX       32 /* runs and images together */
#define CMP_PATH_MAX  4096
#define CMP_LABEL_MAX 64
#define CMP_VARIANT   32
#define CMP_PREFIX    "compare"
#define CMP_COL       10

enum compare_opt { OPT_IMAGE = UCHAR_MAX + 1, OPT_LABEL, OPT_TIME, OPT_REFERENCE, OPT_TARGET };

/* One run (a directory) or one image. */
struct entry {
    const char *path;
    char label[CMP_LABEL_MAX], variant[CMP_VARIANT];
    bool image;
    double time_s;      /* image: its cost */
    struct cli_curve c; /* run: its rows */
    double final_t, final_spp, final_err, final_noisy;
    double final_less; /* final_err less the reference's noise; NaN unknown */
    double ref_relmse; /* the reference's own relMSE; NaN unknown */
    double t_target;   /* time at the target relMSE; −1 never */
};

struct compare_opts {
    struct entry e[CMP_MAX];
    int n;
    const char *reference, *out;
    double target;
    struct mcs_metrics_reference ref; /* read from reference, when given */
};

static void compare_usage(FILE *f)
{
    fprintf(f,
            "usage: mcstat compare DIR... [--image OTHER.exr --label NAME --time S]...\n"
            "                      [--reference REF.exr] [--target-relmse E] [-o PREFIX]\n\n"
            "Compare runs of one scene (each DIR holds a job's fetched outputs) and other\n"
            "images at equal error: a table of each run's final time, spp and relMSE, the\n"
            "time it reaches the target relMSE and its speed-up over the baseline there,\n"
            "and a log-log plot of relMSE against wall time (PREFIX.png, PREFIX.svg; data\n"
            "PREFIX.dat; default ./" CMP_PREFIX ").\n\n"
            "The baseline is the uniform run with the most mean spp (else the run with the\n"
            "most spp); the target is its final noisy relMSE unless --target-relmse is given.\n\n"
            "options:\n"
            "  --image FILE        another image (EXR), measured against --reference\n"
            "  --label NAME        its name in the table (default: the file name)\n"
            "  --time S            its cost in seconds (required with --image)\n"
            "  --reference REF     reference EXR: needed by --image; remeasures each DIR's\n"
            "                      final image too\n"
            "  --target-relmse E   the error at which times are compared\n"
            "  -o, --out PREFIX    where the plot goes\n"
            "  -h, --help          this help\n\n" CLI_EXIT_HELP(
                "failure (unreadable inputs, gnuplot missing or failing)"));
}

static void set_label(struct entry *e, const char *name)
{
    char copy[CMP_PATH_MAX];
    snprintf(copy, sizeof copy, "%s", name);
    snprintf(e->label, sizeof e->label, "%s", name == e->path ? basename(copy) : name);
}

static int add_entry(struct compare_opts *o, const char *path, bool image)
{
    if (o->n == CMP_MAX) {
        mcs_log_error("more than %d runs and images (see 'mcstat compare --help')", CMP_MAX);
        return -1;
    }
    struct entry *e = &o->e[o->n++];
    e->path = path;
    e->image = image;
    e->time_s = -1;
    set_label(e, path);
    return 0;
}

/* One option; 0 or -1 (reported). */
static int take_option(struct compare_opts *o, int ch, const char *v)
{
    struct entry *last = o->n ? &o->e[o->n - 1] : NULL;
    if ((ch == OPT_LABEL || ch == OPT_TIME) && !(last && last->image)) {
        mcs_log_error("--%s must follow --image (see 'mcstat compare --help')",
                      ch == OPT_LABEL ? "label" : "time");
        return -1;
    }
    switch (ch) {
    case OPT_IMAGE:
        return add_entry(o, v, true);
    case OPT_LABEL:
        snprintf(last->label, sizeof last->label, "%s", v);
        return 0;
    case OPT_TIME:
        return cli_parse_positive("--time", v, &last->time_s);
    case OPT_REFERENCE:
        o->reference = v;
        return 0;
    case OPT_TARGET:
        return cli_parse_positive("--target-relmse", v, &o->target);
    default: /* 'o' */
        o->out = v;
        return 0;
    }
}

static int check_opts(const struct compare_opts *o)
{
    int runs = 0;
    for (int i = 0; i < o->n; i++) {
        runs += !o->e[i].image;
        if (o->e[i].image && o->e[i].time_s < 0) {
            mcs_log_error("--image %s needs --time S (see 'mcstat compare --help')", o->e[i].path);
            return -1;
        }
        if (o->e[i].image && !o->reference) {
            mcs_log_error("--image needs --reference (see 'mcstat compare --help')");
            return -1;
        }
    }
    if (runs == 0) {
        mcs_log_error("need at least one run directory (see 'mcstat compare --help')");
        return -1;
    }
    return 0;
}

static int parse_args(int argc, char **argv, struct compare_opts *o)
{
    static const struct option longopts[] = {{"image", required_argument, NULL, OPT_IMAGE},
                                             {"label", required_argument, NULL, OPT_LABEL},
                                             {"time", required_argument, NULL, OPT_TIME},
                                             {"reference", required_argument, NULL, OPT_REFERENCE},
                                             {"target-relmse", required_argument, NULL, OPT_TARGET},
                                             {"out", required_argument, NULL, 'o'},
                                             {"help", no_argument, NULL, 'h'},
                                             {NULL, 0, NULL, 0}};
    memset(o, 0, sizeof *o);
    opterr = 0;
    optind = 1;
    /* '-' first: directories come back as 1 in command-line order, among the options */
    for (int ch; (ch = getopt_long(argc, argv, "-:ho:", longopts, NULL)) != -1;) {
        if (ch == 'h') {
            compare_usage(stdout);
            return 1;
        }
        if (ch == '?' || ch == ':') {
            cli_option_error("compare", ch, argv, longopts);
            return -1;
        }
        if ((ch == 1 ? add_entry(o, optarg, false) : take_option(o, ch, optarg)) != 0)
            return -1;
    }
    return check_opts(o);
}

/* The variant of a run's result.exr (left empty when unreadable: the run is not uniform). */
static void read_variant(struct entry *e)
{
    char path[CMP_PATH_MAX], err[MCS_ERR_LEN];
    struct mcs_result_image img;
    snprintf(path, sizeof path, "%s/result.exr", e->path);
    if (mcs_exr_schema_read_result(path, NULL, &img, err) != MCS_OK)
        return;
    snprintf(e->variant, sizeof e->variant, "%s", img.variant);
    mcs_result_image_fini(&img);
}

/* A run's final figures and its error series (denoised relMSE against wall time). */
static int load_run(struct entry *e, const struct compare_opts *o)
{
    const char *reference = o->reference;
    char csv[CMP_PATH_MAX];
    snprintf(csv, sizeof csv, "%s/convergence.csv", e->path);
    if (cli_curve_read(csv, &e->c) != 0)
        return CLI_EXIT_FAILURE;
    struct cli_curve_row *last = &e->c.row[e->c.n - 1];
    if (reference &&
        cli_curve_remeasure(e->path, &o->ref, reference, last, e->variant, sizeof e->variant) != 0)
        return CLI_EXIT_FAILURE;
    if (!e->variant[0])
        read_variant(e);
    e->final_t = last->wall_s;
    e->final_spp = last->mean_spp;
    e->final_err = last->relmse_denoised;
    e->final_noisy = last->relmse_noisy;
    e->final_less = last->relmse_denoised_less_ref;
    e->ref_relmse = last->reference_relmse;
    if (e->final_err < 0) {
        mcs_log_error("%s: no relMSE measured (submit with --reference, or give --reference)", csv);
        return CLI_EXIT_FAILURE;
    }
    return 0;
}

static int load_image(struct entry *e, const struct compare_opts *o)
{
    char err[MCS_ERR_LEN];
    float *img = NULL;
    uint32_t w, h;
    struct mcs_metrics m;
    const struct mcs_metrics_reference *r = &o->ref;
    int rc = mcs_exr_read_rgb(e->path, NULL, MCS_EXR_RGB_PLANAR, &img, &w, &h, err) == MCS_OK
                 ? 0
                 : CLI_EXIT_FAILURE;
    if (rc != 0)
        mcs_log_error("%s", err);
    else if (mcs_metrics_compare_refvar(img, w, h, r->rgb, r->var, r->width, r->height, &m) !=
             MCS_OK) {
        mcs_log_error("cannot compare %s with %s (sizes?)", e->path, o->reference);
        rc = CLI_EXIT_FAILURE;
    } else {
        e->final_t = e->time_s;
        e->final_err = m.relmse;
        e->final_less = m.relmse_less_ref;
        e->ref_relmse = m.ref_relmse;
        e->final_spp = e->final_noisy = -1;
    }
    free(img);
    return rc;
}

/* The run the others are timed against (see the file comment); -1 when none. */
static int baseline(const struct compare_opts *o)
{
    int best = -1;
    bool best_uniform = false;
    for (int i = 0; i < o->n; i++) {
        const struct entry *e = &o->e[i];
        enum mcs_variant v;
        bool uniform = !e->image && e->variant[0] && mcs_variant_parse(e->variant, &v) &&
                       mcs_variant_info(v)->adaptive == MCS_ADAPTIVE_NONE;
        if (e->image || (best >= 0 && best_uniform && !uniform))
            continue;
        if (best < 0 || (uniform && !best_uniform) || e->final_spp > o->e[best].final_spp) {
            best = i;
            best_uniform = uniform;
        }
    }
    return best;
}

static void time_to_target(struct entry *e, double target)
{
    if (e->image) {
        e->t_target = e->final_err <= target ? e->time_s : -1;
        return;
    }
    e->t_target = -1;
    double *t = malloc(2 * (size_t)e->c.n * sizeof *t);
    if (!t)
        return; /* reported as never reached: a table row, not worth failing the command */
    double *err = t + e->c.n;
    for (uint32_t i = 0; i < e->c.n; i++) {
        t[i] = e->c.row[i].wall_s;
        err[i] = e->c.row[i].relmse_denoised;
    }
    e->t_target = cli_curve_time_to(t, err, e->c.n, target);
    free(t);
}

static void print_table(const struct compare_opts *o, int base, double target)
{
    printf("target relMSE %.4g (%s); baseline %s\n", target,
           o->target > 0 ? "--target-relmse" : "final noisy relMSE of the baseline",
           o->e[base].label);
    printf("%-20s %-10s %*s %*s %*s %*s %*s %*s\n", "run", "variant", CMP_COL, "time s", CMP_COL,
           "mean spp", CMP_COL, "relMSE", CMP_COL, "t@target", CMP_COL, "speed-up", CMP_COL,
           "relMSE-r");
    double tb = o->e[base].t_target;
    for (int i = 0; i < o->n; i++) {
        const struct entry *e = &o->e[i];
        printf("%-20s %-10s", e->label, e->image ? "image" : e->variant[0] ? e->variant : "?");
        cli_curve_print(stdout, CMP_COL, e->final_t);
        cli_curve_print(stdout, CMP_COL, e->final_spp);
        cli_curve_print(stdout, CMP_COL, e->final_err);
        cli_curve_print(stdout, CMP_COL, e->t_target);
        cli_curve_print(stdout, CMP_COL, tb > 0 && e->t_target > 0 ? tb / e->t_target : -1);
        cli_curve_print_signed(stdout, CMP_COL, e->final_less);
        printf("\n");
    }
    printf("(relMSE: denoised, final; t@target: wall time to reach the target, '-' never; "
           "speed-up: baseline's t@target over the run's;\n relMSE-r: relMSE less the "
           "reference's own noise, from its variances, '-' where it has none)\n");
    for (int i = 0; i < o->n; i++)
        if (!isnan(o->e[i].ref_relmse)) {
            printf("reference's own relMSE (from its variances): %.4g\n", o->e[i].ref_relmse);
            break;
        }
}

static int plot(const struct compare_opts *o, const char *prefix, double target)
{
    char dat[CMP_PATH_MAX + sizeof ".dat"];
    snprintf(dat, sizeof dat, "%s.dat", prefix);
    FILE *f = fopen(dat, "w");
    if (!f) {
        mcs_log_error("cannot write %s", dat);
        return CLI_EXIT_FAILURE;
    }
    struct cli_plot_series s[CMP_MAX];
    for (int i = 0; i < o->n; i++) {
        const struct entry *e = &o->e[i];
        fprintf(f, "# %s: wall_s relmse_denoised\n", e->label);
        if (e->image)
            fprintf(f, "%.9g %.9g\n", e->time_s, e->final_err);
        for (uint32_t k = 0; !e->image && k < e->c.n; k++)
            if (e->c.row[k].relmse_denoised > 0 && e->c.row[k].wall_s > 0)
                fprintf(f, "%.9g %.9g\n", e->c.row[k].wall_s, e->c.row[k].relmse_denoised);
        fprintf(f, "\n\n");
        s[i] = (struct cli_plot_series){e->label, e->image ? "points pt 9 ps 2" : "linespoints"};
    }
    if (fclose(f) != 0) {
        mcs_log_error("cannot write %s", dat);
        return CLI_EXIT_FAILURE;
    }
    return cli_plot_loglog(prefix, dat, "wall time (s)", "relMSE (denoised)", s, o->n, target);
}

int cmd_compare(int argc, char **argv)
{
    mcs_log_set_prefix("mcstat compare");
    static struct compare_opts o;
    int rc = parse_args(argc, argv, &o);
    if (rc != 0)
        return rc > 0 ? CLI_EXIT_OK : CLI_EXIT_USAGE;
    const int read = o.reference ? cli_curve_reference_read(o.reference, &o.ref) : 0;
    rc = read;
    for (int i = 0; i < o.n && rc == 0; i++)
        rc = o.e[i].image ? load_image(&o.e[i], &o) : load_run(&o.e[i], &o);
    int base = rc == 0 ? baseline(&o) : -1;
    double target = o.target > 0 ? o.target : base >= 0 ? o.e[base].final_noisy : -1;
    if (rc == 0 && !(target > 0)) {
        mcs_log_error("no target relMSE: the baseline %s has no noisy relMSE (give "
                      "--target-relmse)",
                      o.e[base].label);
        rc = CLI_EXIT_FAILURE;
    }
    for (int i = 0; rc == 0 && i < o.n; i++)
        time_to_target(&o.e[i], target);
    if (rc == 0) {
        print_table(&o, base, target);
        rc = plot(&o, o.out ? o.out : CMP_PREFIX, target);
    }
    if (rc == 0)
        printf("plot: %s.png %s.svg\n", o.out ? o.out : CMP_PREFIX, o.out ? o.out : CMP_PREFIX);
    for (int i = 0; i < o.n; i++)
        cli_curve_free(&o.e[i].c);
    if (o.reference && read == 0)
        mcs_metrics_reference_fini(&o.ref);
    return rc;
}
