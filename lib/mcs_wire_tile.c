/*
 * mcs_wire_tile: codecs of the two large MCSP messages, WORK_LEASE and TILE_RESULT, with the
 * pieces only they use: the layout block, the tile rectangle and the numeric block (raw,
 * uniform, or byte shuffle + zstd; PROTOCOL.md §5).
 *
 * Numeric blocks carry per-pixel sample ranges (u32) and accumulator records (f64). The byte
 * shuffle groups byte b of every element together: exponents and high mantissa bytes of nearby
 * values repeat, the low mantissa bytes of noisy doubles do not, and zstd finds the former.
 * tests/bench/bench_wire.c measured this against c-blosc on real tiles (RESULTS.md).
 */
#include <stdlib.h>
#include <string.h>

#include <zstd.h>

#include "mcs_wire_io.h"

#define ZSTD_LEVEL 1         /* fastest standard level: ingest speed over ratio */
#define BLOCK_HEADER_BYTES 12 /* codec u8, elem u8, reserved u16, nelem u32, enc_len u32 */
#define BITS_PER_BYTE 8
#define U32_BYTES 4
#define F64_BYTES 8
#define STAT_BITS_KNOWN ((1u << MCS_STAT_COUNT) - 1)
#define FEATURES_KNOWN (MCS_FEATURE_ALBEDO | MCS_FEATURE_NORMAL | MCS_FEATURE_DEPTH)
/* The layout block's channel byte (PROTOCOL.md §4.6): R, G, B is written 0, the v1 encoding, so
 * every v1 frame keeps its bytes and one layout has one encoding; R alone is its mask. */
#define WIRE_CHANNELS_RGB 0u
#define WIRE_CHANNELS_R   MCS_LAYOUT_CHANNELS_R

/* Element access: the block codec sees u32 and f64 arrays as unsigned integers of elem bytes. */
static uint64_t elem_get(const void *src, size_t i, unsigned elem)
{
    if (elem == U32_BYTES)
        return ((const uint32_t *)src)[i];
    uint64_t v;
    memcpy(&v, (const double *)src + i, sizeof(v));
    return v;
}

static void elem_set(void *dst, size_t i, unsigned elem, uint64_t v)
{
    if (elem == U32_BYTES)
        ((uint32_t *)dst)[i] = (uint32_t)v;
    else
        memcpy((double *)dst + i, &v, sizeof(v));
}

static bool is_uniform(const void *src, size_t n, unsigned elem)
{
    uint64_t first = elem_get(src, 0, elem);
    for (size_t i = 1; i < n; i++)
        if (elem_get(src, i, elem) != first)
            return false;
    return true;
}

/* Byte b of element i goes to out[b·n + i] (little-endian byte numbering). */
static void shuffle(uint8_t *out, const void *src, size_t n, unsigned elem)
{
    for (size_t i = 0; i < n; i++) {
        uint64_t v = elem_get(src, i, elem);
        for (unsigned b = 0; b < elem; b++)
            out[b * n + i] = (uint8_t)(v >> (BITS_PER_BYTE * b));
    }
}

/* The decoder's hot loops take elem as a constant (inlined per element size), so the byte
 * loop unrolls and the element store needs no branch: the generic loop was most of a tile's
 * decode time. */
static inline void unshuffle_fixed(void *dst, const uint8_t *in, size_t n, unsigned elem)
{
    for (size_t i = 0; i < n; i++) {
        uint64_t v = 0;
        for (unsigned b = 0; b < elem; b++)
            v |= (uint64_t)in[b * n + i] << (BITS_PER_BYTE * b);
        elem_set(dst, i, elem, v);
    }
}

static void unshuffle(void *dst, const uint8_t *in, size_t n, unsigned elem)
{
    if (elem == F64_BYTES)
        unshuffle_fixed(dst, in, n, F64_BYTES);
    else
        unshuffle_fixed(dst, in, n, U32_BYTES);
}

static void store_elems(uint8_t *out, const void *src, size_t n, unsigned elem)
{
    for (size_t i = 0; i < n; i++) {
        uint64_t v = elem_get(src, i, elem);
        if (elem == U32_BYTES)
            mcs_store_le32(out + i * elem, (uint32_t)v);
        else
            mcs_store_le64(out + i * elem, v);
    }
}

