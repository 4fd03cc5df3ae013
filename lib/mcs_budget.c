/*
 * mcs_budget: adaptive sample-budget allocation (contract and formulas in mcs_budget.h).
 *
 * The loop follows ALGORITHM.md §7.2 literally, with the convergent correction
 * N ← N + (Δ·P − Σ n*) (the supplementary's literal line diverges; §7.2 simulated both) and
 * the σ reduction of §12.1. Totals are kept as integers (exact) and N as a double, which is
 * exact up to MCS_BUDGET_MAX_TOTAL; σ enters divided by a power of two near its maximum (see
 * struct sigma_scale); the only floating-point sum (Σσ) is serial, so the output
 * does not depend on anything but the inputs. Cost: S + 3 serial passes over the pixels,
 * measured at ~5 ns per pixel and step (≈ 40 ms per megapixel with S = 8) on a 2-core Xeon VM.
 */
#include "mcs_budget.h"

#include <math.h>
#include <stdlib.h>

/* A variance or σ usable as a magnitude; NaN, ±Inf and negative values count as 0. */
static int usable(double v)
{
    return isfinite(v) && v >= 0.0;
}

/* The σ planes' inputs: mean NULL for the absolute σ, else the relative one's μ and ε. */
struct sigma_inputs {
    const float *var_noisy, *var_denoised, *mean;
    double eps;
    size_t plane_stride;
};

/* Weight of a channel's variance: 1 (absolute), or 1/(μ² + ε) (relative; μ unusable → 0). */
static double channel_variance(const struct sigma_inputs *in, size_t i, int *clean)
{
    const double a = in->var_noisy[i];
    const double b = in->var_denoised ? in->var_denoised[i] : 0.0;
    *clean &= usable(a) && usable(b);
    const double v = fmax(usable(a) ? a : 0.0, usable(b) ? b : 0.0);
    if (!in->mean)
        return v;
    const double m = in->mean[i];
    *clean &= isfinite(m);
    const double m2 = isfinite(m) ? m * m : 0.0;
    return v / (m2 + in->eps);
}

static mcs_result sigma_planes(const struct sigma_inputs *in, size_t npix, double *sigma,
                               size_t *sanitized)
{
    if (!in->var_noisy || !sigma)
        return MCS_ERR_MISSING_CONTEXT;
    if (npix == 0 || in->plane_stride < npix)
        return MCS_ERR_INVALID_ARGUMENT;
    size_t bad = 0;
    for (size_t j = 0; j < npix; j++) {
        double sum = 0.0;
        int clean = 1;
        for (size_t c = 0; c < MCS_BUDGET_CHANNELS; c++)
            sum += channel_variance(in, c * in->plane_stride + j, &clean);
        bad += !clean;
        sigma[j] = sqrt(sum / MCS_BUDGET_CHANNELS);
    }
    if (sanitized)
        *sanitized = bad;
    return MCS_OK;
}

mcs_result mcs_budget_sigma(const float *var_noisy, const float *var_denoised, size_t npix,
                            size_t plane_stride, double *sigma, size_t *sanitized)
{
    const struct sigma_inputs in = {var_noisy, var_denoised, NULL, 0.0, plane_stride};
    return sigma_planes(&in, npix, sigma, sanitized);
}

/* ε of the relative σ: finite and positive (it keeps black pixels' weight finite). */
static int eps_ok(double eps)
{
    return isfinite(eps) && eps > 0.0;
}

mcs_result mcs_budget_sigma_relative(const float *var_noisy, const float *var_denoised,
                                     const float *mean, double eps, size_t npix,
                                     size_t plane_stride, double *sigma, size_t *sanitized)
{
    if (!mean)
        return MCS_ERR_MISSING_CONTEXT;
    if (!eps_ok(eps))
        return MCS_ERR_INVALID_ARGUMENT;
    const struct sigma_inputs in = {var_noisy, var_denoised, mean, eps, plane_stride};
    return sigma_planes(&in, npix, sigma, sanitized);
}

