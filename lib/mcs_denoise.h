/*
 * mcs_denoise: the packed kernel-input format and the per-variant pipeline, shared by the C
 * reference (lib/mcs_denoise_ref) and the OpenCL engine (daemon/denoise).
 *
 * Pack (lib/mcs_denoise_pack.c) turns one struct mcs_frame into float32 planes that the filter
 * passes read with no further finalisation: every per-pixel term (Bonett lnS2 and z²·se², JB
 * summed over RGB, LEV s², Johnson mean, t²/n, sample-count weights) is computed there in
 * double with mcs_moments_derive and rounded once. Non-finite values are sanitised and flagged
 * there too, so kernels may be built with fast-math and assume finite inputs.
 *
 * Layout (ECOSYSTEM.md §8: vectorise across centre pixels, not across neighbours):
 *   - structure of arrays: one float32 plane per scalar quantity and channel (R, G, B planes of a
 *     3-channel quantity are consecutive planes);
 *   - every plane has the same border-padded geometry (struct mcs_denoise_geom): pixel (x, y)
 *     of the image is at index (y + pad)·pitch + x + xoff. The padding holds clamp-to-edge
 *     copies (ALGORITHM.md §3.2: a candidate outside the image reads the clamped border pixel
 *     for all its data), so the inner loops never clamp. xoff and pitch are multiples of
 *     MCS_DENOISE_VEC, so a run of MCS_DENOISE_VEC centres starting at x ≡ 0 (mod VEC) is
 *     64-byte aligned (one OpenCL work-item = 16 centres as float16); pitch also covers the
 *     last partial run plus the radius, so a whole run's neighbours are always in the plane.
 *     Results computed for centres x ≥ width are junk-but-finite and are discarded.
 *   - all planes live in one allocation: the input planes [0, ninput) written by pack, then the
 *     work planes [ninput, nplanes) written by the passes (denoised variances, discriminators,
 *     the denoised image). Plane p starts at p·plane_stride floats.
 *
 * Values are divided by the frame-global scale s (struct mcs_frame.scale): quantities of
 * transform λ by s^λ, variances by s^{2λ}. Every test is scale-invariant, so the division only
 * keeps float32 in range; it is frame-global (never per tile) so tiles stay bit-exact. The
 * outputs are multiplied back (image by s, variance by s²) when they leave the packed domain.
 *
 * The pipeline of a variant (struct mcs_denoise_plan) is a short list of passes. Every filter
 * pass (variance U, variance L, mean) is the same loop over the window, parametrised by
 * struct mcs_denoise_pass; the discriminator pass is per pixel. See MCS_DENOISE_PASS_* below
 * and lib/DENOISE.md for the method as implemented.
 *
 * Thread-safety: a packed frame is written only by pack; afterwards any number of threads may
 * read its input planes. Work planes are written by the passes (see mcs_denoise_ref.h).
 */
#ifndef MCS_DENOISE_H
#define MCS_DENOISE_H

#include <float.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "mcs_frame.h"
#include "mcs_layout.h"
#include "mcs_result.h"
#include "mcs_stats.h"
#include "mcs_variant.h"

/* Base filter, ALGORITHM.md §3.2 and §12.1 (inclusive symmetric window dx, dy ∈ [−r, r],
 * dx² + dy² ≤ r²; the σ are standard deviations; the same σ for the mean and variance filters). */
#define MCS_DENOISE_RADIUS        20                 /* px, filter radius r */
#define MCS_DENOISE_SIGMA_SPATIAL 10.0               /* px, σ_s */
#define MCS_DENOISE_SIGMA_ALBEDO  0.02               /* σ of the mean first-hit albedo */
#define MCS_DENOISE_SIGMA_NORMAL  0.1                /* σ of the mean shading normal */
#define MCS_DENOISE_PAD           MCS_DENOISE_RADIUS /* padding rows above/below and columns right */
#define MCS_DENOISE_VEC           16 /* centres per OpenCL work-item; alignment of xoff/pitch */

/* Tests (§4.3, §5.2, §6). */
#define MCS_DENOISE_ALPHA_MEAN 0.005 /* two-sided α of the Welch-type t test: t_{0.9975, 2n−2} */
#define MCS_DENOISE_ALPHA_MOON 0.002 /* two-sided α of the Moon CI baseline: t_{0.999, n−1} */
#define MCS_DENOISE_Z          MCS_BONETT_Z /* z of the Bonett variance test */
#define MCS_DENOISE_MIN_N_MEAN 2 /* §9: n < 2 is no neighbour; the centre keeps its value */
#define MCS_DENOISE_MIN_N_VAR  3 /* §9: Bonett needs n > z (2.807): n ≥ 3 */

