/*
 * cli_curve: what `mcstat report` and `mcstat compare` share — a job's convergence.csv read
 * into error-against-time rows (columns found by their header names, README "Outputs"), and
 * log-log plots drawn by gnuplot run as a child process.
 *
 * Errors are reported through mcs_log and returned as CLI_EXIT_FAILURE; nothing exits.
 */
#ifndef CLI_CURVE_H
#define CLI_CURVE_H

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

#include "mcs_metrics.h"

#define CLI_CURVE_NONE (-1.0) /* a figure not measured (an empty CSV field) */

/**
 * One convergence.csv row; figures not measured are CLI_CURVE_NONE, except the three less
 * the reference's noise (README "Outputs"), which may be negative and are NaN when absent.
 */
struct cli_curve_row {
    double iteration, wall_s, mean_spp, relmse_est;
    double relmse_noisy, relmse_denoised, mse_noisy, mse_denoised, smape_noisy, smape_denoised;
    double relmse_noisy_less_ref, relmse_denoised_less_ref; /* NaN: not in the file */
    double reference_relmse; /* the reference's own relMSE; NaN: unknown */
};

/** A run's rows, in file order. */
struct cli_curve {
    struct cli_curve_row *row;
    uint32_t n;
};

/** Read path (a convergence.csv) into *c; 0 or CLI_EXIT_FAILURE. cli_curve_free on success. */
int cli_curve_read(const char *path, struct cli_curve *c);

void cli_curve_free(struct cli_curve *c);

/**
 * Read the reference EXR at path into *ref (mcs_metrics_reference_read); when it carries no
 * variances, say so once on stderr (the figures less its noise are then left out). 0 or
 * CLI_EXIT_FAILURE (reported); on success mcs_metrics_reference_fini is mandatory.
 */
int cli_curve_reference_read(const char *path, struct mcs_metrics_reference *ref);

/**
 * Measure dir/result.exr (its noisy layer and its denoised image) against the reference ref
 * (read from ref_path, named in errors) and put relMSE, MSE and SMAPE, and with the
 * reference's variances the relMSE less its noise and its own relMSE, into *last (its time
 * and spp kept); the result's variant name into variant (may be NULL). 0 or CLI_EXIT_FAILURE
 * (reported).
 */
int cli_curve_remeasure(const char *dir, const struct mcs_metrics_reference *ref,
                        const char *ref_path, struct cli_curve_row *last, char *variant,
                        size_t variant_size);

/*
 * Relative slack of "reaches the target": the same error measured twice (convergence.csv's
 * row, written with 9 digits from one measurement, against a remeasurement of result.exr)
 * differs in its last digits, and the baseline must reach its own final error.
 */
#define CLI_CURVE_REACH_RTOL 1e-6

/**
 * Time at which the series (t[i], e[i]), i < n, first reaches err ≤ target·(1 + RTOL), interpolated
 * log-log between the two points around the crossing (a point at or below the target at
 * the first measurement gives its own time). Points with e < 0 are skipped. −1: never.
 */
double cli_curve_time_to(const double *t, const double *e, uint32_t n, double target);

/** One series of a plot: its data block's index in the data file and its title. */
struct cli_plot_series {
    const char *title;
    const char *style; /* gnuplot "with" clause, e.g. "linespoints pt 7" */
};

/**
 * Draw a log-log plot of the data file `dat` (blank-line-separated blocks, columns x y, one
 * block per series, in order) into prefix.png and prefix.svg with gnuplot; the script is kept
 * as prefix.gp. target > 0 draws a horizontal line at it. 0 or CLI_EXIT_FAILURE; a missing
 * gnuplot is reported as such.
 */
int cli_plot_loglog(const char *prefix, const char *dat, const char *xlabel, const char *ylabel,
                    const struct cli_plot_series *s, int nseries, double target);

/** Print v as "%.4g" in a field of `width`, or "-" when v < 0. */
void cli_curve_print(FILE *f, int width, double v);

/** Print v as "%.4g" in a field of `width`, or "-" when v is NaN (a figure that may be < 0). */
void cli_curve_print_signed(FILE *f, int width, double v);

#endif
