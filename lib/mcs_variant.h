/*
 * mcs_variant: the denoising variants of ALGORITHM.md §8.1 and what each one does.
 *
 * A variant fixes the mean test (Moon, StatMC, multi-transform most-discriminative or JB
 * choice), whether variances are denoised and cascaded, whether LEV is applied, whether
 * adaptive sampling runs, and the transform set Λ its tests use. Names are DESIGN.md's,
 * matched case-insensitively. The table is const and global; nothing here allocates.
 */
#ifndef MCS_VARIANT_H
#define MCS_VARIANT_H

#include <stdbool.h>
#include <stdint.h>

#define MCS_VARIANT_MAX_LAMBDAS 8 /* transforms a variant may test with */

/*
 * Variant numbers travel on the wire (JOB_SUBMIT, STATUS) and are stored in checkpoints, so
 * every value is written out and the list is append-only: a number, once given, is never
 * reused or renumbered. A new variant takes the next number before MCS_VARIANT_COUNT, which is
 * one past the highest number (the table in mcs_variant.c is indexed by it).
 */
enum mcs_variant {
    MCS_VARIANT_NOISY = 0,
    MCS_VARIANT_MOON = 1,
    MCS_VARIANT_STATMC = 2,
    MCS_VARIANT_M = 3,
    MCS_VARIANT_MC = 4,
    MCS_VARIANT_MCL = 5,
    MCS_VARIANT_ASM_M = 6,
    MCS_VARIANT_ASM_MC = 7,
    MCS_VARIANT_ASM_MCL = 8,
    MCS_VARIANT_ASN_MCL = 9,
    MCS_VARIANT_MT1 = 10,
    MCS_VARIANT_MT2 = 11,
    MCS_VARIANT_MT3 = 12,
    MCS_VARIANT_MT4 = 13,
    MCS_VARIANT_MT5 = 14,
    MCS_VARIANT_MT1_JB = 15,
    MCS_VARIANT_MT2_JB = 16,
    MCS_VARIANT_MT3_JB = 17,
    MCS_VARIANT_MT4_JB = 18,
    MCS_VARIANT_MT5_JB = 19,
    MCS_VARIANT_COUNT = 20 /* not a variant: one past the last number */
};

/** How the mean filter decides whether a neighbour may be averaged (ALGORITHM.md §5, §6). */
enum mcs_mean_test {
    MCS_MEAN_TEST_NONE = 0,    /* noisy: no denoising at all */
    MCS_MEAN_TEST_MOON,        /* Moon et al. 2013 CI test, untransformed, §6 */
    MCS_MEAN_TEST_STATMC,      /* StatMC 2024: λ = 0.5, Johnson-corrected, §6 */
    MCS_MEAN_TEST_MOST_DISCR,  /* every λ in Λ must accept (§5.3 mode 2) */
    MCS_MEAN_TEST_JB,          /* the λ* of least Jarque-Bera decides (§5.3 mode 3) */
};

/** Which variance drives adaptive sampling (ALGORITHM.md §7.2). */
enum mcs_adaptive {
    MCS_ADAPTIVE_NONE = 0,
    MCS_ADAPTIVE_DENOISED, /* ASM: max(noisy, denoised untransformed variance) */
    MCS_ADAPTIVE_NOISY,    /* ASN: noisy variance only */
};

/** Which statistics each transform block of the variant needs (ALGORITHM.md §8.2). */
enum mcs_stat_set {
    MCS_SET_MEAN_M2 = 0,   /* M: {μ, M2} */
    MCS_SET_MOMENTS,       /* MC: {μ, M2, M3, M4} */
    MCS_SET_FULL,          /* MCL: {μ, M2, M3, M4, Cx, Cy, M1} */
    MCS_SET_STATMC,        /* StatMC: {μ, M2, M3} */
};

struct mcs_variant_info {
    const char *name;             /* canonical lower-case name, e.g. "asm+mcl" */
    enum mcs_mean_test mean_test;
    bool cascade;                 /* mean test uses max(noisy, denoised variance) */
    bool lev;                     /* LEV-corrected variances (pass L) */
    enum mcs_adaptive adaptive;
    enum mcs_stat_set set;        /* statistics per transform block */
    uint32_t nlambdas;            /* |Λ|, the transforms the tests use */
    double lambdas[MCS_VARIANT_MAX_LAMBDAS]; /* Λ in the paper's order; 1 = identity */
};

/** The variant's description (never NULL for a valid enum value; NULL otherwise). */
const struct mcs_variant_info *mcs_variant_info(enum mcs_variant v);

/** Parse a name case-insensitively ("MCL", "asm+mcl", "mt3-jb"). Returns false if unknown. */
bool mcs_variant_parse(const char *name, enum mcs_variant *out);

/** Canonical name ("mcl"); "?" for an invalid value. */
const char *mcs_variant_name(enum mcs_variant v);

/** True when the variant denoises variances (cascade or adaptive sampling, §4.4). */
bool mcs_variant_denoises_variance(enum mcs_variant v);

#endif