/*
 * lnS2 of a pixel whose tested variance is exactly zero (M2 = 0 in double, or the LEV-corrected
 * s² clamped to 0). Real lnS2 values are within ±(ln FLT_MAX + ln c) ≈ ±110 and z²·se² ≤ 12
 * (se² ≤ 1.5 for n ≥ 3), so with this sentinel the plain test (ΔlnS2)² ≤ q_i + q_j accepts
 * exactly when both variances are zero (Δ = 0) and rejects when exactly one is (Δ² ≈ 1e30, still
 * finite in float32). No epsilon decides "zero": the decision is made in double at pack time.
 */
#define MCS_DENOISE_LNS2_ZERO (-1.0e15f)

/*
 * Largest packed magnitudes (in frame-scale units) the float32 passes handle without overflow:
 * a window sums ≤ (2r+1)² ≈ 1.7e3 weighted variances and squares differences of means. A pixel
 * beyond them (a statistic ~1e16 times the frame's mean luminance) is flagged like a
 * non-finite one. Relative to the frame scale, so the rule is scale-invariant.
 */
#define MCS_DENOISE_MAX_MEAN 1.0e16 /* |mean|, |mad|, |cx|, |cy|, |features| */
#define MCS_DENOISE_MAX_VAR  1.0e32 /* variances (T = t²/n·σ² ≤ 5e4·σ² for Moon at n = 2) */

/*
 * Johnson's skewness correction (StatMC 2024, §6) applies when s² > ε·μ² (transformed units),
 * ε = FLT_EPSILON: the 2024 kernel's absolute "s² > FLT_EPSILON" made relative to the pixel's
 * own transformed mean (DESIGN.md "Scale invariance"); both sides scale by s^{2λ}.
 */
#define MCS_DENOISE_JOHNSON_REL_EPS 1.1920928955078125e-07 /* FLT_EPSILON */

/* Weight exponents below this give weight 0: e^-80 ≈ 1.8e-35 is negligible beside the centre's
 * weight (≥ 1/n_max ≫ 1e-30), and the floor keeps every weight a normal float (no denormal
 * arithmetic in the inner loop). */
#define MCS_DENOISE_EXP_FLOOR (-80.0f)

/*
 * The guard (lib/DENOISE.md "Guard"). A pair's test limit nb·T_i + T_j (centre j, neighbour i)
 * becomes nb·min(T_i, C_j) + T_j with the centre's cap C_j: a neighbour's interval may widen
 * the centre's limit to at most about c times the centre's local interval, so a heavy-tailed
 * pixel is accepted by no neighbour; as a centre its own wide interval accepts its neighbours
 * (it is averaged away in its own pixel, as under Moon). Mean test:
 * C = max(c(n)·t²/n·s², the 4th largest of its 3×3 window), c(n) = max(GUARD_CAP_MEAN,
 * exp(z·√(4/(n−1)))) the upper quantile of the ratio of two intervals from one distribution
 * (normal theory; 19.6 at n = 4, 7.0 at 8, the floor 4 from n = 15), the window so that a
 * centre whose s² is small by chance (or 0) still compares with its neighbourhood.
 * Bonett: C = c·z²·se². An interval beyond the cap is a heavy tail (one huge sample inflates
 * s² to ≈ F²/n), exactly the case in which the symmetric t and Bonett tests accept anything.
 * Without the guard every cap is MCS_DENOISE_NO_CAP, and min(T, NO_CAP) = T reproduces the
 * unguarded limit bit for bit.
 */
#define MCS_DENOISE_GUARD_CAP_MEAN 4.0f    /* least c of the mean test (on T = t²/n·s²) */
#define MCS_DENOISE_GUARD_CAP_Z    2.576   /* z of c(n) = exp(z·√(4/(n−1))): 99.5 % */
#define MCS_DENOISE_GUARD_CAP_VAR  4.0f    /* c of the Bonett test (on z²·se²) */
#define MCS_DENOISE_NO_CAP         FLT_MAX /* cap plane value without the guard */

