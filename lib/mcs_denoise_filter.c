/*
 * mcs_denoise_filter: the one parametrised window filter of the reference (variance passes U
 * and L, mean pass) and the per-pixel discriminator pass (lib/mcs_denoise.h, struct
 * mcs_denoise_pass, gives the exact arithmetic).
 *
 * Loop order (ECOSYSTEM.md §8): for each block of ≤ BLOCK contiguous centres of one row, for
 * each window offset in order, one fused loop over the block's centres (range weight, tests,
 * factor, sums) reading the padded planes at a constant offset; vectorised across centres.
 * The loop is specialised at compile time for the shapes the variants use (sweep_offset) and
 * built for several instruction sets. Per-centre sums live in a small per-thread scratch.
 * Nothing depends on the block's position, so any tiling gives the same bits.
 *
 * Fused passes (mcs_denoise_plan_fusable: U and L): one sweep computes the shared range
 * weight, JB choice, thresholds and factor once and each pass's test on its own values; each
 * pass's sums get exactly the terms of its own sweep, in the same order, so the bits are those
 * of the two passes run one after the other.
 */
#include <stdlib.h>
#include <string.h>

#include "mcs_denoise_ref.h"

/*
 * The sweep is vectorised by GCC only when it may if-convert float selects, i.e. when FP
 * exceptions are not observable: -fno-trapping-math, for this file only (the whole library
 * must not get fast-math). It changes no value; results stay IEEE and bit-identical between
 * vector and scalar lanes. fp-contract=off keeps a*b+c unfused in every ISA clone (ISO C modes
 * already do; GNU modes would fuse where FMA exists).
 */
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC optimize("no-trapping-math", "fp-contract=off")
#endif

#define BLOCK 128 /* centres per block: the sweeps' scratch stays in L1 */
/* Full unrolling of the fused sweep's inner loops (GCC otherwise may keep a 1-trip k loop and
 * give up vectorising), bounded by the largest trip count; no-op for other compilers. */
#define PRAGMA_STR(x) _Pragma(#x)
#if defined(__GNUC__) && !defined(__clang__)
#define UNROLL(n) PRAGMA_STR(GCC unroll n)
#else
#define UNROLL(n)
#endif
#if defined(__clang__)
/* clang reports an omp simd loop it leaves scalar (the generic shape) as a warning */
#pragma clang diagnostic ignored "-Wpass-failed"
#endif
#define SCRATCH_ALIGN   64 /* bytes: sizeof(struct scratch) is a multiple of it */
#define RGB             3
#define LOG2E           1.44269504088896341f
#define LN2_HI          0.693359375f /* Cody-Waite split of ln 2 (Cephes): exact in float */
#define LN2_LO          -2.12194440e-4f
#define ROUND_MAGIC     12582912.0f /* 1.5·2^23: (t + M) − M rounds |t| < 2^22 to an integer */
#define EXP_P0          1.9875691500e-4f /* Cephes expf minimax coefficients on [−ln2/2, ln2/2] */
#define EXP_P1          1.3981999507e-3f
#define EXP_P2          8.3334519073e-3f
#define EXP_P3          4.1665795894e-2f
#define EXP_P4          1.6666665459e-1f
#define EXP_P5          5.0000001201e-1f
#define FLOAT_BIAS      127 /* IEEE single exponent bias */
#define FLOAT_MANT_BITS 23  /* IEEE single mantissa bits */

static inline float expf_inline(float x)
{
    const float xc = x < MCS_DENOISE_EXP_FLOOR ? MCS_DENOISE_EXP_FLOOR : x;
    const float kf = (xc * LOG2E + ROUND_MAGIC) - ROUND_MAGIC;
    const float r = (xc - kf * LN2_HI) - kf * LN2_LO;
    float p = EXP_P0;
    p = p * r + EXP_P1;
    p = p * r + EXP_P2;
    p = p * r + EXP_P3;
    p = p * r + EXP_P4;
    p = p * r + EXP_P5;
    p = p * (r * r) + r + 1.0f;
    /* k ∈ [−116, 0] for xc ∈ [EXP_FLOOR, 0]: a normal power of two. */
    const int32_t bits = ((int32_t)kf + FLOAT_BIAS) << FLOAT_MANT_BITS;
    float s;
    memcpy(&s, &bits, sizeof s);
    return p * s * (float)(x >= MCS_DENOISE_EXP_FLOOR);
}

