/*
 * mcs_exr: multi-layer EXR I/O on OpenEXR's C core (the only file that includes OpenEXR).
 *
 * Divisions: errors and streams; images and attributes; writing; reading; RGB convenience.
 *
 * All I/O goes through our own stream callbacks (pread/pwrite on a descriptor we own, or a
 * memory buffer), so the core's user_data is always our struct exr_stream: that is where its
 * error callback leaves the message, and where short reads are noted (a short read during a
 * failed open means a truncated file). Writes go to "<path>.tmp", renamed on success.
 * Decoding runs chunk ranges on OpenMP threads, each with its own decode pipeline (the core
 * allows concurrent chunk reads on one context); encoding is sequential.
 * Every exr_result_t is checked; every error path destroys its pipeline and calls exr_finish.
 */
#include "mcs_exr.h"

#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <sched.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/stat.h>
#include <unistd.h>

#include <openexr.h>

#include "mcs_log.h"

#ifdef _OPENMP
#include <omp.h>
#endif

#define EXR_PART                0      /* we write, and read, the first part only */
#define EXR_MAGIC_BYTES         4      /* 0x762f3101 little-endian opens every EXR file */
#define EXR_ELEM_BYTES          4      /* in-memory element: float or uint32_t */
#define EXR_TMP_SUFFIX          ".tmp" /* written first, renamed into place */
#define EXR_FILE_MODE           0666   /* before the umask */
#define EXR_PARALLEL_MIN_CHUNKS 8      /* fewer chunks decode faster on one thread */
#define EXR_MIN_ZIP_LEVEL       1
#define EXR_MAX_ZIP_LEVEL       9

static const unsigned char exr_magic[EXR_MAGIC_BYTES] = {0x76, 0x2f, 0x31, 0x01};

/* Header attributes the core owns: never copied into an image, never set from one. */
static const char *const reserved_attrs[] = {"channels",
                                             "compression",
                                             "dataWindow",
                                             "displayWindow",
                                             "lineOrder",
                                             "pixelAspectRatio",
                                             "screenWindowCenter",
                                             "screenWindowWidth",
                                             "tiles",
                                             "name",
                                             "type",
                                             "version",
                                             "chunkCount"};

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

/* ---- errors and streams ------------------------------------------------------------------ */

struct exr_stream {
    int fd;                /* descriptor we own, or -1 for a memory source */
    const uint8_t *mem;    /* memory source (borrowed) */
    uint64_t size;         /* bytes of the source (reading) */
    bool short_read;       /* a read asked for bytes past the end */
    exr_result_t code;     /* first error the core reported */
    char msg[MCS_ERR_LEN]; /* and its message */
};

static void stream_init(struct exr_stream *s)
{
    memset(s, 0, sizeof *s);
    s->fd = -1;
}

static void stream_error(exr_const_context_t ctxt, exr_result_t code, const char *msg)
{
    void *ud = NULL;
    if (exr_get_user_data(ctxt, &ud) != EXR_ERR_SUCCESS || !ud)
        return;
    struct exr_stream *s = ud;
#pragma omp critical(mcs_exr_stream_error)
    if (s->code == EXR_ERR_SUCCESS) {
        s->code = code;
        snprintf(s->msg, sizeof s->msg, "%s", msg ? msg : "");
    }
}

static int64_t stream_read(exr_const_context_t ctxt, void *ud, void *buf, uint64_t sz,
                           uint64_t offset, exr_stream_error_func_ptr_t error_cb)
{
    struct exr_stream *s = ud;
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
    return (int64_t)((struct exr_stream *)ud)->size;
}

