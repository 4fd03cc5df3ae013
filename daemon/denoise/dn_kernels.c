/*
 * dn_kernels: the kernel table, the program composed from kernels/ (*.cl), and the typed host
 * wrappers (see dn_kernels.h).
 *
 * Divisions: the table; matching a pass to its configuration; composing and building the
 * program; pass tables; the wrappers (filter, disc, pad).
 */
#include "dn_kernels.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "dn_device.h"
#include "mcs_log.h"

#define RGB                 3
#define DEFINE_BYTES        512 /* one configuration's #define block */
#define PRELUDE_BYTES       512 /* the build-time constants */
#define PIXEL_LOCAL         64  /* work-group size of the per-pixel kernels (one JIT variant) */
#define STRIP_RUNS          8 /* filter runs per strip: 128 px, a window band of ≈0.7 MB (in L2) */
#define PROGRAM_STRINGS     (4 + 3 * DN_KERNELS_FILTERS)
#define BUILD_OPTIONS_BYTES 512
/*
 * -w: PoCL's compiler otherwise prints "N warnings generated." on the daemon's stderr at every
 * first build, all of them clang's note that float16 arguments change the ABI on a CPU without
 * AVX-512 (the kernels are whole programs: no ABI crosses a boundary). A genuine error still
 * fails the build and its log is printed.
 */
#define BASE_BUILD_OPTIONS "-cl-std=CL1.2 -w"

/*
 * The table: every filter configuration the variants' plans use (tests K, accumulated planes,
 * JB choice, min factor, Welch/Bonett limit). Variance passes accumulate each test's three
 * planes (L, MC's U) or only λ = 1's (U for adaptive sampling and the result EXR); mean passes
 * accumulate the image. A K = 1 pass never chooses by JB. The fused configurations run passes
 * U (λ = 1's three planes) and L (every test's) in one sweep (nacc2: L's planes).
 */
struct filter_config {
    const char *name;
    uint8_t nt, nacc, sel_jb, fac_min, nb, nacc2;
};

static const struct filter_config filter_table[DN_KERNELS_FILTERS] = {
    {"mcs_filter_var_k1_a3", 1, 3, 0, 0, 1, 0},   {"mcs_filter_var_k2_a3", 2, 3, 1, 0, 1, 0},
    {"mcs_filter_var_k2_a6", 2, 6, 1, 0, 1, 0},   {"mcs_filter_var_k4_a3", 4, 3, 1, 0, 1, 0},
    {"mcs_filter_var_k4_a12", 4, 12, 1, 0, 1, 0}, {"mcs_filter_var_k6_a3", 6, 3, 1, 0, 1, 0},
    {"mcs_filter_var_k6_a18", 6, 18, 1, 0, 1, 0}, {"mcs_filter_mean_moon", 1, 3, 0, 1, 0, 0},
    {"mcs_filter_mean_k1", 1, 3, 0, 1, 1, 0},     {"mcs_filter_mean_k2", 2, 3, 0, 1, 1, 0},
    {"mcs_filter_mean_k2_jb", 2, 3, 1, 1, 1, 0},  {"mcs_filter_mean_k4", 4, 3, 0, 1, 1, 0},
    {"mcs_filter_mean_k4_jb", 4, 3, 1, 1, 1, 0},  {"mcs_filter_mean_k6", 6, 3, 0, 1, 1, 0},
    {"mcs_filter_mean_k6_jb", 6, 3, 1, 1, 1, 0},  {"mcs_filter_var_ul_k1", 1, 3, 0, 0, 1, 3},
    {"mcs_filter_var_ul_k2", 2, 3, 1, 0, 1, 6}, {"mcs_filter_var_ul_k4", 4, 3, 1, 0, 1, 12},
    {"mcs_filter_var_ul_k6", 6, 3, 1, 0, 1, 18},
};

/* Matching a pass to its configuration */

/* Table index of pass ps, fused with ps2 (NULL: alone), or -1. */
static int config_index(const struct mcs_denoise_pass *ps, const struct mcs_denoise_pass *ps2)
{
    if (ps->kind == MCS_DENOISE_PASS_DISC)
        return -1;
    const uint32_t nacc2 = ps2 ? ps2->naccum : 0;
    const int sel_jb = ps->select == MCS_DENOISE_SELECT_JB;
    const int fac_min = ps->factor_mode == MCS_DENOISE_FACTOR_MIN;
    const int nb = ps->nb != 0.0f;
    if (nb && ps->nb != 1.0f)
        return -1;
    for (int i = 0; i < DN_KERNELS_FILTERS; i++) {
        const struct filter_config *c = &filter_table[i];
        if (c->nt == ps->ntests && c->nacc == ps->naccum && c->sel_jb == sel_jb &&
            c->fac_min == fac_min && c->nb == nb && c->nacc2 == nacc2)
            return i;
    }
    return -1;
}

