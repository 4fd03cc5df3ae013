/*
 * test_render_cornell: the shared cornell-box scene against Bitterli's Tungsten render
 * (../shared/scenes/cornell-box/TungstenRender.exr, 1024², a different renderer).
 *
 * We render 128² at CORNELL_SPP samples per pixel and box-downsample the reference by 8 to the
 * same grid. Checks:
 *  - per-channel image means agree within CORNELL_MEAN_TOL (1 %);
 *  - relMSE = mean over pixels and channels of (x − r)² / (r² + 0.01) (DESIGN.md "Metrics") is
 *    at most CORNELL_RELMSE_FACTOR times the relMSE our own noise predicts, mean of
 *    (s²/n) / (r² + 0.01), plus CORNELL_RELMSE_FLOOR for what the noise cannot explain: the
 *    reference's own noise (unknown, reduced 64× by the downsampling) and sub-pixel differences
 *    at high-contrast edges. Measured (1024 spp): relMSE 1.1e-3 against 1.9e-4 predicted, and
 *    the excess sits almost entirely in pixel row 12, where the light's far edge falls at
 *    raster y = 12.006 by pbrt's projection (the light covers 0.6 % of the row, we give 0.09)
 *    but Tungsten covers about 2.5 % of it (0.34): a 0.2-pixel shift at 1024², a convention or
 *    geometry difference of the other renderer, not noise. The measured figures are printed.
 * SKIPPED when the shared data is absent. A long test (seconds on 2 cores).
 */
#include <math.h>

#include "mcs_exr.h"
#include "render_test.h"

#define CORNELL_RES           128                           /* film side, pixels */
#define CORNELL_SPP           (1024 / RENDER_TEST_WORK_DIV) /* samples per pixel */
#define CORNELL_MEAN_TOL      0.01 /* relative difference of the channel means */
#define CORNELL_RELMSE_FACTOR 2.0  /* allowed multiple of the predicted (noise) relMSE */
#define CORNELL_RELMSE_FLOOR  2e-3 /* allowed relMSE beyond the noise (see header) */
#define METRIC_EPS            0.01 /* the relMSE denominator's offset (DESIGN.md) */

/* Box-downsample planar RGB [3·w·h] by an integer factor into out [3·(w/f)·(h/f)]. */
static void cornell_downsample(const float *in, uint32_t w, uint32_t h, uint32_t f, double *out)
{
    uint32_t ow = w / f, oh = h / f;
    for (int c = 0; c < 3; c++)
        for (uint32_t y = 0; y < oh; y++)
            for (uint32_t x = 0; x < ow; x++) {
                double s = 0.0;
                for (uint32_t dy = 0; dy < f; dy++)
                    for (uint32_t dx = 0; dx < f; dx++)
                        s += in[(size_t)c * w * h + (size_t)(y * f + dy) * w + x * f + dx];
                out[(size_t)c * ow * oh + (size_t)y * ow + x] = s / (f * f);
            }
}

static void test_cornell_vs_tungsten(void **state)
{
    (void)state;
    const char *shared = mcs_test_shared_dir();
    char path[RENDER_TEST_PATH_MAX], err[MCS_ERR_LEN] = "";
    snprintf(path, sizeof path, "%s/scenes/cornell-box/TungstenRender.exr", shared);
    float *ref_full = NULL;
    uint32_t rw = 0, rh = 0;
    mcs_result r = mcs_exr_read_rgb(path, NULL, MCS_EXR_RGB_PLANAR, &ref_full, &rw, &rh, err);
    if (r != MCS_OK)
        fail_msg("reading %s: %s", path, err);
    assert_true(rw % CORNELL_RES == 0 && rh % CORNELL_RES == 0 && rw == rh);
    size_t np = (size_t)CORNELL_RES * CORNELL_RES;
    double *ref = malloc(3 * np * sizeof *ref);
    assert_non_null(ref);
    cornell_downsample(ref_full, rw, rh, rw / CORNELL_RES, ref);
    free(ref_full);

    struct render_test_job j;
    memset(&j, 0, sizeof j);
    snprintf(path, sizeof path, "%s/scenes/cornell-box/scene.pbrt", shared);
    char serr[SCENE_ERR_LEN] = "";
    r = scene_load(path, &j.sc, serr);
    if (r != MCS_OK)
        fail_msg("loading %s: %s", path, serr);
    render_test_setup(&j, CORNELL_RES, CORNELL_RES, -1, 1, "m");
    struct mcs_stats st;
    struct render_counters cnt = {0};
    double t0 = render_test_seconds();
    render_test_frame(&j, 0, CORNELL_SPP, 0, 0, &st, &cnt);
    double secs = render_test_seconds() - t0;

    double sum_x[3] = {0}, sum_r[3] = {0}, relmse = 0.0, predicted = 0.0;
    for (uint32_t y = 0; y < CORNELL_RES; y++)
        for (uint32_t x = 0; x < CORNELL_RES; x++)
            for (uint32_t c = 0; c < 3; c++) {
                struct mcs_moments m;
                mcs_stats_moments(&st, x, y, 0, c, &m);
                double rv = ref[(size_t)c * np + (size_t)y * CORNELL_RES + x];
                double den = rv * rv + METRIC_EPS;
                sum_x[c] += m.mean;
                sum_r[c] += rv;
                relmse += (m.mean - rv) * (m.mean - rv) / den;
                predicted += m.var / CORNELL_SPP / den;
            }
    relmse /= 3.0 * np;
    predicted /= 3.0 * np;
    printf("cornell-box %dx%d at %d spp in %.1f s (%.0f samples/s): channel means ours/Tungsten\n",
           CORNELL_RES, CORNELL_RES, CORNELL_SPP, secs, (double)cnt.samples / secs);
    int bad = 0;
    for (int c = 0; c < 3; c++) {
        double rel = sum_x[c] / sum_r[c] - 1.0;
        printf("  %c: %.5f / %.5f (%+.2f %%)\n", "RGB"[c], sum_x[c] / np, sum_r[c] / np,
               100.0 * rel);
        bad += fabs(rel) > CORNELL_MEAN_TOL;
    }
    double bound = CORNELL_RELMSE_FACTOR * predicted + CORNELL_RELMSE_FLOOR;
    printf("  relMSE %.3e, predicted by our variances %.3e (ratio %.2f), bound %.3e\n", relmse,
           predicted, relmse / predicted, bound);
    assert_int_equal(bad, 0);
    assert_true(relmse <= bound);
    free(ref);
    mcs_stats_fini(&st);
    render_test_close(&j);
}

int main(void)
{
    (void)mcs_test_shared_dir(); /* skip (exit 77) before cmocka starts when absent */
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_cornell_vs_tungsten),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