float mcs_denoise_expf(float x)
{
    return expf_inline(x);
}

/** One filter pass, or two fused ones, bound to their planes. */
struct filter {
    const struct mcs_denoise_packed *pk;
    const struct mcs_denoise_pass *ps;
    const struct mcs_denoise_pass *ps2; /* the fused second pass (its values and sums), or NULL */
    const float *feat[MCS_DENOISE_MAX_FEATURES];
    const float *val[MCS_DENOISE_MAX_TESTS][RGB];
    const float *thr[MCS_DENOISE_MAX_TESTS][RGB];
    const float *cap[MCS_DENOISE_MAX_TESTS][RGB]; /* the guard's caps C (or NO_CAP) */
    const float *jb[MCS_DENOISE_MAX_TESTS];
    const float *fac;
    const float *src[MCS_DENOISE_MAX_ACCUM];
    float *dst[MCS_DENOISE_MAX_ACCUM];
    const float *val2[MCS_DENOISE_MAX_TESTS][RGB]; /* the second pass's V (fused) */
    const float *src2[MCS_DENOISE_MAX_ACCUM];
    float *dst2[MCS_DENOISE_MAX_ACCUM];
    ptrdiff_t *delta; /* [noffsets] index offset of each window offset */
};

/** Per-thread scratch: the block's per-centre sums (of the second pass too, when fused). */
struct scratch {
    float wsum[BLOCK];
    float sum[MCS_DENOISE_MAX_ACCUM][BLOCK];
    float wsum2[BLOCK];
    float sum2[MCS_DENOISE_MAX_ACCUM][BLOCK];
};

/* The value planes of one pass: val[k][c]. */
typedef const float *const (*value_planes)[RGB];

/* (V_i − V_j)² ≤ nb·min(T_i, C_j) + T_j for R, G and B of test k, centre t,
 * neighbour t + d (without the guard C = NO_CAP and the limit is nb·T_i + T_j). */
static inline __attribute__((always_inline)) bool pair_test(const struct filter *f, value_planes val,
                                                            uint32_t k, int t, ptrdiff_t d,
                                                            float nb)
{
    bool pass = true;
    UNROLL(RGB)
    for (uint32_t c = 0; c < RGB; c++) {
        const float *restrict v = val[k][c], *restrict th = f->thr[k][c];
        const float *restrict cp = f->cap[k][c];
        const float dv = v[t + d] - v[t];
        const float ti = th[t + d], tj = th[t], cj = cp[t];
        const float lim = nb * (ti < cj ? ti : cj) + tj;
        pass = pass & (dv * dv <= lim); /* &, not &&: no branch */
    }
    return pass;
}

/*
 * One window offset for the whole block, fused into one loop over centres t (neighbour
 * t + d): range weight, tests, factor, sums. The shape (nfeat, ntests, jb, ntriples, and
 * ntriples2 > 0 for a fused second pass) is a compile-time constant in the specialised
 * instances below (the inner loops unroll and the loop vectorises) and a runtime value in the
 * generic one.
 */
