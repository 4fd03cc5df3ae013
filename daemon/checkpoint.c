/*
 * checkpoint: serialisation of a job, written and read with explicit little-endian stores
 * (doubles by their bit patterns, so a resumed job holds exactly the bits it had).
 */
#include "checkpoint.h"

#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include <xxhash.h>

#include "mcs_clock.h"
#include "mcs_log.h"
#include "mcs_outfile.h"
#include "mcs_wire.h"

#define CKPT_MAGIC     "MCSDCKP1"
#define CKPT_MAGIC_LEN 8
#define CKPT_VERSION   6u /* 6: the allocation rule in the spec */
#define CKPT_VERSION_LAG                                                                           \
    5u                       /* lagged_budget in the spec, the lag word and ahead budgets; every   \
                                job allocated by the absolute rule */
#define CKPT_VERSION_SYNC 4u /* the channel mask and its reason; no lag fields */
#define CKPT_VERSION_RGB  3u /* no channel fields, every job RGB */
#define CKPT_LAG_NONE     0u /* lag word: nothing follows */
#define CKPT_LAG_AHEAD    1u /* lag word: u32[P] budgets of the iteration after the next follow */
#define CKPT_LAG_LAST     2u /* lag word: the next iteration is the last */
#define CKPT_HASH_BYTES   8
#define CKPT_EMPTY_PLANES 0u   /* planes field of a job without samples: no counts or records */
#define CKPT_MAX_FILES    4096 /* checkpoints listed in one job directory */
#define CKPT_ROW_F64S     15   /* doubles in one convergence row */
#define CKPT_CHUNK_BYTES  (1u << 20) /* bytes hashed and written at a time (stays in cache) */
#define CKPT_MS_PER_S     1e3
#define CKPT_STATE_MAX    JOB_CANCELLED /* the last enum job_state */
#define CKPT_TMP_HEX      16            /* random hex digits in mcs_outfile's temporary names */
#define CKPT_TMP_TAIL     ".tmp"        /* ... and their ending: "<file>.<16 hex>.tmp" */
#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__
#define CKPT_HOST_LE 1 /* the host's u32, u64 and doubles are already the file's bytes */
#else
#define CKPT_HOST_LE 0
#endif

/* A cursor over a byte array: writes when w is set, reads otherwise; `bad` once past end. */
struct cur {
    uint8_t *p;
    size_t len, pos;
    bool bad;
};

static uint8_t *take(struct cur *c, size_t n)
{
    if (c->bad || n > c->len - c->pos) {
        c->bad = true;
        return NULL;
    }
    uint8_t *at = c->p + c->pos;
    c->pos += n;
    return at;
}

static void put64(struct cur *c, uint64_t v)
{
    uint8_t *at = take(c, 8);
    if (at)
        mcs_store_le64(at, v);
}
static void put32(struct cur *c, uint32_t v)
{
    uint8_t *at = take(c, 4);
    if (at)
        mcs_store_le32(at, v);
}
static void putf(struct cur *c, double v)
{
    uint64_t u;
    memcpy(&u, &v, sizeof u);
    put64(c, u);
}
static void putbytes(struct cur *c, const void *src, size_t n)
{
    uint8_t *at = take(c, n);
    if (at)
        memcpy(at, src, n);
}
static uint64_t get64(struct cur *c)
{
    uint8_t *at = take(c, 8);
    return at ? mcs_load_le64(at) : 0;
}
static uint32_t get32(struct cur *c)
{
    uint8_t *at = take(c, 4);
    return at ? mcs_load_le32(at) : 0;
}
static double getf(struct cur *c)
{
    uint64_t u = get64(c);
    double v;
    memcpy(&v, &u, sizeof v);
    return v;
}
static void getbytes(struct cur *c, void *dst, size_t n)
{
    uint8_t *at = take(c, n);
    if (at)
        memcpy(dst, at, n);
}

