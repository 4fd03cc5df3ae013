/*
 * mcs_exr_read: EXR reading (mcs_exr.h): header parsing against limits, chunk decoding, the
 * RGB convenience reader.
 *
 * Decoding runs chunk ranges on OpenMP threads, each with its own decode pipeline (the core
 * allows concurrent chunk reads on one context).
 */
#include "mcs_exr_internal.h"

#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#define EXR_MAGIC_BYTES 4 /* 0x762f3101 little-endian opens every EXR file */

static const unsigned char exr_magic[EXR_MAGIC_BYTES] = {0x76, 0x2f, 0x31, 0x01};

static int64_t stream_read(exr_const_context_t ctxt, void *ud, void *buf, uint64_t sz,
                           uint64_t offset, exr_stream_error_func_ptr_t error_cb)
{
    struct mcs_exr_stream *s = ud;
    (void)ctxt;
    (void)error_cb;
    if (offset >= s->size || sz > s->size - offset)
        s->short_read = true;
    if (offset >= s->size)
        return 0;
    const uint64_t n = sz < s->size - offset ? sz : s->size - offset;
    if (s->mem) {
        memcpy(buf, s->mem + offset, n);
        return (int64_t)n;
    }
    uint64_t done = 0;
    while (done < n) {
        ssize_t k = pread(s->fd, (uint8_t *)buf + done, n - done, (off_t)(offset + done));
        if (k < 0 && errno == EINTR)
            continue;
        if (k < 0)
            return -1;
        if (k == 0)
            break;
        done += (uint64_t)k;
    }
    return (int64_t)done;
}

static int64_t stream_size(exr_const_context_t ctxt, void *ud)
{
    (void)ctxt;
    return (int64_t)((struct mcs_exr_stream *)ud)->size;
}

/* ---- reading ----------------------------------------------------------------------------- */

struct reader_target {
    uint8_t *dst;        /* borrowed; NULL: not decoded */
    size_t pixel_stride; /* bytes */
    size_t line_stride;  /* bytes */
    int32_t x_sampling, y_sampling;
};

struct mcs_exr_reader {
    exr_context_t ctx;
    struct mcs_exr_stream st;
    struct mcs_exr_image hdr;     /* channels without data, attributes */
    struct reader_target *target; /* [hdr.nchannels] */
    struct mcs_exr_limits lim;
    bool tiled;
    int32_t chunk_w, chunk_h; /* tile size, or (width, scanlines per chunk) */
    int32_t nchunks_x, nchunks;
    char path[MCS_ERR_LEN]; /* for messages */
};

static struct mcs_exr_limits limits_or_defaults(const struct mcs_exr_limits *lim)
{
    struct mcs_exr_limits l = lim ? *lim : (struct mcs_exr_limits){0};
    l.max_width = l.max_width ? l.max_width : MCS_EXR_DEFAULT_MAX_DIM;
    l.max_height = l.max_height ? l.max_height : MCS_EXR_DEFAULT_MAX_DIM;
    l.max_channels = l.max_channels ? l.max_channels : MCS_EXR_DEFAULT_MAX_CHANNELS;
    l.max_bytes = l.max_bytes ? l.max_bytes : MCS_EXR_DEFAULT_MAX_BYTES;
    l.max_threads = l.max_threads < MCS_EXR_MAX_THREADS ? l.max_threads : MCS_EXR_MAX_THREADS;
    return l;
}

static mcs_result reader_size(struct mcs_exr_reader *r, char *err)
{
    exr_attr_box2i_t dw;
    exr_result_t rv = exr_get_data_window(r->ctx, EXR_PART, &dw);
    if (rv != EXR_ERR_SUCCESS)
        return mcs_exr_core_fail(err, &r->st, rv, true, r->path);
    const int64_t w = (int64_t)dw.max.x - dw.min.x + 1, h = (int64_t)dw.max.y - dw.min.y + 1;
    if (w < 1 || h < 1)
        return mcs_fail(err, MCS_ERR_FILE_FORMAT, "%s: empty data window", r->path);
    if (w > r->lim.max_width || h > r->lim.max_height)
        return mcs_fail(err, MCS_ERR_TOO_BIG, "%s: %lldx%lld pixels exceed the limit %ux%u",
                        r->path, (long long)w, (long long)h, r->lim.max_width, r->lim.max_height);
    r->hdr.width = (uint32_t)w;
    r->hdr.height = (uint32_t)h;
    r->hdr.origin_x = dw.min.x;
    r->hdr.origin_y = dw.min.y;
    return MCS_OK;
}

