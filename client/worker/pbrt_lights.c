/*
 * pbrt_lights: LightSource (point, spot, distant, infinite) and AreaLightSource (diffuse).
 *
 * Lights are placed with the CTM at their directive, as pbrt-v3 does: positions and directions
 * are stored in world space, the infinite light keeps its light-to-world matrix for the map
 * lookup. Every radiometric value is the given one times "scale"; a negative or non-finite
 * product is an error at the directive (negative light is not physical, pbrt-v3 has none).
 */
#include "pbrt_parser.h"

#include <float.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

#define LIGHTS_DEG_TO_RAD       (VM_PI / 180.0)
#define LIGHTS_DEFAULT_NSAMPLES 1

/* "scale": rgb/color (pbrt-v3) or a float (pbrt-v4 style), default 1. */
static mcs_result lights_scale(struct pbrt_parser *p, struct pbrt_params *ps, struct vec3 *out)
{
    *out = v3(1, 1, 1);
    struct pbrt_param *prm = pbrt_params_find(ps, "scale");
    if (prm && (prm->type == PBRT_PARAM_FLOAT || prm->type == PBRT_PARAM_INTEGER)) {
        float f = 1.0f;
        mcs_result r = pbrt_param_float(ps, "scale", &f, p->err, p->err_len);
        *out = v3(f, f, f);
        return r;
    }
    return pbrt_param_rgb(ps, "scale", out, &p->scene->num_warnings, p->err, p->err_len);
}

/* Read `name` (rgb, default 1) times "scale". */
static mcs_result lights_power(struct pbrt_parser *p, struct pbrt_params *ps, const char *name,
                               struct vec3 *out)
{
    struct vec3 v = v3(1, 1, 1), sc;
    mcs_result r = pbrt_param_rgb(ps, name, &v, &p->scene->num_warnings, p->err, p->err_len);
    if (r == MCS_OK)
        r = lights_scale(p, ps, &sc);
    if (r != MCS_OK)
        return r;
    *out = v3_mul(v, sc);
    /* Refused, not clamped: a negative or infinite emitter is a scene error, and every sample
       of it would otherwise be rejected (or the image black) without a word at its line. */
    const float c[3] = {out->x, out->y, out->z};
    for (int i = 0; i < 3; i++)
        if (!(c[i] >= 0.0f && c[i] <= FLT_MAX))
            return pbrt_error(p, MCS_ERR_SCENE_SEMANTIC,
                              "\"%s\" times \"scale\" is (%g %g %g): a light's power must be "
                              "finite and non-negative",
                              name, (double)c[0], (double)c[1], (double)c[2]);
    return MCS_OK;
}

static mcs_result lights_from_to(struct pbrt_parser *p, struct pbrt_params *ps, struct vec3 *from,
                                 struct vec3 *to)
{
    *from = v3(0, 0, 0);
    *to = v3(0, 0, 1);
    mcs_result r = pbrt_param_vec3(ps, "from", from, p->err, p->err_len);
    if (r == MCS_OK)
        r = pbrt_param_vec3(ps, "to", to, p->err, p->err_len);
    if (r == MCS_OK && from->x == to->x && from->y == to->y && from->z == to->z)
        r = pbrt_error(p, MCS_ERR_SCENE_SEMANTIC, "light \"from\" and \"to\" coincide");
    return r;
}

static mcs_result lights_point(struct pbrt_parser *p, struct pbrt_params *ps, struct scene_light *l)
{
    struct vec3 from = v3(0, 0, 0);
    mcs_result r = lights_power(p, ps, "I", &l->point.I);
    if (r == MCS_OK)
        r = pbrt_param_vec3(ps, "from", &from, p->err, p->err_len);
    l->point.position = m4_point(&p->gs.ctm, from);
    return r;
}

static mcs_result lights_spot(struct pbrt_parser *p, struct pbrt_params *ps, struct scene_light *l)
{
    struct vec3 from, to;
    l->spot.coneangle_deg = SCENE_SPOT_CONEANGLE_DEG;
    l->spot.conedelta_deg = SCENE_SPOT_CONEDELTA_DEG;
    mcs_result r = lights_power(p, ps, "I", &l->spot.I);
    if (r == MCS_OK)
        r = lights_from_to(p, ps, &from, &to);
    if (r == MCS_OK)
        r = pbrt_param_float(ps, "coneangle", &l->spot.coneangle_deg, p->err, p->err_len);
    if (r == MCS_OK)
        r = pbrt_param_float(ps, "conedelta", &l->spot.conedelta_deg, p->err, p->err_len);
    if (r != MCS_OK)
        return r;
    struct vec3 wf = m4_point(&p->gs.ctm, from), wt = m4_point(&p->gs.ctm, to);
    l->spot.position = wf;
    l->spot.direction = v3_normalize(v3_sub(wt, wf));
    l->spot.cos_total_width = (float)cos(l->spot.coneangle_deg * LIGHTS_DEG_TO_RAD);
    l->spot.cos_falloff_start =
        (float)cos((l->spot.coneangle_deg - l->spot.conedelta_deg) * LIGHTS_DEG_TO_RAD);
    return MCS_OK;
}

