/*
 * job: creation, tiling and the uniform schedules of one frame.
 *
 * Tiles are laid out row-major from the top-left, tile_size × tile_size, the last row and
 * column cut at the frame edge. Their order is the lease order and never changes for a job.
 */
#include "job.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define JOB_ROWS_INITIAL 16 /* convergence rows allocated at first */

static const char *const job_state_names[] = {"running", "iterating", "done", "failed",
                                              "cancelled"};

const char *job_state_name(enum job_state s)
{
    if ((unsigned)s >= sizeof job_state_names / sizeof job_state_names[0])
        return "?";
    return job_state_names[s];
}

bool job_is_adaptive(const struct job *j)
{
    const struct mcs_variant_info *vi = mcs_variant_info(j->spec.variant);
    return vi && vi->adaptive != MCS_ADAPTIVE_NONE;
}

const char *job_allocation_name(enum job_allocation a)
{
    return a == JOB_ALLOCATION_ABSOLUTE ? JOB_ALLOCATION_NAME_ABSOLUTE
                                        : JOB_ALLOCATION_NAME_RELATIVE;
}

bool job_is_lagged(const struct job *j)
{
    return j->spec.lagged_budget && job_is_adaptive(j);
}

mcs_result job_spec_validate(const struct job_spec *s, uint64_t max_pixels, char err[MCS_ERR_LEN])
{
    if (!mcs_variant_info(s->variant))
        return mcs_fail(err, MCS_ERR_INVALID_ARGUMENT, "unknown variant %d", (int)s->variant);
    if (s->width == 0 || s->height == 0 || (uint64_t)s->width * s->height > max_pixels)
        return mcs_fail(err, MCS_ERR_INVALID_ARGUMENT, "frame %ux%u outside 1..%llu pixels",
                        s->width, s->height, (unsigned long long)max_pixels);
    if (s->scene[0] == '\0' || memchr(s->scene, '\0', sizeof s->scene) == NULL)
        return mcs_fail(err, MCS_ERR_INVALID_ARGUMENT, "empty or unterminated scene path");
    if (!isfinite(s->film_scale) || s->film_scale <= 0)
        return mcs_fail(err, MCS_ERR_INVALID_ARGUMENT, "film scale %g is not positive",
                        s->film_scale);
    if (!isfinite(s->stop_seconds) || s->stop_seconds < 0 || !isfinite(s->stop_threshold) ||
        s->stop_threshold < 0)
        return mcs_fail(err, MCS_ERR_INVALID_ARGUMENT, "negative or non-finite stop condition");
    if (s->stop_spp == 0 && s->stop_seconds == 0 && s->stop_threshold == 0)
        return mcs_fail(err, MCS_ERR_INVALID_ARGUMENT,
                        "no stop condition (spp, time or threshold)");
    if (s->channels != 0 && s->channels != MCS_LAYOUT_CHANNELS_R &&
        s->channels != MCS_LAYOUT_CHANNELS_RGB)
        return mcs_fail(err, MCS_ERR_INVALID_ARGUMENT, "channel mask %u is neither %u nor %u",
                        s->channels, MCS_LAYOUT_CHANNELS_R, MCS_LAYOUT_CHANNELS_RGB);
    if (s->lagged_budget > 1)
        return mcs_fail(err, MCS_ERR_INVALID_ARGUMENT,
                        "option " JOB_OPTION_LAGGED_BUDGET " %u is neither 0 nor 1",
                        s->lagged_budget);
    if (s->allocation != JOB_ALLOCATION_RELATIVE && s->allocation != JOB_ALLOCATION_ABSOLUTE)
        return mcs_fail(err, MCS_ERR_INVALID_ARGUMENT, "unknown allocation %u", s->allocation);
    if (s->eval_every > JOB_EVAL_EVERY_MAX)
        return mcs_fail(err, MCS_ERR_INVALID_ARGUMENT,
                        "option " JOB_OPTION_EVAL_EVERY " %u outside 1..%u", s->eval_every,
                        JOB_EVAL_EVERY_MAX);
    return MCS_OK;
}

