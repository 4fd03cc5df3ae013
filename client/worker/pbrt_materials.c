/*
 * pbrt_materials: Material, MakeNamedMaterial, NamedMaterial and Texture.
 *
 * Each material parameter is either a constant ("rgb Kd" [..], "float roughness" 0.1) or a
 * reference to a texture defined earlier ("texture Kd" "name"), resolved here to an index into
 * scene->textures. Defaults are pbrt-v3's (scene.h). Unsupported material types load as
 * pbrt-v3's default matte with a warning, so the scene still renders.
 */
#include "pbrt_parser.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

/* pbrt-v3 defaults not in scene.h */
#define MATERIALS_GLASS_KR            1.0f
#define MATERIALS_GLASS_KT            1.0f
#define MATERIALS_UBER_OPACITY        1.0f
#define MATERIALS_CHECKER_TEX1        1.0f
#define MATERIALS_CHECKER_TEX2        0.0f
#define MATERIALS_UNSUPPORTED_TEXTURE 0.5f /* constant grey for unsupported texture classes */
#define MATERIALS_CHECKER_DIM         2    /* the only checkerboard dimension supported */

/* ---- parameter helpers --------------------------------------------------------------------- */

static mcs_result materials_texture_name(struct pbrt_parser *p, struct pbrt_param *prm,
                                         enum pbrt_name_kind kind, int32_t *index)
{
    if (prm->str_count != 1)
        return pbrt_param_error(prm, MCS_ERR_SCENE_SEMANTIC, p->err, p->err_len,
                                "parameter \"texture %s\" needs one texture name", prm->name);
    uint32_t idx;
    if (!pbrt_name_find(p, kind, prm->strs[0], &idx))
        return pbrt_param_error(
            prm, MCS_ERR_SCENE_SEMANTIC, p->err, p->err_len, "unknown %s texture \"%s\"",
            kind == PBRT_NAME_TEXTURE_FLOAT ? "float" : "spectrum", prm->strs[0]);
    *index = (int32_t)idx;
    p->scene->flags |= SCENE_HAS_TEXTURES;
    return pbrt_texture_mark_used(p, idx);
}

/* An RGB parameter: "texture name" → texture reference, rgb → constant. */
static mcs_result materials_rgb(struct pbrt_parser *p, struct pbrt_params *ps, const char *name,
                                struct texture_ref *ref)
{
    struct pbrt_param *prm = pbrt_params_find(ps, name);
    if (!prm)
        return MCS_OK;
    if (prm->type == PBRT_PARAM_TEXTURE)
        return materials_texture_name(p, prm, PBRT_NAME_TEXTURE_SPECTRUM, &ref->texture);
    ref->texture = TEXTURE_NONE;
    return pbrt_param_rgb(ps, name, &ref->value, &p->scene->num_warnings, p->err, p->err_len);
}

/* A float parameter: "texture name" → float texture reference, float → constant. */
static mcs_result materials_float(struct pbrt_parser *p, struct pbrt_params *ps, const char *name,
                                  struct texture_fref *ref)
{
    struct pbrt_param *prm = pbrt_params_find(ps, name);
    if (!prm)
        return MCS_OK;
    if (prm->type == PBRT_PARAM_TEXTURE)
        return materials_texture_name(p, prm, PBRT_NAME_TEXTURE_FLOAT, &ref->texture);
    ref->texture = TEXTURE_NONE;
    return pbrt_param_float(ps, name, &ref->value, p->err, p->err_len);
}

static struct texture_ref materials_grey(float v)
{
    return texture_ref_const(v, v, v);
}