static mcs_result reader_channels(struct mcs_exr_reader *r, char *err)
{
    const exr_attr_chlist_t *cl = NULL;
    exr_result_t rv = exr_get_channels(r->ctx, EXR_PART, &cl);
    if (rv != EXR_ERR_SUCCESS)
        return mcs_exr_core_fail(err, &r->st, rv, true, r->path);
    if (!cl || cl->num_channels < 1)
        return mcs_fail(err, MCS_ERR_FILE_FORMAT, "%s: no channels", r->path);
    if ((uint32_t)cl->num_channels > r->lim.max_channels)
        return mcs_fail(err, MCS_ERR_TOO_BIG, "%s: %d channels exceed the limit %u", r->path,
                        cl->num_channels, r->lim.max_channels);
    const uint32_t n = (uint32_t)cl->num_channels;
    r->hdr.channels = calloc(n, sizeof *r->hdr.channels);
    r->target = calloc(n, sizeof *r->target);
    if (!r->hdr.channels || !r->target)
        return mcs_fail(err, MCS_ERR_OUT_OF_MEMORY, "%s: out of memory", r->path);
    r->hdr.channel_cap = n;
    for (uint32_t i = 0; i < n; i++) {
        const exr_attr_chlist_entry_t *e = &cl->entries[i];
        struct mcs_exr_channel *ch = &r->hdr.channels[i];
        if (!e->name.str || e->name.length < 1 || e->name.length >= MCS_EXR_NAME_MAX)
            return mcs_fail(err, MCS_ERR_FILE_FORMAT, "%s: bad channel name", r->path);
        memcpy(ch->name, e->name.str, (size_t)e->name.length);
        ch->type = e->pixel_type == EXR_PIXEL_UINT   ? MCS_EXR_UINT
                   : e->pixel_type == EXR_PIXEL_HALF ? MCS_EXR_HALF
                                                     : MCS_EXR_FLOAT;
        r->target[i].x_sampling = e->x_sampling;
        r->target[i].y_sampling = e->y_sampling;
        r->hdr.nchannels++;
    }
    return MCS_OK;
}

/* Copy one string/int/double/float attribute; others (and oversized ones) are skipped. */
static mcs_result reader_attr(struct mcs_exr_reader *r, const exr_attribute_t *a)
{
    if (!a->name || !mcs_exr_valid_name(a->name) || mcs_exr_reserved_attr(a->name))
        return MCS_OK;
    switch (a->type) {
    case EXR_ATTR_STRING: {
        if (!a->string || !a->string->str || a->string->length < 0 ||
            a->string->length >= MCS_EXR_ATTR_STRING_MAX)
            return MCS_OK;
        char buf[MCS_EXR_ATTR_STRING_MAX];
        memcpy(buf, a->string->str, (size_t)a->string->length);
        buf[a->string->length] = '\0';
        return mcs_exr_image_set_string(&r->hdr, a->name, buf);
    }
    case EXR_ATTR_INT:
        return mcs_exr_image_set_int(&r->hdr, a->name, a->i);
    case EXR_ATTR_DOUBLE:
        return mcs_exr_image_set_double(&r->hdr, a->name, a->d);
    case EXR_ATTR_FLOAT:
        return mcs_exr_image_set_double(&r->hdr, a->name, (double)a->f);
    default:
        return MCS_OK;
    }
}

