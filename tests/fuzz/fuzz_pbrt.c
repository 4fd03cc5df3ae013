/*
 * fuzz_pbrt: libFuzzer target for the pbrt-v3 scene loader (client/worker/scene.c and the
 * pbrt_*.c files it drives), from memory.
 *
 * Relative Include/plymesh/image paths resolve against a directory that does not exist, so
 * the input is the only file the loader sees (an absolute path still reaches the file system,
 * which is bounded: every read is capped and special files read as empty). Warnings are
 * silenced. On success the scene's invariants are checked (indices in range, materials and
 * texture references valid) and it is freed; anything but a typed mcs_result is a bug.
 * Build: -DMCSTAT_FUZZ=ON with clang; run e.g. `fuzz_pbrt -max_total_time=60 corpus/`.
 */
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>

#include "mcs_log.h"
#include "scene.h"

#define FUZZ_BASE_DIR  "/nonexistent-mcstat-fuzz-dir"
#define FUZZ_TRI_VERTS 3

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static void fuzz_check_ref(const struct scene *s, int32_t texture)
{
    if (texture != TEXTURE_NONE && (texture < 0 || (uint32_t)texture >= s->num_textures))
        abort();
}

static void fuzz_check(const struct scene *s)
{
    for (uint32_t i = 0; i < s->num_meshes; i++) {
        const struct scene_mesh *m = &s->meshes[i];
        if (m->material >= s->num_materials)
            abort();
        for (uint64_t k = 0; k < (uint64_t)FUZZ_TRI_VERTS * m->num_triangles; k++)
            if (m->indices[k] >= m->num_vertices)
                abort();
    }
    for (uint32_t i = 0; i < s->num_spheres; i++)
        if (s->spheres[i].material >= s->num_materials)
            abort();
    for (uint32_t i = 0; i < s->num_materials; i++) {
        const struct scene_material *m = &s->materials[i];
        fuzz_check_ref(s, m->kd.texture);
        fuzz_check_ref(s, m->ks.texture);
        fuzz_check_ref(s, m->uroughness.texture);
        fuzz_check_ref(s, m->index.texture);
    }
    /* Evaluate every texture once: checkerboard chains must terminate */
    for (uint32_t i = 0; i < s->num_textures; i++) {
        struct texture_ref ref = {(int32_t)i, {0, 0, 0}};
        (void)texture_eval(s->textures, ref, (struct vec2){0.3f, 0.7f});
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    mcs_log_set_level(MCS_LOG_ERROR);
    struct scene *s = NULL;
    char err[SCENE_ERR_LEN];
    if (scene_load_memory((const char *)data, size, "fuzz.pbrt", FUZZ_BASE_DIR, &s, err) != MCS_OK)
        return 0;
    fuzz_check(s);
    scene_destroy(&s);
    return 0;
}