/* Neutral values for every field, then the type's pbrt-v3 defaults. */
static void materials_defaults(struct scene_material *m, enum scene_material_type type)
{
    memset(m, 0, sizeof(*m));
    m->type = type;
    m->kd = materials_grey(SCENE_MATTE_KD);
    m->ks = materials_grey(0.0f);
    m->kr = materials_grey(0.0f);
    m->kt = materials_grey(0.0f);
    m->opacity = materials_grey(MATERIALS_UBER_OPACITY);
    m->eta = texture_ref_const(SCENE_COPPER_ETA_R, SCENE_COPPER_ETA_G, SCENE_COPPER_ETA_B);
    m->k = texture_ref_const(SCENE_COPPER_K_R, SCENE_COPPER_K_G, SCENE_COPPER_K_B);
    m->index = texture_fref_const(SCENE_GLASS_INDEX);
    m->uroughness = texture_fref_const(0.0f);
    m->vroughness = texture_fref_const(0.0f);
    m->sigma = texture_fref_const(0.0f);
    m->remap_roughness = true;
    float rough = 0.0f;
    switch (type) {
    case SCENE_MATERIAL_PLASTIC:
        m->kd = materials_grey(SCENE_PLASTIC_KD);
        m->ks = materials_grey(SCENE_PLASTIC_KS);
        rough = SCENE_PLASTIC_ROUGHNESS;
        break;
    case SCENE_MATERIAL_METAL:
        rough = SCENE_METAL_ROUGHNESS;
        break;
    case SCENE_MATERIAL_GLASS:
        m->kr = materials_grey(MATERIALS_GLASS_KR);
        m->kt = materials_grey(MATERIALS_GLASS_KT);
        break;
    case SCENE_MATERIAL_MIRROR:
        m->kr = materials_grey(SCENE_MIRROR_KR);
        break;
    case SCENE_MATERIAL_SUBSTRATE:
        m->kd = materials_grey(SCENE_SUBSTRATE_KD);
        m->ks = materials_grey(SCENE_SUBSTRATE_KS);
        rough = SCENE_SUBSTRATE_ROUGHNESS;
        break;
    case SCENE_MATERIAL_UBER:
        m->kd = materials_grey(SCENE_UBER_KD);
        m->ks = materials_grey(SCENE_UBER_KS);
        rough = SCENE_UBER_ROUGHNESS;
        break;
    case SCENE_MATERIAL_MATTE:
    default:
        break;
    }
    m->uroughness.value = rough;
    m->vroughness.value = rough;
}

static const struct {
    const char *name;
    enum scene_material_type type;
} materials_types[] = {
    {"matte", SCENE_MATERIAL_MATTE},   {"plastic", SCENE_MATERIAL_PLASTIC},
    {"metal", SCENE_MATERIAL_METAL},   {"glass", SCENE_MATERIAL_GLASS},
    {"mirror", SCENE_MATERIAL_MIRROR}, {"substrate", SCENE_MATERIAL_SUBSTRATE},
    {"uber", SCENE_MATERIAL_UBER},
};

/* The parameters each type reads, in pbrt-v3's precedence order ("roughness" first so that
 * uroughness/vroughness override it; "index" first so that a float "eta" overrides it). */
static mcs_result materials_read(struct pbrt_parser *p, struct pbrt_params *ps,
                                 struct scene_material *m)
{
    enum scene_material_type t = m->type;
    bool diffuse = t == SCENE_MATERIAL_MATTE || t == SCENE_MATERIAL_PLASTIC ||
                   t == SCENE_MATERIAL_SUBSTRATE || t == SCENE_MATERIAL_UBER;
    bool glossy =
        t == SCENE_MATERIAL_PLASTIC || t == SCENE_MATERIAL_SUBSTRATE || t == SCENE_MATERIAL_UBER;
    bool refl = t == SCENE_MATERIAL_GLASS || t == SCENE_MATERIAL_MIRROR || t == SCENE_MATERIAL_UBER;
    bool trans = t == SCENE_MATERIAL_GLASS || t == SCENE_MATERIAL_UBER;
    bool one_rough =
        t == SCENE_MATERIAL_PLASTIC || t == SCENE_MATERIAL_METAL || t == SCENE_MATERIAL_UBER;
    bool two_rough =
        t != SCENE_MATERIAL_MATTE && t != SCENE_MATERIAL_PLASTIC && t != SCENE_MATERIAL_MIRROR;
    mcs_result r = MCS_OK;
    if (r == MCS_OK && diffuse)
        r = materials_rgb(p, ps, "Kd", &m->kd);
    if (r == MCS_OK && t == SCENE_MATERIAL_MATTE)
        r = materials_float(p, ps, "sigma", &m->sigma);
    if (r == MCS_OK && glossy)
        r = materials_rgb(p, ps, "Ks", &m->ks);
    if (r == MCS_OK && refl)
        r = materials_rgb(p, ps, "Kr", &m->kr);
    if (r == MCS_OK && trans)
        r = materials_rgb(p, ps, "Kt", &m->kt);
    if (r == MCS_OK && t == SCENE_MATERIAL_UBER)
        r = materials_rgb(p, ps, "opacity", &m->opacity);
    if (r == MCS_OK && t == SCENE_MATERIAL_METAL)
        r = materials_rgb(p, ps, "eta", &m->eta);
    if (r == MCS_OK && t == SCENE_MATERIAL_METAL)
        r = materials_rgb(p, ps, "k", &m->k);
    if (r == MCS_OK && trans)
        r = materials_float(p, ps, "index", &m->index);
    if (r == MCS_OK && trans)
        r = materials_float(p, ps, "eta", &m->index);
    if (r == MCS_OK && one_rough)
        r = materials_float(p, ps, "roughness", &m->uroughness);
    if (one_rough)
        m->vroughness = m->uroughness;
    if (r == MCS_OK && two_rough)
        r = materials_float(p, ps, "uroughness", &m->uroughness);
    if (r == MCS_OK && two_rough)
        r = materials_float(p, ps, "vroughness", &m->vroughness);
    if (r == MCS_OK && t != SCENE_MATERIAL_MATTE && t != SCENE_MATERIAL_MIRROR)
        r = pbrt_param_bool(ps, "remaproughness", &m->remap_roughness, p->err, p->err_len);
    return r;
}

