/*
 * mcs_tdist: Student-t and normal quantiles (contract in mcs_tdist.h).
 *
 * Normal quantile: P. J. Acklam's rational approximation (2003; relative error ≤ 1.15e-9) on
 * the lower tail, refined by one Halley step on erfc (cubic convergence: full double precision).
 *
 * Student t, in general: the two-sided tail P(|T| > t) = I_x(ν/2, 1/2) with
 * x = ν/(ν + t²) (Abramowitz & Stegun 26.7.1 with 26.5.27). I_x is evaluated by its continued
 * fraction (A&S 26.5.8) with the modified Lentz algorithm (Numerical Recipes 3rd ed. §6.4), on
 * whichever side of I_x(a, b) = 1 − I_{1−x}(b, a) the fraction converges quickly, so the small
 * probability is always the one computed directly (no cancellation in the tail). x, 1 − x and
 * the prefactor x^a (1−x)^b / B(a, b) are built from r = ln(t²/ν) in log space, which keeps
 * them exact for t ≪ 1, t ≫ 1 and ν ≫ t². ln B uses the Stirling-series difference of
 * DiDonato & Morris (TOMS 708, `algdiv`) when an argument is large, so B(ν/2, 1/2) stays
 * accurate for large ν where lgamma differences would cancel.
 * The quantile solves ln P(|T| > e^u) = ln α for u = ln t by Newton's method, safeguarded by a
 * bracket that is grown geometrically and then bisected. In u the tail is nearly linear
 * (power law ∝ t^−ν) for small ν and concave otherwise, so Newton converges monotonically
 * after at most one overshoot.
 *
 * Student t, large ν against the expansion parameter x² (see NU_CF_MIN): the Cornish-Fisher
 * expansion of t in powers of 1/ν about the normal quantile (A&S 26.7.5, with Hill's fifth
 * term, CACM Algorithm 396, 1970), used where its estimated truncation is below 1e-17; there
 * the continued fraction would need O(sqrt(ν)) terms and lose accuracy.
 */
#include "mcs_tdist.h"

#include <float.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

/* ---- constants --------------------------------------------------------------------------- */

#define LN_SQRT_2PI 0.91893853320467274178 /* ln sqrt(2π) */

/* Acklam: below P_LOW the tail formula in sqrt(−2 ln p) is used, above it the central one. */
#define ACKLAM_P_LOW 0.02425

/* The Cornish-Fisher expansion replaces the incomplete beta function once ν ≥ NU_CF_MIN and
 * its estimated truncation error, the last (g5) term times (x² + 1)/ν, is below CF_TERM_TOL
 * relative (measured against 40-digit values: the true error is ≈ 0.1·g5·x²/ν⁶). Where it takes
 * over (large ν, moderate α) the continued fraction sits near its switch point, needs O(sqrt(ν))
 * terms and loses up to ~1e-13. */
#define NU_CF_MIN   1000.0
#define CF_TERM_TOL 1e-17

/* Stirling's series for ln Γ is used in ln B once the larger argument reaches this. */
#define STIRLING_MIN 10.0

/* Continued fraction: convergence when a factor is this close to 1; guard against 0 divisors
 * (Lentz); an iteration cap far above the terms ever needed (measured: at most ~40). */
#define CF_EPS    (DBL_EPSILON / 2.0)
#define CF_TINY   1e-300
#define CF_MAX_IT 20000

/* Root finder in u = ln t: stop once a Newton step is below NEWTON_TOL (the next error is then
 * ~NEWTON_TOL², far below rounding); bracket growth starts at BRACKET_STEP and doubles. */
#define NEWTON_TOL   1e-12
#define NEWTON_MAX   200
#define BRACKET_STEP 0.5

/* ---- normal quantile --------------------------------------------------------------------- */

static const double acklam_a[6] = {-3.969683028665376e+01, 2.209460984245205e+02,
                                   -2.759285104469687e+02, 1.383577518672690e+02,
                                   -3.066479806614716e+01, 2.506628277459239e+00};
static const double acklam_b[5] = {-5.447609879822406e+01, 1.615858368580409e+02,
                                   -1.556989798598866e+02, 6.680131188771972e+01,
                                   -1.328068155288572e+01};
static const double acklam_c[6] = {-7.784894002430293e-03, -3.223964580411365e-01,
                                   -2.400758277161838e+00, -2.549732539343734e+00,
                                   4.374664141464968e+00,  2.938163982698783e+00};
static const double acklam_d[4] = {7.784695709041462e-03, 3.224671290700398e-01,
                                   2.445134137142996e+00, 3.754408661907416e+00};

