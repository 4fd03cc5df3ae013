/*
 * test_leave_out: a job leaves out what its scene does not need, and the image keeps its bits.
 *
 * Three mcl jobs at 32×32 × 8 spp through a real mcstatd and mcstat-worker: the one-albedo box
 * (mcstat submit leaves its albedo out: STATUS reports the layout without it, its raw wire bytes
 * per pixel and the reason), the same box with --features all, and the box with a sphere of
 * another albedo (every default feature kept). The first two jobs' denoised images are equal
 * bit for bit: a constant albedo adds exact zeros to the range exponent.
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
#define RUN_S        60.0
#define JSON_KEY_MAX 128
#define EXR_SIDE_MAX 4096
#define EXR_CHANNELS 64
#define EXR_BYTES    (1u << 28)

static struct peer_farm farm;

/* Submit scene (relative to the source tree) as an mcl job and wait; its id. */
static unsigned long long submit(const char *rel, const char *features)
{
    char scene[PEER_PATH_MAX];
    snprintf(scene, sizeof scene, "%s/%s", mcs_test_source_dir(), rel);
    const char *args[] = {"submit",       scene, "--variant",  "mcl",    "--res",  "32x32",
                          "--spp",        "8",   "--features", features, "--wait", "--connect",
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

/* `mcstat status ID --json` must hold every string of want. */
static void assert_status_has(unsigned long long id, const char *const *want, size_t n)
{
    char ids[32];
    snprintf(ids, sizeof ids, "%llu", id);
    const char *args[] = {"status", ids, "--json", "--connect", farm.unix_addr, NULL};
    const char *out = mcs_test_tmp_path("status.out"), *err = mcs_test_tmp_path("status.err");
    mcs_test_assert_status(mcs_test_run_bin("mcstat", args, NULL, out, err, RUN_S), 0, "status",
                           err);
    char *text = mcs_test_read_file(out);
    for (size_t i = 0; i < n; i++)
        if (!strstr(text, want[i]))
            fail_msg("job %llu: STATUS lacks %s:\n%s", id, want[i], text);
    free(text);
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
    const struct CMUnitTest tests[] = {cmocka_unit_test(test_leave_out)};
    return cmocka_run_group_tests(tests, setup, teardown);
}