static inline __attribute__((always_inline)) void
sweep_offset(const struct filter *f, ptrdiff_t d, float es, int len, struct scratch *s,
             uint32_t nfeat, uint32_t ntests, bool jb, uint32_t ntriples, uint32_t ntriples2)
{
    const float nb = f->ps->nb;
    const bool min = f->ps->factor_mode == MCS_DENOISE_FACTOR_MIN;
    const float *restrict a = f->fac;
    float *restrict wsum = s->wsum;
    float *restrict wsum2 = s->wsum2;
    const bool two = ntriples2 > 0;
#pragma omp simd
    for (int t = 0; t < len; t++) {
        float e = 0.0f;
        UNROLL(MCS_DENOISE_MAX_FEATURES)
        for (uint32_t q = 0; q < nfeat; q++) {
            const float df = f->feat[q][t + d] - f->feat[q][t];
            e = e + df * df;
        }
        const float w = expf_inline(es - e);
        /* ALL: every test passes. JB: the test of the first least JB_i + JB_j passes (the
         * same k for both passes of a fused sweep). */
        /* ok is 1/0 as a float: float selects vectorise in every ISA clone (ntests ≥ 1) */
        float ok = pair_test(f, f->val, 0, t, d, nb) ? 1.0f : 0.0f;
        float ok2 = two && pair_test(f, f->val2, 0, t, d, nb) ? 1.0f : 0.0f;
        float best = jb ? f->jb[0][t + d] + f->jb[0][t] : 0.0f;
        UNROLL(MCS_DENOISE_MAX_TESTS)
        for (uint32_t k = 1; k < ntests; k++) {
            const float pass = pair_test(f, f->val, k, t, d, nb) ? 1.0f : 0.0f;
            const float pass2 = two && pair_test(f, f->val2, k, t, d, nb) ? 1.0f : 0.0f;
            if (!jb) {
                ok = pass != 0.0f ? ok : 0.0f;
                ok2 = pass2 != 0.0f ? ok2 : 0.0f;
                continue;
            }
            const float sc = f->jb[k][t + d] + f->jb[k][t];
            const bool better = sc < best;
            best = better ? sc : best;
            ok = better ? pass : ok;
            ok2 = better ? pass2 : ok2;
        }
        const float ai = a[t + d], aj = a[t];
        const float fac = min && aj < ai ? aj : ai;
        const float wf = w * fac;
        const float wp = ok != 0.0f ? wf : 0.0f;
        wsum[t] = wsum[t] + wp;
        UNROLL(MCS_DENOISE_MAX_ACCUM)
        for (uint32_t q = 0; q < RGB * ntriples; q++)
            s->sum[q][t] = s->sum[q][t] + wp * f->src[q][t + d];
        if (!two)
            continue;
        const float wp2 = ok2 != 0.0f ? wf : 0.0f;
        wsum2[t] = wsum2[t] + wp2;
        UNROLL(MCS_DENOISE_MAX_ACCUM)
        for (uint32_t q = 0; q < RGB * ntriples2; q++)
            s->sum2[q][t] = s->sum2[q][t] + wp2 * f->src2[q][t + d];
    }
}

/* Every window offset, in order, for one block. */
static inline __attribute__((always_inline)) void
block_offsets(const struct filter *b, int len, struct scratch *s, uint32_t nfeat, uint32_t ntests,
              bool jb, uint32_t ntriples, uint32_t ntriples2)
{
    const struct mcs_denoise_packed *pk = b->pk;
    for (uint32_t o = 0; o < pk->noffsets; o++)
        sweep_offset(b, b->delta[o], pk->es[o], len, s, nfeat, ntests, jb, ntriples, ntriples2);
}

/* RGB triples the fused second pass sums (0: not fused). */
static uint32_t triples2(const struct filter *f)
{
    return f->ps2 ? f->ps2->naccum / RGB : 0;
}

static void block_generic(const struct filter *b, int len, struct scratch *s)
{
    const struct mcs_denoise_pass *ps = b->ps;
    block_offsets(b, len, s, b->pk->plan.nfeat, ps->ntests, ps->select == MCS_DENOISE_SELECT_JB,
                  ps->naccum / RGB, triples2(b));
}

/*
 * The shapes the variants use with the default features (albedo + normal), as (K, JB
 * choice, accumulated RGB triples, triples of a fused second pass): mean passes
 * (K, ALL or JB, 1, 0), variance passes (K, JB, 1 for λ = 1 only or K for every transform, 0),
 * fused passes U and L (K, JB, 1, K). Each is compiled for AVX-512, AVX2 and
 * the baseline, picked at load time (no -march flag needed); contraction stays off, so every
 * clone computes the same bits.
 */
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__)
#define SWEEP_CLONES __attribute__((target_clones("avx512f", "avx2", "default")))
#else
#define SWEEP_CLONES
#endif
#define SWEEP_SHAPES(X)                                                                            \
    X(1, false, 1, 0)                                                                              \
    X(2, false, 1, 0)                                                                              \
    X(2, true, 1, 0)                                                                               \
    X(2, true, 2, 0)                                                                               \
    X(4, false, 1, 0)                                                                              \
    X(4, true, 1, 0)                                                                               \
    X(4, true, 4, 0)                                                                               \
    X(6, false, 1, 0)                                                                              \
    X(6, true, 1, 0)                                                                               \
    X(6, true, 6, 0)                                                                               \
    X(1, false, 1, 1)                                                                              \
    X(2, true, 1, 2)                                                                               \
    X(4, true, 1, 4)                                                                               \
    X(6, true, 1, 6)

