/*
 * common.cl: helpers shared by every mcstat denoise kernel (OpenCL C 1.2).
 *
 * The host prepends the build-time constants (dn_kernels.c): MCS_R (window radius, px),
 * MCS_VEC (centres per work-item: 16, or 8 for comparison, dn_kernels.c), MCS_EXP_FLOOR
 * (weight exponent below which a pair weighs 0). Filter kernels are MCS_VEC-wide across
 * consecutive centre pixels: one work-item owns MCS_VEC centres of a row and loops over the
 * window offsets (ECOSYSTEM.md §8), reading the border-padded planes of lib/mcs_denoise.h
 * without clamping.
 */

/* The vector types of one work-item's centres. The lane width changes no lane's arithmetic,
 * so every width computes the reference's bits. float16 is the faster on AVX2 too, where it
 * is two registers: the two halves are independent chains (kernels/README.md, "Vector
 * width"). */
#if MCS_VEC == 16
typedef float16 mcs_fv;
typedef int16 mcs_iv;
#define MCS_CONVERT_IV convert_int16
#define MCS_AS_FV      as_float16
#define MCS_VLOAD_UC   vload16
#define MCS_VSTORE_F   vstore16
#elif MCS_VEC == 8
typedef float8 mcs_fv;
typedef int8 mcs_iv;
#define MCS_CONVERT_IV convert_int8
#define MCS_AS_FV      as_float8
#define MCS_VLOAD_UC   vload8
#define MCS_VSTORE_F   vstore8
#else
#error "MCS_VEC must be 8 or 16"
#endif

/* An unaligned vector: neighbour rows start at any float. vload16 was split into 8-byte
 * pieces by PoCL 3.1 once the loops around it were unrolled; a dereference of a 4-byte
 * aligned vector type stays one unaligned 64-byte load (kernels/README.md). */
typedef mcs_fv __attribute__((aligned(4))) mcs_fvu;
#define MCS_LD(p)    (*(__global const mcs_fvu *)(p))
#define MCS_ST(p, v) (*(__global mcs_fvu *)(p) = (v))

/* A per-instantiation name for filter.cl's helpers (the file is compiled once per
 * configuration into one program). */
#define MCS_CAT_(a, b)  a##_##b
#define MCS_CAT(a, b)   MCS_CAT_(a, b)
#define MCS_LOCAL(name) MCS_CAT(name, MCS_FNAME)

/* True when any lane of a comparison mask is set. PoCL 3.1's any() tests the 16 sign bits one
 * by one with branches (~50 instructions); clang's vector reduction becomes one kortestw. */
#define MCS_ANY(m) (__builtin_reduce_or(m) != 0)

/*
 * e^x for x ≤ 0 (mcs_exp2v below), lane for lane the bits of lib/mcs_denoise_filter.c's
 * expf_inline (mcs_denoise_expf): Cody-Waite reduction by Cephes' split of ln 2, Cephes'
 * degree-5 polynomial, 2^k by exponent bits; exactly 1 at 0. Every operation is a separate
 * statement in the reference's order, so nothing is contracted into fma. Lanes below MCS_EXP_FLOOR
 * are computed at the floor (the caller zeroes them), which keeps 2^k normal. The constants must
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
inline void mcs_exp2v(mcs_fv xa, mcs_fv xb, mcs_fv *ea, mcs_fv *eb)
{
    const mcs_fv ca = fmax(xa, (mcs_fv)MCS_EXP_FLOOR), cb = fmax(xb, (mcs_fv)MCS_EXP_FLOOR);
    const mcs_fv ta = ca * MCS_LOG2E, tb = cb * MCS_LOG2E;
    const mcs_fv ua = ta + MCS_ROUND_MAGIC, ub = tb + MCS_ROUND_MAGIC;
    const mcs_fv ka = ua - MCS_ROUND_MAGIC, kb = ub - MCS_ROUND_MAGIC;
    const mcs_fv hia = ka * MCS_LN2_HI, hib = kb * MCS_LN2_HI;
    const mcs_fv loa = ka * MCS_LN2_LO, lob = kb * MCS_LN2_LO;
    const mcs_fv rha = ca - hia, rhb = cb - hib;
    const mcs_fv ra = rha - loa, rb = rhb - lob;
    mcs_fv pa = (mcs_fv)MCS_EXP_P0, pb = (mcs_fv)MCS_EXP_P0;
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
    const mcs_fv r2a = ra * ra, r2b = rb * rb;
    pa = pa * r2a;
    pb = pb * r2b;
    pa = pa + ra;
    pb = pb + rb;
    pa = pa + 1.0f;
    pb = pb + 1.0f;
    const mcs_iv ba = (MCS_CONVERT_IV(ka) + MCS_FLOAT_BIAS) << MCS_FLOAT_MANT_BITS;
    const mcs_iv bb = (MCS_CONVERT_IV(kb) + MCS_FLOAT_BIAS) << MCS_FLOAT_MANT_BITS;
    *ea = pa * MCS_AS_FV(ba);
    *eb = pb * MCS_AS_FV(bb);
}
