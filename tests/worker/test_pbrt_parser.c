/*
 * test_pbrt_parser: the pbrt-v3 scene loader on small scenes written to temporary files.
 *
 * Malformed inputs each assert their mcs_result and the "file:line:column" of the message;
 * warnings are captured from mcs_log into a memory stream and asserted by file:line. Positive
 * cases pin pbrt-v3's semantics: column-major Transform that replaces the CTM, post-multiplied
 * Translate/Rotate, LookAt, the camera's screen window, named-material scoping, bracket-less
 * values, Include relative to the including file, and pbrt-v3's defaults. Numbers that do not
 * fit a finite float, negative or infinite light power and non-regular files (FIFO, directory,
 * device) are refused at their file:line; non-path integrators warn once; the content hash
 * follows the files' bytes and names.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include <stb_image_write.h>

#include "mcs_log.h"
#include "mcs_test.h"
#include "scene.h"

#define TEST_PATH_MAX 512
#define TEST_DIR_MAX  64 /* mkdtemp template: short, so paths below never truncate */
#define TEST_TOL      1e-5

static char test_dir[TEST_DIR_MAX]; /* one temporary directory for the whole run */
static char test_err[SCENE_ERR_LEN];
static char *test_log; /* captured warnings of the last load */
static size_t test_log_len;

/* Write `text` to test_dir/name (creating one level of sub-directory) and return its path. */
static const char *test_write(const char *name, const char *text)
{
    static char path[TEST_PATH_MAX];
    char dir[TEST_PATH_MAX];
    snprintf(path, sizeof(path), "%s/%s", test_dir, name);
    snprintf(dir, sizeof(dir), "%s", path);
    char *slash = strrchr(dir, '/');
    *slash = '\0';
    mkdir(dir, 0700);
    FILE *f = fopen(path, "w");
    assert_non_null(f);
    fputs(text, f);
    fclose(f);
    return path;
}

/* Load text written as `name`; warnings land in test_log. */
static mcs_result test_load_as(const char *name, const char *text, struct scene **s)
{
    const char *path = test_write(name, text);
    free(test_log);
    test_log = NULL;
    FILE *log = open_memstream(&test_log, &test_log_len);
    assert_non_null(log);
    mcs_log_set_stream(log);
    test_err[0] = '\0';
    mcs_result r = scene_load(path, s, test_err);
    mcs_log_set_stream(stderr);
    fclose(log);
    return r;
}

static mcs_result test_load(const char *text, struct scene **s)
{
    return test_load_as("t.pbrt", text, s);
}

/* The load fails with `code` and its message names t.pbrt at `where` ("line:col:"). */
static void test_expect_error(const char *text, mcs_result code, const char *where)
{
    struct scene *s = NULL;
    mcs_result r = test_load(text, &s);
    char want[TEST_PATH_MAX];
    snprintf(want, sizeof(want), "t.pbrt:%s error:", where);
    if (r != code || !strstr(test_err, want))
        fail_msg("want %s at \"%s\", got %s: %s", mcs_errname(code), want, mcs_errname(r),
                 test_err);
    assert_null(s);
}

static struct scene *test_load_ok(const char *text)
{
    struct scene *s = NULL;
    mcs_result r = test_load(text, &s);
    if (r != MCS_OK)
        fail_msg("load failed: %s: %s", mcs_errname(r), test_err);
    return s;
}

#define WORLD(body) "WorldBegin\n" body "WorldEnd\n"

static void scene_destroy_ok(struct scene *s)
{
    assert_non_null(s);
    scene_destroy(&s);
}

/* ---- malformed inputs ---------------------------------------------------------------------- */

static void test_unterminated_string(void **state)
{
    (void)state;
    test_expect_error("WorldBegin\nShape \"sphere\n\"float radius\" 1\nWorldEnd\n",
                      MCS_ERR_SCENE_SYNTAX, "2:7:");
    test_expect_error("WorldBegin\nShape \"sphere", MCS_ERR_SCENE_SYNTAX, "2:7:");
    assert_non_null(strstr(test_err, "unterminated string"));
}

static void test_unbalanced_brackets(void **state)
{
    (void)state;
    test_expect_error(WORLD("Shape \"sphere\" \"float radius\" [ 1\n"), MCS_ERR_SCENE_SYNTAX,
                      "3:1:");
    assert_non_null(strstr(test_err, "unbalanced '['"));
    test_expect_error("WorldBegin\n  ] \nWorldEnd\n", MCS_ERR_SCENE_SYNTAX, "2:3:");
    test_expect_error(WORLD("Shape \"sphere\" \"float radius\" [ [ 1 ] ]\n"), MCS_ERR_SCENE_SYNTAX,
                      "2:33:");
}

static void test_unknown_directive_warns(void **state)
{
    (void)state;
    struct scene *s = test_load_ok(
        "Camera \"perspective\"\nFrobnicate \"x\" [ 1 2 ] \"a\"\n" WORLD("Shape \"sphere\"\n"));
    assert_int_equal(s->num_warnings, 1);
    assert_non_null(strstr(test_log, "t.pbrt:2: unknown directive 'Frobnicate'"));
    assert_int_equal(s->num_spheres, 1);
    scene_destroy(&s);
    assert_null(s);
}

static void test_parameter_type_mismatch(void **state)
{
    (void)state;
    /* declared float, given a string: found while parsing */
    test_expect_error("Camera \"perspective\" \"float fov\" \"wide\"\n" WORLD(""),
                      MCS_ERR_SCENE_SYNTAX, "1:22:");
    /* declared string, given numbers */
    test_expect_error("Film \"image\" \"string filename\" [ 1 ]\n" WORLD(""), MCS_ERR_SCENE_SYNTAX,
                      "1:14:");
    /* well-formed, but the wrong type for the parameter */
    test_expect_error("Camera \"perspective\" \"string fov\" \"x\"\n" WORLD(""),
                      MCS_ERR_SCENE_SEMANTIC, "1:22:");
    /* rgb with two values */
    test_expect_error(WORLD("Material \"matte\"\n  \"rgb Kd\" [ 1 0 ]\n"), MCS_ERR_SCENE_SEMANTIC,
                      "3:3:");
    /* unknown type word */
    test_expect_error(WORLD("Shape \"sphere\" \"floaty radius\" 1\n"), MCS_ERR_SCENE_SYNTAX,
                      "2:16:");
    /* integer parameter with a fractional value */
    test_expect_error("Integrator \"path\" \"integer maxdepth\" 2.5\n" WORLD(""),
                      MCS_ERR_SCENE_SEMANTIC, "1:19:");
}

