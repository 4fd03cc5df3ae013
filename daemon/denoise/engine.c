/*
 * engine: device selection, and the per-variant pipeline driven tile by tile on either
 * backend (see engine.h).
 *
 * The driver is shared: for each tile, each pass of the plan runs on the tile widened by the
 * pass's margin (clipped to the image), then the padding it wrote is refilled; the outputs are
 * read at the end. The reference backend runs mcs_denoise_ref_pass; the OpenCL backend
 * enqueues the matching kernels on the packed planes in place (CL_MEM_USE_HOST_PTR: PoCL's
 * CPU device reads them without a copy) and maps them back once.
 *
 * Divisions: device strings; create/destroy; the OpenCL frame; the tile driver; outputs; run.
 */
#include "engine.h"

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "dn_device.h"
#include "dn_kernels.h"
#include "mcs_log.h"

#define SECONDS_PER_MS 1e-3

enum engine_kind {
    ENGINE_AUTO = 0,
    ENGINE_OPENCL,
    ENGINE_CPU,
};

struct mcs_denoise_engine {
    struct mcs_denoise_engine_info info;
    struct mcs_denoise_opts dopts; /* options of every plan this engine runs */
    uint32_t variants;             /* what the program was built for */
    uint32_t tile;                 /* px; 0 = whole frame */
    bool fuse;                     /* fusable pass pairs in one sweep (both backends) */
    struct dn_device *dev;         /* NULL: the C reference (heap: the notify callback
                                      holds its address) */
    struct dn_kernels kern;        /* the program on dev (zeroed without one) */
    uint32_t budget_radius;        /* window radius of the budget's pass U */
    struct dn_kernels budget_kern; /* its program on dev when smaller than the image's
                                      (built on first use; zeroed otherwise) */
    char *kernel_dir;              /* copies of the options', for that build (NULL: none) */
    char *build_options;
    uint32_t kernel_vec;
};

/* Copy src into dst[size], cut short when longer. */
static void str_copy(char *dst, size_t size, const char *src)
{
    const size_t n = strnlen(src, size - 1);
    memcpy(dst, src, n);
    dst[n] = '\0';
}

/* Device strings */

struct device_spec {
    enum engine_kind kind;
    int platform, device; /* DN_DEVICE_ANY or an index */
};

/* A non-negative decimal index ending at `end` (':' or NUL); -1 when malformed. */
static int parse_index(const char *s, char stop, const char **next)
{
    char *end = NULL;
    errno = 0;
    const long v = strtol(s, &end, 10);
    if (end == s || errno != 0 || v < 0 || v > INT32_MAX || *end != stop)
        return -1;
    *next = end;
    return (int)v;
}

static mcs_result parse_device(const char *s, struct device_spec *d, char err[MCS_ERR_LEN])
{
    d->platform = d->device = DN_DEVICE_ANY;
    if (!s || !*s || strcmp(s, "auto") == 0) {
        d->kind = ENGINE_AUTO;
        return MCS_OK;
    }
    if (strcmp(s, "cpu") == 0) {
        d->kind = ENGINE_CPU;
        return MCS_OK;
    }
    static const char prefix[] = "opencl";
    d->kind = ENGINE_OPENCL;
    if (strncmp(s, prefix, sizeof prefix - 1) != 0)
        goto bad;
    const char *p = s + sizeof prefix - 1;
    if (*p == '\0')
        return MCS_OK;
    if (*p != ':')
        goto bad;
    d->platform = parse_index(p + 1, ':', &p);
    if (d->platform < 0)
        goto bad;
    d->device = parse_index(p + 1, '\0', &p);
    if (d->device < 0)
        goto bad;
    return MCS_OK;
bad:
    dn_device_errf(err, "bad device \"%s\": expected auto, cpu, opencl or opencl:PLATFORM:DEVICE",
                   s);
    return MCS_ERR_INVALID_ARGUMENT;
}

bool mcs_denoise_opencl_required(void)
{
    const char *v = getenv(MCS_DENOISE_REQUIRE_ENV);
    return v && strcmp(v, "1") == 0;
}

/* Create and destroy */