/* Spec, state and rows: one function for both directions keeps the two in step. */
#define XFER_U64(c, w, field) ((w) ? put64((c), (uint64_t)(field)) : (void)((field) = get64(c)))
#define XFER_U32(c, w, field) ((w) ? put32((c), (uint32_t)(field)) : (void)((field) = get32(c)))
#define XFER_F64(c, w, field) ((w) ? putf((c), (field)) : (void)((field) = getf(c)))
#define XFER_STR(c, w, field)                                                                      \
    ((w) ? putbytes((c), (field), sizeof(field)) : getbytes((c), (field), sizeof(field)))

/* The spec as format `version` has it (writing: always CKPT_VERSION). */
static void xfer_spec(struct cur *c, bool w, uint32_t version, struct job_spec *s)
{
    XFER_STR(c, w, s->scene);
    XFER_STR(c, w, s->scene_hash);
    XFER_STR(c, w, s->reference);
    uint32_t variant = (uint32_t)s->variant;
    XFER_U32(c, w, variant);
    s->variant = (enum mcs_variant)variant;
    XFER_U32(c, w, s->width);
    XFER_U32(c, w, s->height);
    XFER_U32(c, w, s->maxdepth);
    XFER_F64(c, w, s->film_scale);
    XFER_U64(c, w, s->seed);
    XFER_U64(c, w, s->stop_spp);
    XFER_F64(c, w, s->stop_seconds);
    XFER_F64(c, w, s->stop_threshold);
    XFER_U32(c, w, s->fixed_spp);
    XFER_U32(c, w, s->eval_every);
    XFER_U32(c, w, s->guard_off);
    XFER_U32(c, w, s->features_off);
    XFER_STR(c, w, s->features_why);
    if (version > CKPT_VERSION_RGB) {
        XFER_U32(c, w, s->channels);
        XFER_STR(c, w, s->channels_why);
    }
    if (version > CKPT_VERSION_SYNC)
        XFER_U32(c, w, s->lagged_budget);
    if (version > CKPT_VERSION_LAG)
        XFER_U32(c, w, s->allocation);
    else
        s->allocation = JOB_ALLOCATION_ABSOLUTE; /* what the daemon that wrote it used */
    s->features_off &= MCS_FEATURES_DEFAULT;
    s->scene[sizeof s->scene - 1] = '\0';
    s->scene_hash[sizeof s->scene_hash - 1] = '\0';
    s->reference[sizeof s->reference - 1] = '\0';
    s->features_why[sizeof s->features_why - 1] = '\0';
    s->channels_why[sizeof s->channels_why - 1] = '\0';
}

static void xfer_row(struct cur *c, bool w, struct job_iter_row *r)
{
    XFER_U32(c, w, r->iteration);
    XFER_F64(c, w, r->wall_s);
    XFER_F64(c, w, r->render_s);
    XFER_F64(c, w, r->transfer_s);
    XFER_F64(c, w, r->merge_s);
    XFER_F64(c, w, r->denoise_s);
    XFER_F64(c, w, r->budget_s);
    XFER_F64(c, w, r->checkpoint_s);
    XFER_F64(c, w, r->mean_spp);
    XFER_F64(c, w, r->relmse_est);
    XFER_F64(c, w, r->relmse_noisy);
    XFER_F64(c, w, r->relmse_denoised);
    XFER_F64(c, w, r->mse_noisy);
    XFER_F64(c, w, r->mse_denoised);
    XFER_F64(c, w, r->smape_noisy);
    XFER_F64(c, w, r->smape_denoised);
}

/* Bytes of the head: magic, version, planes, spec, state and rows (an upper bound). */
static size_t head_size(const struct job *j)
{
    size_t row = 4 + CKPT_ROW_F64S * 8;
    return CKPT_MAGIC_LEN + 2 * 4 + sizeof(struct job_spec) + 256 + 4 + (size_t)j->nrows * row;
}

static void xfer_body(struct cur *c, bool w, uint32_t version, struct job *j, uint32_t *iteration,
                      uint32_t *state)
{
    xfer_spec(c, w, version, &j->spec);
    XFER_U64(c, w, j->id);
    XFER_U32(c, w, *iteration);
    XFER_U32(c, w, *state);
    XFER_F64(c, w, j->wall_before_s);
    XFER_U64(c, w, j->next_image_spp);
    XFER_U64(c, w, j->duplicates);
    for (int r = 0; r < MCS_REJECT_COUNT; r++)
        XFER_U64(c, w, j->acc.rejected[r]);
}