int dn_kernels_filter_index(const struct mcs_denoise_pass *ps)
{
    return config_index(ps, NULL);
}

int dn_kernels_fused_index(const struct mcs_denoise_plan *plan, uint32_t q)
{
    if (!mcs_denoise_plan_fusable(plan, q))
        return -1;
    return config_index(&plan->pass[q], &plan->pass[q + 1]);
}

bool dn_kernels_fused_ready(const struct dn_kernels *kn, const struct mcs_denoise_plan *plan,
                            uint32_t q)
{
    const int i = dn_kernels_fused_index(plan, q);
    return i >= 0 && kn->filter[i] != NULL;
}

const char *dn_kernels_filter_name(int i)
{
    return i >= 0 && i < DN_KERNELS_FILTERS ? filter_table[i].name : "?";
}

/* Mark the configurations plan's passes run on (fusable pairs as one when `fuse` and the
 * table has it); MCS_ERR_UNSUPPORTED when the table lacks one. */
static mcs_result mark_passes(const struct mcs_denoise_plan *plan, enum mcs_variant v, bool fuse,
                              uint8_t used[DN_KERNELS_FILTERS], char err[MCS_ERR_LEN])
{
    for (uint32_t p = 0; p < plan->npasses; p++) {
        const struct mcs_denoise_pass *ps = &plan->pass[p];
        if (ps->kind == MCS_DENOISE_PASS_DISC)
            continue;
        const int f = fuse ? dn_kernels_fused_index(plan, p) : -1;
        if (f >= 0) {
            used[f] = 1;
            p++; /* pass p + 1 runs in the same kernel */
            continue;
        }
        const int i = dn_kernels_filter_index(ps);
        if (i < 0) {
            snprintf(err, MCS_ERR_LEN,
                     "variant %s: no kernel for a pass with K=%u, %u sums (dn_kernels.c table)",
                     mcs_variant_name(v), ps->ntests, ps->naccum);
            return MCS_ERR_UNSUPPORTED;
        }
        used[i] = 1;
    }
    return MCS_OK;
}

/* Mark the configurations of variant v's plan on one layout, and of its budget plan. */
static mcs_result mark_plan(enum mcs_variant v, const struct mcs_layout *layout,
                            const struct mcs_denoise_opts *opts, bool fuse,
                            uint8_t used[DN_KERNELS_FILTERS], char err[MCS_ERR_LEN])
{
    struct mcs_denoise_plan plan;
    mcs_result rc = mcs_denoise_plan_init(v, layout, opts, &plan);
    if (rc != MCS_OK) {
        dn_device_errf(err, "no plan for variant %s: %s", mcs_variant_name(v), mcs_strerror(rc));
        return rc;
    }
    rc = mark_passes(&plan, v, fuse, used, err);
    /* The budget's plan runs pass U alone (mcs_denoise_engine_variance). */
    if (rc == MCS_OK && mcs_denoise_plan_variance_only(&plan) == MCS_OK)
        rc = mark_passes(&plan, v, fuse, used, err);
    return rc;
}

/*
 * Mark every configuration variant v can need. A plan's passes depend on the file's layout
 * only through whether transform 0 carries M2 (then pass U can denoise the untransformed
 * variance, e.g. statmc or mt2 on an mt5 file), so both forms of v's own layout are marked.
 */
static mcs_result mark_variant(enum mcs_variant v, const struct mcs_denoise_opts *opts, bool fuse,
                               uint8_t used[DN_KERNELS_FILTERS], char err[MCS_ERR_LEN])
{
    struct mcs_layout layout;
    mcs_result rc = mcs_layout_for_variant(v, MCS_FEATURES_DEFAULT, &layout);
    if (rc == MCS_OK)
        rc = mark_plan(v, &layout, opts, fuse, used, err);
    if (rc != MCS_OK || v == MCS_VARIANT_NOISY || (layout.stats[0] & MCS_STAT_BIT(MCS_STAT_M2)))
        return rc;
    layout.stats[0] |= MCS_STATS_MEAN_M2;
    rc = mcs_layout_finish(&layout, err);
    return rc == MCS_OK ? mark_plan(v, &layout, opts, fuse, used, err) : rc;
}

