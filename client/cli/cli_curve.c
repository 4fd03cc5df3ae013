/*
 * cli_curve: convergence.csv rows and gnuplot log-log plots.
 */
#include "cli_curve.h"

#include <errno.h>
#include <math.h>
#include <spawn.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>

#include "cli.h"
#include "mcs_exr.h"
#include "mcs_exr_schema.h"
#include "mcs_log.h"
#include "mcs_metrics.h"
#include "mcs_result_image.h"

#define CSV_LINE_MAX   2048 /* bytes of one line */
#define CSV_COLS_MAX   64
#define PATH_BUF       4096
#define PLOT_SIZE      "900,560"
#define CURVE_ROWS_MIN 16

extern char **environ;

/* Columns read, by header name, in the order of struct cli_curve_row's fields; from
 * FIRST_SIGNED on they may be negative and read as NaN when absent. */
static const char *const col_names[] = {"iteration",
                                        "wall_s",
                                        "mean_spp",
                                        "relmse_estimate",
                                        "relmse_noisy",
                                        "relmse_denoised",
                                        "mse_noisy",
                                        "mse_denoised",
                                        "smape_noisy",
                                        "smape_denoised",
                                        "relmse_noisy_less_ref",
                                        "relmse_denoised_less_ref",
                                        "reference_relmse"};
#define NCOLS        (sizeof col_names / sizeof col_names[0])
#define FIRST_SIGNED 10
_Static_assert(NCOLS * sizeof(double) == sizeof(struct cli_curve_row), "one column per field");

/* Split line in place at commas into at most max fields; returns how many. */
static int split(char *line, char **field, int max)
{
    int n = 0;
    line[strcspn(line, "\r\n")] = '\0';
    for (char *p = line; n < max;) {
        field[n++] = p;
        p = strchr(p, ',');
        if (!p)
            break;
        *p++ = '\0';
    }
    return n;
}

/* Map each wanted column to its index in the header (−1: absent). */
static void map_header(char *line, int idx[NCOLS])
{
    char *field[CSV_COLS_MAX];
    int n = split(line, field, CSV_COLS_MAX);
    for (size_t k = 0; k < NCOLS; k++) {
        idx[k] = -1;
        for (int i = 0; i < n; i++)
            if (strcmp(field[i], col_names[k]) == 0)
                idx[k] = i;
    }
}

static int parse_row(char *line, const int idx[NCOLS], struct cli_curve_row *r)
{
    char *field[CSV_COLS_MAX];
    int n = split(line, field, CSV_COLS_MAX);
    double *v = (double *)r;
    for (size_t k = 0; k < NCOLS; k++) {
        v[k] = k >= FIRST_SIGNED ? NAN : CLI_CURVE_NONE;
        if (idx[k] < 0 || idx[k] >= n || field[idx[k]][0] == '\0')
            continue;
        char *end;
        v[k] = strtod(field[idx[k]], &end);
        if (*end != '\0' || !isfinite(v[k]))
            return -1;
    }
    return 0;
}

static int grow(struct cli_curve *c, uint32_t *cap)
{
    if (c->n < *cap)
        return 0;
    uint32_t ncap = *cap ? 2 * *cap : CURVE_ROWS_MIN;
    struct cli_curve_row *r = realloc(c->row, ncap * sizeof *r);
    if (!r)
        return -1;
    c->row = r;
    *cap = ncap;
    return 0;
}

