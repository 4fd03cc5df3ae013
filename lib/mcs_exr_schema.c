/*
 * mcs_exr_schema: statistics and result EXRs (lib/EXR_SCHEMA.md) on top of mcs_exr.
 *
 * Divisions: shared helpers (names, attributes, 64-bit strings); statistics write; statistics
 * read (channel census → layout → frame → decode); result image lifecycle, write and read.
 *
 * Writing borrows the caller's planes (no copy) except where a result plane holds non-finite
 * values, which are replaced by 0 in a private copy. Reading decodes straight into the planes
 * of the struct it initialises (no intermediate image).
 */
#include "mcs_exr_schema.h"

#include <errno.h>
#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "mcs_log.h"

#define ATTR_VERSION     "mcstat.version"
#define ATTR_KIND        "mcstat.kind"
#define ATTR_LAYOUT      "mcstat.layout"
#define ATTR_LAMBDAS     "mcstat.lambdas"
#define ATTR_SEED        "mcstat.seed"
#define ATTR_SPP         "mcstat.spp"
#define ATTR_SCALE       "mcstat.scale"
#define ATTR_VARIANT     "mcstat.variant"
#define ATTR_DEVICE      "mcstat.device"
#define ATTR_SECONDS     "mcstat.denoise_seconds"
#define ATTR_NONFINITE   "mcstat.nonfinite"
#define KIND_STATISTICS  "statistics"
#define KIND_RESULT      "result"
#define CHANNEL_NAME_MAX 32  /* longest schema channel name ("denoised_variance.R"), NUL incl. */
#define LAMBDAS_MAX      256 /* bytes of the mcstat.lambdas string */
#define U64_DIGITS_MAX   24  /* decimal digits of UINT64_MAX (20), sign-free, NUL and slack */
#define ALL_THREE        7u  /* bit mask of three channels seen */

static const char *const rgb_suffix[MCS_CHANNELS] = {"R", "G", "B"};
static const char *const xyz_suffix[MCS_CHANNELS] = {"X", "Y", "Z"};
static const char *const reject_attr[MCS_REJECT_COUNT] = {"mcstat.rejected.nonfinite",
                                                          "mcstat.rejected.negative"};
_Static_assert(MCS_REJECT_COUNT == 2, "name every rejection reason in reject_attr");

/* ---- shared helpers ---------------------------------------------------------------------- */

/* "<prefix>.<suffix>", or the bare suffix for prefix NULL; false (never for the schema's
 * own names) when it does not fit. */
static bool join_name(char name[CHANNEL_NAME_MAX], const char *prefix, const char *suffix)
{
    const int n =
        snprintf(name, CHANNEL_NAME_MAX, "%s%s%s", prefix ? prefix : "", prefix ? "." : "", suffix);
    return n >= 0 && n < CHANNEL_NAME_MAX;
}

/* The layer name "t<k>.<stat>" of a statistic. */
static bool stat_layer(char name[CHANNEL_NAME_MAX], uint32_t k, int s)
{
    const int n =
        snprintf(name, CHANNEL_NAME_MAX, "t%u.%s", k, mcs_stat_exr_name((enum mcs_stat)s));
    return n >= 0 && n < CHANNEL_NAME_MAX;
}

/* Add the three channels "<prefix>.<suffix[c]>" (or bare suffixes for prefix NULL). */
static mcs_result add_triple(struct mcs_exr_image *img, const char *prefix,
                             const char *const *suffix, enum mcs_exr_pixel type, float *planes,
                             char *err)
{
    const size_t plane = (size_t)img->width * img->height;
    for (int c = 0; c < MCS_CHANNELS; c++) {
        char name[CHANNEL_NAME_MAX];
        if (!join_name(name, prefix, suffix[c]))
            return mcs_fail(err, MCS_ERR_INTERNAL, "channel name %s too long",
                            prefix ? prefix : "?");
        mcs_result r =
            mcs_exr_image_add_channel(img, name, type, planes + (size_t)c * plane, NULL, err);
        if (r != MCS_OK)
            return r;
    }
    return MCS_OK;
}

static mcs_result set_u64(struct mcs_exr_image *img, const char *name, uint64_t v)
{
    char buf[U64_DIGITS_MAX];
    snprintf(buf, sizeof buf, "%llu", (unsigned long long)v);
    return mcs_exr_image_set_string(img, name, buf);
}

