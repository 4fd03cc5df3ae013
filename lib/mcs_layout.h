/*
 * mcs_layout: which per-pixel statistics planes a job carries, and where each one lives.
 *
 * A layout lists transforms (Box-Cox λ; transform 0 is always the identity λ = 1, whose mean is
 * the noisy "film" image), and for each transform a set of statistics {mean, M2, M3, M4, Cx, Cy,
 * M1}, each of them three planes (R, G, B). When any transform carries Cx or Cy, the layout also
 * carries the position sums S_u = Σ(u − ½) and S_v (one plane each, shared by all transforms;
 * ALGORITHM.md §12.1). G-buffer features (albedo RGB, shading normal XYZ, depth) are optional.
 * Every layout carries the sample count n (a uint64 in accumulators, 4 bytes on the wire).
 *
 * Plane order inside one pixel record (the order of accumulator records, wire tiles and the
 * float32 byte count): S_u, S_v (if any); for each transform k, for each stat in enum order,
 * R, G, B; then albedo R, G, B; normal X, Y, Z; depth. mcs_layout_finish() computes the offsets.
 *
 * Layouts are plain values (no allocation); copy them freely.
 */
#ifndef MCS_LAYOUT_H
#define MCS_LAYOUT_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "mcs_result.h"
#include "mcs_variant.h"

#define MCS_LAYOUT_MAX_TRANSFORMS 8   /* Box-Cox transforms per layout */
#define MCS_CHANNELS 3                /* radiance channels R, G, B */
#define MCS_LAYOUT_NO_PLANE UINT32_MAX /* plane index of a statistic the layout does not carry */
#define MCS_LAYOUT_COUNT_BYTES 4       /* the count n as uint32 on the wire and in EXR */
#define MCS_LAYOUT_NAME_MAX 32         /* bytes of a layout name, NUL included */

enum mcs_stat {
    MCS_STAT_MEAN = 0, /* μ */
    MCS_STAT_M2,       /* Σ (x − μ)² */
    MCS_STAT_M3,       /* Σ (x − μ)³ */
    MCS_STAT_M4,       /* Σ (x − μ)⁴ */
    MCS_STAT_CX,       /* Σ (x − μ)(u − ½), exact co-moment */
    MCS_STAT_CY,       /* Σ (x − μ)(v − ½) */
    MCS_STAT_M1,       /* Σ |x − μ| (online approximation) */
    MCS_STAT_COUNT
};

#define MCS_STAT_BIT(s) (1u << (s))
#define MCS_STATS_MEAN_M2 (MCS_STAT_BIT(MCS_STAT_MEAN) | MCS_STAT_BIT(MCS_STAT_M2))
#define MCS_STATS_MOMENTS (MCS_STATS_MEAN_M2 | MCS_STAT_BIT(MCS_STAT_M3) | MCS_STAT_BIT(MCS_STAT_M4))
#define MCS_STATS_STATMC (MCS_STATS_MEAN_M2 | MCS_STAT_BIT(MCS_STAT_M3))
#define MCS_STATS_FULL                                                                             \
    (MCS_STATS_MOMENTS | MCS_STAT_BIT(MCS_STAT_CX) | MCS_STAT_BIT(MCS_STAT_CY) |                   \
     MCS_STAT_BIT(MCS_STAT_M1))

enum mcs_feature {
    MCS_FEATURE_ALBEDO = 1u << 0, /* mean first-hit albedo, 3 planes */
    MCS_FEATURE_NORMAL = 1u << 1, /* mean first-hit shading normal, 3 planes */
    MCS_FEATURE_DEPTH = 1u << 2,  /* mean first-hit distance, 1 plane */
};
#define MCS_FEATURES_DEFAULT (MCS_FEATURE_ALBEDO | MCS_FEATURE_NORMAL)