static int64_t stream_write(exr_const_context_t ctxt, void *ud, const void *buf, uint64_t sz,
                            uint64_t offset, exr_stream_error_func_ptr_t error_cb)
{
    struct exr_stream *s = ud;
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

static exr_context_initializer_t stream_initializer(struct exr_stream *s, bool reading)
{
    exr_context_initializer_t ini = EXR_DEFAULT_CONTEXT_INITIALIZER;
    ini.error_handler_fn = stream_error;
    ini.user_data = s;
    if (reading) {
        ini.read_fn = stream_read;
        ini.size_fn = stream_size;
        /* A missing chunk is an error for us, not something to search the file for. */
        ini.flags = EXR_CONTEXT_FLAG_DISABLE_CHUNK_RECONSTRUCTION;
    } else {
        ini.write_fn = stream_write;
    }
    return ini;
}

static mcs_result map_read_error(const struct exr_stream *s, exr_result_t rv)
{
    switch (rv) {
    case EXR_ERR_OUT_OF_MEMORY:
        return MCS_ERR_OUT_OF_MEMORY;
    case EXR_ERR_FEATURE_NOT_IMPLEMENTED:
        return MCS_ERR_UNSUPPORTED;
    case EXR_ERR_FILE_BAD_HEADER:
    case EXR_ERR_MISSING_REQ_ATTR:
    case EXR_ERR_INVALID_ATTR:
    case EXR_ERR_NAME_TOO_LONG:
    case EXR_ERR_ATTR_TYPE_MISMATCH:
    case EXR_ERR_ATTR_SIZE_MISMATCH:
        return s->short_read ? MCS_ERR_FILE_CORRUPT : MCS_ERR_FILE_FORMAT;
    default:
        return MCS_ERR_FILE_CORRUPT;
    }
}

static mcs_result map_write_error(exr_result_t rv)
{
    switch (rv) {
    case EXR_ERR_OUT_OF_MEMORY:
        return MCS_ERR_OUT_OF_MEMORY;
    case EXR_ERR_FEATURE_NOT_IMPLEMENTED:
        return MCS_ERR_UNSUPPORTED;
    case EXR_ERR_INVALID_ARGUMENT:
    case EXR_ERR_ARGUMENT_OUT_OF_RANGE:
    case EXR_ERR_NAME_TOO_LONG:
        return MCS_ERR_INVALID_ARGUMENT;
    default:
        return MCS_ERR_IO;
    }
}

/* A core failure as an mcs_result, with the core's own message when it gave one. */
static mcs_result core_fail(char *err, const struct exr_stream *s, exr_result_t rv, bool reading,
                            const char *what)
{
    const mcs_result code = reading ? map_read_error(s, rv) : map_write_error(rv);
    const char *why =
        s->code != EXR_ERR_SUCCESS && s->msg[0] ? s->msg : exr_get_default_error_message(rv);
    return mcs_fail(err, code, "%s: %s%s (%s)", what, s->short_read ? "truncated file: " : "", why,
                    exr_get_error_code_as_string(rv));
}

/* ---- images and attributes --------------------------------------------------------------- */

static bool valid_name(const char *name)
{
    return name && name[0] && strnlen(name, MCS_EXR_NAME_MAX) < MCS_EXR_NAME_MAX;
}

static bool reserved_attr(const char *name)
{
    for (size_t i = 0; i < sizeof reserved_attrs / sizeof reserved_attrs[0]; i++)
        if (strcmp(name, reserved_attrs[i]) == 0)
            return true;
    return false;
}

static size_t plane_elems(const struct mcs_exr_image *img)
{
    return (size_t)img->width * img->height;
}

mcs_result mcs_exr_image_init(struct mcs_exr_image *img, uint32_t width, uint32_t height,
                              char err[MCS_ERR_LEN])
{
    if (!img)
        return MCS_ERR_MISSING_CONTEXT;
    memset(img, 0, sizeof *img);
    if (width < 1 || height < 1)
        return mcs_fail(err, MCS_ERR_INVALID_ARGUMENT, "image size %ux%u is empty", width, height);
    if (width > MCS_EXR_DEFAULT_MAX_DIM || height > MCS_EXR_DEFAULT_MAX_DIM)
        return mcs_fail(err, MCS_ERR_TOO_BIG, "image size %ux%u exceeds %u per side", width, height,
                        MCS_EXR_DEFAULT_MAX_DIM);
    img->width = width;
    img->height = height;
    return MCS_OK;
}

void mcs_exr_image_fini(struct mcs_exr_image *img)
{
    if (!img)
        return;
    for (uint32_t i = 0; i < img->nchannels; i++)
        if (img->channels[i].owned)
            free(img->channels[i].data);
    for (uint32_t i = 0; i < img->nattrs; i++)
        free(img->attrs[i].s);
    free(img->channels);
    free(img->attrs);
    memset(img, 0, sizeof *img);
}

struct mcs_exr_channel *mcs_exr_image_find(const struct mcs_exr_image *img, const char *name)
{
    if (!img || !name)
        return NULL;
    for (uint32_t i = 0; i < img->nchannels; i++)
        if (strcmp(img->channels[i].name, name) == 0)
            return &img->channels[i];
    return NULL;
}

/* Grow an array of `size`-byte entries to hold one more, doubling up to `limit` entries. */
static mcs_result grow(void **arr, uint32_t *cap, uint32_t used, uint32_t limit, size_t size)
{
    enum { FIRST_CAPACITY = 8 };
    if (used < *cap)
        return MCS_OK;
    if (used >= limit)
        return MCS_ERR_TOO_BIG;
    uint32_t ncap = *cap ? *cap * 2 : FIRST_CAPACITY;
    if (ncap > limit)
        ncap = limit;
    void *p = realloc(*arr, (size_t)ncap * size);
    if (!p)
        return MCS_ERR_OUT_OF_MEMORY;
    *arr = p;
    *cap = ncap;
    return MCS_OK;
}

mcs_result mcs_exr_image_add_channel(struct mcs_exr_image *img, const char *name,
                                     enum mcs_exr_pixel type, void *data,
                                     struct mcs_exr_channel **out, char err[MCS_ERR_LEN])
{
    if (!img)
        return MCS_ERR_MISSING_CONTEXT;
    if (!valid_name(name) || (unsigned)type > MCS_EXR_UINT)
        return mcs_fail(err, MCS_ERR_INVALID_ARGUMENT, "invalid channel name or type");
    if (mcs_exr_image_find(img, name))
        return mcs_fail(err, MCS_ERR_INVALID_ARGUMENT, "channel %s added twice", name);
    void *arr = img->channels;
    mcs_result r = grow(&arr, &img->channel_cap, img->nchannels, MCS_EXR_DEFAULT_MAX_CHANNELS,
                        sizeof *img->channels);
    img->channels = arr;
    if (r != MCS_OK)
        return mcs_fail(err, r, "channel %s: more than %u channels or out of memory", name,
                        MCS_EXR_DEFAULT_MAX_CHANNELS);
    bool owned = false;
    if (!data) {
        data = calloc(plane_elems(img), EXR_ELEM_BYTES);
        if (!data)
            return mcs_fail(err, MCS_ERR_OUT_OF_MEMORY, "channel %s: out of memory", name);
        owned = true;
    }
    struct mcs_exr_channel *ch = &img->channels[img->nchannels++];
    memset(ch, 0, sizeof *ch);
    snprintf(ch->name, sizeof ch->name, "%s", name);
    ch->type = type;
    ch->data = data;
    ch->owned = owned;
    if (out)
        *out = ch;
    return MCS_OK;
}

static struct mcs_exr_attr *find_attr(const struct mcs_exr_image *img, const char *name)
{
    for (uint32_t i = 0; i < img->nattrs; i++)
        if (strcmp(img->attrs[i].name, name) == 0)
            return &img->attrs[i];
    return NULL;
}

/* The entry for `name`, emptied (string freed), or a new one; NULL when full or invalid. */
static struct mcs_exr_attr *slot_attr(struct mcs_exr_image *img, const char *name, mcs_result *r)
{
    *r = MCS_ERR_INVALID_ARGUMENT;
    if (!img || !valid_name(name) || reserved_attr(name))
        return NULL;
    struct mcs_exr_attr *a = find_attr(img, name);
    if (!a) {
        void *arr = img->attrs;
        *r = grow(&arr, &img->attr_cap, img->nattrs, MCS_EXR_MAX_ATTRS, sizeof *img->attrs);
        img->attrs = arr;
        if (*r != MCS_OK)
            return NULL;
        a = &img->attrs[img->nattrs++];
        memset(a, 0, sizeof *a);
        snprintf(a->name, sizeof a->name, "%s", name);
    }
    free(a->s);
    a->s = NULL;
    *r = MCS_OK;
    return a;
}

mcs_result mcs_exr_image_set_string(struct mcs_exr_image *img, const char *name, const char *value)
{
    if (!value || strnlen(value, MCS_EXR_ATTR_STRING_MAX) >= MCS_EXR_ATTR_STRING_MAX)
        return MCS_ERR_INVALID_ARGUMENT;
    char *copy = strdup(value);
    if (!copy)
        return MCS_ERR_OUT_OF_MEMORY;
    mcs_result r;
    struct mcs_exr_attr *a = slot_attr(img, name, &r);
    if (!a) {
        free(copy);
        return r;
    }
    a->type = MCS_EXR_ATTR_STRING;
    a->s = copy;
    return MCS_OK;
}

mcs_result mcs_exr_image_set_int(struct mcs_exr_image *img, const char *name, int32_t value)
{
    mcs_result r;
    struct mcs_exr_attr *a = slot_attr(img, name, &r);
    if (a) {
        a->type = MCS_EXR_ATTR_INT;
        a->i = value;
    }
    return r;
}

mcs_result mcs_exr_image_set_double(struct mcs_exr_image *img, const char *name, double value)
{
    mcs_result r;
    struct mcs_exr_attr *a = slot_attr(img, name, &r);
    if (a) {
        a->type = MCS_EXR_ATTR_DOUBLE;
        a->d = value;
    }
    return r;
}

static const struct mcs_exr_attr *typed_attr(const struct mcs_exr_image *img, const char *name,
                                             enum mcs_exr_attr_type type, mcs_result *r)
{
    const struct mcs_exr_attr *a = img && name ? find_attr(img, name) : NULL;
    *r = !a ? MCS_ERR_NOT_FOUND : a->type != type ? MCS_ERR_FILE_FORMAT : MCS_OK;
    return *r == MCS_OK ? a : NULL;
}

mcs_result mcs_exr_image_get_string(const struct mcs_exr_image *img, const char *name,
                                    const char **value)
{
    mcs_result r;
    const struct mcs_exr_attr *a = typed_attr(img, name, MCS_EXR_ATTR_STRING, &r);
    if (a)
        *value = a->s;
    return r;
}

mcs_result mcs_exr_image_get_int(const struct mcs_exr_image *img, const char *name, int32_t *value)
{
    mcs_result r;
    const struct mcs_exr_attr *a = typed_attr(img, name, MCS_EXR_ATTR_INT, &r);
    if (a)
        *value = a->i;
    return r;
}

mcs_result mcs_exr_image_get_double(const struct mcs_exr_image *img, const char *name,
                                    double *value)
{
    mcs_result r;
    const struct mcs_exr_attr *a = typed_attr(img, name, MCS_EXR_ATTR_DOUBLE, &r);
    if (a)
        *value = a->d;
    return r;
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

/* In-memory type the core converts to and from: float for FLOAT and HALF, uint32 for UINT. */
static uint16_t memory_pixel(uint16_t file_type)
{
    return file_type == EXR_PIXEL_UINT ? EXR_PIXEL_UINT : EXR_PIXEL_FLOAT;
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
    struct exr_stream st;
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
        c->user_data_type = memory_pixel(c->data_type);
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

typedef exr_result_t (*thread_fn)(void *arg, int32_t t, int32_t nt);

/* Run fn(arg, t, nt) on `threads` OpenMP threads (0: the default; one thread for few chunks);
 * any failure is returned (exr_result_t errors are positive, so the reduction keeps one). */
static exr_result_t run_threads(int32_t nchunks, uint32_t threads, thread_fn fn, void *arg)
{
    exr_result_t rv = EXR_ERR_SUCCESS;
    int want = 1;
#ifdef _OPENMP
    want = threads ? (int)threads : omp_get_max_threads();
#else
    (void)threads;
#endif
#pragma omp parallel if (nchunks >= EXR_PARALLEL_MIN_CHUNKS && want > 1) num_threads(want)         \
    reduction(max                                                                                  \
              : rv)
    {
        int32_t nt = 1, t = 0;
#ifdef _OPENMP
        nt = omp_get_num_threads();
        t = omp_get_thread_num();
#endif
        const exr_result_t trv = fn(arg, t, nt);
        rv = trv > rv ? trv : rv;
    }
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
    return run_threads(w->nchunks, w->threads, writer_thread, w);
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

    char tmp[PATH_MAX];
    if (snprintf(tmp, sizeof tmp, "%s%s", path, EXR_TMP_SUFFIX) >= (int)sizeof tmp)
        return mcs_fail(err, MCS_ERR_INVALID_ARGUMENT, "%s: path too long", path);
    struct exr_writer w = {.img = img, .tile = o->tile_size, .threads = o->threads};
    atomic_init(&w.next, 0);
    atomic_init(&w.failed, false);
    stream_init(&w.st);
    w.st.fd = open(tmp, O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, EXR_FILE_MODE);
    if (w.st.fd < 0)
        return mcs_fail(err, MCS_ERR_IO, "%s: %s", tmp, strerror(errno));

    const exr_context_initializer_t ini = stream_initializer(&w.st, false);
    exr_result_t rv = exr_start_write(&w.ctx, path, EXR_WRITE_FILE_DIRECTLY, &ini);
    if (rv == EXR_ERR_SUCCESS)
        rv = writer_define(&w, o, comp);
    if (rv == EXR_ERR_SUCCESS)
        rv = writer_pixels(&w);
    /* exr_finish writes the chunk offset table: its result matters. */
    exr_result_t frv = exr_finish(&w.ctx);
    rv = rv == EXR_ERR_SUCCESS ? frv : rv;
    if (rv != EXR_ERR_SUCCESS)
        r = core_fail(err, &w.st, rv, false, path);
    if (close(w.st.fd) != 0 && r == MCS_OK)
        r = mcs_fail(err, MCS_ERR_IO, "%s: %s", tmp, strerror(errno));
    if (r == MCS_OK && rename(tmp, path) != 0)
        r = mcs_fail(err, MCS_ERR_IO, "%s: rename: %s", path, strerror(errno));
    if (r != MCS_OK)
        unlink(tmp);
    return r;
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
    struct exr_stream st;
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
        return core_fail(err, &r->st, rv, true, r->path);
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
        return core_fail(err, &r->st, rv, true, r->path);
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
    if (!a->name || !valid_name(a->name) || reserved_attr(a->name))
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
        return core_fail(err, &r->st, rv, true, r->path);
    for (int32_t i = 0; i < count && r->hdr.nattrs < MCS_EXR_MAX_ATTRS; i++) {
        const exr_attribute_t *a = NULL;
        rv = exr_get_attribute_by_index(r->ctx, EXR_PART, EXR_ATTR_LIST_FILE_ORDER, i, &a);
        if (rv != EXR_ERR_SUCCESS)
            return core_fail(err, &r->st, rv, true, r->path);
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
        return core_fail(err, &r->st, rv, true, r->path);
    if (storage != EXR_STORAGE_SCANLINE && storage != EXR_STORAGE_TILED)
        return mcs_fail(err, MCS_ERR_FILE_FORMAT, "%s: deep images are not supported", r->path);
    r->tiled = storage == EXR_STORAGE_TILED;
    if (r->tiled) {
        uint32_t tw = 0, th = 0;
        exr_tile_level_mode_t lm;
        exr_tile_round_mode_t rm;
        rv = exr_get_tile_descriptor(r->ctx, EXR_PART, &tw, &th, &lm, &rm);
        if (rv != EXR_ERR_SUCCESS)
            return core_fail(err, &r->st, rv, true, r->path);
        if (tw < 1 || th < 1 || tw > MCS_EXR_DEFAULT_MAX_DIM || th > MCS_EXR_DEFAULT_MAX_DIM)
            return mcs_fail(err, MCS_ERR_FILE_FORMAT, "%s: bad tile size %ux%u", r->path, tw, th);
        r->chunk_w = (int32_t)tw;
        r->chunk_h = (int32_t)th;
    } else {
        rv = exr_get_scanlines_per_chunk(r->ctx, EXR_PART, &r->chunk_h);
        if (rv != EXR_ERR_SUCCESS)
            return core_fail(err, &r->st, rv, true, r->path);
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
    const exr_context_initializer_t ini = stream_initializer(&r->st, true);
    exr_result_t rv = exr_start_read(&r->ctx, r->path, &ini);
    if (rv != EXR_ERR_SUCCESS)
        return core_fail(err, &r->st, rv, true, r->path);
    int parts = 0;
    rv = exr_get_count(r->ctx, &parts);
    if (rv != EXR_ERR_SUCCESS)
        return core_fail(err, &r->st, rv, true, r->path);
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
    stream_init(&(*r)->st);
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
        c->user_data_type = memory_pixel(c->data_type);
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
    const exr_result_t rv = run_threads(r->nchunks, r->lim.max_threads, decode_thread, r);
    if (rv != EXR_ERR_SUCCESS)
        return core_fail(err, &r->st, rv, true, r->path);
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
        ch->data = calloc(plane_elems(&r->hdr), EXR_ELEM_BYTES);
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
    const size_t plane = plane_elems(&r->hdr);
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
    const size_t plane = plane_elems(h);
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
