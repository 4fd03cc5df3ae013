/*
 * material_eval: scene material + textures at a hit → struct bsdf (see material_eval.h).
 *
 * One short function per pbrt-v3 material type; the switch in material_eval picks it.
 */
#include "material_eval.h"

/*
 * Material parameters are mostly constants: answer those here, inline, and call the texture
 * evaluator (which would return the same ref.value) only for textured ones.
 */
static inline struct vec3 material_rgb(const struct scene *sc, struct texture_ref ref,
                                       struct vec2 uv)
{
    return ref.texture < 0 ? ref.value : texture_eval(sc->textures, ref, uv);
}

static inline float material_float(const struct scene *sc, struct texture_fref ref, struct vec2 uv)
{
    return ref.texture < 0 ? ref.value : texture_eval_float(sc->textures, ref, uv);
}

static float material_alpha(const struct scene *sc, const struct scene_material *m,
                            struct texture_fref rough, struct vec2 uv)
{
    float r = material_float(sc, rough, uv);
    return m->remap_roughness ? bsdf_roughness_to_alpha(r) : r;
}

static void material_metal(const struct scene *sc, const struct scene_material *m, struct vec2 uv,
                           struct bsdf *out)
{
    struct vec3 eta = material_rgb(sc, m->eta, uv);
    struct vec3 k = material_rgb(sc, m->k, uv);
    bsdf_init_conductor(out, eta, k, material_alpha(sc, m, m->uroughness, uv),
                        material_alpha(sc, m, m->vroughness, uv));
}

static void material_glass(const struct scene *sc, const struct scene_material *m, struct vec2 uv,
                           struct bsdf *out)
{
    float eta = material_float(sc, m->index, uv);
    bsdf_init_dielectric(out, eta, material_alpha(sc, m, m->uroughness, uv),
                         material_alpha(sc, m, m->vroughness, uv), material_rgb(sc, m->kr, uv),
                         material_rgb(sc, m->kt, uv));
}

static void material_uber(const struct scene *sc, const struct scene_material *m, struct vec2 uv,
                          struct bsdf *out)
{
    struct bsdf_uber_params p;
    p.kd = material_rgb(sc, m->kd, uv);
    p.ks = material_rgb(sc, m->ks, uv);
    p.kr = material_rgb(sc, m->kr, uv);
    p.kt = material_rgb(sc, m->kt, uv);
    p.opacity = material_rgb(sc, m->opacity, uv);
    p.alpha_u = material_alpha(sc, m, m->uroughness, uv);
    p.alpha_v = material_alpha(sc, m, m->vroughness, uv);
    p.eta = material_float(sc, m->index, uv);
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
        bsdf_init_lambert(out, material_rgb(sc, m->kd, uv));
        return;
    case SCENE_MATERIAL_PLASTIC:
        bsdf_init_plastic(out, material_rgb(sc, m->kd, uv), material_rgb(sc, m->ks, uv),
                          material_alpha(sc, m, m->uroughness, uv));
        return;
    case SCENE_MATERIAL_METAL:
        material_metal(sc, m, uv, out);
        return;
    case SCENE_MATERIAL_GLASS:
        material_glass(sc, m, uv, out);
        return;
    case SCENE_MATERIAL_MIRROR:
        bsdf_init_mirror(out, material_rgb(sc, m->kr, uv));
        return;
    case SCENE_MATERIAL_SUBSTRATE:
        bsdf_init_substrate(out, material_rgb(sc, m->kd, uv), material_rgb(sc, m->ks, uv),
                            material_alpha(sc, m, m->uroughness, uv),
                            material_alpha(sc, m, m->vroughness, uv));
        return;
    case SCENE_MATERIAL_UBER:
        material_uber(sc, m, uv, out);
        return;
    }
    bsdf_init_lambert(out, v3(0, 0, 0));
}
