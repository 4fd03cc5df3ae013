/*
 * lights: light list, selection table, sampling and densities (see lights.h).
 *
 * Divisions: construction (one entry per emitting triangle or sphere, then the scene's
 * point/spot/distant/infinite lights; powers; the selection table and env-map tables only where
 * needed); sampling per kind; the densities MIS asks for when a BSDF-sampled ray hits an
 * emitter or escapes to the environment.
 */
#include "lights.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#define LIGHTS_SPHERE_CONE_EPS 1e-6f /* 1 − cos θmax below this: cone too thin, sample by area */

/* ---- construction --------------------------------------------------------------------------- */

static float lights_luminance(struct vec3 c)
{
    return fmaxf(0.0f, v3_luminance(c));
}

static float lights_triangle_area(const struct scene_mesh *m, uint32_t prim)
{
    const uint32_t *idx = m->indices + 3 * (size_t)prim;
    struct vec3 e1 = v3_sub(m->positions[idx[1]], m->positions[idx[0]]);
    struct vec3 e2 = v3_sub(m->positions[idx[2]], m->positions[idx[0]]);
    return 0.5f * v3_length(v3_cross(e1, e2));
}

static float lights_det3(const struct mat4 *m)
{
    const double(*a)[4] = m->m;
    return (float)fabs(a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1]) -
                       a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0]) +
                       a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0]));
}

/*
 * Sampling weight of texel (u, v) of a luminance image: the largest value the bilinear lookup
 * takes over the texel's area, i.e. the maximum of the texel itself and of its four corners
 * (each the mean of the 2 × 2 texels around it; the lookup wraps in both directions, as
 * texture_image_lookup_latlong does). Weighting by the texel alone would give a dark texel next
 * to the sun a tiny probability while the lookup inside it blends in the sun: radiance/pdf spikes
 * of 100× and more. With the maximum, radiance/pdf stays bounded inside every texel.
 */
static float lights_env_weight(const float *lum, size_t nu, size_t nv, size_t u, size_t v)
{
    size_t um = (u + nu - 1) % nu, up = (u + 1) % nu, vm = (v + nv - 1) % nv, vp = (v + 1) % nv;
    const float *r0 = lum + vm * nu, *r1 = lum + v * nu, *r2 = lum + vp * nu;
    float c = r1[u];
    float corner[4] = {r0[um] + r0[u] + r1[um] + r1[u], r0[u] + r0[up] + r1[u] + r1[up],
                       r1[um] + r1[u] + r2[um] + r2[u], r1[u] + r1[up] + r2[u] + r2[up]};
    float w = c;
    for (int k = 0; k < 4; k++)
        w = fmaxf(w, 0.25f * corner[k]);
    return w;
}

/* Mean luminance of a lat-long map over the sphere (texels weighted by sin θ), and its table. */
static mcs_result lights_env_table(struct lights_env *e, float *mean_lum)
{
    const struct texture_image *img = e->light->infinite.env_map;
    size_t nu = (size_t)img->width, nv = (size_t)img->height;
    if (nu * nv > DISTRIB_MAX_SIZE)
        return MCS_ERR_TOO_BIG;
    float *lum = malloc(nu * nv * sizeof *lum), *f = malloc(nu * nv * sizeof *f);
    if (!lum || !f) {
        free(lum);
        free(f);
        return MCS_ERR_OUT_OF_MEMORY;
    }
    for (size_t i = 0; i < nu * nv; i++)
        lum[i] = lights_luminance(v3(img->rgb[3 * i], img->rgb[3 * i + 1], img->rgb[3 * i + 2]));
    double sum = 0.0, wsum = 0.0;
    for (size_t v = 0; v < nv; v++) {
        float sin_theta = sinf((float)VM_PI * ((float)v + 0.5f) / (float)nv);
        for (size_t u = 0; u < nu; u++) {
            f[v * nu + u] = lights_env_weight(lum, nu, nv, u, v) * sin_theta;
            sum += (double)lum[v * nu + u] * sin_theta;
        }
        wsum += (double)sin_theta * (double)nu;
    }
    *mean_lum = wsum > 0.0 ? (float)(sum / wsum) : 0.0f;
    mcs_result r = distrib2d_init(&e->dist, f, nu, nv);
    free(lum);
    free(f);
    return r;
}