static void load_elems(void *dst, const uint8_t *in, size_t n, unsigned elem)
{
#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__
    /* Wire order is host order: one memcpy, the raw block's only copy (receive buffer to
     * accumulators), at memcpy's speed rather than an element loop's. */
    memcpy(dst, in, n * elem);
#else
    if (elem == U32_BYTES)
        for (size_t i = 0; i < n; i++)
            elem_set(dst, i, U32_BYTES, mcs_load_le32(in + i * U32_BYTES));
    else
        for (size_t i = 0; i < n; i++)
            elem_set(dst, i, F64_BYTES, mcs_load_le64(in + i * F64_BYTES));
#endif
}

static void wr_block_header(uint8_t *p, uint8_t codec, unsigned elem, size_t n, size_t enc_len)
{
    p[0] = codec;
    p[1] = (uint8_t)elem;
    mcs_store_le16(p + 2, 0);
    mcs_store_le32(p + 4, (uint32_t)n);
    mcs_store_le32(p + 8, (uint32_t)enc_len);
}

/* Shuffle + zstd into the buffer; returns the compressed size, 0 when it does not pay. */
static size_t wr_block_zstd(struct mcs_wr *w, const void *src, size_t n, unsigned elem)
{
    size_t raw = n * elem;
    uint8_t *shuf = malloc(raw);
    if (!shuf) {
        mcs_wr_fail(w, MCS_ERR_OUT_OF_MEMORY, "block shuffle");
        return 0;
    }
    shuffle(shuf, src, n, elem);
    size_t bound = ZSTD_compressBound(raw);
    size_t csize = 0;
    mcs_result rc = mcs_buf_reserve(w->b, BLOCK_HEADER_BYTES + bound);
    if (rc != MCS_OK) {
        mcs_wr_fail(w, rc, "block");
    } else {
        uint8_t *dst = w->b->data + w->b->len + BLOCK_HEADER_BYTES;
        csize = ZSTD_compress(dst, bound, shuf, raw, ZSTD_LEVEL);
        if (ZSTD_isError(csize) || csize >= raw)
            csize = 0;
    }
    free(shuf);
    if (csize) {
        wr_block_header(w->b->data + w->b->len, MCS_CODEC_SHUFFLE_ZSTD, elem, n, csize);
        w->b->len += BLOCK_HEADER_BYTES + csize;
    }
    return csize;
}

/* n ≥ 1 elements of elem bytes: uniform when all are equal, else zstd (unless raw_only) when
 * it is smaller, else raw. */
static void wr_block(struct mcs_wr *w, const void *src, size_t n, unsigned elem, bool raw_only)
{
    if (w->rc != MCS_OK)
        return;
    if (is_uniform(src, n, elem)) {
        uint8_t *p = mcs_wr_space(w, BLOCK_HEADER_BYTES + elem);
        if (p) {
            wr_block_header(p, MCS_CODEC_UNIFORM, elem, n, elem);
            store_elems(p + BLOCK_HEADER_BYTES, src, 1, elem);
        }
        return;
    }
    if (!raw_only && (wr_block_zstd(w, src, n, elem) || w->rc != MCS_OK))
        return;
    uint8_t *p = mcs_wr_space(w, BLOCK_HEADER_BYTES + n * elem);
    if (p) {
        wr_block_header(p, MCS_CODEC_RAW, elem, n, n * elem);
        store_elems(p + BLOCK_HEADER_BYTES, src, n, elem);
    }
}

/* n bytes of pool scratch *buf (capacity *cap), grown when too small and kept for the next
 * tile; NULL when out of memory. Without a pool the callers malloc, and scratch_put frees. */
static void *scratch_get(void **buf, size_t *cap, size_t n)
{
    if (*cap < n) {
        free(*buf); /* contents are dead: no realloc copy */
        *buf = malloc(n);
        *cap = *buf ? n : 0;
    }
    return *buf;
}

static void scratch_put(const struct mcs_rd *r, void *p)
{
    if (!r->pool)
        free(p);
}

/* ZSTD_decompress with the pool's context (made on first use): the one-shot call allocates
 * and frees a context, above the mmap threshold, for every block. */
