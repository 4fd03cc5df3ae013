/*
 * mcs_denoise_plan: the pipeline of each variant (lib/mcs_denoise.h): which transforms are
 * tested, which planes pack writes, which passes run and what each reads and writes.
 *
 * Everything variant-specific of the denoiser is decided here, once, from the variant table
 * (mcs_variant.h); pack (mcs_denoise_pack.c) fills the planes the plan names and the filter
 * (mcs_denoise_filter.c) runs the passes without knowing which variant it serves. Planes that
 * hold the same numbers are aliased rather than packed twice (e.g. the mean test's σ² is the
 * variance pass's s² for M and MC, and the λ = 1 test's mean is the untransformed mean).
 */
#include "mcs_denoise.h"

#include <string.h>

#define RGB             3 /* planes of a 3-channel role */
#define LAMBDA_IDENTITY 1 /* Box-Cox λ of the untransformed statistics */

/** Planes [at, at + count) become role (role, k). Returns the first plane. */
static int32_t plane_new(struct mcs_denoise_plan *p, enum mcs_denoise_role role, uint32_t k,
                         uint32_t count)
{
    const int32_t at = (int32_t)p->nplanes;
    p->plane[role][k] = at;
    p->nplanes += count;
    return at;
}

static void plane_alias(struct mcs_denoise_plan *p, enum mcs_denoise_role role, uint32_t k,
                        int32_t plane)
{
    p->plane[role][k] = plane;
}

static bool t0_has_m2(const struct mcs_layout *l)
{
    return (l->stats[0] & MCS_STAT_BIT(MCS_STAT_M2)) != 0;
}

/** Which statistics-derived planes the passes need (the decisions of §4.4, §5.1, §8.1). */
struct needs {
    bool mean;      /* a mean pass runs */
    bool cascade;   /* the mean test takes max(noisy, denoised) variance */
    bool lev;       /* LEV-corrected variances (pass L, s²_LEV in the mean test) */
    bool var_accum; /* pass U averages every test's s² (cascade without LEV: MC) */
    bool jb;        /* a JB choice among K > 1 transforms happens somewhere */
};

static void plan_flags(struct mcs_denoise_plan *p, const struct mcs_layout *l,
                       const struct mcs_denoise_opts *o, struct needs *nd)
{
    const struct mcs_variant_info *info = p->info;
    nd->mean = info->mean_test != MCS_MEAN_TEST_NONE;
    nd->cascade = nd->mean && info->cascade;
    nd->lev = nd->mean && info->lev;
    nd->var_accum = nd->cascade && !nd->lev;
    p->adaptive = info->adaptive != MCS_ADAPTIVE_NONE;
    /* Moon's one-sided test is its own guard (a neighbour never widens the centre's
     * interval; a firefly centre is averaged away in its own pixel only): unchanged. */
    p->guard = nd->mean && info->mean_test != MCS_MEAN_TEST_MOON && !(o && o->guard_off);
    p->pass_l = nd->cascade && nd->lev;
    /* Pass U: for MC's cascade; for ASM's budget (§7.2 uses varD of λ = 1); or on request
     * for the result EXR. Without an untransformed M2 there is nothing it could output. */
    const bool want_var1 = info->adaptive == MCS_ADAPTIVE_DENOISED || (o && o->variance_out);
    p->pass_u = nd->mean && (nd->var_accum || (want_var1 && t0_has_m2(l)));
    p->var_denoised = p->pass_u && t0_has_m2(l);
    const bool jb_mean = info->mean_test == MCS_MEAN_TEST_JB;
    nd->jb = p->ntests > 1 && (p->pass_u || p->pass_l || jb_mean);
}