static mcs_result option_u64(const struct mcs_msg_option *o, uint64_t max, uint32_t *out,
                             char err[MCS_ERR_LEN])
{
    if (o->type != MCS_OPT_U64 || o->u64 < 1 || o->u64 > max)
        return mcs_fail(err, MCS_ERR_INVALID_ARGUMENT, "option %s: expected an integer in 1..%llu",
                        o->key, (unsigned long long)max);
    *out = (uint32_t)o->u64;
    return MCS_OK;
}

static mcs_result option_string(const struct mcs_msg_option *o, char out[JOB_WHY_MAX],
                                char err[MCS_ERR_LEN])
{
    if (o->type != MCS_OPT_STRING)
        return mcs_fail(err, MCS_ERR_INVALID_ARGUMENT, "option %s: expected a string", o->key);
    snprintf(out, JOB_WHY_MAX, "%s", o->str);
    return MCS_OK;
}

/* A 0/1 option: a bool, or a u64 0 or 1. */
static mcs_result option_flag(const struct mcs_msg_option *o, uint32_t *out, char err[MCS_ERR_LEN])
{
    if (o->type == MCS_OPT_BOOL) {
        *out = o->b ? 1 : 0;
        return MCS_OK;
    }
    if (o->type != MCS_OPT_U64 || o->u64 > 1)
        return mcs_fail(err, MCS_ERR_INVALID_ARGUMENT, "option %s: expected 0 or 1", o->key);
    *out = (uint32_t)o->u64;
    return MCS_OK;
}

/* Option allocation: the name of a rule of lib/mcs_budget.h. */
static mcs_result option_allocation(const struct mcs_msg_option *o, uint32_t *out,
                                    char err[MCS_ERR_LEN])
{
    if (o->type == MCS_OPT_STRING && strcmp(o->str, JOB_ALLOCATION_NAME_RELATIVE) == 0)
        *out = JOB_ALLOCATION_RELATIVE;
    else if (o->type == MCS_OPT_STRING && strcmp(o->str, JOB_ALLOCATION_NAME_ABSOLUTE) == 0)
        *out = JOB_ALLOCATION_ABSOLUTE;
    else
        return mcs_fail(err, MCS_ERR_INVALID_ARGUMENT,
                        "option %s: expected the string \"" JOB_ALLOCATION_NAME_RELATIVE
                        "\" or \"" JOB_ALLOCATION_NAME_ABSOLUTE "\"",
                        o->key);
    return MCS_OK;
}

/* Option channels: a layout channel mask the worker and the wire know (mcs_layout.h). */
static mcs_result option_channels(const struct mcs_msg_option *o, uint32_t *out,
                                  char err[MCS_ERR_LEN])
{
    if (o->type != MCS_OPT_U64 ||
        (o->u64 != MCS_LAYOUT_CHANNELS_R && o->u64 != MCS_LAYOUT_CHANNELS_RGB))
        return mcs_fail(err, MCS_ERR_INVALID_ARGUMENT,
                        "option %s: expected the channel mask %u (R alone, a grey scene) or %u "
                        "(R, G, B)",
                        o->key, MCS_LAYOUT_CHANNELS_R, MCS_LAYOUT_CHANNELS_RGB);
    *out = (uint32_t)o->u64;
    return MCS_OK;
}

mcs_result job_spec_option(struct job_spec *s, const struct mcs_msg_option *o,
                           char err[MCS_ERR_LEN])
{
    if (strcmp(o->key, JOB_OPTION_SPP_PER_ITERATION) == 0)
        return option_u64(o, UINT32_MAX, &s->fixed_spp, err);
    if (strcmp(o->key, JOB_OPTION_EVAL_EVERY) == 0)
        return option_u64(o, JOB_EVAL_EVERY_MAX, &s->eval_every, err);
    if (strcmp(o->key, JOB_OPTION_GUARD) == 0) {
        if (o->type != MCS_OPT_BOOL)
            return mcs_fail(err, MCS_ERR_INVALID_ARGUMENT, "option %s: expected a bool", o->key);
        s->guard_off = !o->b;
        return MCS_OK;
    }
    if (strcmp(o->key, JOB_OPTION_FEATURES) == 0) {
        /* Only the default features can be left out: depth is never filtered (§3.1). */
        if (o->type != MCS_OPT_U64 || (o->u64 & ~(uint64_t)MCS_FEATURES_DEFAULT) != 0)
            return mcs_fail(err, MCS_ERR_INVALID_ARGUMENT,
                            "option %s: expected a mask within %u (albedo %u, normal %u)", o->key,
                            MCS_FEATURES_DEFAULT, MCS_FEATURE_ALBEDO, MCS_FEATURE_NORMAL);
        s->features_off = MCS_FEATURES_DEFAULT & ~(uint32_t)o->u64;
        return MCS_OK;
    }
    if (strcmp(o->key, JOB_OPTION_FEATURES_WHY) == 0)
        return option_string(o, s->features_why, err);
    if (strcmp(o->key, JOB_OPTION_CHANNELS) == 0)
        return option_channels(o, &s->channels, err);
    if (strcmp(o->key, JOB_OPTION_CHANNELS_WHY) == 0)
        return option_string(o, s->channels_why, err);
    if (strcmp(o->key, JOB_OPTION_LAGGED_BUDGET) == 0)
        return option_flag(o, &s->lagged_budget, err);
    if (strcmp(o->key, JOB_OPTION_ALLOCATION) == 0)
        return option_allocation(o, &s->allocation, err);
    return mcs_fail(err, MCS_ERR_UNSUPPORTED, "unknown job option '%s'", o->key);
}

