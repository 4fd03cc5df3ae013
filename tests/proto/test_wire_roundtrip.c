/*
 * test_wire_roundtrip: every MCSP message survives encode -> framer -> decode with its fields
 * intact; tile results decode into accumulators equal bit for bit to the ones sent; the block
 * codec picks uniform and shuffle+zstd where they pay; the framer works on a stream fed byte
 * by byte and on frames back to back; encoders refuse what decoders would refuse; a pooled
 * decode reuses one tile's accumulators for the next and still returns exactly what was sent.
 */
#include "mcs_test.h"
#include "wire_samples.h"

#define BIG_TILE 64
#define BIG_PIXELS (BIG_TILE * BIG_TILE)
#define SMALL_CAP 64

/* Encode m, frame it, decode it into *out. */
static void roundtrip(const struct mcs_msg *m, struct mcs_buf *b, struct mcs_msg *out)
{
    char err[MCS_ERR_LEN];
    b->len = 0;
    if (mcs_wire_encode(b, 77, 0, m, err) != MCS_OK)
        fail_msg("encode %s: %s", mcs_wire_type_name(m->type), err);
    struct mcs_proto_header h;
    size_t n;
    assert_int_equal(mcs_wire_frame_scan(b->data, b->len, MCS_PROTO_MAX_PAYLOAD, &h, &n, err),
                     MCS_OK);
    assert_int_equal(n, b->len);
    assert_int_equal(h.request_id, 77);
    assert_int_equal(h.type, m->type);
    if (mcs_wire_decode(h.type, b->data + MCS_PROTO_HEADER_SIZE, h.payload_len, out, err)
        != MCS_OK)
        fail_msg("decode %s: %s", mcs_wire_type_name(m->type), err);
}

static void assert_stats_equal(const struct mcs_stats *a, const struct mcs_stats *b)
{
    assert_true(mcs_layout_equal(&a->layout, &b->layout));
    assert_int_equal(a->width, b->width);
    assert_int_equal(a->height, b->height);
    size_t n = (size_t)a->width * a->height;
    assert_memory_equal(a->count, b->count, n * sizeof(*a->count));
    assert_memory_equal(a->acc, b->acc, n * a->layout.nplanes * sizeof(*a->acc));
    assert_memory_equal(a->rejected, b->rejected, sizeof(a->rejected));
}

/* Field-by-field comparison of the members that own or borrow memory; memcmp of the rest. */
static void assert_msg_equal(const struct mcs_msg *a, const struct mcs_msg *b)
{
    assert_int_equal(a->type, b->type);
    switch (a->type) {
    case MCS_MSG_JOB_LIST_REPLY:
        assert_int_equal(a->u.job_list_reply.njobs, b->u.job_list_reply.njobs);
        assert_memory_equal(a->u.job_list_reply.jobs, b->u.job_list_reply.jobs,
                            a->u.job_list_reply.njobs * sizeof(struct mcs_msg_job_info));
        break;
    case MCS_MSG_WORK_LEASE: {
        const struct mcs_msg_work_lease *x = &a->u.work_lease, *y = &b->u.work_lease;
        size_t n = (size_t)x->tile.w * x->tile.h;
        assert_memory_equal(x->first, y->first, n * sizeof(*x->first));
        assert_memory_equal(x->count, y->count, n * sizeof(*x->count));
        assert_true(mcs_layout_equal(&x->layout, &y->layout));
        assert_string_equal(x->layout.name, y->layout.name);
        assert_string_equal(x->scene_path, y->scene_path);
        assert_string_equal(x->scene_hash, y->scene_hash);
        assert_int_equal(x->seed, y->seed);
        assert_true(x->film_scale == y->film_scale);
        assert_memory_equal(&x->tile, &y->tile, sizeof(x->tile));
        assert_int_equal(x->iteration, y->iteration);
        assert_int_equal(x->deadline_ms, y->deadline_ms);
        break;
    }
    case MCS_MSG_TILE_RESULT:
        assert_stats_equal(&a->u.tile_result.stats, &b->u.tile_result.stats);
        assert_memory_equal(&a->u.tile_result.tile, &b->u.tile_result.tile,
                            sizeof(struct mcs_msg_rect));
        assert_int_equal(a->u.tile_result.lease_id, b->u.tile_result.lease_id);
        break;
    case MCS_MSG_RESULT_DATA:
        assert_int_equal(a->u.result_data.len, b->u.result_data.len);
        assert_memory_equal(a->u.result_data.data, b->u.result_data.data, a->u.result_data.len);
        assert_int_equal(a->u.result_data.total, b->u.result_data.total);
        break;
    case MCS_MSG_HEALTH_REPLY:
    case MCS_MSG_STATUS_REPLY:
        assert_int_equal(a->u.json.len, b->u.json.len);
        assert_memory_equal(a->u.json.json, b->u.json.json, a->u.json.len);
        break;
    default: /* plain values: the samples were zeroed, so padding compares equal too */
        assert_memory_equal(&a->u, &b->u, sizeof(a->u));
    }
}