/* An optional decimal uint64 string attribute: absent → 0, malformed → MCS_ERR_FILE_FORMAT. */
static mcs_result get_u64(const struct mcs_exr_image *h, const char *name, uint64_t *out, char *err)
{
    const char *s = NULL;
    *out = 0;
    mcs_result r = mcs_exr_image_get_string(h, name, &s);
    if (r == MCS_ERR_NOT_FOUND)
        return MCS_OK;
    char *end = NULL;
    errno = 0;
    const unsigned long long v =
        r == MCS_OK && s[0] >= '0' && s[0] <= '9' ? strtoull(s, &end, 10) : 0;
    if (r != MCS_OK || !end || *end != '\0' || errno == ERANGE)
        return mcs_fail(err, MCS_ERR_FILE_FORMAT, "attribute %s is not a decimal uint64", name);
    *out = (uint64_t)v;
    return MCS_OK;
}

/* mcstat.version (required, ≤ max) and mcstat.kind (must equal `kind`); *version gets it. */
static mcs_result check_version(const struct mcs_exr_image *h, const char *kind, int32_t max,
                                int32_t *version, char *err)
{
    int32_t v = 0;
    const char *k = NULL;
    if (mcs_exr_image_get_int(h, ATTR_VERSION, &v) != MCS_OK || v < 1)
        return mcs_fail(err, MCS_ERR_FILE_FORMAT, "not an mcstat file (no int %s)", ATTR_VERSION);
    /* The kind first: each kind has its own version. */
    if (mcs_exr_image_get_string(h, ATTR_KIND, &k) != MCS_OK || strcmp(k, kind) != 0)
        return mcs_fail(err, MCS_ERR_FILE_FORMAT, "not an mcstat %s file (%s is \"%s\")", kind,
                        ATTR_KIND, k ? k : "absent");
    if (v > max)
        return mcs_fail(err, MCS_ERR_UNSUPPORTED, "schema version %d is newer than this build (%d)",
                        v, max);
    *version = v;
    return MCS_OK;
}

static mcs_result set_common(struct mcs_exr_image *img, const char *kind, int32_t version)
{
    mcs_result r = mcs_exr_image_set_int(img, ATTR_VERSION, version);
    return r == MCS_OK ? mcs_exr_image_set_string(img, ATTR_KIND, kind) : r;
}

/* Target the three channels of a triple at planes; a missing one is named in the error. */
static mcs_result target_triple(struct mcs_exr_reader *rd, const char *prefix,
                                const char *const *suffix, float *planes, char *err)
{
    const struct mcs_exr_image *h = mcs_exr_reader_header(rd);
    const size_t plane = (size_t)h->width * h->height;
    for (int c = 0; c < MCS_CHANNELS; c++) {
        char name[CHANNEL_NAME_MAX];
        if (!join_name(name, prefix, suffix[c]))
            return mcs_fail(err, MCS_ERR_INTERNAL, "channel name %s too long",
                            prefix ? prefix : "?");
        const struct mcs_exr_channel *ch = mcs_exr_image_find(h, name);
        if (!ch || ch->type == MCS_EXR_UINT)
            return mcs_fail(err, MCS_ERR_FILE_FORMAT, "%s channel %s", ch ? "integer" : "missing",
                            name);
        mcs_result r = mcs_exr_reader_set_target(rd, name, planes + (size_t)c * plane, 0, 0, err);
        if (r != MCS_OK)
            return r;
    }
    return MCS_OK;
}

static mcs_result target_count(struct mcs_exr_reader *rd, uint32_t *n, char *err)
{
    const struct mcs_exr_channel *ch = mcs_exr_image_find(mcs_exr_reader_header(rd), "n");
    if (!ch || ch->type != MCS_EXR_UINT)
        return mcs_fail(err, MCS_ERR_FILE_FORMAT, "%s channel n", ch ? "non-uint32" : "missing");
    return mcs_exr_reader_set_target(rd, "n", n, 0, 0, err);
}

/* Planes of w·h 4-byte elements against the reader's byte cap, before anything is allocated. */
static mcs_result check_bytes(const struct mcs_exr_reader *rd, uint64_t planes, char *err)
{
    const struct mcs_exr_image *h = mcs_exr_reader_header(rd);
    const uint64_t bytes = planes * h->width * h->height * sizeof(float);
    const uint64_t cap = mcs_exr_reader_limits(rd)->max_bytes;
    if (bytes > cap)
        return mcs_fail(err, MCS_ERR_TOO_BIG, "%llu bytes of planes exceed the limit %llu",
                        (unsigned long long)bytes, (unsigned long long)cap);
    return MCS_OK;
}

/* ---- statistics write -------------------------------------------------------------------- */