struct mcs_layout {
    /* What the layout carries (set these, then call mcs_layout_finish) */
    uint32_t ntransforms;                        /* 1..MCS_LAYOUT_MAX_TRANSFORMS */
    double lambda[MCS_LAYOUT_MAX_TRANSFORMS];    /* λ_k > 0; lambda[0] == 1 (identity) */
    uint32_t stats[MCS_LAYOUT_MAX_TRANSFORMS];   /* MCS_STAT_BIT mask per transform */
    uint32_t features;                           /* enum mcs_feature mask */
    char name[MCS_LAYOUT_NAME_MAX];              /* variant name it was built for, or "custom" */

    /* Derived by mcs_layout_finish() */
    uint32_t nplanes;                                   /* scalar planes per pixel, n excluded */
    uint32_t plane[MCS_LAYOUT_MAX_TRANSFORMS][MCS_STAT_COUNT]; /* R plane of stat; G, B follow */
    uint32_t plane_su, plane_sv;                        /* position sums, or NO_PLANE */
    uint32_t plane_albedo, plane_normal, plane_depth;   /* first plane, or NO_PLANE */
};

/** Short name of a statistic as in EXR channel names: mean var skew kurt cx cy mad. */
const char *mcs_stat_exr_name(enum mcs_stat s);

/**
 * Validate a layout filled in by hand and compute its plane offsets.
 * Rules: 1 ≤ ntransforms ≤ MCS_LAYOUT_MAX_TRANSFORMS; lambda[0] == 1; λ finite, > 0 and
 * distinct; transform 0 carries the mean; any statistic of a transform requires its mean;
 * M3 requires M2, M4 requires M3 (the update order uses the lower moments).
 * Returns MCS_ERR_LAYOUT (with the reason in err, if err is not NULL) when a rule is broken.
 */
mcs_result mcs_layout_finish(struct mcs_layout *l, char err[MCS_ERR_LEN]);

/**
 * The layout that variant v needs (ALGORITHM.md §8.2), with the given G-buffer features
 * (MCS_FEATURES_DEFAULT for every denoising variant; the noisy variant ignores features).
 * Transform 0 is λ = 1; the other λ of the variant's Λ follow in Λ's order.
 */
mcs_result mcs_layout_for_variant(enum mcs_variant v, uint32_t features, struct mcs_layout *out);

/** Layout by variant name (case-insensitive). MCS_ERR_INVALID_ARGUMENT for an unknown name. */
mcs_result mcs_layout_from_name(const char *name, struct mcs_layout *out);

/** Index of the transform with this λ, or -1 when the layout has none. */
int mcs_layout_find_lambda(const struct mcs_layout *l, double lambda);

/**
 * True when a and b carry exactly the same planes in the same order (same transforms, λ, stats
 * and features; names may differ): accumulators and frames of the two can be combined.
 */
bool mcs_layout_equal(const struct mcs_layout *a, const struct mcs_layout *b);

/** True when every plane of `inner` exists in `outer` (same λ, superset of stats and features). */
bool mcs_layout_contains(const struct mcs_layout *outer, const struct mcs_layout *inner);

/** True when a statistics set with layout l can be denoised with variant v. */
bool mcs_layout_serves(const struct mcs_layout *l, enum mcs_variant v);

/** Bit mask (1u << enum mcs_variant) of every variant l can serve. */
uint32_t mcs_layout_served_variants(const struct mcs_layout *l);

/** True when the layout carries Cx or Cy for any transform (and so S_u, S_v). */
bool mcs_layout_has_covariance(const struct mcs_layout *l);

/** Bytes per pixel with float32 planes plus the 4-byte count (wire and EXR size). */
size_t mcs_layout_bytes_f32(const struct mcs_layout *l);

/** Write "1,0.25"-style λ list (shortest round-trip form) into buf; returns MCS_ERR_TOO_BIG. */
mcs_result mcs_layout_lambdas_string(const struct mcs_layout *l, char *buf, size_t size);

#endif