static mcs_result reader_attrs(struct mcs_exr_reader *r, char *err)
{
    int32_t count = 0;
    exr_result_t rv = exr_get_attribute_count(r->ctx, EXR_PART, &count);
    if (rv != EXR_ERR_SUCCESS)
        return mcs_exr_core_fail(err, &r->st, rv, true, r->path);
    for (int32_t i = 0; i < count && r->hdr.nattrs < MCS_EXR_MAX_ATTRS; i++) {
        const exr_attribute_t *a = NULL;
        rv = exr_get_attribute_by_index(r->ctx, EXR_PART, EXR_ATTR_LIST_FILE_ORDER, i, &a);
        if (rv != EXR_ERR_SUCCESS)
            return mcs_exr_core_fail(err, &r->st, rv, true, r->path);
        if (a && reader_attr(r, a) == MCS_ERR_OUT_OF_MEMORY)
            return mcs_fail(err, MCS_ERR_OUT_OF_MEMORY, "%s: out of memory", r->path);
    }
    return MCS_OK;
}

/* Chunk grid: tiles of level 0, or bands of scanlines. */
static mcs_result reader_chunks(struct mcs_exr_reader *r, char *err)
{
    exr_storage_t storage;
    exr_result_t rv = exr_get_storage(r->ctx, EXR_PART, &storage);
    if (rv != EXR_ERR_SUCCESS)
        return mcs_exr_core_fail(err, &r->st, rv, true, r->path);
    if (storage != EXR_STORAGE_SCANLINE && storage != EXR_STORAGE_TILED)
        return mcs_fail(err, MCS_ERR_FILE_FORMAT, "%s: deep images are not supported", r->path);
    r->tiled = storage == EXR_STORAGE_TILED;
    if (r->tiled) {
        uint32_t tw = 0, th = 0;
        exr_tile_level_mode_t lm;
        exr_tile_round_mode_t rm;
        rv = exr_get_tile_descriptor(r->ctx, EXR_PART, &tw, &th, &lm, &rm);
        if (rv != EXR_ERR_SUCCESS)
            return mcs_exr_core_fail(err, &r->st, rv, true, r->path);
        if (tw < 1 || th < 1 || tw > MCS_EXR_DEFAULT_MAX_DIM || th > MCS_EXR_DEFAULT_MAX_DIM)
            return mcs_fail(err, MCS_ERR_FILE_FORMAT, "%s: bad tile size %ux%u", r->path, tw, th);
        r->chunk_w = (int32_t)tw;
        r->chunk_h = (int32_t)th;
    } else {
        rv = exr_get_scanlines_per_chunk(r->ctx, EXR_PART, &r->chunk_h);
        if (rv != EXR_ERR_SUCCESS)
            return mcs_exr_core_fail(err, &r->st, rv, true, r->path);
        if (r->chunk_h < 1)
            return mcs_fail(err, MCS_ERR_FILE_FORMAT, "%s: bad scanlines per chunk", r->path);
        r->chunk_w = (int32_t)r->hdr.width;
    }
    r->nchunks_x = (int32_t)((r->hdr.width + (uint32_t)r->chunk_w - 1) / (uint32_t)r->chunk_w);
    const int32_t ny = (int32_t)((r->hdr.height + (uint32_t)r->chunk_h - 1) / (uint32_t)r->chunk_h);
    r->nchunks = r->nchunks_x * ny;
    return MCS_OK;
}

static mcs_result reader_check_magic(struct mcs_exr_reader *r, char *err)
{
    unsigned char head[EXR_MAGIC_BYTES] = {0};
    const int64_t got = stream_read(NULL, &r->st, head, sizeof head, 0, NULL);
    r->st.short_read = false;
    if (got == 0)
        return mcs_fail(err, MCS_ERR_FILE_CORRUPT, "%s: empty file", r->path);
    if (got < 0)
        return mcs_fail(err, MCS_ERR_IO, "%s: %s", r->path, strerror(errno));
    if (memcmp(head, exr_magic, (size_t)got) != 0)
        return mcs_fail(err, MCS_ERR_FILE_FORMAT, "%s: not an OpenEXR file (bad magic)", r->path);
    if (got < EXR_MAGIC_BYTES)
        return mcs_fail(err, MCS_ERR_FILE_CORRUPT, "%s: truncated file", r->path);
    return MCS_OK;
}

