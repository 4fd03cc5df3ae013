/*
 * mcs_stats: per-pixel online statistics of Monte Carlo samples (ALGORITHM.md §2, §12.1).
 *
 * A struct mcs_stats holds the accumulators of a width × height rectangle of pixels for one
 * layout: a uint64 count per pixel and, per pixel, one record of layout.nplanes doubles in the
 * plane order of mcs_layout.h (array of structures: one sample touches one record).
 *
 * Three operations, each exact in double up to rounding:
 *   add       one sample (Meng's sequential update for μ, M2, M3, M4; exact co-moments Cx, Cy
 *             against the known position mean ½ via S_u, S_v; online M1; G-buffer means);
 *   merge     two partial accumulators of disjoint sample sets (Chan/Pébay pairwise formulas;
 *             co-moments exactly; M1 by the approximation documented in mcs_stats.c), so tiles
 *             from different workers combine into the numbers of one stream;
 *   finalize  s², central moments, covariances, MAD, skewness, kurtosis, Jarque-Bera, Bonett
 *             lnS2 and se², LEV-corrected s², variance of the mean (§2.5, §4) — the one finalize
 *             of the project; the denoiser only scales and packs its results.
 *
 * Sample sanitisation (§12.1): a sample with any non-finite radiance component counts as a
 * sample of value 0 (all three channels); otherwise negative components are clamped to 0. Each
 * case is counted per sample in `rejected`. Positions outside [0,1) and non-finite features
 * are the caller's bug; they are clamped (positions) or zeroed (features), never propagated.
 *
 * Box-Cox is the unshifted x^λ/λ (λ = 1: identity; λ = 0.5 via sqrt; λ = 0.25 via
 * sqrt(sqrt)), so zero samples map to 0 and a radiance scale s scales transform λ by s^λ.
 *
 * Grey mode (mcs_stats_grey_begin; statistics for a layout of a grey scene, mcs_layout.h): a
 * pixel accumulates channel 0 only while every sample of it has R == G == B bit for bit (after
 * sanitisation, which is all the statistics see). The first sample that breaks it makes the
 * pixel fall back: its channel-0 planes are copied into channels 1 and 2 (exact: every earlier
 * sample was grey, so the three channels would have had the same bits) and it accumulates all
 * three from then on. Nothing is lost either way. A grey pixel's G and B planes hold zeros;
 * mcs_stats_moments, merge and mcs_stats_records_full read it as the RGB record it stands for.
 * The state is one byte per pixel, so threads that own distinct pixels never share a word.
 *
 * The tile checks and merges (mcs_stats_validate, mcs_stats_merge and the checked merges) run
 * an AVX2 loop where mcs_cpu_avx2() says so and a scalar one elsewhere, with the same bits
 * (mcs_cpu.h: $MCSTAT_NO_AVX2 or mcs_cpu_force_baseline select the scalar one).
 *
 * Thread-safety: functions on distinct structs may run concurrently; one struct is never shared
 * between threads without external synchronisation (workers accumulate private tiles).
 */
#ifndef MCS_STATS_H
#define MCS_STATS_H

#include <math.h>
#include <stdint.h>

#include "mcs_layout.h"
#include "mcs_result.h"

/**
 * x^λ for x ≥ 0 exactly as the statistics compute it (§12.1): λ = 1 is the identity, 0.5 is
 * sqrt(x), 0.25 is sqrt(sqrt(x)), other λ use pow. Frame scales s^λ use it too, so that scaled
 * values divide by the same power the transform applied.
 */
static inline double mcs_pow_lambda(double x, double lambda)
{
    if (lambda == 1.0)
        return x;
    if (lambda == 0.5)
        return sqrt(x);
    if (lambda == 0.25)
        return sqrt(sqrt(x));
    return pow(x, lambda);
}

/** Why a sample was altered before entering the statistics. */
enum mcs_reject {
    MCS_REJECT_NONFINITE = 0, /* a NaN or Inf component: the whole sample entered as 0 */
    MCS_REJECT_NEGATIVE,      /* a negative component (finite): clamped to 0 */
    MCS_REJECT_COUNT
};

