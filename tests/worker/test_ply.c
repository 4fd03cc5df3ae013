/*
 * test_ply: the binary little-endian PLY reader on hand-built files.
 *
 * Each file is assembled byte by byte (header text + explicit little-endian body), so the tests
 * pin exactly what is read: positions only, normals and uvs under their several names, quads
 * split into triangles, properties and elements skipped by size, CRLF headers; and what is
 * refused: ASCII and big-endian files, indices out of range, non-finite values, and the file
 * truncated at every byte offset (each copy is an exact-size heap block, so ASan sees any
 * overread).
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "mcs_test.h"
#include "ply.h"

#define PB_CAP 8192 /* bytes: every test file is far smaller */
#define PB_TOL 1e-6

struct pb {
    uint8_t data[PB_CAP];
    size_t len;
};

static void pb_bytes(struct pb *b, const void *p, size_t n)
{
    assert_true(b->len + n <= PB_CAP);
    memcpy(b->data + b->len, p, n);
    b->len += n;
}

static void pb_str(struct pb *b, const char *s)
{
    pb_bytes(b, s, strlen(s));
}

static void pb_u32(struct pb *b, uint32_t v)
{
    uint8_t le[4] = {(uint8_t)v, (uint8_t)(v >> 8), (uint8_t)(v >> 16), (uint8_t)(v >> 24)};
    pb_bytes(b, le, sizeof(le));
}

static void pb_u8(struct pb *b, uint8_t v)
{
    pb_bytes(b, &v, 1);
}

static void pb_f32(struct pb *b, float f)
{
    uint32_t u;
    memcpy(&u, &f, sizeof(u));
    pb_u32(b, u);
}

static void pb_f64(struct pb *b, double d)
{
    uint64_t u;
    memcpy(&u, &d, sizeof(u));
    pb_u32(b, (uint32_t)u);
    pb_u32(b, (uint32_t)(u >> 32));
}

/* A face "list uchar int": count then indices. */
static void pb_face(struct pb *b, int n, const int *idx)
{
    pb_u8(b, (uint8_t)n);
    for (int i = 0; i < n; i++)
        pb_u32(b, (uint32_t)idx[i]);
}

static const char *pb_head = "ply\nformat binary_little_endian 1.0\n";

/* The unit square as 4 vertices (x y z floats), faces given by the caller. */
static void pb_square_xyz(struct pb *b)
{
    static const float sq[4][3] = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}};
    for (int i = 0; i < 4; i++)
        for (int k = 0; k < 3; k++)
            pb_f32(b, sq[i][k]);
}

static mcs_result pb_read(const struct pb *b, size_t len, struct ply_mesh *m, char *err)
{
    /* An exact-size heap copy: reading one byte past it is an ASan error */
    uint8_t *copy = malloc(len ? len : 1);
    assert_non_null(copy);
    memcpy(copy, b->data, len);
    mcs_result r = ply_read_memory(copy, len, "test.ply", m, err, MCS_ERR_LEN);
    free(copy);
    return r;
}

static void test_positions_and_quads(void **state)
{
    (void)state;
    struct pb b = {.len = 0};
    pb_str(&b, pb_head);
    pb_str(&b, "comment made by hand\nelement vertex 4\nproperty float x\nproperty float y\n"
               "property float z\nelement face 2\nproperty list uchar int vertex_indices\n"
               "end_header\n");
    pb_square_xyz(&b);
    pb_face(&b, 3, (int[]){0, 1, 2});
    pb_face(&b, 4, (int[]){0, 1, 2, 3});
    struct ply_mesh m;
    char err[MCS_ERR_LEN] = "";
    assert_int_equal(pb_read(&b, b.len, &m, err), MCS_OK);
    assert_int_equal(m.num_vertices, 4);
    assert_int_equal(m.num_triangles, 3);
    assert_null(m.normals);
    assert_null(m.uvs);
    static const uint32_t want[9] = {0, 1, 2, 0, 1, 2, 0, 2, 3};
    assert_memory_equal(m.indices, want, sizeof(want));
    assert_float_equal(m.positions[2].y, 1.0f, PB_TOL);
    assert_float_equal(m.positions[4].x, 0.0f, 0.0); /* zeroed pad element */
    ply_mesh_fini(&m);
    assert_null(m.positions);
}

