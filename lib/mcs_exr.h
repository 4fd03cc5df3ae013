/*
 * mcs_exr: generic multi-layer OpenEXR reading and writing (the only user of OpenEXR's C core).
 *
 * An EXR file is held as a struct mcs_exr_image: a size, a list of channels (one planar,
 * row-major plane each) and a list of header attributes (string, int, double). Writing makes a
 * single-part scanline file, ZIP-compressed unless asked otherwise. Reading accepts any single-
 * or multi-part file (the first part is read), scanline or tiled (level 0 of a mip/rip map),
 * with float32, half or uint32 channels; half is converted to float32 in memory both ways.
 *
 * Channels are matched by name, never by position: OpenEXR stores them sorted by name.
 * Every size read from a file is checked against struct mcs_exr_limits before any allocation
 * (MCS_ERR_TOO_BIG). Every function that can fail writes a one-line reason into the caller's
 * `char err[MCS_ERR_LEN]` (which may be NULL) and returns a typed mcs_result; a truncated or
 * corrupt file gives MCS_ERR_FILE_CORRUPT or MCS_ERR_FILE_FORMAT, never a crash.
 *
 * Thread-safety: functions on distinct images/readers may run concurrently. Writing and
 * decoding spread chunks over OpenMP threads (write_opts.threads, limits.max_threads; default
 * omp_get_max_threads(), so OMP_NUM_THREADS applies) once a file has at least 8 chunks; the
 * bytes written do not depend on the thread count. Sizes are pixels; strides are bytes.
 */
#ifndef MCS_EXR_H
#define MCS_EXR_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "mcs_result.h"

/* Limits (defaults of struct mcs_exr_limits; a caller may lower or raise them) */
#define MCS_EXR_DEFAULT_MAX_DIM      32768               /* pixels per side */
#define MCS_EXR_DEFAULT_MAX_CHANNELS 256                 /* channels per image */
#define MCS_EXR_DEFAULT_MAX_BYTES    ((uint64_t)4 << 30) /* decoded bytes of all read channels */
#define MCS_EXR_NAME_MAX             256  /* bytes of a channel or attribute name, NUL included */
#define MCS_EXR_MAX_ATTRS            128  /* attributes kept per image; later ones are ignored */
#define MCS_EXR_ATTR_STRING_MAX      4096 /* bytes of a kept string attribute; longer are ignored */
#define MCS_EXR_MAX_THREADS          256  /* cap of the thread-count options */
#define MCS_EXR_RGB_CHANNELS         3    /* R, G, B */
#define MCS_EXR_DEFAULT_ZIP_LEVEL    4 /* zlib level: ECOSYSTEM.md §3, the measured sweet spot */

/** Pixel type of a channel in the file. In memory FLOAT and HALF are float, UINT is uint32_t. */
enum mcs_exr_pixel {
    MCS_EXR_FLOAT = 0, /* 32-bit IEEE float */
    MCS_EXR_HALF = 1,  /* 16-bit IEEE half; float32 in memory, rounded to nearest on write */
    MCS_EXR_UINT = 2,  /* 32-bit unsigned integer */
};

/** Compression of written files. DWAA/DWAB are absent: the C core 3.1 cannot write them. */
enum mcs_exr_compression {
    MCS_EXR_COMPRESSION_ZIP = 0, /* default: zlib, 16 scanlines per chunk (lossless) */
    MCS_EXR_COMPRESSION_NONE,
    MCS_EXR_COMPRESSION_RLE,
    MCS_EXR_COMPRESSION_ZIPS, /* zlib, 1 scanline per chunk */
    MCS_EXR_COMPRESSION_PIZ,
    MCS_EXR_COMPRESSION_PXR24, /* lossy for float32 (24-bit mantissa truncation) */
    MCS_EXR_COMPRESSION_B44,   /* lossy for half; leaves float32 uncompressed */
    MCS_EXR_COMPRESSION_B44A,
};

enum mcs_exr_attr_type {
    MCS_EXR_ATTR_STRING = 0,
    MCS_EXR_ATTR_INT = 1,    /* int32 */
    MCS_EXR_ATTR_DOUBLE = 2, /* float attributes of read files are widened to double */
};

struct mcs_exr_channel {
    char name[MCS_EXR_NAME_MAX]; /* e.g. "R", "t1.var.G" */
    enum mcs_exr_pixel type;     /* type in the file */
    void *data; /* [width·height] float (FLOAT, HALF) or uint32_t (UINT), row-major; NULL in a
                   reader's header; freed by mcs_exr_image_fini only when `owned` */
    bool owned;
};

struct mcs_exr_attr {
    char name[MCS_EXR_NAME_MAX];
    enum mcs_exr_attr_type type;
    char *s;   /* STRING: NUL-terminated, owned by the image */
    int32_t i; /* INT */
    double d;  /* DOUBLE */
};

