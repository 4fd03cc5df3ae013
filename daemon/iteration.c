/*
 * iteration: end-of-iteration work on the thread pool, and its hand-back to the loop.
 *
 * Synchronous: the pool owns the job's accumulators and budgets while this runs (the job is
 * JOB_ITERATING; no lease of it is granted and no result of it is merged). The new budgets
 * go into a fresh array that the loop swaps in, so nothing is shared in between.
 * Lagged (job.h "Lagged budgets"): the loop opens the next iteration first and the pool works
 * on a copy of the accumulators; its budgets wait in job.budget_ahead for the iteration after.
 * Either way the pool reads the job only through w->view, a copy of the job made on the loop
 * when the iteration ended, so the loop may go on changing the job itself.
 */
#include "iteration.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>

#include "checkpoint.h"
#include "engine.h"
#include "mcs_budget.h"
#include "mcs_clock.h"
#include "mcs_exr.h"
#include "mcs_frame.h"
#include "mcs_log.h"
#include "mcs_metrics.h"
#include "mcs_outfile.h"
#include "mcs_result_image.h"
#include "outputs.h"

#define MS_PER_S                1000.0
#define RELMSE_EPS              0.01 /* the μ² + 0.01 of the noise estimate σ̂²/(n·(μ² + 0.01)),
                                        mean over pixels and channels (DESIGN.md Metrics) */
#define RESULT_DENOISE_VARIANCE true /* the result EXR carries the denoised variance too */
#define US_PER_S                1e6

/* The daemon's CPU seconds in each step of one end of an iteration (the whole process: the
 * engine's passes run on PoCL's threads, not the pool's), for the iteration's log line. */
struct iter_split {
    double finalize;   /* mcs_frame_from_stats and the relMSE estimate of the same pass */
    double mean_pass;  /* the engine's full run (image or evaluation iterations) */
    double image;      /* the result copy, the reference metrics and the EXRs */
    double variance;   /* the budget's variance passes (pack and pass U) */
    double budget;     /* mcs_budget */
    double checkpoint; /* rows, convergence.csv at the end, checkpoint_write with its prune */
};

struct iter_work {
    uv_work_t req;
    struct iter_work *next_waiting; /* d->iter_waiting while the engine warms */
    struct mcstatd *d;
    struct job *j;         /* the job itself: the loop's (iter_start, after_cb) */
    struct job view;       /* j when its iteration ended: what the pool reads; its acc is a
                              copy (lagged, owned) or j's own (synchronous) */
    bool lagged;           /* the next iteration renders while this runs */
    bool final;            /* lagged job, not lagged now: this iteration is the job's last */
    uint32_t *budget_next; /* [P] new budgets (owned until handed to the job) */
    struct job_iter_row row;
    bool finished;  /* the job ends with this iteration */
    bool last_next; /* lagged: a stop condition held, the iteration rendering is the last */
    double checkpoint_cpu_s;   /* this thread's CPU time in the checkpoint (the row has wall) */
    struct iter_split cpu;     /* the process's CPU seconds per step */
    char ref_why[MCS_ERR_LEN]; /* why the reference has no variances; "" it has, or unread */
    mcs_result rc;
    char err[MCS_ERR_LEN];
};

static double thread_now_ms(void)
{
    return mcs_clock_now_ms();
}

/* CPU seconds of the calling thread (the pool thread's own work, whatever the load). */
static double thread_cpu_s(void)
{
    return mcs_clock_thread_cpu_ms() / MS_PER_S;
}

/* CPU seconds of the whole process, user and system. */
static double process_cpu_s(void)
{
    struct rusage ru;
    if (getrusage(RUSAGE_SELF, &ru) != 0)
        return 0.0;
    return (double)(ru.ru_utime.tv_sec + ru.ru_stime.tv_sec) +
           (double)(ru.ru_utime.tv_usec + ru.ru_stime.tv_usec) / US_PER_S;
}

