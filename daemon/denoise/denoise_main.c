/*
 * mcstat-denoise: offline denoising of a statistics EXR (`mcstat denoise ...` runs this).
 *
 *   mcstat denoise in.exr -o out.exr [--variant mcl] [--device auto|cpu|opencl[:P:D]]
 *                  [--tile N] [--kernel-dir DIR] [--no-variance] [--log-level L]
 *
 * Reads the statistics EXR of DESIGN.md into a struct mcs_frame, checks that its layout
 * serves the variant (naming what is missing otherwise), denoises it through the same engine
 * as the daemon, writes the result EXR (denoised R,G,B; noisy.*, variance.*,
 * denoised_variance.*, n, Albedo.*, N.*; mcstat.nonfinite) and prints where the time went.
 */
#include <errno.h>
#include <getopt.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cl_runtime.h"
#include "engine.h"
#include "mcs_exr_schema.h"
#include "mcs_log.h"

#define EXIT_USAGE       2
#define DEFAULT_VARIANT  MCS_VARIANT_MCL
#define MISSING_BYTES    512   /* the "missing channels" list of an error message */
#define MAX_TILE_PX      65536 /* larger tiles are the whole frame anyway */
#define PX_PER_MPX       1e6
#define GROUP_NAME_BYTES 64 /* one "t1.kurt.*" entry of the missing-channels list */

struct cli {
    const char *in, *out;
    enum mcs_variant variant;
    struct mcs_denoise_engine_options eng;
};

static void usage(FILE *f)
{
    fprintf(f,
            "usage: mcstat denoise IN.exr -o OUT.exr [options]\n\n"
            "Denoise a statistics EXR written by `mcstat render` into a result EXR.\n\n"
            "options:\n"
            "  -o, --output FILE      result EXR to write (required)\n"
            "  -v, --variant NAME     noisy, moon, statmc, m, mc, mcl (default), asm+m, asm+mc,\n"
            "                         asm+mcl, asn+mcl, mt1..mt5, mt1-jb..mt5-jb\n"
            "  -d, --device DEV       auto (default: OpenCL if a device exists, else the C\n"
            "                         reference), cpu, opencl, opencl:PLATFORM:DEVICE\n"
            "  -t, --tile N           denoise in tiles of N x N pixels (0: whole frame)\n"
            "      --kernel-dir DIR   development: read the OpenCL kernels from DIR\n"
            "      --no-variance      skip denoising the variance layer (one pass less)\n"
            "      --log-level L      error, warn, info (default), debug\n"
            "  -h, --help             this help\n\n"
            "Environment: %s=1 makes a missing OpenCL device an error.\n",
            MCS_DENOISE_REQUIRE_ENV);
}

static int parse_uint(const char *s, unsigned long max, uint32_t *out)
{
    char *end = NULL;
    errno = 0;
    const unsigned long v = strtoul(s, &end, 10);
    if (end == s || *end || errno || v > max || s[0] == '-')
        return -1;
    *out = (uint32_t)v;
    return 0;
}

enum { OPT_KERNEL_DIR = 256, OPT_NO_VARIANCE, OPT_LOG_LEVEL };

static int parse_args(int argc, char **argv, struct cli *c)
{
    static const struct option longopts[] = {
        {"output", required_argument, NULL, 'o'},
        {"variant", required_argument, NULL, 'v'},
        {"device", required_argument, NULL, 'd'},
        {"tile", required_argument, NULL, 't'},
        {"kernel-dir", required_argument, NULL, OPT_KERNEL_DIR},
        {"no-variance", no_argument, NULL, OPT_NO_VARIANCE},
        {"log-level", required_argument, NULL, OPT_LOG_LEVEL},
        {"help", no_argument, NULL, 'h'},
        {NULL, 0, NULL, 0}};
    memset(c, 0, sizeof *c);
    c->variant = DEFAULT_VARIANT;
    c->eng.variance_out = true;
    for (;;) {
        const int ch = getopt_long(argc, argv, "o:v:d:t:h", longopts, NULL);
        if (ch == -1)
            break;
        int lvl;
        switch (ch) {
        case 'o':
            c->out = optarg;
            break;
        case 'v':
            if (!mcs_variant_parse(optarg, &c->variant)) {
                mcs_log_error("unknown variant \"%s\" (see --help)", optarg);
                return EXIT_USAGE;
            }
            break;
        case 'd':
            c->eng.device = optarg;
            break;
        case 't':
            if (parse_uint(optarg, MAX_TILE_PX, &c->eng.tile) != 0) {
                mcs_log_error("--tile wants a pixel count, got \"%s\"", optarg);
                return EXIT_USAGE;
            }
            break;
        case OPT_KERNEL_DIR:
            c->eng.kernel_dir = optarg;
            break;
        case OPT_NO_VARIANCE:
            c->eng.variance_out = false;
            break;
        case OPT_LOG_LEVEL:
            lvl = mcs_log_level_parse(optarg);
            if (lvl < 0) {
                mcs_log_error("unknown log level \"%s\"", optarg);
                return EXIT_USAGE;
            }
            mcs_log_set_level((enum mcs_log_level)lvl);
            break;
        case 'h':
            usage(stdout);
            exit(EXIT_SUCCESS);
        default:
            usage(stderr);
            return EXIT_USAGE;
        }
    }
    if (optind != argc - 1 || !c->out) {
        usage(stderr);
        return EXIT_USAGE;
    }
    c->in = argv[optind];
    c->eng.variants = 1u << c->variant;
    return 0;
}