/* Horner evaluation of c[0]·x^(n−1) + … + c[n−1]. */
static double horner(const double *c, int n, double x)
{
    double s = c[0];
    for (int i = 1; i < n; i++)
        s = s * x + c[i];
    return s;
}

/* Acklam's approximation for 0 < p ≤ 0.5 (so the result is ≤ 0). */
static double acklam_lower(double p)
{
    if (p < ACKLAM_P_LOW) {
        const double q = sqrt(-2.0 * log(p));
        return horner(acklam_c, 6, q) / (horner(acklam_d, 4, q) * q + 1.0);
    }
    const double q = p - 0.5;
    const double r = q * q;
    return horner(acklam_a, 6, r) * q / (horner(acklam_b, 5, r) * r + 1.0);
}

/* Φ^{-1}(p) for 0 < p ≤ 0.5: one Halley step on Φ(x) − p, where Φ(x) = erfc(−x/√2)/2 is
 * computed without cancellation because x ≤ 0. The step size e/φ(x) is formed in log space so
 * it cannot overflow even for subnormal p. */
static double normal_lower(double p)
{
    double x = acklam_lower(p);
    const double e = 0.5 * erfc(-x / M_SQRT2) - p;
    if (e != 0.0) {
        const double u = copysign(exp(log(fabs(e)) + LN_SQRT_2PI + 0.5 * x * x), e);
        x -= u / (1.0 + 0.5 * x * u);
    }
    return x;
}

mcs_result mcs_tdist_normal_quantile(double p, double *z)
{
    if (!z)
        return MCS_ERR_MISSING_CONTEXT;
    if (!(p > 0.0 && p < 1.0))
        return MCS_ERR_INVALID_ARGUMENT;
    /* 1 − p is exact for p ≥ 0.5 (Sterbenz), so the upper half mirrors the lower one. */
    *z = p <= 0.5 ? normal_lower(p) : -normal_lower(1.0 - p);
    return MCS_OK;
}

/* ---- ln B(a, b) -------------------------------------------------------------------------- */

/* δ(x) = ln Γ(x) − [(x − ½) ln x − x + ln sqrt(2π)], Stirling's series (A&S 6.1.41) for
 * x ≥ STIRLING_MIN; the first omitted term is below 3e-17 there. */
static double stirling_delta(double x)
{
    static const double coef[] = {-3617.0 / 122400.0, 1.0 / 156.0,  -691.0 / 360360.0, 1.0 / 1188.0,
                                  -1.0 / 1680.0,      1.0 / 1260.0, -1.0 / 360.0,      1.0 / 12.0};
    const double w = 1.0 / (x * x);
    return horner(coef, (int)(sizeof coef / sizeof coef[0]), w) / x;
}

/* ln Γ without touching the global signgam (lgamma is not thread-safe); x > 0. */
static double log_gamma(double x)
{
    int sign;
    return lgamma_r(x, &sign);
}

/* ln B(a, b) for a, b > 0. With q = max(a, b) ≥ STIRLING_MIN and p = min(a, b):
 * ln Γ(q + p) − ln Γ(q) = (q − ½) log1p(p/q) + p ln(q + p) − p + δ(q + p) − δ(q)
 * (TOMS 708 `algdiv`), which has no cancellation for q ≫ p. */
static double log_beta(double a, double b)
{
    const double p = fmin(a, b);
    const double q = fmax(a, b);
    if (q < STIRLING_MIN)
        return log_gamma(p) + log_gamma(q) - log_gamma(p + q);
    const double ratio =
        (q - 0.5) * log1p(p / q) + p * log(q + p) - p + stirling_delta(q + p) - stirling_delta(q);
    return log_gamma(p) - ratio;
}

/* ---- incomplete beta --------------------------------------------------------------------- */

/* Keep |v| ≥ CF_TINY so Lentz never divides by zero. */
static double lentz_guard(double v)
{
    return fabs(v) < CF_TINY ? CF_TINY : v;
}

/* The continued fraction of I_x(a, b) (A&S 26.5.8): I_x = front · cf / a with
 * front = x^a (1−x)^b / B(a, b). Converges quickly for x < (a + 1)/(a + b + 2). */