static mcs_result reader_start(struct mcs_exr_reader *r, char *err)
{
    mcs_result res = reader_check_magic(r, err);
    if (res != MCS_OK)
        return res;
    exr_context_initializer_t ini = mcs_exr_stream_initializer(&r->st);
    ini.read_fn = stream_read;
    ini.size_fn = stream_size;
    /* A missing chunk is an error for us, not something to search the file for. */
    ini.flags = EXR_CONTEXT_FLAG_DISABLE_CHUNK_RECONSTRUCTION;
    exr_result_t rv = exr_start_read(&r->ctx, r->path, &ini);
    if (rv != EXR_ERR_SUCCESS)
        return mcs_exr_core_fail(err, &r->st, rv, true, r->path);
    int parts = 0;
    rv = exr_get_count(r->ctx, &parts);
    if (rv != EXR_ERR_SUCCESS)
        return mcs_exr_core_fail(err, &r->st, rv, true, r->path);
    if (parts < 1)
        return mcs_fail(err, MCS_ERR_FILE_FORMAT, "%s: no image part", r->path);
    res = reader_size(r, err);
    if (res == MCS_OK)
        res = reader_chunks(r, err);
    if (res == MCS_OK)
        res = reader_channels(r, err);
    if (res == MCS_OK)
        res = reader_attrs(r, err);
    return res;
}

static mcs_result reader_new(struct mcs_exr_reader **out, const char *name,
                             const struct mcs_exr_limits *lim, struct mcs_exr_reader **r, char *err)
{
    if (!out)
        return mcs_fail(err, MCS_ERR_MISSING_CONTEXT, "no reader");
    *out = NULL;
    *r = calloc(1, sizeof **r);
    if (!*r)
        return mcs_fail(err, MCS_ERR_OUT_OF_MEMORY, "%s: out of memory", name ? name : "?");
    mcs_exr_stream_init(&(*r)->st);
    (*r)->lim = limits_or_defaults(lim);
    snprintf((*r)->path, sizeof(*r)->path, "%s", name ? name : "?");
    return MCS_OK;
}

static mcs_result reader_finish_open(struct mcs_exr_reader **out, struct mcs_exr_reader *r,
                                     char *err)
{
    mcs_result res = reader_start(r, err);
    if (res != MCS_OK) {
        mcs_exr_close(&r);
        return res;
    }
    *out = r;
    return MCS_OK;
}

mcs_result mcs_exr_open(struct mcs_exr_reader **out, const char *path,
                        const struct mcs_exr_limits *lim, char err[MCS_ERR_LEN])
{
    struct mcs_exr_reader *r = NULL;
    mcs_result res = reader_new(out, path, lim, &r, err);
    if (res != MCS_OK)
        return res;
    struct stat sb;
    r->st.fd = path ? open(path, O_RDONLY | O_CLOEXEC) : -1;
    if (r->st.fd < 0 || fstat(r->st.fd, &sb) != 0 || !S_ISREG(sb.st_mode)) {
        const int e = r->st.fd < 0 ? errno : EINVAL;
        res = mcs_fail(err, e == ENOENT ? MCS_ERR_NOT_FOUND : MCS_ERR_IO, "%s: %s", r->path,
                       r->st.fd >= 0 ? "not a regular file" : strerror(e));
        mcs_exr_close(&r);
        return res;
    }
    r->st.size = (uint64_t)sb.st_size;
    return reader_finish_open(out, r, err);
}