struct mcs_exr_image {
    uint32_t width, height;     /* pixels (data window) */
    int32_t origin_x, origin_y; /* data window origin in a read file; written as 0, 0 */
    uint32_t nchannels;
    struct mcs_exr_channel *channels; /* [nchannels] (owned) in insertion / file order */
    uint32_t nattrs;
    struct mcs_exr_attr *attrs; /* [nattrs] (owned) */
    uint32_t channel_cap;       /* allocated entries of `channels` (internal) */
    uint32_t attr_cap;          /* allocated entries of `attrs` (internal) */
};

/** Caps checked before anything is allocated. A zero field means its default. */
struct mcs_exr_limits {
    uint32_t max_width, max_height; /* pixels */
    uint32_t max_channels;
    uint64_t max_bytes;   /* in-memory bytes of all decoded channels */
    uint32_t max_threads; /* decoding threads; 0: OpenMP's default (OMP_NUM_THREADS) */
};

struct mcs_exr_write_opts {
    enum mcs_exr_compression compression; /* default ZIP */
    int zip_level;                        /* 1..9 for ZIP/ZIPS; 0 = MCS_EXR_DEFAULT_ZIP_LEVEL */
    uint32_t tile_size; /* 0 = scanline (the default); else square tiles of this many pixels */
    uint32_t threads;   /* compressing threads; 0: OpenMP's default (OMP_NUM_THREADS) */
};

/* ---- images ---------------------------------------------------------------------------- */

/**
 * Start an empty image of width × height pixels (each ≥ 1 and ≤ the default dimension cap).
 * On failure nothing is allocated; on success mcs_exr_image_fini is mandatory.
 */
mcs_result mcs_exr_image_init(struct mcs_exr_image *img, uint32_t width, uint32_t height,
                              char err[MCS_ERR_LEN]);

/** Free owned channel data, attribute strings and the lists; zero *img. Safe twice. */
void mcs_exr_image_fini(struct mcs_exr_image *img);

/**
 * Append a channel. With data == NULL a zeroed plane of width·height elements is allocated and
 * owned by the image; otherwise `data` is borrowed and must stay valid (and unchanged) until
 * the image is written or finalized. *out (if not NULL) points at the new entry until the next
 * add. MCS_ERR_INVALID_ARGUMENT for an empty, too long or duplicate name; MCS_ERR_TOO_BIG past
 * MCS_EXR_DEFAULT_MAX_CHANNELS.
 */
mcs_result mcs_exr_image_add_channel(struct mcs_exr_image *img, const char *name,
                                     enum mcs_exr_pixel type, void *data,
                                     struct mcs_exr_channel **out, char err[MCS_ERR_LEN]);

/** The channel with this exact name, or NULL. Valid until the image changes. */
struct mcs_exr_channel *mcs_exr_image_find(const struct mcs_exr_image *img, const char *name);

/** Set (or replace) an attribute; the string is copied. Names as for channels. */
mcs_result mcs_exr_image_set_string(struct mcs_exr_image *img, const char *name, const char *value);
mcs_result mcs_exr_image_set_int(struct mcs_exr_image *img, const char *name, int32_t value);
mcs_result mcs_exr_image_set_double(struct mcs_exr_image *img, const char *name, double value);

/**
 * Look up an attribute. MCS_ERR_NOT_FOUND when absent, MCS_ERR_FILE_FORMAT when it has another
 * type. The string stays owned by the image (valid until it changes or is finalized).
 */
mcs_result mcs_exr_image_get_string(const struct mcs_exr_image *img, const char *name,
                                    const char **value);
mcs_result mcs_exr_image_get_int(const struct mcs_exr_image *img, const char *name, int32_t *value);
mcs_result mcs_exr_image_get_double(const struct mcs_exr_image *img, const char *name,
                                    double *value);

/* ---- writing --------------------------------------------------------------------------- */

/**
 * Write img to path as a single-part EXR (opts NULL: scanline, ZIP). Every channel must have
 * data. The file appears atomically through mcs_outfile (a unique temporary file in path's
 * directory, fsynced and renamed over path; removed on failure, when an existing file at path
 * is left untouched). img and its planes are only read.
 * Errors: MCS_ERR_INVALID_ARGUMENT (no channels, a channel without data, bad options),
 * MCS_ERR_IO, MCS_ERR_OUT_OF_MEMORY.
 */
mcs_result mcs_exr_write(const char *path, const struct mcs_exr_image *img,
                         const struct mcs_exr_write_opts *opts, char err[MCS_ERR_LEN]);

/* ---- reading --------------------------------------------------------------------------- */

/** An open file whose header has been parsed (opaque). */
struct mcs_exr_reader;

