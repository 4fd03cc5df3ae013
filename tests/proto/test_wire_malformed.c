/*
 * test_wire_malformed: every malformed input gets its typed error, never a crash or a success.
 * Header faults go through the framer (bad magic, version, flags, checksum, oversize length,
 * truncation at every offset); payload faults go straight to mcs_wire_decode with the bytes
 * patched at the offsets PROTOCOL.md gives (a patched payload needs no new checksum there).
 */
#include "mcs_test.h"
#include "wire_samples.h"

#define TILE_RECT_W_OFF 8        /* payload offset of a tile's w (WORK_LEASE, TILE_RESULT) */
#define TILE_RECT_H_OFF 12
#define HELLO_NODE_LEN_OFF 20    /* payload offset of HELLO's node length */
#define RESULT_LAYOUT_LEN_OFF 36 /* payload offset of TILE_RESULT's layout length */
#define BLOCK_NELEM_OFF 4        /* inside a numeric block header */
#define SUBMIT_NOPTIONS_FROM_END 4
#define RELEASE_LEASE_ID_OFF 8   /* payload offset of LEASE_RELEASE's lease id */

struct frame {
    uint8_t *p;
    size_t len;
    struct mcs_proto_header h;
};

static void make_frame(uint16_t type, struct frame *f)
{
    char err[MCS_ERR_LEN];
    struct mcs_buf b;
    mcs_buf_init(&b, SAMPLE_BUF_MAX);
    assert_int_equal(sample_frame(type, &b, err), MCS_OK);
    f->p = b.data;
    f->len = b.len;
    mcs_wire_header_load(f->p, &f->h);
}

static mcs_result scan(const struct frame *f)
{
    char err[MCS_ERR_LEN];
    struct mcs_proto_header h;
    size_t n;
    return mcs_wire_frame_scan(f->p, f->len, MCS_PROTO_MAX_PAYLOAD, &h, &n, err);
}

static mcs_result decode(const struct frame *f)
{
    char err[MCS_ERR_LEN];
    struct mcs_msg m;
    mcs_result rc = mcs_wire_decode(f->h.type, f->p + MCS_PROTO_HEADER_SIZE, f->h.payload_len,
                                    &m, err);
    if (rc == MCS_OK)
        mcs_msg_free(&m);
    else
        assert_true(err[0] != '\0'); /* every failure says why */
    return rc;
}

static uint8_t *payload(struct frame *f)
{
    return f->p + MCS_PROTO_HEADER_SIZE;
}

static void test_header_faults(void **state)
{
    (void)state;
    struct frame f;
    make_frame(MCS_MSG_PING, &f);
    char err[MCS_ERR_LEN];
    struct mcs_proto_header h;
    size_t n;
    f.p[1] ^= 1; /* a wrong second byte fails with two bytes in hand */
    assert_int_equal(mcs_wire_frame_scan(f.p, 2, MCS_PROTO_MAX_PAYLOAD, &h, &n, err),
                     MCS_ERR_PROTO_MAGIC);
    f.p[1] ^= 1;
    mcs_store_le16(f.p + MCS_PROTO_OFF_VERSION, MCS_PROTO_VERSION + 1);
    assert_int_equal(scan(&f), MCS_ERR_PROTO_VERSION);
    mcs_store_le16(f.p + MCS_PROTO_OFF_VERSION, MCS_PROTO_VERSION);
    mcs_store_le16(f.p + MCS_PROTO_OFF_FLAGS, 0x8000);
    assert_int_equal(scan(&f), MCS_ERR_PROTO_MALFORMED);
    mcs_store_le16(f.p + MCS_PROTO_OFF_FLAGS, 0);
    f.p[f.len - 1] ^= 0x40;
    assert_int_equal(scan(&f), MCS_ERR_PROTO_CHECKSUM);
    f.p[f.len - 1] ^= 0x40;
    assert_int_equal(scan(&f), MCS_OK);
    /* Oversize: refused from the header alone, before any payload byte arrives. */
    mcs_store_le32(f.p + MCS_PROTO_OFF_PAYLOAD_LEN, MCS_PROTO_MAX_PAYLOAD + 1);
    assert_int_equal(mcs_wire_frame_scan(f.p, MCS_PROTO_HEADER_SIZE, UINT32_MAX, &h, &n, err),
                     MCS_ERR_PROTO_OVERSIZE);
    mcs_store_le32(f.p + MCS_PROTO_OFF_PAYLOAD_LEN, 1000);
    assert_int_equal(mcs_wire_frame_scan(f.p, MCS_PROTO_HEADER_SIZE, 999, &h, &n, err),
                     MCS_ERR_PROTO_OVERSIZE);
    /* An empty payload with a nonzero checksum. */
    mcs_store_le32(f.p + MCS_PROTO_OFF_PAYLOAD_LEN, 0);
    assert_int_equal(scan(&f), MCS_ERR_PROTO_MALFORMED);
    free(f.p);
}