uint32_t job_spec_features(const struct job_spec *s)
{
    return MCS_FEATURES_DEFAULT & ~s->features_off;
}

uint32_t job_spec_channels(const struct job_spec *s)
{
    return s->channels == MCS_LAYOUT_CHANNELS_R ? MCS_LAYOUT_CHANNELS_R : MCS_LAYOUT_CHANNELS_RGB;
}

double job_mean_spp(const struct job *j)
{
    size_t npix = (size_t)j->spec.width * j->spec.height;
    long double sum = 0;
    for (size_t p = 0; p < npix; p++)
        sum += (long double)j->acc.count[p];
    return (double)(sum / (long double)npix);
}

uint32_t job_uniform_spp(const struct job *j, uint32_t iteration)
{
    uint64_t spp;
    if (job_is_adaptive(j))
        spp = JOB_ADAPTIVE_SPP;
    else if (j->spec.fixed_spp)
        spp = j->spec.fixed_spp;
    else if (iteration <= 1)
        spp = JOB_EXP_FIRST_SPP;
    else /* the total after iteration i is 4·2^(i−1): iteration i ≥ 2 adds 4·2^(i−2) */
        spp = iteration - 2 < 32 ? (uint64_t)JOB_EXP_FIRST_SPP << (iteration - 2) : UINT32_MAX;
    if (j->spec.stop_spp) {
        uint64_t have = j->acc.count[0]; /* uniform: every pixel has the same n */
        uint64_t left = j->spec.stop_spp > have ? j->spec.stop_spp - have : 1;
        if (spp > left)
            spp = left;
    }
    return spp > UINT32_MAX ? UINT32_MAX : (uint32_t)spp;
}

uint64_t job_tile_samples(const struct job *j, uint32_t t)
{
    const struct tile *tl = &j->tiles[t];
    uint64_t sum = 0;
    for (uint32_t y = tl->y0; y < tl->y0 + tl->h; y++)
        for (uint32_t x = tl->x0; x < tl->x0 + tl->w; x++)
            sum += j->budget[(size_t)y * j->spec.width + x];
    return sum;
}

void job_reset_tiles(struct job *j, double now_ms)
{
    for (uint32_t t = 0; t < j->ntiles; t++) {
        j->tiles[t].state = TILE_PENDING;
        j->tiles[t].holders = 0;
        j->tiles[t].leased_at_ms = 0;
    }
    j->tiles_done = 0;
    j->leases_out = 0;
    size_t npix = (size_t)j->spec.width * j->spec.height;
    j->iter_samples = 0;
    for (size_t p = 0; p < npix; p++)
        j->iter_samples += j->budget[p];
    j->iter_open_ms = now_ms;
    j->last_tile_ms = now_ms;
    j->transfer_ms = 0;
    j->merge_ms = 0;
}

void job_open_iteration(struct job *j, double now_ms)
{
    uint32_t spp = job_uniform_spp(j, j->iteration);
    size_t npix = (size_t)j->spec.width * j->spec.height;
    for (size_t p = 0; p < npix; p++)
        j->budget[p] = spp;
    job_reset_tiles(j, now_ms);
}

