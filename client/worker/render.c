/*
 * render: the tile renderer and the frame's thread pool (see render.h for the guarantees).
 *
 * Divisions: one pixel's samples (camera ray, integrator, film scale, batched statistics
 * updates so their cost can be measured); a tile; the pool over a rectangle (atomic sub-tile
 * counter, one mutex held only for a sub-tile's merge and the progress callback); the frame is
 * the rectangle of the whole film.
 */
#include "render.h"

#include <pthread.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>
#include <xmmintrin.h>

#define RENDER_NS_PER_S 1000000000ull

/* Thread CPU time: a shared machine's preemptions must not count as statistics work. */
static uint64_t render_cpu_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return (uint64_t)ts.tv_sec * RENDER_NS_PER_S + (uint64_t)ts.tv_nsec;
}

uint32_t render_online_cores(void)
{
    long n = sysconf(_SC_NPROCESSORS_ONLN);
    return n >= 1 ? (uint32_t)n : 1u;
}

/* ---- tiles ------------------------------------------------------------------------------- */

/* The samples of n camera rays: one by one, or in packets of INTEGRATOR_PACKET. */
static void render_trace(const struct integrator *it, uint32_t n, const struct vec3 *org,
                         const struct vec3 *dir, struct rng_stream *rng, struct mcs_sample *out,
                         struct integrator_counters *ic)
{
    if (!it->packets) {
        for (uint32_t i = 0; i < n; i++)
            integrator_sample(it, org[i], dir[i], &rng[i], &out[i], ic);
        return;
    }
    for (uint32_t i = 0; i < n; i += INTEGRATOR_PACKET) {
        uint32_t m = n - i < INTEGRATOR_PACKET ? n - i : INTEGRATOR_PACKET;
        integrator_sample_packet(it, m, org + i, dir + i, rng + i, out + i, ic);
    }
}

/* Render samples [first, first + count) of frame pixel (x, y) into tile pixel (tx, ty). */
static void render_pixel(const struct render_job *job, uint32_t x, uint32_t y, uint32_t first,
                         uint32_t count, struct mcs_stats *tile, uint32_t tx, uint32_t ty,
                         struct render_counters *cnt, struct integrator_counters *ic)
{
    struct mcs_sample batch[RENDER_BATCH];
    struct rng_stream rng[RENDER_BATCH];
    struct vec3 org[RENDER_BATCH], dir[RENDER_BATCH];
    uint32_t pixel = y * job->camera.width + x;
    double scale = job->film_scale;
    for (uint32_t k0 = 0; k0 < count; k0 += RENDER_BATCH) {
        uint32_t n = count - k0 < RENDER_BATCH ? count - k0 : RENDER_BATCH;
        for (uint32_t i = 0; i < n; i++) {
            rng_stream_init(&rng[i], job->seed, pixel, first + k0 + i);
            batch[i].u = rng_float(&rng[i], INTEGRATOR_DIM_PIXEL_X);
            batch[i].v = rng_float(&rng[i], INTEGRATOR_DIM_PIXEL_Y);
            camera_ray(&job->camera, (float)x + batch[i].u, (float)y + batch[i].v, &org[i],
                       &dir[i]);
        }
        render_trace(&job->integ, n, org, dir, rng, batch, ic);
        for (uint32_t i = 0; i < n; i++)
            for (int c = 0; c < MCS_CHANNELS; c++)
                batch[i].rgb[c] *= scale;
        /* Timed per batch when asked: two clock reads per RENDER_BATCH samples. */
        uint64_t t0 = job->time_stats ? render_cpu_ns() : 0;
        for (uint32_t i = 0; i < n; i++)
            mcs_stats_add(tile, tx, ty, &batch[i]);
        if (job->time_stats) {
            cnt->stats_ns += render_cpu_ns() - t0;
            cnt->stats_batches++;
        }
    }
    cnt->samples += count;
}

/* ---- waves: a tile's samples in batches of INTEGRATOR_WAVE, across pixels ----------------- */

