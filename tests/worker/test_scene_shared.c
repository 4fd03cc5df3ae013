/*
 * test_scene_shared: every entry file of ../shared/scenes/README.md loads without error, with
 * the README's exact triangle counts, its film, maxdepth and light types. Skipped (exit 77)
 * when the shared data is absent. Prints each scene's load time.
 */
#include <stdio.h>
#include <string.h>
#include <time.h>

#include "mcs_log.h"
#include "mcs_test.h"
#include "scene.h"

#define SHARED_PATH_MAX 1024
#define SHARED_NS_PER_S 1e9

/* One row of the README's table. */
struct shared_scene {
    const char *entry;  /* relative to shared/scenes */
    uint64_t triangles; /* inline trianglemesh + PLY faces */
    uint32_t spheres;
    int xres, yres, maxdepth; /* maxdepth 5 where the Integrator gives none */
    float film_scale;
    uint32_t area_emitters; /* shapes with AreaLightSource */
    uint32_t num_point, num_spot, num_distant, num_infinite;
    bool env_map; /* the infinite light has a map */
    bool textures;
};

static const struct shared_scene shared_scenes[] = {
    {"cornell-box/scene.pbrt", 36, 0, 1024, 1024, 65, 1.0f, 1, 0, 0, 0, 0, false, false},
    {"veach-mis/scene.pbrt", 52, 3, 1280, 720, 3, 1.0f, 3, 0, 0, 0, 0, false, false},
    {"veach-bidir/scene.pbrt", 11544, 0, 1024, 1024, 7, 1.0f, 2, 0, 0, 0, 0, false, false},
    {"caustic-glass/glass.pbrt", 88066, 0, 1050, 1500, 20, 1.5f, 0, 0, 1, 0, 1, false, false},
    {"textured-sphere-envmap/f10-1ac.pbrt", 2, 1, 300, 300, 5, 1.0f, 0, 0, 0, 0, 1, true, true},
    {"teapot/scene.pbrt", 126050, 0, 1280, 720, 65, 1.0f, 0, 0, 0, 0, 1, true, true},
    {"staircase/scene.pbrt", 262663, 0, 720, 1280, 65, 1.0f, 1, 0, 0, 0, 0, false, true},
    {"classroom/scene.pbrt", 103832, 0, 1280, 720, 17, 1.0f, 0, 0, 0, 1, 1, true, true},
};

#define SHARED_NUM (sizeof(shared_scenes) / sizeof(shared_scenes[0]))

static const char *shared_dir;

static void shared_check(const struct shared_scene *want, const struct scene *s)
{
    uint32_t n[4] = {0, 0, 0, 0};
    bool map = false;
    for (uint32_t i = 0; i < s->num_lights; i++) {
        n[s->lights[i].type]++;
        map = map || (s->lights[i].type == SCENE_LIGHT_INFINITE && s->lights[i].infinite.env_map);
    }
    assert_int_equal(s->num_triangles, want->triangles);
    assert_int_equal(s->num_spheres, want->spheres);
    assert_int_equal(s->film.xres, want->xres);
    assert_int_equal(s->film.yres, want->yres);
    assert_int_equal(s->integrator.maxdepth, want->maxdepth);
    assert_float_equal(s->film.scale, want->film_scale, 1e-6);
    assert_int_equal(s->num_area_emitters, want->area_emitters);
    assert_int_equal(n[SCENE_LIGHT_POINT], want->num_point);
    assert_int_equal(n[SCENE_LIGHT_SPOT], want->num_spot);
    assert_int_equal(n[SCENE_LIGHT_DISTANT], want->num_distant);
    assert_int_equal(n[SCENE_LIGHT_INFINITE], want->num_infinite);
    assert_int_equal(map, want->env_map);
    assert_int_equal((s->flags & SCENE_HAS_ENV_MAP) != 0, want->env_map);
    assert_int_equal((s->flags & SCENE_HAS_AREA_LIGHTS) != 0, want->area_emitters > 0);
    assert_int_equal((s->flags & SCENE_HAS_TEXTURES) != 0, want->textures);
    /* every mesh is well formed */
    for (uint32_t i = 0; i < s->num_meshes; i++) {
        const struct scene_mesh *m = &s->meshes[i];
        assert_true(m->material < s->num_materials);
        for (uint64_t k = 0; k < 3ull * m->num_triangles; k++)
            assert_true(m->indices[k] < m->num_vertices);
    }
}

static void test_shared_scenes(void **state)
{
    (void)state;
    double total = 0;
    for (size_t i = 0; i < SHARED_NUM; i++) {
        char path[SHARED_PATH_MAX], err[SCENE_ERR_LEN] = "";
        snprintf(path, sizeof(path), "%s/scenes/%s", shared_dir, shared_scenes[i].entry);
        struct scene *s = NULL;
        struct timespec t0, t1;
        clock_gettime(CLOCK_MONOTONIC, &t0);
        mcs_result r = scene_load(path, &s, err);
        clock_gettime(CLOCK_MONOTONIC, &t1);
        double dt =
            (double)(t1.tv_sec - t0.tv_sec) + (double)(t1.tv_nsec - t0.tv_nsec) / SHARED_NS_PER_S;
        if (r != MCS_OK)
            fail_msg("%s: %s: %s", shared_scenes[i].entry, mcs_errname(r), err);
        total += dt;
        printf("  %-40s %8.3f s  %9llu triangles  %3u meshes  %2u materials  %2u textures  "
               "%u lights  %u warnings\n",
               shared_scenes[i].entry, dt, (unsigned long long)s->num_triangles, s->num_meshes,
               s->num_materials, s->num_textures, s->num_lights, s->num_warnings);
        shared_check(&shared_scenes[i], s);
        scene_destroy(&s);
    }
    printf("  all %zu scenes loaded in %.3f s\n", SHARED_NUM, total);
}

int main(void)
{
    shared_dir = mcs_test_shared_dir(); /* exits 77 when absent */
    char probe[SHARED_PATH_MAX];
    snprintf(probe, sizeof(probe), "%s/scenes/README.md", shared_dir);
    FILE *f = fopen(probe, "r");
    if (!f)
        mcs_test_skip("shared scenes absent");
    fclose(f);
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_shared_scenes),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
