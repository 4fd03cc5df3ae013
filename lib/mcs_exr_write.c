/*
 * mcs_exr_write: single-part EXR writing (mcs_exr.h) through mcs_outfile.
 *
 * The file is written to a unique temporary file of mcs_outfile (never a fixed "<path>.tmp",
 * never a followed link) and renamed over the output once complete and fsynced.
 */
#include "mcs_exr_internal.h"

#include <errno.h>
#include <sched.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <unistd.h>

#include "mcs_outfile.h"

#define EXR_MIN_ZIP_LEVEL 1
#define EXR_MAX_ZIP_LEVEL 9

static const struct {
    const char *name;
    enum mcs_exr_compression ours;
    exr_compression_t core;
} compressions[] = {
    {"zip", MCS_EXR_COMPRESSION_ZIP, EXR_COMPRESSION_ZIP},
    {"none", MCS_EXR_COMPRESSION_NONE, EXR_COMPRESSION_NONE},
    {"rle", MCS_EXR_COMPRESSION_RLE, EXR_COMPRESSION_RLE},
    {"zips", MCS_EXR_COMPRESSION_ZIPS, EXR_COMPRESSION_ZIPS},
    {"piz", MCS_EXR_COMPRESSION_PIZ, EXR_COMPRESSION_PIZ},
    {"pxr24", MCS_EXR_COMPRESSION_PXR24, EXR_COMPRESSION_PXR24},
    {"b44", MCS_EXR_COMPRESSION_B44, EXR_COMPRESSION_B44},
    {"b44a", MCS_EXR_COMPRESSION_B44A, EXR_COMPRESSION_B44A},
};
#define N_COMPRESSIONS (sizeof compressions / sizeof compressions[0])

static int64_t stream_write(exr_const_context_t ctxt, void *ud, const void *buf, uint64_t sz,
                            uint64_t offset, exr_stream_error_func_ptr_t error_cb)
{
    struct mcs_exr_stream *s = ud;
    (void)ctxt;
    (void)error_cb;
    uint64_t done = 0;
    while (done < sz) {
        ssize_t k = pwrite(s->fd, (const uint8_t *)buf + done, sz - done, (off_t)(offset + done));
        if (k < 0 && errno == EINTR)
            continue;
        if (k <= 0)
            return -1;
        done += (uint64_t)k;
    }
    return (int64_t)done;
}

const char *mcs_exr_compression_name(enum mcs_exr_compression c)
{
    for (size_t i = 0; i < N_COMPRESSIONS; i++)
        if (compressions[i].ours == c)
            return compressions[i].name;
    return "?";
}

mcs_result mcs_exr_compression_parse(const char *name, enum mcs_exr_compression *out)
{
    for (size_t i = 0; name && i < N_COMPRESSIONS; i++)
        if (strcasecmp(name, compressions[i].name) == 0) {
            *out = compressions[i].ours;
            return MCS_OK;
        }
    return MCS_ERR_INVALID_ARGUMENT;
}

static bool core_compression(enum mcs_exr_compression c, exr_compression_t *out)
{
    for (size_t i = 0; i < N_COMPRESSIONS; i++)
        if (compressions[i].ours == c) {
            *out = compressions[i].core;
            return true;
        }
    return false;
}

static exr_pixel_type_t core_pixel(enum mcs_exr_pixel t)
{
    return t == MCS_EXR_UINT   ? EXR_PIXEL_UINT
           : t == MCS_EXR_HALF ? EXR_PIXEL_HALF
                               : EXR_PIXEL_FLOAT;
}
/* ---- writing ----------------------------------------------------------------------------- */

/*
 * Writing is split in two: every thread packs and compresses its own chunks (round-robin,
 * each thread in increasing order) with its own encode pipeline, and the pipeline's write_fn
 * hands the compressed chunk to the core strictly in chunk order, because an INCREASING_Y
 * file must store chunks in that order and the core's writer is not reentrant. The thread
 * owning the lowest unwritten chunk is never waiting, so the hand-over cannot deadlock; a
 * failure anywhere raises `failed` and releases every waiter.
 */
struct exr_writer {
    exr_context_t ctx;
    struct mcs_exr_stream st;
    const struct mcs_exr_image *img;
    uint32_t tile;              /* tile size, 0 for scanlines */
    uint32_t threads;           /* 0: OpenMP's default */
    int32_t lines;              /* scanlines per chunk */
    int32_t nchunks_x, nchunks; /* chunk grid */
    _Atomic int32_t next;       /* the next chunk to hand to the core */
    _Atomic bool failed;
};

struct writer_job {
    struct exr_writer *w;
    exr_encode_pipeline_t enc;
    bool enc_live; /* enc initialised: destroy it */
    uint32_t *map; /* [enc.channel_count] image channel of encoder channel k */
    int32_t index; /* chunk being encoded */
};