static void test_every_message(void **state)
{
    (void)state;
    struct mcs_buf b;
    mcs_buf_init(&b, SAMPLE_BUF_MAX);
    static struct mcs_msg m, d;
    for (size_t i = 0; i < SAMPLE_NTYPES; i++) {
        sample_msg(sample_types[i], &m);
        roundtrip(&m, &b, &d);
        assert_msg_equal(&m, &d);
        mcs_msg_free(&d);
        sample_free(&m);
    }
    mcs_buf_fini(&b);
}

/* Every type number of mcs_proto.h has a codec, and nothing else does. */
static void test_type_table(void **state)
{
    (void)state;
    size_t known = 0;
    for (uint32_t t = 0; t <= UINT16_MAX; t++)
        known += mcs_wire_type_known((uint16_t)t);
    assert_int_equal(known, SAMPLE_NTYPES);
    assert_string_equal(mcs_wire_type_name(MCS_MSG_TILE_RESULT), "TILE_RESULT");
    assert_string_equal(mcs_wire_type_name(999), "UNKNOWN");
}

/* A 64² lease with smooth counts compresses; uniform blocks shrink to one element. */
static void test_block_codecs(void **state)
{
    (void)state;
    static uint32_t first[BIG_PIXELS], count[BIG_PIXELS];
    struct mcs_msg m, d;
    sample_msg(MCS_MSG_WORK_LEASE, &m);
    m.u.work_lease.tile = (struct mcs_msg_rect){0, 0, BIG_TILE, BIG_TILE};
    m.u.work_lease.first = first;
    m.u.work_lease.count = count;
    for (uint32_t i = 0; i < BIG_PIXELS; i++) {
        first[i] = 32;
        count[i] = 32;
    }
    struct mcs_buf b;
    mcs_buf_init(&b, SAMPLE_BUF_MAX);
    roundtrip(&m, &b, &d);
    size_t uniform_len = b.len;
    assert_true(uniform_len < 512); /* both blocks are one element each */
    assert_memory_equal(d.u.work_lease.count, count, sizeof(count));
    mcs_msg_free(&d);
    for (uint32_t i = 0; i < BIG_PIXELS; i++)
        count[i] = 16 + (i * 7) % 48; /* budgets vary pixel by pixel */
    roundtrip(&m, &b, &d);
    assert_true(b.len < uniform_len + BIG_PIXELS * sizeof(uint32_t) / 2);
    assert_memory_equal(d.u.work_lease.count, count, sizeof(count));
    mcs_msg_free(&d);
    mcs_buf_fini(&b);
}

/* A real 64² tile result round-trips bit for bit, compressed and with raw_blocks. */
static void test_big_tile_result(void **state)
{
    (void)state;
    struct mcs_layout layout;
    assert_int_equal(mcs_layout_from_name("mt5", &layout), MCS_OK);
    struct mcs_msg m = {.type = MCS_MSG_TILE_RESULT}, d;
    m.u.tile_result.tile = (struct mcs_msg_rect){0, 0, BIG_TILE, BIG_TILE};
    assert_int_equal(mcs_stats_init(&m.u.tile_result.stats, &layout, BIG_TILE, BIG_TILE), MCS_OK);
    struct mcs_test_rng rng = {SAMPLE_RNG_SEED};
    for (uint32_t y = 0; y < BIG_TILE; y++)
        for (uint32_t x = 0; x < BIG_TILE; x++)
            for (int k = 0; k < 4; k++) {
                struct mcs_sample s = {{mcs_test_rng_uniform(&rng), mcs_test_rng_uniform(&rng),
                                        mcs_test_rng_uniform(&rng)},
                                       mcs_test_rng_uniform(&rng), mcs_test_rng_uniform(&rng),
                                       {0.5f, 0.5f, 0.5f}, {0, 0, 1}, 1.0f};
                mcs_stats_add(&m.u.tile_result.stats, x, y, &s);
            }
    struct mcs_buf b;
    mcs_buf_init(&b, SAMPLE_BUF_MAX);
    roundtrip(&m, &b, &d);
    assert_stats_equal(&m.u.tile_result.stats, &d.u.tile_result.stats);
    mcs_msg_free(&d);
    size_t compressed_len = b.len;
    /* raw_blocks: the same statistics, the accumulator block at its raw size (the counts,
     * 4 everywhere, stay one uniform element). */
    m.u.tile_result.raw_blocks = true;
    roundtrip(&m, &b, &d);
    assert_stats_equal(&m.u.tile_result.stats, &d.u.tile_result.stats);
    mcs_msg_free(&d);
    size_t raw_payload = (size_t)BIG_PIXELS * layout.nplanes * sizeof(double);
    assert_true(compressed_len < raw_payload);
    assert_true(b.len > raw_payload && b.len < raw_payload + 512);
    mcs_stats_fini(&m.u.tile_result.stats);
    mcs_buf_fini(&b);
}