/* Normals and uvs under each accepted spelling; x y z as double; other properties between. */
static void test_normals_uvs_spellings(void **state)
{
    (void)state;
    static const char *uv_names[][2] = {
        {"u", "v"}, {"s", "t"}, {"texture_u", "texture_v"}, {"texture_s", "texture_t"}};
    for (size_t k = 0; k < sizeof(uv_names) / sizeof(uv_names[0]); k++) {
        struct pb b = {.len = 0};
        char hdr[512];
        snprintf(hdr, sizeof(hdr),
                 "element vertex 3\nproperty double x\nproperty double y\nproperty float "
                 "confidence\nproperty double z\nproperty float nx\nproperty float ny\n"
                 "property float nz\nproperty float %s\nproperty float %s\n"
                 "element face 1\nproperty list uint uint vertex_indices\nend_header\n",
                 uv_names[k][0], uv_names[k][1]);
        pb_str(&b, pb_head);
        pb_str(&b, hdr);
        for (int i = 0; i < 3; i++) {
            pb_f64(&b, i);             /* x */
            pb_f64(&b, 2 * i);         /* y */
            pb_f32(&b, 0.5f);          /* confidence: skipped */
            pb_f64(&b, -i);            /* z */
            pb_f32(&b, 0);             /* nx */
            pb_f32(&b, 0);             /* ny */
            pb_f32(&b, 1);             /* nz */
            pb_f32(&b, 0.25f * i);     /* u */
            pb_f32(&b, 1 - 0.25f * i); /* v */
        }
        pb_u32(&b, 3);
        for (uint32_t i = 0; i < 3; i++)
            pb_u32(&b, 2 - i);
        struct ply_mesh m;
        char err[MCS_ERR_LEN] = "";
        assert_int_equal(pb_read(&b, b.len, &m, err), MCS_OK);
        assert_non_null(m.normals);
        assert_non_null(m.uvs);
        assert_float_equal(m.positions[2].y, 4.0f, PB_TOL);
        assert_float_equal(m.positions[2].z, -2.0f, PB_TOL);
        assert_float_equal(m.normals[1].z, 1.0f, PB_TOL);
        assert_float_equal(m.uvs[2].x, 0.5f, PB_TOL);
        assert_float_equal(m.uvs[2].y, 0.5f, PB_TOL);
        assert_int_equal(m.indices[0], 2);
        ply_mesh_fini(&m);
    }
}

/* The richest file: CRLF header, skipped vertex/face properties, extra elements with lists. */
static void pb_rich(struct pb *b)
{
    pb_str(b, "ply\r\nformat binary_little_endian 1.0\r\nobj_info x\r\n"
              "element vertex 4\r\nproperty float x\r\nproperty uchar red\r\nproperty float y\r\n"
              "property float z\r\nproperty float u\r\nproperty float v\r\n"
              "element edge 2\r\nproperty int vertex1\r\nproperty int vertex2\r\n"
              "element face 2\r\nproperty uchar flags\r\n"
              "property list uchar int vertex_indices\r\nproperty list uchar float texcoord\r\n"
              "element material 1\r\nproperty list ushort uchar name\r\nend_header\r\n");
    static const float sq[4][3] = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}};
    for (int i = 0; i < 4; i++) {
        pb_f32(b, sq[i][0]);
        pb_u8(b, 200);
        pb_f32(b, sq[i][1]);
        pb_f32(b, sq[i][2]);
        pb_f32(b, sq[i][0]);
        pb_f32(b, sq[i][1]);
    }
    for (int i = 0; i < 4; i++)
        pb_u32(b, (uint32_t)i);
    for (int f = 0; f < 2; f++) {
        pb_u8(b, 7);
        pb_face(b, 3, f ? (int[]){0, 2, 3} : (int[]){0, 1, 2});
        pb_u8(b, 2);
        pb_f32(b, 0.5f);
        pb_f32(b, 0.5f);
    }
    pb_u8(b, 3); /* ushort count 3, little-endian */
    pb_u8(b, 0);
    pb_str(b, "abc");
}

