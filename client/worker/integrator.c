/*
 * integrator: path tracing with next-event estimation and MIS (see integrator.h).
 *
 * Divisions: the shading frame; next-event estimation; emission found by BSDF-sampled rays
 * (area emitters and the environment), MIS-weighted; the path loop.
 */
#include "integrator.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "integrator_simd.h"
#include "material_eval.h"

/*
 * A vertex's steps are inlined into both loops (integrator_sample, integrator_sample_packet):
 * GCC leaves them out of line once they have two callers, which costs the reference loop 3 % of
 * the render's instructions (callgrind, Cornell box).
 */
#define INTEGRATOR_INLINE __attribute__((always_inline)) inline

/* A tangent shorter than this fraction of dpdu after projection is mostly rounding. */
#define INTEGRATOR_TANGENT_MIN_FRAC 1e-3f

/** Orthonormal shading frame: z = shading normal, x along dpdu where it is defined. */
struct integrator_frame {
    struct vec3 s, t, n;
};

INTEGRATOR_INLINE static void integrator_frame_init(struct integrator_frame *f,
                                                    const struct embree_surface *surf)
{
    f->n = surf->ns;
    /* Scenes without anisotropic materials leave dpdu = 0 (EMBREE_NEED_DPDU): the projection
       below would give s = 0 and the same v3_basis, after two square roots. */
    if (v3_is_black(surf->dpdu)) {
        v3_basis(f->n, &f->s, &f->t);
        return;
    }
    struct vec3 s = v3_sub(surf->dpdu, v3_scale(f->n, v3_dot(f->n, surf->dpdu)));
    float len = v3_length(s);
    if (len > 0.0f && len > INTEGRATOR_TANGENT_MIN_FRAC * v3_length(surf->dpdu)) {
        f->s = v3_scale(s, 1.0f / len);
        f->t = v3_cross(f->n, f->s);
    } else {
        v3_basis(f->n, &f->s, &f->t);
    }
}

static struct vec3 integrator_to_local(const struct integrator_frame *f, struct vec3 v)
{
    return v3(v3_dot(v, f->s), v3_dot(v, f->t), v3_dot(v, f->n));
}

static struct vec3 integrator_to_world(const struct integrator_frame *f, struct vec3 v)
{
    return v3_add(v3_add(v3_scale(f->s, v.x), v3_scale(f->t, v.y)), v3_scale(f->n, v.z));
}

/*
 * The shading frame must not let light through the geometry: a pair (wo, wi) is used only when
 * the shading normal and the geometric normal agree on whether it reflects or transmits
 * (pbrt-v3 decides by the geometric normal; this rejects the rare disagreeing pairs).
 */
static bool integrator_sides_agree(struct vec3 ng, struct vec3 wo, struct vec3 wi, struct vec3 wo_l,
                                   struct vec3 wi_l)
{
    bool geo_reflect = v3_dot(wo, ng) * v3_dot(wi, ng) > 0.0f;
    bool shade_reflect = wo_l.z * wi_l.z > 0.0f;
    return geo_reflect == shade_reflect;
}

/** Per-path state carried from one vertex to the next. */
struct integrator_path {
    struct vec3 L;      /* radiance gathered so far */
    struct vec3 beta;   /* throughput */
    float eta_scale;    /* product of eta² over transmissions (Russian roulette) */
    bool specular;      /* the last bounce was a delta lobe (or the camera) */
    float bsdf_pdf;     /* solid-angle pdf of the last BSDF sample */
    struct vec3 prev_p; /* the last shading point */
};

/* rng_prefetch2 covers a vertex's dimensions when they fill exactly two aligned blocks. */
_Static_assert(INTEGRATOR_DIM_BOUNCE0 % RNG_WORDS_PER_BLOCK == 0 &&
                   INTEGRATOR_DIMS_PER_BOUNCE == 2 * RNG_WORDS_PER_BLOCK,
               "a vertex's random dimensions must be two aligned Philox blocks");

static uint32_t integrator_dim(uint32_t bounce, uint32_t offset)
{
    return INTEGRATOR_DIM_BOUNCE0 + bounce * INTEGRATOR_DIMS_PER_BOUNCE + offset;
}

/* ---- next-event estimation ------------------------------------------------------------------ */

/** A shadow ray and what it brings when nothing blocks it. */
struct integrator_shadow {
    struct vec3 org, dir;
    float tmax;
    struct vec3 contrib; /* β·f·Li·weight/pdf: added to L when the ray is unoccluded */
};

/* Next-event estimation up to the visibility test; false when it contributes nothing. */
INTEGRATOR_INLINE static bool
integrator_nee_prepare(const struct integrator *it, const struct embree_surface *s,
                       const struct integrator_frame *fr, const struct bsdf *b, struct vec3 wo,
                       struct vec3 wo_l, uint32_t bounce, struct rng_stream *rng,
                       const struct integrator_path *path, struct integrator_shadow *sh)
{
    float pmf;
    uint32_t li = lights_pick(
        it->lights, rng_float(rng, integrator_dim(bounce, INTEGRATOR_DIM_LIGHT_PICK)), &pmf);
    if (li == LIGHTS_NONE || !(pmf > 0.0f))
        return false;
    float u[2] = {rng_float(rng, integrator_dim(bounce, INTEGRATOR_DIM_LIGHT_U)),
                  rng_float(rng, integrator_dim(bounce, INTEGRATOR_DIM_LIGHT_U + 1))};
    struct lights_sample ls;
    if (!lights_sample(it->lights, li, s->p, u, &ls))
        return false;
    struct vec3 wi_l = integrator_to_local(fr, ls.wi);
    if (!integrator_sides_agree(s->ng, wo, ls.wi, wo_l, wi_l))
        return false;
    float pdf_bsdf;
    struct vec3 f = v3_scale(bsdf_eval_pdf(b, wo_l, wi_l, &pdf_bsdf), fabsf(wi_l.z));
    if (v3_is_black(f))
        return false;
    float weight = 1.0f;
    if (!ls.delta)
        weight = sample_power_heuristic(1.0f, pmf * ls.pdf, 1.0f, pdf_bsdf);
    sh->org = embree_spawn_origin(s, ls.wi);
    sh->dir = ls.wi;
    sh->tmax = isinf(ls.dist) ? INFINITY : ls.dist * (1.0f - EMBREE_SHADOW_SHORTEN);
    struct vec3 c = v3_scale(v3_mul(f, ls.Li), weight / (pmf * ls.pdf));
    sh->contrib = v3_mul(path->beta, c);
    return true;
}