/** The samples of one wave, in the reference's order (pixel by pixel, in sample order). */
struct render_wave {
    uint32_t n;
    uint32_t tx[INTEGRATOR_WAVE], ty[INTEGRATOR_WAVE];        /* tile pixel of each lane */
    uint32_t pixel[INTEGRATOR_WAVE], sample[INTEGRATOR_WAVE]; /* frame pixel, sample index */
    struct rng_stream rng[INTEGRATOR_WAVE];
    struct mcs_sample out[INTEGRATOR_WAVE];
    struct vec3 org[INTEGRATOR_WAVE], dir[INTEGRATOR_WAVE];
};

/* Trace the wave's samples and add them to the tile's statistics in lane order. */
static void render_wave_run(const struct render_job *job, struct render_wave *wv,
                            struct mcs_stats *tile, struct render_counters *cnt,
                            struct integrator_counters *ic)
{
    struct rng_stream *s[INTEGRATOR_WAVE];
    uint32_t w = job->camera.width;
    for (uint32_t i = 0; i < wv->n; i++) {
        rng_stream_init(&wv->rng[i], job->seed, wv->pixel[i], wv->sample[i]);
        s[i] = &wv->rng[i];
    }
    rng_fill_lanes(s, wv->n, INTEGRATOR_DIM_PIXEL_X / RNG_WORDS_PER_BLOCK);
    for (uint32_t i = 0; i < wv->n; i++) {
        struct mcs_sample *o = &wv->out[i];
        o->u = rng_float(&wv->rng[i], INTEGRATOR_DIM_PIXEL_X);
        o->v = rng_float(&wv->rng[i], INTEGRATOR_DIM_PIXEL_Y);
        camera_ray(&job->camera, (float)(wv->pixel[i] % w) + o->u, (float)(wv->pixel[i] / w) + o->v,
                   &wv->org[i], &wv->dir[i]);
    }
    if (job->integ.wave_simd)
        integrator_sample_wave_simd(&job->integ, wv->n, wv->org, wv->dir, wv->rng, wv->out, ic);
    else
        integrator_sample_wave(&job->integ, wv->n, wv->org, wv->dir, wv->rng, wv->out, ic);
    for (uint32_t i = 0; i < wv->n; i++)
        for (int c = 0; c < MCS_CHANNELS; c++)
            wv->out[i].rgb[c] *= job->film_scale;
    uint64_t t0 = job->time_stats ? render_cpu_ns() : 0;
    for (uint32_t i = 0; i < wv->n; i++)
        mcs_stats_add(tile, wv->tx[i], wv->ty[i], &wv->out[i]);
    if (job->time_stats) {
        cnt->stats_ns += render_cpu_ns() - t0;
        cnt->stats_batches++;
    }
    cnt->samples += wv->n;
    wv->n = 0;
}

/* render_tile's loop over the pixels (range checked), in waves. */
static void render_tile_waves(const struct render_job *job, uint32_t x0, uint32_t y0,
                              const struct render_range *range, struct mcs_stats *tile,
                              struct render_counters *cnt, struct integrator_counters *ic)
{
    struct render_wave wv; /* ~12 KB */
    size_t stride = range->stride ? range->stride : tile->width;
    wv.n = 0;
    for (uint32_t ty = 0; ty < tile->height; ty++) {
        for (uint32_t tx = 0; tx < tile->width; tx++) {
            size_t i = (size_t)ty * stride + tx;
            uint32_t first = range->first_px ? range->first_px[i] : range->first;
            uint32_t count = range->count_px ? range->count_px[i] : range->count;
            uint32_t pixel = (y0 + ty) * job->camera.width + x0 + tx;
            for (uint32_t k = 0; k < count; k++) {
                wv.tx[wv.n] = tx;
                wv.ty[wv.n] = ty;
                wv.pixel[wv.n] = pixel;
                wv.sample[wv.n] = first + k;
                if (++wv.n == INTEGRATOR_WAVE)
                    render_wave_run(job, &wv, tile, cnt, ic);
            }
        }
    }
    if (wv.n > 0)
        render_wave_run(job, &wv, tile, cnt, ic);
}