/**
 * Largest transformed value x^λ/λ that enters the statistics; larger (finite) ones are clamped
 * to it, so d⁴·n stays inside double's range and no Inf − Inf can make a NaN. Real radiance
 * (fireflies ≈ 1e12, λ ≤ 3) is far below it.
 */
#define MCS_STATS_VALUE_MAX 1e60

/** The variance-test critical value z of ALGORITHM.md §4.3 (the authors' literal, §12.1). */
#define MCS_BONETT_Z 2.80703

/** One camera sample as the integrator hands it over. */
struct mcs_sample {
    double rgb[MCS_CHANNELS]; /* radiance, Film scale already applied */
    double u, v;              /* position inside the pixel, [0, 1) */
    float albedo[3];          /* first-hit albedo (0 on a miss); read if the layout has it */
    float normal[3];          /* first-hit shading normal (0 on a miss) */
    float depth;              /* first-hit distance (0 on a miss) */
};

struct mcs_stats {
    struct mcs_layout layout;             /* a copy, finished */
    uint32_t width, height;               /* pixels */
    uint64_t *count;                      /* [width·height] samples per pixel (owned) */
    double *acc;                          /* [width·height·layout.nplanes] records (owned) */
    uint64_t rejected[MCS_REJECT_COUNT];  /* samples altered, per reason */
    uint8_t *grey;                        /* grey mode: [width·height] 1 while the pixel is grey,
                                             0 once it fell back; NULL outside grey mode (owned) */
};

/**
 * Allocate zeroed accumulators for width × height pixels (each ≥ 1) with a finished layout.
 * On failure nothing is allocated and *st is zeroed; on success mcs_stats_fini is mandatory.
 * MCS_ERR_TOO_BIG when the size would overflow size_t; MCS_ERR_OUT_OF_MEMORY.
 */
mcs_result mcs_stats_init(struct mcs_stats *st, const struct mcs_layout *layout, uint32_t width,
                          uint32_t height);

/**
 * mcs_stats_init with model's layout, and grey mode when model is in it: the accumulators of a
 * part of the rectangle model covers (a thread's sub-tile), merged into model later.
 */
mcs_result mcs_stats_init_like(struct mcs_stats *st, const struct mcs_stats *model, uint32_t width,
                               uint32_t height);

/**
 * Start grey mode (see above) on accumulators that hold no sample yet: every pixel is grey.
 * MCS_ERR_INVALID_ARGUMENT when a pixel has samples; MCS_ERR_OUT_OF_MEMORY. Idempotent on
 * empty accumulators. mcs_stats_clear keeps the mode (every pixel grey again).
 */
mcs_result mcs_stats_grey_begin(struct mcs_stats *st);

/** True when st is in grey mode and pixel (x, y) has had grey samples only. */
static inline int mcs_stats_pixel_grey(const struct mcs_stats *st, uint32_t x, uint32_t y)
{
    return st->grey && st->grey[(size_t)y * st->width + x];
}

/** True when st is in grey mode and every pixel is still grey (a tile that can travel on R). */
int mcs_stats_all_grey(const struct mcs_stats *st);

/**
 * Write every record, grey pixels expanded to the RGB record they stand for, into
 * out[width·height·layout.nplanes]: the records of plain accumulators of the same samples.
 */
void mcs_stats_records_full(const struct mcs_stats *st, double *out);

/**
 * Write channel-0 records, mcs_layout_planes_on(&layout, MCS_LAYOUT_CHANNELS_R) doubles per
 * pixel (the record with every statistic's G and B planes removed), into out. Exact for grey
 * pixels only: callers check mcs_stats_all_grey first.
 */
void mcs_stats_records_grey(const struct mcs_stats *st, double *out);

/**
 * Expand in place: st->acc's first width·height·mcs_layout_planes_on(R) doubles hold channel-0
 * records (mcs_stats_records_grey's form); afterwards every record is the full RGB record with
 * G and B equal to R bit for bit. st is plain afterwards (a decoded tile).
 */
void mcs_stats_expand_grey_records(struct mcs_stats *st);

/** Free the accumulators and zero *st. Safe on a zeroed struct and twice. */
void mcs_stats_fini(struct mcs_stats *st);

/** Reset every accumulator and counter to the empty state (no allocation). */
void mcs_stats_clear(struct mcs_stats *st);

