/*
 * mcstat report: one job's error against run time — the table of its convergence.csv (time,
 * mean spp, estimated relMSE, relMSE/MSE/SMAPE of the noisy and the denoised image where
 * measured) and a log-log plot of relMSE against wall time (gnuplot: PREFIX.png, PREFIX.svg,
 * with its data PREFIX.dat and script PREFIX.gp). With --reference the final image of the
 * directory (result.exr: its noisy layer and its denoised image) is measured again against
 * that reference and replaces the last row's figures. Where the reference carries its
 * variances (convergence.csv's *_less_ref columns, or a statistics EXR given to --reference),
 * the relMSE less the reference's own noise is shown beside the plain one and plotted, and the
 * reference's own relMSE is printed once.
 */
#include <getopt.h>
#include <limits.h>
#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "cli.h"
#include "cli_curve.h"
#include "mcs_metrics.h"
#include "mcs_log.h"

#define REPORT_PATH_MAX 4096
#define REPORT_PREFIX   "report"
#define REPORT_COL      10 /* width of a figure in the table */
#define REPORT_SIGNED   2  /* the last columns: less the reference's noise, may be < 0 */

enum report_opt { OPT_REFERENCE = UCHAR_MAX + 1, OPT_OUT };

struct report_opts {
    const char *dir, *reference, *out;
};

static void report_usage(FILE *f)
{
    fprintf(f,
            "usage: mcstat report DIR [--reference REF.exr] [-o PREFIX]\n\n"
            "Print the error against run time of a job's outputs in DIR (as 'mcstat fetch'\n"
            "writes them: convergence.csv, result.exr) and plot relMSE against wall time on\n"
            "log-log axes with gnuplot into PREFIX.png and PREFIX.svg (default\n"
            "DIR/" REPORT_PREFIX "; the plotted rows in PREFIX.dat, the script in PREFIX.gp).\n\n"
            "options:\n"
            "  --reference REF.exr  measure DIR/result.exr (noisy and denoised) against REF\n"
            "                       and use it for the last row\n"
            "  -o, --out PREFIX     where the plot goes\n"
            "  -h, --help           this help\n\n" CLI_EXIT_HELP(
                "failure (unreadable inputs, gnuplot missing or failing)"));
}

static int parse_args(int argc, char **argv, struct report_opts *o)
{
    static const struct option longopts[] = {{"reference", required_argument, NULL, OPT_REFERENCE},
                                             {"out", required_argument, NULL, 'o'},
                                             {"help", no_argument, NULL, 'h'},
                                             {NULL, 0, NULL, 0}};
    memset(o, 0, sizeof *o);
    opterr = 0;
    optind = 1;
    for (int ch; (ch = getopt_long(argc, argv, ":ho:", longopts, NULL)) != -1;) {
        if (ch == 'h') {
            report_usage(stdout);
            return 1;
        }
        if (ch == OPT_REFERENCE)
            o->reference = optarg;
        else if (ch == 'o')
            o->out = optarg;
        else {
            cli_option_error("report", ch, argv, longopts);
            return -1;
        }
    }
    if (optind < argc)
        o->dir = argv[optind++];
    if (!o->dir) {
        mcs_log_error("need a directory (see 'mcstat report --help')");
        return -1;
    }
    if (optind < argc) {
        mcs_log_error("unexpected argument '%s' (see 'mcstat report --help')", argv[optind]);
        return -1;
    }
    return 0;
}

/* The reference's own relMSE of the last row that has it; NaN when none does. */
static double reference_relmse(const struct cli_curve *c)
{
    for (uint32_t i = c->n; i-- > 0;)
        if (!isnan(c->row[i].reference_relmse))
            return c->row[i].reference_relmse;
    return NAN;
}

static void print_table(const struct cli_curve *c)
{
    static const char *const head[] = {"time s",   "mean spp",   "est relMSE", "relMSE n",
                                       "relMSE d", "MSE n",      "MSE d",      "SMAPE n",
                                       "SMAPE d",  "relMSE n-r", "relMSE d-r"};
    printf("%9s", "iteration");
    for (size_t k = 0; k < sizeof head / sizeof head[0]; k++)
        printf(" %*s", REPORT_COL, head[k]);
    printf("\n");
    for (uint32_t i = 0; i < c->n; i++) {
        const struct cli_curve_row *r = &c->row[i];
        const double v[] = {r->wall_s,
                            r->mean_spp,
                            r->relmse_est,
                            r->relmse_noisy,
                            r->relmse_denoised,
                            r->mse_noisy,
                            r->mse_denoised,
                            r->smape_noisy,
                            r->smape_denoised,
                            r->relmse_noisy_less_ref,
                            r->relmse_denoised_less_ref};
        const size_t nv = sizeof v / sizeof v[0];
        printf("%9.0f", r->iteration);
        for (size_t k = 0; k < nv; k++)
            (k + REPORT_SIGNED < nv ? cli_curve_print : cli_curve_print_signed)(stdout, REPORT_COL,
                                                                                v[k]);
        printf("\n");
    }
    printf("(n: noisy mean, d: denoised; relMSE, MSE, SMAPE against the reference, '-' where "
           "not measured; est: the daemon's estimate of the noisy relMSE from the variances;\n"
           " -r: less the reference's own noise, from its variances, '-' where it has none)\n");
    const double own = reference_relmse(c);
    if (!isnan(own))
        printf("reference's own relMSE (from its variances): %.4g\n", own);
}

