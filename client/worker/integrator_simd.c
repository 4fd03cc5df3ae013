/*
 * integrator_simd: eight diffuse vertices at a time (see integrator_simd.h).
 *
 * Every step is the scalar code's formula on __m256 lanes: v3_basis for the frame,
 * bsdf.c's two-sided Lambert lobe (the viewer below the surface sees the mirrored lobe),
 * sample_concentric_disk / sample_cosine_hemisphere, sample_power_heuristic,
 * integrator_sides_agree and embree_spawn_origin. Conditions become lane masks; a lane that a
 * scalar branch would leave early gets its "off" flag and finite values.
 */
#include "integrator_simd.h"

#include <immintrin.h>
#include <math.h>
#include <stddef.h>

#include "bsdf_internal.h"
#include "embree_scene.h"
#include "integrator.h"
#include "simd8.h"
#include "vecmath.h"

#define ISIMD_TARGET __attribute__((target("avx2"))) static inline

/* sinf / cosf on [-π/4, π/4]: Cephes' minimax polynomials (about 1 ulp; not libm's bits). */
#define ISIMD_SIN_C1 (-1.6666654611e-1f)
#define ISIMD_SIN_C2 8.3321608736e-3f
#define ISIMD_SIN_C3 (-1.9515295891e-4f)
#define ISIMD_COS_C1 4.166664568298827e-2f
#define ISIMD_COS_C2 (-1.388731625493765e-3f)
#define ISIMD_COS_C3 2.443315711809948e-5f

#define ISIMD_PI_OVER_4 ((float)(VM_PI / 4.0))
#define ISIMD_INV_PI    ((float)VM_INV_PI)

bool integrator_simd_available(void)
{
    return s8_cpu_has_avx2();
}

ISIMD_TARGET __m256 isimd_set(float a)
{
    return _mm256_set1_ps(a);
}

/* mask ? a : b */
ISIMD_TARGET __m256 isimd_sel(__m256 mask, __m256 a, __m256 b)
{
    return _mm256_blendv_ps(b, a, mask);
}

ISIMD_TARGET __m256 isimd_abs(__m256 a)
{
    return _mm256_andnot_ps(isimd_set(-0.0f), a);
}

ISIMD_TARGET __m256 isimd_gt(__m256 a, __m256 b)
{
    return _mm256_cmp_ps(a, b, _CMP_GT_OQ);
}

ISIMD_TARGET s8_v3 isimd_scale(s8_v3 a, __m256 s)
{
    return (s8_v3){_mm256_mul_ps(a.x, s), _mm256_mul_ps(a.y, s), _mm256_mul_ps(a.z, s)};
}

ISIMD_TARGET s8_v3 isimd_mul(s8_v3 a, s8_v3 b)
{
    return (s8_v3){_mm256_mul_ps(a.x, b.x), _mm256_mul_ps(a.y, b.y), _mm256_mul_ps(a.z, b.z)};
}

ISIMD_TARGET s8_v3 isimd_add(s8_v3 a, s8_v3 b)
{
    return (s8_v3){_mm256_add_ps(a.x, b.x), _mm256_add_ps(a.y, b.y), _mm256_add_ps(a.z, b.z)};
}

/* Lanes where any component is non-zero (!v3_is_black). */
ISIMD_TARGET __m256 isimd_nonblack(s8_v3 a)
{
    __m256 z = _mm256_setzero_ps();
    return _mm256_or_ps(
        _mm256_or_ps(_mm256_cmp_ps(a.x, z, _CMP_NEQ_UQ), _mm256_cmp_ps(a.y, z, _CMP_NEQ_UQ)),
        _mm256_cmp_ps(a.z, z, _CMP_NEQ_UQ));
}

/* sin and cos of x, |x| ≤ π/4. */
ISIMD_TARGET void isimd_sincos(__m256 x, __m256 *s, __m256 *c)
{
    __m256 z = _mm256_mul_ps(x, x);
    __m256 ps = _mm256_add_ps(_mm256_mul_ps(isimd_set(ISIMD_SIN_C3), z), isimd_set(ISIMD_SIN_C2));
    ps = _mm256_add_ps(_mm256_mul_ps(ps, z), isimd_set(ISIMD_SIN_C1));
    *s = _mm256_add_ps(_mm256_mul_ps(_mm256_mul_ps(ps, z), x), x);
    __m256 pc = _mm256_add_ps(_mm256_mul_ps(isimd_set(ISIMD_COS_C3), z), isimd_set(ISIMD_COS_C2));
    pc = _mm256_add_ps(_mm256_mul_ps(pc, z), isimd_set(ISIMD_COS_C1));
    pc = _mm256_mul_ps(_mm256_mul_ps(pc, z), z);
    *c = _mm256_add_ps(_mm256_sub_ps(pc, _mm256_mul_ps(isimd_set(0.5f), z)), isimd_set(1.0f));
}