/* Every prefix of every frame is "need more"; every prefix of a payload fails to decode. */
static void test_truncation_everywhere(void **state)
{
    (void)state;
    char err[MCS_ERR_LEN];
    for (size_t t = 0; t < SAMPLE_NTYPES; t++) {
        struct frame f;
        make_frame(sample_types[t], &f);
        struct mcs_proto_header h;
        size_t n;
        for (size_t len = 0; len < f.len; len++) {
            assert_int_equal(mcs_wire_frame_scan(f.p, len, MCS_PROTO_MAX_PAYLOAD, &h, &n, err),
                             MCS_OK);
            assert_int_equal(n, 0);
        }
        /* A JSON reply is its whole payload, so its prefixes are JSON replies too. */
        bool prefix_free = f.h.type != MCS_MSG_HEALTH_REPLY && f.h.type != MCS_MSG_STATUS_REPLY;
        for (size_t len = 0; prefix_free && len < f.h.payload_len; len++) {
            struct mcs_msg m;
            mcs_result rc = mcs_wire_decode(f.h.type, payload(&f), len, &m, err);
            if (rc == MCS_OK)
                fail_msg("%s decoded from %zu of %u payload bytes", mcs_wire_type_name(f.h.type),
                         len, (unsigned)f.h.payload_len);
        }
        /* One byte too many is malformed (HEALTH has no payload at all, JSON takes it). */
        uint8_t *longer = malloc(f.h.payload_len + 1);
        memcpy(longer, payload(&f), f.h.payload_len);
        longer[f.h.payload_len] = 'x';
        struct mcs_msg m;
        mcs_result rc = mcs_wire_decode(f.h.type, longer, f.h.payload_len + 1, &m, err);
        if (prefix_free)
            assert_int_equal(rc, MCS_ERR_PROTO_MALFORMED);
        else
            mcs_msg_free(&m);
        free(longer);
        free(f.p);
    }
}

static void test_unknown_type(void **state)
{
    (void)state;
    struct frame f;
    make_frame(MCS_MSG_PING, &f);
    mcs_store_le16(f.p + MCS_PROTO_OFF_TYPE, 999);
    assert_int_equal(scan(&f), MCS_OK); /* framing is fine: the receiver answers ERROR */
    f.h.type = 999;
    assert_int_equal(decode(&f), MCS_ERR_PROTO_TYPE);
    free(f.p);
}

