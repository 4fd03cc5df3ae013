/*
 * mcs_denoise_filter: the one parametrised window filter of the reference (variance passes U
 * and L, mean pass) and the per-pixel discriminator pass (lib/mcs_denoise.h, struct
 * mcs_denoise_pass, gives the exact arithmetic).
 *
 * Loop order (ECOSYSTEM.md §8): for each block of ≤ BLOCK contiguous centres of one row, for
 * each window offset, a few short sweeps over the block (range weights, tests, factors,
 * sums), each a plain vectorisable loop over centres reading padded planes with a constant
 * offset. Per-centre accumulators live in a small per-thread scratch. Nothing depends on the
 * block's position, so any tiling gives the same bits.
 */
#include <stdlib.h>
#include <string.h>

#include "mcs_denoise_ref.h"

/*
 * The sweeps are vectorised by GCC only when it may if-convert float selects, i.e. when FP
 * exceptions are not observable: -fno-trapping-math, for this file only (the whole library
 * must not get fast-math). It changes no value; results stay IEEE and bit-identical between
 * vector and scalar lanes.
 */
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC optimize("no-trapping-math")
#endif

#define BLOCK           128 /* centres per block: the sweeps' scratch stays in L1 */
#define SCRATCH_ALIGN   64  /* bytes: sizeof(struct scratch) is a multiple of it */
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

/** One filter pass bound to its planes. */
struct filter {
    const struct mcs_denoise_packed *pk;
    const struct mcs_denoise_pass *ps;
    const float *feat[MCS_DENOISE_MAX_FEATURES];
    const float *val[MCS_DENOISE_MAX_TESTS][RGB];
    const float *thr[MCS_DENOISE_MAX_TESTS][RGB];
    const float *jb[MCS_DENOISE_MAX_TESTS];
    const float *fac;
    const float *src[MCS_DENOISE_MAX_ACCUM];
    float *dst[MCS_DENOISE_MAX_ACCUM];
    ptrdiff_t *delta; /* [noffsets] index offset of each window offset */
};

/** Per-thread sweep scratch: per-centre accumulators and per-offset temporaries. */
struct scratch {
    float wsum[BLOCK];
    float sum[MCS_DENOISE_MAX_ACCUM][BLOCK];
    float g[BLOCK];    /* range exponent, then weight, then w' */
    float ok[BLOCK];   /* 1/0: the pair passes */
    float okk[BLOCK];  /* 1/0: test k passes (JB choice) */
    float best[BLOCK]; /* least JB_i + JB_j so far (JB choice) */
};

/* w = exp(es − Σ_f (F_i − F_j)²) for the block (centre index j0, neighbour j0 + d). */
static void sweep_weights(const struct filter *f, ptrdiff_t d, float es, int len, float *restrict g)
{
    for (int t = 0; t < len; t++)
        g[t] = 0.0f;
    for (uint32_t q = 0; q < f->pk->plan.nfeat; q++) {
        const float *restrict fj = f->feat[q];
        const float *restrict fi = f->feat[q] + d;
#pragma omp simd
        for (int t = 0; t < len; t++) {
            const float df = fi[t] - fj[t];
            g[t] = g[t] + df * df;
        }
    }
#pragma omp simd
    for (int t = 0; t < len; t++)
        g[t] = expf_inline(es - g[t]);
}

/* ok &= (V_i − V_j)² ≤ nb·T_i + T_j over the block, for one test and channel. */
static void sweep_test(const float *restrict v, const float *restrict th, float nb, ptrdiff_t d,
                       int len, float *restrict ok)
{
#pragma omp simd
    for (int t = 0; t < len; t++) {
        const float dv = v[t + d] - v[t];
        const float rhs = nb * th[t + d] + th[t];
        ok[t] = dv * dv <= rhs ? ok[t] : 0.0f;
    }
}

static void fill(float *restrict a, float v, int len)
{
    for (int t = 0; t < len; t++)
        a[t] = v;
}

static void sweep_test_k(const struct filter *f, uint32_t k, ptrdiff_t d, int len,
                         float *restrict ok)
{
    for (uint32_t c = 0; c < RGB; c++)
        sweep_test(f->val[k][c], f->thr[k][c], f->ps->nb, d, len, ok);
}

/* The pair decision over the block: all tests, or the one of least JB_i + JB_j (ties: first). */
static void sweep_tests(const struct filter *f, ptrdiff_t d, int len, struct scratch *s)
{
    const struct mcs_denoise_pass *ps = f->ps;
    fill(s->ok, 1.0f, len);
    if (ps->select == MCS_DENOISE_SELECT_ALL) {
        for (uint32_t k = 0; k < ps->ntests; k++)
            sweep_test_k(f, k, d, len, s->ok);
        return;
    }
    sweep_test_k(f, 0, d, len, s->ok);
    const float *restrict jb0 = f->jb[0];
#pragma omp simd
    for (int t = 0; t < len; t++)
        s->best[t] = jb0[t + d] + jb0[t];
    for (uint32_t k = 1; k < ps->ntests; k++) {
        fill(s->okk, 1.0f, len);
        sweep_test_k(f, k, d, len, s->okk);
        const float *restrict jb = f->jb[k];
#pragma omp simd
        for (int t = 0; t < len; t++) {
            const float sc = jb[t + d] + jb[t];
            const bool better = sc < s->best[t];
            s->best[t] = better ? sc : s->best[t];
            s->ok[t] = better ? s->okk[t] : s->ok[t];
        }
    }
}