/** The shading frame of v3_basis: s, t around the unit normal n. */
struct isimd_frame {
    s8_v3 s, t, n;
};

ISIMD_TARGET struct isimd_frame isimd_basis(s8_v3 n)
{
    __m256 one = isimd_set(1.0f);
    __m256 sign = _mm256_or_ps(_mm256_and_ps(n.z, isimd_set(-0.0f)), one);
    __m256 a = _mm256_div_ps(isimd_set(-1.0f), _mm256_add_ps(sign, n.z));
    __m256 b = _mm256_mul_ps(_mm256_mul_ps(n.x, n.y), a);
    struct isimd_frame f;
    f.n = n;
    f.s.x = _mm256_add_ps(one, _mm256_mul_ps(_mm256_mul_ps(_mm256_mul_ps(sign, n.x), n.x), a));
    f.s.y = _mm256_mul_ps(sign, b);
    f.s.z = _mm256_xor_ps(_mm256_mul_ps(sign, n.x), isimd_set(-0.0f));
    f.t.x = b;
    f.t.y = _mm256_add_ps(sign, _mm256_mul_ps(_mm256_mul_ps(n.y, n.y), a));
    f.t.z = _mm256_xor_ps(n.y, isimd_set(-0.0f));
    return f;
}

ISIMD_TARGET s8_v3 isimd_to_local(const struct isimd_frame *f, s8_v3 v)
{
    return (s8_v3){s8_dot(v, f->s), s8_dot(v, f->t), s8_dot(v, f->n)};
}

ISIMD_TARGET s8_v3 isimd_to_world(const struct isimd_frame *f, s8_v3 v)
{
    return isimd_add(isimd_add(isimd_scale(f->s, v.x), isimd_scale(f->t, v.y)),
                     isimd_scale(f->n, v.z));
}

/* integrator_sides_agree: geometric and shading normals agree on reflect vs transmit. */
ISIMD_TARGET __m256 isimd_sides_agree(__m256 wo_ng, s8_v3 ng, s8_v3 wi, __m256 wo_lz, __m256 wi_lz)
{
    __m256 z = _mm256_setzero_ps();
    __m256 geo = isimd_gt(_mm256_mul_ps(wo_ng, s8_dot(wi, ng)), z);
    __m256 shade = isimd_gt(_mm256_mul_ps(wo_lz, wi_lz), z);
    return _mm256_cmp_ps(_mm256_xor_ps(geo, shade), z, _CMP_EQ_OQ);
}

/* embree_spawn_origin: p pushed by off to w's side of ng. */
ISIMD_TARGET s8_v3 isimd_spawn(s8_v3 p, s8_v3 ng, __m256 off, s8_v3 w)
{
    __m256 front = _mm256_cmp_ps(s8_dot(w, ng), _mm256_setzero_ps(), _CMP_GE_OQ);
    __m256 side = isimd_sel(front, off, _mm256_xor_ps(off, isimd_set(-0.0f)));
    return isimd_add(p, isimd_scale(ng, side));
}

/* sample_power_heuristic(1, f, 1, g), its special cases included. */
ISIMD_TARGET __m256 isimd_power_heuristic(__m256 f, __m256 g)
{
    __m256 inf = isimd_set(INFINITY), z = _mm256_setzero_ps(), one = isimd_set(1.0f);
    __m256 f2 = _mm256_mul_ps(f, f), sum = _mm256_add_ps(f2, _mm256_mul_ps(g, g));
    __m256 w = isimd_sel(isimd_gt(sum, z), _mm256_div_ps(f2, sum), z);
    __m256 f_wins = isimd_sel(_mm256_cmp_ps(f, g, _CMP_GE_OQ), one, z);
    w = isimd_sel(_mm256_cmp_ps(sum, inf, _CMP_EQ_OQ), f_wins, w);
    return isimd_sel(_mm256_cmp_ps(isimd_abs(f), inf, _CMP_EQ_OQ), one, w);
}