static void file_name(char *buf, size_t size, const char *dir, uint32_t iteration)
{
    snprintf(buf, size, "%s/" CHECKPOINT_PREFIX "%08u" CHECKPOINT_SUFFIX, dir, iteration);
}

/* Iterations of the checkpoints in dir, ascending; returns how many (≤ max). */
static uint32_t list_checkpoints(const char *dir, uint32_t *its, uint32_t max)
{
    DIR *dp = opendir(dir);
    if (!dp)
        return 0;
    uint32_t n = 0;
    struct dirent *e;
    while ((e = readdir(dp)) != NULL && n < max) {
        unsigned it;
        char tail[8];
        if (sscanf(e->d_name, CHECKPOINT_PREFIX "%8u%7s", &it, tail) == 2 &&
            strcmp(tail, CHECKPOINT_SUFFIX) == 0)
            its[n++] = it;
    }
    closedir(dp);
    for (uint32_t a = 1; a < n; a++) /* insertion sort: a handful of files */
        for (uint32_t b = a; b > 0 && its[b - 1] > its[b]; b--) {
            uint32_t t = its[b];
            its[b] = its[b - 1];
            its[b - 1] = t;
        }
    return n;
}

/* CPU seconds of the calling thread (a prune's unlink frees the file's cached pages). */
static double thread_cpu_s(void)
{
    return mcs_clock_thread_cpu_ms() / CKPT_MS_PER_S;
}

static void prune(const char *dir, uint32_t keep)
{
    uint32_t *its = malloc(CKPT_MAX_FILES * sizeof *its);
    if (!its)
        return;
    uint32_t n = list_checkpoints(dir, its, CKPT_MAX_FILES);
    for (uint32_t i = 0; i + keep < n; i++) {
        char path[MCS_OUTFILE_PATH_MAX];
        file_name(path, sizeof path, dir, its[i]);
        if (unlink(path) != 0 && errno != ENOENT) /* it stays on disk: say so */
            mcs_log_warn("%s: cannot remove an old checkpoint: %s", path, strerror(errno));
    }
    free(its);
}

/*
 * True when j has merged no sample yet: no finished iteration, no tile of the open one, every
 * count 0. Its accumulators are then the zeroed ones job_create makes, so the file can leave
 * them out (a new 1 Mpx mcl job would otherwise write 400 MB of zeros on submit).
 */
static bool acc_empty(const struct job *j)
{
    if (j->nrows != 0 || j->tiles_done != 0)
        return false;
    size_t npix = (size_t)j->spec.width * j->spec.height;
    for (size_t p = 0; p < npix; p++)
        if (j->acc.count[p] != 0)
            return false;
    return true;
}

/*
 * The file goes out as it is made: the head through a small buffer, the per-pixel arrays
 * straight from the job's memory (on a little-endian host their bytes are the file's; else
 * converted a chunk at a time), each chunk hashed and written while it is in cache. No image
 * of the whole file exists: a 1 Mpx mcl checkpoint would otherwise be a 0.4 GB buffer filled
 * value by value, then read again by the checksum and again by write().
 */
struct sink {
    struct mcs_outfile f;
    XXH3_state_t *hash;
    uint8_t *buf; /* CKPT_CHUNK_BYTES: the big-endian conversion */
    mcs_result rc;
    char *err;
};

static void sink_write(struct sink *s, const void *data, size_t len)
{
    const char *p = data;
    while (s->rc == MCS_OK && len > 0) {
        const ssize_t k = write(s->f.fd, p, len);
        if (k < 0 && errno == EINTR)
            continue;
        if (k <= 0) {
            s->rc = mcs_fail(s->err, MCS_ERR_IO, "%s: write: %s", s->f.tmp_path,
                             k < 0 ? strerror(errno) : "no progress");
            return;
        }
        p += k;
        len -= (size_t)k;
    }
}

