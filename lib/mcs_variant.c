/*
 * mcs_variant: the const table of denoising variants (ALGORITHM.md §8.1, §2.2 for the Λ sets).
 */
#include "mcs_variant.h"

#include <stddef.h>
#include <strings.h>

#define LAMBDAS_MT1 1, {0.5}
#define LAMBDAS_MT2 2, {0.5, 0.75}
#define LAMBDAS_MT3 2, {0.25, 1.0}
#define LAMBDAS_MT4 4, {0.25, 0.5, 0.75, 1.0}
#define LAMBDAS_MT5 6, {0.01, 0.25, 0.5, 0.75, 1.0, 3.0}
#define LAMBDAS_STATMC 1, {0.5}
#define LAMBDAS_IDENTITY 1, {1.0}

static const struct mcs_variant_info variants[MCS_VARIANT_COUNT] = {
    [MCS_VARIANT_NOISY] = {"noisy", MCS_MEAN_TEST_NONE, false, false, MCS_ADAPTIVE_NONE,
                           MCS_SET_MEAN_M2, 0, {0}},
    [MCS_VARIANT_MOON] = {"moon", MCS_MEAN_TEST_MOON, false, false, MCS_ADAPTIVE_NONE,
                          MCS_SET_MEAN_M2, LAMBDAS_IDENTITY},
    [MCS_VARIANT_STATMC] = {"statmc", MCS_MEAN_TEST_STATMC, false, false, MCS_ADAPTIVE_NONE,
                            MCS_SET_STATMC, LAMBDAS_STATMC},
    [MCS_VARIANT_M] = {"m", MCS_MEAN_TEST_MOST_DISCR, false, false, MCS_ADAPTIVE_NONE,
                       MCS_SET_MEAN_M2, LAMBDAS_MT3},
    [MCS_VARIANT_MC] = {"mc", MCS_MEAN_TEST_MOST_DISCR, true, false, MCS_ADAPTIVE_NONE,
                        MCS_SET_MOMENTS, LAMBDAS_MT3},
    [MCS_VARIANT_MCL] = {"mcl", MCS_MEAN_TEST_MOST_DISCR, true, true, MCS_ADAPTIVE_NONE,
                         MCS_SET_FULL, LAMBDAS_MT3},
    [MCS_VARIANT_ASM_M] = {"asm+m", MCS_MEAN_TEST_MOST_DISCR, false, false,
                           MCS_ADAPTIVE_DENOISED, MCS_SET_MOMENTS, LAMBDAS_MT3},
    [MCS_VARIANT_ASM_MC] = {"asm+mc", MCS_MEAN_TEST_MOST_DISCR, true, false,
                            MCS_ADAPTIVE_DENOISED, MCS_SET_MOMENTS, LAMBDAS_MT3},
    [MCS_VARIANT_ASM_MCL] = {"asm+mcl", MCS_MEAN_TEST_MOST_DISCR, true, true,
                             MCS_ADAPTIVE_DENOISED, MCS_SET_FULL, LAMBDAS_MT3},
    [MCS_VARIANT_ASN_MCL] = {"asn+mcl", MCS_MEAN_TEST_MOST_DISCR, true, true, MCS_ADAPTIVE_NOISY,
                             MCS_SET_FULL, LAMBDAS_MT3},
    [MCS_VARIANT_MT1] = {"mt1", MCS_MEAN_TEST_MOST_DISCR, true, true, MCS_ADAPTIVE_NONE,
                         MCS_SET_FULL, LAMBDAS_MT1},
    [MCS_VARIANT_MT2] = {"mt2", MCS_MEAN_TEST_MOST_DISCR, true, true, MCS_ADAPTIVE_NONE,
                         MCS_SET_FULL, LAMBDAS_MT2},
    [MCS_VARIANT_MT3] = {"mt3", MCS_MEAN_TEST_MOST_DISCR, true, true, MCS_ADAPTIVE_NONE,
                         MCS_SET_FULL, LAMBDAS_MT3},
    [MCS_VARIANT_MT4] = {"mt4", MCS_MEAN_TEST_MOST_DISCR, true, true, MCS_ADAPTIVE_NONE,
                         MCS_SET_FULL, LAMBDAS_MT4},
    [MCS_VARIANT_MT5] = {"mt5", MCS_MEAN_TEST_MOST_DISCR, true, true, MCS_ADAPTIVE_NONE,
                         MCS_SET_FULL, LAMBDAS_MT5},
    [MCS_VARIANT_MT1_JB] = {"mt1-jb", MCS_MEAN_TEST_JB, true, true, MCS_ADAPTIVE_NONE,
                            MCS_SET_FULL, LAMBDAS_MT1},
    [MCS_VARIANT_MT2_JB] = {"mt2-jb", MCS_MEAN_TEST_JB, true, true, MCS_ADAPTIVE_NONE,
                            MCS_SET_FULL, LAMBDAS_MT2},
    [MCS_VARIANT_MT3_JB] = {"mt3-jb", MCS_MEAN_TEST_JB, true, true, MCS_ADAPTIVE_NONE,
                            MCS_SET_FULL, LAMBDAS_MT3},
    [MCS_VARIANT_MT4_JB] = {"mt4-jb", MCS_MEAN_TEST_JB, true, true, MCS_ADAPTIVE_NONE,
                            MCS_SET_FULL, LAMBDAS_MT4},
    [MCS_VARIANT_MT5_JB] = {"mt5-jb", MCS_MEAN_TEST_JB, true, true, MCS_ADAPTIVE_NONE,
                            MCS_SET_FULL, LAMBDAS_MT5},
};

const struct mcs_variant_info *mcs_variant_info(enum mcs_variant v)
{
    if ((unsigned)v >= MCS_VARIANT_COUNT)
        return NULL;
    return &variants[v];
}

bool mcs_variant_parse(const char *name, enum mcs_variant *out)
{
    if (!name)
        return false;
    for (int v = 0; v < MCS_VARIANT_COUNT; v++) {
        if (strcasecmp(name, variants[v].name) == 0) {
            *out = (enum mcs_variant)v;
            return true;
        }
    }
    return false;
}

const char *mcs_variant_name(enum mcs_variant v)
{
    const struct mcs_variant_info *info = mcs_variant_info(v);
    return info ? info->name : "?";
}

bool mcs_variant_denoises_variance(enum mcs_variant v)
{
    const struct mcs_variant_info *info = mcs_variant_info(v);
    return info && (info->cascade || info->adaptive == MCS_ADAPTIVE_DENOISED);
}