/** Record of pixel (x, y): layout.nplanes doubles. Precondition: x < width, y < height. */
static inline double *mcs_stats_record(const struct mcs_stats *st, uint32_t x, uint32_t y)
{
    return st->acc + ((size_t)y * st->width + x) * st->layout.nplanes;
}

/**
 * Add one sample to pixel (x, y), sanitised as described above. Hot path: no allocation, no
 * locking; only the planes of the layout are computed. Precondition: x < width, y < height.
 */
void mcs_stats_add(struct mcs_stats *st, uint32_t x, uint32_t y, const struct mcs_sample *s);

/**
 * Merge src (the later samples) into the rectangle of dst whose top-left pixel is (x0, y0):
 * dst ← dst ⊕ src, pixel by pixel, rejected counters added. Layouts must be equal (same λ,
 * stats and features) and src must fit inside dst; otherwise MCS_ERR_MISMATCH and dst is
 * unchanged (MCS_ERR_INVALID_ARGUMENT when src is dst). Merging is deterministic: the same operands in the same order give the same bits.
 * Grey mode: a grey pixel merged with a grey pixel stays grey; otherwise the grey side is
 * expanded first (dst's in place, src's in a copy), so the result has the bits of plain
 * accumulators. dst's mode is kept (a plain dst stays plain).
 * Everything but M1 merges exactly (up to rounding) into the numbers of one stream. M1 merges as
 * M1_A + M1_B + |δ|·sqrt(n_A·n_B/n) (δ = μ_B − μ_A): exactly the online update when n_B = 1,
 * unbiased against the stream for i.i.d. normal data, and within
 * |M1_A − SAD_A| + |M1_B − SAD_B| + (2·n_A·n_B/n + sqrt(n_A·n_B/n))·|δ| of the exact
 * SAD = Σ|x − x̄| of the union (mcs_stats.c, block_merge).
 */
mcs_result mcs_stats_merge(struct mcs_stats *dst, uint32_t x0, uint32_t y0,
                           const struct mcs_stats *src);

/**
 * Largest sample count of one pixel: counts convert to double exactly up to 2^53, and the merge
 * weights n_A/n, n_B/n are formed in double. mcs_stats_merge_checked refuses a merge beyond it.
 */
#define MCS_STATS_COUNT_MAX (UINT64_C(1) << 53)

/**
 * Bounds that accumulators of samples inside [0, MCS_STATS_VALUE_MAX] cannot leave, with room
 * for rounding: for a pixel of n samples and V = MCS_STATS_VALUE_MAX,
 *   |mean| ≤ V;  0 ≤ M2 ≤ s·n·V²;  |M3| ≤ s·n·V³;  0 ≤ M4 ≤ s·n·V⁴;  |Cx|, |Cy| ≤ s·n·V/2;
 *   0 ≤ M1 ≤ s·n·V (online terms are ≤ V each; merge cross terms add less than n·V);
 *   |S_u|, |S_v| ≤ n/2 (each term lies in [−½, ½));  |feature mean| ≤ FLT_MAX;
 *   a pixel with n = 0 has an all-zero record;
 * with s = MCS_STATS_BOUND_SLACK. n·V⁴ stays finite for every n ≤ MCS_STATS_COUNT_MAX.
 */
#define MCS_STATS_BOUND_SLACK 2.0

/**
 * Check that src could have come from mcs_stats_add and mcs_stats_merge of real samples:
 * every value finite and inside the bounds above; counts ≤ MCS_STATS_COUNT_MAX; the rejected
 * counters sum to at most the samples of src; and, when expected_count is not NULL, the count
 * of pixel (x, y) equals expected_count[y·width + x] (the lease's samples). Reads only.
 * Errors, with the first bad pixel, plane and value in err (when not NULL), pixels in row
 * order and planes in record order:
 *   MCS_ERR_NONFINITE         a NaN or an Inf
 *   MCS_ERR_TOO_BIG           a value or count beyond its bound
 *   MCS_ERR_INVALID_ARGUMENT  a value of impossible sign (M2, M4, M1 < 0), position sum
 *                             beyond n/2, a non-zero record with n = 0, a malformed struct
 *   MCS_ERR_MISMATCH          a count not the expected one, more rejected samples than samples
 *   MCS_ERR_MISSING_CONTEXT   src NULL
 */