/* Input planes of one test k (§4.2-§4.4, §5.1). */
static void plan_test_inputs(struct mcs_denoise_plan *p, const struct needs *nd, uint32_t k)
{
    if (nd->jb)
        plane_new(p, MCS_DENOISE_P_JB, k, 1);
    if (p->pass_u)
        plane_new(p, MCS_DENOISE_P_LNS2, k, RGB);
    if (p->pass_l)
        plane_new(p, MCS_DENOISE_P_LNS2L, k, RGB);
    if (p->pass_u || p->pass_l)
        plane_new(p, MCS_DENOISE_P_Q, k, RGB);
    if (nd->mean && p->guard)
        plane_new(p, MCS_DENOISE_P_DCAP, k, RGB);
    else
        plane_alias(p, MCS_DENOISE_P_DCAP, k, p->plane[MCS_DENOISE_P_NOCAP][0]);
    if ((p->pass_u || p->pass_l) && p->guard)
        plane_new(p, MCS_DENOISE_P_QCAP, k, RGB);
    else
        plane_alias(p, MCS_DENOISE_P_QCAP, k, p->plane[MCS_DENOISE_P_NOCAP][0]);
    if (nd->var_accum || (nd->mean && !nd->lev))
        plane_new(p, MCS_DENOISE_P_VAR, k, RGB);
    if (p->pass_l || nd->lev)
        plane_new(p, MCS_DENOISE_P_VARL, k, RGB);
    if (!nd->mean)
        return;
    /* σ² of the mean test before the cascade: s²_LEV for the MCL family, else s² (§5.1). */
    plane_alias(p, MCS_DENOISE_P_S2T, k,
                p->plane[nd->lev ? MCS_DENOISE_P_VARL : MCS_DENOISE_P_VAR][k]);
    const bool johnson = p->info->mean_test == MCS_MEAN_TEST_STATMC;
    if (p->lambda[k] == LAMBDA_IDENTITY && !johnson)
        plane_alias(p, MCS_DENOISE_P_MVAL, k, p->plane[MCS_DENOISE_P_MU][0]);
    else
        plane_new(p, MCS_DENOISE_P_MVAL, k, RGB);
}

static void plan_inputs(struct mcs_denoise_plan *p, const struct mcs_layout *l,
                        const struct needs *nd)
{
    if (nd->mean) {
        plane_new(p, MCS_DENOISE_P_FACTOR_MEAN, 0, 1);
        plane_new(p, MCS_DENOISE_P_TN, 0, 1);
        p->nfeat = ((l->features & MCS_FEATURE_ALBEDO) ? RGB : 0) +
                   ((l->features & MCS_FEATURE_NORMAL) ? RGB : 0);
        if (p->nfeat)
            plane_new(p, MCS_DENOISE_P_FEAT, 0, p->nfeat);
    }
    if (p->pass_u || p->pass_l)
        plane_new(p, MCS_DENOISE_P_FACTOR_VAR, 0, 1);
    plane_new(p, MCS_DENOISE_P_MU, 0, RGB);
    /* Without the guard every cap role aliases one plane of NO_CAP. */
    if (nd->mean && !p->guard)
        plane_new(p, MCS_DENOISE_P_NOCAP, 0, RGB);
    for (uint32_t k = 0; k < p->ntests; k++)
        plan_test_inputs(p, nd, k);
    const int32_t k1 = p->test_identity;
    if (k1 >= 0 && p->plane[MCS_DENOISE_P_VAR][k1] >= 0)
        plane_alias(p, MCS_DENOISE_P_VAR1, 0, p->plane[MCS_DENOISE_P_VAR][k1]);
    else
        plane_new(p, MCS_DENOISE_P_VAR1, 0, RGB);
    p->ninput = p->nplanes;
}

static void plan_work(struct mcs_denoise_plan *p, const struct needs *nd)
{
    for (uint32_t k = 0; k < p->ntests; k++) {
        if (p->pass_u && nd->var_accum)
            plane_new(p, MCS_DENOISE_P_VARD, k, RGB);
        if (p->pass_l)
            plane_new(p, MCS_DENOISE_P_VARCD, k, RGB);
        if (nd->mean)
            plane_new(p, MCS_DENOISE_P_DISC, k, RGB);
    }
    const int32_t k1 = p->test_identity;
    if (p->pass_u && k1 >= 0 && p->plane[MCS_DENOISE_P_VARD][k1] >= 0)
        plane_alias(p, MCS_DENOISE_P_VARD1, 0, p->plane[MCS_DENOISE_P_VARD][k1]);
    else if (p->pass_u)
        plane_new(p, MCS_DENOISE_P_VARD1, 0, RGB);
    if (nd->mean)
        plane_new(p, MCS_DENOISE_P_OUT, 0, RGB);
}

static void pass_accum(struct mcs_denoise_pass *ps, int32_t src, int32_t dst)
{
    for (uint32_t c = 0; c < RGB; c++) {
        ps->accum_src[ps->naccum] = src + (int32_t)c;
        ps->accum_dst[ps->naccum] = dst + (int32_t)c;
        ps->naccum++;
    }
}

static struct mcs_denoise_pass *pass_new(struct mcs_denoise_plan *p,
                                         enum mcs_denoise_pass_kind kind, uint32_t margin)
{
    struct mcs_denoise_pass *ps = &p->pass[p->npasses];
    memset(ps, 0, sizeof *ps);
    ps->kind = kind;
    ps->nb = 1.0f;
    ps->tn = -1;
    for (uint32_t k = 0; k < MCS_DENOISE_MAX_TESTS; k++) {
        ps->value[k] = ps->thresh[k] = ps->cap[k] = ps->jb[k] = -1;
        ps->s2t[k] = ps->vden[k] = ps->disc[k] = -1;
    }
    p->margin[p->npasses] = margin;
    p->npasses++;
    return ps;
}

