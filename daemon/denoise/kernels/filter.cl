/*
 * filter.cl: the filter pass of lib/mcs_denoise.h (variance passes U and L, mean pass), one
 * instantiation per configuration. The host defines, before each copy of this file:
 *
 *   MCS_FNAME    kernel name            MCS_NT     tests K (1..8)
 *   MCS_NACC     accumulated planes     MCS_SEL_JB 1: only test k* = first argmin JB_k,i+JB_k,j
 *   MCS_FAC_MIN  1: factor min(A_i,A_j) (means), 0: A_i (variances)
 *   MCS_NB       1: Welch/Bonett limit T_i + T_j, 0: Moon (T_j only)
 *   MCS_NACC2    planes a fused second pass accumulates (0: one pass). A fused instance runs
 *                two passes that share everything but their tested values V2_k and their sums
 *                (passes U and L, mcs_denoise_plan_fusable): g, x, the factor, the JB choice
 *                and e^x once per pair, the tests once per pass; each pass's sums get exactly
 *                the terms its own instance would add, in the same order (the same bits)
 *
 * and undefines them after. Per centre j and window offset (dy, dx in the reference's order):
 *
 *   g = Σ_f (F_f,i − F_f,j)²;  x = es_o − g;  w = x ≥ floor ? e^x : 0
 *   ok = AND_c (V_kc,i − V_kc,j)² ≤ nb·min(T_kc,i, C_kc,j) + T_kc,j, over every
 *        k or over k* only (C: the guard's caps, or NO_CAP planes: then nb·T_i + T_j)
 *   w' = ok ? w·factor : 0;   W += w';   S_q += w'·X_q,i
 *   Y_q,j = S_q / W, or X_q,j when the centre carries one of `centre_flags`
 *
 * g, x and the tests are evaluated with the reference's operations in the reference's order
 * (separate statements, so nothing is contracted into fma), and the exponential is the
 * reference's, bit for bit (common.cl): given the same packed inputs every pass gives exactly
 * the reference's floats (kernels/README.md; tests/kernels check it).
 *
 * Plane table `pl` (plane indices of the packed frame, R plane of an RGB triple):
 *   [0] first feature plane (MCS_NFEAT consecutive), [1] factor A, [2, 2+K) V_k,
 *   [2+K, 2+2K) T_k, [2+2K, 2+3K) JB_k, [2+3K, 2+4K) C_k, then MCS_NACC sources X_q, then
 *   MCS_NACC outputs Y_q; when fused, then K second values V2_k, MCS_NACC2 sources X2_q and
 *   MCS_NACC2 outputs Y2_q.
 *
 * Work: one work-item = MCS_VEC consecutive centres of one row of the region
 * [rx0, rx1) × [ry0, ry1) (image coordinates); global size (runs per strip, ny, strips).
 */

#define MCS_PL_FEAT   0
#define MCS_PL_FACTOR 1
#define MCS_PL_V      2
#define MCS_PL_T      (2 + MCS_NT)
#define MCS_PL_JB     (2 + 2 * MCS_NT)
#define MCS_PL_CAP    (2 + 3 * MCS_NT)
#define MCS_PL_SRC    (2 + 4 * MCS_NT)
#define MCS_PL_DST    (2 + 4 * MCS_NT + MCS_NACC)
#define MCS_PL_V2     (2 + 4 * MCS_NT + 2 * MCS_NACC)
#define MCS_PL_SRC2   (2 + 5 * MCS_NT + 2 * MCS_NACC)
#define MCS_PL_DST2   (2 + 5 * MCS_NT + 2 * MCS_NACC + MCS_NACC2)

/* x = es − Σ_f (F_f,i − F_f,j)² of the offset `off`, in the reference's order (it starts from
 * g = 0; 0 + d² is d² exactly, d² is never −0). */
inline mcs_fv MCS_LOCAL(range)(__global const float *feat, long pstride, long off, const mcs_fv *fj,
                               float es)
{
    const mcs_fv d0 = MCS_LD(feat + off) - fj[0];
    mcs_fv g = d0 * d0;
#pragma unroll
    for (int f = 1; f < MCS_NFEAT; f++) {
        const mcs_fv d = MCS_LD(feat + f * pstride + off) - fj[f];
        const mcs_fv dd = d * d;
        g = g + dd;
    }
    return es - g;
}

/* Per test k, the AND over channels of (V_i − V_j)² ≤ nb·min(T_i, C_j) + T_j (the centre's
 * cap C_j; the reference's a < b ? a : b, one vminps). */
