/*
 * mcs_wire_io: the primitives the MCSP message codecs share (internal to lib/mcs_wire*.c).
 *
 * A writer appends little-endian fields to an mcs_buf; a reader takes them from (p, len). Both
 * keep the first error (sticky, like Embree's device error), so a codec writes its fields in a
 * straight line and checks once at the end; after an error every read returns 0 and every write
 * does nothing. Strings travel as u16 length + bytes (no NUL on the wire).
 */
#ifndef MCS_WIRE_IO_H
#define MCS_WIRE_IO_H

#include <stddef.h>
#include <stdint.h>

#include "mcs_wire.h"

struct mcs_wr {
    struct mcs_buf *b;
    mcs_result rc; /* first error, MCS_OK while none */
    char *err;     /* reason of the first error (may be NULL) */
};

struct mcs_rd {
    const uint8_t *p;
    size_t len, pos; /* bytes in p, bytes consumed */
    mcs_result rc;   /* first error, MCS_OK while none */
    char *err;       /* reason of the first error (may be NULL) */
    struct mcs_wire_pool *pool; /* reusable decode buffers (NULL: allocate per message) */
};

/** Record an error unless one is already recorded; returns the recorded one. */
mcs_result mcs_wr_fail(struct mcs_wr *w, mcs_result code, const char *what);
mcs_result mcs_rd_fail(struct mcs_rd *r, mcs_result code, const char *what);

void mcs_wr_u8(struct mcs_wr *w, uint8_t v);
void mcs_wr_u16(struct mcs_wr *w, uint16_t v);
void mcs_wr_u32(struct mcs_wr *w, uint32_t v);
void mcs_wr_u64(struct mcs_wr *w, uint64_t v);
void mcs_wr_f64(struct mcs_wr *w, double v);
void mcs_wr_bytes(struct mcs_wr *w, const void *p, size_t n);
/** u16 length + bytes of a NUL-terminated string of fewer than cap bytes. */
void mcs_wr_str(struct mcs_wr *w, const char *s, size_t cap, const char *what);
/** Reserve n bytes and return them for the caller to fill (NULL after an error). */
uint8_t *mcs_wr_space(struct mcs_wr *w, size_t n);

uint8_t mcs_rd_u8(struct mcs_rd *r, const char *what);
uint16_t mcs_rd_u16(struct mcs_rd *r, const char *what);
uint32_t mcs_rd_u32(struct mcs_rd *r, const char *what);
uint64_t mcs_rd_u64(struct mcs_rd *r, const char *what);
double mcs_rd_f64(struct mcs_rd *r, const char *what);
/** n bytes in place (NULL and TRUNCATED when fewer remain). */
const uint8_t *mcs_rd_bytes(struct mcs_rd *r, size_t n, const char *what);
/** A u8/u16 reserved field that must be zero (MALFORMED otherwise). */
void mcs_rd_zero8(struct mcs_rd *r, const char *what);
void mcs_rd_zero16(struct mcs_rd *r, const char *what);
/** A string into dst[cap]: OVERSIZE when its length ≥ cap, MALFORMED when it holds a NUL. */
void mcs_rd_str(struct mcs_rd *r, char *dst, size_t cap, const char *what);
/** MALFORMED unless every byte was consumed. */
void mcs_rd_end(struct mcs_rd *r);

/** Scene path nonempty, hash "xxh3:" + 16 lowercase hex, film size, maxdepth, scale in range
 * (the rules JOB_SUBMIT and WORK_LEASE share). */
bool mcs_wire_scene_ok(const char *path, const char *hash, uint32_t width, uint32_t height,
                       uint32_t maxdepth, double film_scale);

/** Codec of one message type (mcs_wire.c dispatches on the table of these). */
typedef void (*mcs_wire_enc_fn)(struct mcs_wr *w, const struct mcs_msg *m);
typedef void (*mcs_wire_dec_fn)(struct mcs_rd *r, struct mcs_msg *m);