/*
 * σ is used divided by a power of two near its maximum, σ' = σ·2^−e with e = ilogb(max σ), so
 * σ' < 2 and Σσ' ≤ 2·P cannot overflow (Σσ of σ ≈ 1e308 is +Inf), nor N/Σσ' (N/Σσ is +Inf for
 * σ ≈ DBL_TRUE_MIN). Scaling by a power of two is exact (but for σ' below DBL_MIN, 2^1022
 * times smaller than the largest, whose share rounds to nothing anyway): the allocation is the
 * same for σ and σ·2^k. 2^−e may not be a double (e = −1074), so it is applied as two factors.
 */
struct sigma_scale {
    double f1, f2; /* σ' = (σ·f1)·f2 */
};

static struct sigma_scale sigma_scale_for(double sigma_max)
{
    const int shift = -ilogb(sigma_max), half = shift / 2;
    return (struct sigma_scale){ldexp(1.0, half), ldexp(1.0, shift - half)};
}

/* σ'_j, with unusable values as 0 */
static inline double sigma_scaled(const double *sigma, size_t j, const struct sigma_scale *sc)
{
    return usable(sigma[j]) ? sigma[j] * sc->f1 * sc->f2 : 0.0;
}

/* Largest usable σ (0 if none), and how many were not usable. */
static double sigma_max(const double *sigma, size_t npix, size_t *bad)
{
    double max = 0.0;
    *bad = 0;
    for (size_t j = 0; j < npix; j++) {
        if (!usable(sigma[j]))
            ++*bad;
        else if (sigma[j] > max)
            max = sigma[j];
    }
    return max;
}

/* Σσ' over usable values (serial: the result depends only on the inputs). */
static double sigma_sum(const double *sigma, size_t npix, const struct sigma_scale *sc)
{
    double sum = 0.0;
    for (size_t j = 0; j < npix; j++)
        sum += sigma_scaled(sigma, j, sc);
    return sum;
}

/* clamp(round(g), min_new, MAX_NEW) with round half away from zero. Only g above
 * min_new + ½ matters, so round is trunc plus a carry: g − trunc(g) is exact below 2^32. */
static uint32_t clamp_round(double g, uint32_t min_new)
{
    if (g >= (double)MCS_BUDGET_MAX_NEW - 0.5)
        return MCS_BUDGET_MAX_NEW;
    if (!(g >= (double)min_new + 0.5))
        return min_new;
    const uint32_t v = (uint32_t)g;
    return v + (g - (double)v >= 0.5);
}

/* One pass of the loop: n*_j = clamp(round(scale·σ'_j − n_j), min_new, MAX_NEW); Σ n*_j. */
static uint64_t allocation_pass(const struct mcs_budget_params *p, const uint64_t *n,
                                const double *sigma, const struct sigma_scale *sc, size_t npix,
                                double scale, uint32_t *nstar)
{
    uint64_t total = 0;
    for (size_t j = 0; j < npix; j++) {
        const uint32_t v =
            clamp_round(scale * sigma_scaled(sigma, j, sc) - (double)n[j], p->min_new);
        nstar[j] = v;
        total += v;
    }
    return total;
}

/* Fill the report's per-pixel counts from the final allocation. */
static void count_limits(const struct mcs_budget_params *p, const uint32_t *nstar, size_t npix,
                         struct mcs_budget_report *r)
{
    r->at_minimum = 0;
    r->saturated = 0;
    for (size_t j = 0; j < npix; j++) {
        r->at_minimum += nstar[j] == p->min_new;
        r->saturated += nstar[j] == MCS_BUDGET_MAX_NEW;
    }
}

/* Σn + Δ·P with overflow checks against MCS_BUDGET_MAX_TOTAL. */
static mcs_result totals(const struct mcs_budget_params *p, const uint64_t *n, size_t npix,
                         uint64_t *target, uint64_t *n0)
{
    if ((uint64_t)npix > MCS_BUDGET_MAX_TOTAL / p->spp)
        return MCS_ERR_TOO_BIG;
    *target = (uint64_t)p->spp * npix;
    uint64_t sum = *target;
    for (size_t j = 0; j < npix; j++) {
        if (n[j] > MCS_BUDGET_MAX_TOTAL - sum)
            return MCS_ERR_TOO_BIG;
        sum += n[j];
    }
    *n0 = sum;
    return MCS_OK;
}