static mcs_result frame_channels(struct mcs_exr_image *img, const struct mcs_frame *f, char *err)
{
    const struct mcs_layout *l = &f->layout;
    mcs_result r = add_triple(img, NULL, rgb_suffix, MCS_EXR_FLOAT, f->rgb, err);
    if (r == MCS_OK)
        r = mcs_exr_image_add_channel(img, "n", MCS_EXR_UINT, f->n, NULL, err);
    for (uint32_t k = 0; k < l->ntransforms && r == MCS_OK; k++)
        for (int s = 0; s < MCS_STAT_COUNT && r == MCS_OK; s++) {
            if (!(l->stats[k] & MCS_STAT_BIT(s)))
                continue;
            char prefix[CHANNEL_NAME_MAX];
            r = stat_layer(prefix, k, s) ? MCS_OK : MCS_ERR_INTERNAL;
            if (r == MCS_OK)
                r = add_triple(img, prefix, rgb_suffix, MCS_EXR_FLOAT, f->plane[k][s], err);
        }
    if (r == MCS_OK && (l->features & MCS_FEATURE_ALBEDO))
        r = add_triple(img, "Albedo", rgb_suffix, MCS_EXR_FLOAT, f->albedo, err);
    if (r == MCS_OK && (l->features & MCS_FEATURE_NORMAL))
        r = add_triple(img, "N", xyz_suffix, MCS_EXR_FLOAT, f->normal, err);
    if (r == MCS_OK && (l->features & MCS_FEATURE_DEPTH))
        r = mcs_exr_image_add_channel(img, "Z", MCS_EXR_FLOAT, f->depth, NULL, err);
    return r;
}

static mcs_result frame_attrs(struct mcs_exr_image *img, const struct mcs_frame *f, char *err)
{
    char lambdas[LAMBDAS_MAX];
    mcs_result r = mcs_layout_lambdas_string(&f->layout, lambdas, sizeof lambdas);
    if (r == MCS_OK)
        r = set_common(img, KIND_STATISTICS, MCS_EXR_SCHEMA_VERSION);
    if (r == MCS_OK)
        r = mcs_exr_image_set_string(img, ATTR_LAYOUT, f->layout.name);
    if (r == MCS_OK)
        r = mcs_exr_image_set_string(img, ATTR_LAMBDAS, lambdas);
    if (r == MCS_OK)
        r = mcs_exr_image_set_double(img, ATTR_SCALE, f->scale);
    if (r == MCS_OK)
        r = set_u64(img, ATTR_SEED, f->seed);
    if (r == MCS_OK)
        r = set_u64(img, ATTR_SPP, f->spp);
    for (int i = 0; i < MCS_REJECT_COUNT && r == MCS_OK; i++)
        r = set_u64(img, reject_attr[i], f->rejected[i]);
    return r == MCS_OK ? r : mcs_fail(err, r, "statistics attributes: %s", mcs_strerror(r));
}

static bool frame_complete(const struct mcs_frame *f)
{
    const struct mcs_layout *l = &f->layout;
    bool ok = f->rgb && f->n;
    for (uint32_t k = 0; k < l->ntransforms; k++)
        for (int s = 0; s < MCS_STAT_COUNT; s++)
            ok = ok && (!(l->stats[k] & MCS_STAT_BIT(s)) || f->plane[k][s]);
    ok = ok && (!(l->features & MCS_FEATURE_ALBEDO) || f->albedo);
    ok = ok && (!(l->features & MCS_FEATURE_NORMAL) || f->normal);
    return ok && (!(l->features & MCS_FEATURE_DEPTH) || f->depth);
}

/*
 * The statistics file's compression, chosen by measurement (tests/bench/bench_exr --frame,
 * RESULTS.md "Denoise"): on a Cornell-box mt5 file ZIP saves 12 % of NONE's bytes (ZIPS the
 * same, RLE 7 %) for 35x the write CPU and 5x the read CPU: finalized Monte Carlo statistics
 * carry noise in every mantissa. So NONE, unless the caller asks for another codec.
 */
static const struct mcs_exr_write_opts stats_write_defaults = {.compression =
                                                                   MCS_EXR_COMPRESSION_NONE};

mcs_result mcs_exr_schema_write_frame(const char *path, const struct mcs_frame *f,
                                      const struct mcs_exr_write_opts *opts, char err[MCS_ERR_LEN])
{
    if (!f || !path)
        return mcs_fail(err, MCS_ERR_MISSING_CONTEXT, "no frame or path");
    if (!frame_complete(f))
        return mcs_fail(err, MCS_ERR_INVALID_ARGUMENT, "%s: frame lacks a plane of its layout",
                        path);
    struct mcs_exr_image img;
    mcs_result r = mcs_exr_image_init(&img, f->width, f->height, err);
    if (r == MCS_OK)
        r = frame_channels(&img, f, err);
    if (r == MCS_OK)
        r = frame_attrs(&img, f, err);
    if (r == MCS_OK)
        r = mcs_exr_write(path, &img, opts ? opts : &stats_write_defaults, err);
    mcs_exr_image_fini(&img);
    return r;
}