static void test_missing_include(void **state)
{
    (void)state;
    test_expect_error("WorldBegin\n  Include \"nope/missing.pbrt\"\nWorldEnd\n", MCS_ERR_NOT_FOUND,
                      "2:3:");
    assert_non_null(strstr(test_err, "missing.pbrt"));
}

static void test_include_recursion_limit(void **state)
{
    (void)state;
    test_write("self.pbrt", "# includes itself\nInclude \"self.pbrt\"\n");
    struct scene *s = NULL;
    mcs_result r = test_load(WORLD("Include \"self.pbrt\"\n"), &s);
    assert_int_equal(r, MCS_ERR_TOO_BIG);
    assert_null(s);
    assert_non_null(strstr(test_err, "self.pbrt:2:1: error: Include nested deeper"));
}

static void test_world_end_missing(void **state)
{
    (void)state;
    test_expect_error("WorldBegin\nShape \"sphere\"\n", MCS_ERR_SCENE_SEMANTIC, "3:1:");
    assert_non_null(strstr(test_err, "WorldEnd missing"));
    test_expect_error("Camera \"perspective\"\n", MCS_ERR_SCENE_SEMANTIC, "2:1:");
}

static void test_bad_numbers(void **state)
{
    (void)state;
    test_expect_error(WORLD("Translate 1 2 3x\n"), MCS_ERR_SCENE_SYNTAX, "2:15:");
    assert_non_null(strstr(test_err, "malformed number '3x'"));
    test_expect_error(WORLD("Translate 1 2.0.1 3\n"), MCS_ERR_SCENE_SYNTAX, "2:13:");
    test_expect_error(WORLD("Translate 0x10 0 0\n"), MCS_ERR_SCENE_SYNTAX, "2:11:");
    test_expect_error(WORLD("Translate - 0 0\n"), MCS_ERR_SCENE_SYNTAX, "2:11:");
    test_expect_error(WORLD("Translate 1e999 0 0\n"), MCS_ERR_SCENE_SYNTAX, "2:11:");
    test_expect_error(WORLD("Translate 1 2\nShape \"sphere\"\n"), MCS_ERR_SCENE_SYNTAX, "3:1:");
}

static void test_block_mismatch(void **state)
{
    (void)state;
    test_expect_error(WORLD("Shape \"sphere\"\n  AttributeEnd\n"), MCS_ERR_SCENE_SEMANTIC, "3:3:");
    assert_non_null(strstr(test_err, "AttributeEnd without a matching AttributeBegin"));
    test_expect_error(WORLD("AttributeBegin\nTransformEnd\n"), MCS_ERR_SCENE_SEMANTIC, "3:1:");
    assert_non_null(strstr(test_err, "line 2"));
}

static void test_undefined_names(void **state)
{
    (void)state;
    test_expect_error(WORLD("NamedMaterial \"ghost\"\n"), MCS_ERR_SCENE_SEMANTIC, "2:1:");
    test_expect_error(WORLD("Material \"matte\" \"texture Kd\" \"ghost\"\n"),
                      MCS_ERR_SCENE_SEMANTIC, "2:18:");
    test_expect_error(WORLD("MakeNamedMaterial \"m\" \"rgb Kd\" [ 1 1 1 ]\n"),
                      MCS_ERR_SCENE_SEMANTIC, "2:1:");
    /* Names defined inside an attribute block go out of scope at its end (pbrt-v3) */
    test_expect_error(WORLD("AttributeBegin\nMakeNamedMaterial \"in\" \"string type\" "
                            "\"matte\"\nAttributeEnd\nNamedMaterial \"in\"\n"),
                      MCS_ERR_SCENE_SEMANTIC, "5:1:");
}

static void test_missing_files(void **state)
{
    (void)state;
    test_expect_error(WORLD("Shape \"plymesh\" \"string filename\" \"none.ply\"\n"),
                      MCS_ERR_NOT_FOUND, "2:1:");
    test_expect_error(WORLD("Texture \"t\" \"spectrum\" \"imagemap\" \"string filename\" "
                            "\"none.png\"\n"),
                      MCS_ERR_NOT_FOUND, "2:1:");
    struct scene *s = NULL;
    char path[TEST_PATH_MAX];
    snprintf(path, sizeof(path), "%s/does-not-exist.pbrt", test_dir);
    assert_int_equal(scene_load(path, &s, test_err), MCS_ERR_NOT_FOUND);
    assert_null(s);
    assert_non_null(strstr(test_err, "does-not-exist.pbrt"));
    assert_int_equal(scene_load(NULL, &s, NULL), MCS_ERR_INVALID_ARGUMENT);
}

static void test_bad_mesh(void **state)
{
    (void)state;
    test_expect_error(WORLD("Shape \"trianglemesh\" \"point P\" [ 0 0 0 1 0 0 0 1 0 0 0 1 ] "
                            "\"integer indices\" [ 0 1 4 ]\n"),
                      MCS_ERR_SCENE_SEMANTIC, "2:1:");
    test_expect_error(WORLD("Shape \"trianglemesh\" \"point P\" [ 0 0 0 1 0 0 0 1 0 0 0 1 ] "
                            "\"integer indices\" [ 0 1 2 3 ]\n"),
                      MCS_ERR_SCENE_SEMANTIC, "2:60:");
}

/* ---- positive cases ------------------------------------------------------------------------ */

static void test_defaults(void **state)
{
    (void)state;
    struct scene *s = test_load_ok(WORLD("Shape \"sphere\"\n"));
    assert_int_equal(s->integrator.maxdepth, SCENE_DEFAULT_MAXDEPTH);
    assert_int_equal(s->integrator.maxdepth, 5);
    assert_int_equal(s->integrator.spp, SCENE_DEFAULT_SPP);
    assert_int_equal(s->film.xres, 1280);
    assert_int_equal(s->film.yres, 720);
    assert_float_equal(s->film.scale, 1.0f, TEST_TOL);
    assert_string_equal(s->film.filename, "pbrt.exr");
    assert_float_equal(s->camera.fov_deg, 90.0f, TEST_TOL);
    /* landscape: [-a, a] x [-1, 1] */
    assert_float_equal(s->camera.screen_window[1], 1280.0f / 720.0f, TEST_TOL);
    assert_float_equal(s->camera.screen_window[3], 1.0f, TEST_TOL);
    /* the sphere got pbrt-v3's default material */
    assert_int_equal(s->spheres[0].material, 0);
    assert_int_equal(s->materials[0].type, SCENE_MATERIAL_MATTE);
    assert_float_equal(s->materials[0].kd.value.y, 0.5f, TEST_TOL);
    assert_float_equal(s->spheres[0].radius, 1.0f, TEST_TOL);
    assert_int_equal(s->flags & SCENE_HAS_SPHERES, SCENE_HAS_SPHERES);
    assert_int_equal(s->num_warnings, 1); /* no Camera directive */
    scene_destroy(&s);
}