/* Hash and write len bytes, a chunk at a time. */
static void sink_bytes(struct sink *s, const void *data, size_t len)
{
    const uint8_t *p = data;
    while (s->rc == MCS_OK && len > 0) {
        const size_t n = len < CKPT_CHUNK_BYTES ? len : CKPT_CHUNK_BYTES;
        if (XXH3_64bits_update(s->hash, p, n) != XXH_OK)
            s->rc = mcs_fail(s->err, MCS_ERR_INTERNAL, "%s: checksum update failed", s->f.tmp_path);
        sink_write(s, p, n);
        p += n;
        len -= n;
    }
}

/* count values of `width` bytes (4 or 8) in little-endian order. */
static void sink_array(struct sink *s, const void *values, size_t count, size_t width)
{
    if (CKPT_HOST_LE) {
        sink_bytes(s, values, count * width);
        return;
    }
    const size_t per = CKPT_CHUNK_BYTES / width;
    for (size_t i = 0; i < count && s->rc == MCS_OK; i += per) {
        const size_t n = count - i < per ? count - i : per;
        for (size_t k = 0; k < n; k++) {
            uint64_t v = 0;
            if (width == sizeof(uint64_t))
                memcpy(&v, (const uint8_t *)values + (i + k) * width, sizeof v);
            else {
                uint32_t u;
                memcpy(&u, (const uint8_t *)values + (i + k) * width, sizeof u);
                v = u;
            }
            if (width == sizeof(uint64_t))
                mcs_store_le64(s->buf + k * width, v);
            else
                mcs_store_le32(s->buf + k * width, (uint32_t)v);
        }
        sink_bytes(s, s->buf, n * width);
    }
}

static void sink_u32(struct sink *s, uint32_t v)
{
    uint8_t b[sizeof v];
    mcs_store_le32(b, v);
    sink_bytes(s, b, sizeof b);
}

/* Magic, version, planes, spec, state and rows, through a buffer of head_size(j). */
static void sink_head(struct sink *s, const struct job *j, const struct checkpoint_next *n,
                      bool empty)
{
    const size_t cap = head_size(j);
    struct cur c = {malloc(cap), cap, 0, false};
    if (!c.p) {
        s->rc = mcs_fail(s->err, MCS_ERR_OUT_OF_MEMORY, "%s: out of memory for the head",
                         s->f.tmp_path);
        return;
    }
    struct job copy = *j; /* xfer_body takes a mutable job; writing does not change it */
    uint32_t it = n->iteration, st = (uint32_t)n->state;
    putbytes(&c, CKPT_MAGIC, CKPT_MAGIC_LEN);
    put32(&c, CKPT_VERSION);
    put32(&c, empty ? CKPT_EMPTY_PLANES : j->layout.nplanes);
    xfer_body(&c, true, CKPT_VERSION, &copy, &it, &st);
    put32(&c, j->nrows);
    for (uint32_t r = 0; r < j->nrows; r++)
        xfer_row(&c, true, &j->rows[r]);
    if (c.bad)
        s->rc = mcs_fail(s->err, MCS_ERR_INTERNAL, "%s: head larger than its bound", s->f.tmp_path);
    else
        sink_bytes(s, c.p, c.pos);
    free(c.p);
}

/* Everything after the head, then the checksum of all before it. */
static void sink_body(struct sink *s, const struct job *j, const struct checkpoint_next *n,
                      bool empty)
{
    const size_t npix = (size_t)j->spec.width * j->spec.height;
    if (!empty) {
        sink_array(s, j->acc.count, npix, sizeof *j->acc.count);
        sink_array(s, j->acc.acc, npix * j->layout.nplanes, sizeof *j->acc.acc);
    }
    sink_array(s, n->budget, npix, sizeof *n->budget);
    sink_u32(s, n->ahead ? CKPT_LAG_AHEAD : n->last ? CKPT_LAG_LAST : CKPT_LAG_NONE);
    if (n->ahead)
        sink_array(s, n->ahead, npix, sizeof *n->ahead);
    uint8_t digest[CKPT_HASH_BYTES];
    mcs_store_le64(digest, XXH3_64bits_digest(s->hash));
    sink_write(s, digest, sizeof digest);
}

