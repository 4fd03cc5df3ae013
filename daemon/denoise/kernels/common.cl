/*
 * common.cl: helpers shared by every mcstat denoise kernel (OpenCL C 1.2).
 *
 * The host prepends the build-time constants (dn_kernels.c): MCS_R (window radius, px),
 * MCS_VEC (centres per work-item, 16), MCS_EXP_FLOOR (weight exponent below which a pair
 * weighs 0). Filter kernels are float16-wide across consecutive centre pixels: one work-item
 * owns MCS_VEC centres of a row and loops over the window offsets (ECOSYSTEM.md §8), reading
 * the border-padded planes of lib/mcs_denoise.h without clamping.
 */

/* An unaligned float16: neighbour rows start at any float. vload16 was split into 8-byte
 * pieces by PoCL 3.1 once the loops around it were unrolled; a dereference of a 4-byte
 * aligned vector type stays one unaligned 64-byte load (kernels/README.md). */
typedef float16 __attribute__((aligned(4))) mcs_float16u;
#define MCS_LD(p)    (*(__global const mcs_float16u *)(p))
#define MCS_ST(p, v) (*(__global mcs_float16u *)(p) = (v))

/* A per-instantiation name for filter.cl's helpers (the file is compiled once per
 * configuration into one program). */
#define MCS_CAT_(a, b)  a##_##b
#define MCS_CAT(a, b)   MCS_CAT_(a, b)
#define MCS_LOCAL(name) MCS_CAT(name, MCS_FNAME)

/* True when any lane of a comparison mask is set. PoCL 3.1's any() tests the 16 sign bits one
 * by one with branches (~50 instructions); clang's vector reduction becomes one kortestw. */
#define MCS_ANY(m) (__builtin_reduce_or(m) != 0)

/*
 * e^x for x ≤ 0 (mcs_exp16x2 below), lane for lane the bits of lib/mcs_denoise_filter.c's
 * expf_inline (mcs_denoise_expf): Cody-Waite reduction by Cephes' split of ln 2, Cephes'
 * degree-5 polynomial, 2^k by exponent bits; exactly 1 at 0. Every operation is a separate statement in
 * the reference's order, so nothing is contracted into fma. Lanes below MCS_EXP_FLOOR are
 * computed at the floor (the caller zeroes them), which keeps 2^k normal. The constants must
 * equal the reference's; the kernel tests compare bits.
 */
#define MCS_LOG2E           1.44269504088896341f
#define MCS_LN2_HI          0.693359375f
#define MCS_LN2_LO          -2.12194440e-4f
#define MCS_ROUND_MAGIC     12582912.0f /* 1.5·2^23 */
#define MCS_EXP_P0          1.9875691500e-4f
#define MCS_EXP_P1          1.3981999507e-3f
#define MCS_EXP_P2          8.3334519073e-3f
#define MCS_EXP_P3          4.1665795894e-2f
#define MCS_EXP_P4          1.6666665459e-1f
#define MCS_EXP_P5          5.0000001201e-1f
#define MCS_FLOAT_BIAS      127
#define MCS_FLOAT_MANT_BITS 23

/*
 * The exponential of two vectors at once, statement by statement interleaved: one chain is ~25
 * dependent operations (~100 cycles of latency), so two independent chains keep the vector
 * ports busier than one after the other (the filter takes window slots in pairs).
 */
inline void mcs_exp16x2(float16 xa, float16 xb, float16 *ea, float16 *eb)
{
    const float16 ca = fmax(xa, (float16)MCS_EXP_FLOOR), cb = fmax(xb, (float16)MCS_EXP_FLOOR);
    const float16 ta = ca * MCS_LOG2E, tb = cb * MCS_LOG2E;
    const float16 ua = ta + MCS_ROUND_MAGIC, ub = tb + MCS_ROUND_MAGIC;
    const float16 ka = ua - MCS_ROUND_MAGIC, kb = ub - MCS_ROUND_MAGIC;
    const float16 hia = ka * MCS_LN2_HI, hib = kb * MCS_LN2_HI;
    const float16 loa = ka * MCS_LN2_LO, lob = kb * MCS_LN2_LO;
    const float16 rha = ca - hia, rhb = cb - hib;
    const float16 ra = rha - loa, rb = rhb - lob;
    float16 pa = (float16)MCS_EXP_P0, pb = (float16)MCS_EXP_P0;
    pa = pa * ra;
    pb = pb * rb;
    pa = pa + MCS_EXP_P1;
    pb = pb + MCS_EXP_P1;
    pa = pa * ra;
    pb = pb * rb;
    pa = pa + MCS_EXP_P2;
    pb = pb + MCS_EXP_P2;
    pa = pa * ra;
    pb = pb * rb;
    pa = pa + MCS_EXP_P3;
    pb = pb + MCS_EXP_P3;
    pa = pa * ra;
    pb = pb * rb;
    pa = pa + MCS_EXP_P4;
    pb = pb + MCS_EXP_P4;
    pa = pa * ra;
    pb = pb * rb;
    pa = pa + MCS_EXP_P5;
    pb = pb + MCS_EXP_P5;
    const float16 r2a = ra * ra, r2b = rb * rb;
    pa = pa * r2a;
    pb = pb * r2b;
    pa = pa + ra;
    pb = pb + rb;
    pa = pa + 1.0f;
    pb = pb + 1.0f;
    const int16 ba = (convert_int16(ka) + MCS_FLOAT_BIAS) << MCS_FLOAT_MANT_BITS;
    const int16 bb = (convert_int16(kb) + MCS_FLOAT_BIAS) << MCS_FLOAT_MANT_BITS;
    *ea = pa * as_float16(ba);
    *eb = pb * as_float16(bb);
}