/* Add the process CPU since *mark to *step and move the mark to now. */
static void split_lap(double *mark, double *step)
{
    const double now = process_cpu_s();
    *step += now - *mark;
    *mark = now;
}

/*
 * Mean spp counts as having reached a mark (the stop spp, the next image's 32·2^k) within this
 * many samples per pixel: adaptive budgets round per pixel, so an iteration's total can fall a
 * few samples short of Δ·P (a 64² asm+mcl job reached 95.9988 for 96) and would otherwise run
 * a whole extra iteration.
 */
#define SPP_MARK_SLACK 0.5

static bool spp_reached(double mean_spp, uint64_t mark)
{
    return mean_spp + SPP_MARK_SLACK >= (double)mark;
}

/* True when the spp stop holds for j's merged samples (loop: j's accumulators are complete). */
static bool spp_stop_now(const struct job *j)
{
    return j->spec.stop_spp && spp_reached(job_mean_spp(j), j->spec.stop_spp);
}

static bool stop_reached(const struct job *j, double mean_spp, double wall_s, double est)
{
    const struct job_spec *s = &j->spec;
    return (s->stop_spp && spp_reached(mean_spp, s->stop_spp)) ||
           (s->stop_seconds > 0 && wall_s >= s->stop_seconds) ||
           (s->stop_threshold > 0 && est < s->stop_threshold);
}

/* Take the daemon's one engine for this job: lock it and set the job's guard (the engine is
 * shared by every job, so the setting is made under the lock, before every run). */
static struct mcs_denoise_engine *engine_acquire(struct iter_work *w)
{
    uv_mutex_lock(&w->d->engine_lock);
    mcs_denoise_engine_set_guard(w->d->engine, !w->view.spec.guard_off);
    return w->d->engine;
}

static void engine_release(struct iter_work *w)
{
    uv_mutex_unlock(&w->d->engine_lock);
}

/* Run the engine for the job's variant under the daemon's engine lock. */
static mcs_result run_engine(struct iter_work *w, const struct mcs_frame *f,
                             struct mcs_result_image *img)
{
    struct mcs_denoise_engine *e = engine_acquire(w);
    mcs_result rc = mcs_denoise_engine_run(e, f, w->view.spec.variant, img, NULL, w->err);
    engine_release(w);
    return rc;
}

/* The row's figures against the job's reference; with its variances, the reference's own
 * error into the view, which convergence.csv subtracts (outputs.c). */
static void measure_reference(struct iter_work *w, const struct mcs_result_image *img)
{
    struct mcs_metrics_reference ref;
    struct mcs_metrics mn, md;
    char why[MCS_ERR_LEN];
    struct job *j = &w->view;
    if (mcs_metrics_reference_read(j->spec.reference, &ref, why) != MCS_OK) {
        mcs_log_warn("job %llu: reference: %s", (unsigned long long)j->id, why);
        return;
    }
    snprintf(w->ref_why, sizeof w->ref_why, "%s", ref.why_no_var);
    const uint32_t rw = ref.width, rh = ref.height;
    if (mcs_metrics_compare_refvar(img->noisy, img->width, img->height, ref.rgb, ref.var, rw, rh,
                                   &mn) == MCS_OK &&
        mcs_metrics_compare_refvar(img->rgb, img->width, img->height, ref.rgb, ref.var, rw, rh,
                                   &md) == MCS_OK) {
        j->ref_relmse = md.ref_relmse;
        j->ref_mse = md.ref_mse;
        w->row.relmse_noisy = mn.relmse;
        w->row.relmse_denoised = md.relmse;
        w->row.mse_noisy = mn.mse;
        w->row.mse_denoised = md.mse;
        w->row.smape_noisy = mn.smape;
        w->row.smape_denoised = md.smape;
    }
    mcs_metrics_reference_fini(&ref);
}

/* A measurement without an image: the job has a reference and asked for one every K. */
static bool eval_due(const struct job *j)
{
    return j->spec.reference[0] && j->spec.eval_every && j->iteration % j->spec.eval_every == 0;
}