/* Composing and building the program */

int dn_kernels_radius_offsets(uint32_t radius)
{
    const int r = (int)radius;
    int n = 0;
    for (int dy = -r; dy <= r; dy++)
        for (int dx = -r; dx <= r; dx++)
            n += dx * dx + dy * dy <= r * r;
    return n;
}

int dn_kernels_radius_slots(uint32_t r)
{
    return (dn_kernels_radius_offsets(r) + 1) / 2 * 2;
}

int dn_kernels_window_offsets(void)
{
    return dn_kernels_radius_offsets(MCS_DENOISE_RADIUS);
}

int dn_kernels_window_slots(void)
{
    return dn_kernels_radius_slots(MCS_DENOISE_RADIUS);
}

/* The build-time constants, from lib/mcs_denoise.h: one source of truth for both sides. */
static int prelude(char *buf, size_t size, uint32_t vec, uint32_t radius)
{
    return snprintf(buf, size,
                    "#define MCS_R %u\n#define MCS_NOFF2 %d\n#define MCS_VEC %u\n"
                    "#define MCS_NFEAT %d\n#define MCS_EXP_FLOOR (%.9g)\n",
                    radius, dn_kernels_radius_slots(radius), vec, MCS_DENOISE_MAX_FEATURES,
                    (double)MCS_DENOISE_EXP_FLOOR);
}

static const char undef_block[] = "#undef MCS_FNAME\n#undef MCS_NT\n#undef MCS_NACC\n"
                                  "#undef MCS_SEL_JB\n#undef MCS_FAC_MIN\n#undef MCS_NB\n"
                                  "#undef MCS_NACC2\n";

static int define_block(const struct filter_config *c, char *buf, size_t size)
{
    return snprintf(buf, size,
                    "#define MCS_FNAME %s\n#define MCS_NT %u\n#define MCS_NACC %u\n"
                    "#define MCS_SEL_JB %u\n#define MCS_FAC_MIN %u\n#define MCS_NB %u\n"
                    "#define MCS_NACC2 %u\n",
                    c->name, c->nt, c->nacc, c->sel_jb, c->fac_min, c->nb, c->nacc2);
}

static int source_index(const struct dn_sources *s, const char *name)
{
    for (unsigned i = 0; i < s->count; i++)
        if (strcmp(s->name[i], name) == 0)
            return (int)i;
    return -1;
}

/* The program: prelude, common.cl, pixel.cl, then filter.cl once per used configuration. */
struct program_text {
    const char *text[PROGRAM_STRINGS];
    size_t length[PROGRAM_STRINGS];
    unsigned count;
    char prelude[PRELUDE_BYTES];
    char defines[DN_KERNELS_FILTERS][DEFINE_BYTES];
};

static void program_add(struct program_text *pt, const char *text, size_t length)
{
    pt->text[pt->count] = text;
    pt->length[pt->count] = length;
    pt->count++;
}

static mcs_result compose(struct program_text *pt, const struct dn_sources *s,
                          const uint8_t used[DN_KERNELS_FILTERS], uint32_t vec, uint32_t radius,
                          char err[MCS_ERR_LEN])
{
    const int common = source_index(s, "common.cl");
    const int pixel = source_index(s, "pixel.cl");
    const int filter = source_index(s, "filter.cl");
    if (common < 0 || pixel < 0 || filter < 0) {
        dn_device_errf(err, "kernel sources lack common.cl, pixel.cl or filter.cl");
        return MCS_ERR_NOT_FOUND;
    }
    pt->count = 0;
    const int n = prelude(pt->prelude, sizeof pt->prelude, vec, radius);
    program_add(pt, pt->prelude, (size_t)n);
    program_add(pt, s->text[common], s->length[common]);
    program_add(pt, s->text[pixel], s->length[pixel]);
    for (int i = 0; i < DN_KERNELS_FILTERS; i++) {
        if (!used[i])
            continue;
        const int d = define_block(&filter_table[i], pt->defines[i], DEFINE_BYTES);
        program_add(pt, pt->defines[i], (size_t)d);
        program_add(pt, s->text[filter], s->length[filter]);
        program_add(pt, undef_block, sizeof undef_block - 1);
    }
    return MCS_OK;
}