mcs_result mcs_exr_open_memory(struct mcs_exr_reader **out, const void *buf, size_t size,
                               const struct mcs_exr_limits *lim, char err[MCS_ERR_LEN])
{
    struct mcs_exr_reader *r = NULL;
    mcs_result res = reader_new(out, "<memory>", lim, &r, err);
    if (res != MCS_OK)
        return res;
    static const uint8_t empty[1];
    r->st.mem = buf ? buf : empty;
    r->st.size = buf ? size : 0;
    return reader_finish_open(out, r, err);
}

const struct mcs_exr_image *mcs_exr_reader_header(const struct mcs_exr_reader *r)
{
    return r ? &r->hdr : NULL;
}

const struct mcs_exr_limits *mcs_exr_reader_limits(const struct mcs_exr_reader *r)
{
    return r ? &r->lim : NULL;
}

void mcs_exr_close(struct mcs_exr_reader **r)
{
    if (!r || !*r)
        return;
    if ((*r)->ctx)
        exr_finish(&(*r)->ctx); /* read contexts: nothing left to flush, result irrelevant */
    if ((*r)->st.fd >= 0)
        close((*r)->st.fd);
    mcs_exr_image_fini(&(*r)->hdr);
    free((*r)->target);
    free(*r);
    *r = NULL;
}

mcs_result mcs_exr_reader_set_target(struct mcs_exr_reader *r, const char *name, void *dst,
                                     size_t pixel_stride, size_t line_stride, char err[MCS_ERR_LEN])
{
    if (!r)
        return mcs_fail(err, MCS_ERR_MISSING_CONTEXT, "no reader");
    const struct mcs_exr_channel *ch = mcs_exr_image_find(&r->hdr, name);
    if (!ch)
        return mcs_fail(err, MCS_ERR_NOT_FOUND, "%s: no channel %s", r->path, name ? name : "?");
    struct reader_target *t = &r->target[ch - r->hdr.channels];
    if (t->x_sampling != 1 || t->y_sampling != 1)
        return mcs_fail(err, MCS_ERR_FILE_FORMAT, "%s: channel %s is sub-sampled", r->path, name);
    const size_t px = pixel_stride ? pixel_stride : EXR_ELEM_BYTES;
    const size_t line = line_stride ? line_stride : (size_t)r->hdr.width * px;
    /* The core takes int32 strides. */
    if (px < EXR_ELEM_BYTES || px > INT32_MAX || line < px || line > INT32_MAX)
        return mcs_fail(err, MCS_ERR_INVALID_ARGUMENT, "%s: channel %s: bad strides %zu, %zu",
                        r->path, name, px, line);
    t->dst = dst;
    t->pixel_stride = px;
    t->line_stride = line;
    return MCS_OK;
}

/* Decode state of one thread. */
struct reader_job {
    struct mcs_exr_reader *r;
    exr_decode_pipeline_t dec;
    bool dec_live;
    int32_t *map;     /* [dec.channel_count] header channel of decoder channel k, or -1 */
    uint8_t *scratch; /* one chunk of elements: where untargeted channels are decoded */
};

static exr_result_t job_map(struct reader_job *j)
{
    const struct mcs_exr_reader *r = j->r;
    j->map = calloc((size_t)j->dec.channel_count + 1, sizeof *j->map);
    /* Chunks never exceed the image, whatever tile size a (corrupt) header claims. */
    const size_t cw = (uint32_t)r->chunk_w < r->hdr.width ? (size_t)r->chunk_w : r->hdr.width;
    const size_t ch = (uint32_t)r->chunk_h < r->hdr.height ? (size_t)r->chunk_h : r->hdr.height;
    j->scratch = malloc(cw * ch * EXR_ELEM_BYTES);
    if (!j->map || !j->scratch)
        return EXR_ERR_OUT_OF_MEMORY;
    for (int16_t k = 0; k < j->dec.channel_count; k++) {
        const struct mcs_exr_channel *c =
            mcs_exr_image_find(&r->hdr, j->dec.channels[k].channel_name);
        j->map[k] = c ? (int32_t)(c - r->hdr.channels) : -1;
    }
    return EXR_ERR_SUCCESS;
}

