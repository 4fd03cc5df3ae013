/*
 * test_leave_out: a job leaves out what its scene does not need, and the image keeps its bits.
 *
 * Three mcl jobs at 32×32 × 8 spp through a real mcstatd and mcstat-worker: the one-albedo box
 * (mcstat submit leaves its albedo out: STATUS reports the layout without it, its raw wire bytes
 * per pixel and the reason), the same box with --features all, and the box with a sphere of
 * another albedo (every default feature kept). The first two jobs' denoised images are equal
 * bit for bit: a constant albedo adds exact zeros to the range exponent.
 *
 * Grey scenes (tests/scenes/grey), mcl at 128×128 × 4 spp so the patch's red corner falls in
 * some of the 64-pixel tiles only: the grey box and the patch with --features auto travel on
 * channel R (the patch's tiles that see red fall back to RGB), with --features all on R, G, B.
 * result.exr and stats.exr are byte-equal between auto and all (grey mode is exact), the wire
 * bytes per pixel are ordered grey box < patch < all, and STATUS and bytes.json of the auto
 * jobs name colour as left out, with the reason; after a daemon restart (jobs rebuilt from their
 * checkpoints) the grey job still does.
 */
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "mcs_exr.h"
#include "mcs_layout.h"
#include "test_daemon_peer.h"

#define SCENE_ONE    "tests/scenes/one-albedo/scene.pbrt"
#define SCENE_VARIED "tests/scenes/one-albedo/varied.pbrt"
#define SCENE_GREY   "tests/scenes/grey/scene.pbrt"
#define SCENE_PATCH  "tests/scenes/grey/patch.pbrt"
#define RES_SMALL    "32x32"
#define SPP_SMALL    "8"
#define RES_GREY     "128x128" /* 2×2 tiles of 64: the red corner is in some of them only */
#define SPP_GREY     "4"
#define WIRE_KEY     "\"wire_received_per_pixel\":"
#define CHANNELS_SIDE 8 /* frame of the refused submits */
#define CHANNELS_SPP  1
#define STATUS_MAX   65536 /* bytes of one STATUS answer kept */
#define TIMING_ATTR  "mcstat.denoise_seconds\0double" /* EXR attribute name and type */
#define TIMING_SIZE_BYTES 4 /* the attribute's int32 value size before its value */
#define RUN_S        60.0
#define JSON_KEY_MAX 128
#define EXR_SIDE_MAX 4096
#define EXR_CHANNELS 64
#define EXR_BYTES    (1u << 28)

static struct peer_farm farm;

/* Submit scene (relative to the source tree) as an mcl job at res and spp, wait; its id. */
static unsigned long long submit_at(const char *rel, const char *features, const char *res,
                                    const char *spp)
{
    char scene[PEER_PATH_MAX];
    snprintf(scene, sizeof scene, "%s/%s", mcs_test_source_dir(), rel);
    const char *args[] = {"submit",       scene, "--variant",  "mcl",    "--res",  res,
                          "--spp",        spp,   "--features", features, "--wait", "--connect",
                          farm.unix_addr, NULL};
    const char *out = mcs_test_tmp_path("submit.out"), *err = mcs_test_tmp_path("submit.err");
    mcs_test_assert_status(mcs_test_run_bin("mcstat", args, NULL, out, err, RUN_S), 0, "submit",
                           err);
    char *text = mcs_test_read_file(out);
    unsigned long long id = strtoull(text, NULL, 10);
    free(text);
    assert_true(id > 0);
    return id;
}

static unsigned long long submit(const char *rel, const char *features)
{
    return submit_at(rel, features, RES_SMALL, SPP_SMALL);
}

/* `mcstat status ID --json` (malloc'd). */
static char *status_json(unsigned long long id)
{
    char ids[32];
    snprintf(ids, sizeof ids, "%llu", id);
    const char *args[] = {"status", ids, "--json", "--connect", farm.unix_addr, NULL};
    const char *out = mcs_test_tmp_path("status.out"), *err = mcs_test_tmp_path("status.err");
    mcs_test_assert_status(mcs_test_run_bin("mcstat", args, NULL, out, err, RUN_S), 0, "status",
                           err);
    return mcs_test_read_file(out);
}

/* `mcstat status ID --json` must hold every string of want. */
static void assert_status_has(unsigned long long id, const char *const *want, size_t n)
{
    char *text = status_json(id);
    for (size_t i = 0; i < n; i++)
        if (!strstr(text, want[i]))
            fail_msg("job %llu: STATUS lacks %s:\n%s", id, want[i], text);
    free(text);
}

/* STATUS's wire_received_per_pixel of job id: TILE_RESULT payload bytes per pixel merged. */
static double wire_per_pixel(unsigned long long id)
{
    char *text = status_json(id);
    const char *at = strstr(text, WIRE_KEY);
    if (!at)
        fail_msg("job %llu: STATUS lacks " WIRE_KEY ":\n%.*s", id, STATUS_MAX, text);
    const double v = strtod(at + strlen(WIRE_KEY), NULL);
    free(text);
    return v;
}

