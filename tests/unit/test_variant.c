/*
 * test_variant: lib/mcs_variant. Variant numbers travel on the wire and sit in checkpoints, so
 * each number and its canonical name are pinned here: a renumbered or renamed variant fails.
 * Also parsing (case-insensitive, round trip) and the answers for numbers out of range.
 */
#include "mcs_test.h"

#include <ctype.h>

#include "mcs_variant.h"

#define PINNED_COUNT 20 /* variants numbered so far; the list only grows */
#define NAME_BUF     32

struct pinned {
    int number; /* the value on the wire */
    enum mcs_variant v;
    const char *name;
};

static const struct pinned pinned[PINNED_COUNT] = {
    {0, MCS_VARIANT_NOISY, "noisy"},     {1, MCS_VARIANT_MOON, "moon"},
    {2, MCS_VARIANT_STATMC, "statmc"},   {3, MCS_VARIANT_M, "m"},
    {4, MCS_VARIANT_MC, "mc"},           {5, MCS_VARIANT_MCL, "mcl"},
    {6, MCS_VARIANT_ASM_M, "asm+m"},     {7, MCS_VARIANT_ASM_MC, "asm+mc"},
    {8, MCS_VARIANT_ASM_MCL, "asm+mcl"}, {9, MCS_VARIANT_ASN_MCL, "asn+mcl"},
    {10, MCS_VARIANT_MT1, "mt1"},        {11, MCS_VARIANT_MT2, "mt2"},
    {12, MCS_VARIANT_MT3, "mt3"},        {13, MCS_VARIANT_MT4, "mt4"},
    {14, MCS_VARIANT_MT5, "mt5"},        {15, MCS_VARIANT_MT1_JB, "mt1-jb"},
    {16, MCS_VARIANT_MT2_JB, "mt2-jb"},  {17, MCS_VARIANT_MT3_JB, "mt3-jb"},
    {18, MCS_VARIANT_MT4_JB, "mt4-jb"},  {19, MCS_VARIANT_MT5_JB, "mt5-jb"},
};

static void upper(const char *in, char out[NAME_BUF])
{
    size_t i = 0;
    for (; in[i] && i + 1 < NAME_BUF; i++)
        out[i] = (char)toupper((unsigned char)in[i]);
    out[i] = '\0';
}

static void test_numbers_pinned(void **state)
{
    (void)state;
    assert_int_equal(MCS_VARIANT_COUNT, PINNED_COUNT);
    for (int i = 0; i < PINNED_COUNT; i++) {
        const struct pinned *p = &pinned[i];
        if ((int)p->v != p->number)
            print_error("%s is %d, pinned %d\n", p->name, (int)p->v, p->number);
        assert_int_equal((int)p->v, p->number);
        assert_string_equal(mcs_variant_name((enum mcs_variant)p->number), p->name);
        assert_non_null(mcs_variant_info(p->v));
        assert_string_equal(mcs_variant_info(p->v)->name, p->name);
    }
}

static void test_parse_round_trip(void **state)
{
    (void)state;
    for (int i = 0; i < PINNED_COUNT; i++) {
        enum mcs_variant v = MCS_VARIANT_COUNT;
        char caps[NAME_BUF];
        assert_true(mcs_variant_parse(pinned[i].name, &v));
        assert_int_equal(v, pinned[i].v);
        upper(pinned[i].name, caps);
        v = MCS_VARIANT_COUNT;
        assert_true(mcs_variant_parse(caps, &v));
        assert_int_equal(v, pinned[i].v);
    }
    enum mcs_variant v = MCS_VARIANT_MOON;
    assert_false(mcs_variant_parse("mt6", &v));
    assert_false(mcs_variant_parse("", &v));
    assert_false(mcs_variant_parse(NULL, &v));
    assert_int_equal(v, MCS_VARIANT_MOON); /* untouched on failure */
}

static void test_out_of_range(void **state)
{
    (void)state;
    const enum mcs_variant bad[] = {MCS_VARIANT_COUNT, (enum mcs_variant) - 1,
                                    (enum mcs_variant)1000};
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        assert_null(mcs_variant_info(bad[i]));
        assert_string_equal(mcs_variant_name(bad[i]), "?");
        assert_false(mcs_variant_denoises_variance(bad[i]));
    }
}

static void test_denoises_variance(void **state)
{
    (void)state;
    assert_false(mcs_variant_denoises_variance(MCS_VARIANT_NOISY));
    assert_false(mcs_variant_denoises_variance(MCS_VARIANT_MOON));
    assert_false(mcs_variant_denoises_variance(MCS_VARIANT_M));
    assert_true(mcs_variant_denoises_variance(MCS_VARIANT_MC));
    assert_true(mcs_variant_denoises_variance(MCS_VARIANT_ASM_M));
    assert_true(mcs_variant_denoises_variance(MCS_VARIANT_MT5_JB));
    assert_true(mcs_variant_denoises_variance(MCS_VARIANT_ASN_MCL)); /* cascades */
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_numbers_pinned),
        cmocka_unit_test(test_parse_round_trip),
        cmocka_unit_test(test_out_of_range),
        cmocka_unit_test(test_denoises_variance),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