static void test_bracketless_values_and_numbers(void **state)
{
    (void)state;
    struct scene *s = test_load_ok(
        "# comment line\n"
        "Integrator \"path\" \"integer maxdepth\" 20 # trailing comment\n"
        "Film \"image\" \"integer xresolution\" 720 \"integer yresolution\" [1280]\n"
        "  \"string filename\" \"out.exr\" \"float scale\" 1.5\n"
        "Sampler \"halton\" \"integer pixelsamples\" [ 64 ]\n"
        "Camera \"perspective\" \"float fov\" 35\n" WORLD(
            "Material \"metal\" \"bool remaproughness\" \"false\"\n"
            "Shape \"trianglemesh\" \"point P\" [ -4.37114e-008 -0 0 1 0 .5 0 1e+000 0 ]\n"));
    assert_int_equal(s->integrator.maxdepth, 20);
    assert_int_equal(s->integrator.spp, 64);
    assert_int_equal(s->film.xres, 720);
    assert_int_equal(s->film.yres, 1280);
    assert_string_equal(s->film.filename, "out.exr");
    assert_float_equal(s->film.scale, 1.5f, TEST_TOL);
    assert_float_equal(s->camera.fov_deg, 35.0f, TEST_TOL);
    /* portrait: fov on the shorter (x) axis: [-1, 1] x [-1/a, 1/a] */
    assert_float_equal(s->camera.screen_window[0], -1.0f, TEST_TOL);
    assert_float_equal(s->camera.screen_window[3], 1280.0f / 720.0f, TEST_TOL);
    assert_int_equal(s->num_meshes, 1);
    const struct scene_mesh *m = &s->meshes[0];
    assert_int_equal(m->num_triangles, 1); /* three points, no indices: pbrt-v3's one triangle */
    assert_float_equal(m->positions[0].x, -4.37114e-8f, 1e-12);
    assert_float_equal(m->positions[1].z, 0.5f, TEST_TOL);
    assert_float_equal(m->positions[2].y, 1.0f, TEST_TOL);
    assert_null(m->uvs);
    assert_null(m->normals);
    const struct scene_material *mt = &s->materials[m->material];
    assert_int_equal(mt->type, SCENE_MATERIAL_METAL);
    assert_false(mt->remap_roughness);
    assert_float_equal(mt->uroughness.value, SCENE_METAL_ROUGHNESS, TEST_TOL);
    assert_float_equal(mt->eta.value.x, SCENE_COPPER_ETA_R, TEST_TOL);
    scene_destroy(&s);
}

/* Before Camera, Transform gives world→camera; its 16 numbers are column-major. */
static void test_camera_transform(void **state)
{
    (void)state;
    struct scene *s = test_load_ok("Transform [ 1 -0 -0 -0 -0 1 -0 -0 -0 -0 -1 -0 -0 -1 6.8 1]\n"
                                   "Camera \"perspective\" \"float fov\" [ 19.5 ]\n" WORLD(""));
    const struct mat4 *w2c = &s->camera.world_to_camera;
    assert_float_equal(w2c->m[1][3], -1.0, TEST_TOL);
    assert_float_equal(w2c->m[2][3], 6.8, TEST_TOL);
    assert_float_equal(w2c->m[2][2], -1.0, TEST_TOL);
    assert_float_equal(w2c->m[3][2], 0.0, TEST_TOL);
    struct vec3 eye = m4_point(&s->camera.camera_to_world, v3(0, 0, 0));
    struct vec3 fwd = m4_vector(&s->camera.camera_to_world, v3(0, 0, 1));
    assert_float_equal(eye.y, 1.0f, TEST_TOL);
    assert_float_equal(eye.z, 6.8f, TEST_TOL);
    assert_float_equal(fwd.z, -1.0f, TEST_TOL);
    scene_destroy(&s);
}

static void test_look_at(void **state)
{
    (void)state;
    struct scene *s = test_load_ok("LookAt 0 0 -5  0 0 0  0 1 0\nCamera \"perspective\"\n" WORLD(
        "AttributeBegin\nCoordSysTransform \"camera\"\nShape \"sphere\"\nAttributeEnd\n"));
    const struct mat4 *c2w = &s->camera.camera_to_world;
    struct vec3 eye = m4_point(c2w, v3(0, 0, 0));
    struct vec3 fwd = m4_vector(c2w, v3(0, 0, 1));
    struct vec3 right = m4_vector(c2w, v3(1, 0, 0));
    struct vec3 up = m4_vector(c2w, v3(0, 1, 0));
    assert_float_equal(eye.z, -5.0f, TEST_TOL);
    assert_float_equal(fwd.z, 1.0f, TEST_TOL);
    assert_float_equal(right.x, 1.0f, TEST_TOL); /* cross(up, dir) as pbrt-v3 */
    assert_float_equal(up.y, 1.0f, TEST_TOL);
    /* the "camera" coordinate system is camera→world */
    assert_float_equal(s->spheres[0].center.z, -5.0f, TEST_TOL);
    scene_destroy(&s);
}

