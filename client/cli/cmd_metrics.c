/*
 * mcstat metrics: the error of an image against a reference (lib/mcs_metrics).
 *
 * Reads the colour (R, G, B, or a grey Y) of two EXR files, box-downsamples the larger when
 * its size is a whole multiple of the other's (references are usually rendered at reduced
 * resolution), and prints relMSE, MSE, RMSE, SMAPE and the non-finite pixel counts, one
 * `name value` per line (or one JSON object with --json), for scripts and plots. When the
 * reference is a statistics EXR carrying its variances (what `mcstat reference` writes), also
 * the figures less the reference's own noise and the reference's relMSE (lib/mcs_metrics.h);
 * otherwise those are absent and a note on stderr says why. Exit status:
 * 0 success, 1 an unreadable file or unrelated sizes, 2 a usage error.
 */
#include <getopt.h>
#include <limits.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cli.h"
#include "mcs_exr.h"
#include "mcs_log.h"
#include "mcs_metrics.h"

#define METRICS_NUM_FMT "%.17g" /* round-trips every double */
#define METRICS_NPOS    2       /* positional arguments: test and reference */

struct metrics_opts {
    const char *test, *ref;
    int json;
};

/* An RGB image as mcs_exr_read_rgb returns it (planar). */
struct metrics_image {
    float *rgb;
    uint32_t w, h;
};

#define METRICS_NOISE_KEYS 5 /* the reference-noise figures printed after the plain ones */

static void metrics_usage(FILE *f)
{
    fprintf(f, "usage: mcstat metrics [--json] TEST.exr REFERENCE.exr\n\n"
               "Print the error of TEST against REFERENCE over pixels and R, G, B:\n"
               "  relmse  mean (x - r)^2 / (r^2 + 0.01)\n"
               "  mse     mean (x - r)^2        rmse  sqrt(mse)\n"
               "  smape   mean |x - r| / (|x| + |r| + 0.01)\n"
               "one 'name value' per line. When one image is a whole multiple of the other\n"
               "in both dimensions, the larger is box-downsampled first. Pixels with a NaN or\n"
               "Inf channel count as 0 and are reported (nonfinite_test, nonfinite_ref).\n\n"
               "When REFERENCE is a statistics EXR with its variances (as 'mcstat reference'\n"
               "writes it), v = its variance of each mean (t0.var * scale^2 / n) and also:\n"
               "  relmse_less_ref  mean [(x - r)^2 - v] / (r^2 + 0.01)   (may be < 0)\n"
               "  mse_less_ref     mean [(x - r)^2 - v]\n"
               "  ref_relmse       mean v / (r^2 + 0.01): the reference's own relMSE\n"
               "  ref_mse          mean v;  ref_var_invalid: pixels whose v is unusable\n"
               "(the error against the truth rather than against a noisy reference).\n\n"
               "options:\n"
               "  --json      print one JSON object instead\n"
               "  -h, --help  this help\n\n" CLI_EXIT_HELP("unreadable file or unrelated sizes"));
}

enum { OPT_JSON = UCHAR_MAX + 1 };

/* 1: help printed; 0: parsed; -1: usage error (reported). */
static int parse_args(int argc, char **argv, struct metrics_opts *o)
{
    static const struct option longopts[] = {{"json", no_argument, NULL, OPT_JSON},
                                             {"help", no_argument, NULL, 'h'},
                                             {NULL, 0, NULL, 0}};
    *o = (struct metrics_opts){NULL, NULL, 0};
    opterr = 0;
    optind = 1;
    for (int ch; (ch = getopt_long(argc, argv, ":h", longopts, NULL)) != -1;) {
        if (ch == 'h') {
            metrics_usage(stdout);
            return 1;
        }
        if (ch != OPT_JSON) {
            cli_option_error("metrics", ch, argv, longopts);
            return -1;
        }
        o->json = 1;
    }
    if (argc - optind != METRICS_NPOS) {
        mcs_log_error("%s (see 'mcstat metrics --help')", argc - optind < METRICS_NPOS
                                                              ? "need a test and a reference image"
                                                              : "too many arguments");
        return -1;
    }
    o->test = argv[optind];
    o->ref = argv[optind + 1];
    return 0;
}

/* Report a failed read of path (rc, with mcs_exr's reason in err when there is one). */
static int read_failed(const char *path, mcs_result r, const char *err)
{
    if (err[0]) /* mcs_exr's reasons name the file */
        mcs_log_error("%s", err);
    else
        mcs_log_error("cannot read %s: %s", path, mcs_strerror(r));
    return -1;
}

static int read_image(const char *path, struct metrics_image *img)
{
    char err[MCS_ERR_LEN] = "";
    mcs_result r =
        mcs_exr_read_rgb(path, NULL, MCS_EXR_RGB_PLANAR, &img->rgb, &img->w, &img->h, err);
    return r == MCS_OK ? 0 : read_failed(path, r, err);
}