/*
 * Point decoder channels at pixel (x0, y0) of their targets; false if the chunk is bogus.
 * Untargeted channels go to the scratch chunk instead of being skipped with a NULL pointer:
 * the core 3.1 unpackers write through NULL when only some channels of a half file are
 * converted to float (seen on RGBA env maps; OpenEXR issue #1991 is the same family).
 */
static bool job_bind(struct reader_job *j, const exr_chunk_info_t *ci, int32_t x0, int32_t y0)
{
    const struct mcs_exr_reader *r = j->r;
    if (x0 < 0 || y0 < 0 || ci->width < 1 || ci->height < 1 ||
        (int64_t)x0 + ci->width > (int64_t)r->hdr.width ||
        (int64_t)y0 + ci->height > (int64_t)r->hdr.height)
        return false;
    for (int16_t k = 0; k < j->dec.channel_count; k++) {
        exr_coding_channel_info_t *c = &j->dec.channels[k];
        const struct reader_target *t = j->map[k] >= 0 ? &r->target[j->map[k]] : NULL;
        const bool sampled = !t || t->x_sampling != 1 || t->y_sampling != 1;
        if (!sampled && (c->width != ci->width || c->height != ci->height))
            return false;
        c->user_bytes_per_element = EXR_ELEM_BYTES;
        c->user_data_type = mcs_exr_memory_pixel(c->data_type);
        if (t && t->dst) {
            c->user_pixel_stride = (int32_t)t->pixel_stride;
            c->user_line_stride = (int32_t)t->line_stride;
            c->decode_to_ptr = t->dst + (size_t)y0 * t->line_stride + (size_t)x0 * t->pixel_stride;
        } else {
            c->user_pixel_stride = EXR_ELEM_BYTES;
            c->user_line_stride = c->width * EXR_ELEM_BYTES;
            c->decode_to_ptr = j->scratch;
        }
    }
    return true;
}

static exr_result_t job_chunk(struct reader_job *j, int32_t index)
{
    struct mcs_exr_reader *r = j->r;
    const int32_t cx = index % r->nchunks_x, cy = index / r->nchunks_x;
    exr_chunk_info_t ci;
    exr_result_t rv = r->tiled ? exr_read_tile_chunk_info(r->ctx, EXR_PART, cx, cy, 0, 0, &ci)
                               : exr_read_scanline_chunk_info(
                                     r->ctx, EXR_PART, r->hdr.origin_y + cy * r->chunk_h, &ci);
    if (rv != EXR_ERR_SUCCESS)
        return rv;
    const bool first = !j->dec_live;
    rv = first ? exr_decoding_initialize(r->ctx, EXR_PART, &ci, &j->dec)
               : exr_decoding_update(r->ctx, EXR_PART, &ci, &j->dec);
    j->dec_live = true;
    if (rv == EXR_ERR_SUCCESS && first)
        rv = job_map(j);
    if (rv != EXR_ERR_SUCCESS)
        return rv;
    /* Tiled chunk coordinates are tile indices (ECOSYSTEM.md §7.2). */
    const int32_t x0 = r->tiled ? ci.start_x * r->chunk_w : 0;
    const int32_t y0 = r->tiled ? ci.start_y * r->chunk_h : ci.start_y - r->hdr.origin_y;
    if (!job_bind(j, &ci, x0, y0))
        return EXR_ERR_CORRUPT_CHUNK;
    rv = exr_decoding_choose_default_routines(r->ctx, EXR_PART, &j->dec);
    return rv == EXR_ERR_SUCCESS ? exr_decoding_run(r->ctx, EXR_PART, &j->dec) : rv;
}

/* Decode chunks [first, last) with one pipeline; the first failure stops the range. */
static exr_result_t decode_range(struct mcs_exr_reader *r, int32_t first, int32_t last)
{
    struct reader_job j = {.r = r, .dec = EXR_DECODE_PIPELINE_INITIALIZER};
    exr_result_t rv = EXR_ERR_SUCCESS;
    for (int32_t c = first; c < last && rv == EXR_ERR_SUCCESS; c++)
        rv = job_chunk(&j, c);
    if (j.dec_live) {
        exr_result_t drv = exr_decoding_destroy(r->ctx, &j.dec);
        rv = rv == EXR_ERR_SUCCESS ? drv : rv;
    }
    free(j.map);
    free(j.scratch);
    return rv;
}