static void test_world_transforms(void **state)
{
    (void)state;
    struct scene *s = test_load_ok(WORLD(
        "AttributeBegin\n Translate 1 2 3\n"
        " TransformBegin\n  Transform [ 1 0 0 0  0 1 0 0  0 0 1 0  5 0 0 1 ]\n"
        "  Shape \"sphere\"\n TransformEnd\n"
        " Shape \"sphere\"\nAttributeEnd\n"
        "AttributeBegin\n Rotate 90 0 0 1\n Translate 1 0 0\n Shape \"sphere\"\nAttributeEnd\n"
        "AttributeBegin\n Scale 1 2 1\n Shape \"sphere\" \"float radius\" 2\nAttributeEnd\n"
        "AttributeBegin\n ConcatTransform [ 2 0 0 0  0 2 0 0  0 0 2 0  0 0 1 1 ]\n"
        " Shape \"sphere\"\nAttributeEnd\n"
        "Shape \"sphere\"\n"));
    assert_int_equal(s->num_spheres, 6);
    /* Transform replaces the CTM inside the world block */
    assert_float_equal(s->spheres[0].center.x, 5.0f, TEST_TOL);
    assert_float_equal(s->spheres[0].center.y, 0.0f, TEST_TOL);
    /* TransformEnd restored Translate 1 2 3 */
    assert_float_equal(s->spheres[1].center.z, 3.0f, TEST_TOL);
    /* post-multiplied: R(90°, z)·T(1,0,0) puts the origin at (0, 1, 0) */
    assert_float_equal(s->spheres[2].center.x, 0.0f, TEST_TOL);
    assert_float_equal(s->spheres[2].center.y, 1.0f, TEST_TOL);
    assert_true(s->spheres[2].uniform);
    /* non-uniform scale: intersect in object space */
    assert_false(s->spheres[3].uniform);
    /* ConcatTransform: uniform scale 2 with translation (0, 0, 1) */
    assert_true(s->spheres[4].uniform);
    assert_float_equal(s->spheres[4].world_radius, 2.0f, TEST_TOL);
    assert_float_equal(s->spheres[4].center.z, 1.0f, TEST_TOL);
    /* AttributeEnd restored the identity */
    assert_float_equal(s->spheres[0].radius, 1.0f, TEST_TOL);
    struct scene_sphere *last = &s->spheres[4];
    (void)last;
    scene_destroy(&s);
}

static void test_named_materials(void **state)
{
    (void)state;
    struct scene *s = test_load_ok(
        WORLD("MakeNamedMaterial \"red\" \"string type\" [ \"matte\" ] \"rgb Kd\" [ 1 0 0 ]\n"
              "MakeNamedMaterial \"glass\" \"string type\" \"glass\" \"float index\" 1.25\n"
              "Material \"plastic\" \"color Kd\" [.1 .1 .1] \"float roughness\" .2\n"
              "Shape \"sphere\"\n"
              "NamedMaterial \"red\"\nShape \"sphere\"\n"
              "AttributeBegin\n NamedMaterial \"glass\"\n Shape \"sphere\"\nAttributeEnd\n"
              "Shape \"sphere\"\n"));
    const struct scene_material *m0 = &s->materials[s->spheres[0].material];
    const struct scene_material *m1 = &s->materials[s->spheres[1].material];
    const struct scene_material *m2 = &s->materials[s->spheres[2].material];
    const struct scene_material *m3 = &s->materials[s->spheres[3].material];
    assert_int_equal(m0->type, SCENE_MATERIAL_PLASTIC);
    assert_float_equal(m0->kd.value.x, 0.1f, TEST_TOL);
    assert_float_equal(m0->ks.value.x, SCENE_PLASTIC_KS, TEST_TOL);
    assert_float_equal(m0->uroughness.value, 0.2f, TEST_TOL);
    assert_float_equal(m0->vroughness.value, 0.2f, TEST_TOL);
    assert_true(m0->remap_roughness);
    assert_null(m0->name);
    assert_string_equal(m1->name, "red");
    assert_float_equal(m1->kd.value.x, 1.0f, TEST_TOL);
    assert_float_equal(m1->kd.value.y, 0.0f, TEST_TOL);
    assert_int_equal(m2->type, SCENE_MATERIAL_GLASS);
    assert_float_equal(m2->index.value, 1.25f, TEST_TOL);
    assert_float_equal(m2->kt.value.z, 1.0f, TEST_TOL);
    assert_ptr_equal(m3, m1); /* AttributeEnd restored "red" */
    assert_int_equal(s->flags & SCENE_HAS_SPECULAR, SCENE_HAS_SPECULAR);
    scene_destroy(&s);
}

static void test_material_defaults(void **state)
{
    (void)state;
    struct scene *s = test_load_ok(WORLD(
        "Material \"uber\" \"float index\" 1\nShape \"sphere\"\n"
        "Material \"substrate\" \"float uroughness\" 0.3\nShape \"sphere\"\n"
        "Material \"metal\" \"float roughness\" 0.2 \"float vroughness\" 0.4\nShape \"sphere\"\n"
        "Material \"mirror\"\nShape \"sphere\"\n"
        "Material \"fourier\" \"string bsdffile\" \"x.bsdf\"\nShape \"sphere\"\n"));
    const struct scene_material *uber = &s->materials[s->spheres[0].material];
    const struct scene_material *sub = &s->materials[s->spheres[1].material];
    const struct scene_material *metal = &s->materials[s->spheres[2].material];
    const struct scene_material *mirror = &s->materials[s->spheres[3].material];
    const struct scene_material *fourier = &s->materials[s->spheres[4].material];
    assert_float_equal(uber->index.value, 1.0f, TEST_TOL);
    assert_float_equal(uber->kd.value.x, SCENE_UBER_KD, TEST_TOL);
    assert_float_equal(uber->opacity.value.x, 1.0f, TEST_TOL);
    assert_float_equal(uber->uroughness.value, SCENE_UBER_ROUGHNESS, TEST_TOL);
    assert_float_equal(sub->uroughness.value, 0.3f, TEST_TOL);
    assert_float_equal(sub->vroughness.value, SCENE_SUBSTRATE_ROUGHNESS, TEST_TOL);
    assert_float_equal(metal->uroughness.value, 0.2f, TEST_TOL);
    assert_float_equal(metal->vroughness.value, 0.4f, TEST_TOL);
    assert_float_equal(mirror->kr.value.x, SCENE_MIRROR_KR, TEST_TOL);
    assert_int_equal(fourier->type, SCENE_MATERIAL_MATTE);
    assert_non_null(strstr(test_log, "t.pbrt:10: material \"fourier\" is not supported"));
    scene_destroy(&s);
}