/* ---- materials ----------------------------------------------------------------------------- */

mcs_result pbrt_material(struct pbrt_parser *p, const char *type, struct pbrt_params *ps,
                         const char *name, uint32_t *index)
{
    struct scene *s = p->scene;
    mcs_result r = pbrt_reserve(p, (void **)&s->materials, &p->materials_cap, s->num_materials,
                                sizeof(*s->materials), PBRT_MAX_MATERIALS, "materials");
    if (r != MCS_OK)
        return r;
    struct scene_material *m = &s->materials[s->num_materials];
    bool known = false;
    for (size_t i = 0; i < sizeof(materials_types) / sizeof(materials_types[0]); i++)
        if (strcmp(type, materials_types[i].name) == 0) {
            materials_defaults(m, materials_types[i].type);
            known = true;
        }
    if (!known) {
        materials_defaults(m, SCENE_MATERIAL_MATTE);
        pbrt_warn(p, "material \"%s\" is not supported; using pbrt-v3's default matte", type);
    } else {
        r = materials_read(p, ps, m);
        if (r != MCS_OK)
            return r;
        if (pbrt_params_find(ps, "bumpmap")) {
            m->has_bumpmap = true;
            pbrt_warn(p, "bumpmap ignored");
        }
        pbrt_warn_unused(p, ps, "Material");
    }
    if (name) {
        m->name = strdup(name);
        if (!m->name)
            return MCS_ERR_OUT_OF_MEMORY;
    }
    *index = s->num_materials++;
    return MCS_OK;
}

mcs_result pbrt_default_material(struct pbrt_parser *p)
{
    struct pbrt_params none = {NULL, 0};
    return pbrt_material(p, "matte", &none, NULL, &p->gs.material);
}

mcs_result pbrt_dir_material(struct pbrt_parser *p)
{
    char type[PBRT_MAX_TOKEN_LEN + 1];
    struct pbrt_params ps;
    mcs_result r = pbrt_expect_typed(p, type, sizeof(type), &ps);
    if (r != MCS_OK)
        return r;
    r = pbrt_material(p, type, &ps, NULL, &p->gs.material);
    pbrt_params_fini(&ps);
    return r;
}

mcs_result pbrt_dir_make_named_material(struct pbrt_parser *p)
{
    char name[PBRT_MAX_TOKEN_LEN + 1];
    struct pbrt_params ps;
    mcs_result r = pbrt_expect_typed(p, name, sizeof(name), &ps);
    if (r != MCS_OK)
        return r;
    const char *type = NULL;
    uint32_t index = 0;
    r = pbrt_param_string(&ps, "type", &type, p->err, p->err_len);
    if (r == MCS_OK && !type)
        r = pbrt_error(p, MCS_ERR_SCENE_SEMANTIC,
                       "MakeNamedMaterial \"%s\" has no \"string type\" parameter", name);
    if (r == MCS_OK)
        r = pbrt_material(p, type, &ps, name, &index);
    if (r == MCS_OK)
        r = pbrt_name_add(p, PBRT_NAME_MATERIAL, name, index);
    pbrt_params_fini(&ps);
    return r;
}