static void integrator_nee(const struct integrator *it, const struct embree_surface *s,
                           const struct integrator_frame *fr, const struct bsdf *b, struct vec3 wo,
                           struct vec3 wo_l, uint32_t bounce, struct rng_stream *rng,
                           struct integrator_path *path, struct integrator_counters *cnt)
{
    struct integrator_shadow sh;
    if (!integrator_nee_prepare(it, s, fr, b, wo, wo_l, bounce, rng, path, &sh))
        return;
    cnt->shadow_rays++;
    if (!embree_scene_occluded(it->es, sh.org, sh.dir, sh.tmax))
        path->L = v3_add(path->L, sh.contrib);
}

/* ---- emission found along the path ---------------------------------------------------------- */

INTEGRATOR_INLINE static void integrator_add_emitted(const struct integrator *it,
                                                     const struct embree_surface *s,
                                                     struct vec3 dir, struct integrator_path *path)
{
    struct vec3 Le = lights_area_radiance(s, v3_neg(dir));
    if (v3_is_black(Le))
        return;
    float weight = 1.0f;
    if (!path->specular) {
        uint32_t li = lights_of_surface(it->lights, s);
        float light_pdf = li == LIGHTS_NONE
                              ? 0.0f
                              : lights_pmf(it->lights, li) *
                                    lights_area_pdf(it->lights, li, path->prev_p, s, dir);
        weight = sample_power_heuristic(1.0f, path->bsdf_pdf, 1.0f, light_pdf);
    }
    path->L = v3_add(path->L, v3_scale(v3_mul(path->beta, Le), weight));
}

INTEGRATOR_INLINE static void integrator_add_env(const struct integrator *it, struct vec3 dir,
                                                 struct integrator_path *path)
{
    const struct lights *L = it->lights;
    for (uint32_t k = 0; k < L->num_env; k++) {
        struct vec3 Le = lights_env_radiance(L, k, dir);
        if (v3_is_black(Le))
            continue;
        float weight = 1.0f;
        if (!path->specular) {
            float light_pdf = lights_pmf(L, L->env_light[k]) * lights_env_pdf(L, k, dir);
            weight = sample_power_heuristic(1.0f, path->bsdf_pdf, 1.0f, light_pdf);
        }
        path->L = v3_add(path->L, v3_scale(v3_mul(path->beta, Le), weight));
    }
}

/* ---- the path loop -------------------------------------------------------------------------- */

/* The G-buffers of a first hit with shading normal ns at distance t. */
static void integrator_features_at(const struct bsdf *b, struct vec3 ns, float t, struct vec3 wo_l,
                                   uint32_t features, struct mcs_sample *out)
{
    if (features & MCS_FEATURE_ALBEDO) {
        struct vec3 a = bsdf_albedo(b, wo_l);
        out->albedo[0] = a.x;
        out->albedo[1] = a.y;
        out->albedo[2] = a.z;
    }
    out->normal[0] = ns.x;
    out->normal[1] = ns.y;
    out->normal[2] = ns.z;
    out->depth = t;
}

static void integrator_features(const struct bsdf *b, const struct embree_surface *s,
                                struct vec3 wo_l, uint32_t features, struct mcs_sample *out)
{
    integrator_features_at(b, s->ns, s->t, wo_l, features, out);
}

/* Sample the BSDF and update the path; false when the path ends. */
INTEGRATOR_INLINE static bool
integrator_scatter(const struct integrator_frame *fr, const struct embree_surface *s,
                   const struct bsdf *b, struct vec3 wo, struct vec3 wo_l, uint32_t bounce,
                   struct rng_stream *rng, struct integrator_path *path, struct vec3 *dir)
{
    float u1 = rng_float(rng, integrator_dim(bounce, INTEGRATOR_DIM_BSDF_LOBE));
    float u2[2] = {rng_float(rng, integrator_dim(bounce, INTEGRATOR_DIM_BSDF_U)),
                   rng_float(rng, integrator_dim(bounce, INTEGRATOR_DIM_BSDF_U + 1))};
    struct bsdf_sample bs;
    if (!bsdf_sample(b, wo_l, u1, u2, &bs) || !(bs.pdf > 0.0f))
        return false;
    struct vec3 wi = integrator_to_world(fr, bs.wi);
    bool specular = (bs.flags & BSDF_SPECULAR) != 0;
    if (!specular && !integrator_sides_agree(s->ng, wo, wi, wo_l, bs.wi))
        return false;
    path->beta = v3_mul(path->beta, v3_scale(bs.f, fabsf(bs.wi.z) / bs.pdf));
    if (bs.flags & BSDF_TRANSMISSION)
        path->eta_scale *= bs.eta * bs.eta;
    path->specular = specular;
    path->bsdf_pdf = bs.pdf;
    path->prev_p = s->p;
    *dir = wi;
    return !v3_is_black(path->beta);
}