static exr_perceptual_treatment_t channel_percept(const char *name)
{
    /* Only lossy codecs (B44) look at this: colour is perceptually logarithmic. */
    const bool colour =
        !strcmp(name, "R") || !strcmp(name, "G") || !strcmp(name, "B") || !strcmp(name, "Y");
    return colour ? EXR_PERCEPTUALLY_LOGARITHMIC : EXR_PERCEPTUALLY_LINEAR;
}

static exr_result_t writer_attrs(struct exr_writer *w)
{
    exr_result_t rv = EXR_ERR_SUCCESS;
    for (uint32_t i = 0; i < w->img->nattrs && rv == EXR_ERR_SUCCESS; i++) {
        const struct mcs_exr_attr *a = &w->img->attrs[i];
        if (a->type == MCS_EXR_ATTR_STRING)
            rv = exr_attr_set_string(w->ctx, EXR_PART, a->name, a->s);
        else if (a->type == MCS_EXR_ATTR_INT)
            rv = exr_attr_set_int(w->ctx, EXR_PART, a->name, a->i);
        else
            rv = exr_attr_set_double(w->ctx, EXR_PART, a->name, a->d);
    }
    return rv;
}

/* Part, required attributes, channels and metadata; then the header goes out. */
static exr_result_t writer_define(struct exr_writer *w, const struct mcs_exr_write_opts *o,
                                  exr_compression_t comp)
{
    int part = -1;
    const exr_storage_t storage = w->tile ? EXR_STORAGE_TILED : EXR_STORAGE_SCANLINE;
    exr_result_t rv = exr_add_part(w->ctx, "mcstat", storage, &part);
    if (rv == EXR_ERR_SUCCESS)
        rv = exr_initialize_required_attr_simple(w->ctx, part, (int32_t)w->img->width,
                                                 (int32_t)w->img->height, comp);
    if (rv == EXR_ERR_SUCCESS && w->tile)
        rv = exr_set_tile_descriptor(w->ctx, part, w->tile, w->tile, EXR_TILE_ONE_LEVEL,
                                     EXR_TILE_ROUND_DOWN);
    if (rv == EXR_ERR_SUCCESS && (comp == EXR_COMPRESSION_ZIP || comp == EXR_COMPRESSION_ZIPS))
        rv = exr_set_zip_compression_level(w->ctx, part,
                                           o->zip_level ? o->zip_level : MCS_EXR_DEFAULT_ZIP_LEVEL);
    for (uint32_t i = 0; i < w->img->nchannels && rv == EXR_ERR_SUCCESS; i++) {
        const struct mcs_exr_channel *ch = &w->img->channels[i];
        rv = exr_add_channel(w->ctx, part, ch->name, core_pixel(ch->type),
                             channel_percept(ch->name), 1, 1);
    }
    if (rv == EXR_ERR_SUCCESS)
        rv = writer_attrs(w);
    if (rv == EXR_ERR_SUCCESS)
        rv = exr_write_header(w->ctx);
    return rv;
}

/* Point encoder channel k at pixel (x0, y0) of its image plane. */
static void writer_bind(struct writer_job *j, int32_t x0, int32_t y0)
{
    const struct mcs_exr_image *img = j->w->img;
    const size_t line = (size_t)img->width * EXR_ELEM_BYTES;
    for (int16_t k = 0; k < j->enc.channel_count; k++) {
        exr_coding_channel_info_t *c = &j->enc.channels[k];
        const struct mcs_exr_channel *ch = &img->channels[j->map[k]];
        c->user_bytes_per_element = EXR_ELEM_BYTES;
        c->user_data_type = mcs_exr_memory_pixel(c->data_type);
        c->user_pixel_stride = EXR_ELEM_BYTES;
        c->user_line_stride = (int32_t)line;
        c->encode_from_ptr =
            (const uint8_t *)ch->data + (size_t)y0 * line + (size_t)x0 * EXR_ELEM_BYTES;
    }
}

static exr_result_t writer_map(struct writer_job *j)
{
    j->map = calloc((size_t)j->enc.channel_count + 1, sizeof *j->map);
    if (!j->map)
        return EXR_ERR_OUT_OF_MEMORY;
    for (int16_t k = 0; k < j->enc.channel_count; k++) {
        const struct mcs_exr_channel *ch =
            mcs_exr_image_find(j->w->img, j->enc.channels[k].channel_name);
        if (!ch)
            return EXR_ERR_INVALID_ARGUMENT;
        j->map[k] = (uint32_t)(ch - j->w->img->channels);
    }
    return EXR_ERR_SUCCESS;
}