static void test_include_relative(void **state)
{
    (void)state;
    test_write("sub/inc.pbrt", "MakeNamedMaterial \"fromsub\" \"string type\" \"matte\"\n"
                               "Include \"deeper/inner.pbrt\"\n");
    test_write("sub/deeper/inner.pbrt", "Shape \"sphere\" \"float radius\" 3\n");
    struct scene *s = test_load_ok(WORLD("Include \"sub/inc.pbrt\"\nNamedMaterial \"fromsub\"\n"
                                         "Shape \"sphere\"\n"));
    assert_int_equal(s->num_spheres, 2);
    assert_float_equal(s->spheres[0].radius, 3.0f, TEST_TOL);
    assert_string_equal(s->materials[s->spheres[1].material].name, "fromsub");
    scene_destroy(&s);
    /* an error inside an included file names that file */
    test_write("sub/bad.pbrt", "\n  Translate 1 x 2\n");
    struct scene *t = NULL;
    assert_int_equal(test_load(WORLD("Include \"sub/bad.pbrt\"\n"), &t), MCS_ERR_SCENE_SYNTAX);
    assert_non_null(strstr(test_err, "sub/bad.pbrt:2:15: error:"));
}

static void test_lights(void **state)
{
    (void)state;
    struct scene *s = test_load_ok(WORLD(
        "LightSource \"spot\" \"point from\" [ 0 5 0 ] \"point to\" [ 0 0 0 ] \"rgb I\" [ 2 2 2 ]\n"
        "AttributeBegin\nTranslate 1 0 0\n"
        "LightSource \"distant\" \"point from\" [ 0 0 0 ] \"point to\" [ 0 0 -1 ] "
        "\"color scale\" [ 3 3 3 ]\nAttributeEnd\n"
        "LightSource \"infinite\" \"rgb L\" [ .1 .1 .1 ] \"float scale\" 2 \"integer nsamples\" 8\n"
        "LightSource \"point\" \"point from\" [ 1 2 3 ]\n"
        "LightSource \"goniometric\"\n"
        "AttributeBegin\nAreaLightSource \"diffuse\" \"rgb L\" [ 4 4 4 ] \"bool twosided\" true\n"
        "ReverseOrientation\nShape \"sphere\"\nAttributeEnd\nShape \"sphere\"\n"));
    assert_int_equal(s->num_lights, 4);
    const struct scene_light *spot = &s->lights[0], *dist = &s->lights[1];
    const struct scene_light *inf = &s->lights[2], *pt = &s->lights[3];
    assert_int_equal(spot->type, SCENE_LIGHT_SPOT);
    assert_float_equal(spot->spot.direction.y, -1.0f, TEST_TOL);
    assert_float_equal(spot->spot.coneangle_deg, 30.0f, TEST_TOL);
    assert_float_equal(spot->spot.conedelta_deg, 5.0f, TEST_TOL);
    assert_float_equal(spot->spot.cos_falloff_start, cosf(25.0f * (float)VM_PI / 180.0f), TEST_TOL);
    assert_float_equal(spot->spot.I.x, 2.0f, TEST_TOL);
    assert_int_equal(dist->type, SCENE_LIGHT_DISTANT);
    assert_float_equal(dist->distant.direction.z, 1.0f, TEST_TOL); /* towards the light */
    assert_float_equal(dist->distant.L.x, 3.0f, TEST_TOL);
    assert_int_equal(inf->type, SCENE_LIGHT_INFINITE);
    assert_float_equal(inf->infinite.L.y, 0.2f, TEST_TOL);
    assert_null(inf->infinite.env_map);
    assert_int_equal(inf->infinite.nsamples, 8);
    assert_float_equal(pt->point.position.z, 3.0f, TEST_TOL);
    assert_non_null(strstr(test_log, "t.pbrt:9: LightSource \"goniometric\""));
    assert_int_equal(s->num_spheres, 2);
    assert_true(s->spheres[0].emission.present);
    assert_true(s->spheres[0].emission.two_sided);
    assert_true(s->spheres[0].reverse_orientation);
    assert_float_equal(s->spheres[0].emission.L.x, 4.0f, TEST_TOL);
    assert_false(s->spheres[1].emission.present); /* AttributeEnd ended the area light */
    assert_false(s->spheres[1].reverse_orientation);
    assert_int_equal(s->num_area_emitters, 1);
    uint32_t want = SCENE_HAS_AREA_LIGHTS | SCENE_HAS_INFINITE_LIGHT | SCENE_HAS_DELTA_LIGHTS |
                    SCENE_HAS_SPHERES | SCENE_HAS_TWO_SIDED_EMITTERS;
    assert_int_equal(s->flags & want, want);
    assert_int_equal(s->flags & SCENE_HAS_ENV_MAP, 0);
    scene_destroy(&s);
}

static void test_mesh_orientation_and_world_space(void **state)
{
    (void)state;
    struct scene *s = test_load_ok(WORLD(
        "AttributeBegin\nTranslate 0 0 2\nScale -1 1 1\n"
        "Shape \"trianglemesh\" \"point P\" [ 0 0 0 1 0 0 0 1 0 ] \"integer indices\" [ 0 1 2 ]\n"
        "  \"normal N\" [ 0 0 1 0 0 1 0 0 1 ] \"float uv\" [ 0 0 1 0 0 1 ]\nAttributeEnd\n"
        "ReverseOrientation\n"
        "Shape \"trianglemesh\" \"point P\" [ 0 0 0 1 0 0 0 1 0 ] \"integer indices\" [ 0 1 2 ]\n"
        "  \"float uv\" [ 0 0 1 0 ]\n"));
    const struct scene_mesh *a = &s->meshes[0], *b = &s->meshes[1];
    assert_float_equal(a->positions[1].x, -1.0f, TEST_TOL);
    assert_float_equal(a->positions[1].z, 2.0f, TEST_TOL);
    assert_float_equal(a->positions[3].x, 0.0f, 0.0); /* the zeroed Embree pad element */
    assert_float_equal(a->normals[0].z, 1.0f, TEST_TOL);
    assert_float_equal(a->uvs[1].x, 1.0f, TEST_TOL);
    assert_true(a->swaps_handedness);
    assert_false(a->reverse_orientation);
    assert_true(a->flip_normal);
    assert_true(b->reverse_orientation);
    assert_true(b->flip_normal);
    assert_null(b->uvs); /* wrong count: warned and dropped */
    assert_non_null(strstr(test_log, "t.pbrt:9: trianglemesh \"uv\" has 4 values"));
    assert_int_equal(s->num_triangles, 2);
    scene_destroy(&s);
}