static size_t zstd_decompress(struct mcs_rd *r, void *dst, size_t cap, const void *src,
                              size_t len)
{
    if (r->pool && !r->pool->zstd)
        r->pool->zstd = ZSTD_createDCtx();
    if (!r->pool || !r->pool->zstd)
        return ZSTD_decompress(dst, cap, src, len);
    return ZSTD_decompressDCtx(r->pool->zstd, dst, cap, src, len);
}

static void rd_block_zstd(struct mcs_rd *r, void *dst, const uint8_t *src, size_t enc_len,
                          size_t n, unsigned elem, const char *what)
{
    size_t raw = n * elem;
    unsigned long long content = ZSTD_getFrameContentSize(src, enc_len);
    if (content != raw) {
        mcs_rd_fail(r, MCS_ERR_PROTO_CODEC, what);
        return;
    }
    uint8_t *tmp = r->pool ? scratch_get(&r->pool->bytes, &r->pool->bytes_cap, raw)
                           : malloc(raw);
    if (!tmp) {
        mcs_rd_fail(r, MCS_ERR_OUT_OF_MEMORY, what);
        return;
    }
    size_t got = zstd_decompress(r, tmp, raw, src, enc_len);
    if (ZSTD_isError(got) || got != raw)
        mcs_rd_fail(r, MCS_ERR_PROTO_CODEC, what);
    else
        unshuffle(dst, tmp, n, elem); /* all n elements */
    scratch_put(r, tmp);
}

/* A block of exactly n elements of elem bytes into dst[n] (host order). */
static void rd_block(struct mcs_rd *r, void *dst, size_t n, unsigned elem, const char *what)
{
    uint8_t codec = mcs_rd_u8(r, what);
    uint8_t esize = mcs_rd_u8(r, what);
    mcs_rd_zero16(r, what);
    uint32_t nelem = mcs_rd_u32(r, what);
    uint32_t enc_len = mcs_rd_u32(r, what);
    if (r->rc != MCS_OK)
        return;
    if (esize != elem || nelem != n) {
        mcs_rd_fail(r, MCS_ERR_PROTO_MALFORMED, what);
        return;
    }
    const uint8_t *src = mcs_rd_bytes(r, enc_len, what);
    if (!src)
        return;
    switch (codec) {
    case MCS_CODEC_RAW:
        if (enc_len != n * elem)
            mcs_rd_fail(r, MCS_ERR_PROTO_MALFORMED, what);
        else
            load_elems(dst, src, n, elem);
        break;
    case MCS_CODEC_UNIFORM:
        if (enc_len != elem) {
            mcs_rd_fail(r, MCS_ERR_PROTO_MALFORMED, what);
            break;
        }
        load_elems(dst, src, 1, elem);
        for (size_t i = 1; i < n; i++)
            elem_set(dst, i, elem, elem_get(dst, 0, elem));
        break;
    case MCS_CODEC_SHUFFLE_ZSTD:
        rd_block_zstd(r, dst, src, enc_len, n, elem, what);
        break;
    default:
        mcs_rd_fail(r, MCS_ERR_PROTO_MALFORMED, what);
    }
}

/* Layout block ---------------------------------------------------------------------------- */

/* The layout block with channel mask `channels` (the layout's, or the one a tile travels on). */
static void wr_layout(struct mcs_wr *w, const struct mcs_layout *l, uint32_t channels)
{
    if (l->ntransforms < 1 || l->ntransforms > MCS_LAYOUT_MAX_TRANSFORMS) {
        mcs_wr_fail(w, MCS_ERR_INVALID_ARGUMENT, "layout transforms");
        return;
    }
    uint8_t *len_at = mcs_wr_space(w, sizeof(uint16_t));
    size_t start = w->b->len;
    mcs_wr_u8(w, (uint8_t)l->ntransforms);
    mcs_wr_u8(w, (uint8_t)l->features);
    mcs_wr_u8(w, channels == MCS_LAYOUT_CHANNELS_R ? WIRE_CHANNELS_R : WIRE_CHANNELS_RGB);
    mcs_wr_u8(w, 0);
    for (uint32_t k = 0; k < l->ntransforms; k++) {
        mcs_wr_f64(w, l->lambda[k]);
        mcs_wr_u32(w, l->stats[k]);
    }
    mcs_wr_str(w, l->name, sizeof(l->name), "layout name");
    if (w->rc != MCS_OK)
        return;
    len_at = w->b->data + start - sizeof(uint16_t); /* the buffer may have moved */
    mcs_store_le16(len_at, (uint16_t)(w->b->len - start));
}

