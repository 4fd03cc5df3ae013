/*
 * common.cl: helpers shared by every mcstat denoise kernel (OpenCL C 1.2).
 *
 * The host prepends the build-time constants (cl_kernels.c): MCS_R (window radius, px),
 * MCS_VEC (centres per work-item, 16), MCS_EXP_FLOOR (weight exponent below which a pair
 * weighs 0). Filter kernels are float16-wide across consecutive centre pixels: one work-item
 * owns MCS_VEC centres of a row and loops over the window offsets (ECOSYSTEM.md §8), reading
 * the border-padded planes of lib/mcs_denoise.h without clamping.
 */

/* An unaligned float16: neighbour rows start at any float. vload16 was split into 8-byte
 * pieces by PoCL 3.1 once the loops around it were unrolled; a dereference of a 4-byte
 * aligned vector type stays one unaligned 64-byte load (kernels/README.md). */
typedef float16 __attribute__((aligned(4))) mcs_float16u;
#define MCS_LD(p) (*(__global const mcs_float16u *)(p))
#define MCS_ST(p, v) (*(__global mcs_float16u *)(p) = (v))

/* Half-width of the circular window in row dy: the largest h with h² + dy² ≤ r². */
inline int mcs_halfwidth(int dy)
{
    int h = MCS_R;
    while (h * h + dy * dy > MCS_R * MCS_R)
        h--;
    return h;
}

/*
 * e^x for x ≤ 0, lane for lane the bits of lib/mcs_denoise_filter.c's expf_inline (and
 * mcs_denoise_expf): Cody-Waite reduction by Cephes' split of ln 2, Cephes' degree-5
 * polynomial, 2^k by exponent bits; exactly 1 at 0. Every operation is a separate statement in
 * the reference's order, so nothing is contracted into fma. Lanes below MCS_EXP_FLOOR are
 * computed at the floor (the caller zeroes them), which keeps 2^k normal. The constants must
 * equal the reference's; the kernel tests compare bits.
 */
#define MCS_LOG2E 1.44269504088896341f
#define MCS_LN2_HI 0.693359375f
#define MCS_LN2_LO -2.12194440e-4f
#define MCS_ROUND_MAGIC 12582912.0f /* 1.5·2^23 */
#define MCS_EXP_P0 1.9875691500e-4f
#define MCS_EXP_P1 1.3981999507e-3f
#define MCS_EXP_P2 8.3334519073e-3f
#define MCS_EXP_P3 4.1665795894e-2f
#define MCS_EXP_P4 1.6666665459e-1f
#define MCS_EXP_P5 5.0000001201e-1f
#define MCS_FLOAT_BIAS 127
#define MCS_FLOAT_MANT_BITS 23

inline float16 mcs_exp16(float16 x)
{
    const float16 xc = fmax(x, (float16)MCS_EXP_FLOOR);
    const float16 t = xc * MCS_LOG2E;
    const float16 u = t + MCS_ROUND_MAGIC;
    const float16 kf = u - MCS_ROUND_MAGIC;
    const float16 hi = kf * MCS_LN2_HI;
    const float16 lo = kf * MCS_LN2_LO;
    const float16 rh = xc - hi;
    const float16 r = rh - lo;
    float16 p = (float16)MCS_EXP_P0;
    p = p * r;
    p = p + MCS_EXP_P1;
    p = p * r;
    p = p + MCS_EXP_P2;
    p = p * r;
    p = p + MCS_EXP_P3;
    p = p * r;
    p = p + MCS_EXP_P4;
    p = p * r;
    p = p + MCS_EXP_P5;
    const float16 r2 = r * r;
    p = p * r2;
    p = p + r;
    p = p + 1.0f;
    const int16 bits = (convert_int16(kf) + MCS_FLOAT_BIAS) << MCS_FLOAT_MANT_BITS;
    return p * as_float16(bits);
}
