/*
 * test_render_shared: every entry file listed in ../shared/scenes/README.md ("Entry files"
 * table: the second column's `path`) loads and renders at 1 spp on a tiny film (longer side
 * SHARED_RES pixels, the scene's aspect) without error: every pixel gets its one sample, every
 * statistic is finite, and the image is not black (each of these scenes is lit).
 * SKIPPED when the shared data is absent. A long test: loading the big scenes (staircase: 263k
 * triangles, 40 MiB of textures) takes seconds.
 */
#include <math.h>

#include "render_test.h"

#define SHARED_RES         48   /* longer film side, pixels */
#define SHARED_MAX_ENTRIES 64   /* entry files read from the README */
#define SHARED_LINE_MAX    4096 /* bytes of a README line */
#define SHARED_SECTION     "## Entry files"

/* Collect the `path` of the second column of each table row in the Entry files section. */
static int shared_entries(const char *readme, char entries[][RENDER_TEST_PATH_MAX], int max)
{
    FILE *f = fopen(readme, "r");
    if (!f)
        return -1;
    char line[SHARED_LINE_MAX];
    int n = 0;
    bool in_section = false;
    while (fgets(line, sizeof line, f) && n < max) {
        if (!strncmp(line, "## ", 3))
            in_section = !strncmp(line, SHARED_SECTION, strlen(SHARED_SECTION));
        if (!in_section || line[0] != '|')
            continue;
        char *col = strchr(line + 1, '|'); /* end of the first column */
        char *a = col ? strchr(col, '`') : NULL;
        char *b = a ? strchr(a + 1, '`') : NULL;
        char *end = col ? strchr(col + 1, '|') : NULL;
        if (!a || !b || !end || b > end || b - a - 1 <= 0 || b - a - 1 >= RENDER_TEST_PATH_MAX)
            continue;
        memcpy(entries[n], a + 1, (size_t)(b - a - 1));
        entries[n][b - a - 1] = '\0';
        n++;
    }
    fclose(f);
    return n;
}

static void shared_render_one(const char *shared, const char *entry)
{
    char path[2 * RENDER_TEST_PATH_MAX], err[SCENE_ERR_LEN] = "";
    int len = snprintf(path, sizeof path, "%s/scenes/%s", shared, entry);
    if (len < 0 || (size_t)len >= sizeof path)
        fail_msg("path too long: %s/scenes/%s", shared, entry);
    struct render_test_job j;
    memset(&j, 0, sizeof j);
    double t0 = render_test_seconds();
    mcs_result r = scene_load(path, &j.sc, err);
    if (r != MCS_OK)
        fail_msg("loading %s: %s", path, err);
    double t_load = render_test_seconds() - t0;
    uint32_t xres = (uint32_t)j.sc->film.xres, yres = (uint32_t)j.sc->film.yres;
    uint32_t w =
        xres >= yres ? SHARED_RES : (uint32_t)fmax(1.0, round(SHARED_RES * (double)xres / yres));
    uint32_t h =
        xres >= yres ? (uint32_t)fmax(1.0, round(SHARED_RES * (double)yres / xres)) : SHARED_RES;
    render_test_setup(&j, w, h, -1, 1, "mcl");
    struct mcs_stats st;
    t0 = render_test_seconds();
    render_test_frame(&j, 0, 1, 0, 0, &st, NULL);
    double t_render = render_test_seconds() - t0;
    double sum = 0.0;
    for (uint32_t y = 0; y < h; y++)
        for (uint32_t x = 0; x < w; x++) {
            assert_int_equal(st.count[(size_t)y * w + x], 1);
            const double *rec = mcs_stats_record(&st, x, y);
            for (uint32_t p = 0; p < st.layout.nplanes; p++)
                assert_true(isfinite(rec[p]));
            struct mcs_moments m;
            mcs_stats_moments(&st, x, y, 0, 1, &m);
            sum += m.mean;
        }
    printf("%-40s %8llu triangles, load %.2f s, %ux%u at 1 spp %.3f s, mean G %.4g, rejected "
           "%llu/%llu\n",
           entry, (unsigned long long)j.sc->num_triangles, t_load, (unsigned)w, (unsigned)h,
           t_render, sum / ((double)w * h), (unsigned long long)st.rejected[MCS_REJECT_NONFINITE],
           (unsigned long long)st.rejected[MCS_REJECT_NEGATIVE]);
    assert_true(sum > 0.0);
    mcs_stats_fini(&st);
    render_test_close(&j);
}

static void test_shared_entries_render(void **state)
{
    (void)state;
    const char *shared = mcs_test_shared_dir();
    char readme[RENDER_TEST_PATH_MAX];
    snprintf(readme, sizeof readme, "%s/scenes/README.md", shared);
    static char entries[SHARED_MAX_ENTRIES][RENDER_TEST_PATH_MAX];
    int n = shared_entries(readme, entries, SHARED_MAX_ENTRIES);
    if (n <= 0)
        fail_msg("no entry files found in %s", readme);
    for (int i = 0; i < n; i++)
        shared_render_one(shared, entries[i]);
}

int main(void)
{
    (void)mcs_test_shared_dir(); /* skip (exit 77) before cmocka starts when absent */
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_shared_entries_render),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