/* Russian roulette at vertex `bounce`; false when the path is terminated. */
INTEGRATOR_INLINE static bool integrator_roulette(uint32_t bounce, struct rng_stream *rng,
                                                  struct integrator_path *path)
{
    if (bounce <= INTEGRATOR_RR_MIN_BOUNCE)
        return true;
    float m = v3_max_component(v3_scale(path->beta, path->eta_scale));
    if (!(m < INTEGRATOR_RR_THRESHOLD))
        return true;
    float q = fmaxf(INTEGRATOR_RR_Q_MIN, 1.0f - m);
    if (rng_float(rng, integrator_dim(bounce, INTEGRATOR_DIM_RR)) < q)
        return false;
    path->beta = v3_scale(path->beta, 1.0f / (1.0f - q));
    return true;
}

/* A camera path's start, and its sample's features cleared. */
static void integrator_path_start(struct integrator_path *path, struct mcs_sample *out)
{
    *path = (struct integrator_path){
        .L = v3(0, 0, 0), .beta = v3(1, 1, 1), .eta_scale = 1.0f, .specular = true};
    memset(out->albedo, 0, sizeof out->albedo);
    memset(out->normal, 0, sizeof out->normal);
    out->depth = 0.0f;
}

static void integrator_path_end(const struct integrator_path *path, struct mcs_sample *out)
{
    out->rgb[0] = path->L.x;
    out->rgb[1] = path->L.y;
    out->rgb[2] = path->L.z;
}

void integrator_sample(const struct integrator *it, struct vec3 org, struct vec3 dir,
                       struct rng_stream *rng, struct mcs_sample *out,
                       struct integrator_counters *cnt)
{
    struct integrator_path path;
    integrator_path_start(&path, out);

    for (uint32_t bounce = 0;; bounce++) {
        struct embree_surface s;
        cnt->rays++;
        if (!embree_scene_intersect(it->es, org, dir, INFINITY, bounce == 0, &s)) {
            integrator_add_env(it, dir, &path);
            break;
        }
        integrator_add_emitted(it, &s, dir, &path);
        if (bounce >= it->maxdepth && bounce > 0)
            break;

        struct bsdf b;
        material_eval(it->sc, s.material, s.uv, &b);
        struct integrator_frame fr;
        integrator_frame_init(&fr, &s);
        struct vec3 wo = v3_neg(dir), wo_l = integrator_to_local(&fr, wo);
        if (bounce == 0)
            integrator_features(&b, &s, wo_l, it->features, out);
        if (bounce >= it->maxdepth || b.nlobes == 0)
            break;
        /* The vertex scatters: it reads both of its blocks, so compute them together. */
        rng_prefetch2(rng, integrator_dim(bounce, 0));

        if (!bsdf_is_delta(&b))
            integrator_nee(it, &s, &fr, &b, wo, wo_l, bounce, rng, &path, cnt);
        if (!integrator_scatter(&fr, &s, &b, wo, wo_l, bounce, rng, &path, &dir))
            break;
        if (!integrator_roulette(bounce, rng, &path))
            break;
        org = embree_spawn_origin(&s, dir);
    }
    integrator_path_end(&path, out);
}

/* ---- the packet loop ------------------------------------------------------------------------ */

/* Lanes of struct integrator_packet: enough for a packet and for a wave. */
#define INTEGRATOR_LANES (INTEGRATOR_WAVE > EMBREE_PACKET ? INTEGRATOR_WAVE : EMBREE_PACKET)

/**
 * The lanes of a packet or a wave: each one a camera path of integrator_sample, advanced in
 * lockstep (a packet uses the first EMBREE_PACKET lanes).
 */
struct integrator_packet {
    _Alignas(EMBREE_PACKET_ALIGN) int valid[INTEGRATOR_LANES];     /* paths still tracing */
    _Alignas(EMBREE_PACKET_ALIGN) int shadow_on[INTEGRATOR_LANES]; /* lanes with a shadow ray */
    struct integrator_path path[INTEGRATOR_LANES];
    struct vec3 org[INTEGRATOR_LANES], dir[INTEGRATOR_LANES];
    struct vec3 sorg[INTEGRATOR_LANES], sdir[INTEGRATOR_LANES], scontrib[INTEGRATOR_LANES];
    float stmax[INTEGRATOR_LANES];
    struct embree_surface surf[INTEGRATOR_LANES];
    struct embree_hit h[INTEGRATOR_LANES]; /* the wave-simd loop's hits before their surface */
    bool hit[INTEGRATOR_LANES], occluded[INTEGRATOR_LANES];
};

/*
 * Vertex `bounce` of lane i after its trace: integrator_sample's loop body step for step (kept
 * apart from it: one function shared by both loops is left out of line by GCC, +3 % of the
 * render's instructions), except that the shadow ray is left in the packet. Its contribution
 * only adds to L, which nothing later in the vertex reads, so adding it after the packet's
 * occlusion test keeps the reference's order of operations. False when the path ends.
 */
static bool integrator_packet_vertex(const struct integrator *it, struct integrator_packet *pk,
                                     unsigned i, uint32_t bounce, struct rng_stream *rng,
                                     struct mcs_sample *out)
{
    struct integrator_path *path = &pk->path[i];
    const struct embree_surface *s = &pk->surf[i];
    if (!pk->hit[i]) {
        integrator_add_env(it, pk->dir[i], path);
        return false;
    }
    integrator_add_emitted(it, s, pk->dir[i], path);
    if (bounce >= it->maxdepth && bounce > 0)
        return false;
    struct bsdf b;
    material_eval(it->sc, s->material, s->uv, &b);
    struct integrator_frame fr;
    integrator_frame_init(&fr, s);
    struct vec3 wo = v3_neg(pk->dir[i]), wo_l = integrator_to_local(&fr, wo);
    if (bounce == 0)
        integrator_features(&b, s, wo_l, it->features, out);
    if (bounce >= it->maxdepth || b.nlobes == 0)
        return false;
    rng_prefetch2(rng, integrator_dim(bounce, 0));
    struct integrator_shadow sh;
    if (!bsdf_is_delta(&b) &&
        integrator_nee_prepare(it, s, &fr, &b, wo, wo_l, bounce, rng, path, &sh)) {
        pk->shadow_on[i] = EMBREE_LANE_ON;
        pk->sorg[i] = sh.org;
        pk->sdir[i] = sh.dir;
        pk->stmax[i] = sh.tmax;
        pk->scontrib[i] = sh.contrib;
    }
    if (!integrator_scatter(&fr, s, &b, wo, wo_l, bounce, rng, path, &pk->dir[i]))
        return false;
    if (!integrator_roulette(bounce, rng, path))
        return false;
    pk->org[i] = embree_spawn_origin(s, pk->dir[i]);
    return true;
}