static void describe_reference(struct mcs_denoise_engine *e)
{
    e->info.opencl = false;
    snprintf(e->info.device, sizeof e->info.device, "cpu (C reference)");
    e->info.source_hash[0] = '\0';
}

static void describe_opencl(struct mcs_denoise_engine *e)
{
    const struct dn_device *dev = e->dev;
    e->info.opencl = true;
    /* A long driver string is cut short: the description is for people. */
    const int w = snprintf(e->info.device, sizeof e->info.device, "opencl:%d:%d %s (%s, %s)",
                           dev->platform_index, dev->device_index, dev->device_name,
                           dev->platform_name, dev->driver_version);
    if (w < 0)
        e->info.device[0] = '\0';
    snprintf(e->info.source_hash, sizeof e->info.source_hash, "%s", e->kern.source_hash);
    e->info.open_ms = dev->open_ms;
    e->info.build_ms = e->kern.build_ms;
    e->info.warm_ms = e->kern.warm_ms;
}

/* Open and build the OpenCL device; *fallback when auto may use the reference instead. */
static mcs_result open_opencl(struct mcs_denoise_engine *e, const struct device_spec *d,
                              const struct mcs_denoise_engine_options *o, bool *fallback,
                              char err[MCS_ERR_LEN])
{
    char why[MCS_ERR_LEN] = "";
    *fallback = false;
    dn_device_prepare_cache();
    e->dev = calloc(1, sizeof *e->dev);
    if (!e->dev)
        return MCS_ERR_OUT_OF_MEMORY;
    mcs_result rc = dn_device_open(e->dev, d->platform, d->device, why);
    if (rc == MCS_ERR_CL_PLATFORM && d->kind == ENGINE_AUTO && !mcs_denoise_opencl_required()) {
        mcs_log_warn("no OpenCL device (%s): denoising with the C reference", why);
        free(e->dev);
        e->dev = NULL;
        *fallback = true;
        return MCS_OK;
    }
    if (rc == MCS_OK)
        rc = dn_kernels_build(&e->kern, e->dev, e->variants, &e->dopts, e->fuse, o->kernel_dir,
                              o->build_options, o->kernel_vec, why);
    if (rc != MCS_OK) {
        dn_device_errf(err, "%s%s", why,
                       rc == MCS_ERR_CL_PLATFORM && d->kind == ENGINE_AUTO
                           ? " (" MCS_DENOISE_REQUIRE_ENV "=1)"
                           : "");
        dn_kernels_release(&e->kern);
        dn_device_close(e->dev);
        free(e->dev);
        e->dev = NULL;
    }
    return rc;
}

mcs_result mcs_denoise_engine_create(const struct mcs_denoise_engine_options *opts,
                                     struct mcs_denoise_engine **out, char err[MCS_ERR_LEN])
{
    if (!out)
        return MCS_ERR_MISSING_CONTEXT;
    *out = NULL;
    const struct mcs_denoise_engine_options none = {0};
    const struct mcs_denoise_engine_options *o = opts ? opts : &none;
    struct device_spec d;
    mcs_result rc = parse_device(o->device, &d, err);
    if (rc != MCS_OK)
        return rc;
    struct mcs_denoise_engine *e = calloc(1, sizeof *e);
    if (!e)
        return MCS_ERR_OUT_OF_MEMORY;
    e->variants = o->variants ? o->variants : MCS_DENOISE_ENGINE_ALL_VARIANTS;
    e->tile = o->tile;
    e->fuse = !o->no_fuse;
    e->dopts.variance_out = o->variance_out;
    e->dopts.guard_off = o->guard_off;
    e->budget_radius = MCS_DENOISE_RADIUS;
    e->kernel_dir = o->kernel_dir ? strdup(o->kernel_dir) : NULL;
    e->build_options = o->build_options ? strdup(o->build_options) : NULL;
    if ((o->kernel_dir && !e->kernel_dir) || (o->build_options && !e->build_options)) {
        free(e->kernel_dir);
        free(e->build_options);
        free(e);
        return MCS_ERR_OUT_OF_MEMORY;
    }
    e->kernel_vec = o->kernel_vec;
    bool fallback = d.kind == ENGINE_CPU;
    if (!fallback) {
        rc = open_opencl(e, &d, o, &fallback, err);
        if (rc != MCS_OK) {
            free(e->kernel_dir);
            free(e->build_options);
            free(e);
            return rc;
        }
    }
    if (fallback)
        describe_reference(e);
    else
        describe_opencl(e);
    *out = e;
    return MCS_OK;
}