/* Tests of a filter pass: value role against threshold role capped by the cap role (the
 * guard), one per transform, combined by `select` (a JB choice needs JB planes; with K = 1 it
 * is the same as SELECT_ALL). */
static void pass_tests(const struct mcs_denoise_plan *p, struct mcs_denoise_pass *ps,
                       enum mcs_denoise_role value, enum mcs_denoise_role thresh,
                       enum mcs_denoise_role cap, enum mcs_denoise_select select)
{
    ps->ntests = p->ntests;
    ps->select = p->ntests > 1 ? select : MCS_DENOISE_SELECT_ALL;
    for (uint32_t k = 0; k < p->ntests; k++) {
        ps->value[k] = p->plane[value][k];
        ps->thresh[k] = p->plane[thresh][k];
        ps->cap[k] = p->plane[cap][k];
        if (ps->select == MCS_DENOISE_SELECT_JB)
            ps->jb[k] = p->plane[MCS_DENOISE_P_JB][k];
    }
}

/* Variance pass U or L (§4.4): JB choice of λ*, Bonett on λ*, one weight w' for all sums,
 * (n_i − 1) factors under adaptive sampling; a centre with n < 3 keeps its s². */
static struct mcs_denoise_pass *plan_var_pass(struct mcs_denoise_plan *p,
                                              enum mcs_denoise_pass_kind kind,
                                              enum mcs_denoise_role lns2, uint32_t margin)
{
    struct mcs_denoise_pass *ps = pass_new(p, kind, margin);
    pass_tests(p, ps, lns2, MCS_DENOISE_P_Q, MCS_DENOISE_P_QCAP, MCS_DENOISE_SELECT_JB);
    ps->factor = p->plane[MCS_DENOISE_P_FACTOR_VAR][0];
    ps->factor_mode = MCS_DENOISE_FACTOR_NEIGHBOUR;
    ps->centre_flags =
        MCS_DENOISE_FLAG_NONFINITE | MCS_DENOISE_FLAG_NO_VAR | MCS_DENOISE_FLAG_FALLBACK;
    return ps;
}

static void plan_passes(struct mcs_denoise_plan *p, const struct needs *nd)
{
    const uint32_t r = MCS_DENOISE_RADIUS;
    const uint32_t cascade_margin = nd->cascade ? r : 0;
    if (p->pass_u) {
        struct mcs_denoise_pass *u =
            plan_var_pass(p, MCS_DENOISE_PASS_VAR_U, MCS_DENOISE_P_LNS2, cascade_margin);
        for (uint32_t k = 0; k < p->ntests && nd->var_accum; k++)
            pass_accum(u, p->plane[MCS_DENOISE_P_VAR][k], p->plane[MCS_DENOISE_P_VARD][k]);
        const int32_t k1 = p->test_identity;
        if (!(nd->var_accum && k1 >= 0))
            pass_accum(u, p->plane[MCS_DENOISE_P_VAR1][0], p->plane[MCS_DENOISE_P_VARD1][0]);
    }
    if (p->pass_l) {
        struct mcs_denoise_pass *l =
            plan_var_pass(p, MCS_DENOISE_PASS_VAR_L, MCS_DENOISE_P_LNS2L, cascade_margin);
        for (uint32_t k = 0; k < p->ntests; k++)
            pass_accum(l, p->plane[MCS_DENOISE_P_VARL][k], p->plane[MCS_DENOISE_P_VARCD][k]);
    }
    if (!nd->mean)
        return;
    struct mcs_denoise_pass *d = pass_new(p, MCS_DENOISE_PASS_DISC, r);
    d->ntests = p->ntests;
    d->tn = p->plane[MCS_DENOISE_P_TN][0];
    const enum mcs_denoise_role den = nd->lev ? MCS_DENOISE_P_VARCD : MCS_DENOISE_P_VARD;
    for (uint32_t k = 0; k < p->ntests; k++) {
        d->s2t[k] = p->plane[MCS_DENOISE_P_S2T][k];
        d->vden[k] = nd->cascade ? p->plane[den][k] : -1;
        d->disc[k] = p->plane[MCS_DENOISE_P_DISC][k];
        d->cap[k] = p->plane[MCS_DENOISE_P_DCAP][k]; /* the guard's bound on the cascade */
    }
    struct mcs_denoise_pass *m = pass_new(p, MCS_DENOISE_PASS_MEAN, 0);
    const bool jb = p->info->mean_test == MCS_MEAN_TEST_JB;
    pass_tests(p, m, MCS_DENOISE_P_MVAL, MCS_DENOISE_P_DISC, MCS_DENOISE_P_DCAP,
               jb ? MCS_DENOISE_SELECT_JB : MCS_DENOISE_SELECT_ALL);
    /* Moon: |μ_i − μ_j| against the centre's interval only (§6). */
    m->nb = p->info->mean_test == MCS_MEAN_TEST_MOON ? 0.0f : 1.0f;
    m->factor = p->plane[MCS_DENOISE_P_FACTOR_MEAN][0];
    m->factor_mode = MCS_DENOISE_FACTOR_MIN;
    m->centre_flags =
        MCS_DENOISE_FLAG_NONFINITE | MCS_DENOISE_FLAG_NO_MEAN | MCS_DENOISE_FLAG_FALLBACK;
    pass_accum(m, p->plane[MCS_DENOISE_P_MU][0], p->plane[MCS_DENOISE_P_OUT][0]);
    p->halo = r + cascade_margin;
}