/**
 * Open path and parse its header against lim (NULL: defaults). On success *out must be closed
 * with mcs_exr_close. Errors: MCS_ERR_NOT_FOUND (no such file), MCS_ERR_IO, MCS_ERR_FILE_FORMAT
 * (not EXR, deep data, sub-sampled channels are only rejected when selected),
 * MCS_ERR_FILE_CORRUPT, MCS_ERR_TOO_BIG (size or channel count over lim).
 */
mcs_result mcs_exr_open(struct mcs_exr_reader **out, const char *path,
                        const struct mcs_exr_limits *lim, char err[MCS_ERR_LEN]);

/** As mcs_exr_open, from size bytes at buf (borrowed until mcs_exr_close; fuzzing, tests). */
mcs_result mcs_exr_open_memory(struct mcs_exr_reader **out, const void *buf, size_t size,
                               const struct mcs_exr_limits *lim, char err[MCS_ERR_LEN]);

/**
 * The header: size, channels (data NULL) and attributes. Borrowed from the reader; valid until
 * mcs_exr_close. Do not modify.
 */
const struct mcs_exr_image *mcs_exr_reader_header(const struct mcs_exr_reader *r);

/** The effective limits of a reader (defaults filled in). Borrowed; valid until close. */
const struct mcs_exr_limits *mcs_exr_reader_limits(const struct mcs_exr_reader *r);

/**
 * Decode channel `name` into dst when mcs_exr_reader_decode runs: pixel (x, y) of the data
 * window lands at dst + y·line_stride + x·pixel_stride (bytes; 0 means tightly packed: one
 * element, one row). Elements are float for FLOAT/HALF channels and uint32_t for UINT ones.
 * dst is borrowed; it must hold the whole image. Channels without a target are not decoded.
 * MCS_ERR_NOT_FOUND for an unknown channel; MCS_ERR_FILE_FORMAT for a sub-sampled one;
 * MCS_ERR_INVALID_ARGUMENT for strides below one element or above INT32_MAX bytes.
 */
mcs_result mcs_exr_reader_set_target(struct mcs_exr_reader *r, const char *name, void *dst,
                                     size_t pixel_stride, size_t line_stride,
                                     char err[MCS_ERR_LEN]);

/**
 * Decode every targeted channel. MCS_ERR_FILE_CORRUPT for a damaged or missing chunk,
 * MCS_ERR_TOO_BIG when the targeted channels exceed lim->max_bytes. The targets may be
 * partly written on failure.
 */
mcs_result mcs_exr_reader_decode(struct mcs_exr_reader *r, char err[MCS_ERR_LEN]);

/** Close a reader and set *r to NULL. NULL and *r == NULL are no-ops. */
void mcs_exr_close(struct mcs_exr_reader **r);

/**
 * Read a whole file into *out (every channel, owned by the image; attributes). On failure
 * *out is zeroed and nothing stays allocated; on success mcs_exr_image_fini is mandatory.
 * Errors as mcs_exr_open and mcs_exr_reader_decode.
 */
mcs_result mcs_exr_read(const char *path, const struct mcs_exr_limits *lim,
                        struct mcs_exr_image *out, char err[MCS_ERR_LEN]);

/* ---- RGB convenience (textures, environment maps, metrics) ------------------------------ */

enum mcs_exr_rgb_order {
    MCS_EXR_RGB_PLANAR = 0,      /* R plane, then G plane, then B plane */
    MCS_EXR_RGB_INTERLEAVED = 1, /* R G B per pixel */
};

/**
 * Read the colour of an image (its data window; the display window is ignored) as float32
 * RGB: channels R, G, B, half or float (A and every other channel are ignored and not
 * decoded); a grey image (Y and no R, G, B) is replicated into R, G and B. *rgb is a malloc'ed
 * [3·width·height] array the caller frees with free(); *rgb is NULL on failure.
 * MCS_ERR_FILE_FORMAT when neither R, G, B nor Y exists, or they are uint32.
 */
mcs_result mcs_exr_read_rgb(const char *path, const struct mcs_exr_limits *lim,
                            enum mcs_exr_rgb_order order, float **rgb, uint32_t *width,
                            uint32_t *height, char err[MCS_ERR_LEN]);

/**
 * Write planar float32 RGB ([3·width·height], borrowed) as an R, G, B file of type `type`
 * (FLOAT or HALF) with default options.
 */
mcs_result mcs_exr_write_rgb(const char *path, const float *rgb, uint32_t width, uint32_t height,
                             enum mcs_exr_pixel type, char err[MCS_ERR_LEN]);

/** Lowercase name of a compression ("zip", "none", ...); "?" when unknown. */
const char *mcs_exr_compression_name(enum mcs_exr_compression c);

/** Parse a compression name (case-insensitive). MCS_ERR_INVALID_ARGUMENT when unknown. */
mcs_result mcs_exr_compression_parse(const char *name, enum mcs_exr_compression *out);

#endif