/* Thread t of nt decodes a contiguous share of the chunks. */
static exr_result_t decode_thread(void *arg, int32_t t, int32_t nt)
{
    struct mcs_exr_reader *r = arg;
    const int64_t n = r->nchunks;
    return decode_range(r, (int32_t)(n * t / nt), (int32_t)(n * (t + 1) / nt));
}

static uint64_t target_bytes(const struct mcs_exr_reader *r)
{
    uint64_t n = 0;
    for (uint32_t i = 0; i < r->hdr.nchannels; i++)
        n += r->target[i].dst ? (uint64_t)r->hdr.width * r->hdr.height * EXR_ELEM_BYTES : 0;
    return n;
}

mcs_result mcs_exr_reader_decode(struct mcs_exr_reader *r, char err[MCS_ERR_LEN])
{
    if (!r)
        return mcs_fail(err, MCS_ERR_MISSING_CONTEXT, "no reader");
    const uint64_t bytes = target_bytes(r);
    if (bytes > r->lim.max_bytes)
        return mcs_fail(err, MCS_ERR_TOO_BIG, "%s: %llu decoded bytes exceed the limit %llu",
                        r->path, (unsigned long long)bytes, (unsigned long long)r->lim.max_bytes);
    const exr_result_t rv = mcs_exr_run_threads(r->nchunks, r->lim.max_threads, decode_thread, r);
    if (rv != EXR_ERR_SUCCESS)
        return mcs_exr_core_fail(err, &r->st, rv, true, r->path);
    return MCS_OK;
}

/* Give every channel of the header an owned plane and target it. */
static mcs_result reader_alloc_all(struct mcs_exr_reader *r, char *err)
{
    const uint64_t plane = (uint64_t)r->hdr.width * r->hdr.height * EXR_ELEM_BYTES;
    if (plane * r->hdr.nchannels > r->lim.max_bytes)
        return mcs_fail(err, MCS_ERR_TOO_BIG, "%s: %u channels of %ux%u exceed the byte limit",
                        r->path, r->hdr.nchannels, r->hdr.width, r->hdr.height);
    for (uint32_t i = 0; i < r->hdr.nchannels; i++) {
        struct mcs_exr_channel *ch = &r->hdr.channels[i];
        ch->data = calloc(mcs_exr_plane_elems(&r->hdr), EXR_ELEM_BYTES);
        if (!ch->data)
            return mcs_fail(err, MCS_ERR_OUT_OF_MEMORY, "%s: out of memory", r->path);
        ch->owned = true;
        mcs_result res = mcs_exr_reader_set_target(r, ch->name, ch->data, 0, 0, err);
        if (res != MCS_OK)
            return res;
    }
    return MCS_OK;
}

mcs_result mcs_exr_read(const char *path, const struct mcs_exr_limits *lim,
                        struct mcs_exr_image *out, char err[MCS_ERR_LEN])
{
    if (!out)
        return mcs_fail(err, MCS_ERR_MISSING_CONTEXT, "no image");
    memset(out, 0, sizeof *out);
    struct mcs_exr_reader *r = NULL;
    mcs_result res = mcs_exr_open(&r, path, lim, err);
    if (res == MCS_OK)
        res = reader_alloc_all(r, err);
    if (res == MCS_OK)
        res = mcs_exr_reader_decode(r, err);
    if (res == MCS_OK) {
        *out = r->hdr; /* the header, now with owned planes, moves to the caller */
        memset(&r->hdr, 0, sizeof r->hdr);
    }
    mcs_exr_close(&r);
    return res;
}

/* ---- RGB convenience --------------------------------------------------------------------- */