#define MCS_DENOISE_MAX_TESTS    MCS_VARIANT_MAX_LAMBDAS           /* transforms a pass tests */
#define MCS_DENOISE_MAX_FEATURES 6                                 /* albedo RGB + normal XYZ */
#define MCS_DENOISE_MAX_ACCUM    (3 * (MCS_DENOISE_MAX_TESTS + 1)) /* scalar planes one pass sums */
#define MCS_DENOISE_MAX_PASSES   4                                 /* U, L, discriminator, mean */

/** Per-pixel flag bits (struct mcs_denoise_packed.flags; unpadded, one byte per pixel). */
enum mcs_denoise_flag {
    MCS_DENOISE_FLAG_NONFINITE = 1u << 0, /* a statistic was non-finite or out of range: the
                                             pixel is written as 0, counted, no neighbour */
    MCS_DENOISE_FLAG_NO_MEAN = 1u << 1,   /* n < MIN_N_MEAN: no mean neighbour, keeps its mean */
    MCS_DENOISE_FLAG_NO_VAR = 1u << 2,    /* n < MIN_N_VAR: no variance neighbour, keeps its s² */
    MCS_DENOISE_FLAG_FALLBACK = 1u << 3,  /* a statistic of a test is not representable in the
                                             packed float32 range but the noisy mean is: the
                                             pixel keeps its noisy mean (and noisy s²), no
                                             neighbour, counted in `fallback` */
};

/**
 * Plane roles. A role is one scalar plane (1) or an RGB triple of consecutive planes (3), once
 * per frame or once per test k (k indexes the variant's Λ in its order, struct
 * mcs_denoise_plan.lambda). struct mcs_denoise_plan.plane[role][k] is the first plane index,
 * or -1 when the variant does not need it. Input roles are written by pack:
 */
enum mcs_denoise_role {
    /* once per frame */
    MCS_DENOISE_P_FACTOR_MEAN = 0, /* 1: mean-pass weight factor a_i; pair factor min(a_i, a_j):
                                      1 (uniform) or n_i/n_max (adaptive); 0 = no neighbour */
    MCS_DENOISE_P_FACTOR_VAR, /* 1: variance-pass factor b_i: 1 or (n_i−1)/(n_max−1); 0 = no */
    MCS_DENOISE_P_TN,         /* 1: t²/n of the mean test (t of §5.2, or Moon's t_{n−1}) */
    MCS_DENOISE_P_FEAT,       /* nfeat: G-buffer features pre-divided by √2·σ, so the range
                                 exponent is −Σ_f (F_f,i − F_f,j)²: albedo RGB, normal XYZ */
    MCS_DENOISE_P_MU,         /* 3: untransformed mean μ/s (what the mean pass averages) */
    MCS_DENOISE_P_VAR1,       /* 3: untransformed s²/s² (for denoised_variance); aliases
                                 P_VAR of the λ = 1 test when λ = 1 ∈ Λ */
    /* once per test k */
    MCS_DENOISE_P_JB,    /* 1: Σ_RGB Jarque-Bera of transform λ_k (0 at zero variance) */
    MCS_DENOISE_P_LNS2,  /* 3: Bonett ln(c·s²) (pass U), or MCS_DENOISE_LNS2_ZERO */
    MCS_DENOISE_P_LNS2L, /* 3: ln(c·s²_LEV) (pass L), or MCS_DENOISE_LNS2_ZERO */
    MCS_DENOISE_P_Q,     /* 3: z²·se² (ratio form; shared by passes U and L) */
    MCS_DENOISE_P_VAR,   /* 3: s² (what pass U averages) */
    MCS_DENOISE_P_VARL,  /* 3: s²_LEV = max(s² − 4·MAD·(|σx|+|σy|), 0) (pass L) */
    MCS_DENOISE_P_MVAL,  /* 3: the mean the mean test compares: μ^(λ), or StatMC's
                            Johnson-corrected μ_J */
    MCS_DENOISE_P_S2T,   /* 3: the noisy σ² of the mean test: s² (M, MC, StatMC, Moon)
                            or s²_LEV (MCL family) */
    MCS_DENOISE_P_DCAP,  /* 3: guard cap of the mean test, max(c(n)·t²/n·s², 4th largest of
                            its 3×3 window) (guard on; s² uncorrected); aliases P_NOCAP
                            without the guard */
    MCS_DENOISE_P_QCAP,  /* 3: guard cap of the Bonett test, GUARD_CAP_VAR·z²·se² (guard on);
                            aliases P_NOCAP without the guard */
    MCS_DENOISE_P_NOCAP, /* 3, once per frame: MCS_DENOISE_NO_CAP everywhere (guard off) */
    /* work roles, written by the passes */
    MCS_DENOISE_P_VARD,  /* 3 per test: varD^(λ), pass U (cascade without LEV) */
    MCS_DENOISE_P_VARD1, /* 3: varD of λ = 1 (adaptive sampling, denoised_variance);
                            aliases P_VARD of the λ = 1 test when that exists */
    MCS_DENOISE_P_VARCD, /* 3 per test: varCD^(λ), pass L */
    MCS_DENOISE_P_DISC,  /* 3 per test: T = t²/n · σ², σ² = max(S2T, varD|varCD) when
                            cascaded (with the guard, the cascade's part at most C/2), else
                            S2T */
    MCS_DENOISE_P_OUT,   /* 3: the denoised image μ̃/s */
    MCS_DENOISE_ROLE_COUNT
};

