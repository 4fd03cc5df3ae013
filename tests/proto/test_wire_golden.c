/*
 * test_wire_golden: the committed frames in tests/proto/golden/ are the wire format of MCSP v1.
 * Each sample message (wire_samples.h) must encode to its golden file byte for byte, and each
 * golden file must pass the framer and decode into a message that re-encodes to the same bytes.
 *
 * Also the generator: `test_wire_golden --write DIR` writes every golden file into DIR (how the
 * committed ones were made); the last test runs that writer into a temporary directory.
 */
#include "mcs_test.h"
#include "wire_samples.h"

#define NAME_MAX_LEN 64
#define PATH_LEN 4096
#define DIR_LEN 3072 /* a directory, so that dir + "/" + name fits PATH_LEN */
#define GOLDEN_DIR "tests/proto/golden"
#define GOLDEN_MAX_BYTES (1u << 20)

/* Write every sample frame into dir; 0 on success. */
static int write_goldens(const char *dir)
{
    for (size_t i = 0; i < SAMPLE_NTYPES; i++) {
        char name[NAME_MAX_LEN], path[PATH_LEN], err[MCS_ERR_LEN];
        struct mcs_buf b;
        mcs_buf_init(&b, SAMPLE_BUF_MAX);
        sample_golden_name(sample_types[i], name, sizeof(name));
        snprintf(path, sizeof(path), "%.3000s/%s", dir, name);
        FILE *f = NULL;
        int ok = sample_frame(sample_types[i], &b, err) == MCS_OK && (f = fopen(path, "wb"))
                 && fwrite(b.data, 1, b.len, f) == b.len;
        if (f && fclose(f) != 0)
            ok = 0;
        mcs_buf_fini(&b);
        if (!ok) {
            fprintf(stderr, "test_wire_golden: cannot write %s\n", path);
            return 1;
        }
    }
    return 0;
}

/* The bytes of a file; *len its size. Fails the test when it cannot be read. */
static uint8_t *read_bytes(const char *path, size_t *len)
{
    FILE *f = fopen(path, "rb");
    if (!f)
        fail_msg("cannot open %s", path);
    uint8_t *p = malloc(GOLDEN_MAX_BYTES);
    assert_non_null(p);
    *len = fread(p, 1, GOLDEN_MAX_BYTES, f);
    fclose(f);
    return p;
}

static void check_golden_in(const char *dir, uint16_t type)
{
    char name[NAME_MAX_LEN], path[PATH_LEN], err[MCS_ERR_LEN];
    sample_golden_name(type, name, sizeof(name));
    snprintf(path, sizeof(path), "%.3000s/%s", dir, name);
    size_t len;
    uint8_t *golden = read_bytes(path, &len);

    /* The sample encodes to the golden bytes. */
    struct mcs_buf b;
    mcs_buf_init(&b, SAMPLE_BUF_MAX);
    assert_int_equal(sample_frame(type, &b, err), MCS_OK);
    if (b.len != len || memcmp(b.data, golden, len) != 0)
        fail_msg("%s: encoding differs from the golden file (%zu vs %zu bytes)", name, b.len, len);

    /* The golden bytes frame, decode and re-encode to themselves. */
    struct mcs_proto_header h;
    size_t frame_len;
    assert_int_equal(mcs_wire_frame_scan(golden, len, MCS_PROTO_MAX_PAYLOAD, &h, &frame_len, err),
                     MCS_OK);
    assert_int_equal(frame_len, len);
    assert_int_equal(h.type, type);
    struct mcs_msg m;
    if (mcs_wire_decode(h.type, golden + MCS_PROTO_HEADER_SIZE, h.payload_len, &m, err) != MCS_OK)
        fail_msg("%s: %s", name, err);
    b.len = 0;
    assert_int_equal(mcs_wire_encode(&b, h.request_id, h.status, &m, err), MCS_OK);
    assert_int_equal(b.len, len);
    assert_memory_equal(b.data, golden, len);
    mcs_msg_free(&m);
    mcs_buf_fini(&b);
    free(golden);
}

static void test_golden_frames(void **state)
{
    (void)state;
    char dir[DIR_LEN];
    snprintf(dir, sizeof(dir), "%.3000s/%s", mcs_test_source_dir(), GOLDEN_DIR);
    for (size_t i = 0; i < SAMPLE_NTYPES; i++)
        check_golden_in(dir, sample_types[i]);
}

/* The generator reproduces the committed files. */
static void test_generator(void **state)
{
    (void)state;
    assert_int_equal(write_goldens(mcs_test_tmpdir()), 0);
    char src[DIR_LEN];
    snprintf(src, sizeof(src), "%.3000s/%s", mcs_test_source_dir(), GOLDEN_DIR);
    for (size_t i = 0; i < SAMPLE_NTYPES; i++) {
        char name[NAME_MAX_LEN], path[PATH_LEN];
        sample_golden_name(sample_types[i], name, sizeof(name));
        size_t la, lb;
        snprintf(path, sizeof(path), "%.3000s/%s", src, name);
        uint8_t *a = read_bytes(path, &la);
        uint8_t *b = read_bytes(mcs_test_tmp_path(name), &lb);
        assert_int_equal(la, lb);
        assert_memory_equal(a, b, la);
        free(a);
        free(b);
    }
}

static int setup(void **state)
{
    (void)state;
    return mcs_test_tmpdir_create("wire_golden");
}

static int teardown(void **state)
{
    (void)state;
    return mcs_test_tmpdir_remove();
}

int main(int argc, char **argv)
{
    if (argc == 3 && strcmp(argv[1], "--write") == 0)
        return write_goldens(argv[2]);
    if (argc != 1) {
        fprintf(stderr, "usage: %s [--write DIR]\n", argv[0]);
        return 2;
    }
    mcs_test_source_dir(); /* skips (exit 77) before cmocka starts when unset */
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_golden_frames),
        cmocka_unit_test(test_generator),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