#define SWEEP_DEFINE(k, jb, tr, tr2)                                                               \
    SWEEP_CLONES static void block_##k##_##jb##_##tr##_##tr2(const struct filter *b, int len,      \
                                                             struct scratch *s)                    \
    {                                                                                              \
        block_offsets(b, len, s, MCS_DENOISE_MAX_FEATURES, k, jb, tr, tr2);                        \
    }
SWEEP_SHAPES(SWEEP_DEFINE)
#undef SWEEP_DEFINE

typedef void (*block_fn)(const struct filter *b, int len, struct scratch *s);

/** The specialised block loop for a pass, or the generic one. */
static block_fn block_pick(const struct filter *f)
{
    const struct mcs_denoise_pass *ps = f->ps;
    const bool jb = ps->select == MCS_DENOISE_SELECT_JB;
    const uint32_t tr = ps->naccum / RGB, tr2 = triples2(f);
    if (f->pk->plan.nfeat != MCS_DENOISE_MAX_FEATURES)
        return block_generic;
#define SWEEP_MATCH(k, j, t, t2)                                                                   \
    if (ps->ntests == k && jb == j && tr == t && tr2 == t2)                                        \
        return block_##k##_##j##_##t##_##t2;
    SWEEP_SHAPES(SWEEP_MATCH)
#undef SWEEP_MATCH
    return block_generic;
}

/* Rebase every plane pointer of f onto the block's first centre. */
static struct filter filter_at(const struct filter *f, ptrdiff_t j0)
{
    struct filter b = *f;
    const struct mcs_denoise_pass *ps = f->ps;
    for (uint32_t q = 0; q < f->pk->plan.nfeat; q++)
        b.feat[q] += j0;
    for (uint32_t k = 0; k < ps->ntests; k++) {
        for (uint32_t c = 0; c < RGB; c++) {
            b.val[k][c] += j0;
            b.thr[k][c] += j0;
            b.cap[k][c] += j0;
        }
        if (b.jb[k])
            b.jb[k] += j0;
    }
    b.fac += j0;
    for (uint32_t q = 0; q < ps->naccum; q++) {
        b.src[q] += j0;
        b.dst[q] += j0;
    }
    if (!f->ps2)
        return b;
    for (uint32_t k = 0; k < ps->ntests; k++)
        for (uint32_t c = 0; c < RGB; c++)
            b.val2[k][c] += j0;
    for (uint32_t q = 0; q < f->ps2->naccum; q++) {
        b.src2[q] += j0;
        b.dst2[q] += j0;
    }
    return b;
}

/* Write Y_q = S_q/W, or the centre's own X_q when its flags exclude it (§9). */
static void block_store(const struct filter *b, const uint8_t *flags, int len,
                        const struct scratch *s)
{
    const uint8_t bad = b->ps->centre_flags;
    for (uint32_t q = 0; q < b->ps->naccum; q++)
        for (int t = 0; t < len; t++)
            b->dst[q][t] = (flags[t] & bad) ? b->src[q][t] : s->sum[q][t] / s->wsum[t];
    for (uint32_t q = 0; b->ps2 && q < b->ps2->naccum; q++)
        for (int t = 0; t < len; t++)
            b->dst2[q][t] = (flags[t] & bad) ? b->src2[q][t] : s->sum2[q][t] / s->wsum2[t];
}

static void filter_block(const struct filter *f, block_fn fn, int32_t x, int32_t y, int len,
                         struct scratch *s)
{
    const struct mcs_denoise_packed *pk = f->pk;
    const struct filter b = filter_at(f, mcs_denoise_index(&pk->geom, x, y));
    memset(s->wsum, 0, sizeof s->wsum);
    for (uint32_t q = 0; q < f->ps->naccum; q++)
        memset(s->sum[q], 0, sizeof s->sum[q]);
    if (f->ps2) {
        memset(s->wsum2, 0, sizeof s->wsum2);
        for (uint32_t q = 0; q < f->ps2->naccum; q++)
            memset(s->sum2[q], 0, sizeof s->sum2[q]);
    }
    fn(&b, len, s);
    block_store(&b, pk->flags + (size_t)y * pk->geom.width + x, len, s);
}

/* The second pass's own planes: its values and sums. */
static void filter_bind2(struct filter *f, const struct mcs_denoise_pass *ps2)
{
    const struct mcs_denoise_packed *pk = f->pk;
    f->ps2 = ps2;
    for (uint32_t k = 0; k < ps2->ntests; k++)
        for (uint32_t c = 0; c < RGB; c++)
            f->val2[k][c] = mcs_denoise_plane(pk, ps2->value[k] + (int32_t)c);
    for (uint32_t q = 0; q < ps2->naccum; q++) {
        f->src2[q] = mcs_denoise_plane(pk, ps2->accum_src[q]);
        f->dst2[q] = mcs_denoise_plane(pk, ps2->accum_dst[q]);
    }
}