/* The Lambert lobe's cosine-weighted direction in the (mirrored) local frame: z ≥ 0. */
ISIMD_TARGET s8_v3 isimd_cosine_hemisphere(__m256 u0, __m256 u1)
{
    __m256 one = isimd_set(1.0f), two = isimd_set(2.0f), z = _mm256_setzero_ps();
    __m256 ox = _mm256_sub_ps(_mm256_mul_ps(two, u0), one);
    __m256 oy = _mm256_sub_ps(_mm256_mul_ps(two, u1), one);
    __m256 big_x = isimd_gt(isimd_abs(ox), isimd_abs(oy));
    __m256 r = isimd_sel(big_x, ox, oy);
    /* θ = π/4 · oy/ox, or π/2 − π/4 · ox/oy: cos and sin swap for the second. */
    __m256 a = _mm256_mul_ps(isimd_set(ISIMD_PI_OVER_4),
                             _mm256_div_ps(isimd_sel(big_x, oy, ox), isimd_sel(big_x, ox, oy)));
    __m256 sa, ca;
    isimd_sincos(a, &sa, &ca);
    __m256 centre =
        _mm256_and_ps(_mm256_cmp_ps(ox, z, _CMP_EQ_OQ), _mm256_cmp_ps(oy, z, _CMP_EQ_OQ));
    s8_v3 d;
    d.x = isimd_sel(centre, z, _mm256_mul_ps(r, isimd_sel(big_x, ca, sa)));
    d.y = isimd_sel(centre, z, _mm256_mul_ps(r, isimd_sel(big_x, sa, ca)));
    __m256 l2 = _mm256_sub_ps(_mm256_sub_ps(one, _mm256_mul_ps(d.x, d.x)), _mm256_mul_ps(d.y, d.y));
    d.z = _mm256_sqrt_ps(_mm256_max_ps(z, l2));
    return d;
}

/* Heitz's sample_uniform_triangle: barycentrics (b.x, b.y) of u. */
ISIMD_TARGET void isimd_uniform_triangle(__m256 u0, __m256 u1, __m256 *bx, __m256 *by)
{
    __m256 half = isimd_set(0.5f);
    __m256 lower = _mm256_cmp_ps(u0, u1, _CMP_LT_OQ);
    __m256 hx = _mm256_mul_ps(half, u0), hy = _mm256_mul_ps(half, u1);
    *bx = isimd_sel(lower, hx, _mm256_sub_ps(u0, hy));
    *by = isimd_sel(lower, _mm256_sub_ps(u1, hx), hy);
}

/* The kernel gathers integrator_tri fields as 32-bit words. */
_Static_assert(sizeof(struct integrator_tri) % sizeof(float) == 0,
               "integrator_tri must be a whole number of 32-bit words");
#define ISIMD_TRI_WORDS ((int)(sizeof(struct integrator_tri) / sizeof(float)))

/* The float at byte offset `off` of entry idx/ISIMD_TRI_WORDS of the table, per lane. */
ISIMD_TARGET __m256 isimd_gather(const struct integrator_tri *t, __m256i idx, size_t off)
{
    return _mm256_i32gather_ps((const float *)(const void *)((const char *)t + off), idx,
                               sizeof(float));
}

ISIMD_TARGET __m256 isimd_gather_mask(const struct integrator_tri *t, __m256i idx, size_t off)
{
    return _mm256_castsi256_ps(_mm256_i32gather_epi32(
        (const int *)(const void *)((const char *)t + off), idx, sizeof(int32_t)));
}

/* Vertex k of the lanes' triangles: positions (normals: n) at idx. */
ISIMD_TARGET s8_v3 isimd_gather_vertex(const struct integrator_tri *t, __m256i idx, int k,
                                       bool normal)
{
    size_t base = normal ? offsetof(struct integrator_tri, n) : offsetof(struct integrator_tri, p);
    size_t row = base + (size_t)k * 3 * sizeof(float);
    return (s8_v3){isimd_gather(t, idx, row), isimd_gather(t, idx, row + sizeof(float)),
                   isimd_gather(t, idx, row + 2 * sizeof(float))};
}

/*
 * The emitter's geometric normal as embree_surface_triangle orients it: towards the
 * interpolated shading normal where the mesh has vertex normals (v3_face_forward), else negated
 * by flip_normal.
 */