/* Trace the packet's shadow rays and add the contributions of the unblocked ones. */
static void integrator_packet_shadows(const struct integrator *it, struct integrator_packet *pk,
                                      uint32_t n, struct integrator_counters *cnt)
{
    uint32_t count = 0;
    for (uint32_t i = 0; i < n; i++)
        count += pk->shadow_on[i] == EMBREE_LANE_ON;
    if (count == 0)
        return;
    cnt->shadow_rays += count;
    embree_scene_occluded16(it->es, pk->shadow_on, pk->sorg, pk->sdir, pk->stmax, pk->occluded);
    for (uint32_t i = 0; i < n; i++)
        if (pk->shadow_on[i] == EMBREE_LANE_ON && !pk->occluded[i])
            pk->path[i].L = v3_add(pk->path[i].L, pk->scontrib[i]);
}

void integrator_sample_packet(const struct integrator *it, uint32_t n, const struct vec3 *org,
                              const struct vec3 *dir, struct rng_stream *rng,
                              struct mcs_sample *out, struct integrator_counters *cnt)
{
    struct integrator_packet pk;
    uint32_t live = n;
    for (uint32_t i = 0; i < EMBREE_PACKET; i++) {
        pk.valid[i] = i < n ? EMBREE_LANE_ON : EMBREE_LANE_OFF;
        if (i < n) {
            integrator_path_start(&pk.path[i], &out[i]);
            pk.org[i] = org[i];
            pk.dir[i] = dir[i];
        }
    }
    for (uint32_t bounce = 0; live > 0; bounce++) {
        cnt->rays += live;
        embree_scene_intersect16(it->es, pk.valid, pk.org, pk.dir, bounce == 0, pk.hit, pk.surf);
        for (uint32_t i = 0; i < EMBREE_PACKET; i++)
            pk.shadow_on[i] = EMBREE_LANE_OFF;
        for (uint32_t i = 0; i < n; i++) {
            if (pk.valid[i] != EMBREE_LANE_ON)
                continue;
            if (!integrator_packet_vertex(it, &pk, i, bounce, &rng[i], &out[i])) {
                pk.valid[i] = EMBREE_LANE_OFF;
                live--;
            }
        }
        integrator_packet_shadows(it, &pk, n, cnt);
    }
    for (uint32_t i = 0; i < n; i++)
        integrator_path_end(&pk.path[i], &out[i]);
}

/* ---- the wave loop -------------------------------------------------------------------------- */

/*
 * The listed lanes' closest hits, one ray at a time. Not in Embree packets, not even the
 * camera rays: a packet kernel can find another triangle of a shared edge than rtcIntersect1
 * (one pixel of the Cornell box at 128², 64 spp), and a packet's lanes would depend on where
 * the wave starts, hence on the tile split.
 */
static void integrator_wave_hits(const struct integrator *it, struct integrator_packet *pk,
                                 const uint32_t *lane, uint32_t live, bool camera)
{
    for (uint32_t k = 0; k < live; k++) {
        uint32_t i = lane[k];
        pk->hit[i] =
            embree_scene_intersect(it->es, pk->org[i], pk->dir[i], INFINITY, camera, &pk->surf[i]);
    }
}

/* Compute vertex `bounce`'s two Philox blocks for the listed lanes that hit, all together. */
static void integrator_wave_rng(const struct integrator_packet *pk, const uint32_t *lane,
                                uint32_t live, uint32_t bounce, struct rng_stream *rng)
{
    struct rng_stream *s[INTEGRATOR_WAVE];
    uint32_t m = 0;
    for (uint32_t k = 0; k < live; k++)
        if (pk->hit[lane[k]])
            s[m++] = &rng[lane[k]];
    if (m == 0)
        return;
    uint32_t block = integrator_dim(bounce, 0) / RNG_WORDS_PER_BLOCK;
    rng_fill_lanes(s, m, block);
    rng_fill_lanes(s, m, block + 1);
}

/* The listed lanes' shadow rays, one by one; the unblocked ones add their contribution. */
static void integrator_wave_shadows(const struct integrator *it, struct integrator_packet *pk,
                                    const uint32_t *lane, uint32_t live,
                                    struct integrator_counters *cnt)
{
    for (uint32_t k = 0; k < live; k++) {
        uint32_t i = lane[k];
        if (pk->shadow_on[i] != EMBREE_LANE_ON)
            continue;
        cnt->shadow_rays++;
        if (!embree_scene_occluded(it->es, pk->sorg[i], pk->sdir[i], pk->stmax[i]))
            pk->path[i].L = v3_add(pk->path[i].L, pk->scontrib[i]);
    }
}

struct integrator_simd_batches;
static void integrator_wave_loop(const struct integrator *it, uint32_t n, const struct vec3 *org,
                                 const struct vec3 *dir, struct rng_stream *rng,
                                 struct mcs_sample *out, struct integrator_counters *cnt,
                                 struct integrator_simd_batches *bt);