/* "wire_raw_per_pixel":N of mcl with these features. */
static void wire_key(uint32_t features, char key[JSON_KEY_MAX])
{
    struct mcs_layout l;
    assert_int_equal(mcs_layout_for_variant(MCS_VARIANT_MCL, features, &l), MCS_OK);
    snprintf(key, JSON_KEY_MAX, "\"wire_raw_per_pixel\":%zu", mcs_layout_bytes_f64(&l));
}

static float *read_result(unsigned long long id, uint32_t *w, uint32_t *h)
{
    char path[2 * PEER_PATH_MAX];
    snprintf(path, sizeof path, "%s/jobs/%llu/result.exr", mcs_test_tmp_path("state"), id);
    const struct mcs_exr_limits lim = {EXR_SIDE_MAX, EXR_SIDE_MAX, EXR_CHANNELS, EXR_BYTES, 1};
    float *rgb = NULL;
    char err[MCS_ERR_LEN];
    if (mcs_exr_read_rgb(path, &lim, MCS_EXR_RGB_PLANAR, &rgb, w, h, err) != MCS_OK)
        fail_msg("%s: %s", path, err);
    return rgb;
}

static void test_leave_out(void **state)
{
    (void)state;
    const unsigned long long one = submit(SCENE_ONE, "auto");
    const unsigned long long all = submit(SCENE_ONE, "all");
    const unsigned long long varied = submit(SCENE_VARIED, "auto");
    char normal_only[JSON_KEY_MAX], every[JSON_KEY_MAX];
    wire_key(MCS_FEATURE_NORMAL, normal_only);
    wire_key(MCS_FEATURES_DEFAULT, every);
    const char *const want_one[] = {normal_only, "\"features\":[\"normal\"]",
                                    "\"left_out\":[\"albedo\"]", "one constant albedo",
                                    "\"wire_received_per_pixel\""};
    const char *const want_all[] = {every, "\"features\":[\"albedo\",\"normal\"]",
                                    "\"left_out\":[]"};
    assert_status_has(one, want_one, sizeof want_one / sizeof want_one[0]);
    assert_status_has(all, want_all, sizeof want_all / sizeof want_all[0]);
    assert_status_has(varied, want_all, sizeof want_all / sizeof want_all[0]);
    uint32_t w1, h1, w2, h2;
    float *a = read_result(one, &w1, &h1), *b = read_result(all, &w2, &h2);
    assert_true(w1 == w2 && h1 == h2);
    assert_memory_equal(a, b, (size_t)3 * w1 * h1 * sizeof *a);
    free(a);
    free(b);
}

/* The bytes of output `name` of job id (malloc'd), its size in *len. */
static unsigned char *read_output(unsigned long long id, const char *name, size_t *len)
{
    char path[2 * PEER_PATH_MAX];
    snprintf(path, sizeof path, "%s/jobs/%llu/%s", mcs_test_tmp_path("state"), id, name);
    FILE *f = fopen(path, "rb");
    if (!f)
        fail_msg("cannot open %s", path);
    unsigned char *data = NULL;
    long size = -1;
    if (fseek(f, 0, SEEK_END) == 0 && (size = ftell(f)) > 0 && fseek(f, 0, SEEK_SET) == 0 &&
        (data = malloc((size_t)size)) != NULL && fread(data, 1, (size_t)size, f) != (size_t)size) {
        free(data);
        data = NULL;
    }
    fclose(f);
    if (!data)
        fail_msg("cannot read %s", path);
    *len = (size_t)size;
    return data;
}

/*
 * Zero the value of result.exr's header attribute mcstat.denoise_seconds (a measured time, the
 * one byte range that differs between two runs of one job) in data[0..len), if it is there.
 */
static void mask_timing(unsigned char *data, size_t len)
{
    static const char attr[] = TIMING_ATTR; /* name NUL type NUL, as the header has it */
    const size_t head = sizeof attr + TIMING_SIZE_BYTES; /* attr's NUL included */
    for (size_t i = 0; i + head + sizeof(double) <= len; i++)
        if (memcmp(data + i, attr, sizeof attr) == 0) {
            memset(data + i + head, 0, sizeof(double));
            return;
        }
}

/* Output `name` of jobs a and b: the same bytes (but the denoise time). */
static void assert_same_output(unsigned long long a, unsigned long long b, const char *name)
{
    size_t la, lb;
    unsigned char *da = read_output(a, name, &la), *db = read_output(b, name, &lb);
    mask_timing(da, la);
    mask_timing(db, lb);
    if (la != lb || memcmp(da, db, la) != 0)
        fail_msg("%s of jobs %llu and %llu differ (%zu and %zu bytes)", name, a, b, la, lb);
    free(da);
    free(db);
}

