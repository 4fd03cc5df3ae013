/*
 * test_tdist: Student-t and normal quantiles against values computed independently.
 *
 * References: the 2024 t table of ALGORITHM.md §5.2 (6 decimals); closed forms of the t
 * quantile for ν = 1 (Cauchy), 2 and 4; textbook t and z tables; and values computed with
 * mpmath 1.3 at 40 significant digits (betainc inverted by findroot), quoted to 17+ digits.
 */
#include "mcs_test.h"

#include <float.h>
#include <math.h>
#include <stdio.h>

#include "mcs_tdist.h"

#define TABLE_TOL  1e-6  /* ALGORITHM.md §5.2: the table must be matched to 1e-6 */
#define EXACT_TOL  4e-15 /* relative, against 40-digit references */
#define CLOSED_TOL 4e-15 /* relative, against the closed forms evaluated in double */
#define ALPHA      MCS_TDIST_MEAN_TEST_ALPHA

struct ref {
    double nu, alpha, t;
};

static double quantile(double nu, double alpha)
{
    double t = NAN;
    assert_int_equal(mcs_tdist_quantile(nu, alpha, &t), MCS_OK);
    return t;
}

/* Check every reference; print the worst deviation (absolute, or relative when asked). */
static void check_refs(const struct ref *refs, size_t n, double tol, int relative)
{
    double worst = 0.0;
    for (size_t i = 0; i < n; i++) {
        char what[96];
        snprintf(what, sizeof what, "t(nu=%g, alpha=%g)", refs[i].nu, refs[i].alpha);
        const double scale = relative ? refs[i].t : 1.0;
        const double t = quantile(refs[i].nu, refs[i].alpha);
        mcs_assert_close(t, refs[i].t, tol, scale, what);
        worst = fmax(worst, fabs(t - refs[i].t) / scale);
    }
    print_message("worst %s deviation over %zu values: %.3g\n", relative ? "relative" : "absolute",
                  n, worst);
}

/* ALGORITHM.md §5.2, t_{0.9975, ν} as printed (absolute 1e-6). */
static void test_algorithm_table(void **state)
{
    (void)state;
    static const struct ref refs[] = {
        {1, ALPHA, 127.321336},  {2, ALPHA, 14.089047},       {3, ALPHA, 7.453319},
        {4, ALPHA, 5.597568},    {5, ALPHA, 4.773341},        {6, ALPHA, 4.316827},
        {7, ALPHA, 4.029337},    {8, ALPHA, 3.832519},        {14, ALPHA, 3.325696},
        {30, ALPHA, 3.029798},   {62, ALPHA, 2.910967},       {126, ALPHA, 2.857308},
        {254, ALPHA, 2.831766},  {510, ALPHA, 2.819301},      {1022, ALPHA, 2.813143},
        {1024, ALPHA, 2.813131}, {INFINITY, ALPHA, 2.807034},
    };
    check_refs(refs, sizeof refs / sizeof refs[0], TABLE_TOL, 0);
}

/* The same ν at full precision (mpmath), and other α, real ν, tiny and huge ν. */
static void test_exact_values(void **state)
{
    (void)state;
    static const struct ref refs[] = {
        {1, ALPHA, 127.3213364688721429},    {2, ALPHA, 14.08904727555529484},
        {8, ALPHA, 3.832518685344342812},    {254, ALPHA, 2.831766563529617766},
        {1022, ALPHA, 2.813143176019826498}, {INFINITY, ALPHA, 2.807033768343804111},
        {1, 0.05, 12.70620473617470394},     {10, 0.05, 2.228138851986274716},
        {30, 0.01, 2.749995653567225324},    {0.5, ALPHA, 16455.85849194614479},
        {0.5, 0.05, 164.5576734804885148},   {0.5, 0.5, 1.553773974030037307},
        {3.7, 0.2, 1.557565838861507412},    {2.5, 1e-10, 11566.06454299868486},
        {100, 1e-12, 8.165528826314111714},  {300, 1e-12, 7.450222216632361872},
        {300, 1e-50, 18.29045598922963116},  {99999, ALPHA, 2.807096082461891224},
        {1e5, ALPHA, 2.807096081838737192},  {1e6, ALPHA, 2.807039999577637175},
        {1e12, ALPHA, 2.807033768350035331},
    };
    check_refs(refs, sizeof refs / sizeof refs[0], EXACT_TOL, 1);
}

/* Textbook tables (7-8 significant digits). */
static void test_textbook_tables(void **state)
{
    (void)state;
    static const struct ref refs[] = {
        {1, 0.05, 12.7062047},       {10, 0.05, 2.2281389},       {30, 0.01, 2.7499957},
        {INFINITY, 0.05, 1.9599640}, {INFINITY, 0.01, 2.5758293},
    };
    check_refs(refs, sizeof refs / sizeof refs[0], 1e-7, 0);
}