static bool colour_channel(const struct mcs_exr_image *h, const char *name)
{
    const struct mcs_exr_channel *ch = mcs_exr_image_find(h, name);
    return ch && ch->type != MCS_EXR_UINT;
}

static mcs_result rgb_targets(struct mcs_exr_reader *r, float *rgb, enum mcs_exr_rgb_order order,
                              bool grey, char *err)
{
    static const char *const names[MCS_EXR_RGB_CHANNELS] = {"R", "G", "B"};
    const size_t plane = mcs_exr_plane_elems(&r->hdr);
    const bool inter = order == MCS_EXR_RGB_INTERLEAVED;
    const size_t px = (inter ? MCS_EXR_RGB_CHANNELS : 1) * sizeof(float);
    for (int c = 0; c < (grey ? 1 : MCS_EXR_RGB_CHANNELS); c++) {
        float *dst = inter ? rgb + c : rgb + (size_t)c * plane;
        mcs_result res = mcs_exr_reader_set_target(r, grey ? "Y" : names[c], dst, px, 0, err);
        if (res != MCS_OK)
            return res;
    }
    return MCS_OK;
}

static void rgb_replicate_grey(float *rgb, size_t plane, enum mcs_exr_rgb_order order)
{
    if (order == MCS_EXR_RGB_PLANAR) {
        memcpy(rgb + plane, rgb, plane * sizeof *rgb);
        memcpy(rgb + 2 * plane, rgb, plane * sizeof *rgb);
        return;
    }
    for (size_t i = 0; i < plane; i++)
        rgb[MCS_EXR_RGB_CHANNELS * i + 1] = rgb[MCS_EXR_RGB_CHANNELS * i + 2] =
            rgb[MCS_EXR_RGB_CHANNELS * i];
}

static mcs_result rgb_decode(struct mcs_exr_reader *r, enum mcs_exr_rgb_order order, float **rgb,
                             char *err)
{
    const struct mcs_exr_image *h = &r->hdr;
    const bool colour = colour_channel(h, "R") && colour_channel(h, "G") && colour_channel(h, "B");
    if (!colour && !colour_channel(h, "Y"))
        return mcs_fail(err, MCS_ERR_FILE_FORMAT, "%s: no float R, G, B or Y channels", r->path);
    const size_t plane = mcs_exr_plane_elems(h);
    if ((uint64_t)plane * MCS_EXR_RGB_CHANNELS * sizeof(float) > r->lim.max_bytes)
        return mcs_fail(err, MCS_ERR_TOO_BIG, "%s: RGB of %ux%u exceeds the byte limit", r->path,
                        h->width, h->height);
    float *buf = calloc(plane * MCS_EXR_RGB_CHANNELS, sizeof *buf);
    if (!buf)
        return mcs_fail(err, MCS_ERR_OUT_OF_MEMORY, "%s: out of memory", r->path);
    mcs_result res = rgb_targets(r, buf, order, !colour, err);
    if (res == MCS_OK)
        res = mcs_exr_reader_decode(r, err);
    if (res != MCS_OK) {
        free(buf);
        return res;
    }
    if (!colour)
        rgb_replicate_grey(buf, plane, order);
    *rgb = buf;
    return MCS_OK;
}

mcs_result mcs_exr_read_rgb(const char *path, const struct mcs_exr_limits *lim,
                            enum mcs_exr_rgb_order order, float **rgb, uint32_t *width,
                            uint32_t *height, char err[MCS_ERR_LEN])
{
    if (!rgb || !width || !height)
        return mcs_fail(err, MCS_ERR_MISSING_CONTEXT, "no output");
    *rgb = NULL;
    *width = *height = 0;
    struct mcs_exr_reader *r = NULL;
    mcs_result res = mcs_exr_open(&r, path, lim, err);
    if (res == MCS_OK)
        res = rgb_decode(r, order, rgb, err);
    if (res == MCS_OK) {
        *width = r->hdr.width;
        *height = r->hdr.height;
    }
    mcs_exr_close(&r);
    return res;
}