mcs_result render_range_check(const struct render_range *range, uint32_t w, uint32_t h)
{
    if (!range)
        return MCS_ERR_INVALID_ARGUMENT;
    if (range->stride != 0 && range->stride < w)
        return MCS_ERR_INVALID_ARGUMENT;
    if (!range->first_px && !range->count_px)
        return range->count > UINT32_MAX - range->first ? MCS_ERR_INVALID_ARGUMENT : MCS_OK;
    size_t stride = range->stride ? range->stride : w;
    for (uint32_t y = 0; y < h; y++) {
        for (uint32_t x = 0; x < w; x++) {
            size_t i = (size_t)y * stride + x;
            uint32_t first = range->first_px ? range->first_px[i] : range->first;
            uint32_t count = range->count_px ? range->count_px[i] : range->count;
            if (count > UINT32_MAX - first)
                return MCS_ERR_INVALID_ARGUMENT;
        }
    }
    return MCS_OK;
}

mcs_result render_tile(const struct render_job *job, uint32_t x0, uint32_t y0,
                       const struct render_range *range, struct mcs_stats *tile,
                       struct render_counters *cnt)
{
    if (!job || !range || !tile)
        return MCS_ERR_INVALID_ARGUMENT;
    uint32_t w = tile->width, h = tile->height;
    if (x0 >= job->camera.width || y0 >= job->camera.height || w > job->camera.width - x0 ||
        h > job->camera.height - y0 || !mcs_layout_contains(&tile->layout, &job->layout) ||
        !mcs_layout_contains(&job->layout, &tile->layout))
        return MCS_ERR_INVALID_ARGUMENT;
    /* The whole range first: a refused tile must not be left half rendered. */
    if (render_range_check(range, w, h) != MCS_OK)
        return MCS_ERR_INVALID_ARGUMENT;
    size_t stride = range->stride ? range->stride : w;
    struct render_counters local = {0};
    struct integrator_counters ic = {0};
    if (job->integ.wave)
        render_tile_waves(job, x0, y0, range, tile, &local, &ic);
    for (uint32_t ty = 0; ty < h && !job->integ.wave; ty++) {
        for (uint32_t tx = 0; tx < w; tx++) {
            size_t i = (size_t)ty * stride + tx;
            uint32_t first = range->first_px ? range->first_px[i] : range->first;
            uint32_t count = range->count_px ? range->count_px[i] : range->count;
            render_pixel(job, x0 + tx, y0 + ty, first, count, tile, tx, ty, &local, &ic);
        }
    }
    if (cnt) {
        cnt->samples += local.samples;
        cnt->rays += ic.rays;
        cnt->shadow_rays += ic.shadow_rays;
        cnt->stats_ns += local.stats_ns;
        cnt->stats_batches += local.stats_batches;
        cnt->tiles++;
    }
    return MCS_OK;
}

/* ---- the pool ------------------------------------------------------------------------------ */

struct render_pool {
    const struct render_job *job;
    const struct render_options *opt;
    struct mcs_stats *out;             /* the rectangle's accumulators */
    uint32_t x0, y0;                   /* the rectangle's top-left frame pixel */
    const struct render_range *ranges; /* over the rectangle */
    uint32_t tile;                     /* sub-tile side */
    uint32_t tiles_x, tiles_total;
    atomic_uint next;     /* next sub-tile to hand out */
    atomic_int error;     /* first error (MCS_OK while none) */
    pthread_mutex_t lock; /* guards merges into `out`, `done` and the progress callback */
    uint64_t done;        /* sub-tiles merged */
};

struct render_thread {
    struct render_pool *pool;
    struct render_counters cnt; /* this thread's counters */
    pthread_t id;
};

/* The ranges of the sub-tile at rectangle offset (sx, sy): the rectangle's, seen from there. */
static struct render_range render_sub_range(const struct render_pool *p, uint32_t sx, uint32_t sy)
{
    struct render_range r = *p->ranges;
    size_t stride = r.stride ? r.stride : p->out->width;
    size_t off = (size_t)sy * stride + sx;
    r.stride = (uint32_t)stride;
    if (r.first_px)
        r.first_px += off;
    if (r.count_px)
        r.count_px += off;
    return r;
}