static uint32_t lights_count(const struct scene *sc)
{
    uint64_t n = sc->num_lights;
    for (uint32_t i = 0; i < sc->num_meshes; i++)
        if (sc->meshes[i].emission.present)
            n += sc->meshes[i].num_triangles;
    for (uint32_t j = 0; j < sc->num_spheres; j++)
        n += sc->spheres[j].emission.present;
    return n >= UINT32_MAX ? UINT32_MAX : (uint32_t)n;
}

static void lights_add_shapes(struct lights *L)
{
    const struct scene *sc = L->sc;
    for (uint32_t i = 0; i < sc->num_meshes; i++) {
        const struct scene_mesh *m = &sc->meshes[i];
        L->mesh_first[i] = LIGHTS_NONE;
        if (!m->emission.present)
            continue;
        L->mesh_first[i] = L->count;
        float sides = m->emission.two_sided ? 2.0f : 1.0f;
        for (uint32_t t = 0; t < m->num_triangles; t++) {
            struct lights_light *l = &L->list[L->count++];
            l->kind = LIGHTS_TRIANGLE;
            l->shape = i;
            l->prim = t;
            l->area = lights_triangle_area(m, t);
            l->power = lights_luminance(m->emission.L) * l->area * (float)VM_PI * sides;
        }
    }
    for (uint32_t j = 0; j < sc->num_spheres; j++) {
        const struct scene_sphere *sp = &sc->spheres[j];
        L->sphere_light[j] = LIGHTS_NONE;
        L->sphere_det[j] = lights_det3(&sp->object_to_world);
        if (!sp->emission.present)
            continue;
        L->sphere_light[j] = L->count;
        struct lights_light *l = &L->list[L->count++];
        l->kind = LIGHTS_SPHERE;
        l->shape = j;
        /* Exact for similarity transforms; otherwise only the selection weight is approximate. */
        l->area = (float)(4.0 * VM_PI) * sp->world_radius * sp->world_radius;
        float sides = sp->emission.two_sided ? 2.0f : 1.0f;
        l->power = lights_luminance(sp->emission.L) * l->area * (float)VM_PI * sides;
    }
}

static mcs_result lights_add_scene_lights(struct lights *L)
{
    const struct scene *sc = L->sc;
    float disc = (float)VM_PI * L->radius * L->radius; /* scene cross-section */
    for (uint32_t i = 0; i < sc->num_lights; i++) {
        const struct scene_light *s = &sc->lights[i];
        struct lights_light *l = &L->list[L->count++];
        l->shape = i;
        switch (s->type) {
        case SCENE_LIGHT_POINT:
            l->kind = LIGHTS_POINT;
            l->power = (float)(4.0 * VM_PI) * lights_luminance(s->point.I);
            break;
        case SCENE_LIGHT_SPOT:
            l->kind = LIGHTS_SPOT;
            l->power = (float)(2.0 * VM_PI) * lights_luminance(s->spot.I) *
                       (1.0f - 0.5f * (s->spot.cos_falloff_start + s->spot.cos_total_width));
            break;
        case SCENE_LIGHT_DISTANT:
            l->kind = LIGHTS_DISTANT;
            l->power = disc * lights_luminance(s->distant.L);
            break;
        case SCENE_LIGHT_INFINITE: {
            l->kind = LIGHTS_INFINITE;
            l->env = L->num_env;
            struct lights_env *e = &L->env[L->num_env];
            L->env_light[L->num_env++] = L->count - 1;
            e->light = s;
            float mean = 1.0f;
            if (s->infinite.env_map) {
                mcs_result r = lights_env_table(e, &mean);
                if (r != MCS_OK)
                    return r;
                e->has_map = true;
            }
            l->power = disc * lights_luminance(s->infinite.L) * mean;
            break;
        }
        }
    }
    return MCS_OK;
}

