/*
 * outputs: result layers, paths and convergence.csv of a job.
 *
 * convergence.csv's last five columns are the error less the reference's own noise (README
 * "Outputs"): the reference's term mean v_r / (r² + 0.01) does not depend on the test image,
 * so each row's corrected relMSE is its plain one less the job's reference_relmse (MSE alike),
 * as mcs_metrics_compute_refvar computes it up to rounding. They are empty where the row was
 * not measured or the reference carries no variances.
 */
#include "outputs.h"

#include <jansson.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "mcs_outfile.h"
#include "mcs_png.h"

#define CSV_LINE_MAX 512 /* bytes of one convergence.csv line */
#define METRIC_TEXT  32  /* bytes of one printed metric */
#define LEFT_OUT_COLOUR "colour" /* left_out entry of a grey scene's job: R alone on the wire */
#define LEFT_OUT_SEP    "; "     /* between the reasons of left_out_why */

static const char csv_header[] = "iteration,wall_s,render_s,transfer_s,merge_s,denoise_s,"
                                 "budget_s,checkpoint_s,mean_spp,relmse_estimate,"
                                 "relmse_noisy,relmse_denoised,mse_noisy,mse_denoised,"
                                 "smape_noisy,smape_denoised,relmse_noisy_less_ref,"
                                 "relmse_denoised_less_ref,mse_noisy_less_ref,"
                                 "mse_denoised_less_ref,reference_relmse\n";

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

#define LESS_REF_COLS 5 /* the columns less the reference's noise, and its own relMSE */

/* Row r's figures less the reference's noise (may be < 0: printed as they are), empty when r
 * was not measured or the reference's own error is unknown (NaN). */
static void fmt_less_ref(const struct job *j, const struct job_iter_row *r,
                         char m[LESS_REF_COLS][METRIC_TEXT])
{
    const bool known = r->relmse_noisy >= 0 && !isnan(j->ref_relmse);
    const double v[LESS_REF_COLS] = {r->relmse_noisy - j->ref_relmse,
                                     r->relmse_denoised - j->ref_relmse, r->mse_noisy - j->ref_mse,
                                     r->mse_denoised - j->ref_mse, j->ref_relmse};
    for (int k = 0; k < LESS_REF_COLS; k++) {
        if (known)
            snprintf(m[k], METRIC_TEXT, "%.9g", v[k]);
        else
            m[k][0] = '\0';
    }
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
        char less[LESS_REF_COLS][METRIC_TEXT];
        for (size_t k = 0; k < sizeof measured / sizeof measured[0]; k++)
            fmt_metric(m[k], sizeof m[k], measured[k]);
        fmt_less_ref(j, r, less);
        len += (size_t)snprintf(
            text + len, cap - len,
            "%u,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.9g,%s,%s,%s,%s,%s,%s,%s,%s,%s,%s,%s\n",
            r->iteration, r->wall_s, r->render_s, r->transfer_s, r->merge_s, r->denoise_s,
            r->budget_s, r->checkpoint_s, r->mean_spp, r->relmse_est, m[0], m[1], m[2], m[3], m[4],
            m[5], less[0], less[1], less[2], less[3], less[4]);
    }
    mcs_result rc = mcs_outfile_write_all(path, text, len, err);
    free(text);
    return rc == MCS_OK ? outputs_write_bytes(j, err) : rc;
}

static const struct {
    uint32_t bit;
    const char *name;
} feature_names[] = {{MCS_FEATURE_ALBEDO, "albedo"},
                     {MCS_FEATURE_NORMAL, "normal"},
                     {MCS_FEATURE_DEPTH, "depth"}};

static json_t *feature_list(uint32_t mask)
{
    json_t *a = json_array();
    for (size_t k = 0; k < sizeof feature_names / sizeof feature_names[0]; k++)
        if (mask & feature_names[k].bit)
            json_array_append_new(a, json_string(feature_names[k].name));
    return a;
}

/* The size of stats.exr per pixel, or a negative number while it does not exist. */
static double stored_per_pixel(const struct job *j)
{
    char path[MCS_OUTFILE_PATH_MAX];
    struct stat st;
    if (outputs_path(j, OUTPUTS_STATS, path, sizeof path) != MCS_OK || stat(path, &st) != 0)
        return -1.0;
    return (double)st.st_size / ((double)j->spec.width * j->spec.height);
}

/*
 * "left_out" (features, then "colour" for a grey scene's single channel) and "left_out_why"
 * (the reasons in the same order, joined by LEFT_OUT_SEP) of job j into o.
 */
static void left_out_json(const struct job *j, json_t *o)
{
    /* The noisy variant carries no features at all: only a denoising layout leaves some out. */
    const bool filters = mcs_variant_info(j->spec.variant) &&
                         j->spec.variant != MCS_VARIANT_NOISY;
    const bool grey = job_spec_channels(&j->spec) == MCS_LAYOUT_CHANNELS_R;
    json_t *list = feature_list(filters ? j->spec.features_off : 0);
    if (grey)
        json_array_append_new(list, json_string(LEFT_OUT_COLOUR));
    const char *features_why = !filters ? "the variant filters nothing"
                               : j->spec.features_off ? j->spec.features_why
                                                      : "";
    char why[2 * JOB_WHY_MAX + sizeof LEFT_OUT_SEP];
    snprintf(why, sizeof why, "%s%s%s", features_why,
             grey && features_why[0] ? LEFT_OUT_SEP : "", grey ? j->spec.channels_why : "");
    json_object_set_new(o, "left_out", list);
    json_object_set_new(o, "left_out_why", json_string(why));
}

json_t *outputs_bytes_json(const struct job *j)
{
    json_t *o = json_object();
    json_object_set_new(o, "layout", json_string(j->layout.name));
    json_object_set_new(o, "planes", json_integer(j->layout.nplanes));
    json_object_set_new(o, "features", feature_list(j->layout.features));
    left_out_json(j, o);
    json_object_set_new(o, "wire_raw_per_pixel",
                        json_integer((json_int_t)mcs_layout_bytes_f64(&j->layout)));
    if (j->wire_pixel_results)
        json_object_set_new(o, "wire_received_per_pixel",
                            json_real((double)j->wire_bytes / (double)j->wire_pixel_results));
    json_object_set_new(o, "wire_received_bytes", json_integer((json_int_t)j->wire_bytes));
    json_object_set_new(o, "stored_f32_per_pixel",
                        json_integer((json_int_t)mcs_layout_bytes_f32(&j->layout)));
    const double stored = stored_per_pixel(j);
    if (stored >= 0)
        json_object_set_new(o, "stored_exr_per_pixel", json_real(stored));
    return o;
}

mcs_result outputs_write_bytes(const struct job *j, char err[MCS_ERR_LEN])
{
    char path[MCS_OUTFILE_PATH_MAX];
    if (outputs_path(j, OUTPUTS_BYTES, path, sizeof path) != MCS_OK)
        return mcs_fail(err, MCS_ERR_TOO_BIG, "job directory path too long");
    json_t *o = outputs_bytes_json(j);
    char *text = o ? json_dumps(o, JSON_INDENT(2)) : NULL;
    json_decref(o);
    if (!text)
        return MCS_ERR_OUT_OF_MEMORY;
    mcs_result rc = mcs_outfile_write_all(path, text, strlen(text), err);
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