static mcs_result create_kernel(struct dn_kernels *kn, const char *name, cl_kernel *out)
{
    mcs_result rc = MCS_OK;
    cl_int st = CL_SUCCESS;
    *out = clCreateKernel(kn->program, name, &st);
    DN_CHECK_ERR(st, name);
    return MCS_OK;
fail:
    *out = NULL;
    return rc;
}

static mcs_result create_kernels(struct dn_kernels *kn, const uint8_t used[DN_KERNELS_FILTERS])
{
    mcs_result rc = create_kernel(kn, "mcs_disc", &kn->disc);
    if (rc == MCS_OK)
        rc = create_kernel(kn, "mcs_pad", &kn->pad);
    for (int i = 0; i < DN_KERNELS_FILTERS && rc == MCS_OK; i++)
        if (used[i])
            rc = create_kernel(kn, filter_table[i].name, &kn->filter[i]);
    return rc;
}

/* Warm-up: PoCL compiles a kernel's work-group function at its first launch (0.1-0.5 s cold,
 * ECOSYSTEM.md §4). Launching every kernel once on a one-pixel dummy frame at start-up moves
 * that cost out of the first request. The dummy aliases every plane onto one zeroed buffer
 * (plane stride 0) large enough for a window around pixel (0, 0). */
#define WARM_PITCH   64 /* floats per dummy row: ≥ 2·R + MCS_DENOISE_VEC */
#define WARM_ROWS    (2 * MCS_DENOISE_RADIUS + 1)
#define WARM_FLOATS  (WARM_ROWS * WARM_PITCH + WARM_PITCH)
#define WARM_OFFSETS ((2 * MCS_DENOISE_RADIUS + 1) * (2 * MCS_DENOISE_RADIUS + 1))

static mcs_result pad_band(const struct dn_kernels *kn, const struct dn_frame *f, cl_mem planes,
                           uint32_t nplanes, cl_int bx0, cl_int by0, cl_int bw, cl_int bh);
static mcs_result filter_launch(const struct dn_kernels *kn, int i, const struct dn_frame *f,
                                cl_int centre_flags, cl_mem table, struct dn_rect r);

static mcs_result warm_buffer(struct dn_kernels *kn, size_t bytes, cl_mem *out)
{
    mcs_result rc = MCS_OK;
    cl_int st = CL_SUCCESS;
    *out = clCreateBuffer(kn->dev->context, CL_MEM_READ_WRITE, bytes, NULL, &st);
    DN_CHECK_ERR(st, "clCreateBuffer(warm-up)");
    const cl_uchar zero = 0;
    DN_CHECK(
        clEnqueueFillBuffer(kn->dev->queue, *out, &zero, sizeof zero, 0, bytes, 0, NULL, NULL));
    return MCS_OK;
fail:
    return rc;
}

static mcs_result warm_launches(struct dn_kernels *kn, const uint8_t used[DN_KERNELS_FILTERS],
                                const struct dn_frame *f, cl_mem table)
{
    const struct dn_rect one = {0, 0, 1, 1};
    struct mcs_denoise_pass ps;
    memset(&ps, 0, sizeof ps);
    mcs_result rc = MCS_OK;
    for (int i = 0; i < DN_KERNELS_FILTERS && rc == MCS_OK; i++)
        if (used[i])
            rc = filter_launch(kn, i, f, 0, table, one);
    ps.kind = MCS_DENOISE_PASS_DISC;
    ps.ntests = 1;
    if (rc == MCS_OK)
        rc = dn_kernels_disc(kn, f, &ps, table, one);
    if (rc == MCS_OK)
        rc = pad_band(kn, f, table, 1, -1, 0, 1, 1);
    return rc;
}

static mcs_result warm_up(struct dn_kernels *kn, const uint8_t used[DN_KERNELS_FILTERS])
{
    struct dn_frame f = {.pstride = 0,
                         .pitch = WARM_PITCH,
                         .origin = MCS_DENOISE_RADIUS * WARM_PITCH + MCS_DENOISE_RADIUS,
                         .width = 1,
                         .height = 1,
                         .xoff = MCS_DENOISE_RADIUS,
                         .pad = MCS_DENOISE_RADIUS};
    cl_mem table = NULL;
    mcs_result rc = warm_buffer(kn, WARM_FLOATS * sizeof(cl_float), &f.data);
    if (rc == MCS_OK)
        rc = warm_buffer(kn, sizeof(cl_uchar), &f.flags);
    if (rc == MCS_OK)
        rc = warm_buffer(kn, WARM_OFFSETS * sizeof(cl_float), &f.es);
    if (rc == MCS_OK)
        rc = warm_buffer(kn, WARM_OFFSETS * sizeof(cl_int), &f.delta);
    if (rc == MCS_OK)
        rc = warm_buffer(kn, DN_KERNELS_TABLE_MAX * sizeof(cl_int), &table);
    if (rc == MCS_OK)
        rc = warm_launches(kn, used, &f, table);
    if (rc == MCS_OK && clFinish(kn->dev->queue) != CL_SUCCESS)
        rc = MCS_ERR_CL_RUNTIME;
    const cl_mem all[] = {f.data, f.flags, f.es, f.delta, table};
    for (size_t i = 0; i < sizeof all / sizeof all[0]; i++)
        if (all[i])
            clReleaseMemObject(all[i]);
    return rc;
}