/* Append "name" to a comma-separated list. */
static void list_add(char *buf, size_t size, const char *name)
{
    const size_t used = strlen(buf);
    if (used < size)
        snprintf(buf + used, size - used, "%s%s", used ? ", " : "", name);
}

/* What variant v needs that layout l lacks, as EXR channel groups ("t1.kurt.*, N.*"). */
static void describe_missing(const struct mcs_layout *l, enum mcs_variant v, char *buf, size_t size)
{
    struct mcs_layout need;
    buf[0] = '\0';
    if (mcs_layout_for_variant(v, MCS_FEATURES_DEFAULT, &need) != MCS_OK)
        return;
    char name[GROUP_NAME_BYTES];
    for (uint32_t k = 0; k < need.ntransforms; k++) {
        const int t = mcs_layout_find_lambda(l, need.lambda[k]);
        if (t < 0) {
            snprintf(name, sizeof name, "transform lambda=%g", need.lambda[k]);
            list_add(buf, size, name);
            continue;
        }
        for (int s = 0; s < MCS_STAT_COUNT; s++) {
            const uint32_t bit = MCS_STAT_BIT(s);
            if ((need.stats[k] & bit) && !(l->stats[t] & bit)) {
                snprintf(name, sizeof name, "t%d.%s.*", t, mcs_stat_exr_name((enum mcs_stat)s));
                list_add(buf, size, name);
            }
        }
    }
    if ((need.features & MCS_FEATURE_ALBEDO) && !(l->features & MCS_FEATURE_ALBEDO))
        list_add(buf, size, "Albedo.*");
    if ((need.features & MCS_FEATURE_NORMAL) && !(l->features & MCS_FEATURE_NORMAL))
        list_add(buf, size, "N.*");
}

static void describe_served(const struct mcs_layout *l, char *buf, size_t size)
{
    buf[0] = '\0';
    const uint32_t mask = mcs_layout_served_variants(l);
    for (int v = 0; v < MCS_VARIANT_COUNT; v++)
        if (mask & (1u << v))
            list_add(buf, size, mcs_variant_name((enum mcs_variant)v));
}

static int check_layout(const struct mcs_frame *f, enum mcs_variant v, const char *path)
{
    if (mcs_layout_serves(&f->layout, v))
        return 0;
    char missing[MISSING_BYTES], served[MISSING_BYTES];
    describe_missing(&f->layout, v, missing, sizeof missing);
    describe_served(&f->layout, served, sizeof served);
    mcs_log_error("%s (layout \"%s\") cannot be denoised with %s: it lacks %s; it serves: %s", path,
                  f->layout.name, mcs_variant_name(v), missing[0] ? missing : "?",
                  served[0] ? served : "none");
    return -1;
}

/* The layers copied from the frame: noisy mean, s² of λ = 1 (× s²), n, features. */
static uint32_t result_layers(const struct mcs_frame *f, bool variance)
{
    uint32_t layers = MCS_RESULT_LAYER_NOISY | MCS_RESULT_LAYER_COUNT;
    if (f->plane[0][MCS_STAT_M2]) {
        layers |= MCS_RESULT_LAYER_VARIANCE;
        if (variance)
            layers |= MCS_RESULT_LAYER_DENOISED_VARIANCE;
    }
    if (f->albedo)
        layers |= MCS_RESULT_LAYER_ALBEDO;
    if (f->normal)
        layers |= MCS_RESULT_LAYER_NORMAL;
    return layers;
}