/* ---- statistics read --------------------------------------------------------------------- */

/* Which schema channels a file holds: bit c of seen[k][s] is channel c of t<k>.<stat>. */
struct census {
    uint32_t seen[MCS_LAYOUT_MAX_TRANSFORMS][MCS_STAT_COUNT];
    uint32_t albedo, normal; /* channel bits */
    bool depth;
};

static int suffix_index(const char *s, const char *const *suffix)
{
    for (int c = 0; c < MCS_CHANNELS; c++)
        if (strcmp(s, suffix[c]) == 0)
            return c;
    return -1;
}

static int stat_index(const char *name, size_t len)
{
    for (int s = 0; s < MCS_STAT_COUNT; s++) {
        const char *n = mcs_stat_exr_name((enum mcs_stat)s);
        if (strlen(n) == len && strncmp(name, n, len) == 0)
            return s;
    }
    return -1;
}

/* Parse "t<k>.<stat>.<R|G|B>" into census; anything else starting with 't' and a digit is
 * a malformed schema channel. */
static mcs_result census_transform(struct census *cs, const char *name, uint32_t ntransforms,
                                   char *err)
{
    char *end = NULL;
    const unsigned long k = strtoul(name + 1, &end, 10);
    const char *dot = end && *end == '.' ? strchr(end + 1, '.') : NULL;
    const int s = dot ? stat_index(end + 1, (size_t)(dot - end - 1)) : -1;
    const int c = dot ? suffix_index(dot + 1, rgb_suffix) : -1;
    if (s < 0 || c < 0)
        return mcs_fail(err, MCS_ERR_FILE_FORMAT, "channel %s is not t<k>.<stat>.<R|G|B>", name);
    if (k >= ntransforms)
        return mcs_fail(err, MCS_ERR_FILE_FORMAT, "channel %s: transform %lu not in %s", name, k,
                        ATTR_LAMBDAS);
    cs->seen[k][s] |= 1u << c;
    return MCS_OK;
}

/* The rest of name after prefix, or NULL when name does not start with it. */
static const char *after(const char *name, const char *prefix)
{
    const size_t n = strlen(prefix);
    return strncmp(name, prefix, n) == 0 ? name + n : NULL;
}

static void census_feature(struct census *cs, const char *name)
{
    const char *rest = after(name, "Albedo.");
    if (rest && suffix_index(rest, rgb_suffix) >= 0)
        cs->albedo |= 1u << suffix_index(rest, rgb_suffix);
    rest = after(name, "N.");
    if (rest && suffix_index(rest, xyz_suffix) >= 0)
        cs->normal |= 1u << suffix_index(rest, xyz_suffix);
    cs->depth |= strcmp(name, "Z") == 0;
}

static mcs_result census_take(struct census *cs, const struct mcs_exr_image *h,
                              uint32_t ntransforms, char *err)
{
    memset(cs, 0, sizeof *cs);
    for (uint32_t i = 0; i < h->nchannels; i++) {
        const char *name = h->channels[i].name;
        if (name[0] == 't' && name[1] >= '0' && name[1] <= '9') {
            mcs_result r = census_transform(cs, name, ntransforms, err);
            if (r != MCS_OK)
                return r;
        } else {
            census_feature(cs, name);
        }
    }
    return MCS_OK;
}

/* A partially present triple names its first missing channel. */
static mcs_result triple_bits(uint32_t bits, const char *prefix, const char *const *suffix,
                              bool *present, char *err)
{
    *present = bits == ALL_THREE;
    if (bits == 0 || bits == ALL_THREE)
        return MCS_OK;
    int c = 0;
    while (bits & (1u << c))
        c++;
    return mcs_fail(err, MCS_ERR_FILE_FORMAT, "missing channel %s%s%s", prefix,
                    prefix[0] ? "." : "", suffix[c]);
}

static mcs_result parse_lambdas(const char *s, struct mcs_layout *l, char *err)
{
    const char *p = s;
    l->ntransforms = 0;
    while (*p) {
        char *end = NULL;
        const double v = strtod(p, &end);
        if (end == p || (*end != ',' && *end != '\0') ||
            l->ntransforms >= MCS_LAYOUT_MAX_TRANSFORMS)
            return mcs_fail(err, MCS_ERR_FILE_FORMAT, "bad %s \"%s\"", ATTR_LAMBDAS, s);
        l->lambda[l->ntransforms++] = v;
        p = *end == ',' ? end + 1 : end;
    }
    if (l->ntransforms == 0)
        return mcs_fail(err, MCS_ERR_FILE_FORMAT, "empty %s", ATTR_LAMBDAS);
    return MCS_OK;
}

