/*
 * test_pipeline: the offline pipeline end to end, as a user runs it. `mcstat render` renders
 * the shipped Cornell box into statistics, `mcstat denoise` denoises them with the defaults a
 * user gets (variant mcl, --device auto: OpenCL where a device exists, which CI requires), and
 * `mcstat metrics` measures both images against the reference shipped beside the scene;
 * denoising must cut the relMSE by at least PIPELINE_MIN_REDUCTION.
 */
#include "mcs_test.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define SCENE_REL     "tests/scenes/cornell-box/scene.pbrt"
#define REFERENCE_REL "tests/scenes/cornell-box/reference.exr"
#define PIPELINE_SPP  "4" /* 256² at 4 spp: about 2 s to render on 2 loaded cores */
/* Measured: relMSE 0.04397 noisy, 0.003952 denoised (11.1x) with mcl, the same on OpenCL and
 * on the C reference (test_kernels_engine compares the two engines, so this runs one); the
 * bound leaves room for other machines' libm and Embree ISA (DESIGN.md "Reproducibility"). */
#define PIPELINE_MIN_REDUCTION 4.0
#define STEP_TIMEOUT_S         120.0 /* one render, denoise or metrics run */
#define PATH_BYTES             4096

static char scene[PATH_BYTES], reference[PATH_BYTES];

/* Run `mcstat ARGS...` (NULL-terminated), stdout to out_name and stderr to err_name in the
 * test directory (NULL: discarded); fails the test, showing its stderr, unless it exits 0. */
static void mcstat_ok(const char *what, const char *out_name, const char *err_name,
                      const char *const *args)
{
    const char *err = mcs_test_tmp_path(err_name);
    const int status = mcs_test_run_bin(
        "mcstat", args, NULL, out_name ? mcs_test_tmp_path(out_name) : NULL, err, STEP_TIMEOUT_S);
    mcs_test_assert_status(status, 0, what, err);
}

/* relMSE of the image at path `image` against the reference, as `mcstat metrics` prints it. */
static double relmse_of(const char *image)
{
    const char *args[] = {"metrics", image, reference, NULL};
    mcstat_ok("mcstat metrics", "metrics.txt", "metrics.err", args);
    char *out = mcs_test_read_file(mcs_test_tmp_path("metrics.txt"));
    double v = NAN;
    if (strncmp(out, "relmse ", strlen("relmse ")) == 0)
        v = strtod(out + strlen("relmse "), NULL);
    free(out);
    assert_true(isfinite(v) && v > 0.0);
    return v;
}

static void test_render_denoise_measure(void **state)
{
    (void)state;
    char stats[PATH_BYTES], result[PATH_BYTES]; /* mcs_test_tmp_path's buffers rotate */
    snprintf(stats, sizeof stats, "%s", mcs_test_tmp_path("stats.exr"));
    snprintf(result, sizeof result, "%s", mcs_test_tmp_path("result.exr"));
    const char *render[] = {"render", scene, "--spp", PIPELINE_SPP, "-q", "-o", stats, NULL};
    mcstat_ok("mcstat render", NULL, "render.err", render);
    const char *denoise[] = {"denoise", stats, "-o", result, NULL}; /* mcl, --device auto */
    mcstat_ok("mcstat denoise", NULL, "denoise.err", denoise);
    const double noisy = relmse_of(stats), denoised = relmse_of(result);
    print_message("relMSE noisy %.6g, denoised %.6g: %.2fx\n", noisy, denoised, noisy / denoised);
    assert_true(noisy >= PIPELINE_MIN_REDUCTION * denoised);
}

int main(void)
{
    const char *src = mcs_test_source_dir(); /* exits 77 outside ctest */
    snprintf(scene, sizeof scene, "%s/%s", src, SCENE_REL);
    snprintf(reference, sizeof reference, "%s/%s", src, REFERENCE_REL);
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_render_denoise_measure),
    };
    return mcs_test_run_in_tmpdir("pipeline", tests, sizeof tests / sizeof tests[0]);
}