/* Codecs in mcs_wire_msg.c (small messages) and mcs_wire_tile.c (leases and tile results). */
void mcs_enc_hello(struct mcs_wr *w, const struct mcs_msg *m);
void mcs_dec_hello(struct mcs_rd *r, struct mcs_msg *m);
void mcs_enc_welcome(struct mcs_wr *w, const struct mcs_msg *m);
void mcs_dec_welcome(struct mcs_rd *r, struct mcs_msg *m);
void mcs_enc_error(struct mcs_wr *w, const struct mcs_msg *m);
void mcs_dec_error(struct mcs_rd *r, struct mcs_msg *m);
void mcs_enc_ping(struct mcs_wr *w, const struct mcs_msg *m);
void mcs_dec_ping(struct mcs_rd *r, struct mcs_msg *m);
void mcs_enc_empty(struct mcs_wr *w, const struct mcs_msg *m);
void mcs_dec_empty(struct mcs_rd *r, struct mcs_msg *m);
void mcs_enc_job_submit(struct mcs_wr *w, const struct mcs_msg *m);
void mcs_dec_job_submit(struct mcs_rd *r, struct mcs_msg *m);
void mcs_enc_job_ref(struct mcs_wr *w, const struct mcs_msg *m);
void mcs_dec_job_ref(struct mcs_rd *r, struct mcs_msg *m);
void mcs_enc_job_info(struct mcs_wr *w, const struct mcs_msg *m);
void mcs_dec_job_info(struct mcs_rd *r, struct mcs_msg *m);
void mcs_enc_job_list(struct mcs_wr *w, const struct mcs_msg *m);
void mcs_dec_job_list(struct mcs_rd *r, struct mcs_msg *m);
void mcs_enc_job_list_reply(struct mcs_wr *w, const struct mcs_msg *m);
void mcs_dec_job_list_reply(struct mcs_rd *r, struct mcs_msg *m);
void mcs_enc_work_request(struct mcs_wr *w, const struct mcs_msg *m);
void mcs_dec_work_request(struct mcs_rd *r, struct mcs_msg *m);
void mcs_enc_work_none(struct mcs_wr *w, const struct mcs_msg *m);
void mcs_dec_work_none(struct mcs_rd *r, struct mcs_msg *m);
void mcs_enc_lease_renew(struct mcs_wr *w, const struct mcs_msg *m);
void mcs_dec_lease_renew(struct mcs_rd *r, struct mcs_msg *m);
void mcs_enc_lease_renewed(struct mcs_wr *w, const struct mcs_msg *m);
void mcs_dec_lease_renewed(struct mcs_rd *r, struct mcs_msg *m);
void mcs_enc_lease_release(struct mcs_wr *w, const struct mcs_msg *m);
void mcs_dec_lease_release(struct mcs_rd *r, struct mcs_msg *m);
void mcs_enc_tile_ack(struct mcs_wr *w, const struct mcs_msg *m);
void mcs_dec_tile_ack(struct mcs_rd *r, struct mcs_msg *m);
void mcs_enc_result_fetch(struct mcs_wr *w, const struct mcs_msg *m);
void mcs_dec_result_fetch(struct mcs_rd *r, struct mcs_msg *m);
void mcs_enc_result_data(struct mcs_wr *w, const struct mcs_msg *m);
void mcs_dec_result_data(struct mcs_rd *r, struct mcs_msg *m);
void mcs_enc_status(struct mcs_wr *w, const struct mcs_msg *m);
void mcs_dec_status(struct mcs_rd *r, struct mcs_msg *m);
void mcs_enc_json(struct mcs_wr *w, const struct mcs_msg *m);
void mcs_dec_json(struct mcs_rd *r, struct mcs_msg *m);
void mcs_enc_work_lease(struct mcs_wr *w, const struct mcs_msg *m);
void mcs_dec_work_lease(struct mcs_rd *r, struct mcs_msg *m);
void mcs_enc_tile_result(struct mcs_wr *w, const struct mcs_msg *m);
void mcs_dec_tile_result(struct mcs_rd *r, struct mcs_msg *m);

#endif