void mcs_denoise_engine_destroy(struct mcs_denoise_engine **e)
{
    if (!e || !*e)
        return;
    if ((*e)->dev) {
        dn_kernels_release(&(*e)->kern);
        dn_kernels_release(&(*e)->budget_kern);
        dn_device_close((*e)->dev);
        free((*e)->dev);
    }
    free((*e)->kernel_dir);
    free((*e)->build_options);
    free(*e);
    *e = NULL;
}

const struct mcs_denoise_engine_info *mcs_denoise_engine_info(const struct mcs_denoise_engine *e)
{
    return e ? &e->info : NULL;
}

/* The OpenCL frame */

/* The device-side objects of one run on one packed frame. */
struct dn_run {
    struct dn_frame f;
    cl_mem table[MCS_DENOISE_MAX_PASSES];   /* each pass's plane table */
    cl_mem outputs[MCS_DENOISE_MAX_PASSES]; /* planes each pass writes (padding refill) */
    uint32_t noutputs[MCS_DENOISE_MAX_PASSES];
};

static void dn_run_release(struct dn_run *r)
{
    for (uint32_t p = 0; p < MCS_DENOISE_MAX_PASSES; p++) {
        if (r->table[p])
            clReleaseMemObject(r->table[p]);
        if (r->outputs[p])
            clReleaseMemObject(r->outputs[p]);
    }
    if (r->f.data)
        clReleaseMemObject(r->f.data);
    if (r->f.flags)
        clReleaseMemObject(r->f.flags);
    if (r->f.es)
        clReleaseMemObject(r->f.es);
    if (r->f.delta)
        clReleaseMemObject(r->f.delta);
    memset(r, 0, sizeof *r);
}

static size_t packed_bytes(const struct mcs_denoise_packed *pk)
{
    return (size_t)pk->plan.nplanes * pk->geom.plane_stride * sizeof(float);
}

static mcs_result buffer_copy(cl_context ctx, const void *src, size_t bytes, cl_mem *out)
{
    mcs_result rc = MCS_OK;
    cl_int st = CL_SUCCESS;
    *out = clCreateBuffer(ctx, CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR, bytes, (void *)src, &st);
    DN_CHECK_ERR(st, "clCreateBuffer");
    return MCS_OK;
fail:
    *out = NULL;
    return rc;
}

/* The program that runs pk's plan: the image's, or the budget's for a smaller window. */
static const struct dn_kernels *kernels_for(const struct mcs_denoise_engine *e,
                                            const struct mcs_denoise_packed *pk)
{
    return pk->plan.radius == e->kern.radius ? &e->kern : &e->budget_kern;
}

/* The window as the kernels loop over it: spatial exponents and index deltas of this frame's
 * pitch in pack's (the reference's) order, padded to the program's window slots. */
static mcs_result window_tables(struct dn_device *dev, const struct mcs_denoise_packed *pk,
                                struct dn_frame *f)
{
    const uint32_t slots = (uint32_t)dn_kernels_radius_slots(pk->plan.radius);
    cl_int *d = calloc(slots, sizeof *d);
    cl_float *es = malloc(slots * sizeof *es);
    mcs_result rc = d && es ? MCS_OK : MCS_ERR_OUT_OF_MEMORY;
    for (uint32_t o = 0; o < slots && rc == MCS_OK; o++) {
        const bool real = o < pk->noffsets;
        d[o] = real ? (cl_int)(pk->off_dy[o] * (int32_t)pk->geom.pitch + pk->off_dx[o]) : 0;
        es[o] = real ? pk->es[o] : DN_KERNELS_ES_PAD;
    }
    if (rc == MCS_OK)
        rc = buffer_copy(dev->context, d, slots * sizeof *d, &f->delta);
    if (rc == MCS_OK)
        rc = buffer_copy(dev->context, es, slots * sizeof *es, &f->es);
    free(d);
    free(es);
    return rc;
}