static void filter_bind(struct filter *f, const struct mcs_denoise_packed *pk,
                        const struct mcs_denoise_pass *ps, const struct mcs_denoise_pass *ps2)
{
    memset(f, 0, sizeof *f);
    f->pk = pk;
    f->ps = ps;
    const int32_t feat = pk->plan.plane[MCS_DENOISE_P_FEAT][0];
    for (uint32_t q = 0; q < pk->plan.nfeat; q++)
        f->feat[q] = mcs_denoise_plane(pk, feat + (int32_t)q);
    for (uint32_t k = 0; k < ps->ntests; k++) {
        for (uint32_t c = 0; c < RGB; c++) {
            f->val[k][c] = mcs_denoise_plane(pk, ps->value[k] + (int32_t)c);
            f->thr[k][c] = mcs_denoise_plane(pk, ps->thresh[k] + (int32_t)c);
            f->cap[k][c] = mcs_denoise_plane(pk, ps->cap[k] + (int32_t)c);
        }
        f->jb[k] = ps->jb[k] >= 0 ? mcs_denoise_plane(pk, ps->jb[k]) : NULL;
    }
    f->fac = mcs_denoise_plane(pk, ps->factor);
    for (uint32_t q = 0; q < ps->naccum; q++) {
        f->src[q] = mcs_denoise_plane(pk, ps->accum_src[q]);
        f->dst[q] = mcs_denoise_plane(pk, ps->accum_dst[q]);
    }
    if (ps2)
        filter_bind2(f, ps2);
}

static mcs_result filter_run(const struct mcs_denoise_packed *pk, const struct mcs_denoise_pass *ps,
                             const struct mcs_denoise_pass *ps2, uint32_t x0, uint32_t y0,
                             uint32_t x1, uint32_t y1)
{
    struct filter f;
    filter_bind(&f, pk, ps, ps2);
    ptrdiff_t delta[(2 * MCS_DENOISE_RADIUS + 1) * (2 * MCS_DENOISE_RADIUS + 1)];
    for (uint32_t o = 0; o < pk->noffsets; o++)
        delta[o] = (ptrdiff_t)pk->off_dy[o] * pk->geom.pitch + pk->off_dx[o];
    f.delta = delta;
    const block_fn fn = block_pick(&f);
    const uint32_t nbx = (x1 - x0 + BLOCK - 1) / BLOCK;
    const long nblocks = (long)nbx * (y1 - y0);
    mcs_result rc = MCS_OK;
#pragma omp parallel
    {
        struct scratch *s = aligned_alloc(SCRATCH_ALIGN, sizeof *s);
        if (!s) {
#pragma omp atomic write
            rc = MCS_ERR_OUT_OF_MEMORY;
        }
#pragma omp for schedule(dynamic, 1)
        for (long b = 0; b < nblocks; b++) {
            const uint32_t y = y0 + (uint32_t)(b / nbx);
            const uint32_t x = x0 + (uint32_t)(b % nbx) * BLOCK;
            const uint32_t len = x1 - x < BLOCK ? x1 - x : BLOCK;
            if (s)
                filter_block(&f, fn, (int32_t)x, (int32_t)y, (int)len, s);
        }
        free(s);
    }
    return rc;
}

/*
 * The guard's bound on the cascade, as a share of the mean test's cap C (lib/DENOISE.md
 * "Guard"): C = c(n)·t²/n·s² bounds another pixel's interval (two estimates of one σ²: ln of
 * their ratio has variance ≈ 4/(n−1)); the cascade re-estimates the centre's own σ², which its
 * own s² bounds at the one-sample quantile √c(n) (variance ≈ 2/(n−1)), i.e. at C/√c(n). The
 * discriminator's planes carry no n, so the bound uses c's least value c_min = 4 (C/√c ≤ C/2
 * for every n; equal from n = 15, where c(n) = c_min): never tighter than the one-sample bound.
 */
#define GUARD_CASCADE_SHARE 0.5f /* 1/√c_min */
_Static_assert((int)MCS_DENOISE_GUARD_CAP_MEAN == 4, "GUARD_CASCADE_SHARE is 1/sqrt(c_min)");