/*
 * Render sub-tile t of the pool. Full-size sub-tiles reuse the thread's accumulators `full`
 * (cleared, not reallocated: fresh pages for every tile cost more in page faults than the
 * clearing); the smaller ones at the right and bottom edges get their own.
 */
static mcs_result render_one_tile(struct render_pool *p, uint32_t t, struct mcs_stats *full,
                                  struct render_counters *cnt)
{
    const struct render_job *job = p->job;
    uint32_t sx = (t % p->tiles_x) * p->tile, sy = (t / p->tiles_x) * p->tile;
    uint32_t w = p->out->width - sx < p->tile ? p->out->width - sx : p->tile;
    uint32_t h = p->out->height - sy < p->tile ? p->out->height - sy : p->tile;
    struct mcs_stats edge = {0}, *st = full;
    mcs_result r = MCS_OK;
    if (w == p->tile && h == p->tile && full->acc) {
        mcs_stats_clear(full);
    } else {
        r = mcs_stats_init_like(&edge, p->out, w, h); /* the rectangle's mode (grey) too */
        st = &edge;
    }
    if (r != MCS_OK)
        return r;
    struct render_range range = render_sub_range(p, sx, sy);
    r = render_tile(job, p->x0 + sx, p->y0 + sy, &range, st, cnt);
    if (r == MCS_OK) {
        pthread_mutex_lock(&p->lock);
        r = mcs_stats_merge(p->out, sx, sy, st);
        p->done++;
        if (p->opt && p->opt->progress)
            p->opt->progress(p->opt->progress_user, p->done, p->tiles_total);
        pthread_mutex_unlock(&p->lock);
    }
    mcs_stats_fini(&edge);
    return r;
}

static void *render_worker(void *arg)
{
    struct render_thread *th = arg;
    struct render_pool *p = th->pool;
    unsigned int csr = _mm_getcsr();
    embree_thread_init();
    struct mcs_stats full = {0};
    /* Without the reusable tile (out of memory) every tile allocates its own. */
    if (mcs_stats_init_like(&full, p->out, p->tile, p->tile) != MCS_OK)
        memset(&full, 0, sizeof full);
    for (;;) {
        if (atomic_load(&p->error) != MCS_OK)
            break;
        uint32_t t = atomic_fetch_add(&p->next, 1u);
        if (t >= p->tiles_total)
            break;
        mcs_result r = render_one_tile(p, t, &full, &th->cnt);
        if (r != MCS_OK) {
            int expected = MCS_OK;
            atomic_compare_exchange_strong(&p->error, &expected, r);
        }
    }
    mcs_stats_fini(&full);
    _mm_setcsr(csr); /* the calling thread also runs this: give it back its FP mode */
    return NULL;
}

/* Everything render_rect refuses, checked before anything is rendered. */
static mcs_result render_check(const struct render_job *job, uint32_t x0, uint32_t y0, uint32_t w,
                               uint32_t h, const struct render_range *ranges,
                               const struct render_options *opt, const struct mcs_stats *out)
{
    if (!job || !ranges || !out)
        return MCS_ERR_INVALID_ARGUMENT;
    if (x0 > job->camera.width || y0 > job->camera.height || w > job->camera.width - x0 ||
        h > job->camera.height - y0 || out->width != w || out->height != h)
        return MCS_ERR_INVALID_ARGUMENT;
    if (!mcs_layout_equal(&out->layout, &job->layout))
        return MCS_ERR_INVALID_ARGUMENT;
    if (opt && (opt->threads > RENDER_THREADS_MAX || opt->tile_size > RENDER_TILE_MAX))
        return MCS_ERR_INVALID_ARGUMENT;
    return render_range_check(ranges, w, h);
}

/* Sub-tiles of side `tile` over w × h, in 64 bits: UINT64_MAX when the atomic counter can not
   hand them out (more than UINT32_MAX - threads, so the counter can not wrap either). */