/* Whether engine e runs passes p and p + 1 of plan in one sweep: fusable, and on OpenCL the
 * fused kernel was built. */
static bool fused_at(const struct mcs_denoise_engine *e, const struct mcs_denoise_plan *plan,
                     uint32_t p)
{
    if (!e->fuse || !mcs_denoise_plan_fusable(plan, p))
        return false;
    return !e->dev || dn_kernels_fused_ready(&e->kern, plan, p);
}

/* Each pass's plane table (a fused pair's first pass: the fused kernel's) and outputs. */
static mcs_result dn_run_tables(const struct mcs_denoise_engine *e,
                                const struct mcs_denoise_packed *pk, struct dn_run *r)
{
    const struct mcs_denoise_plan *plan = &pk->plan;
    for (uint32_t p = 0; p < plan->npasses; p++) {
        cl_int t[DN_KERNELS_TABLE_MAX];
        const uint32_t n =
            fused_at(e, plan, p)
                ? dn_kernels_fused_table(plan, p, t, DN_KERNELS_TABLE_MAX)
                : dn_kernels_pass_table(plan, &plan->pass[p], t, DN_KERNELS_TABLE_MAX);
        const uint32_t m = dn_kernels_pass_outputs(&plan->pass[p], t + n, DN_KERNELS_TABLE_MAX - n);
        if (n == 0 || m == 0)
            return MCS_ERR_INTERNAL;
        const cl_context ctx = e->dev->context;
        mcs_result rc = buffer_copy(ctx, t, n * sizeof *t, &r->table[p]);
        if (rc == MCS_OK)
            rc = buffer_copy(ctx, t + n, m * sizeof *t, &r->outputs[p]);
        if (rc != MCS_OK)
            return rc;
        r->noutputs[p] = m;
    }
    return MCS_OK;
}

static mcs_result dn_run_open(const struct mcs_denoise_engine *e, struct mcs_denoise_packed *pk,
                              struct dn_run *r)
{
    struct dn_device *dev = e->dev;
    mcs_result rc = MCS_OK;
    cl_int st = CL_SUCCESS;
    const struct mcs_denoise_geom *g = &pk->geom;
    memset(r, 0, sizeof *r);
    r->f.pstride = (cl_long)g->plane_stride;
    r->f.pitch = (cl_int)g->pitch;
    r->f.origin = (cl_int)mcs_denoise_index(g, 0, 0);
    r->f.width = (cl_int)g->width;
    r->f.height = (cl_int)g->height;
    r->f.xoff = (cl_int)g->xoff;
    r->f.pad = (cl_int)g->pad;
    r->f.data = clCreateBuffer(dev->context, CL_MEM_READ_WRITE | CL_MEM_USE_HOST_PTR,
                               packed_bytes(pk), pk->data, &st);
    DN_CHECK_ERR(st, "clCreateBuffer(packed planes)");
    rc = buffer_copy(dev->context, pk->flags, (size_t)g->width * g->height, &r->f.flags);
    if (rc == MCS_OK)
        rc = window_tables(dev, pk, &r->f);
    if (rc == MCS_OK)
        rc = dn_run_tables(e, pk, r);
    if (rc != MCS_OK)
        goto fail;
    return MCS_OK;
fail:
    dn_run_release(r);
    return rc;
}

/* Map the planes back so the host sees what the passes wrote (a no-op copy on PoCL). */
static mcs_result dn_run_sync(struct dn_device *dev, struct mcs_denoise_packed *pk,
                              struct dn_run *r)
{
    mcs_result rc = MCS_OK;
    cl_int st = CL_SUCCESS;
    const size_t bytes = packed_bytes(pk);
    void *p = clEnqueueMapBuffer(dev->queue, r->f.data, CL_TRUE, CL_MAP_READ, 0, bytes, 0, NULL,
                                 NULL, &st);
    DN_CHECK_ERR(st, "clEnqueueMapBuffer");
    if (p != pk->data)
        memcpy(pk->data, p, bytes);
    DN_CHECK(clEnqueueUnmapMemObject(dev->queue, r->f.data, p, 0, NULL, NULL));
    DN_CHECK(clFinish(dev->queue));
    return MCS_OK;
fail:
    return rc;
}