mcs_result mcs_stats_validate(const struct mcs_stats *src, const uint32_t *expected_count,
                              char err[MCS_ERR_LEN]);

/**
 * mcs_stats_merge for untrusted partials (tiles received from the network): all or nothing.
 * Validates everything first: mcs_stats_validate(src, expected_count); layouts equal (planes
 * included) and src inside dst at (x0, y0) (MCS_ERR_MISMATCH); for every pixel dst count + src
 * count ≤ MCS_STATS_COUNT_MAX, and dst's rejected counters plus src's do not wrap
 * (MCS_ERR_TOO_BIG). On any error dst is unchanged and err says why; on success dst holds
 * exactly the bits mcs_stats_merge(dst, x0, y0, src) gives. dst itself is trusted.
 */
mcs_result mcs_stats_merge_checked(struct mcs_stats *dst, uint32_t x0, uint32_t y0,
                                   const struct mcs_stats *src, const uint32_t *expected_count,
                                   char err[MCS_ERR_LEN]);

/**
 * The second half of mcs_stats_merge_checked, for a src that already passed
 * mcs_stats_validate (the half that reads only src, so it can run outside a lock on dst):
 * layouts equal and src inside dst (MCS_ERR_MISMATCH), the per-pixel count sums and the
 * rejected counters (MCS_ERR_TOO_BIG), then the merge; all or nothing, the same bits as
 * mcs_stats_merge_checked. src must not change between its validation and this call.
 */
mcs_result mcs_stats_merge_validated(struct mcs_stats *dst, uint32_t x0, uint32_t y0,
                                     const struct mcs_stats *src, char err[MCS_ERR_LEN]);

/** Finalized statistics of one transform and one channel of one pixel (§2.5), in double. */
struct mcs_moments {
    double mean;  /* μ (transformed units) */
    double var;   /* s² = M2/(n−1); 0 when n < 2 */
    double skew;  /* g1 = m3/m2^{3/2}; 0 when M2 = 0 or not carried */
    double kurt;  /* K = m4/m2² (not excess); 3 when M2 = 0 or not carried, so JB = 0 */
    double cx;    /* Cx/(n−1); 0 when n < 2 or not carried */
    double cy;    /* Cy/(n−1) */
    double mad;   /* M1/n; 0 when n = 0 or not carried */
};

/** Quantities derived from n and mcs_moments (§2.5, §4.1, §4.3); the denoiser's inputs. */
struct mcs_derived {
    double m2, m3, m4; /* central moments M_r/n */
    double jb;         /* Jarque-Bera (n/6)(g1² + (K−3)²/4) of this channel */
    double ln_s2;      /* Bonett ln(c·s²), c = n/(n−z); -HUGE_VAL when s² = 0 or n ≤ z */
    double se2;        /* (K − (n−3)/n)/(n−1), ratio form (no c²); 0 when s² = 0 or n ≤ z */
    double var_lev;    /* max(s² − 4·MAD·(|σx| + |σy|), 0); s² when covariances not carried */
    double ln_s2_lev;  /* ln(c·s²_LEV), as ln_s2 */
    double var_mean;   /* s²/n, the variance of the pixel mean; 0 when n < 2 */
};

/**
 * Finalize transform k, channel c of pixel (x, y). Statistics the layout does not carry are
 * reported with the neutral values documented in struct mcs_moments. A grey pixel reports
 * channel 0 for every c.
 */
void mcs_stats_moments(const struct mcs_stats *st, uint32_t x, uint32_t y, uint32_t k, uint32_t c,
                       struct mcs_moments *out);

/**
 * Derived quantities from a count and finalized moments. This is the half of finalize that also
 * serves moments read back from a statistics EXR; `has_cov` says whether cx, cy, mad are real.
 */
void mcs_moments_derive(uint64_t n, const struct mcs_moments *m, int has_cov,
                        struct mcs_derived *out);

/** Mean G-buffer features of pixel (x, y): albedo[3], normal[3], depth (0 if not carried). */
void mcs_stats_features(const struct mcs_stats *st, uint32_t x, uint32_t y, float albedo[3],
                        float normal[3], float *depth);

#endif
