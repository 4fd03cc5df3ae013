/*
 * scene: lifetime of a loaded scene (scene_destroy) and the loader entry points.
 *
 * The parsing itself lives in pbrt_parser.c and its concept files (pbrt_*.c), pbrt_lexer.c
 * (tokens) and ply.c (PLY meshes); this file sets the pbrt-v3 defaults, derives the scene
 * flags after a successful parse, and releases everything a scene points to.
 */
#include "scene.h"

#include "pbrt_parser.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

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
    for (uint32_t i = 0; i < sc->num_files; i++)
        free(sc->files[i].path);
    free(sc->files);
    free(sc->path);
    free(sc);
    *s = NULL;
}

/* The flags the renderer uses to build only what the scene needs. */
static void scene_finish(struct scene *s)
{
    for (uint32_t i = 0; i < s->num_lights; i++) {
        if (s->lights[i].type == SCENE_LIGHT_INFINITE)
            s->flags |= SCENE_HAS_INFINITE_LIGHT;
        else
            s->flags |= SCENE_HAS_DELTA_LIGHTS;
        if (s->lights[i].type == SCENE_LIGHT_INFINITE && s->lights[i].infinite.env_map)
            s->flags |= SCENE_HAS_ENV_MAP;
    }
    if (s->num_area_emitters > 0)
        s->flags |= SCENE_HAS_AREA_LIGHTS;
    for (uint32_t i = 0; i < s->num_meshes; i++)
        if (s->meshes[i].emission.present && s->meshes[i].emission.two_sided)
            s->flags |= SCENE_HAS_TWO_SIDED_EMITTERS;
    for (uint32_t i = 0; i < s->num_spheres; i++)
        if (s->spheres[i].emission.present && s->spheres[i].emission.two_sided)
            s->flags |= SCENE_HAS_TWO_SIDED_EMITTERS;
    if (s->num_spheres > 0)
        s->flags |= SCENE_HAS_SPHERES;
    for (uint32_t i = 0; i < s->num_materials; i++) {
        enum scene_material_type t = s->materials[i].type;
        if (t == SCENE_MATERIAL_GLASS || t == SCENE_MATERIAL_MIRROR)
            s->flags |= SCENE_HAS_SPECULAR;
    }
}

static mcs_result scene_load_impl(const char *path, const char *text, size_t len,
                                  const char *base_dir, struct scene **out, char *err)
{
    char local[SCENE_ERR_LEN];
    char *msg = err ? err : local;
    msg[0] = '\0';
    if (!out)
        return MCS_ERR_INVALID_ARGUMENT;
    *out = NULL;
    if (!path)
        return MCS_ERR_INVALID_ARGUMENT;
    struct scene *s = calloc(1, sizeof(*s));
    if (!s)
        return MCS_ERR_OUT_OF_MEMORY;
    s->film.xres = SCENE_DEFAULT_XRES;
    s->film.yres = SCENE_DEFAULT_YRES;
    s->film.scale = 1.0f;
    s->integrator.maxdepth = SCENE_DEFAULT_MAXDEPTH;
    s->integrator.spp = SCENE_DEFAULT_SPP;
    s->path = strdup(path);
    s->film.filename = strdup(SCENE_DEFAULT_FILENAME);
    s->integrator.name = strdup("path");
    mcs_result r =
        s->path && s->film.filename && s->integrator.name ? MCS_OK : MCS_ERR_OUT_OF_MEMORY;
    if (r == MCS_OK)
        r = pbrt_parse(s, path, text, len, base_dir, msg, SCENE_ERR_LEN);
    if (r != MCS_OK) {
        if (!msg[0])
            snprintf(msg, SCENE_ERR_LEN, "%s: error: %s", path, mcs_strerror(r));
        scene_destroy(&s);
        return r;
    }
    scene_finish(s);
    *out = s;
    return MCS_OK;
}

mcs_result scene_load_memory(const char *text, size_t len, const char *name, const char *base_dir,
                             struct scene **out, char *err)
{
    if (!text && len > 0)
        return MCS_ERR_INVALID_ARGUMENT;
    return scene_load_impl(name ? name : "<memory>", text ? text : "", len, base_dir, out, err);
}

mcs_result scene_load(const char *path, struct scene **out, char *err)
{
    return scene_load_impl(path, NULL, 0, NULL, out, err);
}