static mcs_result beta_cf(double a, double b, double x, double *cf)
{
    const double qab = a + b, qap = a + 1.0, qam = a - 1.0;
    double c = 1.0;
    double d = 1.0 / lentz_guard(1.0 - qab * x / qap);
    double h = d;
    for (int m = 1; m <= CF_MAX_IT; m++) {
        const double m2 = 2.0 * m;
        /* even step d_{2m} */
        double aa = m * (b - m) * x / ((qam + m2) * (a + m2));
        d = 1.0 / lentz_guard(1.0 + aa * d);
        c = lentz_guard(1.0 + aa / c);
        h *= d * c;
        /* odd step d_{2m+1} */
        aa = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2));
        d = 1.0 / lentz_guard(1.0 + aa * d);
        c = lentz_guard(1.0 + aa / c);
        const double del = d * c;
        h *= del;
        if (fabs(del - 1.0) <= CF_EPS) {
            *cf = h;
            return MCS_OK;
        }
    }
    return MCS_ERR_INTERNAL;
}

/* softplus(r) = ln(1 + e^r) without overflow or loss for either sign of r. */
static double softplus(double r)
{
    return r > 0.0 ? r + log1p(exp(-r)) : log1p(exp(r));
}

/* Two-sided tail of T_ν at t = e^u, in logs: lnp = ln P(|T| > t) and ln2front = ln(2·x^a y^b /
 * B(a, b)) = ln(2 t f_ν(t)), so that d lnp / du = −exp(ln2front − lnp). */
struct tail {
    double lnp;
    double ln2front;
};

static mcs_result t_tail(double nu, double u, struct tail *out)
{
    const double a = 0.5 * nu, b = 0.5;
    const double r = 2.0 * u - log(nu); /* ln(t²/ν) */
    const double sp = softplus(r);
    const double lnx = -sp;    /* x = ν/(ν + t²) */
    const double lny = r - sp; /* y = 1 − x = t²/(ν + t²) */
    const double lnfront = a * lnx + b * lny - log_beta(a, b);
    double cf;
    mcs_result rc;
    out->ln2front = M_LN2 + lnfront;
    if (exp(lny) > (b + 1.0) / (a + b + 2.0)) {
        /* x below the switch point: P = I_x(a, b) directly */
        rc = beta_cf(a, b, exp(lnx), &cf);
        out->lnp = lnfront + log(cf / a);
    } else {
        /* x near 1: P = 1 − I_y(b, a), the small I_y computed directly */
        rc = beta_cf(b, a, exp(lny), &cf);
        out->lnp = log1p(-exp(lnfront) * cf / b);
    }
    return rc;
}

/* ---- quantile ---------------------------------------------------------------------------- */

/* Cornish-Fisher: t_{1−α/2, ν} ≈ x + g1/ν + … + g5/ν⁵ with x = z_{1−α/2} (A&S 26.7.5; g5 from
 * Hill 1970). Each g_k is an odd polynomial in x, evaluated in x² by Horner. *err_est is the
 * g5 term times (x² + 1)/ν, an upper estimate of the truncation error for ν ≥ NU_CF_MIN. */
static double cornish_fisher(double x, double nu, double *err_est)
{
    static const double g1[] = {1.0, 1.0};
    static const double g2[] = {5.0, 16.0, 3.0};
    static const double g3[] = {3.0, 19.0, 17.0, -15.0};
    static const double g4[] = {79.0, 776.0, 1482.0, -1920.0, -945.0};
    static const double g5[] = {27.0, 339.0, 930.0, -1782.0, -765.0, 17955.0};
    static const double denom[] = {4.0, 96.0, 384.0, 92160.0, 368640.0};
    const double *g[] = {g1, g2, g3, g4, g5};
    const int len[] = {2, 3, 4, 5, 6};
    const double x2 = x * x;
    double sum = 0.0;
    for (int k = 4; k >= 0; k--)
        sum = sum / nu + horner(g[k], len[k], x2) * x / denom[k];
    *err_est = fabs(horner(g5, 6, x2) * x / denom[4]) / pow(nu, 5.0) * (x2 + 1.0) / nu;
    return x + sum / nu;
}

/* Starting point in u = ln t: the Cornish-Fisher value while ν is large against the expansion
 * parameter x², else the power-law tail P ≈ 2 ν^{ν/2−1} t^{−ν} / B(ν/2, ½) solved for t. */
static double initial_u(double nu, double alpha, double x)
{
    if (nu > x * x) {
        double err_est;
        const double t = cornish_fisher(x, nu, &err_est);
        if (t > 0.0 && isfinite(t))
            return log(t);
    }
    return 0.5 * log(nu) + (M_LN2 - log(nu) - log_beta(0.5 * nu, 0.5) - log(alpha)) / nu;
}

/* Next iterate: the Newton step if it stays strictly inside the bracket (lo, hi), else the
 * bracket's midpoint, else (one side still open) a geometric step beyond the known side. */