/* The filter's lanes per work-item: `want` when it is a width the kernels know, else 16.
 * Not the device's native width: on AVX2 (native 8) float16 is still faster, because each
 * work-item then runs two independent halves of its long dependent chains (exponential,
 * feature sum) side by side; measured on the Cornell box 1024², MCL passes, one thread:
 * float8 1.20x the CPU time of float16 (kernels/README.md, "Vector width"). */
static uint32_t kernel_vec(uint32_t want)
{
    return want == DN_KERNELS_VEC_NARROW ? DN_KERNELS_VEC_NARROW : DN_KERNELS_VEC_WIDE;
}

/* Compose, build, create and warm the program of the configurations in `used`. */
static mcs_result build_used(struct dn_kernels *kn, const uint8_t used[DN_KERNELS_FILTERS],
                             const char *kernel_dir, const char *extra_options,
                             char err[MCS_ERR_LEN]);

mcs_result dn_kernels_build(struct dn_kernels *kn, struct dn_device *dev, uint32_t variant_mask,
                            const struct mcs_denoise_opts *opts, bool fuse, const char *kernel_dir,
                            const char *extra_options, uint32_t vec, char err[MCS_ERR_LEN])
{
    memset(kn, 0, sizeof *kn);
    kn->dev = dev;
    kn->vec = kernel_vec(vec);
    kn->radius = MCS_DENOISE_RADIUS;
    uint8_t used[DN_KERNELS_FILTERS] = {0};
    for (int v = 0; v < MCS_VARIANT_COUNT; v++) {
        if (v == MCS_VARIANT_NOISY || !(variant_mask & (1u << v)))
            continue;
        mcs_result rc = mark_variant((enum mcs_variant)v, opts, fuse, used, err);
        if (rc != MCS_OK)
            return rc;
    }
    return build_used(kn, used, kernel_dir, extra_options, err);
}

/* Mark the configuration of adaptive variant v's budget pass on its own layout. */
static mcs_result mark_budget(enum mcs_variant v, const struct mcs_denoise_opts *opts,
                              uint8_t used[DN_KERNELS_FILTERS], char err[MCS_ERR_LEN])
{
    struct mcs_layout layout;
    struct mcs_denoise_plan plan;
    mcs_result rc = mcs_layout_for_variant(v, MCS_FEATURES_DEFAULT, &layout);
    if (rc == MCS_OK)
        rc = mcs_denoise_plan_init(v, &layout, opts, &plan);
    if (rc != MCS_OK) {
        dn_device_errf(err, "no plan for variant %s: %s", mcs_variant_name(v), mcs_strerror(rc));
        return rc;
    }
    return mcs_denoise_plan_variance_only(&plan) == MCS_OK
               ? mark_passes(&plan, v, false, used, err)
               : MCS_OK;
}

mcs_result dn_kernels_build_budget(struct dn_kernels *kn, struct dn_device *dev,
                                   uint32_t variant_mask, const struct mcs_denoise_opts *opts,
                                   uint32_t r, const char *kernel_dir, const char *extra_options,
                                   uint32_t vec, char err[MCS_ERR_LEN])
{
    memset(kn, 0, sizeof *kn);
    if (r < MCS_DENOISE_BUDGET_RADIUS_MIN || r > MCS_DENOISE_RADIUS) {
        dn_device_errf(err, "budget radius %u outside [%d, %d]", r,
                       MCS_DENOISE_BUDGET_RADIUS_MIN, MCS_DENOISE_RADIUS);
        return MCS_ERR_INVALID_ARGUMENT;
    }
    kn->dev = dev;
    kn->vec = kernel_vec(vec);
    kn->radius = r;
    uint8_t used[DN_KERNELS_FILTERS] = {0};
    for (int v = 0; v < MCS_VARIANT_COUNT; v++) {
        const struct mcs_variant_info *info = mcs_variant_info((enum mcs_variant)v);
        if (!(variant_mask & (1u << v)) || info->adaptive != MCS_ADAPTIVE_DENOISED)
            continue;
        mcs_result rc = mark_budget((enum mcs_variant)v, opts, used, err);
        if (rc != MCS_OK)
            return rc;
    }
    return build_used(kn, used, kernel_dir, extra_options, err);
}