/* T_kc = TN·max(S2T_kc, VDEN_kc) (cascade) or TN·S2T_kc, per pixel (§5.1, §5.3). */
static void disc_run(const struct mcs_denoise_packed *pk, const struct mcs_denoise_pass *ps,
                     uint32_t x0, uint32_t y0, uint32_t x1, uint32_t y1)
{
    const int len = (int)(x1 - x0);
#pragma omp parallel for schedule(static)
    for (uint32_t y = y0; y < y1; y++) {
        const ptrdiff_t j0 = mcs_denoise_index(&pk->geom, (int32_t)x0, (int32_t)y);
        const float *restrict tn = mcs_denoise_plane(pk, ps->tn) + j0;
        for (uint32_t k = 0; k < ps->ntests; k++) {
            for (int32_t c = 0; c < RGB; c++) {
                const float *restrict s2 = mcs_denoise_plane(pk, ps->s2t[k] + c) + j0;
                float *restrict out = mcs_denoise_plane(pk, ps->disc[k] + c) + j0;
                const float *restrict vd =
                    ps->vden[k] >= 0 ? mcs_denoise_plane(pk, ps->vden[k] + c) + j0 : s2;
                /* The guard: the cascade widens T up to the one-sample bound C/2, no
                 * further (without it C = NO_CAP, kept whole, and max(TN·S2T, TN·VDEN) =
                 * TN·max(S2T, VDEN)). */
                const float *restrict cap = mcs_denoise_plane(pk, ps->cap[k] + c) + j0;
#pragma omp simd
                for (int t = 0; t < len; t++) {
                    const float a = tn[t] * s2[t], d = tn[t] * vd[t];
                    const float h =
                        cap[t] < MCS_DENOISE_NO_CAP ? GUARD_CASCADE_SHARE * cap[t] : cap[t];
                    const float b = d < h ? d : h;
                    out[t] = a > b ? a : b;
                }
            }
        }
    }
}

/* Refill the padding of the planes a filter pass wrote. */
static void filter_pad(struct mcs_denoise_packed *pk, const struct mcs_denoise_pass *ps,
                       uint32_t x0, uint32_t y0, uint32_t x1, uint32_t y1)
{
    for (uint32_t q = 0; q < ps->naccum; q++)
        mcs_denoise_pad_fill(pk, ps->accum_dst[q], x0, y0, x1, y1);
}

mcs_result mcs_denoise_ref_pass(struct mcs_denoise_packed *pk, const struct mcs_denoise_pass *ps,
                                uint32_t x0, uint32_t y0, uint32_t x1, uint32_t y1)
{
    if (!pk || !ps || x1 > pk->geom.width || y1 > pk->geom.height)
        return MCS_ERR_INVALID_ARGUMENT;
    if (x1 <= x0 || y1 <= y0)
        return MCS_OK;
    if (ps->kind == MCS_DENOISE_PASS_DISC) {
        disc_run(pk, ps, x0, y0, x1, y1);
        for (uint32_t k = 0; k < ps->ntests; k++)
            for (int32_t c = 0; c < RGB; c++)
                mcs_denoise_pad_fill(pk, ps->disc[k] + c, x0, y0, x1, y1);
        return MCS_OK;
    }
    const mcs_result rc = filter_run(pk, ps, NULL, x0, y0, x1, y1);
    if (rc == MCS_OK)
        filter_pad(pk, ps, x0, y0, x1, y1);
    return rc;
}

mcs_result mcs_denoise_ref_pass_fused(struct mcs_denoise_packed *pk, uint32_t q, uint32_t x0,
                                      uint32_t y0, uint32_t x1, uint32_t y1)
{
    if (!pk || !mcs_denoise_plan_fusable(&pk->plan, q) || x1 > pk->geom.width ||
        y1 > pk->geom.height)
        return MCS_ERR_INVALID_ARGUMENT;
    if (x1 <= x0 || y1 <= y0)
        return MCS_OK;
    const struct mcs_denoise_pass *a = &pk->plan.pass[q], *b = &pk->plan.pass[q + 1];
    const mcs_result rc = filter_run(pk, a, b, x0, y0, x1, y1);
    if (rc == MCS_OK) {
        filter_pad(pk, a, x0, y0, x1, y1);
        filter_pad(pk, b, x0, y0, x1, y1);
    }
    return rc;
}