static mcs_result layout_from_census(const struct census *cs, struct mcs_layout *l, char *err)
{
    for (uint32_t k = 0; k < l->ntransforms; k++)
        for (int s = 0; s < MCS_STAT_COUNT; s++) {
            char prefix[CHANNEL_NAME_MAX];
            bool present = false;
            mcs_result r = stat_layer(prefix, k, s) ? MCS_OK : MCS_ERR_INTERNAL;
            if (r == MCS_OK)
                r = triple_bits(cs->seen[k][s], prefix, rgb_suffix, &present, err);
            if (r != MCS_OK)
                return r;
            l->stats[k] |= present ? MCS_STAT_BIT(s) : 0;
        }
    if (!(l->stats[0] & MCS_STAT_BIT(MCS_STAT_MEAN)))
        return mcs_fail(err, MCS_ERR_FILE_FORMAT, "missing channel t0.mean.R");
    bool albedo, normal;
    mcs_result r = triple_bits(cs->albedo, "Albedo", rgb_suffix, &albedo, err);
    if (r == MCS_OK)
        r = triple_bits(cs->normal, "N", xyz_suffix, &normal, err);
    if (r != MCS_OK)
        return r;
    l->features = (albedo ? MCS_FEATURE_ALBEDO : 0u) | (normal ? MCS_FEATURE_NORMAL : 0u) |
                  (cs->depth ? MCS_FEATURE_DEPTH : 0u);
    char why[MCS_ERR_LEN];
    if (mcs_layout_finish(l, why) != MCS_OK)
        return mcs_fail(err, MCS_ERR_FILE_FORMAT, "channels form no valid layout: %s", why);
    return MCS_OK;
}

static mcs_result read_layout(const struct mcs_exr_image *h, struct mcs_layout *l, char *err)
{
    const char *name = NULL, *lambdas = NULL;
    memset(l, 0, sizeof *l);
    if (mcs_exr_image_get_string(h, ATTR_LAMBDAS, &lambdas) != MCS_OK)
        return mcs_fail(err, MCS_ERR_FILE_FORMAT, "missing string attribute %s", ATTR_LAMBDAS);
    if (mcs_exr_image_get_string(h, ATTR_LAYOUT, &name) != MCS_OK || strlen(name) >= sizeof l->name)
        return mcs_fail(err, MCS_ERR_FILE_FORMAT, "missing or long string attribute %s",
                        ATTR_LAYOUT);
    snprintf(l->name, sizeof l->name, "%s", name);
    mcs_result r = parse_lambdas(lambdas, l, err);
    struct census cs;
    if (r == MCS_OK)
        r = census_take(&cs, h, l->ntransforms, err);
    return r == MCS_OK ? layout_from_census(&cs, l, err) : r;
}

static mcs_result read_frame_attrs(const struct mcs_exr_image *h, struct mcs_frame *f, char *err)
{
    if (mcs_exr_image_get_double(h, ATTR_SCALE, &f->scale) != MCS_OK || !isfinite(f->scale) ||
        f->scale <= 0)
        return mcs_fail(err, MCS_ERR_FILE_FORMAT, "missing or non-positive double %s", ATTR_SCALE);
    mcs_result r = get_u64(h, ATTR_SEED, &f->seed, err);
    if (r == MCS_OK)
        r = get_u64(h, ATTR_SPP, &f->spp, err);
    for (int i = 0; i < MCS_REJECT_COUNT && r == MCS_OK; i++)
        r = get_u64(h, reject_attr[i], &f->rejected[i], err);
    return r;
}

/* Z is float depth: a uint32 Z would land as integer bits in the float plane. */
static mcs_result target_depth(struct mcs_exr_reader *rd, float *depth, char *err)
{
    const struct mcs_exr_channel *ch = mcs_exr_image_find(mcs_exr_reader_header(rd), "Z");
    if (ch && ch->type == MCS_EXR_UINT)
        return mcs_fail(err, MCS_ERR_FILE_FORMAT, "integer channel Z (depth must be float)");
    return mcs_exr_reader_set_target(rd, "Z", depth, 0, 0, err);
}

static mcs_result frame_targets(struct mcs_exr_reader *rd, struct mcs_frame *f, char *err)
{
    const struct mcs_layout *l = &f->layout;
    mcs_result r = target_triple(rd, NULL, rgb_suffix, f->rgb, err);
    if (r == MCS_OK)
        r = target_count(rd, f->n, err);
    for (uint32_t k = 0; k < l->ntransforms && r == MCS_OK; k++)
        for (int s = 0; s < MCS_STAT_COUNT && r == MCS_OK; s++) {
            if (!(l->stats[k] & MCS_STAT_BIT(s)))
                continue;
            char prefix[CHANNEL_NAME_MAX];
            r = stat_layer(prefix, k, s) ? MCS_OK : MCS_ERR_INTERNAL;
            if (r == MCS_OK)
                r = target_triple(rd, prefix, rgb_suffix, f->plane[k][s], err);
        }
    if (r == MCS_OK && f->albedo)
        r = target_triple(rd, "Albedo", rgb_suffix, f->albedo, err);
    if (r == MCS_OK && f->normal)
        r = target_triple(rd, "N", xyz_suffix, f->normal, err);
    if (r == MCS_OK && f->depth)
        r = target_depth(rd, f->depth, err);
    return r;
}