ISIMD_TARGET s8_v3 isimd_orient(const struct integrator_tri *t, __m256i idx, __m256 has_n,
                                __m256 flip, s8_v3 ng, __m256 b0, __m256 b1, __m256 b2)
{
    __m256 neg = isimd_set(-0.0f), z = _mm256_setzero_ps();
    flip = _mm256_andnot_ps(has_n, flip);
    if (_mm256_movemask_ps(has_n) != 0) {
        s8_v3 n0 = isimd_gather_vertex(t, idx, 0, true), n1 = isimd_gather_vertex(t, idx, 1, true);
        s8_v3 n2 = isimd_gather_vertex(t, idx, 2, true);
        s8_v3 ns =
            isimd_add(isimd_add(isimd_scale(n0, b0), isimd_scale(n1, b1)), isimd_scale(n2, b2));
        __m256 len = _mm256_sqrt_ps(s8_dot(ns, ns));
        ns = isimd_scale(
            ns, isimd_sel(isimd_gt(len, z), _mm256_div_ps(isimd_set(1.0f), len), isimd_set(1.0f)));
        /* A black ns is replaced by ng itself, which faces ng: no flip. */
        __m256 back =
            _mm256_and_ps(isimd_nonblack(ns), _mm256_cmp_ps(s8_dot(ng, ns), z, _CMP_LT_OQ));
        flip = _mm256_or_ps(flip, _mm256_and_ps(has_n, back));
    }
    __m256 sign = _mm256_and_ps(flip, neg);
    return (s8_v3){_mm256_xor_ps(ng.x, sign), _mm256_xor_ps(ng.y, sign), _mm256_xor_ps(ng.z, sign)};
}

/*
 * lights_sample_triangle for the ISIMD_LIGHT_TRIANGLE lanes, seen from p: their light sample
 * (lwi, ldist, lli, lpdf = pmf × density) and mode ISIMD_LIGHT_AREA, or ISIMD_LIGHT_NONE when
 * it carries no light. The triangles are gathered from d->tris by light index.
 */