/* Closed forms, written without cancellation so they are accurate to a few ulp in double:
 * ν = 1 (Cauchy): t = cot(πα/2) = tan(π(1−α)/2);
 * ν = 2: t² = 2(1−α)²/(α(2−α));
 * ν = 4: t = 2 sqrt(cos(θ/3)/cos θ − 1) with cos θ = sqrt(α(2−α)), i.e. θ = atan2(1−α,
 *        sqrt(α(2−α))), and cos(θ/3) − cos θ = 2 sin(2θ/3) sin(θ/3). */
static void test_closed_forms(void **state)
{
    (void)state;
    static const double alphas[] = {0.9999, 0.9, 0.5, 0.2, 0.05, 0.005, 1e-4, 1e-8, 1e-13};
    for (size_t i = 0; i < sizeof alphas / sizeof alphas[0]; i++) {
        const double a = alphas[i];
        const double cauchy = a < 0.5 ? 1.0 / tan(M_PI * a / 2.0) : tan(M_PI * (1.0 - a) / 2.0);
        const double two = sqrt(2.0 * (1.0 - a) * (1.0 - a) / (a * (2.0 - a)));
        const double c = sqrt(a * (2.0 - a));
        const double th = atan2(1.0 - a, c);
        const double four = 2.0 * sqrt(2.0 * sin(2.0 * th / 3.0) * sin(th / 3.0) / c);
        char what[64];
        snprintf(what, sizeof what, "nu=1 alpha=%g", a);
        mcs_assert_close(quantile(1.0, a), cauchy, CLOSED_TOL, cauchy, what);
        snprintf(what, sizeof what, "nu=2 alpha=%g", a);
        mcs_assert_close(quantile(2.0, a), two, CLOSED_TOL, two, what);
        snprintf(what, sizeof what, "nu=4 alpha=%g", a);
        mcs_assert_close(quantile(4.0, a), four, CLOSED_TOL, four, what);
    }
}

static void test_normal_quantile(void **state)
{
    (void)state;
    static const double p[] = {0.975, 0.995, 1e-300, 1e-20, 1e-10, 0.3};
    static const double z[] = {1.959963984540054236,  2.575829303548900761,
                               -37.04709629936119924, -9.262340089798407574,
                               -6.361340902404056205, -0.5244005127080407840};
    for (size_t i = 0; i < sizeof p / sizeof p[0]; i++) {
        double v = NAN;
        assert_int_equal(mcs_tdist_normal_quantile(p[i], &v), MCS_OK);
        mcs_assert_close(v, z[i], EXACT_TOL, fabs(z[i]), "normal quantile");
    }
    /* Round trip through libm's erfc over 30 decades and symmetry. */
    for (double lp = -300.0; lp < 0.0; lp += 0.37) {
        const double q = pow(10.0, lp) * 0.5;
        double lo = NAN, hi = NAN;
        assert_int_equal(mcs_tdist_normal_quantile(q, &lo), MCS_OK);
        /* an error of one ulp in z moves Φ by z²·ε relative */
        const double tol = 1e-15 + 4.0 * DBL_EPSILON * lo * lo;
        mcs_assert_close(0.5 * erfc(-lo / M_SQRT2), q, tol, q, "Phi(z(p)) = p");
        if (q > 1e-16) {
            assert_int_equal(mcs_tdist_normal_quantile(1.0 - q, &hi), MCS_OK);
            /* 1 − q rounds, so compare with the quantile of the rounded complement */
            double back = NAN;
            assert_int_equal(mcs_tdist_normal_quantile(1.0 - (1.0 - q), &back), MCS_OK);
            mcs_assert_close(hi, -back, 1e-15, fabs(back), "symmetry");
        }
    }
    double v = 0.0;
    assert_int_equal(mcs_tdist_normal_quantile(0.5, &v), MCS_OK);
    assert_true(v == 0.0);
}

/* Decreasing in ν at fixed α (and equal to z at ν = ∞), decreasing in α at fixed ν, and
 * always above z. The ν grid crosses every switch between methods. */