static void copy_frame_layers(const struct mcs_frame *f, struct mcs_result_image *img)
{
    const size_t npix = (size_t)f->width * f->height;
    const size_t nrgb = npix * MCS_CHANNELS;
    memcpy(img->noisy, f->rgb, nrgb * sizeof *img->noisy);
    memcpy(img->n, f->n, npix * sizeof *img->n);
    if (img->variance) {
        const double s2 = f->scale * f->scale;
        for (size_t i = 0; i < nrgb; i++)
            img->variance[i] = (float)(f->plane[0][MCS_STAT_M2][i] * s2);
    }
    if (img->albedo)
        memcpy(img->albedo, f->albedo, nrgb * sizeof *img->albedo);
    if (img->normal)
        memcpy(img->normal, f->normal, nrgb * sizeof *img->normal);
    img->spp = f->spp;
}

static const char *pass_name(enum mcs_denoise_pass_kind k)
{
    static const char *const names[] = {"variance U", "variance L", "discriminator", "mean"};
    return (unsigned)k < sizeof names / sizeof names[0] ? names[k] : "?";
}

static void print_timings(const struct mcs_frame *f, const struct mcs_denoise_engine_info *info,
                          const struct mcs_denoise_timings *t, double read_ms, double start_ms,
                          double write_ms, uint64_t nonfinite)
{
    const double mpx = (double)f->width * f->height / PX_PER_MPX;
    printf("device: %s\n", info->device);
    if (info->opencl)
        printf("kernels: %s (open %.0f ms, build %.0f ms)\n", info->source_hash, info->open_ms,
               info->build_ms);
    printf("read %.0f ms | engine start %.0f ms | pack %.0f ms", read_ms, start_ms, t->pack_ms);
    for (uint32_t p = 0; p < t->npasses; p++)
        printf(" | %s %.0f ms", pass_name(t->pass_kind[p]), t->pass_ms[p]);
    printf(" | store %.0f ms | write %.0f ms\n", t->store_ms, write_ms);
    printf("denoise %.0f ms for %ux%u (%.0f ms per megapixel); non-finite pixels: %llu\n",
           t->total_ms, f->width, f->height, t->total_ms / mpx, (unsigned long long)nonfinite);
}

static int denoise(const struct cli *c)
{
    char err[MCS_ERR_LEN] = "";
    struct mcs_frame frame;
    struct mcs_result_image img;
    struct mcs_denoise_engine *eng = NULL;
    struct mcs_denoise_timings t;
    memset(&img, 0, sizeof img);
    int status = EXIT_FAILURE;
    double t0 = cl_runtime_now_ms();
    mcs_result rc = mcs_exr_schema_read_frame(c->in, NULL, &frame, err);
    if (rc != MCS_OK) {
        mcs_log_error("cannot read %s: %s (%s)", c->in, err, mcs_errname(rc));
        return EXIT_FAILURE;
    }
    const double read_ms = cl_runtime_now_ms() - t0;
    if (check_layout(&frame, c->variant, c->in) != 0)
        goto done;
    t0 = cl_runtime_now_ms();
    rc = mcs_denoise_engine_create(&c->eng, &eng, err);
    if (rc != MCS_OK) {
        mcs_log_error("denoise engine: %s (%s)", err, mcs_errname(rc));
        goto done;
    }
    const double start_ms = cl_runtime_now_ms() - t0;
    rc = mcs_result_image_init(&img, frame.width, frame.height,
                               result_layers(&frame, c->eng.variance_out));
    if (rc == MCS_OK)
        rc = mcs_denoise_engine_run(eng, &frame, c->variant, &img, &t, err);
    if (rc != MCS_OK) {
        mcs_log_error("denoising %s: %s (%s)", c->in, err, mcs_errname(rc));
        goto done;
    }
    copy_frame_layers(&frame, &img);
    t0 = cl_runtime_now_ms();
    rc = mcs_exr_schema_write_result(c->out, &img, NULL, err);
    if (rc != MCS_OK) {
        mcs_log_error("cannot write %s: %s (%s)", c->out, err, mcs_errname(rc));
        goto done;
    }
    print_timings(&frame, mcs_denoise_engine_info(eng), &t, read_ms, start_ms,
                  cl_runtime_now_ms() - t0, img.nonfinite);
    printf("wrote %s (%s)\n", c->out, mcs_variant_name(c->variant));
    status = EXIT_SUCCESS;
done:
    mcs_result_image_fini(&img);
    mcs_denoise_engine_destroy(&eng);
    mcs_frame_fini(&frame);
    return status;
}

int main(int argc, char **argv)
{
    mcs_log_set_prefix("mcstat-denoise");
    struct cli c;
    const int rc = parse_args(argc, argv, &c);
    if (rc != 0)
        return rc;
    return denoise(&c);
}