/* The tile driver */

/* The rectangle a pass computes for a tile: the tile widened by the pass's margin, clipped
 * to the image (mcs_denoise_ref_tile's rule). */
static uint32_t widen(uint32_t v, int64_t by, uint32_t limit)
{
    const int64_t w = (int64_t)v + by;
    return w < 0 ? 0 : w > (int64_t)limit ? limit : (uint32_t)w;
}

static struct dn_rect pass_rect(struct dn_rect t, uint32_t margin, const struct mcs_denoise_geom *g)
{
    const int64_t m = margin;
    return (struct dn_rect){widen(t.x0, -m, g->width), widen(t.y0, -m, g->height),
                            widen(t.x1, m, g->width), widen(t.y1, m, g->height)};
}

/* One pass over r on the engine's backend (with pass p + 1 when `fused`), its padding
 * refilled. */
static mcs_result pass_run(struct mcs_denoise_engine *e, struct mcs_denoise_packed *pk,
                           struct dn_run *run, uint32_t p, bool fused, struct dn_rect r)
{
    const struct mcs_denoise_pass *ps = &pk->plan.pass[p];
    if (!e->dev)
        return fused ? mcs_denoise_ref_pass_fused(pk, p, r.x0, r.y0, r.x1, r.y1)
                     : mcs_denoise_ref_pass(pk, ps, r.x0, r.y0, r.x1, r.y1);
    const struct dn_kernels *kn = kernels_for(e, pk);
    mcs_result rc = fused ? dn_kernels_filter_fused(kn, &run->f, &pk->plan, p, run->table[p], r)
                    : ps->kind == MCS_DENOISE_PASS_DISC
                        ? dn_kernels_disc(kn, &run->f, ps, run->table[p], r)
                        : dn_kernels_filter(kn, &run->f, ps, run->table[p], r);
    for (uint32_t q = p; q <= p + fused && rc == MCS_OK; q++)
        rc = dn_kernels_pad(kn, &run->f, run->outputs[q], run->noutputs[q], r);
    if (rc == MCS_OK && atomic_load(&e->dev->dead))
        rc = MCS_ERR_CL_RUNTIME;
    return rc;
}

/* Wait for the device so a pass's time is its own (a few µs per pass on PoCL). */
static mcs_result pass_wait(struct mcs_denoise_engine *e)
{
    mcs_result rc = MCS_OK;
    if (e->dev)
        DN_CHECK(clFinish(e->dev->queue));
    return MCS_OK;
fail:
    return rc;
}

static mcs_result run_tile(struct mcs_denoise_engine *e, struct mcs_denoise_packed *pk,
                           struct dn_run *run, struct dn_rect tile, struct mcs_denoise_timings *t)
{
    const struct mcs_denoise_plan *plan = &pk->plan;
    for (uint32_t p = 0; p < plan->npasses; p++) {
        const double t0 = dn_device_now_ms(), c0 = dn_device_cpu_ms();
        const bool fused = fused_at(e, plan, p);
        mcs_result rc =
            pass_run(e, pk, run, p, fused, pass_rect(tile, plan->margin[p], &pk->geom));
        if (rc == MCS_OK)
            rc = pass_wait(e);
        if (rc != MCS_OK)
            return rc;
        t->pass_fused[p] = fused;
        p += fused; /* the time of both goes to the second */
        t->pass_ms[p] += dn_device_now_ms() - t0;
        t->pass_cpu_ms[p] += dn_device_cpu_ms() - c0;
    }
    return MCS_OK;
}

static mcs_result run_tiles(struct mcs_denoise_engine *e, struct mcs_denoise_packed *pk,
                            struct dn_run *run, struct dn_rect area, struct mcs_denoise_timings *t)
{
    const uint32_t step_x = e->tile ? e->tile : area.x1 - area.x0;
    const uint32_t step_y = e->tile ? e->tile : area.y1 - area.y0;
    for (uint32_t y = area.y0; y < area.y1; y += step_y) {
        for (uint32_t x = area.x0; x < area.x1; x += step_x) {
            const struct dn_rect tile = {x, y, area.x1 - x > step_x ? x + step_x : area.x1,
                                         area.y1 - y > step_y ? y + step_y : area.y1};
            mcs_result rc = run_tile(e, pk, run, tile, t);
            if (rc != MCS_OK)
                return rc;
        }
    }
    return MCS_OK;
}