static mcs_result write_image(struct iter_work *w, const struct mcs_frame *f,
                              const struct mcs_result_image *img)
{
    char path[MCS_OUTFILE_PATH_MAX];
    const struct job *j = &w->view;
    mcs_result rc = outputs_path(j, OUTPUTS_RESULT, path, sizeof path);
    if (rc == MCS_OK)
        rc = mcs_exr_schema_write_result(path, img, NULL, w->err);
    if (rc == MCS_OK)
        rc = outputs_write_preview(j, img->rgb, img->width, img->height, w->err);
    if (rc == MCS_OK)
        rc = outputs_write_spp(j, j->acc.count, f->width, f->height, w->err);
    if (rc == MCS_OK && w->finished) {
        rc = outputs_path(j, OUTPUTS_STATS, path, sizeof path);
        if (rc == MCS_OK)
            rc = mcs_exr_schema_write_frame(path, f, NULL, w->err);
    }
    return rc;
}

/* The budget's variances on one scale: the frame's noisy plane and the engine's variance
 * passes both come divided by s² (only ratios matter to mcs_budget). ASN uses the noisy
 * variance alone; ASM runs the variance passes only (no mean pass). The relative allocation
 * (the default, spec.allocation) also weighs each pixel by its noisy mean. */
static mcs_result next_budget(struct iter_work *w, const struct mcs_frame *f)
{
    const struct job *j = &w->view;
    size_t npix = (size_t)f->width * f->height;
    if (!job_is_adaptive(j)) {
        struct job tmp = *j; /* job_uniform_spp reads the counts and the spec only */
        uint32_t spp = job_uniform_spp(&tmp, j->iteration + 1);
        for (size_t p = 0; p < npix; p++)
            w->budget_next[p] = spp;
        return MCS_OK;
    }
    float *den = NULL;
    mcs_result rc = MCS_OK;
    double mark = process_cpu_s();
    double t0 = thread_now_ms();
    if (mcs_variant_info(j->spec.variant)->adaptive == MCS_ADAPTIVE_DENOISED) {
        den = malloc((size_t)MCS_CHANNELS * npix * sizeof *den);
        if (!den)
            return MCS_ERR_OUT_OF_MEMORY;
        struct mcs_denoise_engine *e = engine_acquire(w);
        rc = mcs_denoise_engine_variance(e, f, j->spec.variant, den, NULL, w->err);
        engine_release(w);
    }
    double t1 = thread_now_ms();
    w->row.denoise_s += (t1 - t0) / MS_PER_S;
    split_lap(&mark, &w->cpu.variance);
    struct mcs_budget_report rep;
    if (rc == MCS_OK && j->spec.allocation == JOB_ALLOCATION_ABSOLUTE)
        rc = mcs_budget_compute(NULL, j->acc.count, f->plane[0][MCS_STAT_M2], den, npix, npix,
                                w->budget_next, &rep);
    else if (rc == MCS_OK) /* the mean on the variances' scale, and ε with it */
        rc = mcs_budget_compute_relative(
            NULL, j->acc.count, f->plane[0][MCS_STAT_M2], den, f->plane[0][MCS_STAT_MEAN],
            MCS_BUDGET_RELATIVE_EPS / (f->scale * f->scale), npix, npix, w->budget_next, &rep);
    w->row.budget_s = (thread_now_ms() - t1) / MS_PER_S;
    split_lap(&mark, &w->cpu.budget);
    free(den);
    return rc;
}

/* The end's frame: the job's own, kept from its previous end when the layout and size still
 * match (finalize overwrites every plane and count, so reuse changes no bit; its pages are
 * faulted in once, not at every iteration). At most one end of a job runs at a time. */