static mcs_result build_used(struct dn_kernels *kn, const uint8_t used[DN_KERNELS_FILTERS],
                             const char *kernel_dir, const char *extra_options,
                             char err[MCS_ERR_LEN])
{
    struct dn_sources src;
    mcs_result rc = dn_sources_load(&src, kernel_dir, err);
    if (rc != MCS_OK)
        return rc;
    snprintf(kn->source_hash, sizeof kn->source_hash, "%s", src.hash);
    /* On the heap: 8 KB off the stacks, and the budget's program may build on a pool thread. */
    struct program_text *pt = malloc(sizeof *pt);
    rc = pt ? compose(pt, &src, used, kn->vec, kn->radius, err) : MCS_ERR_OUT_OF_MEMORY;
    char options[BUILD_OPTIONS_BYTES];
    snprintf(options, sizeof options, "%s%s%s", BASE_BUILD_OPTIONS, extra_options ? " " : "",
             extra_options ? extra_options : "");
    const double t0 = dn_device_now_ms();
    if (rc == MCS_OK)
        rc = dn_device_build(kn->dev, pt->count, pt->text, pt->length, options, &kn->program, err);
    free(pt);
    if (rc == MCS_OK)
        rc = create_kernels(kn, used);
    const double t1 = dn_device_now_ms();
    if (rc == MCS_OK)
        rc = warm_up(kn, used);
    kn->warm_ms = dn_device_now_ms() - t1;
    kn->build_ms = dn_device_now_ms() - t0;
    dn_sources_fini(&src);
    if (rc != MCS_OK)
        return rc;
    unsigned nbuilt = 0;
    for (int i = 0; i < DN_KERNELS_FILTERS; i++)
        nbuilt += used[i];
    mcs_log_debug("OpenCL program %s: %u filter configurations (%u lanes, radius %u) + 2 pixel "
                  "kernels in %.0f ms (%.0f ms of it the warm-up launches)",
                  kn->source_hash, nbuilt, kn->vec, kn->radius, kn->build_ms, kn->warm_ms);
    return MCS_OK;
}

void dn_kernels_release(struct dn_kernels *k)
{
    if (!k)
        return;
    for (int i = 0; i < DN_KERNELS_FILTERS; i++)
        if (k->filter[i])
            clReleaseKernel(k->filter[i]);
    if (k->disc)
        clReleaseKernel(k->disc);
    if (k->pad)
        clReleaseKernel(k->pad);
    if (k->program)
        clReleaseProgram(k->program);
    memset(k, 0, sizeof *k);
}

/* Pass tables */

static uint32_t filter_table_of(const struct mcs_denoise_plan *plan,
                                const struct mcs_denoise_pass *ps, cl_int *out, uint32_t cap)
{
    const uint32_t n = 2 + 4 * ps->ntests + 2 * ps->naccum;
    if (n > cap)
        return 0;
    uint32_t at = 0;
    out[at++] = plan->plane[MCS_DENOISE_P_FEAT][0];
    out[at++] = ps->factor;
    for (uint32_t k = 0; k < ps->ntests; k++)
        out[at++] = ps->value[k];
    for (uint32_t k = 0; k < ps->ntests; k++)
        out[at++] = ps->thresh[k];
    for (uint32_t k = 0; k < ps->ntests; k++)
        out[at++] = ps->jb[k] >= 0 ? ps->jb[k] : ps->value[k]; /* unread without JB choice */
    for (uint32_t k = 0; k < ps->ntests; k++)
        out[at++] = ps->cap[k];
    for (uint32_t q = 0; q < ps->naccum; q++)
        out[at++] = ps->accum_src[q];
    for (uint32_t q = 0; q < ps->naccum; q++)
        out[at++] = ps->accum_dst[q];
    return at;
}