static void test_textures(void **state)
{
    (void)state;
    struct scene *s = test_load_ok(WORLD(
        "Texture \"checks\" \"spectrum\" \"checkerboard\" \"float uscale\" [20] \"float vscale\" "
        "[20]\n  \"rgb tex1\" [ 1 0 0 ] \"rgb tex2\" [ 0 0 1 ]\n"
        "Texture \"bump\" \"float\" \"constant\" \"float value\" 0.25\n"
        "Texture \"marble\" \"color\" \"marble\"\n"
        "Material \"substrate\" \"texture Kd\" \"checks\" \"texture bumpmap\" \"bump\"\n"
        "  \"texture uroughness\" \"bump\" \"spectrum Ks\" [ 300 .3 800 .4 ]\n"
        "Shape \"sphere\"\n"
        "Material \"matte\" \"spectrum Kd\" \"metal-Cu.spd\"\n"));
    assert_int_equal(s->num_textures, 3);
    const struct scene_material *m = &s->materials[s->spheres[0].material];
    assert_int_equal(m->kd.texture, 0);
    assert_true(m->has_bumpmap);
    assert_int_equal(m->uroughness.texture, 1);
    assert_float_equal(m->ks.value.x, SCENE_SUBSTRATE_KS, TEST_TOL); /* spectrum: default kept */
    /* checkerboard: floor(20u) + floor(20v) even → tex1 */
    struct vec3 c = texture_eval(s->textures, m->kd, (struct vec2){0.01f, 0.01f});
    assert_float_equal(c.x, 1.0f, TEST_TOL);
    c = texture_eval(s->textures, m->kd, (struct vec2){0.06f, 0.01f});
    assert_float_equal(c.z, 1.0f, TEST_TOL);
    assert_float_equal(texture_eval_float(s->textures, m->uroughness, (struct vec2){0, 0}), 0.25f,
                       TEST_TOL);
    assert_non_null(strstr(test_log, "t.pbrt:5: texture class \"marble\""));
    assert_non_null(strstr(test_log, "t.pbrt:6: bumpmap ignored"));
    assert_non_null(strstr(test_log, "t.pbrt:7: \"spectrum Ks\": spectral values"));
    assert_non_null(strstr(test_log, "t.pbrt:9: \"spectrum Kd\": spectral values"));
    assert_int_equal(s->flags & SCENE_HAS_TEXTURES, SCENE_HAS_TEXTURES);
    scene_destroy(&s);
}

static void test_unused_parameter_warns(void **state)
{
    (void)state;
    struct scene *s = test_load_ok("Camera \"perspective\" \"float lensradius\" 0.1\n" WORLD(
        "Shape \"sphere\" \"float radius\" 1 \"float wobble\" 3\n"
        "Shape \"disk\"\nShape \"sphere\" \"float zmax\" 0.5\n"));
    assert_int_equal(s->num_warnings, 4);
    assert_non_null(strstr(test_log, "t.pbrt:1: Camera: parameter \"float lensradius\" ignored"));
    assert_non_null(strstr(test_log, "t.pbrt:3: Shape: parameter \"float wobble\" ignored"));
    assert_non_null(strstr(test_log, "t.pbrt:4: Shape \"disk\" is not supported"));
    assert_non_null(strstr(test_log, "t.pbrt:5: partial spheres"));
    assert_int_equal(s->num_spheres, 2);
    scene_destroy(&s);
}

static void test_srgb_and_image_lookup(void **state)
{
    (void)state;
    assert_float_equal(texture_srgb_to_linear(0.0f), 0.0f, TEST_TOL);
    assert_float_equal(texture_srgb_to_linear(1.0f), 1.0f, TEST_TOL);
    assert_float_equal(texture_srgb_to_linear(0.5f), 0.214041f, 1e-5);
    assert_float_equal(texture_srgb_to_linear(0.04f), 0.04f / 12.92f, 1e-7);
    /* a 1×2 image: row 0 (top of the file) is v = 1, as pbrt-v3 flips images */
    float px[6] = {1, 1, 1, 0, 0, 0};
    struct texture_image img = {1, 2, px};
    assert_float_equal(texture_image_lookup(&img, 0.5f, 0.75f).x, 1.0f, TEST_TOL);
    assert_float_equal(texture_image_lookup(&img, 0.5f, 0.25f).x, 0.0f, TEST_TOL);
    assert_float_equal(texture_image_lookup(&img, 0.5f, 0.5f).x, 0.5f, TEST_TOL);
    assert_float_equal(texture_image_lookup(&img, 7.5f, -0.75f).x, 0.0f, TEST_TOL); /* repeat */
    /* lat-long maps are not flipped: row 0 is theta = 0 */
    assert_float_equal(texture_image_lookup_latlong(&img, 0.5f, 0.25f).x, 1.0f, TEST_TOL);
    assert_float_equal(texture_image_lookup(&img, NAN, 0.5f).x, 0.0f, 0.0);
}

/* 8-bit PNG and TGA files decode through the sRGB curve (pbrt-v3's "gamma" default for those
 * extensions), "bool gamma" "false" turns it off, and row 0 of the file is v = 1. */