double job_wall_s(const struct job *j, double now_ms)
{
    return j->wall_before_s + (now_ms - j->resumed_at_ms) / 1000.0;
}

mcs_result job_add_row(struct job *j, const struct job_iter_row *row)
{
    if (j->nrows == j->rows_cap) {
        uint32_t cap = j->rows_cap ? 2 * j->rows_cap : JOB_ROWS_INITIAL;
        struct job_iter_row *r = realloc(j->rows, (size_t)cap * sizeof *r);
        if (!r)
            return MCS_ERR_OUT_OF_MEMORY;
        j->rows = r;
        j->rows_cap = cap;
    }
    j->rows[j->nrows++] = *row;
    return MCS_OK;
}

static mcs_result make_tiles(struct job *j, uint32_t tile_size)
{
    uint32_t tx = (j->spec.width + tile_size - 1) / tile_size;
    uint32_t ty = (j->spec.height + tile_size - 1) / tile_size;
    j->tiles = calloc((size_t)tx * ty, sizeof *j->tiles);
    if (!j->tiles)
        return MCS_ERR_OUT_OF_MEMORY;
    j->ntiles = tx * ty;
    j->tiles_x = tx;
    j->tile_size = tile_size;
    for (uint32_t t = 0; t < j->ntiles; t++) {
        struct tile *tl = &j->tiles[t];
        tl->x0 = (t % tx) * tile_size;
        tl->y0 = (t / tx) * tile_size;
        tl->w = j->spec.width - tl->x0 < tile_size ? j->spec.width - tl->x0 : tile_size;
        tl->h = j->spec.height - tl->y0 < tile_size ? j->spec.height - tl->y0 : tile_size;
    }
    return MCS_OK;
}

mcs_result job_create(uint64_t id, const struct job_spec *spec, uint32_t tile_size, const char *dir,
                      struct job **out, char err[MCS_ERR_LEN])
{
    *out = NULL;
    struct job *j = calloc(1, sizeof *j);
    if (!j)
        return MCS_ERR_OUT_OF_MEMORY;
    j->id = id;
    j->spec = *spec;
    j->ref_relmse = j->ref_mse = NAN;
    j->iteration = 1;
    j->next_image_spp = JOB_IMAGE_FIRST_SPP;
    if (strlen(dir) >= sizeof j->dir) {
        free(j);
        return mcs_fail(err, MCS_ERR_TOO_BIG, "job directory path too long");
    }
    memcpy(j->dir, dir, strlen(dir) + 1);
    mcs_result rc = mcs_layout_for_variant(spec->variant, job_spec_features(spec), &j->layout);
    /* The mask changes no plane (records stay RGB): leases carry it, acc stays plain. */
    j->layout.channels = job_spec_channels(spec);
    if (rc == MCS_OK)
        rc = mcs_stats_init(&j->acc, &j->layout, spec->width, spec->height);
    if (rc == MCS_OK) {
        j->budget = calloc((size_t)spec->width * spec->height, sizeof *j->budget);
        rc = j->budget ? make_tiles(j, tile_size) : MCS_ERR_OUT_OF_MEMORY;
    }
    if (rc != MCS_OK) {
        job_destroy(&j);
        return mcs_fail(err, rc, "cannot create job %llu: %s", (unsigned long long)id,
                        mcs_strerror(rc));
    }
    *out = j;
    return MCS_OK;
}

void job_drop_frame(struct job *j)
{
    if (!j->frame)
        return;
    mcs_frame_fini(j->frame);
    free(j->frame);
    j->frame = NULL;
}

void job_release_end_buffers(struct job *j)
{
    if (j->lag_end_running || j->state == JOB_RUNNING || j->state == JOB_ITERATING)
        return;
    job_drop_frame(j);
    if (j->lag_snap.acc) {
        mcs_stats_fini(&j->lag_snap);
        memset(&j->lag_snap, 0, sizeof j->lag_snap);
    }
}

void job_destroy(struct job **jp)
{
    if (!jp || !*jp)
        return;
    struct job *j = *jp;
    job_drop_frame(j);
    mcs_stats_fini(&j->acc);
    if (j->lag_snap.acc)
        mcs_stats_fini(&j->lag_snap);
    free(j->budget);
    free(j->budget_ahead);
    free(j->tiles);
    free(j->rows);
    free(j);
    *jp = NULL;
}
