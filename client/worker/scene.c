/*
 * scene: lifetime of a loaded scene (scene_destroy) and the loader entry points.
 *
 * The parsing itself lives in pbrt_parser.c (directives), pbrt_lexer.c (tokens) and ply.c (PLY
 * meshes); this file owns the struct scene layout and releases everything it points to.
 */
#include "scene.h"

#include <stdio.h>
#include <stdlib.h>

static void scene_mesh_fini(struct scene_mesh *m)
{
    free(m->positions);
    free(m->normals);
    free(m->uvs);
    free(m->indices);
}

void scene_destroy(struct scene **s)
{
    if (!s || !*s)
        return;
    struct scene *sc = *s;
    for (uint32_t i = 0; i < sc->num_meshes; i++)
        scene_mesh_fini(&sc->meshes[i]);
    free(sc->meshes);
    free(sc->spheres);
    for (uint32_t i = 0; i < sc->num_materials; i++)
        free(sc->materials[i].name);
    free(sc->materials);
    for (uint32_t i = 0; i < sc->num_textures; i++)
        texture_fini(&sc->textures[i]);
    free(sc->textures);
    for (uint32_t i = 0; i < sc->num_lights; i++)
        if (sc->lights[i].type == SCENE_LIGHT_INFINITE)
            texture_image_destroy(&sc->lights[i].infinite.env_map);
    free(sc->lights);
    free(sc->film.filename);
    free(sc->integrator.name);
    free(sc->path);
    free(sc);
    *s = NULL;
}

/* Placeholder until the parser lands (pbrt_parser.c). */
mcs_result scene_load_memory(const char *text, size_t len, const char *name, const char *base_dir,
                             struct scene **out, char *err)
{
    (void)text;
    (void)len;
    (void)base_dir;
    if (out)
        *out = NULL;
    if (err)
        snprintf(err, SCENE_ERR_LEN, "%s: error: scene loader not implemented yet",
                 name ? name : "?");
    return MCS_ERR_UNSUPPORTED;
}

mcs_result scene_load(const char *path, struct scene **out, char *err)
{
    return scene_load_memory(NULL, 0, path, NULL, out, err);
}