/* The kernels loop over pack's window tables with their length built in: check it. */
static mcs_result check_window(const struct mcs_denoise_engine *e,
                               const struct mcs_denoise_packed *pk)
{
    const struct dn_kernels *kn = kernels_for(e, pk);
    return kn->program && pk->noffsets == (uint32_t)dn_kernels_radius_offsets(kn->radius)
               ? MCS_OK
               : MCS_ERR_INTERNAL;
}

/* Run */

/* Run pk's plan over area on the engine's backend and leave the results in pk's work planes
 * (mapped back from the device); t->store_ms gets the read-back. */
static mcs_result compute_packed(struct mcs_denoise_engine *e, struct mcs_denoise_packed *pk,
                                 struct dn_rect area, struct mcs_denoise_timings *t)
{
    struct dn_run run;
    memset(&run, 0, sizeof run);
    mcs_result rc = MCS_OK;
    if (e->dev && pk->plan.npasses > 0) {
        rc = check_window(e, pk);
        if (rc == MCS_OK && pk->plan.nfeat != MCS_DENOISE_MAX_FEATURES)
            rc = MCS_ERR_UNSUPPORTED;
        if (rc == MCS_OK)
            rc = dn_run_open(e, pk, &run);
        if (rc != MCS_OK)
            return rc;
    }
    rc = run_tiles(e, pk, &run, area, t);
    const double t0 = dn_device_now_ms();
    if (rc == MCS_OK && run.f.data)
        rc = dn_run_sync(e->dev, pk, &run);
    dn_run_release(&run);
    t->store_ms += dn_device_now_ms() - t0;
    return rc;
}

/* Timings of a run of pk's plan, before any pass ran. */
static void timings_start(const struct mcs_denoise_packed *pk, struct mcs_denoise_timings *t)
{
    memset(t, 0, sizeof *t);
    t->npasses = pk->plan.npasses;
    for (uint32_t p = 0; p < pk->plan.npasses; p++)
        t->pass_kind[p] = pk->plan.pass[p].kind;
}

/* err for a failed run of pk's plan. */
static void run_error(const struct mcs_denoise_packed *pk, mcs_result rc, char err[MCS_ERR_LEN])
{
    if (rc == MCS_ERR_UNSUPPORTED)
        dn_device_errf(err,
                       "variant %s was not among the engine's variants (or needs a kernel"
                       " the table lacks)",
                       mcs_variant_name(pk->plan.variant));
    else if (rc != MCS_OK)
        dn_device_errf(err, "denoising failed: %s", mcs_strerror(rc));
}

mcs_result mcs_denoise_engine_run_packed(struct mcs_denoise_engine *e,
                                         struct mcs_denoise_packed *pk, uint32_t x0, uint32_t y0,
                                         uint32_t x1, uint32_t y1, float *rgb, float *var,
                                         struct mcs_denoise_counts *counts,
                                         struct mcs_denoise_timings *t, char err[MCS_ERR_LEN])
{
    if (!e)
        return MCS_ERR_MISSING_CONTEXT;
    if (!pk || !pk->data || !rgb || x0 >= x1 || y0 >= y1 || x1 > pk->geom.width ||
        y1 > pk->geom.height)
        return MCS_ERR_INVALID_ARGUMENT;
    struct mcs_denoise_timings tt;
    timings_start(pk, &tt);
    struct mcs_denoise_counts cn = {0, 0, 0};
    const double t0 = dn_device_now_ms();
    const struct dn_rect area = {x0, y0, x1, y1};
    mcs_result rc = compute_packed(e, pk, area, &tt);
    const double t1 = dn_device_now_ms();
    /* The results leave the packed domain through the reference's store: both backends
     * write the same bits by the same code. */
    if (rc == MCS_OK)
        rc = mcs_denoise_ref_store(pk, x0, y0, x1, y1, rgb, var, &cn);
    tt.store_ms += dn_device_now_ms() - t1;
    run_error(pk, rc, err);
    tt.total_ms = dn_device_now_ms() - t0;
    if (counts)
        *counts = cn;
    if (t)
        *t = tt;
    return rc;
}

