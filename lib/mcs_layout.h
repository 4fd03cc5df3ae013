/*
 * mcs_layout: which per-pixel statistics planes a job carries, and where each one lives.
 *
 * A layout lists transforms (Box-Cox λ; transform 0 is always the identity λ = 1, whose mean is
 * the noisy "film" image), and for each transform a set of statistics {mean, M2, M3, M4, Cx, Cy,
 * M1}, each of them three planes (R, G, B). When any transform carries Cx or Cy, the layout also
 * carries the position sums S_u = Σ(u − ½) and S_v (one plane each, shared by all transforms;
 * ALGORITHM.md §12.1). G-buffer features (albedo RGB, shading normal XYZ, depth) are optional.
 * Every layout carries the sample count n: a uint64 in accumulators, a uint32 in the statistics
 * EXR and in tile results on the wire (a tile result holds the samples of one lease, whose
 * per-pixel counts are uint32; the merge checks the uint64 sum).
 *
 * Plane order inside one pixel record (the order of accumulator records, of tile results on the
 * wire and of the byte counts below): S_u, S_v (if any); for each transform k, for each stat in
 * enum order, R, G, B; then albedo R, G, B; normal X, Y, Z; depth. mcs_layout_finish() computes
 * the offsets.
 *
 * Two element types, two sizes: float32 planes are the statistics EXR's and the kernels' size
 * (mcs_layout_bytes_f32); double planes are the accumulators', and what a tile result carries on
 * the wire, because the merge is exact only in double (mcs_layout_bytes_f64).
 *
 * The wire describes a layout with struct mcs_layout_wire (mcs_layout_encode/decode): fixed-size
 * integers and doubles only, which the protocol codec serialises field by field.
 *
 * Radiance channels: records always hold R, G and B planes. A layout whose `channels` is
 * MCS_LAYOUT_CHANNELS_R belongs to a grey scene (every material, texture and light R = G = B):
 * statistics made for it may accumulate channel 0 only while the samples stay grey (mcs_stats.h,
 * grey mode), and a tile result whose pixels are all grey travels with channel-0 planes only
 * (mcs_layout_planes_on). Frames, kernels and files stay RGB.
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
#define MCS_LAYOUT_COUNT_BYTES 4       /* the count n as uint32 in the statistics EXR */
#define MCS_LAYOUT_WIRE_COUNT_BYTES 4  /* the count n as uint32 in a tile result on the wire */
#define MCS_LAYOUT_NAME_MAX 32         /* bytes of a layout name, NUL included */
#define MCS_LAYOUT_CHANNELS_RGB 0x7u   /* channel mask bit c = radiance channel c (R, G, B) */
#define MCS_LAYOUT_CHANNELS_R   0x1u   /* a grey scene's mask: channel 0 stands for all three */

/*
 * Statistic numbers are bit positions of the per-transform masks on the wire and fix the plane
 * order: append-only, never renumbered. (Feature bits below likewise.)
 */
enum mcs_stat {
    MCS_STAT_MEAN = 0, /* μ */
    MCS_STAT_M2 = 1,   /* Σ (x − μ)² */
    MCS_STAT_M3 = 2,   /* Σ (x − μ)³ */
    MCS_STAT_M4 = 3,   /* Σ (x − μ)⁴ */
    MCS_STAT_CX = 4,   /* Σ (x − μ)(u − ½), exact co-moment */
    MCS_STAT_CY = 5,   /* Σ (x − μ)(v − ½) */
    MCS_STAT_M1 = 6,   /* Σ |x − μ| (online approximation) */
    MCS_STAT_COUNT = 7 /* not a statistic: one past the last number */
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
    uint32_t channels; /* MCS_LAYOUT_CHANNELS_RGB or _R (grey scene); finish reads 0 as RGB */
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
 * M3 requires M2, M4 requires M3 (the update order uses the lower moments); channels is RGB or
 * R (0 becomes RGB, so layouts zeroed and filled in by hand are RGB).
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
 * and features; names and channel masks may differ: records are RGB either way): accumulators
 * and frames of the two can be combined.
 */
bool mcs_layout_equal(const struct mcs_layout *a, const struct mcs_layout *b);

/** True when every plane of `inner` exists in `outer` (same λ, superset of stats and features). */
bool mcs_layout_contains(const struct mcs_layout *outer, const struct mcs_layout *inner);

/**
 * True when a statistics set with layout l can be denoised with variant v: l carries every
 * statistic of v's layout. G-buffer features are not required; the filter uses those l has.
 */
bool mcs_layout_serves(const struct mcs_layout *l, enum mcs_variant v);

/** Bit mask (1u << enum mcs_variant) of every variant l can serve. */
uint32_t mcs_layout_served_variants(const struct mcs_layout *l);

/** True when the layout carries Cx or Cy for any transform (and so S_u, S_v). */
bool mcs_layout_has_covariance(const struct mcs_layout *l);

/** Bytes per pixel with float32 planes plus the 4-byte count (statistics EXR and kernel size). */
size_t mcs_layout_bytes_f32(const struct mcs_layout *l);

/**
 * Bytes per pixel of an accumulator record on the wire: nplanes doubles plus the uint32 count
 * (MCS_LAYOUT_WIRE_COUNT_BYTES). The record in memory keeps its count as uint64.
 */
size_t mcs_layout_bytes_f64(const struct mcs_layout *l);

/**
 * Planes per pixel when the per-transform statistics carry the channels of mask `channels`
 * (RGB: nplanes; R: one plane per statistic instead of three; position sums and G-buffer planes
 * unchanged). The plane order is nplanes' with the G and B planes of every statistic removed.
 */
uint32_t mcs_layout_planes_on(const struct mcs_layout *l, uint32_t channels);

/**
 * A layout as the wire carries it: only what mcs_layout_finish needs, in fixed-size fields.
 * Entries of lambda[] and stats[] at and beyond ntransforms are 0 (one layout, one encoding, so
 * frames compare byte for byte). `channels` is the layout's channel mask. The layout's name
 * is not carried.
 */
struct mcs_layout_wire {
    uint32_t ntransforms;                      /* 1..MCS_LAYOUT_MAX_TRANSFORMS */
    double lambda[MCS_LAYOUT_MAX_TRANSFORMS];  /* λ_k, IEEE-754 binary64 */
    uint32_t stats[MCS_LAYOUT_MAX_TRANSFORMS]; /* MCS_STAT_BIT mask per transform */
    uint32_t features;                         /* enum mcs_feature mask */
    uint32_t channels;                         /* MCS_LAYOUT_CHANNELS_RGB or _R */
};

/** Fill *w from a finished layout (unused entries zeroed). */
void mcs_layout_encode(const struct mcs_layout *l, struct mcs_layout_wire *w);

/**
 * Build and finish a layout from its wire form, validating everything: ntransforms in range,
 * unused entries zero, channels RGB or R (MCS_ERR_UNSUPPORTED otherwise: no other subset of
 * the radiance channels stands for all three),
 * then every rule of mcs_layout_finish (MCS_ERR_LAYOUT). The name becomes that of the first
 * variant (lowest number) whose layout with these features is equal, else "custom".
 * On error *l is zeroed and err (when not NULL) says why.
 */
mcs_result mcs_layout_decode(const struct mcs_layout_wire *w, struct mcs_layout *l,
                             char err[MCS_ERR_LEN]);

/** Write "1,0.25"-style λ list (shortest round-trip form) into buf; returns MCS_ERR_TOO_BIG. */
mcs_result mcs_layout_lambdas_string(const struct mcs_layout *l, char *buf, size_t size);

#endif