static void test_limits(void **state)
{
    (void)state;
    struct frame f;
    make_frame(MCS_MSG_HELLO, &f);
    mcs_store_le16(payload(&f) + HELLO_NODE_LEN_OFF, MCS_PROTO_NAME_MAX);
    assert_int_equal(decode(&f), MCS_ERR_PROTO_OVERSIZE);
    free(f.p);

    make_frame(MCS_MSG_JOB_LIST_REPLY, &f);
    mcs_store_le32(payload(&f), MCS_PROTO_MAX_JOBS_LIST + 1);
    assert_int_equal(decode(&f), MCS_ERR_PROTO_OVERSIZE);
    mcs_store_le32(payload(&f), MCS_PROTO_MAX_JOBS_LIST); /* more than the bytes can hold */
    assert_int_equal(decode(&f), MCS_ERR_PROTO_TRUNCATED);
    free(f.p);

    make_frame(MCS_MSG_WORK_REQUEST, &f);
    mcs_store_le32(payload(&f), MCS_PROTO_MAX_WANT + 1);
    assert_int_equal(decode(&f), MCS_ERR_PROTO_OVERSIZE);
    free(f.p);

    struct mcs_msg m;
    char err[MCS_ERR_LEN];
    struct mcs_buf b;
    mcs_buf_init(&b, SAMPLE_BUF_MAX);
    sample_msg(MCS_MSG_JOB_SUBMIT, &m);
    m.u.job_submit.noptions = 0;
    assert_int_equal(mcs_wire_encode(&b, 1, 0, &m, err), MCS_OK);
    f = (struct frame){b.data, b.len, {0}};
    mcs_wire_header_load(f.p, &f.h);
    mcs_store_le16(payload(&f) + f.h.payload_len - SUBMIT_NOPTIONS_FROM_END,
                   MCS_PROTO_MAX_OPTIONS + 1);
    assert_int_equal(decode(&f), MCS_ERR_PROTO_OVERSIZE);
    mcs_buf_fini(&b);

    for (int t = 0; t < 2; t++) { /* tile limits in both tile messages */
        make_frame(t ? MCS_MSG_TILE_RESULT : MCS_MSG_WORK_LEASE, &f);
        mcs_store_le32(payload(&f) + TILE_RECT_W_OFF, MCS_PROTO_MAX_TILE_SIDE + 1);
        assert_int_equal(decode(&f), MCS_ERR_PROTO_OVERSIZE);
        mcs_store_le32(payload(&f) + TILE_RECT_W_OFF, MCS_PROTO_MAX_TILE_SIDE);
        mcs_store_le32(payload(&f) + TILE_RECT_H_OFF, MCS_PROTO_MAX_TILE_SIDE);
        assert_int_equal(decode(&f), MCS_ERR_PROTO_OVERSIZE); /* w·h over the pixel limit */
        mcs_store_le32(payload(&f) + TILE_RECT_W_OFF, 0);
        assert_int_equal(decode(&f), MCS_ERR_PROTO_MALFORMED);
        free(f.p);
    }
}

/* A LEASE_RELEASE naming job or lease 0 names no lease: malformed, not a daemon lookup. */
static void test_release_of_no_lease(void **state)
{
    (void)state;
    struct frame f;
    make_frame(MCS_MSG_LEASE_RELEASE, &f);
    assert_int_equal(decode(&f), MCS_OK);
    mcs_store_le64(payload(&f) + RELEASE_LEASE_ID_OFF, 0);
    assert_int_equal(decode(&f), MCS_ERR_PROTO_MALFORMED);
    free(f.p);
    make_frame(MCS_MSG_LEASE_RELEASED, &f);
    mcs_store_le64(payload(&f), 0);
    assert_int_equal(decode(&f), MCS_ERR_PROTO_MALFORMED);
    free(f.p);
}

/* The head a daemon peeks at before the full decode: what the decode gives, and a short
 * payload is truncated. */
static void test_peek_tile_result(void **state)
{
    (void)state;
    char err[MCS_ERR_LEN];
    struct frame f;
    make_frame(MCS_MSG_TILE_RESULT, &f);
    struct mcs_msg m;
    assert_int_equal(mcs_wire_decode(f.h.type, payload(&f), f.h.payload_len, &m, err), MCS_OK);
    struct mcs_msg_tile_result head;
    memset(&head, 0, sizeof head);
    assert_int_equal(mcs_wire_peek_tile_result(payload(&f), f.h.payload_len, &head, err), MCS_OK);
    assert_memory_equal(&head.tile, &m.u.tile_result.tile, sizeof head.tile);
    assert_int_equal(head.job_id, m.u.tile_result.job_id);
    assert_int_equal(head.lease_id, m.u.tile_result.lease_id);
    assert_int_equal(head.iteration, m.u.tile_result.iteration);
    assert_int_equal(mcs_wire_peek_tile_result(payload(&f), RESULT_LAYOUT_LEN_OFF - 1, &head, err),
                     MCS_ERR_PROTO_TRUNCATED);
    mcs_msg_free(&m);
    free(f.p);
}

/* Find the numeric block header (codec, elem, 0, 0, nelem) in a payload; NULL when absent. */
static uint8_t *find_block(struct frame *f, uint8_t codec, uint8_t elem, uint32_t nelem)
{
    uint8_t want[8] = {codec, elem, 0, 0};
    mcs_store_le32(want + BLOCK_NELEM_OFF, nelem);
    for (size_t i = 0; i + sizeof(want) <= f->h.payload_len; i++)
        if (memcmp(payload(f) + i, want, sizeof(want)) == 0)
            return payload(f) + i;
    return NULL;
}