static mcs_result end_frame(struct iter_work *w, struct mcs_frame **out)
{
    struct job *j = w->j;
    const struct job *v = &w->view;
    struct mcs_frame *f = j->frame;
    if (f && (f->width != v->spec.width || f->height != v->spec.height ||
              !mcs_layout_equal(&f->layout, &v->acc.layout)))
        job_drop_frame(j);
    if (!j->frame) {
        f = malloc(sizeof *f);
        if (!f)
            return MCS_ERR_OUT_OF_MEMORY;
        mcs_result rc = mcs_frame_init(f, &v->acc.layout, v->spec.width, v->spec.height);
        if (rc != MCS_OK) {
            free(f);
            return rc;
        }
        j->frame = f;
    }
    *out = j->frame;
    return MCS_OK;
}

static mcs_result end_iteration(struct iter_work *w)
{
    struct job *j = &w->view;
    struct mcs_frame *fp = NULL;
    struct mcs_result_image img;
    memset(&img, 0, sizeof img);
    double mark = process_cpu_s();
    mcs_result rc = end_frame(w, &fp);
    if (rc != MCS_OK)
        return rc;
    const struct mcs_frame *f = fp;
    double est = 0.0;
    rc = mcs_frame_from_stats_noise(&j->acc, mcs_frame_choose_scale(&j->acc), RELMSE_EPS, fp,
                                    &est);
    double mean_spp = job_mean_spp(j);
    w->row.iteration = j->iteration;
    w->row.mean_spp = mean_spp;
    w->row.relmse_est = est;
    w->row.relmse_noisy = w->row.relmse_denoised = -1;
    w->row.mse_noisy = w->row.mse_denoised = w->row.smape_noisy = w->row.smape_denoised = -1;
    split_lap(&mark, &w->cpu.finalize);
    bool stop = w->final || stop_reached(j, mean_spp, w->row.wall_s, w->row.relmse_est);
    w->finished = stop && !w->lagged;
    w->last_next = stop && w->lagged; /* its successor already renders: that one ends the job */
    bool image = w->finished || spp_reached(mean_spp, j->next_image_spp);
    bool mean_pass = image || eval_due(j);
    if (rc == MCS_OK && mean_pass)
        rc = mcs_result_image_init(&img, f->width, f->height,
                                   mcs_result_image_layers_for(f, RESULT_DENOISE_VARIANCE));
    double t0 = thread_now_ms();
    if (rc == MCS_OK && mean_pass)
        rc = run_engine(w, f, &img);
    w->row.denoise_s = (thread_now_ms() - t0) / MS_PER_S;
    split_lap(&mark, &w->cpu.mean_pass);
    if (rc == MCS_OK && mean_pass) {
        rc = mcs_result_image_copy_frame(&img, f);
        img.spp = (uint64_t)mean_spp;
        if (rc == MCS_OK && j->spec.reference[0])
            measure_reference(w, &img);
        if (rc == MCS_OK && image)
            rc = write_image(w, f, &img);
    }
    mcs_result_image_fini(&img);
    split_lap(&mark, &w->cpu.image);
    if (rc == MCS_OK && !stop)
        rc = next_budget(w, f);
    if (w->finished || rc != MCS_OK)
        job_drop_frame(w->j); /* no end follows: its memory goes now */
    return rc;
}

/* What the checkpoint of w's iteration says comes next. Synchronous: the next iteration with
 * the budgets just made. Lagged: the next iteration (already rendering) with its budgets, and
 * the ones just made for the iteration after it. */
static struct checkpoint_next next_of(const struct iter_work *w)
{
    struct checkpoint_next n = {w->view.iteration + 1, w->budget_next, NULL, false,
                                w->finished ? JOB_DONE : JOB_RUNNING};
    if (w->lagged) {
        n.budget = w->view.budget;
        n.ahead = w->last_next ? NULL : w->budget_next;
        n.last = w->last_next;
    }
    return n;
}