int cli_curve_read(const char *path, struct cli_curve *c)
{
    memset(c, 0, sizeof *c);
    FILE *f = fopen(path, "r");
    char line[CSV_LINE_MAX];
    if (!f) {
        mcs_log_error("cannot open %s: %s", path, strerror(errno));
        return CLI_EXIT_FAILURE;
    }
    int idx[NCOLS];
    int rc = fgets(line, sizeof line, f) ? 0 : -1;
    if (rc == 0)
        map_header(line, idx);
    if (rc != 0 || idx[1] < 0 || idx[2] < 0) {
        mcs_log_error("%s: not a convergence.csv (no wall_s and mean_spp columns)", path);
        fclose(f);
        return CLI_EXIT_FAILURE;
    }
    uint32_t cap = 0, lineno = 1;
    while (rc == 0 && fgets(line, sizeof line, f)) {
        lineno++;
        if (line[0] == '\n' || line[0] == '#')
            continue;
        if (grow(c, &cap) != 0 || parse_row(line, idx, &c->row[c->n]) != 0) {
            mcs_log_error("%s:%u: not a row of numbers (or out of memory)", path, lineno);
            rc = -1;
            break;
        }
        c->n++;
    }
    fclose(f);
    if (rc == 0 && c->n == 0) {
        mcs_log_error("%s: no rows", path);
        rc = -1;
    }
    if (rc != 0)
        cli_curve_free(c);
    return rc == 0 ? 0 : CLI_EXIT_FAILURE;
}

void cli_curve_free(struct cli_curve *c)
{
    free(c->row);
    c->row = NULL;
    c->n = 0;
}

double cli_curve_time_to(const double *t, const double *e, uint32_t n, double target)
{
    int prev = -1;
    for (uint32_t i = 0; i < n; i++) {
        if (e[i] < 0)
            continue;
        if (e[i] <= target * (1 + CLI_CURVE_REACH_RTOL)) {
            if (prev < 0 || t[prev] <= 0 || t[i] <= 0 || e[i] <= 0 || e[prev] <= e[i])
                return t[i];
            /* log-log straight line between the last point above and this one */
            double a = log(e[prev] / target) / log(e[prev] / e[i]);
            return exp(log(t[prev]) + a * (log(t[i]) - log(t[prev])));
        }
        prev = (int)i;
    }
    return -1;
}

int cli_curve_reference_read(const char *path, struct mcs_metrics_reference *ref)
{
    char err[MCS_ERR_LEN] = "";
    mcs_result r = mcs_metrics_reference_read(path, ref, err);
    if (r != MCS_OK) {
        mcs_log_error("%s", err[0] ? err : mcs_strerror(r));
        return CLI_EXIT_FAILURE;
    }
    if (!ref->var)
        mcs_log_warn("no figures less the reference's noise: %s", ref->why_no_var);
    return 0;
}

int cli_curve_remeasure(const char *dir, const struct mcs_metrics_reference *ref,
                        const char *ref_path, struct cli_curve_row *last, char *variant,
                        size_t variant_size)
{
    char path[PATH_BUF], err[MCS_ERR_LEN];
    snprintf(path, sizeof path, "%s/result.exr", dir);
    struct mcs_result_image img;
    if (mcs_exr_schema_read_result(path, NULL, &img, err) != MCS_OK) {
        mcs_log_error("%s", err);
        return CLI_EXIT_FAILURE;
    }
    struct mcs_metrics mn, md;
    const uint32_t rw = ref->width, rh = ref->height;
    mcs_result r = img.noisy ? mcs_metrics_compare_refvar(img.noisy, img.width, img.height,
                                                          ref->rgb, ref->var, rw, rh, &mn)
                             : MCS_ERR_NOT_FOUND;
    if (r == MCS_OK)
        r = mcs_metrics_compare_refvar(img.rgb, img.width, img.height, ref->rgb, ref->var, rw, rh,
                                       &md);
    if (variant)
        snprintf(variant, variant_size, "%s", img.variant);
    mcs_result_image_fini(&img);
    if (r != MCS_OK) {
        mcs_log_error("cannot measure %s against %s: %s", path, ref_path,
                      img.noisy ? mcs_strerror(r) : "no noisy layer");
        return CLI_EXIT_FAILURE;
    }
    *last = (struct cli_curve_row){last->iteration,
                                   last->wall_s,
                                   last->mean_spp,
                                   last->relmse_est,
                                   mn.relmse,
                                   md.relmse,
                                   mn.mse,
                                   md.mse,
                                   mn.smape,
                                   md.smape,
                                   mn.relmse_less_ref,
                                   md.relmse_less_ref,
                                   md.ref_relmse};
    return 0;
}

