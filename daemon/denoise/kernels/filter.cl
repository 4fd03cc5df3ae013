/*
 * filter.cl: the filter pass of lib/mcs_denoise.h (variance passes U and L, mean pass), one
 * instantiation per configuration. The host defines, before each copy of this file:
 *
 *   MCS_FNAME    kernel name            MCS_NT     tests K (1..8)
 *   MCS_NACC     accumulated planes     MCS_SEL_JB 1: only test k* = first argmin JB_k,i+JB_k,j
 *   MCS_FAC_MIN  1: factor min(A_i,A_j) (means), 0: A_i (variances)
 *   MCS_NB       1: Welch/Bonett limit T_i + T_j, 0: Moon (T_j only)
 *
 * and undefines them after. Per centre j and window offset (dy, dx in the reference's order):
 *
 *   g = Σ_f (F_f,i − F_f,j)²;  x = es_o − g;  w = x ≥ floor ? e^x : 0
 *   ok = AND_c (V_kc,i − V_kc,j)² ≤ nb·T_kc,i + T_kc,j, over every k or over k* only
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
 *   [2+K, 2+2K) T_k, [2+2K, 2+3K) JB_k, then MCS_NACC sources X_q, then MCS_NACC outputs Y_q.
 *
 * Work: one work-item = MCS_VEC consecutive centres of one row of the region
 * [rx0, rx1) × [ry0, ry1) (image coordinates); global size (ceil(nx/VEC), ny).
 */

#define MCS_PL_FEAT 0
#define MCS_PL_FACTOR 1
#define MCS_PL_V 2
#define MCS_PL_T (2 + MCS_NT)
#define MCS_PL_JB (2 + 2 * MCS_NT)
#define MCS_PL_SRC (2 + 3 * MCS_NT)
#define MCS_PL_DST (2 + 3 * MCS_NT + MCS_NACC)