static void work_cb(uv_work_t *req)
{
    struct iter_work *w = req->data;
    const struct job *j = &w->view;
    w->rc = end_iteration(w);
    if (w->rc != MCS_OK)
        return;
    double t0 = thread_now_ms(), c0 = thread_cpu_s(), mark = process_cpu_s();
    struct job snapshot = *j; /* the checkpoint holds the rows including this iteration's */
    struct job_iter_row *rows = malloc(((size_t)j->nrows + 1) * sizeof *rows);
    if (!rows) {
        w->rc = MCS_ERR_OUT_OF_MEMORY;
        return;
    }
    if (j->nrows)
        memcpy(rows, j->rows, (size_t)j->nrows * sizeof *rows);
    rows[j->nrows] = w->row;
    snapshot.rows = rows;
    snapshot.nrows = j->nrows + 1;
    snapshot.wall_before_s = w->row.wall_s;
    if (w->finished)
        w->rc = outputs_write_convergence(j, rows, snapshot.nrows, w->err);
    const struct checkpoint_next next = next_of(w);
    if (w->rc == MCS_OK)
        w->rc = checkpoint_write(&snapshot, &next, (uint32_t)w->d->cfg.checkpoint_keep, w->err);
    free(rows);
    w->row.checkpoint_s = (thread_now_ms() - t0) / MS_PER_S;
    w->checkpoint_cpu_s = thread_cpu_s() - c0;
    split_lap(&mark, &w->cpu.checkpoint);
}

static void iter_free(struct iter_work *w)
{
    free(w->budget_next); /* a lagged w->view.acc is the job's lag_snap, not w's */
    free(w);
}

/* The synchronous hand-back: the new budgets open the next iteration (or the job is done). */
static void open_after_sync(struct job *j, struct iter_work *w, double now)
{
    uint32_t *old = j->budget;
    j->budget = w->budget_next;
    w->budget_next = NULL;
    free(old);
    j->iteration++;
    j->state = w->finished ? JOB_DONE : JOB_RUNNING;
    if (!w->finished)
        job_reset_tiles(j, now);
}

/* The lagged hand-back: the new budgets wait for the iteration after the one rendering, and
 * that one's end starts now when its last tile came in while this end ran. */
static void keep_after_lagged(struct mcstatd *d, struct job *j, struct iter_work *w)
{
    j->lag_last = w->last_next;
    if (!w->last_next) {
        j->budget_ahead = w->budget_next;
        w->budget_next = NULL;
    }
    if (j->lag_waiting && j->state == JOB_RUNNING) {
        j->lag_waiting = false;
        if (iter_start(d, j) != MCS_OK) {
            j->state = JOB_FAILED;
            snprintf(j->error, sizeof j->error, "cannot queue the end of iteration %u",
                     j->iteration);
        }
    }
}

static void after_cb(uv_work_t *req, int status)
{
    struct iter_work *w = req->data;
    struct job *j = w->j;
    struct mcstatd *d = w->d;
    double now = mcstatd_now_ms(d);
    d->iterations_running--;
    if (w->lagged)
        j->lag_end_running = false;
    if (status != 0 && w->rc == MCS_OK)
        w->rc = MCS_ERR_INTERNAL;
    if (w->rc != MCS_OK || job_add_row(j, &w->row) != MCS_OK) {
        j->state = JOB_FAILED;
        mcs_fail(j->error, w->rc, "iteration %u: %s", w->view.iteration,
                 w->err[0] ? w->err : mcs_strerror(w->rc));
        mcs_log_error("job %llu failed: %s", (unsigned long long)j->id, j->error);
    } else {
        d->count.iterations_done++;
        if (!isnan(w->view.ref_relmse)) {
            j->ref_relmse = w->view.ref_relmse;
            j->ref_mse = w->view.ref_mse;
        } else if (w->ref_why[0] && !j->ref_why_said) {
            j->ref_why_said = true;
            mcs_log_warn("job %llu: convergence.csv has no figures less the reference's "
                         "noise: %s", (unsigned long long)j->id, w->ref_why);
        }
        while (spp_reached(w->row.mean_spp, j->next_image_spp))
            j->next_image_spp *= 2;
        const struct iter_split *c = &w->cpu;
        mcs_log_info("job %llu: iteration %u done, %.1f mean spp, relMSE estimate %.3g, "
                     "checkpoint %.2f s (%.2f s CPU); process CPU s: finalize %.2f, mean pass "
                     "%.2f, image %.2f, variance %.2f, budget %.2f, checkpoint %.2f%s%s",
                     (unsigned long long)j->id, w->row.iteration, w->row.mean_spp,
                     w->row.relmse_est, w->row.checkpoint_s, w->checkpoint_cpu_s, c->finalize,
                     c->mean_pass, c->image, c->variance, c->budget, c->checkpoint,
                     w->lagged ? " (lagged)" : "",
                     w->finished    ? " (finished)"
                     : w->last_next ? " (the next is the last)"
                                    : "");
        if (w->lagged)
            keep_after_lagged(d, j, w);
        else
            open_after_sync(j, w, now);
    }
    iter_free(w);
    job_release_end_buffers(j);
    mcstatd_maybe_exit(d);
}