static void test_skipped_properties_and_elements(void **state)
{
    (void)state;
    struct pb b = {.len = 0};
    pb_rich(&b);
    struct ply_mesh m;
    char err[MCS_ERR_LEN] = "";
    if (pb_read(&b, b.len, &m, err) != MCS_OK)
        fail_msg("%s", err);
    assert_int_equal(m.num_triangles, 2);
    assert_null(m.normals);
    assert_non_null(m.uvs);
    assert_float_equal(m.uvs[2].y, 1.0f, PB_TOL);
    assert_float_equal(m.positions[3].y, 1.0f, PB_TOL);
    assert_int_equal(m.indices[5], 3);
    ply_mesh_fini(&m);
}

/* Every proper prefix of a valid file is an error (never a crash or an overread). */
static void test_truncated_everywhere(void **state)
{
    (void)state;
    struct pb b = {.len = 0};
    pb_rich(&b);
    for (size_t len = 0; len < b.len; len++) {
        struct ply_mesh m;
        char err[MCS_ERR_LEN] = "";
        mcs_result r = pb_read(&b, len, &m, err);
        if (r != MCS_ERR_FILE_CORRUPT)
            fail_msg("prefix of %zu/%zu bytes: %s (%s)", len, b.len, mcs_errname(r), err);
        assert_null(m.positions);
        assert_null(m.indices);
    }
}

static void test_rejected_formats(void **state)
{
    (void)state;
    static const struct {
        const char *text;
        const char *why;
    } cases[] = {
        {"ply\nformat ascii 1.0\nelement vertex 0\nend_header\n", "ASCII"},
        {"ply\nformat binary_big_endian 1.0\nelement vertex 0\nend_header\n", "big-endian"},
        {"plx\nformat binary_little_endian 1.0\nend_header\n", "magic"},
        {"ply\nformat binary_little_endian 2.0\nend_header\n", "unknown PLY format"},
        {"ply\nelement vertex 1\nend_header\n", "before the 'format'"},
        {"ply\nformat binary_little_endian 1.0\nelement vertex 0\nproperty float x\n"
         "property float y\nelement face 0\nproperty list uchar int vertex_indices\nend_header\n",
         "lacks x, y or z"},
        {"ply\nformat binary_little_endian 1.0\nelement vertex 0\nproperty float x\n"
         "property float y\nproperty float z\nelement face 0\n"
         "property list uchar float vertex_indices\nend_header\n",
         "not integers"},
        {"ply\nformat binary_little_endian 1.0\nelement vertex 0\nproperty float x\n"
         "property float y\nproperty float z\nend_header\n",
         "no 'face' element"},
        {"ply\nformat binary_little_endian 1.0\nelement vertex -3\nend_header\n", "bad element"},
        {"ply\nformat binary_little_endian 1.0\nelement vertex 1\nproperty quad x\nend_header\n",
         "unknown property type"},
        {"ply\nformat binary_little_endian 1.0\nelement vertex 1\nproperty list float int x\n"
         "end_header\n",
         "not an integer"},
        {"ply\nformat binary_little_endian 1.0\nfrobnicate\nend_header\n", "unknown header"},
    };
    for (size_t i = 0; i < sizeof(cases) / sizeof(cases[0]); i++) {
        struct pb b = {.len = 0};
        pb_str(&b, cases[i].text);
        struct ply_mesh m;
        char err[MCS_ERR_LEN] = "";
        mcs_result r = pb_read(&b, b.len, &m, err);
        if (r != MCS_ERR_FILE_FORMAT || !strstr(err, cases[i].why) || !strstr(err, "test.ply: "))
            fail_msg("case %zu: %s: %s", i, mcs_errname(r), err);
    }
}

/* A triangle file whose body the caller writes; the header has 3 vertices, `faces` faces. */
static void pb_tri_header(struct pb *b, int faces)
{
    char hdr[256];
    snprintf(hdr, sizeof(hdr),
             "element vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
             "element face %d\nproperty list uchar int vertex_indices\nend_header\n",
             faces);
    pb_str(b, pb_head);
    pb_str(b, hdr);
    for (int i = 0; i < 9; i++)
        pb_f32(b, (float)(i % 4));
}