/*
 * Write the file's pages to disk and drop them from the page cache before the commit's fsync
 * (which then has nothing left to write). A checkpoint is read back only on a restart; with
 * the earlier files' pages kept cached (0.4 GB each for a 1 Mpx job), writing the next one
 * cost the kernel 0.7-1.0 s CPU from the second checkpoint on, against 0.25 s for the first
 * (tests/bench/RESULTS.md, Service). The advice is a hint: its failure changes nothing but
 * the cost.
 */
static void drop_cached(struct sink *s)
{
    if (fdatasync(s->f.fd) != 0) {
        s->rc = mcs_fail(s->err, MCS_ERR_IO, "%s: fdatasync: %s", s->f.tmp_path, strerror(errno));
        return;
    }
    (void)posix_fadvise(s->f.fd, 0, 0, POSIX_FADV_DONTNEED);
}

mcs_result checkpoint_write(const struct job *j, const struct checkpoint_next *n, uint32_t keep,
                            char err[MCS_ERR_LEN])
{
    /* The file stores doubles by their bit patterns: the host's must be IEEE binary64. */
    _Static_assert(sizeof(double) == sizeof(uint64_t), "doubles are 64-bit");
    const bool empty = acc_empty(j);
    char path[MCS_OUTFILE_PATH_MAX];
    file_name(path, sizeof path, j->dir, n->iteration);
    struct sink s = {.hash = XXH3_createState(),
                     .buf = CKPT_HOST_LE ? NULL : malloc(CKPT_CHUNK_BYTES),
                     .rc = MCS_OK,
                     .err = err};
    if (!s.hash || (!CKPT_HOST_LE && !s.buf) || XXH3_64bits_reset(s.hash) != XXH_OK) {
        XXH3_freeState(s.hash);
        free(s.buf);
        return mcs_fail(err, MCS_ERR_OUT_OF_MEMORY, "%s: out of memory for the checksum", path);
    }
    s.rc = mcs_outfile_open(&s.f, path, err);
    if (s.rc == MCS_OK) {
        sink_head(&s, j, n, empty);
        sink_body(&s, j, n, empty);
        if (s.rc == MCS_OK)
            drop_cached(&s);
        if (s.rc == MCS_OK)
            s.rc = mcs_outfile_commit(&s.f, err);
        mcs_outfile_abort(&s.f); /* a no-op after commit */
    }
    XXH3_freeState(s.hash);
    free(s.buf);
    if (s.rc == MCS_OK) {
        const double c0 = thread_cpu_s();
        prune(j->dir, keep);
        mcs_log_debug("checkpoint %s: older ones pruned in %.3f s CPU", path, thread_cpu_s() - c0);
    }
    return s.rc;
}

static mcs_result read_file(const char *path, uint8_t **data, size_t *len)
{
    FILE *f = fopen(path, "rb");
    if (!f)
        return MCS_ERR_NOT_FOUND;
    mcs_result rc = MCS_ERR_IO;
    long size = -1;
    if (fseek(f, 0, SEEK_END) == 0)
        size = ftell(f);
    if (size > 0 && fseek(f, 0, SEEK_SET) == 0) {
        *data = malloc((size_t)size);
        if (*data && fread(*data, 1, (size_t)size, f) == (size_t)size) {
            *len = (size_t)size;
            rc = MCS_OK;
        } else {
            free(*data);
            *data = NULL;
        }
    }
    fclose(f);
    return rc;
}

/* The lag word and what follows it (format 5); c.bad on an unknown word or out of memory. */
static void load_lag(struct cur *c, struct job *j, size_t npix)
{
    uint32_t lag = get32(c);
    if (lag == CKPT_LAG_LAST)
        j->lag_last = true;
    else if (lag == CKPT_LAG_AHEAD) {
        j->budget_ahead = malloc(npix * sizeof *j->budget_ahead);
        if (!j->budget_ahead)
            c->bad = true;
        for (size_t p = 0; p < npix && !c->bad; p++)
            j->budget_ahead[p] = get32(c);
    } else if (lag != CKPT_LAG_NONE)
        c->bad = true;
}

