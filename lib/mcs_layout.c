/*
 * mcs_layout: plane lists for statistics layouts and the layouts of every variant
 * (ALGORITHM.md §8.2). Transform 0 is the identity; other λ follow in the variant's order.
 */
#include "mcs_layout.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define LAMBDA_IDENTITY 1.0
#define ALBEDO_PLANES 3
#define NORMAL_PLANES 3
#define DEPTH_PLANES 1

static const char *const stat_exr_names[MCS_STAT_COUNT] = {"mean", "var", "skew", "kurt",
                                                           "cx",   "cy",  "mad"};

const char *mcs_stat_exr_name(enum mcs_stat s)
{
    return (unsigned)s < MCS_STAT_COUNT ? stat_exr_names[s] : "?";
}

static mcs_result layout_fail(char *err, const char *why, uint32_t k)
{
    if (err)
        snprintf(err, MCS_ERR_LEN, "invalid layout: %s (transform %u)", why, k);
    return MCS_ERR_LAYOUT;
}

static mcs_result check_transform(const struct mcs_layout *l, uint32_t k, char *err)
{
    const uint32_t s = l->stats[k];
    const double lam = l->lambda[k];
    if (!isfinite(lam) || lam <= 0.0)
        return layout_fail(err, "lambda must be finite and positive", k);
    for (uint32_t j = 0; j < k; j++)
        if (l->lambda[j] == lam)
            return layout_fail(err, "lambda listed twice", k);
    if (s & ~((1u << MCS_STAT_COUNT) - 1u))
        return layout_fail(err, "unknown statistic bit", k);
    if (s && !(s & MCS_STAT_BIT(MCS_STAT_MEAN)))
        return layout_fail(err, "statistics need the mean", k);
    if ((s & MCS_STAT_BIT(MCS_STAT_M3)) && !(s & MCS_STAT_BIT(MCS_STAT_M2)))
        return layout_fail(err, "M3 needs M2", k);
    if ((s & MCS_STAT_BIT(MCS_STAT_M4)) && !(s & MCS_STAT_BIT(MCS_STAT_M3)))
        return layout_fail(err, "M4 needs M3", k);
    return MCS_OK;
}

static uint32_t take_planes(uint32_t *next, uint32_t count)
{
    uint32_t first = *next;
    *next += count;
    return first;
}

mcs_result mcs_layout_finish(struct mcs_layout *l, char err[MCS_ERR_LEN])
{
    if (!l)
        return MCS_ERR_MISSING_CONTEXT;
    if (l->ntransforms < 1 || l->ntransforms > MCS_LAYOUT_MAX_TRANSFORMS)
        return layout_fail(err, "transform count out of range", l->ntransforms);
    if (l->lambda[0] != LAMBDA_IDENTITY)
        return layout_fail(err, "transform 0 must be the identity (lambda 1)", 0);
    if (!(l->stats[0] & MCS_STAT_BIT(MCS_STAT_MEAN)))
        return layout_fail(err, "transform 0 must carry the mean", 0);
    if (l->features & ~(uint32_t)(MCS_FEATURE_ALBEDO | MCS_FEATURE_NORMAL | MCS_FEATURE_DEPTH))
        return layout_fail(err, "unknown feature bit", 0);
    if (l->channels == 0)
        l->channels = MCS_LAYOUT_CHANNELS_RGB;
    if (l->channels != MCS_LAYOUT_CHANNELS_RGB && l->channels != MCS_LAYOUT_CHANNELS_R)
        return layout_fail(err, "channel mask must be R, G, B or R alone", 0);
    for (uint32_t k = 0; k < l->ntransforms; k++) {
        mcs_result r = check_transform(l, k, err);
        if (r != MCS_OK)
            return r;
    }

    uint32_t next = 0;
    l->plane_su = l->plane_sv = MCS_LAYOUT_NO_PLANE;
    if (mcs_layout_has_covariance(l)) {
        l->plane_su = take_planes(&next, 1);
        l->plane_sv = take_planes(&next, 1);
    }
    for (uint32_t k = 0; k < MCS_LAYOUT_MAX_TRANSFORMS; k++)
        for (int s = 0; s < MCS_STAT_COUNT; s++)
            l->plane[k][s] = (k < l->ntransforms && (l->stats[k] & MCS_STAT_BIT(s)))
                                 ? take_planes(&next, MCS_CHANNELS)
                                 : MCS_LAYOUT_NO_PLANE;
    l->plane_albedo = (l->features & MCS_FEATURE_ALBEDO) ? take_planes(&next, ALBEDO_PLANES)
                                                         : MCS_LAYOUT_NO_PLANE;
    l->plane_normal = (l->features & MCS_FEATURE_NORMAL) ? take_planes(&next, NORMAL_PLANES)
                                                         : MCS_LAYOUT_NO_PLANE;
    l->plane_depth = (l->features & MCS_FEATURE_DEPTH) ? take_planes(&next, DEPTH_PLANES)
                                                       : MCS_LAYOUT_NO_PLANE;
    l->nplanes = next;
    return MCS_OK;
}