/* A w×h tile result of layout `name` with `spp` random samples per pixel (seeded). */
static void random_tile(struct mcs_msg *m, const char *name, uint32_t w, uint32_t h, int spp,
                        uint64_t seed)
{
    struct mcs_layout layout;
    assert_int_equal(mcs_layout_from_name(name, &layout), MCS_OK);
    memset(m, 0, sizeof(*m));
    m->type = MCS_MSG_TILE_RESULT;
    m->u.tile_result.tile = (struct mcs_msg_rect){0, 0, w, h};
    assert_int_equal(mcs_stats_init(&m->u.tile_result.stats, &layout, w, h), MCS_OK);
    struct mcs_test_rng rng = {seed};
    for (uint32_t y = 0; y < h; y++)
        for (uint32_t x = 0; x < w; x++)
            for (int k = 0; k < spp; k++) {
                struct mcs_sample s = {{mcs_test_rng_uniform(&rng), mcs_test_rng_uniform(&rng),
                                        mcs_test_rng_uniform(&rng)},
                                       mcs_test_rng_uniform(&rng), mcs_test_rng_uniform(&rng),
                                       {0.5f, 0.5f, 0.5f}, {0, 0, 1}, 1.0f};
                mcs_stats_add(&m->u.tile_result.stats, x, y, &s);
            }
}

/* Decode frame b, less its last `cut` payload bytes, with pool into *out. */
static mcs_result decode_pooled(const struct mcs_buf *b, size_t cut, struct mcs_wire_pool *pool,
                                struct mcs_msg *out)
{
    char err[MCS_ERR_LEN];
    struct mcs_proto_header h;
    size_t n;
    assert_int_equal(mcs_wire_frame_scan(b->data, b->len, MCS_PROTO_MAX_PAYLOAD, &h, &n, err),
                     MCS_OK);
    return mcs_wire_decode_pooled(h.type, b->data + MCS_PROTO_HEADER_SIZE, h.payload_len - cut,
                                  out, pool, err);
}

/*
 * Pooled decode: the second tile of the same layout and size lands in the first one's
 * accumulators (same memory, nothing cleared) and still equals what was sent bit for bit, so
 * every count, record and counter is overwritten; a uniform (one element) block, another
 * layout or size and a truncated frame in between change nothing of that.
 */
static void test_pooled_tile_results(void **state)
{
    (void)state;
    enum { A, B, FLAT, OTHER, NTILES };
    struct mcs_msg t[NTILES], d;
    random_tile(&t[A], "mt5", BIG_TILE, BIG_TILE, 4, SAMPLE_RNG_SEED);
    random_tile(&t[B], "mt5", BIG_TILE, BIG_TILE, 3, SAMPLE_RNG_SEED + 1);
    random_tile(&t[FLAT], "mt5", BIG_TILE, BIG_TILE, 0, SAMPLE_RNG_SEED); /* uniform blocks */
    random_tile(&t[OTHER], "mcl", BIG_TILE / 2, BIG_TILE, 2, SAMPLE_RNG_SEED + 2);
    t[FLAT].u.tile_result.stats.rejected[0] = 7;
    struct mcs_buf b[NTILES];
    char err[MCS_ERR_LEN];
    for (int i = 0; i < NTILES; i++) {
        mcs_buf_init(&b[i], SAMPLE_BUF_MAX);
        assert_int_equal(mcs_wire_encode(&b[i], 1, 0, &t[i], err), MCS_OK);
    }
    struct mcs_wire_pool pool = {0};
    static const int order[] = {A, B, FLAT, A, OTHER, B, -B, A};
    const double *first_acc = NULL;
    for (size_t k = 0; k < sizeof(order) / sizeof(order[0]); k++) {
        int i = order[k] < 0 ? -order[k] : order[k];
        if (order[k] < 0) { /* truncated: refused, and the pool stays usable */
            assert_int_not_equal(decode_pooled(&b[i], 1, &pool, &d), MCS_OK);
            continue;
        }
        assert_int_equal(decode_pooled(&b[i], 0, &pool, &d), MCS_OK);
        assert_stats_equal(&t[i].u.tile_result.stats, &d.u.tile_result.stats);
        if (k == 0)
            first_acc = d.u.tile_result.stats.acc; /* kept by the pool, never freed, below */
        if (k == 1)
            assert_ptr_equal(d.u.tile_result.stats.acc, first_acc); /* reused, not cleared */
        mcs_msg_recycle(&d, &pool);
        assert_null(d.u.tile_result.stats.acc);
        if (k == 0)
            assert_ptr_equal(pool.stats.acc, first_acc);
    }
    mcs_wire_pool_fini(&pool);
    mcs_wire_pool_fini(&pool); /* twice is harmless */
    for (int i = 0; i < NTILES; i++) {
        mcs_buf_fini(&b[i]);
        mcs_stats_fini(&t[i].u.tile_result.stats);
    }
}