static void rd_layout_body(struct mcs_rd *r, struct mcs_layout *l)
{
    memset(l, 0, sizeof(*l));
    l->ntransforms = mcs_rd_u8(r, "layout transforms");
    l->features = mcs_rd_u8(r, "layout features");
    const uint8_t channels = mcs_rd_u8(r, "layout channels");
    if (mcs_rd_u8(r, "layout reserved") != 0)
        mcs_rd_fail(r, MCS_ERR_PROTO_MALFORMED, "layout reserved");
    if (r->rc != MCS_OK)
        return;
    if (channels != WIRE_CHANNELS_RGB && channels != WIRE_CHANNELS_R) {
        mcs_rd_fail(r, MCS_ERR_PROTO_MALFORMED,
                    "layout channel mask: only R, G, B (0) and R alone (1, grey) exist");
        return;
    }
    l->channels = channels == WIRE_CHANNELS_R ? MCS_LAYOUT_CHANNELS_R : MCS_LAYOUT_CHANNELS_RGB;
    if (l->ntransforms < 1 || l->ntransforms > MCS_LAYOUT_MAX_TRANSFORMS
        || (l->features & ~FEATURES_KNOWN)) {
        mcs_rd_fail(r, MCS_ERR_PROTO_MALFORMED, "layout transforms or features");
        return;
    }
    for (uint32_t k = 0; k < l->ntransforms; k++) {
        l->lambda[k] = mcs_rd_f64(r, "layout lambda");
        l->stats[k] = mcs_rd_u32(r, "layout stats");
        if (l->stats[k] & ~STAT_BITS_KNOWN)
            mcs_rd_fail(r, MCS_ERR_PROTO_MALFORMED, "layout stats bits");
    }
    mcs_rd_str(r, l->name, sizeof(l->name), "layout name");
    if (r->rc == MCS_OK && mcs_layout_finish(l, NULL) != MCS_OK)
        mcs_rd_fail(r, MCS_ERR_PROTO_MALFORMED, "layout breaks a layout rule");
}

static void rd_layout(struct mcs_rd *r, struct mcs_layout *l)
{
    uint16_t len = mcs_rd_u16(r, "layout length");
    if (r->rc != MCS_OK)
        return;
    if (len > MCS_PROTO_MAX_LAYOUT_BYTES) {
        mcs_rd_fail(r, MCS_ERR_PROTO_OVERSIZE, "layout length");
        return;
    }
    const uint8_t *p = mcs_rd_bytes(r, len, "layout");
    if (!p)
        return;
    struct mcs_rd sub = {.p = p, .len = len, .pos = 0, .rc = MCS_OK, .err = r->err};
    rd_layout_body(&sub, l);
    mcs_rd_end(&sub);
    if (sub.rc != MCS_OK)
        r->rc = sub.rc; /* reason already in err */
}

/* Rectangle ------------------------------------------------------------------------------- */

static bool rect_size_ok(const struct mcs_msg_rect *t)
{
    return t->w >= 1 && t->h >= 1 && t->w <= MCS_PROTO_MAX_TILE_SIDE
           && t->h <= MCS_PROTO_MAX_TILE_SIDE && t->w * t->h <= MCS_PROTO_MAX_TILE_PIXELS;
}

static void wr_rect(struct mcs_wr *w, const struct mcs_msg_rect *t)
{
    if (!rect_size_ok(t))
        mcs_wr_fail(w, MCS_ERR_PROTO_OVERSIZE, "tile rectangle");
    mcs_wr_u32(w, t->x);
    mcs_wr_u32(w, t->y);
    mcs_wr_u32(w, t->w);
    mcs_wr_u32(w, t->h);
}