static mcs_result lights_distant(struct pbrt_parser *p, struct pbrt_params *ps,
                                 struct scene_light *l)
{
    struct vec3 from, to;
    mcs_result r = lights_power(p, ps, "L", &l->distant.L);
    if (r == MCS_OK)
        r = lights_from_to(p, ps, &from, &to);
    if (r == MCS_OK)
        l->distant.direction = v3_normalize(m4_vector(&p->gs.ctm, v3_sub(from, to)));
    return r;
}

static mcs_result lights_infinite(struct pbrt_parser *p, struct pbrt_params *ps,
                                  struct scene_light *l)
{
    const char *map = NULL;
    l->infinite.nsamples = LIGHTS_DEFAULT_NSAMPLES;
    l->infinite.light_to_world = p->gs.ctm;
    if (!m4_inverse(&p->gs.ctm, &l->infinite.world_to_light))
        return pbrt_error(p, MCS_ERR_SCENE_SEMANTIC, "the light's transform is singular");
    mcs_result r = lights_power(p, ps, "L", &l->infinite.L);
    if (r == MCS_OK)
        r = pbrt_param_int(ps, "nsamples", &l->infinite.nsamples, p->err, p->err_len);
    if (r == MCS_OK)
        r = pbrt_param_string(ps, "mapname", &map, p->err, p->err_len);
    if (r != MCS_OK || !map)
        return r;
    char path[PBRT_MAX_PATH], msg[SCENE_ERR_LEN] = "";
    r = pbrt_resolve_path(p, map, path);
    if (r != MCS_OK)
        return r;
    /* pbrt-v3's InfiniteAreaLight applies no sRGB decode (only ImageTexture's "gamma" does),
     * so an 8-bit map is taken as linear; EXR maps are linear anyway. */
    r = texture_image_load(path, false, &l->infinite.env_map, msg, sizeof(msg));
    if (r != MCS_OK)
        return pbrt_error(p, r, "infinite light map: %s", msg[0] ? msg : mcs_strerror(r));
    p->scene->flags |= SCENE_HAS_ENV_MAP;
    return pbrt_record_file(p, path);
}

static const struct {
    const char *name;
    enum scene_light_type type;
    mcs_result (*fn)(struct pbrt_parser *p, struct pbrt_params *ps, struct scene_light *l);
} lights_types[] = {
    {"point", SCENE_LIGHT_POINT, lights_point},
    {"spot", SCENE_LIGHT_SPOT, lights_spot},
    {"distant", SCENE_LIGHT_DISTANT, lights_distant},
    {"infinite", SCENE_LIGHT_INFINITE, lights_infinite},
};

static mcs_result lights_add(struct pbrt_parser *p, const char *type, struct pbrt_params *ps)
{
    struct scene *s = p->scene;
    for (size_t i = 0; i < sizeof(lights_types) / sizeof(lights_types[0]); i++) {
        if (strcmp(type, lights_types[i].name) != 0)
            continue;
        mcs_result r = pbrt_reserve(p, (void **)&s->lights, &p->lights_cap, s->num_lights,
                                    sizeof(*s->lights), PBRT_MAX_LIGHTS, "lights");
        if (r != MCS_OK)
            return r;
        struct scene_light *l = &s->lights[s->num_lights++]; /* counted: freed on failure */
        memset(l, 0, sizeof(*l));
        l->type = lights_types[i].type;
        r = lights_types[i].fn(p, ps, l);
        if (r == MCS_OK)
            pbrt_warn_unused(p, ps, "LightSource");
        return r;
    }
    pbrt_warn(p, "LightSource \"%s\" is not supported; skipped", type);
    return MCS_OK;
}

mcs_result pbrt_dir_light_source(struct pbrt_parser *p)
{
    char type[PBRT_MAX_TOKEN_LEN + 1];
    struct pbrt_params ps;
    mcs_result r = pbrt_expect_typed(p, type, sizeof(type), &ps);
    if (r != MCS_OK)
        return r;
    r = lights_add(p, type, &ps);
    pbrt_params_fini(&ps);
    return r;
}

/* AreaLightSource "diffuse": every following shape in the attribute block emits. */
mcs_result pbrt_dir_area_light_source(struct pbrt_parser *p)
{
    char type[PBRT_MAX_TOKEN_LEN + 1];
    struct pbrt_params ps;
    mcs_result r = pbrt_expect_typed(p, type, sizeof(type), &ps);
    if (r != MCS_OK)
        return r;
    if (strcmp(type, "diffuse") != 0) {
        pbrt_warn(p, "AreaLightSource \"%s\" is not supported; ignored", type);
        pbrt_params_fini(&ps);
        return MCS_OK;
    }
    struct scene_emission e = {true, false, v3(1, 1, 1)};
    int nsamples = LIGHTS_DEFAULT_NSAMPLES;
    r = lights_power(p, &ps, "L", &e.L);
    if (r == MCS_OK)
        r = pbrt_param_bool(&ps, "twosided", &e.two_sided, p->err, p->err_len);
    if (r == MCS_OK)
        r = pbrt_param_int(&ps, "nsamples", &nsamples, p->err, p->err_len);
    if (r == MCS_OK) {
        e.present = !v3_is_black(e.L); /* a black emitter is no light (nothing to sample) */
        p->gs.area = e;
        pbrt_warn_unused(p, &ps, "AreaLightSource");
    }
    pbrt_params_fini(&ps);
    return r;
}