/* One data block (wall_s, figure) of the rows where the figure was measured; rows written. */
static int write_block(FILE *f, const struct cli_curve *c, size_t field, const char *name)
{
    int n = 0;
    fprintf(f, "# %s: wall_s relmse mean_spp\n", name);
    for (uint32_t i = 0; i < c->n; i++) {
        double v = ((const double *)&c->row[i])[field];
        if (v > 0 && c->row[i].wall_s > 0) {
            fprintf(f, "%.9g %.9g %.9g\n", c->row[i].wall_s, v, c->row[i].mean_spp);
            n++;
        }
    }
    fprintf(f, "\n\n");
    return n;
}

static int plot(const struct cli_curve *c, const char *prefix)
{
    char dat[REPORT_PATH_MAX + sizeof ".dat"];
    snprintf(dat, sizeof dat, "%s.dat", prefix);
    FILE *f = fopen(dat, "w");
    if (!f) {
        mcs_log_error("cannot write %s", dat);
        return CLI_EXIT_FAILURE;
    }
    static const struct {
        size_t field;
        struct cli_plot_series s;
    } all[] = {
        {offsetof(struct cli_curve_row, relmse_noisy) / sizeof(double),
         {"noisy relMSE", "linespoints pt 7"}},
        {offsetof(struct cli_curve_row, relmse_denoised) / sizeof(double),
         {"denoised relMSE", "linespoints pt 5"}},
        {offsetof(struct cli_curve_row, relmse_est) / sizeof(double),
         {"estimated noisy relMSE", "lines dt 3"}},
        {offsetof(struct cli_curve_row, relmse_denoised_less_ref) / sizeof(double),
         {"denoised relMSE less the reference noise", "linespoints pt 4 dt 2"}},
    };
    struct cli_plot_series used[sizeof all / sizeof all[0]];
    int nused = 0;
    for (size_t k = 0; k < sizeof all / sizeof all[0]; k++) {
        long at = ftell(f);
        if (write_block(f, c, all[k].field, all[k].s.title) > 0)
            used[nused++] = all[k].s;
        else
            fseek(f, at, SEEK_SET); /* an empty block would leave gnuplot a plot of nothing */
    }
    long end = ftell(f);
    if (fclose(f) != 0 || truncate(dat, end) != 0 || nused == 0) {
        mcs_log_error(nused ? "cannot write %s" : "%s: no row to plot", dat);
        return CLI_EXIT_FAILURE;
    }
    return cli_plot_loglog(prefix, dat, "wall time (s)", "relMSE", used, nused, 0);
}

int cmd_report(int argc, char **argv)
{
    mcs_log_set_prefix("mcstat report");
    struct report_opts o;
    int rc = parse_args(argc, argv, &o);
    if (rc != 0)
        return rc > 0 ? CLI_EXIT_OK : CLI_EXIT_USAGE;
    char csv[REPORT_PATH_MAX], prefix[REPORT_PATH_MAX];
    snprintf(csv, sizeof csv, "%s/convergence.csv", o.dir);
    if (o.out)
        snprintf(prefix, sizeof prefix, "%s", o.out);
    else
        snprintf(prefix, sizeof prefix, "%s/" REPORT_PREFIX, o.dir);
    struct cli_curve c;
    if (cli_curve_read(csv, &c) != 0)
        return CLI_EXIT_FAILURE;
    if (o.reference) {
        struct mcs_metrics_reference ref;
        const int read = cli_curve_reference_read(o.reference, &ref);
        rc = read == 0 ? cli_curve_remeasure(o.dir, &ref, o.reference, &c.row[c.n - 1], NULL, 0)
                       : read;
        if (read == 0)
            mcs_metrics_reference_fini(&ref);
    }
    if (rc == 0) {
        print_table(&c);
        rc = plot(&c, prefix);
    }
    if (rc == 0)
        printf("plot: %s.png %s.svg (data %s.dat)\n", prefix, prefix, prefix);
    cli_curve_free(&c);
    return rc;
}