static uint64_t render_tile_count(uint32_t w, uint32_t h, uint32_t tile)
{
    uint64_t n = (((uint64_t)w + tile - 1) / tile) * (((uint64_t)h + tile - 1) / tile);
    return n > (uint64_t)UINT32_MAX - RENDER_THREADS_MAX ? UINT64_MAX : n;
}

/* Start the pool's threads (the caller is thread 0), run, join; counters summed into *cnt. */
static mcs_result render_pool_run(struct render_pool *p, uint32_t nthreads,
                                  struct render_counters *cnt)
{
    struct render_thread *th = calloc(nthreads, sizeof *th);
    if (!th)
        return MCS_ERR_OUT_OF_MEMORY;
    uint32_t started = 1;
    for (uint32_t i = 0; i < nthreads; i++)
        th[i].pool = p;
    for (; started < nthreads; started++)
        if (pthread_create(&th[started].id, NULL, render_worker, &th[started]) != 0)
            break;
    render_worker(&th[0]);
    for (uint32_t i = 1; i < started; i++)
        pthread_join(th[i].id, NULL);
    if (started < nthreads && atomic_load(&p->error) == MCS_OK && p->done < p->tiles_total) {
        int expected = MCS_OK;
        atomic_compare_exchange_strong(&p->error, &expected, MCS_ERR_INTERNAL);
    }
    for (uint32_t i = 0; cnt && i < nthreads; i++) {
        cnt->samples += th[i].cnt.samples;
        cnt->rays += th[i].cnt.rays;
        cnt->shadow_rays += th[i].cnt.shadow_rays;
        cnt->stats_ns += th[i].cnt.stats_ns;
        cnt->stats_batches += th[i].cnt.stats_batches;
        cnt->tiles += th[i].cnt.tiles;
    }
    free(th);
    return atomic_load(&p->error);
}

mcs_result render_rect(const struct render_job *job, uint32_t x0, uint32_t y0, uint32_t w,
                       uint32_t h, const struct render_range *ranges,
                       const struct render_options *opt, struct mcs_stats *out,
                       struct render_counters *cnt)
{
    mcs_result r = render_check(job, x0, y0, w, h, ranges, opt, out);
    if (r != MCS_OK)
        return r;
    struct render_pool p = {
        .job = job, .opt = opt, .out = out, .x0 = x0, .y0 = y0, .ranges = ranges};
    p.tile = opt && opt->tile_size ? opt->tile_size : RENDER_TILE_DEFAULT;
    uint64_t tiles = render_tile_count(w, h, p.tile);
    if (tiles == UINT64_MAX)
        return MCS_ERR_INVALID_ARGUMENT;
    if (tiles == 0)
        return MCS_OK; /* an empty rectangle */
    p.tiles_x = (uint32_t)(((uint64_t)w + p.tile - 1) / p.tile);
    p.tiles_total = (uint32_t)tiles;
    atomic_init(&p.next, 0u);
    atomic_init(&p.error, MCS_OK);
    if (pthread_mutex_init(&p.lock, NULL) != 0)
        return MCS_ERR_INTERNAL;
    uint32_t nthreads = opt && opt->threads ? opt->threads : render_online_cores();
    if (nthreads > p.tiles_total)
        nthreads = p.tiles_total;
    r = render_pool_run(&p, nthreads, cnt);
    pthread_mutex_destroy(&p.lock);
    return r;
}

mcs_result render_frame(const struct render_job *job, uint32_t first, uint32_t count,
                        const struct render_options *opt, struct mcs_stats *frame,
                        struct render_counters *cnt)
{
    if (!job || !frame)
        return MCS_ERR_INVALID_ARGUMENT;
    struct render_range range = {.first = first, .count = count};
    return render_rect(job, 0, 0, job->camera.width, job->camera.height, &range, opt, frame, cnt);
}

/* ---- job set-up ------------------------------------------------------------------------------ */