/* yield_until_ready_fn of our pipelines: wait until every earlier chunk is in the file. */
static exr_result_t writer_wait_turn(exr_encode_pipeline_t *enc)
{
    const struct writer_job *j = enc->encoding_user_data;
    struct exr_writer *w = j->w;
    while (atomic_load_explicit(&w->next, memory_order_acquire) != j->index) {
        if (atomic_load_explicit(&w->failed, memory_order_relaxed))
            return EXR_ERR_WRITE_IO; /* another thread failed: its chunk never comes */
        sched_yield();
    }
    return EXR_ERR_SUCCESS;
}

/* write_fn of our pipelines: hand the chunk to the core, then pass the turn. */
static exr_result_t writer_write(exr_encode_pipeline_t *enc)
{
    const struct writer_job *j = enc->encoding_user_data;
    struct exr_writer *w = j->w;
    const exr_chunk_info_t *ci = &enc->chunk;
    exr_result_t rv = w->tile
                          ? exr_write_tile_chunk(w->ctx, EXR_PART, ci->start_x, ci->start_y, 0, 0,
                                                 enc->compressed_buffer, enc->compressed_bytes)
                          : exr_write_scanline_chunk(w->ctx, EXR_PART, ci->start_y,
                                                     enc->compressed_buffer, enc->compressed_bytes);
    if (rv == EXR_ERR_SUCCESS)
        atomic_store_explicit(&w->next, j->index + 1, memory_order_release);
    return rv;
}

static exr_result_t writer_chunk(struct writer_job *j)
{
    struct exr_writer *w = j->w;
    const int32_t cx = j->index % w->nchunks_x, cy = j->index / w->nchunks_x;
    exr_chunk_info_t ci;
    exr_result_t rv = w->tile ? exr_write_tile_chunk_info(w->ctx, EXR_PART, cx, cy, 0, 0, &ci)
                              : exr_write_scanline_chunk_info(w->ctx, EXR_PART, cy * w->lines, &ci);
    if (rv != EXR_ERR_SUCCESS)
        return rv;
    const bool first = !j->enc_live;
    rv = first ? exr_encoding_initialize(w->ctx, EXR_PART, &ci, &j->enc)
               : exr_encoding_update(w->ctx, EXR_PART, &ci, &j->enc);
    j->enc_live = true;
    if (rv == EXR_ERR_SUCCESS && first)
        rv = writer_map(j);
    if (rv != EXR_ERR_SUCCESS)
        return rv;
    /* Tiled chunk coordinates are tile indices (ECOSYSTEM.md §7.2). */
    const int32_t t = (int32_t)w->tile;
    writer_bind(j, t ? cx * t : 0, t ? cy * t : cy * w->lines);
    if (first) {
        rv = exr_encoding_choose_default_routines(w->ctx, EXR_PART, &j->enc);
        j->enc.yield_until_ready_fn = writer_wait_turn;
        j->enc.write_fn = writer_write;
        j->enc.encoding_user_data = j;
    }
    return rv == EXR_ERR_SUCCESS ? exr_encoding_run(w->ctx, EXR_PART, &j->enc) : rv;
}

/* Chunks t, t + nt, t + 2 nt, ... of one thread, with one pipeline. */
static exr_result_t writer_thread(void *arg, int32_t t, int32_t nt)
{
    struct exr_writer *w = arg;
    struct writer_job j = {.w = w, .enc = EXR_ENCODE_PIPELINE_INITIALIZER};
    exr_result_t rv = EXR_ERR_SUCCESS;
    for (j.index = t; j.index < w->nchunks && rv == EXR_ERR_SUCCESS; j.index += nt)
        rv = writer_chunk(&j);
    if (rv != EXR_ERR_SUCCESS)
        atomic_store(&w->failed, true);
    if (j.enc_live) {
        const exr_result_t drv = exr_encoding_destroy(w->ctx, &j.enc);
        rv = rv == EXR_ERR_SUCCESS ? drv : rv;
    }
    free(j.map);
    return rv;
}

static exr_result_t writer_pixels(struct exr_writer *w)
{
    const uint32_t width = w->img->width, height = w->img->height;
    if (w->tile) {
        w->lines = (int32_t)w->tile;
        w->nchunks_x = (int32_t)((width + w->tile - 1) / w->tile);
    } else {
        exr_result_t rv = exr_get_scanlines_per_chunk(w->ctx, EXR_PART, &w->lines);
        if (rv != EXR_ERR_SUCCESS)
            return rv;
        if (w->lines < 1)
            return EXR_ERR_INVALID_ARGUMENT;
        w->nchunks_x = 1;
    }
    w->nchunks = w->nchunks_x * (int32_t)((height + (uint32_t)w->lines - 1) / (uint32_t)w->lines);
    return mcs_exr_run_threads(w->nchunks, w->threads, writer_thread, w);
}