static void test_monotonic(void **state)
{
    (void)state;
    static const double alphas[] = {0.999, 0.5, 0.1, ALPHA, 1e-6, 1e-30};
    for (size_t i = 0; i < sizeof alphas / sizeof alphas[0]; i++) {
        const double z = quantile(INFINITY, alphas[i]);
        double prev = INFINITY;
        for (double lnu = log(0.2); lnu < log(1e13); lnu += 0.013) {
            const double t = quantile(exp(lnu), alphas[i]);
            assert_true(t <= prev);
            assert_true(t >= z);
            prev = t;
        }
    }
    static const double nus[] = {0.5, 3.0, 62.0, 5000.0, 1e7};
    for (size_t i = 0; i < sizeof nus / sizeof nus[0]; i++) {
        double prev = INFINITY;
        for (double la = -40.0; la < 0.0; la += 0.05) {
            const double t = quantile(nus[i], pow(10.0, la));
            assert_true(t < prev);
            prev = t;
        }
    }
}

static void test_errors(void **state)
{
    (void)state;
    double t = 42.0;
    assert_int_equal(mcs_tdist_quantile(0.0, ALPHA, &t), MCS_ERR_INVALID_ARGUMENT);
    assert_int_equal(mcs_tdist_quantile(-1.0, ALPHA, &t), MCS_ERR_INVALID_ARGUMENT);
    assert_int_equal(mcs_tdist_quantile(NAN, ALPHA, &t), MCS_ERR_INVALID_ARGUMENT);
    assert_int_equal(mcs_tdist_quantile(5.0, 0.0, &t), MCS_ERR_INVALID_ARGUMENT);
    assert_int_equal(mcs_tdist_quantile(5.0, 1.0, &t), MCS_ERR_INVALID_ARGUMENT);
    assert_int_equal(mcs_tdist_quantile(5.0, NAN, &t), MCS_ERR_INVALID_ARGUMENT);
    assert_int_equal(mcs_tdist_quantile(5.0, ALPHA, NULL), MCS_ERR_MISSING_CONTEXT);
    /* t ≈ α^(−1/ν) = 1e500 does not fit a double */
    assert_int_equal(mcs_tdist_quantile(0.01, 1e-5, &t), MCS_ERR_NONFINITE);
    assert_true(t == 42.0);
    assert_int_equal(mcs_tdist_normal_quantile(0.0, &t), MCS_ERR_INVALID_ARGUMENT);
    assert_int_equal(mcs_tdist_normal_quantile(1.0, &t), MCS_ERR_INVALID_ARGUMENT);
    assert_int_equal(mcs_tdist_normal_quantile(NAN, &t), MCS_ERR_INVALID_ARGUMENT);
    assert_int_equal(mcs_tdist_normal_quantile(0.5, NULL), MCS_ERR_MISSING_CONTEXT);
    assert_true(t == 42.0);
}

/* The table equals the direct quantile at ν = 2n − 2 (it only starts from another guess). */
static void test_table(void **state)
{
    (void)state;
    struct mcs_tdist_table tab;
    const uint32_t n_max = 70000; /* ν up to 139998: crosses into the expansion */
    assert_int_equal(mcs_tdist_table_init(&tab, ALPHA, n_max), MCS_OK);
    assert_int_equal(tab.n_max, n_max);
    mcs_assert_close(mcs_tdist_table_get(&tab, 2), 14.089047, TABLE_TOL, 1.0, "n=2");
    mcs_assert_close(mcs_tdist_table_get(&tab, 513), 2.813131, TABLE_TOL, 1.0, "n=513");
    for (uint32_t n = 2; n <= n_max; n += (n < 100 ? 1 : 997)) {
        const double direct = quantile(2.0 * n - 2.0, ALPHA);
        mcs_assert_close(mcs_tdist_table_get(&tab, n), direct, EXACT_TOL, direct,
                         "table vs direct");
    }
    for (uint32_t n = 3; n <= n_max; n++)
        assert_true(tab.t[n] < tab.t[n - 1]);
    mcs_tdist_table_fini(&tab);
    assert_null(tab.t);
    mcs_tdist_table_fini(&tab);

    assert_int_equal(mcs_tdist_table_init(&tab, ALPHA, 1), MCS_ERR_INVALID_ARGUMENT);
    assert_null(tab.t);
    assert_int_equal(mcs_tdist_table_init(&tab, 1.5, 10), MCS_ERR_INVALID_ARGUMENT);
    assert_int_equal(mcs_tdist_table_init(&tab, ALPHA, MCS_TDIST_TABLE_MAX_N + 1), MCS_ERR_TOO_BIG);
    assert_int_equal(mcs_tdist_table_init(NULL, ALPHA, 10), MCS_ERR_MISSING_CONTEXT);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_algorithm_table), cmocka_unit_test(test_exact_values),
        cmocka_unit_test(test_textbook_tables), cmocka_unit_test(test_closed_forms),
        cmocka_unit_test(test_normal_quantile), cmocka_unit_test(test_monotonic),
        cmocka_unit_test(test_errors),          cmocka_unit_test(test_table),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