void integrator_sample_wave(const struct integrator *it, uint32_t n, const struct vec3 *org,
                            const struct vec3 *dir, struct rng_stream *rng, struct mcs_sample *out,
                            struct integrator_counters *cnt)
{
    integrator_wave_loop(it, n, org, dir, rng, out, cnt, NULL);
}

/* ---- the wave loop with SIMD shading -------------------------------------------------------- */

/**
 * The diffuse vertices of a wave queued for integrator_simd_diffuse, and their lanes. The
 * surface batch holds vertices whose embree_surface was built; the fused batch holds hits whose
 * surface is built at the flush, in structure of arrays (tri), straight into d.
 */
struct integrator_simd_batch {
    struct isimd_diffuse d;
    struct embree_tri8 tri; /* fused batch: the slots' hits */
    uint32_t lane[ISIMD_LANES];
    uint32_t li[ISIMD_LANES]; /* fused batch: the light lights_sample samples once p is built,
                                 or LIGHTS_NONE (none, or a triangle the kernel samples) */
    float lpmf[ISIMD_LANES], lu[2][ISIMD_LANES]; /* its pmf and uniforms */
    uint32_t n;
};

/** The wave-simd loop's two batches (integrator_simd_shade). */
struct integrator_simd_batches {
    struct integrator_simd_batch surf, fused;
};

/* n zeroed entries of `size` bytes, NULL when n is 0; *r says whether the allocation failed. */
static void *integrator_table_new(size_t n, size_t size, mcs_result *r)
{
    void *t = n > 0 ? calloc(n, size) : NULL;
    *r = n > 0 && !t ? MCS_ERR_OUT_OF_MEMORY : MCS_OK;
    return t;
}

mcs_result integrator_lambert_table(const struct scene *sc, struct bsdf **out)
{
    if (!sc || !out)
        return MCS_ERR_INVALID_ARGUMENT;
    mcs_result r;
    struct bsdf *t = integrator_table_new(sc->num_materials, sizeof *t, &r);
    *out = t;
    for (uint32_t m = 0; t && m < sc->num_materials; m++) {
        const struct scene_material *mat = &sc->materials[m];
        if (mat->type != SCENE_MATERIAL_MATTE || mat->kd.texture >= 0)
            continue; /* no lobes: material_eval at every hit */
        material_eval(sc, m, (struct vec2){0.0f, 0.0f}, &t[m]);
        if (t[m].nlobes != 1 || t[m].lobe[0].kind != BSDF_LOBE_LAMBERT)
            t[m].nlobes = 0;
    }
    return r;
}

/* The constant Lambert BSDF of a triangle hit without tangent, or NULL (integrator.lambert). */
static const struct bsdf *integrator_simd_lambert(const struct integrator *it,
                                                  const struct embree_surface *s)
{
    if (!it->lambert || s->material >= it->sc->num_materials || s->geom >= it->sc->num_meshes ||
        !v3_is_black(s->dpdu))
        return NULL;
    const struct bsdf *b = &it->lambert[s->material];
    return b->nlobes == 1 ? b : NULL;
}

/* The vertex's BSDF is one Lambert lobe on a triangle without tangent: the SIMD kernel's case. */
static bool integrator_simd_case(const struct integrator *it, const struct embree_surface *s,
                                 const struct bsdf *b)
{
    return s->geom < it->sc->num_meshes && b->nlobes == 1 && b->lobe[0].kind == BSDF_LOBE_LAMBERT &&
           v3_is_black(s->dpdu);
}

static void integrator_simd_put3(float a[3][ISIMD_LANES], uint32_t j, struct vec3 v)
{
    a[0][j] = v.x;
    a[1][j] = v.y;
    a[2][j] = v.z;
}

static struct vec3 integrator_simd_get3(float a[3][ISIMD_LANES], uint32_t j)
{
    return v3(a[0][j], a[1][j], a[2][j]);
}

mcs_result integrator_tri_table(const struct scene *sc, const struct lights *L,
                                struct integrator_tri **out)
{
    if (!sc || !L || !out)
        return MCS_ERR_INVALID_ARGUMENT;
    mcs_result r;
    struct integrator_tri *t = integrator_table_new(L->count, sizeof *t, &r);
    *out = t;
    for (uint32_t li = 0; t && li < L->count; li++) {
        const struct lights_light *l = &L->list[li];
        if (l->kind != LIGHTS_TRIANGLE || !(l->area > 0.0f))
            continue;
        const struct scene_mesh *m = &sc->meshes[l->shape];
        if (v3_is_black(m->emission.L))
            continue;
        const uint32_t *idx = m->indices + 3 * (size_t)l->prim;
        for (uint32_t k = 0; k < 3; k++) {
            struct vec3 v = m->positions[idx[k]];
            struct vec3 nv = m->normals ? m->normals[idx[k]] : v3(0, 0, 1);
            t[li].p[k][0] = v.x;
            t[li].p[k][1] = v.y;
            t[li].p[k][2] = v.z;
            t[li].n[k][0] = nv.x;
            t[li].n[k][1] = nv.y;
            t[li].n[k][2] = nv.z;
        }
        t[li].L[0] = m->emission.L.x;
        t[li].L[1] = m->emission.L.y;
        t[li].L[2] = m->emission.L.z;
        t[li].inv_area = 1.0f / l->area;
        t[li].has_n = m->normals ? -1 : 0;
        t[li].two_sided = m->emission.two_sided ? -1 : 0;
        t[li].flip = m->flip_normal ? -1 : 0;
        t[li].on = -1;
    }
    return r;
}

/*
 * Light li into slot j for the kernel to sample (ISIMD_LIGHT_TRIANGLE) when it is a triangle
 * with an area and a non-black emission (integrator.tri); false for any other light.
 */