/* The job's bytes.json holds want. */
static void assert_bytes_json_has(unsigned long long id, const char *want)
{
    size_t len;
    unsigned char *data = read_output(id, "bytes.json", &len);
    char *text = malloc(len + 1);
    assert_non_null(text);
    memcpy(text, data, len);
    text[len] = '\0';
    if (!strstr(text, want))
        fail_msg("job %llu: bytes.json lacks %s:\n%s", id, want, text);
    free(text);
    free(data);
}

static void test_leave_out_grey(void **state)
{
    (void)state;
    const unsigned long long grey = submit_at(SCENE_GREY, "auto", RES_GREY, SPP_GREY);
    const unsigned long long grey_all = submit_at(SCENE_GREY, "all", RES_GREY, SPP_GREY);
    const unsigned long long patch = submit_at(SCENE_PATCH, "auto", RES_GREY, SPP_GREY);
    const unsigned long long patch_all = submit_at(SCENE_PATCH, "all", RES_GREY, SPP_GREY);
    const char *const want_grey[] = {"\"left_out\":[\"colour\"]", "grey (R = G = B)"};
    const char *const want_patch[] = {"\"left_out\":[\"colour\"]", "falls back to RGB"};
    const char *const want_rgb[] = {"\"left_out\":[]"};
    assert_status_has(grey, want_grey, sizeof want_grey / sizeof want_grey[0]);
    assert_status_has(patch, want_patch, sizeof want_patch / sizeof want_patch[0]);
    assert_status_has(grey_all, want_rgb, 1);
    assert_status_has(patch_all, want_rgb, 1);
    const double wg = wire_per_pixel(grey), wp = wire_per_pixel(patch);
    const double wga = wire_per_pixel(grey_all), wpa = wire_per_pixel(patch_all);
    print_message("wire bytes per pixel (mcl, 128x128, 4 spp): grey %.1f, patch %.1f, grey all "
                  "%.1f, patch all %.1f\n", wg, wp, wga, wpa);
    if (!(wg < wp && wp < wga && wp < wpa))
        fail_msg("wire bytes per pixel: grey %.1f, patch %.1f, all %.1f and %.1f: expected "
                 "grey < patch < all", wg, wp, wga, wpa);
    assert_bytes_json_has(grey, "\"colour\"");
    assert_bytes_json_has(patch, "\"colour\"");
    assert_same_output(grey, grey_all, "result.exr");
    assert_same_output(grey, grey_all, "stats.exr");
    assert_same_output(patch, patch_all, "result.exr");
    assert_same_output(patch, patch_all, "stats.exr");
    /* A restarted daemon rebuilds the jobs from their checkpoints: the channel mask is kept. */
    peer_daemon_stop(&farm.daemon);
    peer_daemon_start(&farm.daemon, mcs_test_tmp_path("state"), NULL);
    assert_status_has(grey, want_grey, sizeof want_grey / sizeof want_grey[0]);
    assert_status_has(grey_all, want_rgb, 1);
}

/* A JOB_SUBMIT whose option channels is not a mask the workers know is refused, naming it. */
static void test_channels_refused(void **state)
{
    (void)state;
    static const uint64_t bad[] = {0, 2, 3, 5, 0xff}; /* 1 (R) and 7 (R, G, B) only */
    static struct mcs_msg m;                          /* too large for a small stack frame */
    struct peer client;
    peer_open(&client, peer_connect_unix(farm.daemon.sock), MCS_ROLE_CLIENT);
    for (size_t i = 0; i <= sizeof bad / sizeof bad[0]; i++) {
        peer_submit_msg(&m, "mcl", CHANNELS_SIDE, CHANNELS_SPP);
        struct mcs_msg_option *o = &m.u.job_submit.options[m.u.job_submit.noptions++];
        snprintf(o->key, sizeof o->key, "channels");
        if (i < sizeof bad / sizeof bad[0]) {
            o->type = MCS_OPT_U64;
            o->u64 = bad[i];
        } else { /* the mask's name instead of the mask */
            o->type = MCS_OPT_STRING;
            snprintf(o->str, sizeof o->str, "R");
        }
        peer_send(&client, &m);
        peer_expect_error(&client, MCS_ERR_INVALID_ARGUMENT);
    }
    peer_close(&client);
}

static int setup(void **state)
{
    (void)state;
    return peer_farm_start(&farm, "leave_out");
}

static int teardown(void **state)
{
    (void)state;
    return peer_farm_stop(&farm);
}

int main(void)
{
    mcs_test_bin_dir();
    const struct CMUnitTest tests[] = {cmocka_unit_test(test_channels_refused),
                                       cmocka_unit_test(test_leave_out),
                                       cmocka_unit_test(test_leave_out_grey)};
    return cmocka_run_group_tests(tests, setup, teardown);
}