void cli_curve_print(FILE *f, int width, double v)
{
    if (v < 0)
        fprintf(f, " %*s", width, "-");
    else
        fprintf(f, " %*.4g", width, v);
}

void cli_curve_print_signed(FILE *f, int width, double v)
{
    if (isnan(v))
        fprintf(f, " %*s", width, "-");
    else
        fprintf(f, " %*.4g", width, v);
}

/* gnuplot strings are single-quoted here; a quote in a title or path would end one. */
static int quotable(const char *s)
{
    if (!strchr(s, '\''))
        return 1;
    mcs_log_error("cannot plot '%s': a name with a single quote", s);
    return 0;
}

static int write_script(const char *gp, const char *prefix, const char *dat, const char *xlabel,
                        const char *ylabel, const struct cli_plot_series *s, int nseries,
                        double target)
{
    FILE *f = fopen(gp, "w");
    if (!f) {
        mcs_log_error("cannot write %s: %s", gp, strerror(errno));
        return CLI_EXIT_FAILURE;
    }
    fprintf(f, "# drawn by mcstat; rerun with: gnuplot %s\n", gp);
    fprintf(f, "set terminal svg size " PLOT_SIZE " dynamic\nset output '%s.svg'\n", prefix);
    fprintf(f, "set logscale xy\nset grid\nset key outside right top\n");
    fprintf(f, "set xlabel '%s'\nset ylabel '%s'\nplot ", xlabel, ylabel);
    for (int i = 0; i < nseries; i++)
        fprintf(f, "%s'%s' index %d using 1:2 with %s title '%s'", i ? ", \\\n     " : "", dat, i,
                s[i].style, s[i].title);
    if (target > 0)
        fprintf(f, ", \\\n     %.9g with lines dt 2 lc rgb 'gray40' title 'target %.3g'", target,
                target);
    fprintf(f, "\nset terminal png size " PLOT_SIZE "\nset output '%s.png'\nreplot\n", prefix);
    return fclose(f) == 0 ? 0 : CLI_EXIT_FAILURE;
}

static int run_gnuplot(const char *gp)
{
    char *argv[] = {"gnuplot", (char *)gp, NULL};
    pid_t pid;
    int err = posix_spawnp(&pid, "gnuplot", NULL, NULL, argv, environ);
    if (err == ENOENT) {
        mcs_log_error("gnuplot is not installed (Debian package gnuplot-nox, see config/deps.sh); "
                      "the plot script is %s",
                      gp);
        return CLI_EXIT_FAILURE;
    }
    int status = 0;
    if (err != 0 || waitpid(pid, &status, 0) != pid) {
        mcs_log_error("cannot run gnuplot: %s", strerror(err ? err : errno));
        return CLI_EXIT_FAILURE;
    }
    if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
        mcs_log_error("gnuplot failed on %s", gp);
        return CLI_EXIT_FAILURE;
    }
    return 0;
}

int cli_plot_loglog(const char *prefix, const char *dat, const char *xlabel, const char *ylabel,
                    const struct cli_plot_series *s, int nseries, double target)
{
    char gp[PATH_BUF];
    if (snprintf(gp, sizeof gp, "%s.gp", prefix) >= (int)sizeof gp) {
        mcs_log_error("output prefix %s is too long", prefix);
        return CLI_EXIT_FAILURE;
    }
    if (!quotable(prefix) || !quotable(dat))
        return CLI_EXIT_FAILURE;
    for (int i = 0; i < nseries; i++)
        if (!quotable(s[i].title))
            return CLI_EXIT_FAILURE;
    int rc = write_script(gp, prefix, dat, xlabel, ylabel, s, nseries, target);
    return rc == 0 ? run_gnuplot(gp) : rc;
}