static void test_corrupt_content(void **state)
{
    (void)state;
    static const int bad[][3] = {{0, 1, 3}, {0, -1, 2}};
    for (size_t i = 0; i < 2; i++) {
        struct pb b = {.len = 0};
        pb_tri_header(&b, 1);
        pb_face(&b, 3, bad[i]);
        struct ply_mesh m;
        char err[MCS_ERR_LEN] = "";
        assert_int_equal(pb_read(&b, b.len, &m, err), MCS_ERR_FILE_CORRUPT);
        assert_non_null(strstr(err, "out of range"));
    }
    /* A non-finite coordinate */
    struct pb b = {.len = 0};
    pb_str(&b, pb_head);
    pb_str(&b, "element vertex 1\nproperty float x\nproperty float y\nproperty float z\n"
               "element face 0\nproperty list uchar int vertex_indices\nend_header\n");
    pb_f32(&b, 0);
    pb_f32(&b, NAN);
    pb_f32(&b, 0);
    struct ply_mesh m;
    char err[MCS_ERR_LEN] = "";
    assert_int_equal(pb_read(&b, b.len, &m, err), MCS_ERR_FILE_CORRUPT);
    assert_non_null(strstr(err, "non-finite"));
    /* Counts far beyond the bytes present fail before any allocation of that size */
    struct pb big = {.len = 0};
    pb_str(&big, pb_head);
    pb_str(&big, "element vertex 100000000\nproperty float x\nproperty float y\n"
                 "property float z\nelement face 0\nproperty list uchar int vertex_indices\n"
                 "end_header\n");
    assert_int_equal(pb_read(&big, big.len, &m, err), MCS_ERR_FILE_CORRUPT);
    struct pb huge = {.len = 0};
    pb_str(&huge, pb_head);
    pb_str(&huge, "element vertex 3000000000\nproperty float x\nproperty float y\n"
                  "property float z\nelement face 0\nproperty list uchar int vertex_indices\n"
                  "end_header\n");
    assert_int_equal(pb_read(&huge, huge.len, &m, err), MCS_ERR_TOO_BIG);
}

static void test_degenerate_faces_dropped(void **state)
{
    (void)state;
    struct pb b = {.len = 0};
    pb_tri_header(&b, 3);
    pb_face(&b, 2, (int[]){0, 1});
    pb_face(&b, 3, (int[]){0, 1, 2});
    pb_face(&b, 0, NULL);
    struct ply_mesh m;
    char err[MCS_ERR_LEN] = "";
    assert_int_equal(pb_read(&b, b.len, &m, err), MCS_OK);
    assert_int_equal(m.num_triangles, 1);
    assert_int_equal(m.num_dropped_faces, 2);
    ply_mesh_fini(&m);
}

static void test_read_file(void **state)
{
    (void)state;
    char path[] = "/tmp/mcs_ply_test_XXXXXX";
    int fd = mkstemp(path);
    assert_true(fd >= 0);
    struct pb b = {.len = 0};
    pb_tri_header(&b, 1);
    pb_face(&b, 3, (int[]){2, 1, 0});
    assert_int_equal(write(fd, b.data, b.len), (ssize_t)b.len);
    close(fd);
    struct ply_mesh m;
    char err[MCS_ERR_LEN] = "";
    assert_int_equal(ply_read_file(path, &m, err, sizeof(err)), MCS_OK);
    assert_int_equal(m.num_triangles, 1);
    assert_int_equal(m.indices[0], 2);
    ply_mesh_fini(&m);
    unlink(path);
    assert_int_equal(ply_read_file(path, &m, err, sizeof(err)), MCS_ERR_NOT_FOUND);
    assert_non_null(strstr(err, path));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_positions_and_quads),
        cmocka_unit_test(test_normals_uvs_spellings),
        cmocka_unit_test(test_skipped_properties_and_elements),
        cmocka_unit_test(test_truncated_everywhere),
        cmocka_unit_test(test_rejected_formats),
        cmocka_unit_test(test_corrupt_content),
        cmocka_unit_test(test_degenerate_faces_dropped),
        cmocka_unit_test(test_read_file),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