/* The loop named by $RENDER_LOOP_ENV (else RENDER_LOOP_DEFAULT) into it; false if unknown. */
static bool render_pick_loop(struct integrator *it, char err[MCS_ERR_LEN])
{
    const char *name = getenv(RENDER_LOOP_ENV);
    if (!name || !*name)
        name = RENDER_LOOP_DEFAULT;
    it->packets = strcmp(name, "packets") == 0;
    it->wave_simd = strcmp(name, "wave-simd") == 0;
    it->wave = it->wave_simd || strcmp(name, "wave") == 0;
    if (it->packets || it->wave || strcmp(name, "single") == 0)
        return true;
    if (err)
        snprintf(err, MCS_ERR_LEN,
                 "%s=%s: unknown integrator loop (single, packets, wave or wave-simd)",
                 RENDER_LOOP_ENV, name);
    return false;
}

mcs_result render_setup_init(struct render_setup *rs, const struct scene *sc,
                             const struct render_params *p, char err[MCS_ERR_LEN])
{
    if (!rs)
        return MCS_ERR_INVALID_ARGUMENT;
    memset(rs, 0, sizeof *rs);
    if (!sc || !p || !p->layout || sc->film.xres < 1 || sc->film.yres < 1) {
        if (err)
            snprintf(err, MCS_ERR_LEN, "render set-up: missing scene, parameters or layout");
        return MCS_ERR_INVALID_ARGUMENT;
    }
    if (!render_pick_loop(&rs->job.integ, err))
        return MCS_ERR_INVALID_ARGUMENT;
    bool own_size = (p->width == 0 && p->height == 0) ||
                    (p->width == (uint32_t)sc->film.xres && p->height == (uint32_t)sc->film.yres);
    uint32_t w = own_size ? (uint32_t)sc->film.xres : p->width;
    uint32_t h = own_size ? (uint32_t)sc->film.yres : p->height;
    struct render_job *job = &rs->job;
    mcs_result r = camera_init(&job->camera, &sc->camera.world_to_camera, sc->camera.fov_deg, w, h,
                               own_size ? sc->camera.screen_window : NULL);
    if (r != MCS_OK) {
        if (err)
            snprintf(err, MCS_ERR_LEN, "%s: invalid camera (fov %g degrees, film %ux%u)",
                     sc->path ? sc->path : "scene", (double)sc->camera.fov_deg, (unsigned)w,
                     (unsigned)h);
        return r;
    }
    r = embree_scene_create(sc, p->build_threads, &rs->es, err);
    if (r != MCS_OK)
        return r;
    struct vec3 center;
    float radius;
    embree_scene_bounds(rs->es, &center, &radius);
    r = lights_init(&rs->lights, sc, center, radius, p->select);
    if (r != MCS_OK) {
        if (err)
            snprintf(err, MCS_ERR_LEN, "building the lights: %s", mcs_strerror(r));
        embree_scene_destroy(&rs->es);
        return r;
    }
    r = integrator_lambert_table(sc, &rs->lambert);
    if (r == MCS_OK)
        r = integrator_tri_table(sc, &rs->lights, &rs->tri);
    if (r != MCS_OK) {
        if (err)
            snprintf(err, MCS_ERR_LEN, "building the material and light tables: %s",
                     mcs_strerror(r));
        free(rs->lambert);
        lights_fini(&rs->lights);
        embree_scene_destroy(&rs->es);
        return r;
    }
    job->integ.lambert = rs->lambert;
    job->integ.tri = rs->tri;
    job->integ.sc = sc;
    job->integ.es = rs->es;
    job->integ.lights = &rs->lights;
    job->integ.maxdepth =
        p->maxdepth >= 0 ? (uint32_t)p->maxdepth
                         : (uint32_t)(sc->integrator.maxdepth > 0 ? sc->integrator.maxdepth : 0);
    job->integ.features = p->layout->features;
    job->layout = *p->layout;
    job->seed = p->seed;
    job->film_scale = sc->film.scale;
    return MCS_OK;
}

void render_setup_fini(struct render_setup *rs)
{
    if (!rs)
        return;
    free(rs->lambert);
    free(rs->tri);
    lights_fini(&rs->lights);
    embree_scene_destroy(&rs->es);
    memset(rs, 0, sizeof *rs);
}