mcs_result mcs_budget_allocate(const struct mcs_budget_params *params, const uint64_t *n,
                               const double *sigma, size_t npix, uint32_t *nstar,
                               struct mcs_budget_report *report)
{
    const struct mcs_budget_params p = params ? *params : MCS_BUDGET_PARAMS_DEFAULT;
    if (!n || !sigma || !nstar)
        return MCS_ERR_MISSING_CONTEXT;
    if (npix == 0 || p.spp == 0 || p.steps == 0)
        return MCS_ERR_INVALID_ARGUMENT;
    uint64_t target, n0;
    mcs_result rc = totals(&p, n, npix, &target, &n0);
    if (rc != MCS_OK)
        return rc;
    struct mcs_budget_report r = {.target = target};
    const double max_sigma = sigma_max(sigma, npix, &r.sanitized);
    if (max_sigma > 0.0) {
        const struct sigma_scale sc = sigma_scale_for(max_sigma);
        const double sum_sigma = sigma_sum(sigma, npix, &sc);
        double big_n = (double)n0;
        for (uint32_t step = 0; step < p.steps; step++) {
            r.total = allocation_pass(&p, n, sigma, &sc, npix, big_n / sum_sigma, nstar);
            big_n += (double)target - (double)r.total;
        }
    } else {
        /* a constant frame: nothing to favour, so sample uniformly */
        const uint32_t v = p.spp > p.min_new ? p.spp : p.min_new;
        for (size_t j = 0; j < npix; j++)
            nstar[j] = v;
        r.total = (uint64_t)v * npix;
        r.uniform = 1;
    }
    count_limits(&p, nstar, npix, &r);
    if (report)
        *report = r;
    return MCS_OK;
}

/* σ from the inputs, then the allocation (both public compute functions). */
static mcs_result compute(const struct mcs_budget_params *params, const uint64_t *n,
                          const struct sigma_inputs *in, size_t npix, uint32_t *nstar,
                          struct mcs_budget_report *report)
{
    if (!n || !in->var_noisy || !nstar)
        return MCS_ERR_MISSING_CONTEXT;
    if (npix == 0 || in->plane_stride < npix)
        return MCS_ERR_INVALID_ARGUMENT;
    if (npix > SIZE_MAX / sizeof(double))
        return MCS_ERR_TOO_BIG;
    double *sigma = malloc(npix * sizeof *sigma);
    if (!sigma)
        return MCS_ERR_OUT_OF_MEMORY;
    size_t bad = 0;
    struct mcs_budget_report r;
    mcs_result rc = sigma_planes(in, npix, sigma, &bad);
    if (rc == MCS_OK)
        rc = mcs_budget_allocate(params, n, sigma, npix, nstar, &r);
    free(sigma);
    if (rc != MCS_OK)
        return rc;
    r.sanitized = bad; /* σ itself is always usable: the variances told the story */
    if (report)
        *report = r;
    return MCS_OK;
}

mcs_result mcs_budget_compute(const struct mcs_budget_params *params, const uint64_t *n,
                              const float *var_noisy, const float *var_denoised, size_t npix,
                              size_t plane_stride, uint32_t *nstar,
                              struct mcs_budget_report *report)
{
    const struct sigma_inputs in = {var_noisy, var_denoised, NULL, 0.0, plane_stride};
    return compute(params, n, &in, npix, nstar, report);
}

mcs_result mcs_budget_compute_relative(const struct mcs_budget_params *params, const uint64_t *n,
                                       const float *var_noisy, const float *var_denoised,
                                       const float *mean, double eps, size_t npix,
                                       size_t plane_stride, uint32_t *nstar,
                                       struct mcs_budget_report *report)
{
    if (!mean)
        return MCS_ERR_MISSING_CONTEXT;
    if (!eps_ok(eps))
        return MCS_ERR_INVALID_ARGUMENT;
    const struct sigma_inputs in = {var_noisy, var_denoised, mean, eps, plane_stride};
    return compute(params, n, &in, npix, nstar, report);
}