static void rd_rect(struct mcs_rd *r, struct mcs_msg_rect *t)
{
    t->x = mcs_rd_u32(r, "tile x");
    t->y = mcs_rd_u32(r, "tile y");
    t->w = mcs_rd_u32(r, "tile w");
    t->h = mcs_rd_u32(r, "tile h");
    if (r->rc != MCS_OK)
        return;
    if (t->w == 0 || t->h == 0)
        mcs_rd_fail(r, MCS_ERR_PROTO_MALFORMED, "empty tile rectangle");
    else if (!rect_size_ok(t))
        mcs_rd_fail(r, MCS_ERR_PROTO_OVERSIZE, "tile rectangle beyond the tile limits");
}

static bool rect_inside(const struct mcs_msg_rect *t, uint32_t width, uint32_t height)
{
    return (uint64_t)t->x + t->w <= width && (uint64_t)t->y + t->h <= height;
}

/* WORK_LEASE ------------------------------------------------------------------------------ */

static bool ranges_ok(const uint32_t *first, const uint32_t *count, size_t n)
{
    for (size_t i = 0; i < n; i++)
        if (count[i] > UINT32_MAX - first[i])
            return false;
    return true;
}

void mcs_enc_work_lease(struct mcs_wr *w, const struct mcs_msg *m)
{
    const struct mcs_msg_work_lease *l = &m->u.work_lease;
    if (!mcs_wire_scene_ok(l->scene_path, l->scene_hash, l->width, l->height, l->maxdepth,
                           l->film_scale) || !rect_inside(&l->tile, l->width, l->height)
        || !l->first || !l->count)
        mcs_wr_fail(w, MCS_ERR_INVALID_ARGUMENT, "WORK_LEASE scene, film, tile or ranges");
    wr_rect(w, &l->tile); /* size check before the ranges are read */
    if (w->rc != MCS_OK)
        return;
    size_t n = (size_t)l->tile.w * l->tile.h;
    if (!ranges_ok(l->first, l->count, n))
        mcs_wr_fail(w, MCS_ERR_INVALID_ARGUMENT, "WORK_LEASE first + count overflows");
    mcs_wr_u64(w, l->job_id);
    mcs_wr_u64(w, l->lease_id);
    mcs_wr_str(w, l->scene_path, sizeof(l->scene_path), "scene path");
    mcs_wr_str(w, l->scene_hash, sizeof(l->scene_hash), "scene hash");
    mcs_wr_u32(w, l->width);
    mcs_wr_u32(w, l->height);
    mcs_wr_u64(w, l->seed);
    mcs_wr_u32(w, l->maxdepth);
    mcs_wr_f64(w, l->film_scale);
    wr_layout(w, &l->layout, l->layout.channels);
    mcs_wr_u32(w, l->iteration);
    mcs_wr_u32(w, l->deadline_ms);
    mcs_wr_u32(w, 0);
    wr_block(w, l->first, n, U32_BYTES, false);
    wr_block(w, l->count, n, U32_BYTES, false);
}

void mcs_dec_work_lease(struct mcs_rd *r, struct mcs_msg *m)
{
    struct mcs_msg_work_lease *l = &m->u.work_lease;
    rd_rect(r, &l->tile);
    l->job_id = mcs_rd_u64(r, "job id");
    l->lease_id = mcs_rd_u64(r, "lease id");
    mcs_rd_str(r, l->scene_path, sizeof(l->scene_path), "scene path");
    mcs_rd_str(r, l->scene_hash, sizeof(l->scene_hash), "scene hash");
    l->width = mcs_rd_u32(r, "film width");
    l->height = mcs_rd_u32(r, "film height");
    l->seed = mcs_rd_u64(r, "seed");
    l->maxdepth = mcs_rd_u32(r, "maxdepth");
    l->film_scale = mcs_rd_f64(r, "film scale");
    rd_layout(r, &l->layout);
    l->iteration = mcs_rd_u32(r, "iteration");
    l->deadline_ms = mcs_rd_u32(r, "deadline_ms");
    if (mcs_rd_u32(r, "lease reserved") != 0)
        mcs_rd_fail(r, MCS_ERR_PROTO_MALFORMED, "lease reserved");
    if (r->rc != MCS_OK)
        return;
    if (!mcs_wire_scene_ok(l->scene_path, l->scene_hash, l->width, l->height, l->maxdepth,
                           l->film_scale) || !rect_inside(&l->tile, l->width, l->height)) {
        mcs_rd_fail(r, MCS_ERR_PROTO_MALFORMED, "WORK_LEASE scene, film or tile outside film");
        return;
    }
    size_t n = (size_t)l->tile.w * l->tile.h;
    l->first = malloc(n * sizeof(*l->first));
    l->count = malloc(n * sizeof(*l->count));
    if (!l->first || !l->count) {
        mcs_rd_fail(r, MCS_ERR_OUT_OF_MEMORY, "WORK_LEASE ranges");
        return;
    }
    rd_block(r, l->first, n, U32_BYTES, "WORK_LEASE first block");
    rd_block(r, l->count, n, U32_BYTES, "WORK_LEASE count block");
    if (r->rc == MCS_OK && !ranges_ok(l->first, l->count, n))
        mcs_rd_fail(r, MCS_ERR_PROTO_MALFORMED, "WORK_LEASE first + count overflows");
}