/* Whether engine e can denoise frame f with variant v (err says why not). */
static mcs_result check_request(const struct mcs_denoise_engine *e, const struct mcs_frame *f,
                                enum mcs_variant v, char err[MCS_ERR_LEN])
{
    if (!mcs_variant_info(v)) {
        dn_device_errf(err, "unknown variant %d", (int)v);
        return MCS_ERR_INVALID_ARGUMENT;
    }
    if (!mcs_layout_serves(&f->layout, v)) {
        dn_device_errf(err, "statistics layout \"%s\" cannot serve variant %s", f->layout.name,
                       mcs_variant_name(v));
        return MCS_ERR_LAYOUT;
    }
    if (v != MCS_VARIANT_NOISY && !(e->variants & (1u << v))) {
        dn_device_errf(err, "variant %s was not among the engine's variants", mcs_variant_name(v));
        return MCS_ERR_UNSUPPORTED;
    }
    return MCS_OK;
}

/* Check the request, then pack f for v (budget: for the budget's variance pass only);
 * *pack_ms receives the time packing took. */
static mcs_result pack_request(const struct mcs_denoise_engine *e, const struct mcs_frame *f,
                               enum mcs_variant v, bool budget, struct mcs_denoise_packed *pk,
                               double *pack_ms, char err[MCS_ERR_LEN])
{
    mcs_result rc = check_request(e, f, v, err);
    if (rc != MCS_OK)
        return rc;
    struct mcs_denoise_opts o = e->dopts;
    o.budget_only = budget;
    const double t0 = dn_device_now_ms();
    rc = mcs_denoise_pack(f, v, &o, pk);
    if (rc != MCS_OK)
        dn_device_errf(err, "packing the frame failed: %s", mcs_strerror(rc));
    *pack_ms = dn_device_now_ms() - t0;
    return rc;
}

mcs_result mcs_denoise_engine_run(struct mcs_denoise_engine *e, const struct mcs_frame *f,
                                  enum mcs_variant v, struct mcs_result_image *out,
                                  struct mcs_denoise_timings *t, char err[MCS_ERR_LEN])
{
    if (!e)
        return MCS_ERR_MISSING_CONTEXT;
    if (!f || !out || !out->rgb)
        return MCS_ERR_INVALID_ARGUMENT;
    if (out->width != f->width || out->height != f->height) {
        dn_device_errf(err, "result image size differs from the frame's");
        return MCS_ERR_MISMATCH;
    }
    const double t0 = dn_device_now_ms();
    struct mcs_denoise_packed pk;
    double pack_ms = 0.0;
    mcs_result rc = pack_request(e, f, v, false, &pk, &pack_ms, err);
    if (rc != MCS_OK)
        return rc;
    struct mcs_denoise_counts cn;
    rc = mcs_denoise_engine_run_packed(e, &pk, 0, 0, f->width, f->height, out->rgb, NULL, &cn, t,
                                       err);
    /* The result image holds variances ÷ s² (struct mcs_result_image): s² itself leaves
     * float32 for radiance beyond about 1e±19, so the variance is never multiplied back. */
    if (rc == MCS_OK && out->denoised_variance)
        rc = mcs_denoise_ref_store_variance(&pk, 0, 0, f->width, f->height, out->denoised_variance,
                                            NULL);
    mcs_denoise_packed_fini(&pk);
    if (rc != MCS_OK)
        return rc;
    const double total_ms = dn_device_now_ms() - t0;
    if (t) {
        t->pack_ms = pack_ms;
        t->total_ms = total_ms;
    }
    out->nonfinite = cn.nonfinite;
    out->denoise_seconds = total_ms * SECONDS_PER_MS;
    snprintf(out->variant, sizeof out->variant, "%s", mcs_variant_name(v));
    str_copy(out->device, sizeof out->device, e->info.device);
    return MCS_OK;
}