inline void MCS_LOCAL(test_masks)(__global const float *const *val,
                                  __global const float *const *thr, long pstride, long off,
                                  const mcs_fv (*vj)[3], const mcs_fv (*tj)[3],
                                  const mcs_fv (*cj)[3], mcs_iv *okk)
{
#pragma unroll
    for (int k = 0; k < MCS_NT; k++) {
        okk[k] = (mcs_iv)(-1);
#pragma unroll
        for (int c = 0; c < 3; c++) {
            const mcs_fv d = MCS_LD(val[k] + c * pstride + off) - vj[k][c];
            const mcs_fv dd = d * d;
#if MCS_NB
            const mcs_fv ti = MCS_LD(thr[k] + c * pstride + off);
            const mcs_fv mi = select(cj[k][c], ti, ti < cj[k][c]);
            const mcs_fv lim = mi + tj[k][c];
#else
            const mcs_fv lim = tj[k][c];
#endif
            okk[k] &= dd <= lim;
        }
    }
}

/* The pair decision of the offset: AND over tests, or test k* = first argmin JB_k,i + JB_k,j
 * only (strict <: the first on ties). With a fused second pass, *ok2 gets its decision from
 * its own masks okk2 and the same k*. */
inline mcs_iv MCS_LOCAL(tests)(__global const float *const *val, __global const float *const *thr,
                               __global const float *const *jbp, long pstride, long off,
                               const mcs_fv (*vj)[3], const mcs_fv (*tj)[3], const mcs_fv (*cj)[3],
                               const mcs_fv *jbj, __global const float *const *val2,
                               const mcs_fv (*vj2)[3], mcs_iv *ok2)
{
    mcs_iv okk[MCS_NT];
    MCS_LOCAL(test_masks)(val, thr, pstride, off, vj, tj, cj, okk);
#if MCS_NACC2
    mcs_iv okk2[MCS_NT];
    MCS_LOCAL(test_masks)(val2, thr, pstride, off, vj2, tj, cj, okk2);
#else
    (void)val2;
    (void)vj2;
    (void)ok2;
#endif
#if MCS_SEL_JB
    mcs_fv best = MCS_LD(jbp[0] + off) + jbj[0];
    mcs_iv ok = okk[0];
#if MCS_NACC2
    mcs_iv o2 = okk2[0];
#endif
#pragma unroll
    for (int k = 1; k < MCS_NT; k++) {
        const mcs_fv s = MCS_LD(jbp[k] + off) + jbj[k];
        const mcs_iv better = s < best;
        ok = select(ok, okk[k], better);
#if MCS_NACC2
        o2 = select(o2, okk2[k], better);
#endif
        best = select(best, s, better);
    }
#else
    mcs_iv ok = okk[0];
#if MCS_NACC2
    mcs_iv o2 = okk2[0];
#endif
#pragma unroll
    for (int k = 1; k < MCS_NT; k++) {
        ok &= okk[k];
#if MCS_NACC2
        o2 &= okk2[k];
#endif
    }
#endif
#if MCS_NACC2
    *ok2 = o2;
#endif
    return ok;
}

/* One pass's sums of a slot pair: W += w_a, then w_b; S_q += w·X_q,i, slot a before slot b
 * (a macro, so the sums stay the kernel's own private variables). */
#define MCS_SUMS(WA, WB, SRC, NACC, WSUM, ACC)                                                     \
    do {                                                                                           \
        WSUM = WSUM + (WA);                                                                        \
        WSUM = WSUM + (WB);                                                                        \
        _Pragma("unroll") for (int q = 0; q < (NACC); q++)                                         \
        {                                                                                          \
            const mcs_fv xwa = (WA) * MCS_LD(SRC[q] + offa);                                       \
            const mcs_fv xwb = (WB) * MCS_LD(SRC[q] + offb);                                       \
            ACC[q] = ACC[q] + xwa;                                                                 \
            ACC[q] = ACC[q] + xwb;                                                                 \
        }                                                                                          \
    } while (0)

/* The last partial run of a row: lanes at or beyond rx1 belong to no one here. */
inline void MCS_LOCAL(store_part)(__global float *dst, mcs_fv yvec, __global const float *src,
                                  __global const uchar *fl, int nlanes, int centre_flags)
{
    float yv[MCS_VEC];
    MCS_VSTORE_F(yvec, 0, yv);
    for (int l = 0; l < nlanes; l++)
        dst[l] = (fl[l] & centre_flags) ? src[l] : yv[l];
}