/** Geometry shared by every plane of a packed frame. */
struct mcs_denoise_geom {
    uint32_t width, height; /* image pixels */
    uint32_t pad;           /* rows above and below; columns right of the image (≥ radius) */
    uint32_t xoff;          /* columns left of the image: pad rounded up to MCS_DENOISE_VEC */
    uint32_t pitch;         /* floats per padded row: ≥ xoff + round_up(width, VEC) + pad */
    uint32_t rows;          /* padded rows: height + 2·pad */
    size_t plane_stride;    /* floats per plane: pitch·rows, a multiple of MCS_DENOISE_VEC */
};

/** Index of image pixel (x, y) inside a plane; x, y may go pad (xoff left) beyond the image. */
static inline ptrdiff_t mcs_denoise_index(const struct mcs_denoise_geom *g, int32_t x, int32_t y)
{
    return ((ptrdiff_t)y + g->pad) * g->pitch + x + g->xoff;
}

/** The four kinds of pass of the pipeline. */
enum mcs_denoise_pass_kind {
    MCS_DENOISE_PASS_VAR_U = 0, /* variance denoising, uncorrected s² (§4.4 pass U) */
    MCS_DENOISE_PASS_VAR_L,     /* variance denoising, LEV-corrected s² (§4.4 pass L) */
    MCS_DENOISE_PASS_DISC,      /* per pixel: discriminator planes P_DISC */
    MCS_DENOISE_PASS_MEAN,      /* mean denoising (§5.4, §6): P_OUT */
};

/** How a filter pass combines its per-transform tests into one accept/reject per pair. */
enum mcs_denoise_select {
    MCS_DENOISE_SELECT_ALL = 0, /* every test must accept (most discriminative, §5.3 mode 2) */
    MCS_DENOISE_SELECT_JB,      /* only test k* = first argmin_k (JB_k,i + JB_k,j) (§4.2, §5.3) */
};

/** Which sample-count factor a pair gets. */
enum mcs_denoise_factor_mode {
    MCS_DENOISE_FACTOR_MIN = 0,  /* min(a_i, a_j): means (§5.4) */
    MCS_DENOISE_FACTOR_NEIGHBOUR /* b_i: variances (§4.4); the centre's validity by flags */
};