static mcs_result lights_build_selection(struct lights *L, enum lights_select strategy)
{
    double total = 0.0;
    for (uint32_t i = 0; i < L->count; i++)
        total += L->list[i].power;
    bool uniform = strategy == LIGHTS_SELECT_UNIFORM || !(total > 0.0) || L->count <= 1;
    for (uint32_t i = 0; i < L->count; i++)
        L->pmf[i] = uniform ? 1.0f / (float)L->count : (float)(L->list[i].power / total);
    if (uniform)
        return MCS_OK;
    float *w = malloc(L->count * sizeof *w);
    if (!w)
        return MCS_ERR_OUT_OF_MEMORY;
    for (uint32_t i = 0; i < L->count; i++)
        w[i] = L->list[i].power;
    mcs_result r = distrib1d_init(&L->select, w, L->count);
    free(w);
    if (r != MCS_OK)
        return r;
    /* The table's own cell probabilities, so pick and pmf agree to the last bit. */
    for (uint32_t i = 0; i < L->count; i++)
        L->pmf[i] = L->select.cdf[i + 1] - L->select.cdf[i];
    L->use_table = true;
    return MCS_OK;
}

mcs_result lights_init(struct lights *L, const struct scene *sc, struct vec3 center, float radius,
                       enum lights_select strategy)
{
    if (!L || !sc)
        return MCS_ERR_INVALID_ARGUMENT;
    memset(L, 0, sizeof *L);
    L->sc = sc;
    L->center = center;
    L->radius = radius;
    uint32_t n = lights_count(sc);
    if (n == UINT32_MAX)
        return MCS_ERR_TOO_BIG;
    uint32_t nenv = 0;
    for (uint32_t i = 0; i < sc->num_lights; i++)
        nenv += sc->lights[i].type == SCENE_LIGHT_INFINITE;
    /* calloc(0) may return NULL: allocate at least one element of each array. */
    L->list = calloc(n + 1, sizeof *L->list);
    L->pmf = calloc(n + 1, sizeof *L->pmf);
    L->mesh_first = calloc(sc->num_meshes + 1, sizeof *L->mesh_first);
    L->sphere_light = calloc(sc->num_spheres + 1, sizeof *L->sphere_light);
    L->sphere_det = calloc(sc->num_spheres + 1, sizeof *L->sphere_det);
    L->env = calloc(nenv + 1, sizeof *L->env);
    L->env_light = calloc(nenv + 1, sizeof *L->env_light);
    mcs_result r = MCS_ERR_OUT_OF_MEMORY;
    if (!L->list || !L->pmf || !L->mesh_first || !L->sphere_light || !L->sphere_det || !L->env ||
        !L->env_light)
        goto fail;
    lights_add_shapes(L);
    r = lights_add_scene_lights(L);
    if (r != MCS_OK)
        goto fail;
    r = lights_build_selection(L, strategy);
    if (r != MCS_OK)
        goto fail;
    return MCS_OK;
fail:
    lights_fini(L);
    return r;
}

void lights_fini(struct lights *L)
{
    if (!L)
        return;
    for (uint32_t k = 0; L->env && k < L->num_env; k++)
        distrib2d_fini(&L->env[k].dist);
    distrib1d_fini(&L->select);
    free(L->list);
    free(L->pmf);
    free(L->mesh_first);
    free(L->sphere_light);
    free(L->sphere_det);
    free(L->env);
    free(L->env_light);
    memset(L, 0, sizeof *L);
}

uint32_t lights_pick(const struct lights *L, float u, float *pmf)
{
    if (L->count == 0) {
        *pmf = 0.0f;
        return LIGHTS_NONE;
    }
    uint32_t i;
    if (L->use_table) {
        i = (uint32_t)distrib1d_cell(&L->select, u);
    } else {
        i = (uint32_t)(u * (float)L->count);
        if (i >= L->count)
            i = L->count - 1;
    }
    *pmf = L->pmf[i];
    return i;
}

/* ---- area lights ---------------------------------------------------------------------------- */