static void test_inconsistent_sizes(void **state)
{
    (void)state;
    struct frame f;
    /* A lease tile outside the film. */
    make_frame(MCS_MSG_WORK_LEASE, &f);
    mcs_store_le32(payload(&f), 640 - SAMPLE_TILE_W + 1);
    assert_int_equal(decode(&f), MCS_ERR_PROTO_MALFORMED);
    free(f.p);

    /* A count block whose element count is not the rectangle's; a zstd frame that is not. */
    make_frame(MCS_MSG_WORK_LEASE, &f);
    uint8_t *blk = find_block(&f, MCS_CODEC_SHUFFLE_ZSTD, sizeof(uint32_t), SAMPLE_PIXELS);
    assert_non_null(blk);
    mcs_store_le32(blk + BLOCK_NELEM_OFF, SAMPLE_PIXELS - 1);
    assert_int_equal(decode(&f), MCS_ERR_PROTO_MALFORMED);
    mcs_store_le32(blk + BLOCK_NELEM_OFF, SAMPLE_PIXELS);
    assert_int_equal(decode(&f), MCS_OK);
    blk[12] ^= 0xFF; /* the zstd magic number */
    assert_int_equal(decode(&f), MCS_ERR_PROTO_CODEC);
    blk[12] ^= 0xFF;
    blk[0] = 9; /* unknown codec */
    assert_int_equal(decode(&f), MCS_ERR_PROTO_MALFORMED);
    free(f.p);

    /* A tile result: counts for fewer pixels than the tile, then a layout that breaks a rule. */
    make_frame(MCS_MSG_TILE_RESULT, &f);
    uint16_t llen = mcs_load_le16(payload(&f) + RESULT_LAYOUT_LEN_OFF);
    size_t counts_at = RESULT_LAYOUT_LEN_OFF + sizeof(uint16_t) + llen + sizeof(uint32_t)
                       + MCS_REJECT_COUNT * sizeof(uint64_t);
    assert_int_equal(mcs_load_le32(payload(&f) + counts_at + BLOCK_NELEM_OFF), SAMPLE_RESULT_W
                     * SAMPLE_RESULT_H);
    mcs_store_le32(payload(&f) + counts_at + BLOCK_NELEM_OFF, SAMPLE_RESULT_W);
    assert_int_equal(decode(&f), MCS_ERR_PROTO_MALFORMED);
    mcs_store_le32(payload(&f) + counts_at + BLOCK_NELEM_OFF, SAMPLE_RESULT_W * SAMPLE_RESULT_H);
    size_t lambda0 = RESULT_LAYOUT_LEN_OFF + sizeof(uint16_t) + sizeof(uint32_t);
    payload(&f)[lambda0 + 7] ^= 0x80; /* λ0 = -1 */
    assert_int_equal(decode(&f), MCS_ERR_PROTO_MALFORMED);
    free(f.p);
}

/* NaN in a plane is well-formed: the validating merge, not the codec, rejects it. */
static void test_nan_is_not_the_codecs_concern(void **state)
{
    (void)state;
    struct mcs_msg m, d;
    char err[MCS_ERR_LEN];
    sample_msg(MCS_MSG_TILE_RESULT, &m);
    m.u.tile_result.stats.acc[0] = NAN;
    struct mcs_buf b;
    mcs_buf_init(&b, SAMPLE_BUF_MAX);
    assert_int_equal(mcs_wire_encode(&b, 1, 0, &m, err), MCS_OK);
    assert_int_equal(mcs_wire_decode(MCS_MSG_TILE_RESULT, b.data + MCS_PROTO_HEADER_SIZE,
                                     b.len - MCS_PROTO_HEADER_SIZE, &d, err),
                     MCS_OK);
    assert_true(isnan(d.u.tile_result.stats.acc[0]));
    mcs_msg_free(&d);
    sample_free(&m);
    mcs_buf_fini(&b);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_header_faults),
        cmocka_unit_test(test_truncation_everywhere),
        cmocka_unit_test(test_unknown_type),
        cmocka_unit_test(test_limits),
        cmocka_unit_test(test_release_of_no_lease),
        cmocka_unit_test(test_peek_tile_result),
        cmocka_unit_test(test_inconsistent_sizes),
        cmocka_unit_test(test_nan_is_not_the_codecs_concern),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