__kernel void MCS_FNAME(__global float *data, __constant int *pl, long pstride, int pitch,
                        int origin, int rx0, int ry0, int rx1, __constant float *es,
                        __global const uchar *flags, int width, int centre_flags)
{
    const int x0 = rx0 + (int)get_global_id(0) * MCS_VEC;
    const int y = ry0 + (int)get_global_id(1);
    const long cj = (long)origin + (long)y * pitch + x0; /* centre index of lane 0 */
    __global const float *feat = data + (long)pl[MCS_PL_FEAT] * pstride + cj;
    __global const float *fac = data + (long)pl[MCS_PL_FACTOR] * pstride + cj;
    __global const float *val[MCS_NT], *thr[MCS_NT];
    __global const float *src[MCS_NACC];
    float16 fj[MCS_NFEAT], vj[MCS_NT][3], tj[MCS_NT][3];
#if MCS_SEL_JB
    __global const float *jbp[MCS_NT];
    float16 jbj[MCS_NT];
#endif
#if MCS_FAC_MIN
    const float16 aj = MCS_LD(fac);
#endif

    /* Centre values, loaded once */
#pragma unroll
    for (int f = 0; f < MCS_NFEAT; f++)
        fj[f] = MCS_LD(feat + f * pstride);
#pragma unroll
    for (int k = 0; k < MCS_NT; k++) {
        val[k] = data + (long)pl[MCS_PL_V + k] * pstride + cj;
        thr[k] = data + (long)pl[MCS_PL_T + k] * pstride + cj;
#pragma unroll
        for (int c = 0; c < 3; c++) {
            vj[k][c] = MCS_LD(val[k] + c * pstride);
            tj[k][c] = MCS_LD(thr[k] + c * pstride);
        }
#if MCS_SEL_JB
        jbp[k] = data + (long)pl[MCS_PL_JB + k] * pstride + cj;
        jbj[k] = MCS_LD(jbp[k]);
#endif
    }
#pragma unroll
    for (int q = 0; q < MCS_NACC; q++)
        src[q] = data + (long)pl[MCS_PL_SRC + q] * pstride + cj;

    float16 wsum = 0.0f;
    float16 acc[MCS_NACC];
#pragma unroll
    for (int q = 0; q < MCS_NACC; q++)
        acc[q] = 0.0f;

    /* Window: dy outer, dx inner, as the reference; the centre is offset (0, 0) */
    int o = 0;
    for (int dy = -MCS_R; dy <= MCS_R; dy++) {
        const int hw = mcs_halfwidth(dy);
        for (int dx = -hw; dx <= hw; dx++, o++) {
            const long off = (long)dy * pitch + dx;
            /* The reference starts from g = 0; 0 + d² is d² exactly (d² is never −0). */
            const float16 d0 = MCS_LD(feat + off) - fj[0];
            float16 g = d0 * d0;
#pragma unroll
            for (int f = 1; f < MCS_NFEAT; f++) {
                const float16 d = MCS_LD(feat + f * pstride + off) - fj[f];
                const float16 dd = d * d;
                g = g + dd;
            }
            const float16 x = es[o] - g;
            int16 ok = x >= (float16)MCS_EXP_FLOOR;
            /* Work avoidance, exact: a pair below the floor or rejected adds +0 to every sum,
             * so a run of 16 centres none of which accepts this offset skips the rest. Runs
             * across a G-buffer edge fail here already. */
            if (!any(ok))
                continue;
            int16 okk[MCS_NT];
#pragma unroll
            for (int k = 0; k < MCS_NT; k++) {
                okk[k] = (int16)(-1);
#pragma unroll
                for (int c = 0; c < 3; c++) {
                    const float16 d = MCS_LD(val[k] + c * pstride + off) - vj[k][c];
                    const float16 dd = d * d;
#if MCS_NB
                    const float16 lim = MCS_LD(thr[k] + c * pstride + off) + tj[k][c];
#else
                    const float16 lim = tj[k][c];
#endif
                    okk[k] &= dd <= lim;
                }
            }
#if MCS_SEL_JB
            /* k* = first argmin of JB_k,i + JB_k,j: strict < keeps the first on ties */
            float16 best = MCS_LD(jbp[0] + off) + jbj[0];
            int16 oksel = okk[0];
#pragma unroll
            for (int k = 1; k < MCS_NT; k++) {
                const float16 s = MCS_LD(jbp[k] + off) + jbj[k];
                const int16 better = s < best;
                oksel = select(oksel, okk[k], better);
                best = select(best, s, better);
            }
            ok &= oksel;
#else
#pragma unroll
            for (int k = 0; k < MCS_NT; k++)
                ok &= okk[k];
#endif
            if (!any(ok))
                continue;
#if MCS_FAC_MIN
            /* The reference's ai < aj ? ai : aj (one vminps; fmin's NaN rules cost three) */
            const float16 ai = MCS_LD(fac + off);
            const float16 a = select(aj, ai, ai < aj);
#else
            const float16 a = MCS_LD(fac + off);
#endif
            const float16 w = select((float16)0.0f, mcs_exp16(x) * a, ok);
            wsum = wsum + w;
#pragma unroll
            for (int q = 0; q < MCS_NACC; q++) {
                const float16 wx = w * MCS_LD(src[q] + off);
                acc[q] = acc[q] + wx;
            }
        }
    }

    /* Output: S_q / W, or the centre's own value when it is flagged */
    const int nlanes = min(MCS_VEC, rx1 - x0);
    if (nlanes == MCS_VEC) {
        const int16 keep =
            (convert_int16(vload16(0, flags + (long)y * width + x0)) & centre_flags) != 0;
#pragma unroll
        for (int q = 0; q < MCS_NACC; q++) {
            __global float *dst = data + (long)pl[MCS_PL_DST + q] * pstride + cj;
            MCS_ST(dst, select(acc[q] / wsum, MCS_LD(src[q]), keep));
        }
        return;
    }
    /* Last partial run of the row: lanes at or beyond rx1 belong to no one here */
#pragma unroll
    for (int q = 0; q < MCS_NACC; q++) {
        __global float *dst = data + (long)pl[MCS_PL_DST + q] * pstride + cj;
        const float16 y16 = acc[q] / wsum;
        float yv[MCS_VEC];
        vstore16(y16, 0, yv);
        for (int l = 0; l < nlanes; l++)
            dst[l] = (flags[(long)y * width + x0 + l] & centre_flags) ? src[q][l] : yv[l];
    }
}

#undef MCS_PL_FEAT
#undef MCS_PL_FACTOR
#undef MCS_PL_V
#undef MCS_PL_T
#undef MCS_PL_JB
#undef MCS_PL_SRC
#undef MCS_PL_DST
