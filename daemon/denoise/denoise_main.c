/*
 * mcstat-denoise: offline denoising of a statistics EXR (`mcstat denoise ...` runs this).
 *
 *   mcstat denoise in.exr -o out.exr [--variant mcl] [--device auto|cpu|opencl[:P:D]]
 *                  [--tile N] [--kernel-dir DIR] [--no-variance] [--guard on|off]
 *                  [--log-level L]
 *
 * Checks the output first (its directory exists and is writable, it is not the input), reads
 * the statistics EXR of DESIGN.md into a struct mcs_frame, checks that its layout serves the
 * variant (naming what is missing otherwise), denoises it through the same engine as the
 * daemon, assembles the result image in lib (mcs_result_image_copy_frame), writes the result
 * EXR and reports: the summary line (non-finite pixels as the file's mcstat.nonfinite) and
 * the written path on stdout, where the time went on stderr (log level info).
 * Exit status: 0 success, 1 failure, 2 usage error.
 */
#include <errno.h>
#include <getopt.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "engine.h"
#include "mcs_clock.h"
#include "mcs_exr_schema.h"
#include "mcs_log.h"
#include "mcs_opt.h"
#include "mcs_outfile.h"

#define EXIT_USAGE      2
#define DEFAULT_VARIANT MCS_VARIANT_MCL
#define MISSING_BYTES   512   /* the "missing channels" list of an error message */
#define MAX_TILE_PX     65536 /* larger tiles are the whole frame anyway */
/* Smaller tiles spend their time on margins and launches: a 1-px tile took 49 s on 32×32
 * (0.07 s whole). 0 (the whole frame) stays allowed. */
#define MIN_TILE_PX      64
#define PX_PER_MPX       1e6
#define GROUP_NAME_BYTES 64  /* one "t1.kurt.*" entry of the missing-channels list */
#define TIMINGS_BYTES    512 /* the per-step timing line */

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
            "  -t, --tile N           denoise in tiles of N x N pixels, N >= %d (0: whole\n"
            "                         frame, the default)\n"
            "      --kernel-dir DIR   development: read the OpenCL kernels from DIR\n"
            "      --no-variance      skip denoising the variance layer (one pass less)\n"
            "      --guard on|off     the guard against heavy-tailed pixels (default on; off:\n"
            "                         the unguarded pairwise tests)\n"
            "      --log-level L      error, warn, info (default), debug\n"
            "  -V, --version          print the version\n"
            "  -h, --help             this help\n\n"
            "Results go to stdout, timings and messages to stderr.\n"
            "Environment: %s=1 makes a missing OpenCL device an error.\n\n"
            "exit status: 0 success, 1 failure (input, device, denoise, output), 2 usage error\n",
            MIN_TILE_PX, MCS_DENOISE_REQUIRE_ENV);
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

enum { OPT_KERNEL_DIR = 256, OPT_NO_VARIANCE, OPT_GUARD, OPT_LOG_LEVEL };

/* getopt_long's '?' (unknown option) or ':' (missing value), named as the user wrote it. */
static int parse_tile(const char *arg, uint32_t *tile)
{
    if (parse_uint(arg, MAX_TILE_PX, tile) != 0) {
        mcs_log_error("--tile wants a pixel count, got \"%s\"", arg);
        return EXIT_USAGE;
    }
    if (*tile != 0 && *tile < MIN_TILE_PX) {
        mcs_log_error("--tile %u is below the minimum %d (0 denoises the whole frame)", *tile,
                      MIN_TILE_PX);
        return EXIT_USAGE;
    }
    return 0;
}

static int parse_guard(const char *arg, bool *guard_off)
{
    if (strcmp(arg, "on") == 0 || strcmp(arg, "off") == 0) {
        *guard_off = strcmp(arg, "off") == 0;
        return 0;
    }
    mcs_log_error("--guard wants on or off, got \"%s\"", arg);
    return EXIT_USAGE;
}

static int parse_log_level(const char *arg)
{
    const int lvl = mcs_log_level_parse(arg);
    if (lvl < 0) {
        mcs_log_error("unknown log level \"%s\"", arg);
        return EXIT_USAGE;
    }
    mcs_log_set_level((enum mcs_log_level)lvl);
    return 0;
}