struct vec3 lights_area_radiance(const struct embree_surface *s, struct vec3 w)
{
    const struct scene_emission *e = s->emission;
    if (!e->present)
        return v3(0, 0, 0);
    if (!e->two_sided && v3_dot(s->ng, w) <= 0.0f)
        return v3(0, 0, 0);
    return e->L;
}

/* Density per unit world area of a point sampled uniformly by area in object space (Nanson). */
static float lights_sphere_area_density(const struct lights *L, uint32_t j, struct vec3 p_world)
{
    const struct scene_sphere *sp = &L->sc->spheres[j];
    struct vec3 po = m4_point(&sp->world_to_object, p_world);
    struct vec3 n = v3_normalize(po);
    float stretch = L->sphere_det[j] * v3_length(m4_normal(&sp->world_to_object, n));
    float obj_area = (float)(4.0 * VM_PI) * sp->radius * sp->radius;
    return stretch > 0.0f ? 1.0f / (obj_area * stretch) : 0.0f;
}

/* cos θmax of the cone a similarity sphere subtends at p; ≤ −1 (no cone) when p is inside. */
static float lights_sphere_cone(const struct scene_sphere *sp, struct vec3 p, float *dist_c)
{
    struct vec3 dc = v3_sub(sp->center, p);
    float d2 = v3_dot(dc, dc), r2 = sp->world_radius * sp->world_radius;
    *dist_c = sqrtf(d2);
    if (!sp->uniform || d2 <= r2)
        return -2.0f;
    float sin2 = r2 / d2;
    float cos_max = sqrtf(fmaxf(0.0f, 1.0f - sin2));
    return 1.0f - cos_max < LIGHTS_SPHERE_CONE_EPS ? -2.0f : cos_max;
}

/* Convert an area density at point q with normal n, seen from p along wi, to solid angle. */
static float lights_area_to_solid(float pdf_area, struct vec3 p, struct vec3 q, struct vec3 n,
                                  struct vec3 wi)
{
    struct vec3 d = v3_sub(q, p);
    float cos_l = fabsf(v3_dot(n, wi));
    return cos_l > 0.0f ? pdf_area * v3_dot(d, d) / cos_l : 0.0f;
}

static bool lights_sample_sphere(const struct lights *L, uint32_t j, struct vec3 p,
                                 const float u[2], struct lights_sample *out)
{
    const struct scene_sphere *sp = &L->sc->spheres[j];
    float dist_c;
    float cos_max = lights_sphere_cone(sp, p, &dist_c);
    struct vec3 q;
    if (cos_max > -1.0f) {
        /* Uniform in the cone, then the nearest intersection with the sphere */
        struct vec3 axis = v3_scale(v3_sub(sp->center, p), 1.0f / dist_c), s, t;
        v3_basis(axis, &s, &t);
        struct vec3 l = sample_uniform_cone(u, cos_max);
        struct vec3 w = v3_add(v3_add(v3_scale(s, l.x), v3_scale(t, l.y)), v3_scale(axis, l.z));
        float b = dist_c * l.z; /* projection of the centre on w */
        float h2 = sp->world_radius * sp->world_radius - (dist_c * dist_c - b * b);
        float tq = b - sqrtf(fmaxf(0.0f, h2));
        q = v3_add(p, v3_scale(w, tq));
        out->pdf = sample_uniform_cone_pdf(cos_max);
    } else {
        struct vec3 po = v3_scale(sample_uniform_sphere(u), sp->radius);
        q = m4_point(&sp->object_to_world, po);
        out->pdf = 0.0f; /* set below once the direction is known */
    }
    struct vec3 d = v3_sub(q, p);
    out->dist = v3_length(d);
    if (!(out->dist > 0.0f))
        return false;
    out->wi = v3_scale(d, 1.0f / out->dist);
    struct vec3 n =
        v3_normalize(m4_normal(&sp->world_to_object, m4_point(&sp->world_to_object, q)));
    if (sp->reverse_orientation)
        n = v3_neg(n);
    if (!(cos_max > -1.0f))
        out->pdf = lights_area_to_solid(lights_sphere_area_density(L, j, q), p, q, n, out->wi);
    bool emits = sp->emission.two_sided || v3_dot(n, out->wi) < 0.0f;
    out->Li = emits ? sp->emission.L : v3(0, 0, 0);
    return emits && out->pdf > 0.0f;
}