mcs_result mcs_exr_schema_frame_from_reader(struct mcs_exr_reader *r, struct mcs_frame *out,
                                            char err[MCS_ERR_LEN])
{
    if (!out)
        return mcs_fail(err, MCS_ERR_MISSING_CONTEXT, "no frame");
    memset(out, 0, sizeof *out);
    const struct mcs_exr_image *h = mcs_exr_reader_header(r);
    if (!h)
        return mcs_fail(err, MCS_ERR_MISSING_CONTEXT, "no reader");
    struct mcs_layout layout;
    int32_t version = 0;
    mcs_result res = check_version(h, KIND_STATISTICS, MCS_EXR_SCHEMA_VERSION, &version, err);
    if (res == MCS_OK)
        res = read_layout(h, &layout, err);
    if (res == MCS_OK)
        res = check_bytes(r, (uint64_t)layout.nplanes + MCS_CHANNELS + 1, err);
    if (res == MCS_OK) {
        res = mcs_frame_init(out, &layout, h->width, h->height);
        if (res != MCS_OK)
            return mcs_fail(err, res, "frame of %ux%u: %s", h->width, h->height, mcs_strerror(res));
    }
    if (res == MCS_OK)
        res = read_frame_attrs(h, out, err);
    if (res == MCS_OK)
        res = frame_targets(r, out, err);
    if (res == MCS_OK)
        res = mcs_exr_reader_decode(r, err);
    if (res != MCS_OK)
        mcs_frame_fini(out);
    return res;
}

/* Prefix the file name to a message that does not have it yet. */
static mcs_result with_path(mcs_result r, const char *path, char *err)
{
    if (r != MCS_OK && err && strncmp(err, path, strlen(path)) != 0) {
        char tmp[MCS_ERR_LEN];
        snprintf(tmp, sizeof tmp, "%s", err);
        return mcs_fail(err, r, "%s: %s", path, tmp);
    }
    return r;
}

typedef mcs_result (*from_reader_fn)(struct mcs_exr_reader *r, void *out, char *err);

/* Open path, run fn on the reader, close: the shape of both schema readers. */
static mcs_result read_with(const char *path, const struct mcs_exr_limits *lim, from_reader_fn fn,
                            void *out, char *err)
{
    struct mcs_exr_reader *r = NULL;
    mcs_result res = mcs_exr_open(&r, path, lim, err);
    if (res == MCS_OK)
        res = with_path(fn(r, out, err), path, err);
    mcs_exr_close(&r);
    return res;
}

static mcs_result frame_from_reader(struct mcs_exr_reader *r, void *out, char *err)
{
    return mcs_exr_schema_frame_from_reader(r, out, err);
}

mcs_result mcs_exr_schema_read_frame(const char *path, const struct mcs_exr_limits *lim,
                                     struct mcs_frame *out, char err[MCS_ERR_LEN])
{
    if (!out)
        return mcs_fail(err, MCS_ERR_MISSING_CONTEXT, "no frame");
    memset(out, 0, sizeof *out);
    return read_with(path, lim, frame_from_reader, out, err);
}

/* ---- result images ----------------------------------------------------------------------- */

struct layer_desc {
    uint32_t bit; /* 0: the denoised image */
    const char *prefix;
    const char *const *suffix;
};

static const struct layer_desc float_layers[] = {
    {0, NULL, rgb_suffix},
    {MCS_RESULT_LAYER_NOISY, "noisy", rgb_suffix},
    {MCS_RESULT_LAYER_VARIANCE, "variance", rgb_suffix},
    {MCS_RESULT_LAYER_DENOISED_VARIANCE, "denoised_variance", rgb_suffix},
    {MCS_RESULT_LAYER_ALBEDO, "Albedo", rgb_suffix},
    {MCS_RESULT_LAYER_NORMAL, "N", xyz_suffix},
};
#define N_FLOAT_LAYERS (sizeof float_layers / sizeof float_layers[0])

static float *layer_plane_const(const struct mcs_result_image *img, const struct layer_desc *d)
{
    return mcs_result_image_layer(img, d->bit);
}