/* What the head of a checkpoint says (the spec, counters and state in hdr). */
struct ckpt_head {
    uint32_t version, nplanes, iteration, state;
    struct job hdr;
};

/* Magic, checksum, version, spec and state of data[len]; c is left after the state. */
static mcs_result parse_head(uint8_t *data, size_t len, struct cur *c, struct ckpt_head *h,
                             char *err)
{
    if (len < CKPT_MAGIC_LEN + CKPT_HASH_BYTES || memcmp(data, CKPT_MAGIC, CKPT_MAGIC_LEN) != 0)
        return mcs_fail(err, MCS_ERR_FILE_CORRUPT, "not a checkpoint or truncated");
    if (mcs_load_le64(data + len - CKPT_HASH_BYTES) != XXH3_64bits(data, len - CKPT_HASH_BYTES))
        return mcs_fail(err, MCS_ERR_FILE_CORRUPT, "checksum mismatch (truncated or corrupt)");
    *c = (struct cur){data, len - CKPT_HASH_BYTES, CKPT_MAGIC_LEN, false};
    memset(h, 0, sizeof *h);
    h->version = get32(c);
    if (h->version < CKPT_VERSION_RGB || h->version > CKPT_VERSION)
        return mcs_fail(err, MCS_ERR_UNSUPPORTED,
                        "checkpoint format version %u (this mcstatd reads %u to %u)", h->version,
                        CKPT_VERSION_RGB, CKPT_VERSION);
    h->nplanes = get32(c);
    xfer_body(c, false, h->version, &h->hdr, &h->iteration, &h->state);
    char why[MCS_ERR_LEN] = "";
    if (c->bad)
        return mcs_fail(err, MCS_ERR_FILE_CORRUPT, "job description cut short");
    if (job_spec_validate(&h->hdr.spec, UINT64_MAX, why) != MCS_OK)
        return mcs_fail(err, MCS_ERR_FILE_CORRUPT, "bad job description: %s", why);
    if (h->state > CKPT_STATE_MAX) /* the checksum holds: a bug or a hand-made file */
        return mcs_fail(err, MCS_ERR_FILE_CORRUPT, "job state %u is none of 0 to %u", h->state,
                        (unsigned)CKPT_STATE_MAX);
    return MCS_OK;
}

/* Rows, counts, records, budgets and the lag fields into j (made from h); c.bad when they do
 * not fit the job. */
static void load_arrays(struct cur *c, const struct ckpt_head *h, struct job *j)
{
    const uint32_t nrows = get32(c);
    const size_t npix = (size_t)j->spec.width * j->spec.height;
    for (uint32_t r = 0; r < nrows && !c->bad; r++) {
        struct job_iter_row row;
        xfer_row(c, false, &row);
        if (job_add_row(j, &row) != MCS_OK)
            c->bad = true;
    }
    const bool empty = h->nplanes == CKPT_EMPTY_PLANES; /* job_create's are already zero */
    if (!empty && h->nplanes != j->layout.nplanes)
        c->bad = true;
    for (size_t p = 0; p < npix && !c->bad && !empty; p++)
        j->acc.count[p] = get64(c);
    for (size_t i = 0; i < npix * h->nplanes && !c->bad; i++)
        j->acc.acc[i] = getf(c);
    for (size_t p = 0; p < npix && !c->bad; p++)
        j->budget[p] = get32(c);
    if (h->version > CKPT_VERSION_SYNC && !c->bad)
        load_lag(c, j, npix);
}