uint32_t dn_kernels_pass_table(const struct mcs_denoise_plan *plan,
                               const struct mcs_denoise_pass *ps, cl_int *out, uint32_t cap)
{
    if (ps->kind != MCS_DENOISE_PASS_DISC)
        return filter_table_of(plan, ps, out, cap);
    const uint32_t n = 1 + 4 * ps->ntests;
    if (n > cap)
        return 0;
    uint32_t at = 0;
    out[at++] = ps->tn;
    for (uint32_t k = 0; k < ps->ntests; k++) {
        out[at++] = ps->s2t[k];
        out[at++] = ps->vden[k];
        out[at++] = ps->disc[k];
        out[at++] = ps->cap[k]; /* C: the guard bounds the cascade at C/2 */
    }
    return at;
}

uint32_t dn_kernels_fused_table(const struct mcs_denoise_plan *plan, uint32_t q, cl_int *out,
                                uint32_t cap)
{
    if (dn_kernels_fused_index(plan, q) < 0)
        return 0;
    const struct mcs_denoise_pass *b = &plan->pass[q + 1];
    uint32_t at = filter_table_of(plan, &plan->pass[q], out, cap);
    if (at == 0 || at + b->ntests + 2 * b->naccum > cap)
        return 0;
    for (uint32_t k = 0; k < b->ntests; k++)
        out[at++] = b->value[k];
    for (uint32_t i = 0; i < b->naccum; i++)
        out[at++] = b->accum_src[i];
    for (uint32_t i = 0; i < b->naccum; i++)
        out[at++] = b->accum_dst[i];
    return at;
}

uint32_t dn_kernels_pass_outputs(const struct mcs_denoise_pass *ps, cl_int *out, uint32_t cap)
{
    uint32_t at = 0;
    if (ps->kind == MCS_DENOISE_PASS_DISC) {
        for (uint32_t k = 0; k < ps->ntests; k++)
            for (int32_t c = 0; c < RGB && at < cap; c++)
                out[at++] = ps->disc[k] + c;
        return at;
    }
    for (uint32_t q = 0; q < ps->naccum && at < cap; q++)
        out[at++] = ps->accum_dst[q];
    return at;
}

/* The wrappers */

/* Kernel arguments in order: each wrapper lists its kernel's signature once. */
struct kernel_arg {
    size_t size;
    const void *value;
};
#define ARG(v)                                                                                     \
    {                                                                                              \
        sizeof(v), &(v)                                                                            \
    }
#define NARGS(a) ((cl_uint)(sizeof(a) / sizeof((a)[0])))

static mcs_result launch(const struct dn_kernels *kn, cl_kernel kernel,
                         const struct kernel_arg *args, cl_uint nargs, cl_uint dims,
                         const size_t *global, const size_t *local)
{
    mcs_result rc = MCS_OK;
    for (cl_uint i = 0; i < nargs; i++)
        DN_CHECK(clSetKernelArg(kernel, i, args[i].size, args[i].value));
    DN_CHECK(
        clEnqueueNDRangeKernel(kn->dev->queue, kernel, dims, NULL, global, local, 0, NULL, NULL));
    return MCS_OK;
fail:
    return rc;
}

static size_t round_up(size_t v, size_t m)
{
    return (v + m - 1) / m * m;
}

/* Enqueue filter configuration i over the centres of r. */
static mcs_result filter_launch(const struct dn_kernels *kn, int i, const struct dn_frame *f,
                                cl_int centre_flags, cl_mem table, struct dn_rect r)
{
    if (i < 0 || !kn->filter[i])
        return MCS_ERR_UNSUPPORTED;
    if (r.x1 <= r.x0 || r.y1 <= r.y0)
        return MCS_OK;
    const cl_int rx0 = (cl_int)r.x0, ry0 = (cl_int)r.y0, rx1 = (cl_int)r.x1;
    const struct kernel_arg args[] = {
        ARG(f->data),  ARG(table),    ARG(f->pstride),  ARG(f->pitch), ARG(f->origin),
        ARG(rx0),      ARG(ry0),      ARG(rx1),         ARG(f->es),    ARG(f->delta),
        ARG(f->flags), ARG(f->width), ARG(centre_flags)};
    /* One work-item per kn->vec centres; work-groups of STRIP_RUNS items, one strip row
     * each, strips swept top to bottom. Always that local size (unused items return at
     * once): PoCL compiles one variant per local size. */
    const size_t runs = (r.x1 - r.x0 + kn->vec - 1) / kn->vec;
    const size_t global[3] = {STRIP_RUNS, r.y1 - r.y0, (runs + STRIP_RUNS - 1) / STRIP_RUNS};
    const size_t local[3] = {STRIP_RUNS, 1, 1};
    return launch(kn, kn->filter[i], args, NARGS(args), 3, global, local);
}