/* Finite copy of a plane triple when it holds a non-finite value (else NULL). */
static float *finite_copy(const float *p, size_t px, bool *oom)
{
    size_t i = 0;
    while (i < px * MCS_CHANNELS && isfinite(p[i]))
        i++;
    if (i == px * MCS_CHANNELS)
        return NULL;
    float *q = malloc(px * MCS_CHANNELS * sizeof *q);
    if (!q) {
        *oom = true;
        return NULL;
    }
    for (i = 0; i < px * MCS_CHANNELS; i++)
        q[i] = isfinite(p[i]) ? p[i] : 0.0f;
    return q;
}

/* Channels of every present layer; sanitised copies are owned by img, the rest borrowed. */
static mcs_result result_channels(struct mcs_exr_image *img, const struct mcs_result_image *ri,
                                  char *err)
{
    const size_t px = (size_t)ri->width * ri->height;
    mcs_result r = MCS_OK;
    for (size_t i = 0; i < N_FLOAT_LAYERS && r == MCS_OK; i++) {
        const struct layer_desc *d = &float_layers[i];
        float *p = layer_plane_const(ri, d);
        if (!p)
            continue;
        bool oom = false;
        float *copy = finite_copy(p, px, &oom);
        r = oom ? mcs_fail(err, MCS_ERR_OUT_OF_MEMORY, "out of memory")
                : add_triple(img, d->prefix, d->suffix, MCS_EXR_FLOAT, copy ? copy : p, err);
        for (uint32_t c = 0; copy && r == MCS_OK && c < MCS_CHANNELS; c++)
            img->channels[img->nchannels - MCS_CHANNELS + c].owned = c == 0;
        if (copy && r != MCS_OK)
            free(copy);
    }
    if (r == MCS_OK && ri->n)
        r = mcs_exr_image_add_channel(img, "n", MCS_EXR_UINT, ri->n, NULL, err);
    return r;
}

static mcs_result result_attrs(struct mcs_exr_image *img, const struct mcs_result_image *ri,
                               char *err)
{
    mcs_result r = set_common(img, KIND_RESULT, MCS_EXR_RESULT_SCHEMA_VERSION);
    if (r == MCS_OK)
        r = mcs_exr_image_set_string(img, ATTR_VARIANT, ri->variant);
    if (r == MCS_OK && ri->device[0])
        r = mcs_exr_image_set_string(img, ATTR_DEVICE, ri->device);
    if (r == MCS_OK && ri->denoise_seconds >= 0)
        r = mcs_exr_image_set_double(img, ATTR_SECONDS, ri->denoise_seconds);
    if (r == MCS_OK)
        r = mcs_exr_image_set_double(img, ATTR_SCALE, ri->scale);
    if (r == MCS_OK)
        r = set_u64(img, ATTR_NONFINITE, mcs_result_image_nonfinite_total(ri));
    if (r == MCS_OK)
        r = set_u64(img, ATTR_SPP, ri->spp);
    return r == MCS_OK ? r : mcs_fail(err, r, "result attributes: %s", mcs_strerror(r));
}

mcs_result mcs_exr_schema_write_result(const char *path, const struct mcs_result_image *ri,
                                       const struct mcs_exr_write_opts *opts, char err[MCS_ERR_LEN])
{
    if (!path || !ri)
        return mcs_fail(err, MCS_ERR_MISSING_CONTEXT, "no path or result image");
    if (!ri->rgb)
        return mcs_fail(err, MCS_ERR_INVALID_ARGUMENT, "%s: no denoised image", path);
    if (!isfinite(ri->scale) || ri->scale <= 0)
        return mcs_fail(err, MCS_ERR_INVALID_ARGUMENT, "%s: scale %g is not finite and positive",
                        path, ri->scale);
    struct mcs_exr_image img;
    mcs_result r = mcs_exr_image_init(&img, ri->width, ri->height, err);
    if (r == MCS_OK)
        r = result_channels(&img, ri, err);
    if (r == MCS_OK)
        r = result_attrs(&img, ri, err);
    if (r == MCS_OK)
        r = mcs_exr_write(path, &img, opts, err);
    mcs_exr_image_fini(&img);
    return r;
}

static uint64_t result_planes(uint32_t layers)
{
    uint64_t n = MCS_CHANNELS; /* the denoised image */
    for (size_t i = 0; i < N_FLOAT_LAYERS; i++)
        n += (layers & float_layers[i].bit) ? MCS_CHANNELS : 0;
    return n + ((layers & MCS_RESULT_LAYER_COUNT) ? 1 : 0);
}

