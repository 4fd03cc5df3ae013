/*
 * material_eval: scene material + textures at a hit → struct bsdf (see material_eval.h).
 *
 * One short function per pbrt-v3 material type; the switch in material_eval picks it.
 */
#include "material_eval.h"

static float material_alpha(const struct scene *sc, const struct scene_material *m,
                            struct texture_fref rough, struct vec2 uv)
{
    float r = texture_eval_float(sc->textures, rough, uv);
    return m->remap_roughness ? bsdf_roughness_to_alpha(r) : r;
}

static void material_metal(const struct scene *sc, const struct scene_material *m, struct vec2 uv,
                           struct bsdf *out)
{
    struct vec3 eta = texture_eval(sc->textures, m->eta, uv);
    struct vec3 k = texture_eval(sc->textures, m->k, uv);
    bsdf_init_conductor(out, eta, k, material_alpha(sc, m, m->uroughness, uv),
                        material_alpha(sc, m, m->vroughness, uv));
}

static void material_glass(const struct scene *sc, const struct scene_material *m, struct vec2 uv,
                           struct bsdf *out)
{
    float eta = texture_eval_float(sc->textures, m->index, uv);
    bsdf_init_dielectric(out, eta, material_alpha(sc, m, m->uroughness, uv),
                         material_alpha(sc, m, m->vroughness, uv),
                         texture_eval(sc->textures, m->kr, uv),
                         texture_eval(sc->textures, m->kt, uv));
}

static void material_uber(const struct scene *sc, const struct scene_material *m, struct vec2 uv,
                          struct bsdf *out)
{
    struct bsdf_uber_params p;
    p.kd = texture_eval(sc->textures, m->kd, uv);
    p.ks = texture_eval(sc->textures, m->ks, uv);
    p.kr = texture_eval(sc->textures, m->kr, uv);
    p.kt = texture_eval(sc->textures, m->kt, uv);
    p.opacity = texture_eval(sc->textures, m->opacity, uv);
    p.alpha_u = material_alpha(sc, m, m->uroughness, uv);
    p.alpha_v = material_alpha(sc, m, m->vroughness, uv);
    p.eta = texture_eval_float(sc->textures, m->index, uv);
    bsdf_init_uber(out, &p);
}

void material_eval(const struct scene *sc, uint32_t material, struct vec2 uv, struct bsdf *out)
{
    if (material >= sc->num_materials) {
        bsdf_init_lambert(out, v3(0, 0, 0));
        return;
    }
    const struct scene_material *m = &sc->materials[material];
    switch (m->type) {
    case SCENE_MATERIAL_MATTE:
        bsdf_init_lambert(out, texture_eval(sc->textures, m->kd, uv));
        return;
    case SCENE_MATERIAL_PLASTIC:
        bsdf_init_plastic(out, texture_eval(sc->textures, m->kd, uv),
                          texture_eval(sc->textures, m->ks, uv),
                          material_alpha(sc, m, m->uroughness, uv));
        return;
    case SCENE_MATERIAL_METAL:
        material_metal(sc, m, uv, out);
        return;
    case SCENE_MATERIAL_GLASS:
        material_glass(sc, m, uv, out);
        return;
    case SCENE_MATERIAL_MIRROR:
        bsdf_init_mirror(out, texture_eval(sc->textures, m->kr, uv));
        return;
    case SCENE_MATERIAL_SUBSTRATE:
        bsdf_init_substrate(
            out, texture_eval(sc->textures, m->kd, uv), texture_eval(sc->textures, m->ks, uv),
            material_alpha(sc, m, m->uroughness, uv), material_alpha(sc, m, m->vroughness, uv));
        return;
    case SCENE_MATERIAL_UBER:
        material_uber(sc, m, uv, out);
        return;
    }
    bsdf_init_lambert(out, v3(0, 0, 0));
}