static uint32_t set_mask(enum mcs_stat_set set)
{
    switch (set) {
    case MCS_SET_MEAN_M2:
        return MCS_STATS_MEAN_M2;
    case MCS_SET_MOMENTS:
        return MCS_STATS_MOMENTS;
    case MCS_SET_FULL:
        return MCS_STATS_FULL;
    case MCS_SET_STATMC:
        return MCS_STATS_STATMC;
    }
    return 0;
}

mcs_result mcs_layout_for_variant(enum mcs_variant v, uint32_t features, struct mcs_layout *out)
{
    const struct mcs_variant_info *info = mcs_variant_info(v);
    if (!info || !out)
        return MCS_ERR_INVALID_ARGUMENT;
    memset(out, 0, sizeof *out);
    snprintf(out->name, sizeof out->name, "%s", info->name);
    out->ntransforms = 1;
    out->lambda[0] = LAMBDA_IDENTITY;
    out->stats[0] = MCS_STAT_BIT(MCS_STAT_MEAN);
    if (info->mean_test == MCS_MEAN_TEST_NONE)
        return mcs_layout_finish(out, NULL);

    const uint32_t mask = set_mask(info->set);
    for (uint32_t i = 0; i < info->nlambdas; i++) {
        const double lam = info->lambdas[i];
        if (lam == LAMBDA_IDENTITY) {
            out->stats[0] |= mask;
            continue;
        }
        out->lambda[out->ntransforms] = lam;
        out->stats[out->ntransforms] = mask;
        out->ntransforms++;
    }
    /* Adaptive sampling reads the untransformed variance even when λ = 1 is not tested. */
    if (info->adaptive != MCS_ADAPTIVE_NONE)
        out->stats[0] |= MCS_STATS_MEAN_M2;
    out->features = features;
    return mcs_layout_finish(out, NULL);
}

mcs_result mcs_layout_from_name(const char *name, struct mcs_layout *out)
{
    enum mcs_variant v;
    if (!mcs_variant_parse(name, &v))
        return MCS_ERR_INVALID_ARGUMENT;
    return mcs_layout_for_variant(v, MCS_FEATURES_DEFAULT, out);
}

int mcs_layout_find_lambda(const struct mcs_layout *l, double lambda)
{
    for (uint32_t k = 0; k < l->ntransforms; k++)
        if (l->lambda[k] == lambda)
            return (int)k;
    return -1;
}

bool mcs_layout_equal(const struct mcs_layout *a, const struct mcs_layout *b)
{
    if (a->ntransforms != b->ntransforms || a->features != b->features)
        return false;
    for (uint32_t k = 0; k < a->ntransforms; k++)
        if (a->lambda[k] != b->lambda[k] || a->stats[k] != b->stats[k])
            return false;
    return true;
}

bool mcs_layout_contains(const struct mcs_layout *outer, const struct mcs_layout *inner)
{
    if ((inner->features & outer->features) != inner->features)
        return false;
    for (uint32_t k = 0; k < inner->ntransforms; k++) {
        if (!inner->stats[k])
            continue;
        int j = mcs_layout_find_lambda(outer, inner->lambda[k]);
        if (j < 0 || (inner->stats[k] & outer->stats[j]) != inner->stats[k])
            return false;
    }
    return true;
}

bool mcs_layout_serves(const struct mcs_layout *l, enum mcs_variant v)
{
    struct mcs_layout need;
    if (mcs_layout_for_variant(v, MCS_FEATURES_DEFAULT, &need) != MCS_OK)
        return false;
    /* Features are guides the filter uses when present: a job leaves out those its scene does
     * not need (a constant one adds exact zeros to the range exponent), so only the
     * statistics decide. */
    need.features = 0;
    return mcs_layout_contains(l, &need);
}

uint32_t mcs_layout_served_variants(const struct mcs_layout *l)
{
    uint32_t mask = 0;
    for (int v = 0; v < MCS_VARIANT_COUNT; v++)
        if (mcs_layout_serves(l, (enum mcs_variant)v))
            mask |= 1u << v;
    return mask;
}

bool mcs_layout_has_covariance(const struct mcs_layout *l)
{
    const uint32_t cov = MCS_STAT_BIT(MCS_STAT_CX) | MCS_STAT_BIT(MCS_STAT_CY);
    for (uint32_t k = 0; k < l->ntransforms; k++)
        if (l->stats[k] & cov)
            return true;
    return false;
}

size_t mcs_layout_bytes_f32(const struct mcs_layout *l)
{
    return MCS_LAYOUT_COUNT_BYTES + sizeof(float) * (size_t)l->nplanes;
}

size_t mcs_layout_bytes_f64(const struct mcs_layout *l)
{
    return MCS_LAYOUT_WIRE_COUNT_BYTES + sizeof(double) * (size_t)l->nplanes;
}