/* TILE_RESULT ----------------------------------------------------------------------------- */

static uint32_t *counts_u32(struct mcs_wr *w, const struct mcs_stats *st, size_t n)
{
    uint32_t *c = malloc(n * sizeof(*c));
    if (!c) {
        mcs_wr_fail(w, MCS_ERR_OUT_OF_MEMORY, "TILE_RESULT counts");
        return NULL;
    }
    for (size_t i = 0; i < n; i++) {
        if (st->count[i] > UINT32_MAX) {
            mcs_wr_fail(w, MCS_ERR_PROTO_OVERSIZE, "TILE_RESULT count above u32");
            free(c);
            return NULL;
        }
        c[i] = (uint32_t)st->count[i];
    }
    return c;
}

/* The accumulator block: st's records as they are, or rewritten for the wire in grey mode. */
static void wr_records(struct mcs_wr *w, const struct mcs_stats *st, bool grey, bool raw_only)
{
    const size_t n = (size_t)st->width * st->height;
    if (!st->grey) {
        wr_block(w, st->acc, n * st->layout.nplanes, F64_BYTES, raw_only);
        return;
    }
    const size_t nelem =
        n * mcs_layout_planes_on(&st->layout, grey ? MCS_LAYOUT_CHANNELS_R : MCS_LAYOUT_CHANNELS_RGB);
    double *rec = malloc(nelem * sizeof(*rec));
    if (!rec) {
        mcs_wr_fail(w, MCS_ERR_OUT_OF_MEMORY, "TILE_RESULT grey records");
        return;
    }
    if (grey)
        mcs_stats_records_grey(st, rec);
    else
        mcs_stats_records_full(st, rec);
    wr_block(w, rec, nelem, F64_BYTES, raw_only);
    free(rec);
}

void mcs_enc_tile_result(struct mcs_wr *w, const struct mcs_msg *m)
{
    const struct mcs_msg_tile_result *t = &m->u.tile_result;
    const struct mcs_stats *st = &t->stats;
    wr_rect(w, &t->tile);
    if (w->rc != MCS_OK)
        return;
    if (st->width != t->tile.w || st->height != t->tile.h || !st->count || !st->acc) {
        mcs_wr_fail(w, MCS_ERR_INVALID_ARGUMENT, "TILE_RESULT stats do not match the tile");
        return;
    }
    size_t n = (size_t)t->tile.w * t->tile.h;
    mcs_wr_u64(w, t->job_id);
    mcs_wr_u64(w, t->lease_id);
    mcs_wr_u32(w, t->iteration);
    /* A tile whose pixels are all grey travels on channel 0 (grey mode, mcs_stats.h); one
     * with a fallen-back pixel as full RGB records, its grey pixels expanded. */
    const bool grey = mcs_stats_all_grey(st);
    wr_layout(w, &st->layout, grey ? MCS_LAYOUT_CHANNELS_R : MCS_LAYOUT_CHANNELS_RGB);
    mcs_wr_u32(w, MCS_REJECT_COUNT);
    for (unsigned i = 0; i < MCS_REJECT_COUNT; i++)
        mcs_wr_u64(w, st->rejected[i]);
    uint32_t *c = counts_u32(w, st, n);
    if (!c)
        return;
    wr_block(w, c, n, U32_BYTES, t->raw_blocks);
    free(c);
    wr_records(w, st, grey, t->raw_blocks);
}