/**
 * One pass. A filter pass computes, for every centre j and every window offset o (dy from −r
 * to r, dx from −r to r, dx² + dy² ≤ r², in that order; i = j + dy·pitch + dx):
 *
 *   g  = 0; for f in 0..nfeat−1: { d = F_f[i] − F_f[j]; g = g + d·d }
 *   w  = exp(es_o − g),  es_o = (float)(−(dx² + dy²)/(2σ_s²)); 0 when es_o − g < EXP_FLOOR
 *   test k, channel c:  ok_kc = (V_kc[i] − V_kc[j])² ≤ nb·min(T_kc[i], C_kc[j]) + T_kc[j]
 *                       (min(a, b) computed as a < b ? a : b; C is the guard's cap plane,
 *                       MCS_DENOISE_NO_CAP without the guard, so the limit is nb·T_i + T_j)
 *   ok = AND over c of ok_kc, then AND over k (SELECT_ALL) or of k* only (SELECT_JB)
 *   f  = min(A[i], A[j]) (FACTOR_MIN) or A[i] (FACTOR_NEIGHBOUR)
 *   w' = ok ? w·f : 0;   W += w';   S_q += w'·X_q[i] for every accumulated plane q
 *
 * and writes Y_q[j] = S_q/W, or Y_q[j] = X_q[j] when the centre carries any of
 * `centre_flags` (then the centre returns its own noisy value, §9). The centre offset gives
 * Δ = 0, g = 0, es = 0 and so w = 1 and ok = 1 (the tests are reflexive): the centre is in
 * with base weight 1 (× its own factor) without a special case.
 * The discriminator pass writes, per pixel, T_kc = vden_k >= 0 ? max(TN·S2T_kc,
 * min(TN·VDEN_kc, C_kc/2)) : TN·S2T_kc into P_DISC (C: the mean test's cap plane cap[k], so
 * the guard bounds what the cascade adds at half the two-sample cap, the one-sample bound of
 * the centre's own interval, lib/DENOISE.md "Guard"; without it C = NO_CAP and
 * T = TN·max(S2T, VDEN)).
 */
struct mcs_denoise_pass {
    enum mcs_denoise_pass_kind kind;
    uint32_t ntests;                       /* K */
    int32_t value[MCS_DENOISE_MAX_TESTS];  /* V_k: R plane (G, B follow) */
    int32_t thresh[MCS_DENOISE_MAX_TESTS]; /* T_k: R plane */
    int32_t cap[MCS_DENOISE_MAX_TESTS];    /* C_k: R plane (guard cap, or the NO_CAP plane);
                                              the discriminator pass: the mean test's */
    int32_t jb[MCS_DENOISE_MAX_TESTS];     /* JB_k plane (SELECT_JB only), else -1 */
    enum mcs_denoise_select select;
    float nb;       /* 1: Welch/Bonett (symmetric); 0: Moon (centre) */
    int32_t factor; /* plane A */
    enum mcs_denoise_factor_mode factor_mode;
    uint8_t centre_flags;                     /* enum mcs_denoise_flag bits */
    uint32_t naccum;                          /* scalar planes summed */
    int32_t accum_src[MCS_DENOISE_MAX_ACCUM]; /* X_q */
    int32_t accum_dst[MCS_DENOISE_MAX_ACCUM]; /* Y_q (work planes) */
    /* discriminator pass only */
    int32_t tn;                          /* plane TN */
    int32_t s2t[MCS_DENOISE_MAX_TESTS];  /* R plane of S2T_k */
    int32_t vden[MCS_DENOISE_MAX_TESTS]; /* R plane of VARD_k/VARCD_k, or -1 (no cascade) */
    int32_t disc[MCS_DENOISE_MAX_TESTS]; /* R plane of DISC_k (output) */
};

/** Options beyond the variant. */
struct mcs_denoise_opts {
    bool variance_out; /* run pass U for the untransformed denoised variance (result EXR) even
                          when the variant would not; otherwise such variants report the noisy
                          s² as their "denoised" variance. Layouts without the untransformed M2
                          (statmc's, mt1's, mt2's own) have neither: the variance is 0 */
    bool guard_off;    /* true: no guard (every cap is MCS_DENOISE_NO_CAP), the method without
                          it bit for bit; false (the default, also with opts NULL): guarded */
    bool budget_only;  /* pack only for mcs_denoise_plan_variance_only (the budget's pass U):
                          only the input planes pass U reads are stored (features, its factor,
                          each test's lnS2, z²·se², cap and JB, the untransformed s²), and the
                          mean test's 3×3 cap floor is skipped; the other input planes are left
                          unwritten. Every plane pass U reads, and the flags, are the same bits
                          as without it. Not for running the whole plan */
};