/* Cut pk's plan to the budget's variance passes; err says why a variant or layout has none. */
static mcs_result variance_plan(struct mcs_denoise_packed *pk, char err[MCS_ERR_LEN])
{
    const mcs_result rc = mcs_denoise_plan_variance_only(&pk->plan);
    const char *v = mcs_variant_name(pk->plan.variant);
    if (rc == MCS_ERR_UNSUPPORTED)
        dn_device_errf(err, "variant %s does not sample by the denoised variance", v);
    else if (rc == MCS_ERR_LAYOUT)
        dn_device_errf(err, "variant %s: the layout lacks the untransformed variance", v);
    return rc;
}

mcs_result mcs_denoise_engine_variance(struct mcs_denoise_engine *e, const struct mcs_frame *f,
                                       enum mcs_variant v, float *var_denoised,
                                       struct mcs_denoise_timings *t, char err[MCS_ERR_LEN])
{
    if (!e)
        return MCS_ERR_MISSING_CONTEXT;
    if (!f || !var_denoised)
        return MCS_ERR_INVALID_ARGUMENT;
    const double t0 = dn_device_now_ms();
    struct mcs_denoise_packed pk;
    double pack_ms = 0.0;
    mcs_result rc = pack_request(e, f, v, true, &pk, &pack_ms, err);
    if (rc != MCS_OK)
        return rc;
    rc = variance_plan(&pk, err);
    if (rc == MCS_OK && e->budget_radius != pk.plan.radius)
        rc = mcs_denoise_packed_window(&pk, e->budget_radius);
    struct mcs_denoise_timings tt;
    timings_start(&pk, &tt);
    const struct dn_rect whole = {0, 0, f->width, f->height};
    if (rc == MCS_OK) {
        rc = compute_packed(e, &pk, whole, &tt);
        run_error(&pk, rc, err);
    }
    const double t1 = dn_device_now_ms();
    if (rc == MCS_OK)
        rc = mcs_denoise_ref_store_variance(&pk, 0, 0, f->width, f->height, var_denoised, NULL);
    tt.store_ms += dn_device_now_ms() - t1;
    mcs_denoise_packed_fini(&pk);
    tt.pack_ms = pack_ms;
    tt.total_ms = dn_device_now_ms() - t0;
    if (t)
        *t = tt;
    return rc;
}

mcs_result mcs_denoise_engine_set_budget_radius(struct mcs_denoise_engine *e, uint32_t r,
                                                char err[MCS_ERR_LEN])
{
    if (!e)
        return MCS_ERR_MISSING_CONTEXT;
    if (r < MCS_DENOISE_BUDGET_RADIUS_MIN || r > MCS_DENOISE_RADIUS) {
        dn_device_errf(err, "budget radius %u outside [%d, %d]", r,
                       MCS_DENOISE_BUDGET_RADIUS_MIN, MCS_DENOISE_RADIUS);
        return MCS_ERR_INVALID_ARGUMENT;
    }
    if (r == e->budget_radius)
        return MCS_OK;
    mcs_result rc = MCS_OK;
    if (e->dev) { /* the budget's program for r; the image's serves r = MCS_DENOISE_RADIUS */
        dn_kernels_release(&e->budget_kern);
        if (r != MCS_DENOISE_RADIUS)
            rc = dn_kernels_build_budget(&e->budget_kern, e->dev, e->variants, &e->dopts, r,
                                         e->kernel_dir, e->build_options, e->kernel_vec, err);
        if (rc != MCS_OK) {
            dn_kernels_release(&e->budget_kern);
            r = MCS_DENOISE_RADIUS; /* the engine stays usable with the image's window */
        } else if (r != MCS_DENOISE_RADIUS) {
            mcs_log_info("denoise engine: budget program for radius %u built in %.0f ms", r,
                         e->budget_kern.build_ms);
        }
    }
    e->budget_radius = r;
    return rc;
}

uint32_t mcs_denoise_engine_budget_radius(const struct mcs_denoise_engine *e)
{
    return e ? e->budget_radius : 0;
}

void mcs_denoise_engine_set_guard(struct mcs_denoise_engine *e, bool on)
{
    /* The guard changes planes, not kernels: both settings run on every built program. */
    if (e)
        e->dopts.guard_off = !on;
}
