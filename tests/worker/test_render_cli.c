/*
 * test_render_cli: the mcstat-render program as a process (getopt_long habits, refusals before
 * the render, the render summary, --describe).
 *
 *  - `--bogus` and `-x` last on the line: "unknown option", exit 2; `--spp` last: "missing
 *    value for '--spp'", exit 2; `--version` prints the version; `--help` documents the exit
 *    codes; every message on stderr starts with "mcstat-render: ".
 *  - Refused before rendering, exit 1 (the "N spp, layout" start line never appears): `-o` the
 *    scene itself (the scene is left unchanged), an output in a missing directory, a film wider
 *    than the EXR writer takes; `--res` past it is bad usage (2).
 *  - A scene whose samples overflow (a point light of 3e38 next to a sphere) exits 0 and its
 *    summary counts the non-finite samples and warns, also under -q.
 *  - `--describe SCENE --json` prints one JSON object with the scene's film, maxdepth, film
 *    scale, integrator and the content hash scene_content_hash gives in this process.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "mcs_test.h"
#include "scene.h"
#include "scene_needs.h"

#define CLI_TIMEOUT_S  60.0 /* seconds per run: each is a tiny scene or a refusal */
#define CLI_PATH_MAX   4096 /* bytes of a path */
#define CLI_EXIT_OK    0
#define CLI_EXIT_FAIL  1
#define CLI_EXIT_USAGE 2
#define CLI_PROG       "mcstat-render"
#define CLI_PREFIX     CLI_PROG ": "
#define CLI_STARTED    "spp, layout" /* in the line printed when the render starts */

#define CLI_SCENE(film, light)                                                                     \
    "LookAt 0 0 5  0 0 0  0 1 0\nCamera \"perspective\" \"float fov\" 40\n"                        \
    "Film \"image\" " film "\nWorldBegin\nLightSource \"point\" \"point from\" [0 0 1.1] " light   \
    "\nShape \"sphere\" \"float radius\" 1\nWorldEnd\n"
#define CLI_SMALL_FILM "\"integer xresolution\" 8 \"integer yresolution\" 8"
#define CLI_WIDE_FILM  "\"integer xresolution\" 40000 \"integer yresolution\" 1"

/* Write text to <tmpdir>/name; the path is copied into out (CLI_PATH_MAX bytes). */
static const char *cli_write(const char *name, const char *text, char *out)
{
    snprintf(out, CLI_PATH_MAX, "%s", mcs_test_tmp_path(name));
    const char *path = out;
    FILE *f = fopen(path, "w");
    assert_non_null(f);
    fputs(text, f);
    fclose(f);
    return path;
}

/* Run mcstat-render with args; stdout and stderr land in the returned buffers (free them). */
static int cli_run(const char *const *args, char **out, char **err)
{
    char out_path[CLI_PATH_MAX], err_path[CLI_PATH_MAX];
    snprintf(out_path, sizeof out_path, "%s", mcs_test_tmp_path("stdout.txt"));
    snprintf(err_path, sizeof err_path, "%s", mcs_test_tmp_path("stderr.txt"));
    int st = mcs_test_run_bin(CLI_PROG, args, NULL, out_path, err_path, CLI_TIMEOUT_S);
    *out = mcs_test_read_file(out_path);
    *err = mcs_test_read_file(err_path);
    return st;
}

/* Exit status `want`, and stderr contains `needle` (NULL: anything) after the program name. */
static void cli_expect(const char *const *args, int want, const char *needle)
{
    char *out, *err;
    int st = cli_run(args, &out, &err);
    if (st != want || (needle && !strstr(err, needle)) ||
        (err[0] && strncmp(err, CLI_PREFIX, strlen(CLI_PREFIX)) != 0))
        fail_msg("%s %s ...: want exit %d and \"%s\", got %d:\n%s", CLI_PROG, args[0], want,
                 needle ? needle : "", st, err);
    free(out);
    free(err);
}

static void test_cli_habits(void **state)
{
    (void)state;
    char scene[CLI_PATH_MAX];
    cli_write("s.pbrt", CLI_SCENE(CLI_SMALL_FILM, "\"rgb I\" [1 1 1]"), scene);
    cli_expect((const char *[]){scene, "-o", "x.exr", "--bogus", NULL}, CLI_EXIT_USAGE,
               "unknown option '--bogus'");
    cli_expect((const char *[]){scene, "-x", NULL}, CLI_EXIT_USAGE, "unknown option '-x'");
    cli_expect((const char *[]){scene, "-o", "x.exr", "--spp", NULL}, CLI_EXIT_USAGE,
               "missing value for '--spp'");
    cli_expect((const char *[]){scene, "--res", "12", "-o", "x.exr", NULL}, CLI_EXIT_USAGE,
               "--res");
    char *out, *err;
    assert_int_equal(cli_run((const char *[]){"--version", NULL}, &out, &err), CLI_EXIT_OK);
    assert_string_equal(out, CLI_PROG " " MCSTAT_VERSION "\n");
    free(out);
    free(err);
    assert_int_equal(cli_run((const char *[]){"--help", NULL}, &out, &err), CLI_EXIT_OK);
    assert_non_null(strstr(out, "exit status: 0 success, 1 failure"));
    assert_non_null(strstr(out, "2 bad usage"));
    free(out);
    free(err);
}