static int parse_args(int argc, char **argv, struct cli *c)
{
    static const struct option longopts[] = {
        {"output", required_argument, NULL, 'o'},
        {"variant", required_argument, NULL, 'v'},
        {"device", required_argument, NULL, 'd'},
        {"tile", required_argument, NULL, 't'},
        {"kernel-dir", required_argument, NULL, OPT_KERNEL_DIR},
        {"no-variance", no_argument, NULL, OPT_NO_VARIANCE},
        {"guard", required_argument, NULL, OPT_GUARD},
        {"log-level", required_argument, NULL, OPT_LOG_LEVEL},
        {"version", no_argument, NULL, 'V'},
        {"help", no_argument, NULL, 'h'},
        {NULL, 0, NULL, 0}};
    memset(c, 0, sizeof *c);
    c->variant = DEFAULT_VARIANT;
    c->eng.variance_out = true;
    for (;;) {
        const int ch = getopt_long(argc, argv, ":o:v:d:t:Vh", longopts, NULL);
        if (ch == -1)
            break;
        int rc = 0;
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
            rc = parse_tile(optarg, &c->eng.tile);
            break;
        case OPT_KERNEL_DIR:
            c->eng.kernel_dir = optarg;
            break;
        case OPT_NO_VARIANCE:
            c->eng.variance_out = false;
            break;
        case OPT_GUARD:
            rc = parse_guard(optarg, &c->eng.guard_off);
            break;
        case OPT_LOG_LEVEL:
            rc = parse_log_level(optarg);
            break;
        case 'V':
            printf("mcstat-denoise %s\n", MCSTAT_VERSION);
            exit(EXIT_SUCCESS);
        case 'h':
            usage(stdout);
            exit(EXIT_SUCCESS);
        default: /* '?' or ':' */
            mcs_opt_report_error(ch, argv, longopts, "--help");
            return EXIT_USAGE;
        }
        if (rc != 0)
            return rc;
    }
    if (optind != argc - 1 || !c->out) {
        mcs_log_error(!c->out ? "no output (-o OUT.exr; see --help)"
                              : "expected one input statistics EXR (see --help)");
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

static const char *pass_name(enum mcs_denoise_pass_kind k)
{
    static const char *const names[] = {"variance U", "variance L", "discriminator", "mean"};
    return (unsigned)k < sizeof names / sizeof names[0] ? names[k] : "?";
}

/* Where the time went: stderr at log level info. */
static void log_timings(const struct mcs_denoise_engine_info *info,
                        const struct mcs_denoise_timings *t, double read_ms, double start_ms,
                        double write_ms)
{
    char line[TIMINGS_BYTES];
    int used = snprintf(line, sizeof line, "read %.0f ms | engine start %.0f ms | pack %.0f ms",
                        read_ms, start_ms, t->pack_ms);
    for (uint32_t p = 0; p < t->npasses && used >= 0 && (size_t)used < sizeof line; p++)
        used += t->pass_fused[p] /* its time is the next pass's */
                    ? snprintf(line + used, sizeof line - (size_t)used, " | %s +",
                               pass_name(t->pass_kind[p]))
                    : snprintf(line + used, sizeof line - (size_t)used, " | %s %.0f ms",
                               pass_name(t->pass_kind[p]), t->pass_ms[p]);
    if (used >= 0 && (size_t)used < sizeof line)
        snprintf(line + used, sizeof line - (size_t)used, " | store %.0f ms | write %.0f ms",
                 t->store_ms, write_ms);
    mcs_log_info("device: %s", info->device);
    if (info->opencl)
        mcs_log_info("kernels: %s (open %.0f ms, build %.0f ms)", info->source_hash, info->open_ms,
                     info->build_ms);
    mcs_log_info("%s", line);
}

/* The results: stdout. nonfinite is the count the file's mcstat.nonfinite holds. */
static void print_summary(const struct cli *c, const struct mcs_frame *f,
                          const struct mcs_denoise_timings *t, uint64_t nonfinite)
{
    const double mpx = (double)f->width * f->height / PX_PER_MPX;
    printf("denoise %.0f ms for %ux%u (%.0f ms per megapixel); non-finite pixels: %llu\n",
           t->total_ms, f->width, f->height, t->total_ms / mpx, (unsigned long long)nonfinite);
    printf("wrote %s (%s)\n", c->out, mcs_variant_name(c->variant));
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
    const char *const inputs[] = {c->in};
    mcs_result rc = mcs_outfile_precheck(c->out, inputs, 1, err);
    if (rc != MCS_OK) {
        mcs_log_error("cannot write the output: %s (%s)", err, mcs_errname(rc));
        return EXIT_FAILURE;
    }
    double t0 = mcs_clock_now_ms();
    rc = mcs_exr_schema_read_frame(c->in, NULL, &frame, err);
    if (rc != MCS_OK) {
        mcs_log_error("cannot read %s: %s (%s)", c->in, err, mcs_errname(rc));
        return EXIT_FAILURE;
    }
    const double read_ms = mcs_clock_now_ms() - t0;
    if (check_layout(&frame, c->variant, c->in) != 0)
        goto done;
    t0 = mcs_clock_now_ms();
    rc = mcs_denoise_engine_create(&c->eng, &eng, err);
    if (rc != MCS_OK) {
        mcs_log_error("denoise engine: %s (%s)", err, mcs_errname(rc));
        goto done;
    }
    const double start_ms = mcs_clock_now_ms() - t0;
    rc = mcs_result_image_init(&img, frame.width, frame.height,
                               mcs_result_image_layers_for(&frame, c->eng.variance_out));
    if (rc == MCS_OK)
        rc = mcs_denoise_engine_run(eng, &frame, c->variant, &img, &t, err);
    if (rc != MCS_OK) {
        mcs_log_error("denoising %s: %s (%s)", c->in, err, mcs_errname(rc));
        goto done;
    }
    rc = mcs_result_image_copy_frame(&img, &frame);
    if (rc != MCS_OK) {
        mcs_log_error("assembling the result of %s: %s", c->in, mcs_errname(rc));
        goto done;
    }
    t0 = mcs_clock_now_ms();
    rc = mcs_exr_schema_write_result(c->out, &img, NULL, err);
    if (rc != MCS_OK) {
        mcs_log_error("cannot write %s: %s (%s)", c->out, err, mcs_errname(rc));
        goto done;
    }
    log_timings(mcs_denoise_engine_info(eng), &t, read_ms, start_ms, mcs_clock_now_ms() - t0);
    print_summary(c, &frame, &t, mcs_result_image_nonfinite_total(&img));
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