/* Hand w to the pool; on failure the job is left running (iter_start's caller fails it). */
static mcs_result queue_work(struct mcstatd *d, struct iter_work *w)
{
    if (uv_queue_work(d->loop, &w->req, work_cb, after_cb) != 0)
        return MCS_ERR_INTERNAL;
    d->iterations_running++;
    return MCS_OK;
}

/* The engine failed: end w's job with the build's error (after_cb's failure path). */
static void fail_without_engine(struct mcstatd *d, struct iter_work *w)
{
    w->rc = d->engine_rc;
    mcs_fail(w->err, d->engine_rc, "the denoise engine is unavailable: %s", d->engine_error);
    d->iterations_running++;
    after_cb(&w->req, 0);
}

void iter_engine_settled(struct mcstatd *d)
{
    struct iter_work *w = d->iter_waiting;
    d->iter_waiting = d->iter_waiting_tail = NULL;
    while (w) {
        struct iter_work *next = w->next_waiting;
        d->iterations_running--; /* counted while waiting; queue_work counts it again */
        if (d->engine_state != ENGINE_READY) {
            fail_without_engine(d, w);
        } else if (queue_work(d, w) != MCS_OK) {
            w->rc = MCS_ERR_INTERNAL;
            mcs_fail(w->err, w->rc, "cannot queue the end of the iteration");
            d->iterations_running++;
            after_cb(&w->req, 0);
        }
        w = next;
    }
}

/* j's accumulators copied into j->lag_snap, the lagged end's: allocated the first time only,
 * so later copies are a memcpy into pages already mapped (a fresh 0.4 GB copy of a 1 Mpx mcl
 * job spent most of its time zero-filling and faulting pages in, on the loop). At most one
 * lagged end of a job runs at a time (iter_start waits for it), so no end is reading it. */
static mcs_result stats_snapshot(struct job *j)
{
    struct mcs_stats *dst = &j->lag_snap;
    const struct mcs_stats *src = &j->acc;
    /* Reused only while it has src's shape (a grey job's layout can widen to RGB). */
    if (dst->acc && (dst->layout.nplanes != src->layout.nplanes || !dst->grey != !src->grey))
        mcs_stats_fini(dst);
    if (!dst->acc) {
        mcs_result rc = mcs_stats_init_like(dst, src, src->width, src->height);
        if (rc != MCS_OK) {
            memset(dst, 0, sizeof *dst);
            return rc;
        }
    }
    size_t npix = (size_t)src->width * src->height;
    memcpy(dst->count, src->count, npix * sizeof *dst->count);
    memcpy(dst->acc, src->acc, npix * src->layout.nplanes * sizeof *dst->acc);
    memcpy(dst->rejected, src->rejected, sizeof dst->rejected);
    if (src->grey)
        memcpy(dst->grey, src->grey, npix * sizeof *dst->grey);
    return MCS_OK;
}