static void test_cli_refuses_before_render(void **state)
{
    (void)state;
    static const char text[] = CLI_SCENE(CLI_SMALL_FILM, "\"rgb I\" [1 1 1]");
    char scene[CLI_PATH_MAX], wide[CLI_PATH_MAX], exr[CLI_PATH_MAX];
    cli_write("s.pbrt", text, scene);
    char *out, *err;
    /* -o the scene: refused, the scene intact */
    assert_int_equal(cli_run((const char *[]){scene, "-o", scene, NULL}, &out, &err),
                     CLI_EXIT_FAIL);
    assert_null(strstr(err, CLI_STARTED));
    free(out);
    free(err);
    char *kept = mcs_test_read_file(scene);
    assert_string_equal(kept, text);
    free(kept);
    /* a missing output directory */
    char missing[CLI_PATH_MAX];
    snprintf(missing, sizeof missing, "%s", mcs_test_tmp_path("no/such/dir/x.exr"));
    assert_int_equal(cli_run((const char *[]){scene, "-o", missing, NULL}, &out, &err),
                     CLI_EXIT_FAIL);
    assert_null(strstr(err, CLI_STARTED));
    assert_non_null(strstr(err, "no/such/dir"));
    free(out);
    free(err);
    /* a film the EXR writer would refuse at the end; and --res past it */
    cli_write("wide.pbrt", CLI_SCENE(CLI_WIDE_FILM, "\"rgb I\" [1 1 1]"), wide);
    snprintf(exr, sizeof exr, "%s", mcs_test_tmp_path("wide.exr"));
    assert_int_equal(cli_run((const char *[]){wide, "-o", exr, NULL}, &out, &err), CLI_EXIT_FAIL);
    assert_null(strstr(err, CLI_STARTED));
    assert_non_null(strstr(err, "larger than the EXR writer takes"));
    free(out);
    free(err);
    cli_expect((const char *[]){scene, "-o", exr, "--res", "65536x1", NULL}, CLI_EXIT_USAGE,
               "--res");
    assert_false(mcs_test_exists(exr));
}

static void test_cli_rejected_summary(void **state)
{
    (void)state;
    char scene[CLI_PATH_MAX], tame[CLI_PATH_MAX], exr[CLI_PATH_MAX];
    cli_write("hot.pbrt", CLI_SCENE(CLI_SMALL_FILM, "\"rgb I\" [3e38 3e38 3e38]"), scene);
    snprintf(exr, sizeof exr, "%s", mcs_test_tmp_path("hot.exr"));
    char *out, *err;
    assert_int_equal(
        cli_run((const char *[]){scene, "-o", exr, "--spp", "4", "--threads", "1", NULL}, &out,
                &err),
        CLI_EXIT_OK);
    const char *summary = strstr(err, "rejected samples: ");
    assert_non_null(summary);
    assert_null(strstr(summary, "rejected samples: 0 non-finite"));
    assert_non_null(strstr(err, "warning: "));
    free(out);
    free(err);
    /* the warning stays under -q */
    assert_int_equal(
        cli_run((const char *[]){scene, "-o", exr, "--spp", "4", "-q", NULL}, &out, &err),
        CLI_EXIT_OK);
    assert_non_null(strstr(err, "non-finite"));
    free(out);
    free(err);
    /* a tame scene: the summary says 0 and nothing warns */
    cli_write("tame.pbrt", CLI_SCENE(CLI_SMALL_FILM, "\"rgb I\" [1 1 1]"), tame);
    assert_int_equal(cli_run((const char *[]){tame, "-o", exr, "--spp", "2", NULL}, &out, &err),
                     CLI_EXIT_OK);
    assert_non_null(strstr(err, "rejected samples: 0 non-finite, 0 negative"));
    assert_null(strstr(err, "warning"));
    free(out);
    free(err);
}

static void test_cli_describe(void **state)
{
    (void)state;
    char scene[CLI_PATH_MAX];
    snprintf(scene, sizeof scene, "%s/tests/scenes/caustic/scene.pbrt", mcs_test_source_dir());
    char *out, *err;
    assert_int_equal(cli_run((const char *[]){"--describe", scene, "--json", NULL}, &out, &err),
                     CLI_EXIT_OK);
    struct scene *sc = NULL;
    char serr[SCENE_ERR_LEN] = "";
    assert_int_equal(scene_load(scene, &sc, serr), MCS_OK);
    uint64_t h = 0;
    assert_int_equal(scene_content_hash(sc, &h, serr), MCS_OK);
    char hs[SCENE_HASH_STR_LEN], want[SCENE_ERR_LEN];
    scene_hash_format(h, hs);
    struct scene_needs needs;
    scene_needs_analyse(sc, &needs);
    assert_null(strpbrk(needs.why, "\"\\")); /* printed as is below: nothing to escape */
    snprintf(want, sizeof want,
             "{\"width\":%d,\"height\":%d,\"maxdepth\":%d,\"film_scale\":%.9g,"
             "\"integrator\":\"%s\",\"hash\":\"%s\",\"features_needed\":%u,"
             "\"features_why\":\"%s\"}\n",
             sc->film.xres, sc->film.yres, sc->integrator.maxdepth, (double)sc->film.scale,
             sc->integrator.name, hs, needs.features, needs.why);
    assert_string_equal(out, want);
    scene_destroy(&sc);
    free(out);
    free(err);
    /* --json alone is bad usage; --describe needs no -o */
    cli_expect((const char *[]){scene, "--json", NULL}, CLI_EXIT_USAGE, "--describe");
}

int main(void)
{
    (void)mcs_test_source_dir(); /* skip (exit 77) before cmocka starts outside ctest */
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_cli_habits),
        cmocka_unit_test(test_cli_refuses_before_render),
        cmocka_unit_test(test_cli_rejected_summary),
        cmocka_unit_test(test_cli_describe),
    };
    return mcs_test_run_in_tmpdir("render_cli", tests, sizeof tests / sizeof *tests);
}