static void rd_counts(struct mcs_rd *r, struct mcs_stats *st, size_t n)
{
    size_t bytes = n * sizeof(uint32_t);
    uint32_t *c = r->pool ? scratch_get(&r->pool->counts, &r->pool->counts_cap, bytes)
                          : malloc(bytes);
    if (!c) {
        mcs_rd_fail(r, MCS_ERR_OUT_OF_MEMORY, "TILE_RESULT counts");
        return;
    }
    rd_block(r, c, n, U32_BYTES, "TILE_RESULT count block");
    if (r->rc == MCS_OK)
        for (size_t i = 0; i < n; i++)
            st->count[i] = c[i];
    scratch_put(r, c);
}

/*
 * Accumulators for a decoded tile: the pool's when their layout and size match (moved out of
 * the pool, not cleared), else fresh zeroed ones. No clearing is needed because a successful
 * decode overwrites all of them: rd_counts stores all w·h counts, the accumulator block all
 * w·h·nplanes records (rd_block writes exactly n elements for each codec: raw loads n, uniform
 * copies the first into the other n − 1, zstd unshuffles n after checking the decompressed
 * size), and `rejected` is copied whole; width, height and layout are the match itself. A
 * decode that fails part way leaves stale values, but a failed message never reaches a merge.
 */
static mcs_result take_stats(struct mcs_rd *r, struct mcs_stats *st, const struct mcs_layout *l,
                             uint32_t w, uint32_t h)
{
    struct mcs_stats *idle = r->pool ? &r->pool->stats : NULL;
    if (idle && idle->acc && idle->width == w && idle->height == h
        && mcs_layout_equal(&idle->layout, l)) {
        *st = *idle;
        st->layout = *l; /* equal planes; the name may differ */
        memset(idle, 0, sizeof(*idle));
        return MCS_OK;
    }
    if (idle)
        mcs_stats_fini(idle); /* another layout or size: make room for the new one */
    return mcs_stats_init(st, l, w, h);
}

void mcs_dec_tile_result(struct mcs_rd *r, struct mcs_msg *m)
{
    struct mcs_msg_tile_result *t = &m->u.tile_result;
    struct mcs_layout layout;
    uint64_t rejected[MCS_REJECT_COUNT];
    rd_rect(r, &t->tile);
    t->job_id = mcs_rd_u64(r, "job id");
    t->lease_id = mcs_rd_u64(r, "lease id");
    t->iteration = mcs_rd_u32(r, "iteration");
    rd_layout(r, &layout);
    uint32_t nrej = mcs_rd_u32(r, "rejected reasons");
    if (r->rc == MCS_OK && nrej != MCS_REJECT_COUNT)
        mcs_rd_fail(r, MCS_ERR_PROTO_MALFORMED, "rejected reasons");
    for (unsigned i = 0; i < MCS_REJECT_COUNT; i++)
        rejected[i] = mcs_rd_u64(r, "rejected counter");
    if (r->rc != MCS_OK)
        return;
    /* A grey tile (channel mask R) is expanded to the RGB records it stands for: the daemon's
     * statistics are RGB whatever a tile travelled on. */
    const bool grey = layout.channels == MCS_LAYOUT_CHANNELS_R;
    layout.channels = MCS_LAYOUT_CHANNELS_RGB;
    if (take_stats(r, &t->stats, &layout, t->tile.w, t->tile.h) != MCS_OK) {
        mcs_rd_fail(r, MCS_ERR_OUT_OF_MEMORY, "TILE_RESULT accumulators");
        return;
    }
    memcpy(t->stats.rejected, rejected, sizeof(rejected));
    size_t n = (size_t)t->tile.w * t->tile.h;
    rd_counts(r, &t->stats, n);
    const uint32_t planes =
        grey ? mcs_layout_planes_on(&layout, MCS_LAYOUT_CHANNELS_R) : layout.nplanes;
    rd_block(r, t->stats.acc, n * planes, F64_BYTES, "TILE_RESULT accumulator block");
    if (grey && r->rc == MCS_OK)
        mcs_stats_expand_grey_records(&t->stats);
}