static double safeguard(double next, double lo, double hi, double *grow)
{
    if (next > lo && next < hi)
        return next;
    if (isfinite(lo) && isfinite(hi))
        return 0.5 * (lo + hi);
    *grow *= 2.0;
    return isfinite(lo) ? lo + *grow : hi - *grow;
}

/* Solve ln P(|T_ν| > e^u) = ln α from u; *u is the root on success. */
static mcs_result solve_u(double nu, double alpha, double *u)
{
    const double target = log(alpha);
    const double u_max = log(DBL_MAX);
    double lo = -INFINITY, hi = INFINITY; /* h(lo) > 0 ≥ h(hi); h decreases in u */
    double grow = BRACKET_STEP;
    double x = *u;
    for (int it = 0; it < NEWTON_MAX; it++) {
        if (x > u_max)
            return MCS_ERR_NONFINITE;
        struct tail tl;
        mcs_result rc = t_tail(nu, x, &tl);
        if (rc != MCS_OK)
            return rc;
        const double h = tl.lnp - target;
        if (h == 0.0) {
            *u = x;
            return MCS_OK;
        }
        if (h > 0.0)
            lo = x;
        else
            hi = x;
        const double step = h * exp(tl.lnp - tl.ln2front);
        if (fabs(step) <= NEWTON_TOL * fmax(1.0, fabs(x))) {
            *u = x + step; /* converged: the remaining error is ~step², below rounding */
            return MCS_OK;
        }
        x = safeguard(x + step, lo, hi, &grow);
        if (hi - lo <= DBL_EPSILON * fabs(x)) {
            *u = x; /* the bracket has collapsed to adjacent doubles */
            return MCS_OK;
        }
    }
    return MCS_ERR_INTERNAL;
}

static mcs_result check_args(double nu, double alpha)
{
    if (!(nu > 0.0) || !(alpha > 0.0 && alpha < 1.0))
        return MCS_ERR_INVALID_ARGUMENT;
    return MCS_OK;
}

/* t from a starting point u0 (NAN: the built-in initial guess); x = z_{1−α/2}. */
static mcs_result quantile_from(double nu, double alpha, double x, double u0, double *t)
{
    if (isinf(nu)) {
        *t = x;
        return MCS_OK;
    }
    if (nu >= NU_CF_MIN) {
        double err_est;
        const double cf = cornish_fisher(x, nu, &err_est);
        if (err_est <= CF_TERM_TOL * cf) {
            *t = cf;
            return MCS_OK;
        }
    }
    double u = isnan(u0) ? initial_u(nu, alpha, x) : u0;
    mcs_result rc = solve_u(nu, alpha, &u);
    if (rc != MCS_OK)
        return rc;
    const double v = exp(u);
    if (!isfinite(v))
        return MCS_ERR_NONFINITE;
    *t = v;
    return MCS_OK;
}

mcs_result mcs_tdist_quantile(double nu, double alpha, double *t)
{
    if (!t)
        return MCS_ERR_MISSING_CONTEXT;
    mcs_result rc = check_args(nu, alpha);
    if (rc != MCS_OK)
        return rc;
    const double x = -normal_lower(0.5 * alpha); /* z_{1−α/2} > 0 */
    return quantile_from(nu, alpha, x, NAN, t);
}

/* ---- table ------------------------------------------------------------------------------- */

mcs_result mcs_tdist_table_init(struct mcs_tdist_table *tab, double alpha, uint32_t n_max)
{
    if (!tab)
        return MCS_ERR_MISSING_CONTEXT;
    memset(tab, 0, sizeof *tab);
    if (n_max < 2 || !(alpha > 0.0 && alpha < 1.0))
        return MCS_ERR_INVALID_ARGUMENT;
    if (n_max > MCS_TDIST_TABLE_MAX_N)
        return MCS_ERR_TOO_BIG;
    double *t = calloc((size_t)n_max + 1, sizeof *t);
    if (!t)
        return MCS_ERR_OUT_OF_MEMORY;
    const double x = -normal_lower(0.5 * alpha);
    double u0 = NAN; /* each ν starts from the previous root: one or two Newton steps */
    for (uint32_t n = 2; n <= n_max; n++) {
        mcs_result rc = quantile_from(2.0 * n - 2.0, alpha, x, u0, &t[n]);
        if (rc != MCS_OK) {
            free(t);
            return rc;
        }
        u0 = log(t[n]);
    }
    tab->alpha = alpha;
    tab->n_max = n_max;
    tab->t = t;
    return MCS_OK;
}

void mcs_tdist_table_fini(struct mcs_tdist_table *tab)
{
    if (!tab)
        return;
    free(tab->t);
    memset(tab, 0, sizeof *tab);
}
