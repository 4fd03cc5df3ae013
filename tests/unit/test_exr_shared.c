/*
 * test_exr_shared: files written by OpenEXR's own tools read to the same pixels as ours.
 *
 * exrmaketiled (Debian package openexr, installed by config/deps.sh) turns a shared scanline
 * texture into a tiled mip-map; both must read to the same pixels. Needs the shared data
 * (DESIGN.md "Shared data") and the tool: without either it exits 77 (SKIPPED) before cmocka
 * starts, so a missing piece shows as a skip, never as a pass.
 */
#include "mcs_test.h"

#include <stdio.h>
#include <stdlib.h>
#include <sys/stat.h>

#include "mcs_exr.h"

#define PATH_BYTES 4096
#define TEXTURE    "scenes/textured-sphere-envmap/textures/lines.exr"
#define TILE_CMD   "exrmaketiled -m -t 64 64 '%s' '%s' >/dev/null"

static char src[PATH_BYTES];

static void test_tiled_from_tool(void **state)
{
    (void)state;
    char cmd[3 * PATH_BYTES];
    snprintf(cmd, sizeof cmd, TILE_CMD, src, mcs_test_tmp_path("tiled.exr"));
    assert_int_equal(system(cmd), 0);
    float *a, *b;
    uint32_t wa, ha, wb, hb;
    char err[MCS_ERR_LEN];
    assert_int_equal(mcs_exr_read_rgb(src, NULL, MCS_EXR_RGB_PLANAR, &a, &wa, &ha, err), MCS_OK);
    assert_int_equal(mcs_exr_read_rgb(mcs_test_tmp_path("tiled.exr"), NULL, MCS_EXR_RGB_PLANAR, &b,
                                      &wb, &hb, err),
                     MCS_OK);
    assert_int_equal(wa, wb);
    assert_int_equal(ha, hb);
    assert_memory_equal(a, b, 3 * (size_t)wa * ha * sizeof *a);
    free(a);
    free(b);
}

static int setup(void **state)
{
    (void)state;
    return mcs_test_tmpdir_create("exr_shared");
}

static int teardown(void **state)
{
    (void)state;
    return mcs_test_tmpdir_remove();
}

int main(void)
{
    struct stat sb;
    snprintf(src, sizeof src, "%s/%s", mcs_test_shared_dir(), TEXTURE); /* skips when absent */
    if (stat(src, &sb) != 0)
        mcs_test_skip("shared texture " TEXTURE " absent");
    if (system("command -v exrmaketiled >/dev/null") != 0)
        mcs_test_skip("exrmaketiled absent (Debian package openexr, config/deps.sh)");
    const struct CMUnitTest tests[] = {cmocka_unit_test(test_tiled_from_tool)};
    return cmocka_run_group_tests(tests, setup, teardown);
}