/* Lagged: copy j's accumulators for w's end and open j's next iteration now, with the budgets
 * the previous end made (uniform when there is none: after the uniform first iteration). */
static mcs_result open_lagged(struct mcstatd *d, struct job *j, struct iter_work *w)
{
    size_t npix = (size_t)j->spec.width * j->spec.height;
    uint32_t *next = j->budget_ahead;
    if (!next) {
        next = malloc(npix * sizeof *next);
        if (!next)
            return MCS_ERR_OUT_OF_MEMORY;
        uint32_t spp = job_uniform_spp(j, j->iteration + 1);
        for (size_t p = 0; p < npix; p++)
            next[p] = spp;
    }
    const double t0 = mcstatd_now_ms(d);
    mcs_result rc = stats_snapshot(j);
    if (rc == MCS_OK) {
        w->view.acc = j->lag_snap;
        mcs_log_debug("job %llu: lagged snapshot of iteration %u in %.0f ms",
                      (unsigned long long)j->id, j->iteration, mcstatd_now_ms(d) - t0);
    }
    if (rc != MCS_OK) {
        if (next != j->budget_ahead)
            free(next);
        return rc;
    }
    w->lagged = true;
    free(j->budget);
    j->budget = next;
    j->budget_ahead = NULL;
    w->view.budget = next; /* freed only when the iteration after it opens: after this end */
    j->iteration++;
    j->lag_end_running = true;
    job_reset_tiles(j, mcstatd_now_ms(d));
    return MCS_OK;
}

mcs_result iter_start(struct mcstatd *d, struct job *j)
{
    if (job_is_lagged(j) && j->lag_end_running) { /* after_cb of that end starts this one */
        j->lag_waiting = true;
        return MCS_OK;
    }
    struct iter_work *w = calloc(1, sizeof *w);
    size_t npix = (size_t)j->spec.width * j->spec.height;
    if (w)
        w->budget_next = calloc(npix, sizeof *w->budget_next);
    if (!w || !w->budget_next) {
        free(w);
        return MCS_ERR_OUT_OF_MEMORY;
    }
    double now = mcstatd_now_ms(d);
    w->req.data = w;
    w->d = d;
    w->j = j;
    w->view = *j;
    w->row.wall_s = job_wall_s(j, now);
    w->row.render_s = (j->last_tile_ms - j->iter_open_ms) / MS_PER_S;
    w->row.transfer_s = j->transfer_ms / MS_PER_S;
    w->row.merge_s = j->merge_ms / MS_PER_S;
    if (job_is_lagged(j) && d->engine_state != ENGINE_FAILED) {
        w->final = j->lag_last || spp_stop_now(j);
        mcs_result rc = w->final ? MCS_OK : open_lagged(d, j, w);
        if (rc != MCS_OK) {
            iter_free(w);
            return rc;
        }
    }
    if (!w->lagged)
        j->state = JOB_ITERATING;
    if (d->engine_state == ENGINE_FAILED) {
        fail_without_engine(d, w);
        return MCS_OK;
    }
    if (d->engine_state == ENGINE_WARMING) { /* in arrival order: iter_engine_settled queues */
        if (d->iter_waiting_tail)
            d->iter_waiting_tail->next_waiting = w;
        else
            d->iter_waiting = w;
        d->iter_waiting_tail = w;
        d->iterations_running++;
        mcs_log_info("job %llu: iteration %u waits for the denoise engine",
                     (unsigned long long)j->id, w->view.iteration);
        return MCS_OK;
    }
    if (queue_work(d, w) != MCS_OK) {
        if (!w->lagged)
            j->state = JOB_RUNNING;
        else
            j->lag_end_running = false; /* the caller fails the job */
        iter_free(w);
        return MCS_ERR_INTERNAL;
    }
    return MCS_OK;
}