uint32_t mcs_layout_planes_on(const struct mcs_layout *l, uint32_t channels)
{
    if (channels != MCS_LAYOUT_CHANNELS_R)
        return l->nplanes;
    uint32_t blocks = 0; /* statistics carried, each MCS_CHANNELS planes in nplanes */
    for (uint32_t k = 0; k < l->ntransforms; k++)
        for (int s = 0; s < MCS_STAT_COUNT; s++)
            blocks += (l->stats[k] & MCS_STAT_BIT(s)) != 0;
    return l->nplanes - blocks * (MCS_CHANNELS - 1);
}

void mcs_layout_encode(const struct mcs_layout *l, struct mcs_layout_wire *w)
{
    memset(w, 0, sizeof *w);
    w->ntransforms = l->ntransforms;
    for (uint32_t k = 0; k < l->ntransforms && k < MCS_LAYOUT_MAX_TRANSFORMS; k++) {
        w->lambda[k] = l->lambda[k];
        w->stats[k] = l->stats[k];
    }
    w->features = l->features;
    w->channels = l->channels ? l->channels : MCS_LAYOUT_CHANNELS_RGB;
}

/* Entries past ntransforms must be zero: a second encoding of one layout would break dedup. */
static mcs_result check_wire_unused(const struct mcs_layout_wire *w, char *err)
{
    for (uint32_t k = w->ntransforms; k < MCS_LAYOUT_MAX_TRANSFORMS; k++)
        if (w->stats[k] != 0 || w->lambda[k] != 0.0 || signbit(w->lambda[k]))
            return mcs_fail(err, MCS_ERR_LAYOUT,
                            "invalid layout: unused transform slot %u is not zero", k);
    return MCS_OK;
}

/* The lowest-numbered variant whose layout is l, so decoded layouts get a familiar name. */
static void name_decoded(struct mcs_layout *l)
{
    for (int v = 0; v < MCS_VARIANT_COUNT; v++) {
        struct mcs_layout cand;
        if (mcs_layout_for_variant((enum mcs_variant)v, l->features, &cand) == MCS_OK &&
            mcs_layout_equal(&cand, l)) {
            snprintf(l->name, sizeof l->name, "%s", cand.name);
            return;
        }
    }
    snprintf(l->name, sizeof l->name, "custom");
}

mcs_result mcs_layout_decode(const struct mcs_layout_wire *w, struct mcs_layout *l,
                             char err[MCS_ERR_LEN])
{
    if (!w || !l)
        return MCS_ERR_MISSING_CONTEXT;
    memset(l, 0, sizeof *l);
    if (w->ntransforms < 1 || w->ntransforms > MCS_LAYOUT_MAX_TRANSFORMS)
        return layout_fail(err, "transform count out of range", w->ntransforms);
    if (w->channels != MCS_LAYOUT_CHANNELS_RGB && w->channels != MCS_LAYOUT_CHANNELS_R)
        return mcs_fail(err, MCS_ERR_UNSUPPORTED,
                        "layout channel mask 0x%x: only 0x%x (R, G, B) and 0x%x (R, grey) exist",
                        w->channels, MCS_LAYOUT_CHANNELS_RGB, MCS_LAYOUT_CHANNELS_R);
    mcs_result r = check_wire_unused(w, err);
    if (r != MCS_OK)
        return r;
    l->ntransforms = w->ntransforms;
    for (uint32_t k = 0; k < w->ntransforms; k++) {
        l->lambda[k] = w->lambda[k];
        l->stats[k] = w->stats[k];
    }
    l->features = w->features;
    l->channels = w->channels;
    r = mcs_layout_finish(l, err);
    if (r != MCS_OK) {
        memset(l, 0, sizeof *l);
        return r;
    }
    name_decoded(l);
    return MCS_OK;
}

/* Shortest %g form of x that reads back as the same double. */
static int format_shortest(char *buf, size_t size, const char *sep, double x)
{
    enum { MIN_DIGITS = 1, MAX_DIGITS = 17 };
    int w = -1;
    for (int digits = MIN_DIGITS; digits <= MAX_DIGITS; digits++) {
        char tmp[64];
        snprintf(tmp, sizeof tmp, "%.*g", digits, x);
        if (strtod(tmp, NULL) == x || digits == MAX_DIGITS) {
            w = snprintf(buf, size, "%s%s", sep, tmp);
            break;
        }
    }
    return w;
}

mcs_result mcs_layout_lambdas_string(const struct mcs_layout *l, char *buf, size_t size)
{
    size_t used = 0;
    if (size == 0)
        return MCS_ERR_TOO_BIG;
    buf[0] = '\0';
    for (uint32_t k = 0; k < l->ntransforms; k++) {
        int w = format_shortest(buf + used, size - used, k ? "," : "", l->lambda[k]);
        if (w < 0 || (size_t)w >= size - used)
            return MCS_ERR_TOO_BIG;
        used += (size_t)w;
    }
    return MCS_OK;
}