/*
 * The guard's untransformed test for StatMC (lib/DENOISE.md "Guard"): its one transform, the
 * square root, compresses a firefly F to √F, and at n = 4 no interval test on it separates a
 * dark pixel from a neighbour with one bright sample; the λ = 1 test with its cap does. Added
 * (SELECT_ALL) when the guard is on and the layout carries λ = 1 with its M2.
 */
static void plan_guard_identity(struct mcs_denoise_plan *p, const struct mcs_layout *l,
                                const struct mcs_denoise_opts *o)
{
    const int t = mcs_layout_find_lambda(l, LAMBDA_IDENTITY);
    if ((o && o->guard_off) || p->info->mean_test != MCS_MEAN_TEST_STATMC ||
        p->test_identity >= 0 || t < 0 || !(l->stats[t] & MCS_STAT_BIT(MCS_STAT_M2)) ||
        p->ntests >= MCS_DENOISE_MAX_TESTS)
        return;
    p->lambda[p->ntests] = LAMBDA_IDENTITY;
    p->transform[p->ntests] = (uint32_t)t;
    p->test_identity = (int32_t)p->ntests++;
}

static mcs_result plan_tests(struct mcs_denoise_plan *p, const struct mcs_layout *l)
{
    p->ntests = p->info->mean_test == MCS_MEAN_TEST_NONE ? 0 : p->info->nlambdas;
    if (p->ntests > MCS_DENOISE_MAX_TESTS)
        return MCS_ERR_UNSUPPORTED;
    p->test_identity = -1;
    for (uint32_t k = 0; k < p->ntests; k++) {
        const int t = mcs_layout_find_lambda(l, p->info->lambdas[k]);
        if (t < 0)
            return MCS_ERR_LAYOUT;
        p->lambda[k] = p->info->lambdas[k];
        p->transform[k] = (uint32_t)t;
        if (p->lambda[k] == LAMBDA_IDENTITY)
            p->test_identity = (int32_t)k;
    }
    return MCS_OK;
}

mcs_result mcs_denoise_plan_init(enum mcs_variant v, const struct mcs_layout *layout,
                                 const struct mcs_denoise_opts *opts, struct mcs_denoise_plan *out)
{
    const struct mcs_variant_info *info = mcs_variant_info(v);
    if (!info || !layout || !out)
        return MCS_ERR_INVALID_ARGUMENT;
    memset(out, 0, sizeof *out);
    memset(out->plane, 0xff, sizeof out->plane); /* every role -1 */
    if (!mcs_layout_serves(layout, v))
        return MCS_ERR_LAYOUT;
    out->variant = v;
    out->info = info;
    mcs_result rc = plan_tests(out, layout);
    if (rc != MCS_OK)
        return rc;
    plan_guard_identity(out, layout, opts);
    struct needs nd;
    plan_flags(out, layout, opts, &nd);
    plan_inputs(out, layout, &nd);
    plan_work(out, &nd);
    plan_passes(out, &nd);
    out->radius = MCS_DENOISE_RADIUS;
    return MCS_OK;
}