/**
 * The pipeline of one variant on one layout: which transforms are tested, which planes are
 * packed, which passes run in which order (each reading planes written before it).
 *
 *   variant           passes
 *   noisy             (none: the noisy image is copied)
 *   moon              MEAN(Λ={1}, nb=0, TN = t²_{0.999,n−1}/n)            [DISC: S2T = s²]
 *   statmc            DISC, MEAN(Λ={0.5}, MVAL = Johnson μ_J, S2T = s²); with the guard
 *                     and λ = 1 with M2 in the layout, Λ={0.5, 1} (plan_guard_identity)
 *   m, asm+m          [U for asm+m or variance_out], DISC(S2T = s²), MEAN(ALL)
 *   mc, asm+mc        U (all λ + λ=1), DISC(max(s², varD)), MEAN(ALL)
 *   mcl, mtK          [U for λ=1 if asm or variance_out], L (all λ), DISC(max(s²_LEV, varCD)),
 *   asm/asn+mcl       MEAN(ALL)
 *   mtK-jb            as mtK with MEAN(SELECT_JB)
 *
 * Variance passes always choose the tested transform by JB (SELECT_JB; trivially k = 0 when
 * K = 1) and use FACTOR_NEIGHBOUR; the mean pass uses FACTOR_MIN. Adaptive variants (asm+*,
 * asn+*) get sample-count factors from n; otherwise the factors are 1 (so with uniform n the
 * adaptive variants compute exactly the arithmetic of their twins).
 */
struct mcs_denoise_plan {
    enum mcs_variant variant;
    const struct mcs_variant_info *info;
    uint32_t ntests;                           /* K = |Λ| (0 for noisy) */
    double lambda[MCS_DENOISE_MAX_TESTS];      /* λ_k in Λ's order */
    uint32_t transform[MCS_DENOISE_MAX_TESTS]; /* layout transform index of λ_k */
    int32_t test_identity;                     /* k with λ_k = 1, or -1 */
    bool pass_u, pass_l;                       /* which variance passes run */
    bool adaptive;                             /* sample-count factors from n */
    bool var_denoised;                         /* P_VARD1 holds a denoised variance */
    bool guard;                                /* the guard's caps are packed and computed */
    uint32_t halo;                             /* px of packed input a tile reads beyond it:
                                                  r, or 2r when a variance pass feeds the mean */
    uint32_t radius;                           /* window radius r of the filter passes:
                                                  MCS_DENOISE_RADIUS, or the budget's
                                                  (mcs_denoise_packed_window) */
    uint32_t npasses;
    struct mcs_denoise_pass pass[MCS_DENOISE_MAX_PASSES];
    uint32_t margin[MCS_DENOISE_MAX_PASSES]; /* px beyond a tile that pass[p] must compute */
    uint32_t nfeat;   /* feature planes: 3 albedo + 3 normal, those the layout carries */
    uint32_t ninput;  /* input planes [0, ninput), written by pack */
    uint32_t nplanes; /* all planes; work planes are [ninput, nplanes) */
    int32_t plane[MCS_DENOISE_ROLE_COUNT][MCS_DENOISE_MAX_TESTS]; /* first plane, or -1;
                                                  per-frame roles use k = 0; aliases share */
};

/** A frame packed for one plan. */
struct mcs_denoise_packed {
    struct mcs_denoise_plan plan;
    struct mcs_denoise_geom geom;
    double scale;             /* frame scale s: outputs are multiplied back by s (s²) */
    float *data;              /* nplanes·plane_stride floats, 64-byte aligned (owned) */
    uint8_t *flags;           /* [width·height] enum mcs_denoise_flag (owned) */
    float *es;                /* [noffsets] spatial exponents es_o (owned) */
    int32_t *off_dx, *off_dy; /* [noffsets] window offsets in loop order (owned) */
    uint32_t noffsets;        /* 1257 for r = 20 */
    uint64_t nonfinite;       /* pixels flagged MCS_DENOISE_FLAG_NONFINITE */
    uint64_t unfiltered;      /* pixels flagged NO_MEAN (and not NONFINITE) */
    uint64_t fallback;        /* pixels flagged FALLBACK (and not NONFINITE) */
};

/** Plane p of a packed frame (p < nplanes). */
static inline float *mcs_denoise_plane(const struct mcs_denoise_packed *pk, int32_t p)
{
    return pk->data + (size_t)p * pk->geom.plane_stride;
}

/**
 * Build the pipeline of variant v for statistics of layout `layout`.
 * MCS_ERR_LAYOUT when the layout cannot serve v (mcs_layout_serves); MCS_ERR_INVALID_ARGUMENT
 * for an invalid variant or NULL pointer. opts may be NULL (all false).
 */
mcs_result mcs_denoise_plan_init(enum mcs_variant v, const struct mcs_layout *layout,
                                 const struct mcs_denoise_opts *opts, struct mcs_denoise_plan *out);