/* The sample-count factor of the pair: the reference's ai < aj ? ai : aj (one vminps;
 * fmin's NaN rules cost three), or the neighbour's own. */
inline mcs_fv MCS_LOCAL(factor)(__global const float *fac, long off, mcs_fv aj)
{
    const mcs_fv ai = MCS_LD(fac + off);
#if MCS_FAC_MIN
    return select(aj, ai, ai < aj);
#else
    (void)aj;
    return ai;
#endif
}

__kernel void MCS_FNAME(__global float *data, __constant int *pl, long pstride, int pitch,
                        int origin, int rx0, int ry0, int rx1, __constant float *es,
                        __constant int *delta, __global const uchar *flags, int width,
                        int centre_flags)
{
    /* Work-items are ordered strip by strip (gid2), then row by row: a strip's window band
     * stays in L2 while its rows are swept (kernels/README.md, "Locality"). */
    const int run = (int)(get_global_id(2) * get_global_size(0) + get_global_id(0));
    const int x0 = rx0 + run * MCS_VEC;
    const int y = ry0 + (int)get_global_id(1);
    if (x0 >= rx1)
        return;                                          /* the last strip's unused runs */
    const long cj = (long)origin + (long)y * pitch + x0; /* centre index of lane 0 */
    __global const float *feat = data + (long)pl[MCS_PL_FEAT] * pstride + cj;
    __global const float *fac = data + (long)pl[MCS_PL_FACTOR] * pstride + cj;
    __global const float *val[MCS_NT], *thr[MCS_NT], *cap[MCS_NT];
    __global const float *src[MCS_NACC];
    mcs_fv fj[MCS_NFEAT], vj[MCS_NT][3], tj[MCS_NT][3], capj[MCS_NT][3];
    __global const float *jbp[MCS_NT]; /* read only with the JB choice */
    mcs_fv jbj[MCS_NT];
    const mcs_fv aj = MCS_LD(fac);

    /* Centre values, loaded once */
#pragma unroll
    for (int f = 0; f < MCS_NFEAT; f++)
        fj[f] = MCS_LD(feat + f * pstride);
#pragma unroll
    for (int k = 0; k < MCS_NT; k++) {
        val[k] = data + (long)pl[MCS_PL_V + k] * pstride + cj;
        thr[k] = data + (long)pl[MCS_PL_T + k] * pstride + cj;
        cap[k] = data + (long)pl[MCS_PL_CAP + k] * pstride + cj;
#pragma unroll
        for (int c = 0; c < 3; c++) {
            vj[k][c] = MCS_LD(val[k] + c * pstride);
            tj[k][c] = MCS_LD(thr[k] + c * pstride);
            capj[k][c] = MCS_LD(cap[k] + c * pstride);
        }
        jbp[k] = data + (long)pl[MCS_PL_JB + k] * pstride + cj;
        jbj[k] = MCS_LD(jbp[k]); /* JB_k plane, or V_k's when there is no JB choice */
    }
#pragma unroll
    for (int q = 0; q < MCS_NACC; q++)
        src[q] = data + (long)pl[MCS_PL_SRC + q] * pstride + cj;

    mcs_fv wsum = 0.0f;
    mcs_fv acc[MCS_NACC];
#pragma unroll
    for (int q = 0; q < MCS_NACC; q++)
        acc[q] = 0.0f;

    /* The fused second pass: its values at the centre, its sources and sums */
#if MCS_NACC2
    __global const float *val2[MCS_NT], *src2[MCS_NACC2];
    mcs_fv vj2[MCS_NT][3], acc2[MCS_NACC2];
    mcs_fv wsum2 = 0.0f;
#pragma unroll
    for (int k = 0; k < MCS_NT; k++) {
        val2[k] = data + (long)pl[MCS_PL_V2 + k] * pstride + cj;
#pragma unroll
        for (int c = 0; c < 3; c++)
            vj2[k][c] = MCS_LD(val2[k] + c * pstride);
    }
#pragma unroll
    for (int q = 0; q < MCS_NACC2; q++) {
        src2[q] = data + (long)pl[MCS_PL_SRC2 + q] * pstride + cj;
        acc2[q] = 0.0f;
    }
#else
    __global const float *const *val2 = val; /* unread */
    const mcs_fv(*vj2)[3] = vj;
#endif
    mcs_iv ok2a = 0, ok2b = 0;

    /* Window: the reference's order (dy outer, dx inner) flattened into MCS_NOFF2 slots,
     * delta[o] = dy·pitch + dx, taken two at a time so that two independent exponential chains
     * are in flight (mcs_exp2v); the sums still add slot o before slot o + 1. The last slot
     * pads an odd window with es = −1e30, which no pair passes. The centre is one of the
     * offsets, (0, 0). */
    for (int o = 0; o < MCS_NOFF2; o += 2) {
        const long offa = delta[o], offb = delta[o + 1];
        const mcs_fv xa = MCS_LOCAL(range)(feat, pstride, offa, fj, es[o]);
        const mcs_fv xb = MCS_LOCAL(range)(feat, pstride, offb, fj, es[o + 1]);
        mcs_iv oka = xa >= (mcs_fv)MCS_EXP_FLOOR;
        mcs_iv okb = xb >= (mcs_fv)MCS_EXP_FLOOR;
        /* Work avoidance, exact: a pair below the floor or rejected adds +0 to every sum, so
         * MCS_VEC centres none of which accepts either offset skip the rest. */
        if (!MCS_ANY(oka | okb))
            continue;
        const mcs_iv ta =
            MCS_LOCAL(tests)(val, thr, jbp, pstride, offa, vj, tj, capj, jbj, val2, vj2, &ok2a);
        const mcs_iv tb =
            MCS_LOCAL(tests)(val, thr, jbp, pstride, offb, vj, tj, capj, jbj, val2, vj2, &ok2b);
#if MCS_NACC2
        ok2a &= oka;
        ok2b &= okb;
#endif
        oka &= ta;
        okb &= tb;
        if (!MCS_ANY(oka | okb | ok2a | ok2b))
            continue;
        const mcs_fv aa = MCS_LOCAL(factor)(fac, offa, aj);
        const mcs_fv ab = MCS_LOCAL(factor)(fac, offb, aj);
        mcs_fv ea, eb;
        mcs_exp2v(xa, xb, &ea, &eb);
        const mcs_fv wfa = ea * aa, wfb = eb * ab;
        const mcs_fv wa = select((mcs_fv)0.0f, wfa, oka);
        const mcs_fv wb = select((mcs_fv)0.0f, wfb, okb);
        MCS_SUMS(wa, wb, src, MCS_NACC, wsum, acc);
#if MCS_NACC2
        const mcs_fv w2a = select((mcs_fv)0.0f, wfa, ok2a);
        const mcs_fv w2b = select((mcs_fv)0.0f, wfb, ok2b);
        MCS_SUMS(w2a, w2b, src2, MCS_NACC2, wsum2, acc2);
#endif
    }

    /* Output: S_q / W, or the centre's own value when it is flagged */
    const int nlanes = min(MCS_VEC, rx1 - x0);
    if (nlanes == MCS_VEC) {
        const mcs_iv keep =
            (MCS_CONVERT_IV(MCS_VLOAD_UC(0, flags + (long)y * width + x0)) & centre_flags) != 0;
#pragma unroll
        for (int q = 0; q < MCS_NACC; q++) {
            __global float *dst = data + (long)pl[MCS_PL_DST + q] * pstride + cj;
            MCS_ST(dst, select(acc[q] / wsum, MCS_LD(src[q]), keep));
        }
#if MCS_NACC2
#pragma unroll
        for (int q = 0; q < MCS_NACC2; q++) {
            __global float *dst = data + (long)pl[MCS_PL_DST2 + q] * pstride + cj;
            MCS_ST(dst, select(acc2[q] / wsum2, MCS_LD(src2[q]), keep));
        }
#endif
        return;
    }
    __global const uchar *fl = flags + (long)y * width + x0;
#pragma unroll
    for (int q = 0; q < MCS_NACC; q++)
        MCS_LOCAL(store_part)(data + (long)pl[MCS_PL_DST + q] * pstride + cj, acc[q] / wsum,
                              src[q], fl, nlanes, centre_flags);
#if MCS_NACC2
#pragma unroll
    for (int q = 0; q < MCS_NACC2; q++)
        MCS_LOCAL(store_part)(data + (long)pl[MCS_PL_DST2 + q] * pstride + cj, acc2[q] / wsum2,
                              src2[q], fl, nlanes, centre_flags);
#endif
}

#undef MCS_PL_FEAT
#undef MCS_PL_FACTOR
#undef MCS_PL_V
#undef MCS_PL_T
#undef MCS_PL_JB
#undef MCS_PL_CAP
#undef MCS_PL_SRC
#undef MCS_PL_DST
#undef MCS_PL_V2
#undef MCS_PL_SRC2
#undef MCS_PL_DST2
#undef MCS_SUMS