mcs_result pbrt_dir_named_material(struct pbrt_parser *p)
{
    char name[PBRT_MAX_TOKEN_LEN + 1];
    mcs_result r = pbrt_expect_string(p, name, sizeof(name));
    if (r != MCS_OK)
        return r;
    if (!pbrt_name_find(p, PBRT_NAME_MATERIAL, name, &p->gs.material))
        return pbrt_error(p, MCS_ERR_SCENE_SEMANTIC, "NamedMaterial \"%s\" is not defined", name);
    return MCS_OK;
}

/* ---- textures ------------------------------------------------------------------------------ */

static bool materials_has_ext(const char *path, const char *ext)
{
    size_t n = strlen(path), e = strlen(ext);
    return n >= e && strcasecmp(path + n - e, ext) == 0;
}

static mcs_result materials_imagemap(struct pbrt_parser *p, struct pbrt_params *ps,
                                     struct texture *tex)
{
    const char *file = NULL, *wrap = "repeat";
    bool gamma = false;
    mcs_result r = pbrt_param_string(ps, "filename", &file, p->err, p->err_len);
    if (r == MCS_OK && !file)
        return pbrt_error(p, MCS_ERR_SCENE_SEMANTIC, "imagemap without \"string filename\"");
    /* pbrt-v3: 8-bit .tga/.png files are sRGB-encoded unless "gamma" says otherwise */
    gamma = file && (materials_has_ext(file, ".png") || materials_has_ext(file, ".tga"));
    if (r == MCS_OK)
        r = pbrt_param_bool(ps, "gamma", &gamma, p->err, p->err_len);
    if (r == MCS_OK)
        r = pbrt_param_float(ps, "scale", &tex->scale, p->err, p->err_len);
    if (r == MCS_OK)
        r = pbrt_param_string(ps, "wrap", &wrap, p->err, p->err_len);
    if (r != MCS_OK)
        return r;
    if (strcmp(wrap, "repeat") != 0)
        pbrt_warn(p, "imagemap wrap \"%s\" is not supported; using repeat", wrap);
    /* Filtering settings: level-0 bilinear is what we do (texture.h) */
    pbrt_params_find(ps, "trilinear");
    pbrt_params_find(ps, "maxanisotropy");
    pbrt_params_find(ps, "filter");
    char path[PBRT_MAX_PATH];
    r = pbrt_resolve_path(p, file, path);
    if (r != MCS_OK)
        return r;
    return pbrt_image_defer(p, (uint32_t)(tex - p->scene->textures), path, gamma);
}

static mcs_result materials_checkerboard(struct pbrt_parser *p, struct pbrt_params *ps,
                                         struct texture *tex)
{
    int dim = MATERIALS_CHECKER_DIM;
    mcs_result r = pbrt_param_int(ps, "dimension", &dim, p->err, p->err_len);
    if (r != MCS_OK)
        return r;
    if (dim != MATERIALS_CHECKER_DIM)
        pbrt_warn(p, "checkerboard dimension %d is not supported; using 2", dim);
    pbrt_params_find(ps, "aamode"); /* point-sampled: no closed-form antialiasing */
    tex->tex1 = materials_grey(MATERIALS_CHECKER_TEX1);
    tex->tex2 = materials_grey(MATERIALS_CHECKER_TEX2);
    if (!tex->is_float) {
        r = materials_rgb(p, ps, "tex1", &tex->tex1);
        return r == MCS_OK ? materials_rgb(p, ps, "tex2", &tex->tex2) : r;
    }
    struct texture_fref f1 = texture_fref_const(MATERIALS_CHECKER_TEX1);
    struct texture_fref f2 = texture_fref_const(MATERIALS_CHECKER_TEX2);
    r = materials_float(p, ps, "tex1", &f1);
    if (r == MCS_OK)
        r = materials_float(p, ps, "tex2", &f2);
    tex->tex1 = (struct texture_ref){f1.texture, v3(f1.value, f1.value, f1.value)};
    tex->tex2 = (struct texture_ref){f2.texture, v3(f2.value, f2.value, f2.value)};
    return r;
}

static mcs_result materials_constant(struct pbrt_parser *p, struct pbrt_params *ps,
                                     struct texture *tex)
{
    if (!tex->is_float)
        return pbrt_param_rgb(ps, "value", &tex->value, &p->scene->num_warnings, p->err,
                              p->err_len);
    float v = 1.0f;
    mcs_result r = pbrt_param_float(ps, "value", &v, p->err, p->err_len);
    tex->value = v3(v, v, v);
    return r;
}