/* w' = ok ? w·factor : 0; W += w'; S_q += w'·X_q,i. */
static void sweep_accum(const struct filter *f, ptrdiff_t d, int len, struct scratch *s)
{
    const float *restrict a = f->fac;
    float *restrict g = s->g;
    const float *restrict ok = s->ok;
    if (f->ps->factor_mode == MCS_DENOISE_FACTOR_MIN) {
#pragma omp simd
        for (int t = 0; t < len; t++) {
            const float ai = a[t + d], aj = a[t];
            const float fac = ai < aj ? ai : aj;
            g[t] = ok[t] != 0.0f ? g[t] * fac : 0.0f;
        }
    } else {
#pragma omp simd
        for (int t = 0; t < len; t++)
            g[t] = ok[t] != 0.0f ? g[t] * a[t + d] : 0.0f;
    }
#pragma omp simd
    for (int t = 0; t < len; t++)
        s->wsum[t] = s->wsum[t] + g[t];
    for (uint32_t q = 0; q < f->ps->naccum; q++) {
        const float *restrict x = f->src[q] + d;
        float *restrict acc = s->sum[q];
#pragma omp simd
        for (int t = 0; t < len; t++)
            acc[t] = acc[t] + g[t] * x[t];
    }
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
        }
        if (b.jb[k])
            b.jb[k] += j0;
    }
    b.fac += j0;
    for (uint32_t q = 0; q < ps->naccum; q++) {
        b.src[q] += j0;
        b.dst[q] += j0;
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
}

static void filter_block(const struct filter *f, int32_t x, int32_t y, int len, struct scratch *s)
{
    const struct mcs_denoise_packed *pk = f->pk;
    const struct filter b = filter_at(f, mcs_denoise_index(&pk->geom, x, y));
    memset(s->wsum, 0, sizeof s->wsum);
    for (uint32_t q = 0; q < f->ps->naccum; q++)
        memset(s->sum[q], 0, sizeof s->sum[q]);
    for (uint32_t o = 0; o < pk->noffsets; o++) {
        const ptrdiff_t d = f->delta[o];
        sweep_weights(&b, d, pk->es[o], len, s->g);
        sweep_tests(&b, d, len, s);
        sweep_accum(&b, d, len, s);
    }
    block_store(&b, pk->flags + (size_t)y * pk->geom.width + x, len, s);
}

static void filter_bind(struct filter *f, const struct mcs_denoise_packed *pk,
                        const struct mcs_denoise_pass *ps)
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
        }
        f->jb[k] = ps->jb[k] >= 0 ? mcs_denoise_plane(pk, ps->jb[k]) : NULL;
    }
    f->fac = mcs_denoise_plane(pk, ps->factor);
    for (uint32_t q = 0; q < ps->naccum; q++) {
        f->src[q] = mcs_denoise_plane(pk, ps->accum_src[q]);
        f->dst[q] = mcs_denoise_plane(pk, ps->accum_dst[q]);
    }
}

static mcs_result filter_run(const struct mcs_denoise_packed *pk, const struct mcs_denoise_pass *ps,
                             uint32_t x0, uint32_t y0, uint32_t x1, uint32_t y1)
{
    struct filter f;
    filter_bind(&f, pk, ps);
    ptrdiff_t delta[(2 * MCS_DENOISE_RADIUS + 1) * (2 * MCS_DENOISE_RADIUS + 1)];
    for (uint32_t o = 0; o < pk->noffsets; o++)
        delta[o] = (ptrdiff_t)pk->off_dy[o] * pk->geom.pitch + pk->off_dx[o];
    f.delta = delta;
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
                filter_block(&f, (int32_t)x, (int32_t)y, (int)len, s);
        }
        free(s);
    }
    return rc;
}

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
#pragma omp simd
                for (int t = 0; t < len; t++) {
                    const float v = s2[t] > vd[t] ? s2[t] : vd[t];
                    out[t] = tn[t] * v;
                }
            }
        }
    }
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
    const mcs_result rc = filter_run(pk, ps, x0, y0, x1, y1);
    for (uint32_t q = 0; q < ps->naccum && rc == MCS_OK; q++)
        mcs_denoise_pad_fill(pk, ps->accum_dst[q], x0, y0, x1, y1);
    return rc;
}