static bool lights_sample_triangle(const struct lights *L, const struct lights_light *l,
                                   struct vec3 p, const float u[2], struct lights_sample *out)
{
    const struct scene_mesh *m = &L->sc->meshes[l->shape];
    struct vec2 b = sample_uniform_triangle(u);
    struct embree_surface s;
    embree_surface_triangle(m, l->prim, b.y, 1.0f - b.x - b.y, 0, &s);
    struct vec3 d = v3_sub(s.p, p);
    out->dist = v3_length(d);
    if (!(out->dist > 0.0f) || !(l->area > 0.0f))
        return false;
    out->wi = v3_scale(d, 1.0f / out->dist);
    out->Li = lights_area_radiance(&s, v3_neg(out->wi));
    out->pdf = lights_area_to_solid(1.0f / l->area, p, s.p, s.ng, out->wi);
    return !v3_is_black(out->Li) && out->pdf > 0.0f;
}

uint32_t lights_of_surface(const struct lights *L, const struct embree_surface *s)
{
    if (!s->emission->present)
        return LIGHTS_NONE;
    if (s->geom < L->sc->num_meshes)
        return L->mesh_first[s->geom] + s->prim;
    return L->sphere_light[s->geom - L->sc->num_meshes];
}

float lights_area_pdf(const struct lights *L, uint32_t i, struct vec3 p,
                      const struct embree_surface *s, struct vec3 wi)
{
    const struct lights_light *l = &L->list[i];
    if (l->kind == LIGHTS_TRIANGLE)
        return l->area > 0.0f ? lights_area_to_solid(1.0f / l->area, p, s->p, s->ng, wi) : 0.0f;
    const struct scene_sphere *sp = &L->sc->spheres[l->shape];
    float dist_c;
    float cos_max = lights_sphere_cone(sp, p, &dist_c);
    if (cos_max > -1.0f)
        return sample_uniform_cone_pdf(cos_max);
    return lights_area_to_solid(lights_sphere_area_density(L, l->shape, s->p), p, s->p, s->ng, wi);
}

/* ---- environment ----------------------------------------------------------------------------- */

/* Light-space (s, t) = (φ/2π, θ/π) of world direction w; *sin_theta for the Jacobian. */
static struct vec2 lights_env_st(const struct scene_light *sl, struct vec3 w, float *sin_theta)
{
    struct vec3 d = v3_normalize(m4_vector(&sl->infinite.world_to_light, w));
    float cos_t = fminf(1.0f, fmaxf(-1.0f, d.z));
    float phi = atan2f(d.y, d.x);
    if (phi < 0.0f)
        phi += (float)(2.0 * VM_PI);
    *sin_theta = sqrtf(fmaxf(0.0f, 1.0f - cos_t * cos_t));
    struct vec2 st = {phi * (float)VM_INV_2PI, acosf(cos_t) * (float)VM_INV_PI};
    return st;
}

struct vec3 lights_env_radiance(const struct lights *L, uint32_t k, struct vec3 w)
{
    const struct scene_light *sl = L->env[k].light;
    if (!sl->infinite.env_map)
        return sl->infinite.L;
    float sin_t;
    struct vec2 st = lights_env_st(sl, w, &sin_t);
    struct vec3 c = texture_image_lookup_latlong(sl->infinite.env_map, st.x, st.y);
    return v3_mul(c, sl->infinite.L);
}

float lights_env_pdf(const struct lights *L, uint32_t k, struct vec3 w)
{
    const struct lights_env *e = &L->env[k];
    if (!e->has_map)
        return sample_uniform_sphere_pdf();
    float sin_t;
    struct vec2 st = lights_env_st(e->light, w, &sin_t);
    if (!(sin_t > 0.0f))
        return 0.0f;
    return distrib2d_pdf(&e->dist, st) / (float)(2.0 * VM_PI * VM_PI) / sin_t;
}