ISIMD_TARGET void isimd_sample_triangles(struct isimd_diffuse *d, s8_v3 p)
{
    __m256i mode = _mm256_loadu_si256((const __m256i *)d->lmode);
    __m256 tri =
        _mm256_castsi256_ps(_mm256_cmpeq_epi32(mode, _mm256_set1_epi32(ISIMD_LIGHT_TRIANGLE)));
    if (_mm256_movemask_ps(tri) == 0)
        return;
    const struct integrator_tri *t = d->tris;
    /* Other lanes read entry 0 (any lane that is a triangle proves the table has one). */
    __m256i idx = _mm256_mullo_epi32(
        _mm256_and_si256(_mm256_loadu_si256((const __m256i *)d->lidx), _mm256_castps_si256(tri)),
        _mm256_set1_epi32(ISIMD_TRI_WORDS));
    __m256 z = _mm256_setzero_ps(), one = isimd_set(1.0f);
    s8_v3 p0 = isimd_gather_vertex(t, idx, 0, false), p1 = isimd_gather_vertex(t, idx, 1, false);
    s8_v3 p2 = isimd_gather_vertex(t, idx, 2, false);
    __m256 bx, by;
    isimd_uniform_triangle(_mm256_loadu_ps(d->lu[0]), _mm256_loadu_ps(d->lu[1]), &bx, &by);
    /* embree_surface_triangle(b1 = b.y, b2 = 1 − b.x − b.y) */
    __m256 b1 = by, b2 = _mm256_sub_ps(_mm256_sub_ps(one, bx), by);
    __m256 b0 = _mm256_sub_ps(_mm256_sub_ps(one, b1), b2);
    s8_v3 q = isimd_add(isimd_add(isimd_scale(p0, b0), isimd_scale(p1, b1)), isimd_scale(p2, b2));
    s8_v3 e0 = {_mm256_sub_ps(p0.x, p2.x), _mm256_sub_ps(p0.y, p2.y), _mm256_sub_ps(p0.z, p2.z)};
    s8_v3 e1 = {_mm256_sub_ps(p1.x, p2.x), _mm256_sub_ps(p1.y, p2.y), _mm256_sub_ps(p1.z, p2.z)};
    s8_v3 ng = {_mm256_sub_ps(_mm256_mul_ps(e0.y, e1.z), _mm256_mul_ps(e0.z, e1.y)),
                _mm256_sub_ps(_mm256_mul_ps(e0.z, e1.x), _mm256_mul_ps(e0.x, e1.z)),
                _mm256_sub_ps(_mm256_mul_ps(e0.x, e1.y), _mm256_mul_ps(e0.y, e1.x))};
    __m256 nlen = _mm256_sqrt_ps(s8_dot(ng, ng));
    __m256 nscale = _mm256_div_ps(one, nlen);
    ng = isimd_scale(ng, isimd_sel(isimd_gt(nlen, z), nscale, one));
    ng = isimd_orient(t, idx, isimd_gather_mask(t, idx, offsetof(struct integrator_tri, has_n)),
                      isimd_gather_mask(t, idx, offsetof(struct integrator_tri, flip)), ng, b0, b1,
                      b2);
    s8_v3 dv = {_mm256_sub_ps(q.x, p.x), _mm256_sub_ps(q.y, p.y), _mm256_sub_ps(q.z, p.z)};
    __m256 d2 = s8_dot(dv, dv), dist = _mm256_sqrt_ps(d2);
    __m256 ok = _mm256_and_ps(tri, isimd_gt(dist, z));
    s8_v3 wi = isimd_scale(dv, _mm256_div_ps(one, dist));
    __m256 ng_wi = s8_dot(ng, wi);
    /* One-sided emitters light only the side ng points to: dot(ng, −wi) > 0. */
    __m256 two_sided = isimd_gather_mask(t, idx, offsetof(struct integrator_tri, two_sided));
    ok = _mm256_and_ps(ok, _mm256_or_ps(two_sided, isimd_gt(z, ng_wi)));
    __m256 cos_l = isimd_abs(ng_wi);
    __m256 inv_area = isimd_gather(t, idx, offsetof(struct integrator_tri, inv_area));
    __m256 pdf = _mm256_div_ps(_mm256_mul_ps(inv_area, d2), cos_l);
    ok = _mm256_and_ps(ok, _mm256_and_ps(isimd_gt(cos_l, z), isimd_gt(pdf, z)));
    s8_v3 lwi = s8_load3(d->lwi);
    lwi = s8_sel3(tri, wi, lwi);
    s8_store3(d->lwi, lwi);
    size_t lo = offsetof(struct integrator_tri, L);
    s8_v3 le = {isimd_gather(t, idx, lo), isimd_gather(t, idx, lo + sizeof(float)),
                isimd_gather(t, idx, lo + 2 * sizeof(float))};
    s8_store3(d->lli, s8_sel3(tri, le, s8_load3(d->lli)));
    _mm256_storeu_ps(d->ldist, isimd_sel(tri, dist, _mm256_loadu_ps(d->ldist)));
    __m256 lpdf = _mm256_loadu_ps(d->lpdf);
    _mm256_storeu_ps(d->lpdf, isimd_sel(ok, _mm256_mul_ps(lpdf, pdf), lpdf));
    __m256i area = _mm256_set1_epi32(ISIMD_LIGHT_AREA), none = _mm256_set1_epi32(ISIMD_LIGHT_NONE);
    __m256i tmode =
        _mm256_castps_si256(isimd_sel(ok, _mm256_castsi256_ps(area), _mm256_castsi256_ps(none)));
    mode =
        _mm256_castps_si256(isimd_sel(tri, _mm256_castsi256_ps(tmode), _mm256_castsi256_ps(mode)));
    _mm256_storeu_si256((__m256i *)d->lmode, mode);
}