static bool integrator_simd_triangle(const struct integrator *it, uint32_t li, float pmf,
                                     const float u[2], struct isimd_diffuse *d, uint32_t j)
{
    if (!it->tri || !it->tri[li].on)
        return false;
    d->lidx[j] = (int32_t)li;
    d->lu[0][j] = u[0];
    d->lu[1][j] = u[1];
    d->lmode[j] = ISIMD_LIGHT_TRIANGLE;
    d->lpdf[j] = pmf;
    return true;
}

/*
 * Light selection of vertex `bounce` (scalar) into slot j of the batch: LIGHTS_NONE when nothing
 * is left to do (no light, or a triangle queued for the kernel), else the light that
 * integrator_simd_sample_light must sample at the vertex, with its pmf and uniforms.
 */
static uint32_t integrator_simd_pick(const struct integrator *it, uint32_t bounce,
                                     struct rng_stream *rng, struct isimd_diffuse *d, uint32_t j,
                                     float *pmf, float u[2])
{
    d->lmode[j] = ISIMD_LIGHT_NONE;
    d->lpdf[j] = 1.0f; /* finite in the lanes without a light */
    uint32_t li = lights_pick(
        it->lights, rng_float(rng, integrator_dim(bounce, INTEGRATOR_DIM_LIGHT_PICK)), pmf);
    if (li == LIGHTS_NONE || !(*pmf > 0.0f))
        return LIGHTS_NONE;
    u[0] = rng_float(rng, integrator_dim(bounce, INTEGRATOR_DIM_LIGHT_U));
    u[1] = rng_float(rng, integrator_dim(bounce, INTEGRATOR_DIM_LIGHT_U + 1));
    return integrator_simd_triangle(it, li, *pmf, u, d, j) ? LIGHTS_NONE : li;
}

/* lights_sample of light li (picked with pmf, uniforms u) seen from p, into slot j. */
static void integrator_simd_sample_light(const struct integrator *it, uint32_t li, float pmf,
                                         const float u[2], struct vec3 p, struct isimd_diffuse *d,
                                         uint32_t j)
{
    struct lights_sample ls;
    if (!lights_sample(it->lights, li, p, u, &ls))
        return;
    d->lmode[j] = ls.delta ? ISIMD_LIGHT_DELTA : ISIMD_LIGHT_AREA;
    integrator_simd_put3(d->lwi, j, ls.wi);
    integrator_simd_put3(d->lli, j, ls.Li);
    d->ldist[j] = ls.dist;
    d->lpdf[j] = pmf * ls.pdf;
}

/* Light selection and sampling of vertex `bounce` (scalar), into slot j of the batch. */
static void integrator_simd_light(const struct integrator *it, struct vec3 p, uint32_t bounce,
                                  struct rng_stream *rng, struct isimd_diffuse *d, uint32_t j)
{
    float pmf, u[2];
    uint32_t li = integrator_simd_pick(it, bounce, rng, d, j, &pmf, u);
    if (li != LIGHTS_NONE)
        integrator_simd_sample_light(it, li, pmf, u, p, d, j);
}

/*
 * The scalar start of a diffuse vertex (emission, G-buffers, light sample) and its queueing
 * into the batch's next slot. A Lambert lobe's albedo does not depend on wo.
 */
static void integrator_simd_queue(const struct integrator *it, struct integrator_packet *pk,
                                  uint32_t i, uint32_t bounce, struct rng_stream *rng,
                                  struct mcs_sample *out, const struct bsdf *b,
                                  struct integrator_simd_batch *bt)
{
    const struct embree_surface *s = &pk->surf[i];
    struct integrator_path *path = &pk->path[i];
    integrator_add_emitted(it, s, pk->dir[i], path);
    if (bounce == 0)
        integrator_features(b, s, s->ns, it->features, out);
    rng_prefetch2(rng, integrator_dim(bounce, 0));
    struct isimd_diffuse *d = &bt->d;
    uint32_t j = bt->n++;
    bt->lane[j] = i;
    integrator_simd_put3(d->n, j, s->ns);
    integrator_simd_put3(d->ng, j, s->ng);
    integrator_simd_put3(d->p, j, s->p);
    d->off[j] = s->offset;
    integrator_simd_put3(d->wo, j, v3_neg(pk->dir[i]));
    integrator_simd_put3(d->kd, j, b->lobe[0].r);
    integrator_simd_put3(d->beta, j, path->beta);
    d->u[0][j] = rng_float(rng, integrator_dim(bounce, INTEGRATOR_DIM_BSDF_U));
    d->u[1][j] = rng_float(rng, integrator_dim(bounce, INTEGRATOR_DIM_BSDF_U + 1));
    integrator_simd_light(it, s->p, bounce, rng, d, j);
}

/*
 * Shade the queued vertices and carry their results into the wave; continuing lanes to next.
 * The shadow rays are traced here, from the batch: a lane's contribution is then added after its
 * vertex's emission and before anything of its next vertex, the order of the reference.
 */
static void integrator_simd_flush(const struct integrator *it, struct integrator_packet *pk,
                                  struct integrator_simd_batch *bt, uint32_t bounce,
                                  struct rng_stream *rng, uint32_t *next, uint32_t *kept,
                                  struct integrator_counters *cnt)
{
    if (bt->n == 0)
        return;
    struct isimd_diffuse *d = &bt->d;
    integrator_simd_diffuse(d);
    for (uint32_t j = 0; j < bt->n; j++) {
        uint32_t i = bt->lane[j];
        struct integrator_path *path = &pk->path[i];
        if (d->shadow[j]) {
            cnt->shadow_rays++;
            if (!embree_scene_occluded(it->es, integrator_simd_get3(d->sorg, j),
                                       integrator_simd_get3(d->lwi, j), d->stmax[j]))
                path->L = v3_add(path->L, integrator_simd_get3(d->scontrib, j));
        }
        if (!d->cont[j])
            continue;
        path->beta = integrator_simd_get3(d->beta, j);
        path->specular = false;
        path->bsdf_pdf = d->bsdf_pdf[j];
        path->prev_p = integrator_simd_get3(d->p, j);
        pk->dir[i] = integrator_simd_get3(d->dir, j);
        pk->org[i] = integrator_simd_get3(d->org, j);
        if (integrator_roulette(bounce, &rng[i], path))
            next[(*kept)++] = i;
    }
    bt->n = 0;
}