static bool lights_sample_env(const struct lights *L, uint32_t k, const float u[2],
                              struct lights_sample *out)
{
    const struct lights_env *e = &L->env[k];
    const struct scene_light *sl = e->light;
    out->dist = INFINITY;
    if (!e->has_map) {
        out->wi = sample_uniform_sphere(u);
        out->pdf = sample_uniform_sphere_pdf();
        out->Li = sl->infinite.L;
        return true;
    }
    float pdf_st;
    struct vec2 st = distrib2d_sample(&e->dist, u, &pdf_st);
    float theta = st.y * (float)VM_PI, phi = st.x * (float)(2.0 * VM_PI);
    float sin_t = sinf(theta);
    if (!(pdf_st > 0.0f) || !(sin_t > 0.0f))
        return false;
    struct vec3 dl = v3(sin_t * cosf(phi), sin_t * sinf(phi), cosf(theta));
    out->wi = v3_normalize(m4_vector(&sl->infinite.light_to_world, dl));
    out->pdf = pdf_st / (float)(2.0 * VM_PI * VM_PI) / sin_t;
    out->Li =
        v3_mul(texture_image_lookup_latlong(sl->infinite.env_map, st.x, st.y), sl->infinite.L);
    return !v3_is_black(out->Li);
}

/* ---- delta lights -------------------------------------------------------------------------- */

static bool lights_sample_positional(struct vec3 pos, struct vec3 I, struct vec3 p,
                                     struct lights_sample *out)
{
    struct vec3 d = v3_sub(pos, p);
    float d2 = v3_dot(d, d);
    if (!(d2 > 0.0f))
        return false;
    out->dist = sqrtf(d2);
    out->wi = v3_scale(d, 1.0f / out->dist);
    out->Li = v3_scale(I, 1.0f / d2);
    return true;
}

/* pbrt-v3 SpotLight::Falloff: 1 inside the inner cone, 0 outside, a quartic ramp between. */
static float lights_spot_falloff(const struct scene_light *s, struct vec3 w_from_light)
{
    float c = v3_dot(w_from_light, s->spot.direction);
    if (c < s->spot.cos_total_width)
        return 0.0f;
    if (c >= s->spot.cos_falloff_start)
        return 1.0f;
    float delta =
        (c - s->spot.cos_total_width) / (s->spot.cos_falloff_start - s->spot.cos_total_width);
    return (delta * delta) * (delta * delta);
}

bool lights_sample(const struct lights *L, uint32_t i, struct vec3 p, const float u[2],
                   struct lights_sample *out)
{
    const struct lights_light *l = &L->list[i];
    const struct scene_light *s = l->kind >= LIGHTS_POINT ? &L->sc->lights[l->shape] : NULL;
    out->delta = l->kind == LIGHTS_POINT || l->kind == LIGHTS_SPOT || l->kind == LIGHTS_DISTANT;
    out->pdf = 1.0f;
    switch ((enum lights_kind)l->kind) {
    case LIGHTS_TRIANGLE:
        return lights_sample_triangle(L, l, p, u, out);
    case LIGHTS_SPHERE:
        return lights_sample_sphere(L, l->shape, p, u, out);
    case LIGHTS_INFINITE:
        return lights_sample_env(L, l->env, u, out);
    case LIGHTS_POINT:
        return lights_sample_positional(s->point.position, s->point.I, p, out);
    case LIGHTS_SPOT:
        if (!lights_sample_positional(s->spot.position, s->spot.I, p, out))
            return false;
        out->Li = v3_scale(out->Li, lights_spot_falloff(s, v3_neg(out->wi)));
        return !v3_is_black(out->Li);
    case LIGHTS_DISTANT:
        out->wi = s->distant.direction;
        out->dist = INFINITY;
        out->Li = s->distant.L;
        return !v3_is_black(out->Li);
    }
    return false;
}
