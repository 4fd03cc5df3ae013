/*
 * outputs: result layers, paths and convergence.csv of a job.
 */
#include "outputs.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "mcs_outfile.h"
#include "mcs_png.h"

#define CSV_LINE_MAX 512 /* bytes of one convergence.csv line */
#define METRIC_TEXT  32  /* bytes of one printed metric */

static const char csv_header[] = "iteration,wall_s,render_s,transfer_s,merge_s,denoise_s,"
                                 "budget_s,checkpoint_s,mean_spp,relmse_estimate,"
                                 "relmse_noisy,relmse_denoised,mse_noisy,mse_denoised,"
                                 "smape_noisy,smape_denoised\n";

mcs_result outputs_path(const struct job *j, const char *name, char *buf, size_t size)
{
    int n = snprintf(buf, size, "%s/%s", j->dir, name);
    return n < 0 || (size_t)n >= size ? MCS_ERR_TOO_BIG : MCS_OK;
}

static void fmt_metric(char *buf, size_t size, double v)
{
    if (v < 0)
        buf[0] = '\0';
    else
        snprintf(buf, size, "%.9g", v);
}

mcs_result outputs_write_convergence(const struct job *j, const struct job_iter_row *rows,
                                     uint32_t nrows, char err[MCS_ERR_LEN])
{
    char path[MCS_OUTFILE_PATH_MAX];
    if (outputs_path(j, OUTPUTS_CONVERGENCE, path, sizeof path) != MCS_OK)
        return mcs_fail(err, MCS_ERR_TOO_BIG, "job directory path too long");
    size_t cap = sizeof csv_header + (size_t)nrows * CSV_LINE_MAX;
    char *text = malloc(cap);
    if (!text)
        return MCS_ERR_OUT_OF_MEMORY;
    size_t len = (size_t)snprintf(text, cap, "%s", csv_header);
    for (uint32_t i = 0; i < nrows; i++) {
        const struct job_iter_row *r = &rows[i];
        const double measured[] = {r->relmse_noisy, r->relmse_denoised, r->mse_noisy,
                                   r->mse_denoised, r->smape_noisy,     r->smape_denoised};
        char m[sizeof measured / sizeof measured[0]][METRIC_TEXT];
        for (size_t k = 0; k < sizeof measured / sizeof measured[0]; k++)
            fmt_metric(m[k], sizeof m[k], measured[k]);
        len += (size_t)snprintf(
            text + len, cap - len,
            "%u,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.9g,%s,%s,%s,%s,%s,%s\n", r->iteration,
            r->wall_s, r->render_s, r->transfer_s, r->merge_s, r->denoise_s, r->budget_s,
            r->checkpoint_s, r->mean_spp, r->relmse_est, m[0], m[1], m[2], m[3], m[4], m[5]);
    }
    mcs_result rc = mcs_outfile_write_all(path, text, len, err);
    free(text);
    return rc;
}

/* dir/name of job j into path (MCS_OUTFILE_PATH_MAX bytes); MCS_ERR_TOO_BIG reported. */
static mcs_result job_file(const struct job *j, const char *name, char *path, char err[MCS_ERR_LEN])
{
    if (outputs_path(j, name, path, MCS_OUTFILE_PATH_MAX) != MCS_OK)
        return mcs_fail(err, MCS_ERR_TOO_BIG, "job directory path too long");
    return MCS_OK;
}

mcs_result outputs_write_preview(const struct job *j, const float *rgb, uint32_t w, uint32_t h,
                                 char err[MCS_ERR_LEN])
{
    char path[MCS_OUTFILE_PATH_MAX];
    mcs_result rc = job_file(j, OUTPUTS_PREVIEW, path, err);
    return rc == MCS_OK ? mcs_png_write_preview(path, rgb, w, h, err) : rc;
}

mcs_result outputs_write_spp(const struct job *j, const uint64_t *count, uint32_t w, uint32_t h,
                             char err[MCS_ERR_LEN])
{
    char path[MCS_OUTFILE_PATH_MAX];
    mcs_result rc = job_file(j, OUTPUTS_SPP, path, err);
    return rc == MCS_OK ? mcs_png_write_heatmap(path, count, w, h, err) : rc;
}