/* Fed one byte at a time, the framer says "need more" until the frame is whole. */
static void test_framer_stream(void **state)
{
    (void)state;
    char err[MCS_ERR_LEN];
    struct mcs_buf b;
    mcs_buf_init(&b, SAMPLE_BUF_MAX);
    assert_int_equal(sample_frame(MCS_MSG_JOB_SUBMIT, &b, err), MCS_OK);
    size_t one = b.len;
    assert_int_equal(sample_frame(MCS_MSG_PING, &b, err), MCS_OK);
    struct mcs_proto_header h;
    size_t n;
    for (size_t len = 0; len < one; len++) {
        assert_int_equal(mcs_wire_frame_scan(b.data, len, MCS_PROTO_MAX_PAYLOAD, &h, &n, err),
                         MCS_OK);
        assert_int_equal(n, 0);
    }
    assert_int_equal(mcs_wire_frame_scan(b.data, b.len, MCS_PROTO_MAX_PAYLOAD, &h, &n, err),
                     MCS_OK);
    assert_int_equal(n, one);
    mcs_buf_consume(&b, n);
    assert_int_equal(mcs_wire_frame_scan(b.data, b.len, MCS_PROTO_MAX_PAYLOAD, &h, &n, err),
                     MCS_OK);
    assert_int_equal(n, b.len);
    assert_int_equal(h.type, MCS_MSG_PING);
    mcs_buf_fini(&b);
}

/* Encoders refuse out-of-range values and a full buffer, leaving the buffer as it was. */
static void test_encoder_checks(void **state)
{
    (void)state;
    char err[MCS_ERR_LEN];
    struct mcs_buf b;
    mcs_buf_init(&b, SMALL_CAP);
    struct mcs_msg m;
    sample_msg(MCS_MSG_JOB_SUBMIT, &m);
    assert_int_equal(mcs_wire_encode(&b, 1, 0, &m, err), MCS_ERR_TOO_BIG);
    assert_int_equal(b.len, 0);
    mcs_buf_fini(&b);

    mcs_buf_init(&b, SAMPLE_BUF_MAX);
    m.u.job_submit.noptions = MCS_PROTO_MAX_OPTIONS + 1;
    assert_int_equal(mcs_wire_encode(&b, 1, 0, &m, err), MCS_ERR_PROTO_OVERSIZE);
    sample_msg(MCS_MSG_JOB_SUBMIT, &m);
    snprintf(m.u.job_submit.scene_hash, sizeof(m.u.job_submit.scene_hash), "md5:00");
    assert_int_equal(mcs_wire_encode(&b, 1, 0, &m, err), MCS_ERR_INVALID_ARGUMENT);
    sample_msg(MCS_MSG_WORK_LEASE, &m);
    m.u.work_lease.tile.x = m.u.work_lease.width; /* outside the film */
    assert_int_equal(mcs_wire_encode(&b, 1, 0, &m, err), MCS_ERR_INVALID_ARGUMENT);
    sample_msg(MCS_MSG_WORK_LEASE, &m);
    sample_first[0] = UINT32_MAX; /* first + count overflows */
    assert_int_equal(mcs_wire_encode(&b, 1, 0, &m, err), MCS_ERR_INVALID_ARGUMENT);
    sample_msg(MCS_MSG_TILE_RESULT, &m);
    m.u.tile_result.stats.count[0] = (uint64_t)UINT32_MAX + 1;
    assert_int_equal(mcs_wire_encode(&b, 1, 0, &m, err), MCS_ERR_PROTO_OVERSIZE);
    sample_free(&m);
    assert_int_equal(b.len, 0);
    mcs_buf_fini(&b);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_every_message),  cmocka_unit_test(test_type_table),
        cmocka_unit_test(test_block_codecs),   cmocka_unit_test(test_big_tile_result),
        cmocka_unit_test(test_framer_stream),  cmocka_unit_test(test_encoder_checks),
        cmocka_unit_test(test_pooled_tile_results),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