/* Layers whose three channels all exist; a partial layer is an error naming the gap. */
static mcs_result result_census(const struct mcs_exr_image *h, uint32_t *layers, char *err)
{
    *layers = mcs_exr_image_find(h, "n") ? MCS_RESULT_LAYER_COUNT : 0;
    for (size_t i = 0; i < N_FLOAT_LAYERS; i++) {
        const struct layer_desc *d = &float_layers[i];
        uint32_t bits = 0;
        for (int c = 0; c < MCS_CHANNELS; c++) {
            char name[CHANNEL_NAME_MAX];
            const bool fits = join_name(name, d->prefix, d->suffix[c]);
            bits |= fits && mcs_exr_image_find(h, name) ? 1u << c : 0;
        }
        bool present;
        mcs_result r = triple_bits(bits, d->prefix ? d->prefix : "", d->suffix, &present, err);
        if (r != MCS_OK)
            return r;
        if (!d->bit && !present)
            return mcs_fail(err, MCS_ERR_FILE_FORMAT, "missing channel R");
        *layers |= present ? d->bit : 0;
    }
    return MCS_OK;
}

/* mcstat.scale: required from version 2; version 1 stored the variances unscaled (scale 1). */
static mcs_result result_read_scale(const struct mcs_exr_image *h, int32_t version,
                                    struct mcs_result_image *ri, char *err)
{
    ri->scale = 1.0;
    if (version < MCS_EXR_RESULT_SCHEMA_VERSION)
        return MCS_OK;
    if (mcs_exr_image_get_double(h, ATTR_SCALE, &ri->scale) != MCS_OK || !isfinite(ri->scale) ||
        ri->scale <= 0)
        return mcs_fail(err, MCS_ERR_FILE_FORMAT, "missing or non-positive double %s", ATTR_SCALE);
    return MCS_OK;
}

static mcs_result result_read_attrs(const struct mcs_exr_image *h, int32_t version,
                                    struct mcs_result_image *ri, char *err)
{
    const char *s = NULL;
    if (mcs_exr_image_get_string(h, ATTR_VARIANT, &s) == MCS_OK)
        snprintf(ri->variant, sizeof ri->variant, "%s", s);
    if (mcs_exr_image_get_string(h, ATTR_DEVICE, &s) == MCS_OK)
        snprintf(ri->device, sizeof ri->device, "%s", s);
    if (mcs_exr_image_get_double(h, ATTR_SECONDS, &ri->denoise_seconds) != MCS_OK)
        ri->denoise_seconds = -1.0;
    mcs_result r = result_read_scale(h, version, ri, err);
    if (r == MCS_OK)
        r = get_u64(h, ATTR_NONFINITE, &ri->nonfinite, err);
    return r == MCS_OK ? get_u64(h, ATTR_SPP, &ri->spp, err) : r;
}

static mcs_result result_targets(struct mcs_exr_reader *rd, struct mcs_result_image *ri, char *err)
{
    mcs_result r = MCS_OK;
    for (size_t i = 0; i < N_FLOAT_LAYERS && r == MCS_OK; i++) {
        float *p = layer_plane_const(ri, &float_layers[i]);
        if (p)
            r = target_triple(rd, float_layers[i].prefix, float_layers[i].suffix, p, err);
    }
    return r == MCS_OK && ri->n ? target_count(rd, ri->n, err) : r;
}

static mcs_result result_from_reader(struct mcs_exr_reader *rd, void *dst, char *err)
{
    struct mcs_result_image *out = dst;
    const struct mcs_exr_image *h = mcs_exr_reader_header(rd);
    uint32_t layers = 0;
    int32_t version = 0;
    mcs_result r = check_version(h, KIND_RESULT, MCS_EXR_RESULT_SCHEMA_VERSION, &version, err);
    if (r == MCS_OK)
        r = result_census(h, &layers, err);
    if (r == MCS_OK)
        r = check_bytes(rd, result_planes(layers), err);
    if (r == MCS_OK) {
        r = mcs_result_image_init(out, h->width, h->height, layers);
        if (r != MCS_OK)
            return mcs_fail(err, r, "result of %ux%u: %s", h->width, h->height, mcs_strerror(r));
    }
    if (r == MCS_OK)
        r = result_read_attrs(h, version, out, err);
    if (r == MCS_OK)
        r = result_targets(rd, out, err);
    if (r == MCS_OK)
        r = mcs_exr_reader_decode(rd, err);
    if (r != MCS_OK)
        mcs_result_image_fini(out);
    return r;
}

mcs_result mcs_exr_schema_read_result(const char *path, const struct mcs_exr_limits *lim,
                                      struct mcs_result_image *out, char err[MCS_ERR_LEN])
{
    if (!out)
        return mcs_fail(err, MCS_ERR_MISSING_CONTEXT, "no result image");
    memset(out, 0, sizeof *out);
    return read_with(path, lim, result_from_reader, out, err);
}