/*
 * A fused vertex (INTEGRATOR_VERTEX_FUSED) into the fused batch's next slot: its hit, the ray
 * that arrived, its path and random numbers; its surface, G-buffers and any light sample that
 * needs the shading point come at the flush. Its mesh emits nothing, so no emission is found.
 */
static void integrator_fused_queue(const struct integrator *it, struct integrator_packet *pk,
                                   uint32_t i, uint32_t bounce, struct rng_stream *rng,
                                   const struct bsdf *b, struct integrator_simd_batch *bf)
{
    rng_prefetch2(rng, integrator_dim(bounce, 0));
    struct isimd_diffuse *d = &bf->d;
    uint32_t j = bf->n++;
    bf->lane[j] = i;
    embree_tri8_put(it->es, &bf->tri, j, &pk->h[i]);
    integrator_simd_put3(d->wo, j, v3_neg(pk->dir[i]));
    integrator_simd_put3(d->kd, j, b->lobe[0].r);
    integrator_simd_put3(d->beta, j, pk->path[i].beta);
    d->u[0][j] = rng_float(rng, integrator_dim(bounce, INTEGRATOR_DIM_BSDF_U));
    d->u[1][j] = rng_float(rng, integrator_dim(bounce, INTEGRATOR_DIM_BSDF_U + 1));
    float u[2];
    bf->li[j] = integrator_simd_pick(it, bounce, rng, d, j, &bf->lpmf[j], u);
    bf->lu[0][j] = u[0];
    bf->lu[1][j] = u[1];
}

/* The fused batch's surfaces built into its kernel inputs, then integrator_simd_flush. */
static void integrator_fused_flush(const struct integrator *it, struct integrator_packet *pk,
                                   struct integrator_simd_batch *bf, uint32_t bounce,
                                   struct rng_stream *rng, struct mcs_sample *out, uint32_t *next,
                                   uint32_t *kept, struct integrator_counters *cnt)
{
    if (bf->n == 0)
        return;
    struct isimd_diffuse *d = &bf->d;
    embree_tri8_build(it->es, &bf->tri);
    memcpy(d->p, bf->tri.out_p, sizeof d->p);
    memcpy(d->ng, bf->tri.out_ng, sizeof d->ng);
    memcpy(d->n, bf->tri.out_ns, sizeof d->n);
    memcpy(d->off, bf->tri.out_off, sizeof d->off);
    for (uint32_t j = 0; j < bf->n; j++) {
        uint32_t i = bf->lane[j];
        if (bounce == 0) {
            const struct bsdf *b = &it->lambert[it->sc->meshes[pk->h[i].geom].material];
            struct vec3 ns = integrator_simd_get3(d->n, j);
            integrator_features_at(b, ns, pk->h[i].t, ns, it->features, &out[i]);
        }
        if (bf->li[j] != LIGHTS_NONE) {
            float u[2] = {bf->lu[0][j], bf->lu[1][j]};
            integrator_simd_sample_light(it, bf->li[j], bf->lpmf[j], u,
                                         integrator_simd_get3(d->p, j), d, j);
        }
    }
    integrator_simd_flush(it, pk, bf, bounce, rng, next, kept, cnt);
}

/* How the wave-simd loop takes a lane's vertex. */
enum integrator_vertex_kind {
    INTEGRATOR_VERTEX_SCALAR, /* its embree_surface built, then the surface batch or scalar */
    INTEGRATOR_VERTEX_FUSED,  /* a triangle of a non-emitting mesh with a constant Lambert
                                 material, below maxdepth, in a scene embree_tri8 serves */
    INTEGRATOR_VERTEX_END,    /* a non-emitting mesh's triangle at maxdepth (not the camera
                                 ray's): nothing is added and the path ends, so no surface */
};

static enum integrator_vertex_kind integrator_simd_kind(const struct integrator *it,
                                                        const struct integrator_packet *pk,
                                                        uint32_t i, uint32_t bounce, bool tri8)
{
    if (!pk->hit[i] || pk->h[i].geom >= it->sc->num_meshes)
        return INTEGRATOR_VERTEX_SCALAR;
    const struct scene_mesh *m = &it->sc->meshes[pk->h[i].geom];
    if (m->emission.present)
        return INTEGRATOR_VERTEX_SCALAR;
    if (bounce >= it->maxdepth)
        return bounce > 0 ? INTEGRATOR_VERTEX_END : INTEGRATOR_VERTEX_SCALAR;
    if (tri8 && it->lambert && m->material < it->sc->num_materials &&
        it->lambert[m->material].nlobes == 1)
        return INTEGRATOR_VERTEX_FUSED;
    return INTEGRATOR_VERTEX_SCALAR;
}