/* Next-event estimation's shadow ray and contribution (integrator_nee_prepare). */
ISIMD_TARGET void isimd_nee(struct isimd_diffuse *d, const struct isimd_frame *fr, s8_v3 ng,
                            s8_v3 p, __m256 off, __m256 wo_ng, __m256 wo_lz, __m256 flip,
                            __m256 wo_ok, s8_v3 kd, s8_v3 beta)
{
    __m256 z = _mm256_setzero_ps(), eps = isimd_set(BSDF_COS_EPS);
    __m256i mode = _mm256_loadu_si256((const __m256i *)d->lmode);
    __m256 on = _mm256_castsi256_ps(_mm256_xor_si256(
        _mm256_cmpeq_epi32(mode, _mm256_set1_epi32(ISIMD_LIGHT_NONE)), _mm256_set1_epi32(-1)));
    __m256 delta =
        _mm256_castsi256_ps(_mm256_cmpeq_epi32(mode, _mm256_set1_epi32(ISIMD_LIGHT_DELTA)));
    s8_v3 wi = s8_load3(d->lwi);
    __m256 wi_lz = s8_dot(wi, fr->n);
    __m256 wiz = isimd_sel(flip, _mm256_xor_ps(wi_lz, isimd_set(-0.0f)), wi_lz);
    on = _mm256_and_ps(on, _mm256_and_ps(wo_ok, isimd_gt(wiz, eps)));
    on = _mm256_and_ps(on, isimd_sides_agree(wo_ng, ng, wi, wo_lz, wi_lz));
    s8_v3 f = isimd_scale(isimd_scale(kd, isimd_set(ISIMD_INV_PI)), isimd_abs(wi_lz));
    on = _mm256_and_ps(on, isimd_nonblack(f));
    __m256 lpdf = _mm256_loadu_ps(d->lpdf);
    __m256 pdf_bsdf = isimd_sel(isimd_gt(wiz, z), _mm256_mul_ps(wiz, isimd_set(ISIMD_INV_PI)), z);
    __m256 weight = isimd_sel(delta, isimd_set(1.0f), isimd_power_heuristic(lpdf, pdf_bsdf));
    s8_v3 c = isimd_scale(isimd_mul(f, s8_load3(d->lli)), _mm256_div_ps(weight, lpdf));
    s8_store3(d->scontrib, isimd_mul(beta, c));
    s8_store3(d->sorg, isimd_spawn(p, ng, off, wi));
    __m256 dist = _mm256_loadu_ps(d->ldist);
    __m256 tmax = _mm256_mul_ps(dist, isimd_set(1.0f - EMBREE_SHADOW_SHORTEN));
    _mm256_storeu_ps(d->stmax,
                     isimd_sel(_mm256_cmp_ps(dist, isimd_set(INFINITY), _CMP_EQ_OQ), dist, tmax));
    _mm256_storeu_si256((__m256i *)d->shadow, _mm256_castps_si256(on));
}

__attribute__((target("avx2"))) void integrator_simd_diffuse(struct isimd_diffuse *d)
{
    __m256 z = _mm256_setzero_ps(), eps = isimd_set(BSDF_COS_EPS);
    s8_v3 ng = s8_load3(d->ng), p = s8_load3(d->p), wo = s8_load3(d->wo);
    s8_v3 kd = s8_load3(d->kd), beta = s8_load3(d->beta);
    __m256 off = _mm256_loadu_ps(d->off);
    struct isimd_frame fr = isimd_basis(s8_load3(d->n));
    s8_v3 wo_l = isimd_to_local(&fr, wo);
    __m256 flip = _mm256_cmp_ps(wo_l.z, z, _CMP_LT_OQ); /* two-sided: the mirrored lobe */
    __m256 wo_ok = isimd_gt(isimd_abs(wo_l.z), eps);
    __m256 wo_ng = s8_dot(wo, ng);
    isimd_sample_triangles(d, p);
    isimd_nee(d, &fr, ng, p, off, wo_ng, wo_l.z, flip, wo_ok, kd, beta);

    s8_v3 wi_l = isimd_cosine_hemisphere(_mm256_loadu_ps(d->u[0]), _mm256_loadu_ps(d->u[1]));
    __m256 pdf = _mm256_mul_ps(wi_l.z, isimd_set(ISIMD_INV_PI));
    __m256 ok = _mm256_and_ps(wo_ok, _mm256_and_ps(isimd_gt(wi_l.z, eps), isimd_gt(pdf, z)));
    wi_l.z = isimd_sel(flip, _mm256_xor_ps(wi_l.z, isimd_set(-0.0f)), wi_l.z);
    s8_v3 wi = isimd_to_world(&fr, wi_l);
    ok = _mm256_and_ps(ok, isimd_sides_agree(wo_ng, ng, wi, wo_l.z, wi_l.z));
    s8_v3 f = isimd_scale(kd, isimd_set(ISIMD_INV_PI));
    beta = isimd_mul(beta, isimd_scale(f, _mm256_div_ps(isimd_abs(wi_l.z), pdf)));
    ok = _mm256_and_ps(ok, isimd_nonblack(beta));
    s8_store3(d->beta, beta);
    s8_store3(d->dir, wi);
    s8_store3(d->org, isimd_spawn(p, ng, off, wi));
    _mm256_storeu_ps(d->bsdf_pdf, pdf);
    _mm256_storeu_si256((__m256i *)d->cont, _mm256_castps_si256(ok));
    _mm256_zeroupper(); /* the scalar code after this call must not pay for dirty upper halves */
}