static void test_imagemap_files(void **state)
{
    (void)state;
    /* 1 × 2 pixels: top row code 128 grey, bottom row black */
    static const unsigned char px[6] = {128, 128, 128, 0, 0, 0};
    char png[TEST_PATH_MAX], tga[TEST_PATH_MAX];
    snprintf(png, sizeof(png), "%s/img.png", test_dir);
    snprintf(tga, sizeof(tga), "%s/img.tga", test_dir);
    assert_true(stbi_write_png(png, 1, 2, 3, px, 3));
    assert_true(stbi_write_tga(tga, 1, 2, 3, px));
    struct scene *s = test_load_ok(
        WORLD("Texture \"p\" \"spectrum\" \"imagemap\" \"string filename\" \"img.png\" "
              "\"bool trilinear\" \"true\"\n"
              "Texture \"t\" \"color\" \"imagemap\" \"string filename\" [ \"img.tga\" ] "
              "\"float scale\" 2\n"
              "Texture \"lin\" \"spectrum\" \"imagemap\" \"string filename\" \"img.png\" "
              "\"bool gamma\" false \"float udelta\" 0.5\n"
              "Texture \"f\" \"float\" \"imagemap\" \"string filename\" \"img.png\"\n"
              "Texture \"unused\" \"spectrum\" \"imagemap\" \"string filename\" \"img.png\"\n"
              "Material \"matte\" \"texture Kd\" \"p\" \"texture sigma\" \"f\"\n"
              "Material \"substrate\" \"texture Kd\" \"t\" \"texture Ks\" \"lin\"\n"));
    assert_int_equal(s->num_textures, 5);
    /* referenced image maps are decoded; an unreferenced one never is */
    assert_non_null(s->textures[0].image);
    assert_null(s->textures[4].image);
    assert_int_equal(s->textures[4].type, TEXTURE_CONSTANT);
    assert_int_equal(s->num_warnings, 1); /* no Camera */
    float srgb = texture_srgb_to_linear(128.0f / 255.0f);
    struct vec2 top = {0.5f, 0.75f}, bottom = {0.5f, 0.25f};
    struct texture_ref p = {0, {0, 0, 0}}, t = {1, {0, 0, 0}}, lin = {2, {0, 0, 0}};
    struct texture_fref f = {3, 0};
    assert_float_equal(texture_eval(s->textures, p, top).x, srgb, 1e-6);
    assert_float_equal(texture_eval(s->textures, p, bottom).x, 0.0f, 1e-6);
    assert_float_equal(texture_eval(s->textures, t, top).y, 2.0f * srgb, 1e-6);
    assert_float_equal(texture_eval(s->textures, lin, top).z, 128.0f / 255.0f, 1e-6);
    assert_float_equal(texture_eval_float(s->textures, f, top), srgb, 1e-5);
    scene_destroy(&s);
    /* a file that is not an image: reported at its Texture line once decoding ran */
    test_write("notimg.png", "hello");
    test_expect_error(WORLD("Texture \"p\" \"spectrum\" \"imagemap\" \"string filename\" "
                            "\"notimg.png\"\nMaterial \"matte\" \"texture Kd\" \"p\"\n"),
                      MCS_ERR_FILE_FORMAT, "2:1:");
}

/* Numbers beyond FLT_MAX (finite as double, Inf as float) and products that overflow float. */
static void test_numbers_beyond_float(void **state)
{
    (void)state;
    test_expect_error(WORLD("Translate 1e39 0 0\n"), MCS_ERR_SCENE_SYNTAX, "2:11:");
    assert_non_null(strstr(test_err, "'1e39' is outside the float range"));
    test_expect_error(WORLD("Scale 1 -1e300 1\n"), MCS_ERR_SCENE_SYNTAX, "2:9:");
    test_expect_error(WORLD("LightSource \"point\" \"rgb I\" [1e39 1 1]\n"), MCS_ERR_SCENE_SYNTAX,
                      "2:30:");
    test_expect_error(WORLD("ConcatTransform [1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 4e38]\n"),
                      MCS_ERR_SCENE_SYNTAX, "2:48:");
    test_expect_error(
        WORLD("AreaLightSource \"diffuse\" \"rgb L\" [1 1 1] \"float scale\" 1e40\n"),
        MCS_ERR_SCENE_SYNTAX, "2:57:");
    /* each number fits, their product does not: refused at the directive */
    test_expect_error(WORLD("Scale 1e30 1 1\nScale 1e30 1 1\n"), MCS_ERR_SCENE_SEMANTIC, "3:1:");
    assert_non_null(strstr(test_err, "leaves the float range"));
    test_expect_error(WORLD("Transform [1e38 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1]\n"
                            "ConcatTransform [10 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1]\n"),
                      MCS_ERR_SCENE_SEMANTIC, "3:1:");
    test_expect_error(WORLD("LightSource \"point\" \"rgb I\" [1e30 1 1] \"float scale\" 1e30\n"),
                      MCS_ERR_SCENE_SEMANTIC, "2:1:");
    assert_non_null(strstr(test_err, "finite and non-negative"));
    /* the largest float is still a number */
    scene_destroy_ok(test_load_ok(WORLD("Translate 3.4e38 0 0\n")));
}

/* Negative light power is an error at the light's directive (it is not physical). */
static void test_negative_lights(void **state)
{
    (void)state;
    test_expect_error(WORLD("LightSource \"point\" \"rgb I\" [1 -1 1]\n"), MCS_ERR_SCENE_SEMANTIC,
                      "2:1:");
    assert_non_null(strstr(test_err, "\"I\" times \"scale\" is (1 -1 1)"));
    test_expect_error(WORLD("LightSource \"distant\" \"rgb L\" [1 1 1] \"float scale\" -2\n"),
                      MCS_ERR_SCENE_SEMANTIC, "2:1:");
    test_expect_error(WORLD("AttributeBegin\nAreaLightSource \"diffuse\" \"rgb L\" [-1 0 0]\n"
                            "AttributeEnd\n"),
                      MCS_ERR_SCENE_SEMANTIC, "3:1:");
    test_expect_error(WORLD("LightSource \"infinite\" \"rgb L\" [0.5 0.5 0.5] "
                            "\"rgb scale\" [1 1 -1]\n"),
                      MCS_ERR_SCENE_SEMANTIC, "2:1:");
}

/* A named pipe, a directory or a device as Include, PLY or image: refused, never waited on. */
static void test_non_regular_files(void **state)
{
    (void)state;
    char fifo[TEST_PATH_MAX];
    snprintf(fifo, sizeof fifo, "%s/pipe.pbrt", test_dir);
    assert_int_equal(mkfifo(fifo, 0600), 0);
    test_expect_error(WORLD("Include \"pipe.pbrt\"\n"), MCS_ERR_IO, "2:1:");
    assert_non_null(strstr(test_err, "not a regular file"));
    test_expect_error(WORLD("Shape \"plymesh\" \"string filename\" \"pipe.pbrt\"\n"), MCS_ERR_IO,
                      "2:1:");
    test_expect_error(WORLD("Texture \"p\" \"spectrum\" \"imagemap\" \"string filename\" "
                            "\"pipe.pbrt\"\n"),
                      MCS_ERR_IO, "2:1:");
    test_write("sub/x.pbrt", "\n");
    test_expect_error(WORLD("Include \"sub\"\n"), MCS_ERR_IO, "2:1:");
    test_expect_error(WORLD("Include \"/dev/zero\"\n"), MCS_ERR_IO, "2:1:");
    /* the entry file itself */
    struct scene *s = NULL;
    assert_int_equal(scene_load(fifo, &s, test_err), MCS_ERR_IO);
    assert_null(s);
    unlink(fifo);
}