/**
 * Cut plan p down to the variance passes an adaptive budget needs (ALGORITHM.md §7.2): pass U
 * alone, for the λ = 1 denoised variance of P_VARD1, with margin 0 (no later pass reads it
 * beyond a tile). Call it on a packed frame's plan after mcs_denoise_pack: the planes stay
 * those of the whole pipeline, because pack's flags depend on every plane it packs, so pass U
 * computes exactly the bits it computes in the full pipeline. MCS_ERR_UNSUPPORTED when the
 * variant's adaptive rule uses no denoised variance (a non-adaptive variant, or ASN's noisy
 * rule); MCS_ERR_LAYOUT when the layout lacks the untransformed M2 (plan.var_denoised false);
 * MCS_ERR_INVALID_ARGUMENT for NULL. On error p is unchanged.
 */
mcs_result mcs_denoise_plan_variance_only(struct mcs_denoise_plan *p);

/* Smallest window radius the budget's variance pass takes (mcs_denoise_packed_window). */
#define MCS_DENOISE_BUDGET_RADIUS_MIN 1

/**
 * Cut the window of packed frame pk, whose plan mcs_denoise_plan_variance_only has cut to
 * the budget's pass U, to radius r (MCS_DENOISE_BUDGET_RADIUS_MIN ≤ r ≤ MCS_DENOISE_RADIUS):
 * the offsets with dx² + dy² ≤ r², in the same order and with the same spatial exponents (σ_s
 * stays MCS_DENOISE_SIGMA_SPATIAL), and the plan's radius and halo r. The budget needs only a
 * smoothed per-pixel σ, so a smaller window than the image's serves it at a fraction of the
 * pairs (tests/bench/RESULTS.md "Service"); r = MCS_DENOISE_RADIUS changes nothing. The planes
 * are untouched. MCS_ERR_INVALID_ARGUMENT for NULL, r out of range or a plan with any pass
 * but pass U (the image's passes keep the full window); on error pk is unchanged.
 */
mcs_result mcs_denoise_packed_window(struct mcs_denoise_packed *pk, uint32_t r);

/**
 * Whether passes q and q + 1 of plan p may run as one sweep over the window (passes U and L:
 * ALGORITHM.md §4.4 gives them the same range weight, the same JB choice, the same thresholds,
 * caps and factor; only the tested values and the sums differ). True when both are filter
 * passes with equal margins and equal tests, selection, thresholds, caps, JB planes, nb,
 * factor, factor mode and centre flags, and pass q + 1 reads no plane pass q writes and
 * writes none pass q reads or writes. A fused sweep adds to each pass's sums exactly the
 * terms that pass alone would add, in the same order, so it gives the same bits as the two
 * passes one after the other. False for NULL or q + 1 ≥ npasses.
 */
bool mcs_denoise_plan_fusable(const struct mcs_denoise_plan *p, uint32_t q);

/**
 * Pack frame f for variant v: allocate *out (mcs_denoise_packed_fini is then mandatory; on
 * failure nothing stays allocated and *out is zeroed), compute the per-pixel terms in double,
 * divide by f->scale (already applied to the frame's planes), round to float32, flag and zero
 * non-finite or out-of-range pixels, replicate borders into the padding, and fill the window
 * tables. Work planes are allocated, not initialised. Deterministic; OpenMP-parallel.
 * MCS_ERR_LAYOUT, MCS_ERR_INVALID_ARGUMENT (bad scale, size 0), MCS_ERR_TOO_BIG (size
 * overflow), MCS_ERR_OUT_OF_MEMORY.
 */
mcs_result mcs_denoise_pack(const struct mcs_frame *f, enum mcs_variant v,
                            const struct mcs_denoise_opts *opts, struct mcs_denoise_packed *out);

/** Free a packed frame and zero it. Safe on a zeroed struct and twice. */
void mcs_denoise_packed_fini(struct mcs_denoise_packed *pk);

/**
 * Replicate image pixels into the padding of plane p for the cells whose clamp-to-edge source
 * lies in the image rectangle [x0, x1) × [y0, y1) (inclusive of the frame's border rows/columns
 * it touches). Pack calls it for whole input planes; passes call it for the work planes they
 * wrote, so later passes read the borders they need.
 */
void mcs_denoise_pad_fill(const struct mcs_denoise_packed *pk, int32_t p, uint32_t x0, uint32_t y0,
                          uint32_t x1, uint32_t y1);

#endif