/* Vertex `bounce` of every listed lane: diffuse ones through the batch, others scalar. */
static uint32_t integrator_simd_shade(const struct integrator *it, struct integrator_packet *pk,
                                      const uint32_t *lane, uint32_t live, uint32_t bounce,
                                      struct rng_stream *rng, struct mcs_sample *out,
                                      struct integrator_simd_batches *bts, uint32_t *next,
                                      struct integrator_counters *cnt)
{
    struct integrator_simd_batch *bt = &bts->surf, *bf = &bts->fused;
    uint8_t kind[INTEGRATOR_WAVE];
    uint32_t surf_lane[INTEGRATOR_WAVE], nsurf = 0;
    bool tri8 = embree_scene_tri8_ok(it->es);
    for (uint32_t k = 0; k < live; k++) {
        kind[k] = (uint8_t)integrator_simd_kind(it, pk, lane[k], bounce, tri8);
        if (kind[k] == INTEGRATOR_VERTEX_SCALAR && pk->hit[lane[k]])
            surf_lane[nsurf++] = lane[k];
    }
    embree_scene_surfaces(it->es, nsurf, surf_lane, pk->org, pk->dir, pk->h, pk->hit, pk->surf);
    uint32_t kept = 0;
    for (uint32_t k = 0; k < live; k++) {
        uint32_t i = lane[k];
        if (kind[k] == INTEGRATOR_VERTEX_END)
            continue;
        if (kind[k] == INTEGRATOR_VERTEX_FUSED) {
            integrator_fused_queue(it, pk, i, bounce, &rng[i],
                                   &it->lambert[it->sc->meshes[pk->h[i].geom].material], bf);
            if (bf->n == ISIMD_LANES)
                integrator_fused_flush(it, pk, bf, bounce, rng, out, next, &kept, cnt);
            continue;
        }
        if (pk->hit[i] && bounce < it->maxdepth) {
            const struct bsdf *cl = integrator_simd_lambert(it, &pk->surf[i]);
            struct bsdf b;
            if (!cl)
                material_eval(it->sc, pk->surf[i].material, pk->surf[i].uv, &b);
            if (cl || integrator_simd_case(it, &pk->surf[i], &b)) {
                integrator_simd_queue(it, pk, i, bounce, &rng[i], &out[i], cl ? cl : &b, bt);
                if (bt->n == ISIMD_LANES)
                    integrator_simd_flush(it, pk, bt, bounce, rng, next, &kept, cnt);
                continue;
            }
        }
        if (integrator_packet_vertex(it, pk, i, bounce, &rng[i], &out[i]))
            next[kept++] = i;
    }
    integrator_simd_flush(it, pk, bt, bounce, rng, next, &kept, cnt);
    integrator_fused_flush(it, pk, bf, bounce, rng, out, next, &kept, cnt);
    return kept;
}

/* Vertex `bounce` of the listed lanes in the scalar reference code; the lanes that go on to next.
 */
static uint32_t integrator_wave_shade(const struct integrator *it, struct integrator_packet *pk,
                                      const uint32_t *lane, uint32_t live, uint32_t bounce,
                                      struct rng_stream *rng, struct mcs_sample *out,
                                      uint32_t *next)
{
    uint32_t kept = 0;
    for (uint32_t k = 0; k < live; k++) {
        uint32_t i = lane[k];
        if (integrator_packet_vertex(it, pk, i, bounce, &rng[i], &out[i]))
            next[kept++] = i;
    }
    return kept;
}

/* integrator_wave_hits without the surfaces: integrator_simd_shade builds those it needs. */
static void integrator_simd_hits(const struct integrator *it, struct integrator_packet *pk,
                                 const uint32_t *lane, uint32_t live, bool camera)
{
    for (uint32_t k = 0; k < live; k++) {
        uint32_t i = lane[k];
        pk->hit[i] =
            embree_scene_intersect_hit(it->es, pk->org[i], pk->dir[i], INFINITY, camera, &pk->h[i]);
    }
}

/* The wave loop: shading by the scalar reference (bt NULL) or through the SIMD batch bt. */
static void integrator_wave_loop(const struct integrator *it, uint32_t n, const struct vec3 *org,
                                 const struct vec3 *dir, struct rng_stream *rng,
                                 struct mcs_sample *out, struct integrator_counters *cnt,
                                 struct integrator_simd_batches *bt)
{
    struct integrator_packet pk;
    uint32_t lane[INTEGRATOR_WAVE], next[INTEGRATOR_WAVE], live = n;
    for (uint32_t i = 0; i < n; i++) {
        integrator_path_start(&pk.path[i], &out[i]);
        pk.org[i] = org[i];
        pk.dir[i] = dir[i];
        lane[i] = i;
    }
    for (uint32_t bounce = 0; live > 0; bounce++) {
        cnt->rays += live;
        for (uint32_t k = 0; k < live; k++)
            pk.shadow_on[lane[k]] = EMBREE_LANE_OFF;
        if (bt)
            integrator_simd_hits(it, &pk, lane, live, bounce == 0);
        else
            integrator_wave_hits(it, &pk, lane, live, bounce == 0);
        if (bounce < it->maxdepth)
            integrator_wave_rng(&pk, lane, live, bounce, rng);
        uint32_t kept =
            bt ? integrator_simd_shade(it, &pk, lane, live, bounce, rng, out, bt, next, cnt)
               : integrator_wave_shade(it, &pk, lane, live, bounce, rng, out, next);
        integrator_wave_shadows(it, &pk, lane, live, cnt);
        memcpy(lane, next, kept * sizeof *lane);
        live = kept;
    }
    for (uint32_t i = 0; i < n; i++)
        integrator_path_end(&pk.path[i], &out[i]);
}

void integrator_sample_wave_simd(const struct integrator *it, uint32_t n, const struct vec3 *org,
                                 const struct vec3 *dir, struct rng_stream *rng,
                                 struct mcs_sample *out, struct integrator_counters *cnt)
{
    /* Zeroed: the kernel also computes the padding lanes of a short batch. */
    struct integrator_simd_batches bt = {0};
    bt.surf.d.tris = bt.fused.d.tris = it->tri;
    integrator_wave_loop(it, n, org, dir, rng, out, cnt, integrator_simd_available() ? &bt : NULL);
}