/* Integrators other than path/volpath are rendered by the path tracer: said once, at the line. */
static void test_integrator_warns(void **state)
{
    (void)state;
    static const char *const others[] = {"bdpt", "sppm", "directlighting", "mlt"};
    for (size_t i = 0; i < sizeof others / sizeof *others; i++) {
        char text[TEST_PATH_MAX];
        snprintf(text, sizeof text, "Camera \"perspective\"\nIntegrator \"%s\"\n" WORLD(""),
                 others[i]);
        struct scene *s = test_load_ok(text);
        char want[TEST_PATH_MAX];
        snprintf(want, sizeof want, "t.pbrt:2: integrator \"%s\" rendered by the path tracer",
                 others[i]);
        if (!test_log || !strstr(test_log, want))
            fail_msg("want \"%s\" in the log, got: %s", want, test_log ? test_log : "");
        assert_int_equal(s->num_warnings, 1);
        scene_destroy(&s);
    }
    static const char *const own[] = {"path", "volpath"};
    for (size_t i = 0; i < sizeof own / sizeof *own; i++) {
        char text[TEST_PATH_MAX];
        snprintf(text, sizeof text, "Camera \"perspective\"\nIntegrator \"%s\"\n" WORLD(""),
                 own[i]);
        struct scene *s = test_load_ok(text);
        assert_int_equal(s->num_warnings, 0);
        scene_destroy(&s);
    }
}

/* The content hash covers every opened file in order, by name relative to the scene's
   directory: the same directory copied elsewhere hashes alike; any byte or name change shows. */
static void test_content_hash(void **state)
{
    (void)state;
    static const char *const main_text = WORLD("Include \"inc/geo.pbrt\"\n");
    char p1[TEST_PATH_MAX], p2[TEST_PATH_MAX];
    snprintf(p1, sizeof p1, "%s", test_write("h1/s.pbrt", main_text)); /* creates h1/ */
    snprintf(p2, sizeof p2, "%s", test_write("h2/s.pbrt", main_text));
    test_write("h1/inc/geo.pbrt", "Shape \"sphere\"\n");
    test_write("h2/inc/geo.pbrt", "Shape \"sphere\"\n");
    struct scene *s1 = NULL, *s2 = NULL;
    assert_int_equal(scene_load(p1, &s1, test_err), MCS_OK);
    assert_int_equal(scene_load(p2, &s2, test_err), MCS_OK);
    assert_int_equal(s1->num_files, 2);
    assert_non_null(strstr(s1->files[1].path, "inc/geo.pbrt"));
    uint64_t h1 = 0, h2 = 0, h3 = 0;
    assert_int_equal(scene_content_hash(s1, &h1, test_err), MCS_OK);
    assert_int_equal(scene_content_hash(s2, &h2, test_err), MCS_OK);
    assert_true(h1 == h2);
    char str[SCENE_HASH_STR_LEN];
    scene_hash_format(h1, str);
    assert_int_equal(strlen(str), SCENE_HASH_STR_LEN - 1);
    assert_int_equal(strncmp(str, SCENE_HASH_PREFIX, strlen(SCENE_HASH_PREFIX)), 0);
    /* one byte of the included file changes the hash */
    test_write("h2/inc/geo.pbrt", "Shape \"sphere\" \n");
    assert_int_equal(scene_content_hash(s2, &h3, test_err), MCS_OK);
    assert_true(h3 != h1);
    scene_destroy(&s2);
    /* the same bytes under another name change it too (the entry file renamed, same length) */
    test_write("h2/inc/geo.pbrt", "Shape \"sphere\"\n");
    snprintf(p2, sizeof p2, "%s", test_write("h2/r.pbrt", main_text));
    assert_int_equal(scene_load(p2, &s2, test_err), MCS_OK);
    assert_int_equal(scene_content_hash(s2, &h3, test_err), MCS_OK);
    assert_true(h3 != h1);
    scene_destroy(&s2);
    /* a file gone since the load is an error naming it */
    snprintf(p2, sizeof p2, "%s/h1/inc/geo.pbrt", test_dir);
    assert_int_equal(unlink(p2), 0);
    assert_int_equal(scene_content_hash(s1, &h3, test_err), MCS_ERR_NOT_FOUND);
    assert_non_null(strstr(test_err, "geo.pbrt"));
    scene_destroy(&s1);
}

static int test_setup(void **state)
{
    (void)state;
    snprintf(test_dir, sizeof(test_dir), "/tmp/mcs_pbrt_test_XXXXXX");
    return mkdtemp(test_dir) ? 0 : -1;
}

static int test_teardown(void **state)
{
    (void)state;
    free(test_log);
    test_log = NULL;
    char cmd[TEST_DIR_MAX + 16];
    snprintf(cmd, sizeof(cmd), "rm -rf '%s'", test_dir);
    return system(cmd) == 0 ? 0 : -1;
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_unterminated_string),
        cmocka_unit_test(test_unbalanced_brackets),
        cmocka_unit_test(test_unknown_directive_warns),
        cmocka_unit_test(test_parameter_type_mismatch),
        cmocka_unit_test(test_missing_include),
        cmocka_unit_test(test_include_recursion_limit),
        cmocka_unit_test(test_world_end_missing),
        cmocka_unit_test(test_bad_numbers),
        cmocka_unit_test(test_block_mismatch),
        cmocka_unit_test(test_undefined_names),
        cmocka_unit_test(test_missing_files),
        cmocka_unit_test(test_bad_mesh),
        cmocka_unit_test(test_defaults),
        cmocka_unit_test(test_bracketless_values_and_numbers),
        cmocka_unit_test(test_camera_transform),
        cmocka_unit_test(test_look_at),
        cmocka_unit_test(test_world_transforms),
        cmocka_unit_test(test_named_materials),
        cmocka_unit_test(test_material_defaults),
        cmocka_unit_test(test_include_relative),
        cmocka_unit_test(test_lights),
        cmocka_unit_test(test_mesh_orientation_and_world_space),
        cmocka_unit_test(test_textures),
        cmocka_unit_test(test_unused_parameter_warns),
        cmocka_unit_test(test_srgb_and_image_lookup),
        cmocka_unit_test(test_imagemap_files),
        cmocka_unit_test(test_numbers_beyond_float),
        cmocka_unit_test(test_negative_lights),
        cmocka_unit_test(test_non_regular_files),
        cmocka_unit_test(test_integrator_warns),
        cmocka_unit_test(test_content_hash),
    };
    return cmocka_run_group_tests(tests, test_setup, test_teardown);
}