static int read_reference(const char *path, struct mcs_metrics_reference *ref)
{
    char err[MCS_ERR_LEN] = "";
    mcs_result r = mcs_metrics_reference_read(path, ref, err);
    if (r != MCS_OK)
        return read_failed(path, r, err);
    if (!ref->var)
        mcs_log_warn("no figures less the reference's noise: %s", ref->why_no_var);
    return 0;
}

/* Which image gets downsampled (valid only once the sizes are known to be related). */
static const char *downsampled(const struct metrics_image *t, const struct metrics_image *r)
{
    if (t->w == r->w && t->h == r->h)
        return "none";
    return t->w >= r->w && t->h >= r->h ? "test" : "reference";
}

/* The reference-noise figures (JSON: `, "name": value` each; text: `name value` lines). */
static void print_noise(const struct metrics_opts *o, const struct mcs_metrics *m)
{
    static const char *const key[METRICS_NOISE_KEYS] = {"relmse_less_ref", "mse_less_ref",
                                                        "ref_relmse", "ref_mse"};
    const double v[METRICS_NOISE_KEYS - 1] = {m->relmse_less_ref, m->mse_less_ref, m->ref_relmse,
                                              m->ref_mse};
    for (int k = 0; k < METRICS_NOISE_KEYS - 1; k++)
        printf(o->json ? ", \"%s\": " METRICS_NUM_FMT : "%s " METRICS_NUM_FMT "\n", key[k], v[k]);
    printf(o->json ? ", \"ref_var_invalid\": %llu" : "ref_var_invalid %llu\n",
           (unsigned long long)m->ref_var_invalid);
}

/* Literal formats (checked by the compiler), one per output style; the reference-noise
 * figures follow when they are known (a reference with variances). */
static void print_result(const struct metrics_opts *o, const struct mcs_metrics *m, uint32_t w,
                         uint32_t h, const char *which)
{
    const unsigned long long bad_test = m->test_nonfinite, bad_ref = m->ref_nonfinite;
    if (o->json)
        printf("{\"relmse\": " METRICS_NUM_FMT ", \"mse\": " METRICS_NUM_FMT
               ", \"rmse\": " METRICS_NUM_FMT ", \"smape\": " METRICS_NUM_FMT
               ", \"nonfinite_test\": %llu, \"nonfinite_ref\": %llu, \"width\": %u, "
               "\"height\": %u, \"downsampled\": \"%s\"",
               m->relmse, m->mse, m->rmse, m->smape, bad_test, bad_ref, w, h, which);
    else
        printf("relmse " METRICS_NUM_FMT "\nmse " METRICS_NUM_FMT "\nrmse " METRICS_NUM_FMT
               "\nsmape " METRICS_NUM_FMT "\nnonfinite_test %llu\nnonfinite_ref %llu\n"
               "width %u\nheight %u\ndownsampled %s\n",
               m->relmse, m->mse, m->rmse, m->smape, bad_test, bad_ref, w, h, which);
    if (!isnan(m->relmse_less_ref))
        print_noise(o, m);
    if (o->json)
        printf("}\n");
}

static int compare(const struct metrics_opts *o, const struct metrics_image *t,
                   const struct mcs_metrics_reference *ref)
{
    const struct metrics_image r = {ref->rgb, ref->width, ref->height};
    struct mcs_metrics m;
    mcs_result rc = mcs_metrics_compare_refvar(t->rgb, t->w, t->h, r.rgb, ref->var, r.w, r.h, &m);
    if (rc == MCS_ERR_MISMATCH) {
        mcs_log_error("sizes %ux%u (%s) and %ux%u (%s) are neither equal nor whole "
                      "multiples of each other",
                      t->w, t->h, o->test, r.w, r.h, o->ref);
        return CLI_EXIT_FAILURE;
    }
    if (rc != MCS_OK) {
        mcs_log_error("%s", mcs_strerror(rc));
        return CLI_EXIT_FAILURE;
    }
    const int small_is_ref = t->w >= r.w && t->h >= r.h;
    print_result(o, &m, small_is_ref ? r.w : t->w, small_is_ref ? r.h : t->h, downsampled(t, &r));
    return fflush(stdout) == 0 ? CLI_EXIT_OK : CLI_EXIT_FAILURE;
}

int cmd_metrics(int argc, char **argv)
{
    mcs_log_set_prefix("mcstat metrics");
    struct metrics_opts o;
    const int parsed = parse_args(argc, argv, &o);
    if (parsed != 0)
        return parsed > 0 ? CLI_EXIT_OK : CLI_EXIT_USAGE;
    struct metrics_image t = {NULL, 0, 0};
    struct mcs_metrics_reference r;
    memset(&r, 0, sizeof r);
    int rc = CLI_EXIT_FAILURE;
    if (read_image(o.test, &t) == 0 && read_reference(o.ref, &r) == 0)
        rc = compare(&o, &t, &r);
    free(t.rgb);
    mcs_metrics_reference_fini(&r);
    return rc;
}