static mcs_result parse(const char *dir, uint8_t *data, size_t len, uint32_t tile_size,
                        struct job **out, char err[MCS_ERR_LEN])
{
    struct cur c;
    struct ckpt_head h;
    mcs_result rc = parse_head(data, len, &c, &h, err);
    if (rc != MCS_OK)
        return rc;
    struct job *j = NULL;
    rc = job_create(h.hdr.id, &h.hdr.spec, tile_size, dir, &j, err);
    if (rc != MCS_OK)
        return rc;
    j->iteration = h.iteration;
    j->state = (enum job_state)h.state;
    j->wall_before_s = h.hdr.wall_before_s;
    j->next_image_spp = h.hdr.next_image_spp;
    j->duplicates = h.hdr.duplicates;
    memcpy(j->acc.rejected, h.hdr.acc.rejected, sizeof j->acc.rejected);
    load_arrays(&c, &h, j);
    if (c.bad || c.pos != c.len) {
        job_destroy(&j);
        return mcs_fail(err, MCS_ERR_FILE_CORRUPT, "inconsistent sizes");
    }
    *out = j;
    return MCS_OK;
}

/* True for a name mcs_outfile_open gives a temporary file: "<output>.<16 hex>.tmp". */
static bool is_outfile_temp(const char *name)
{
    const size_t len = strlen(name), tail = strlen(CKPT_TMP_TAIL);
    const size_t least = 1 /* the output's name */ + 1 /* '.' */ + CKPT_TMP_HEX + tail;
    if (len < least || strcmp(name + len - tail, CKPT_TMP_TAIL) != 0)
        return false;
    const char *hex = name + len - tail - CKPT_TMP_HEX;
    for (size_t i = 0; i < CKPT_TMP_HEX; i++)
        if (!((hex[i] >= '0' && hex[i] <= '9') || (hex[i] >= 'a' && hex[i] <= 'f')))
            return false;
    return hex[-1] == '.';
}

/*
 * Remove the temporary files of writes into the job directory that a crash cut short (SIGKILL
 * or power loss between mcs_outfile_open and the rename: a checkpoint, the statistics or
 * result EXR, a preview): nothing lists, prunes or renames them later, so each would keep its
 * size (0.4 GB for a 1 Mpx mcl checkpoint or statistics EXR) on disk for good. Every file the
 * daemon writes there goes through mcs_outfile, so any name of its temporary form is one. Only
 * at start-up, when no write into dir can be in flight. A file that cannot be removed is
 * logged and left.
 */
static void remove_stale_temps(const char *dir)
{
    DIR *dp = opendir(dir);
    if (!dp)
        return;
    struct dirent *e;
    while ((e = readdir(dp)) != NULL) {
        if (!is_outfile_temp(e->d_name))
            continue;
        if (unlinkat(dirfd(dp), e->d_name, 0) == 0)
            mcs_log_warn("%s/%s: removed (a write that did not finish)", dir, e->d_name);
        else
            mcs_log_warn("%s/%s: cannot remove a stale temporary file: %s", dir, e->d_name,
                         strerror(errno));
    }
    closedir(dp);
}

mcs_result checkpoint_load(const char *dir, uint32_t tile_size, struct job **out, uint32_t *used,
                           char err[MCS_ERR_LEN])
{
    *out = NULL;
    remove_stale_temps(dir);
    uint32_t *its = malloc(CKPT_MAX_FILES * sizeof *its);
    if (!its) /* err is the caller's only word on this directory */
        return mcs_fail(err, MCS_ERR_OUT_OF_MEMORY, "%s: out of memory listing checkpoints", dir);
    uint32_t n = list_checkpoints(dir, its, CKPT_MAX_FILES);
    for (uint32_t i = n; i-- > 0;) {
        char path[MCS_OUTFILE_PATH_MAX], why[MCS_ERR_LEN] = "";
        file_name(path, sizeof path, dir, its[i]);
        uint8_t *data = NULL;
        size_t len = 0;
        mcs_result rc = read_file(path, &data, &len);
        if (rc == MCS_OK)
            rc = parse(dir, data, len, tile_size, out, why);
        free(data);
        if (rc == MCS_OK) {
            if (used)
                *used = its[i];
            free(its);
            return MCS_OK;
        }
        mcs_log_warn("%s: skipped: %s", path, why[0] ? why : mcs_strerror(rc));
    }
    free(its);
    return mcs_fail(err, MCS_ERR_NOT_FOUND, "%s: no good checkpoint", dir);
}