mcs_result mcs_denoise_plan_variance_only(struct mcs_denoise_plan *p)
{
    if (!p || !p->info)
        return MCS_ERR_INVALID_ARGUMENT;
    if (p->info->adaptive != MCS_ADAPTIVE_DENOISED)
        return MCS_ERR_UNSUPPORTED;
    if (!p->var_denoised || p->npasses == 0 || p->pass[0].kind != MCS_DENOISE_PASS_VAR_U)
        return MCS_ERR_LAYOUT;
    /* Pass U is the plan's first pass whenever it runs (plan_passes). */
    for (uint32_t q = 1; q < p->npasses; q++) {
        memset(&p->pass[q], 0, sizeof p->pass[q]);
        p->margin[q] = 0;
    }
    p->npasses = 1;
    p->margin[0] = 0;
    p->halo = p->radius;
    return MCS_OK;
}

mcs_result mcs_denoise_packed_window(struct mcs_denoise_packed *pk, uint32_t r)
{
    if (!pk || r < MCS_DENOISE_BUDGET_RADIUS_MIN || r > MCS_DENOISE_RADIUS ||
        pk->plan.npasses != 1 || pk->plan.pass[0].kind != MCS_DENOISE_PASS_VAR_U ||
        !pk->es || !pk->off_dx || !pk->off_dy)
        return MCS_ERR_INVALID_ARGUMENT;
    /* A subset of pack's offsets in pack's order: the sums add the kept terms as before. */
    const int32_t r2 = (int32_t)(r * r);
    uint32_t n = 0;
    for (uint32_t o = 0; o < pk->noffsets; o++) {
        const int32_t dx = pk->off_dx[o], dy = pk->off_dy[o];
        if (dx * dx + dy * dy > r2)
            continue;
        pk->off_dx[n] = dx;
        pk->off_dy[n] = dy;
        pk->es[n] = pk->es[o];
        n++;
    }
    pk->noffsets = n;
    pk->plan.radius = r;
    pk->plan.halo = r;
    return MCS_OK;
}

/* Whether ps writes plane `plane`. */
static bool pass_writes(const struct mcs_denoise_pass *ps, int32_t plane)
{
    for (uint32_t q = 0; q < ps->naccum; q++)
        if (ps->accum_dst[q] == plane)
            return true;
    return false;
}

/* Whether any of the RGB planes from `first` is written by ps. */
static bool pass_writes_rgb(const struct mcs_denoise_pass *ps, int32_t first)
{
    for (int32_t c = 0; c < RGB; c++)
        if (pass_writes(ps, first + c))
            return true;
    return false;
}

/* The shared inputs of the two passes: tests, selection, limits, factor, flags. */
static bool pass_same_shared(const struct mcs_denoise_pass *a, const struct mcs_denoise_pass *b)
{
    if (a->ntests != b->ntests || a->select != b->select || a->nb != b->nb ||
        a->factor != b->factor || a->factor_mode != b->factor_mode ||
        a->centre_flags != b->centre_flags)
        return false;
    for (uint32_t k = 0; k < a->ntests; k++)
        if (a->thresh[k] != b->thresh[k] || a->cap[k] != b->cap[k] || a->jb[k] != b->jb[k])
            return false;
    return true;
}

/* Whether b reads or writes a plane a writes, or writes one a reads (RGB triples and JB). */
static bool pass_depends(const struct mcs_denoise_pass *a, const struct mcs_denoise_pass *b)
{
    for (uint32_t k = 0; k < a->ntests; k++)
        if (pass_writes_rgb(a, b->value[k]) || pass_writes_rgb(b, a->value[k]) ||
            pass_writes_rgb(a, a->thresh[k]) || pass_writes_rgb(a, a->cap[k]) ||
            pass_writes_rgb(b, a->thresh[k]) || pass_writes_rgb(b, a->cap[k]) ||
            pass_writes(a, a->jb[k]) || pass_writes(b, a->jb[k]))
            return true;
    if (pass_writes(a, a->factor) || pass_writes(b, a->factor))
        return true;
    for (uint32_t q = 0; q < b->naccum; q++)
        if (pass_writes(a, b->accum_src[q]) || pass_writes(a, b->accum_dst[q]))
            return true;
    for (uint32_t q = 0; q < a->naccum; q++)
        if (pass_writes(b, a->accum_src[q]))
            return true;
    return false;
}

bool mcs_denoise_plan_fusable(const struct mcs_denoise_plan *p, uint32_t q)
{
    if (!p || q + 1 >= p->npasses)
        return false;
    const struct mcs_denoise_pass *a = &p->pass[q], *b = &p->pass[q + 1];
    const bool filters = a->kind != MCS_DENOISE_PASS_DISC && b->kind != MCS_DENOISE_PASS_DISC;
    return filters && p->margin[q] == p->margin[q + 1] && pass_same_shared(a, b) &&
           !pass_depends(a, b);
}