/* The uv mapping common to all classes. */
static mcs_result materials_mapping(struct pbrt_parser *p, struct pbrt_params *ps,
                                    struct texture *tex)
{
    const char *mapping = "uv";
    mcs_result r = pbrt_param_string(ps, "mapping", &mapping, p->err, p->err_len);
    if (r == MCS_OK && strcmp(mapping, "uv") != 0)
        pbrt_warn(p, "texture mapping \"%s\" is not supported; using uv", mapping);
    if (r == MCS_OK)
        r = pbrt_param_float(ps, "uscale", &tex->uscale, p->err, p->err_len);
    if (r == MCS_OK)
        r = pbrt_param_float(ps, "vscale", &tex->vscale, p->err, p->err_len);
    if (r == MCS_OK)
        r = pbrt_param_float(ps, "udelta", &tex->udelta, p->err, p->err_len);
    if (r == MCS_OK)
        r = pbrt_param_float(ps, "vdelta", &tex->vdelta, p->err, p->err_len);
    return r;
}

static mcs_result materials_texture_body(struct pbrt_parser *p, const char *cls,
                                         struct pbrt_params *ps, struct texture *tex)
{
    mcs_result r = materials_mapping(p, ps, tex);
    if (r != MCS_OK)
        return r;
    if (strcmp(cls, "imagemap") == 0) {
        tex->type = TEXTURE_IMAGEMAP;
        r = materials_imagemap(p, ps, tex);
    } else if (strcmp(cls, "checkerboard") == 0) {
        tex->type = TEXTURE_CHECKERBOARD;
        r = materials_checkerboard(p, ps, tex);
    } else if (strcmp(cls, "constant") == 0) {
        r = materials_constant(p, ps, tex);
    } else {
        pbrt_warn(p, "texture class \"%s\" is not supported; using a constant %g", cls,
                  (double)MATERIALS_UNSUPPORTED_TEXTURE);
        return MCS_OK;
    }
    if (r == MCS_OK)
        pbrt_warn_unused(p, ps, "Texture");
    return r;
}

/* Texture "name" "spectrum"|"color"|"rgb"|"float" "class" params... */
mcs_result pbrt_dir_texture(struct pbrt_parser *p)
{
    char name[PBRT_MAX_TOKEN_LEN + 1], kind[PBRT_MAX_TOKEN_LEN + 1], cls[PBRT_MAX_TOKEN_LEN + 1];
    struct pbrt_params ps = {NULL, 0};
    mcs_result r = pbrt_expect_string(p, name, sizeof(name));
    if (r == MCS_OK)
        r = pbrt_expect_string(p, kind, sizeof(kind));
    if (r == MCS_OK)
        r = pbrt_expect_string(p, cls, sizeof(cls));
    if (r == MCS_OK)
        r = pbrt_parse_params(p, &ps);
    if (r != MCS_OK)
        return r;
    bool is_float = strcmp(kind, "float") == 0;
    if (!is_float && strcmp(kind, "spectrum") != 0 && strcmp(kind, "color") != 0 &&
        strcmp(kind, "rgb") != 0) {
        pbrt_params_fini(&ps);
        return pbrt_error(p, MCS_ERR_SCENE_SEMANTIC,
                          "Texture \"%s\": type must be \"float\" or \"spectrum\", not \"%s\"",
                          name, kind);
    }
    struct scene *s = p->scene;
    r = pbrt_reserve(p, (void **)&s->textures, &p->textures_cap, s->num_textures,
                     sizeof(*s->textures), PBRT_MAX_TEXTURES, "textures");
    if (r == MCS_OK) {
        struct texture *tex = &s->textures[s->num_textures];
        memset(tex, 0, sizeof(*tex));
        tex->type = TEXTURE_CONSTANT;
        tex->is_float = is_float;
        tex->uscale = tex->vscale = tex->scale = 1.0f;
        tex->value = materials_grey(MATERIALS_UNSUPPORTED_TEXTURE).value;
        tex->name = strdup(name);
        /* Counted at once so scene_destroy frees a half-built texture */
        s->num_textures++;
        r = tex->name ? materials_texture_body(p, cls, &ps, tex) : MCS_ERR_OUT_OF_MEMORY;
    }
    if (r == MCS_OK)
        r = pbrt_name_add(p, is_float ? PBRT_NAME_TEXTURE_FLOAT : PBRT_NAME_TEXTURE_SPECTRUM, name,
                          s->num_textures - 1);
    pbrt_params_fini(&ps);
    return r;
}