mcs_result dn_kernels_filter(const struct dn_kernels *kn, const struct dn_frame *f,
                             const struct mcs_denoise_pass *ps, cl_mem table, struct dn_rect r)
{
    return filter_launch(kn, dn_kernels_filter_index(ps), f, ps->centre_flags, table, r);
}

mcs_result dn_kernels_filter_fused(const struct dn_kernels *kn, const struct dn_frame *f,
                                   const struct mcs_denoise_plan *plan, uint32_t q, cl_mem table,
                                   struct dn_rect r)
{
    return filter_launch(kn, dn_kernels_fused_index(plan, q), f, plan->pass[q].centre_flags, table,
                         r);
}

mcs_result dn_kernels_disc(const struct dn_kernels *kn, const struct dn_frame *f,
                           const struct mcs_denoise_pass *ps, cl_mem table, struct dn_rect r)
{
    if (r.x1 <= r.x0 || r.y1 <= r.y0 || ps->ntests == 0)
        return MCS_OK;
    const cl_int rx0 = (cl_int)r.x0, ry0 = (cl_int)r.y0, nx = (cl_int)(r.x1 - r.x0);
    const cl_int count = nx * (cl_int)(r.y1 - r.y0);
    const struct kernel_arg args[] = {ARG(f->data),  ARG(table),     ARG(f->pstride),
                                      ARG(f->pitch), ARG(f->origin), ARG(rx0),
                                      ARG(ry0),      ARG(nx),        ARG(count)};
    const size_t global[2] = {round_up((size_t)count, PIXEL_LOCAL), ps->ntests};
    const size_t local[2] = {PIXEL_LOCAL, 1};
    return launch(kn, kn->disc, args, NARGS(args), 2, global, local);
}

/* One padding band: cells [bx0, bx0 + bw) × [by0, by0 + bh), image coordinates. */
static mcs_result pad_band(const struct dn_kernels *kn, const struct dn_frame *f, cl_mem planes,
                           uint32_t nplanes, cl_int bx0, cl_int by0, cl_int bw, cl_int bh)
{
    if (bw <= 0 || bh <= 0)
        return MCS_OK;
    const cl_int count = bw * bh;
    const struct kernel_arg args[] = {ARG(f->data),   ARG(planes),   ARG(f->pstride), ARG(f->pitch),
                                      ARG(f->origin), ARG(f->width), ARG(f->height),  ARG(bx0),
                                      ARG(by0),       ARG(bw),       ARG(count)};
    const size_t global[2] = {round_up((size_t)count, PIXEL_LOCAL), nplanes};
    const size_t local[2] = {PIXEL_LOCAL, 1};
    return launch(kn, kn->pad, args, NARGS(args), 2, global, local);
}
mcs_result dn_kernels_pad(const struct dn_kernels *kn, const struct dn_frame *f, cl_mem planes,
                          uint32_t nplanes, struct dn_rect r)
{
    if (nplanes == 0 || r.x1 <= r.x0 || r.y1 <= r.y0)
        return MCS_OK;
    const cl_int w = f->width, h = f->height;
    const cl_int right = f->pitch - f->xoff - w; /* padding columns right of the image */
    /* Cells of the rows above/below span the rectangle's columns and, at a border, the
     * padding columns beyond it; the side bands span the rectangle's rows. */
    const cl_int cx0 = r.x0 == 0 ? -f->xoff : (cl_int)r.x0;
    const cl_int cx1 = r.x1 == (uint32_t)w ? w + right : (cl_int)r.x1;
    const cl_int ry0 = (cl_int)r.y0, rh = (cl_int)(r.y1 - r.y0);
    mcs_result rc = MCS_OK;
    if (r.y0 == 0)
        rc = pad_band(kn, f, planes, nplanes, cx0, -f->pad, cx1 - cx0, f->pad);
    if (rc == MCS_OK && r.y1 == (uint32_t)h)
        rc = pad_band(kn, f, planes, nplanes, cx0, h, cx1 - cx0, f->pad);
    if (rc == MCS_OK && r.x0 == 0)
        rc = pad_band(kn, f, planes, nplanes, -f->xoff, ry0, f->xoff, rh);
    if (rc == MCS_OK && r.x1 == (uint32_t)w)
        rc = pad_band(kn, f, planes, nplanes, w, ry0, right, rh);
    return rc;
}