static mcs_result check_write_args(const char *path, const struct mcs_exr_image *img,
                                   const struct mcs_exr_write_opts *o, exr_compression_t *comp,
                                   char *err)
{
    if (!path || !img)
        return mcs_fail(err, MCS_ERR_MISSING_CONTEXT, "no path or image");
    if (img->nchannels == 0 || img->width < 1 || img->height < 1)
        return mcs_fail(err, MCS_ERR_INVALID_ARGUMENT, "%s: empty image", path);
    for (uint32_t i = 0; i < img->nchannels; i++)
        if (!img->channels[i].data)
            return mcs_fail(err, MCS_ERR_INVALID_ARGUMENT, "%s: channel %s has no data", path,
                            img->channels[i].name);
    if (!core_compression(o->compression, comp))
        return mcs_fail(err, MCS_ERR_INVALID_ARGUMENT, "%s: unknown compression", path);
    if (o->zip_level && (o->zip_level < EXR_MIN_ZIP_LEVEL || o->zip_level > EXR_MAX_ZIP_LEVEL))
        return mcs_fail(err, MCS_ERR_INVALID_ARGUMENT, "%s: zip level %d", path, o->zip_level);
    if (o->threads > MCS_EXR_MAX_THREADS)
        return mcs_fail(err, MCS_ERR_INVALID_ARGUMENT, "%s: %u threads", path, o->threads);
    if (o->tile_size > MCS_EXR_DEFAULT_MAX_DIM)
        return mcs_fail(err, MCS_ERR_INVALID_ARGUMENT, "%s: tile size %u", path, o->tile_size);
    return MCS_OK;
}

mcs_result mcs_exr_write(const char *path, const struct mcs_exr_image *img,
                         const struct mcs_exr_write_opts *opts, char err[MCS_ERR_LEN])
{
    static const struct mcs_exr_write_opts defaults = {.compression = MCS_EXR_COMPRESSION_ZIP};
    const struct mcs_exr_write_opts *o = opts ? opts : &defaults;
    exr_compression_t comp = EXR_COMPRESSION_ZIP;
    mcs_result r = check_write_args(path, img, o, &comp, err);
    if (r != MCS_OK)
        return r;

    struct mcs_outfile out;
    r = mcs_outfile_open(&out, path, err);
    if (r != MCS_OK)
        return r;
    struct exr_writer w = {.img = img, .tile = o->tile_size, .threads = o->threads};
    atomic_init(&w.next, 0);
    atomic_init(&w.failed, false);
    mcs_exr_stream_init(&w.st);
    w.st.fd = out.fd; /* borrowed: the outfile closes it */

    exr_context_initializer_t ini = mcs_exr_stream_initializer(&w.st);
    ini.write_fn = stream_write;
    exr_result_t rv = exr_start_write(&w.ctx, path, EXR_WRITE_FILE_DIRECTLY, &ini);
    if (rv == EXR_ERR_SUCCESS)
        rv = writer_define(&w, o, comp);
    if (rv == EXR_ERR_SUCCESS)
        rv = writer_pixels(&w);
    /* exr_finish writes the chunk offset table: its result matters. */
    exr_result_t frv = exr_finish(&w.ctx);
    rv = rv == EXR_ERR_SUCCESS ? frv : rv;
    if (rv != EXR_ERR_SUCCESS) {
        mcs_outfile_abort(&out);
        return mcs_exr_core_fail(err, &w.st, rv, false, path);
    }
    return mcs_outfile_commit(&out, err);
}
mcs_result mcs_exr_write_rgb(const char *path, const float *rgb, uint32_t width, uint32_t height,
                             enum mcs_exr_pixel type, char err[MCS_ERR_LEN])
{
    static const char *const names[MCS_EXR_RGB_CHANNELS] = {"R", "G", "B"};
    if (!rgb || type == MCS_EXR_UINT)
        return mcs_fail(err, MCS_ERR_INVALID_ARGUMENT, "%s: no RGB data or integer type",
                        path ? path : "?");
    struct mcs_exr_image img;
    mcs_result res = mcs_exr_image_init(&img, width, height, err);
    const size_t plane = (size_t)width * height;
    for (int c = 0; c < MCS_EXR_RGB_CHANNELS && res == MCS_OK; c++)
        res = mcs_exr_image_add_channel(&img, names[c], type, (float *)rgb + (size_t)c * plane,
                                        NULL, err);
    if (res == MCS_OK)
        res = mcs_exr_write(path, &img, NULL, err);
    mcs_exr_image_fini(&img);
    return res;
}
