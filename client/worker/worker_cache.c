/*
 * worker_cache: scenes and render setups per job, verified by content hash (worker_cache.h).
 */
#include "worker_cache.h"

#include <stdio.h>
#include <string.h>

#include "mcs_log.h"

void worker_cache_init(struct worker_cache *c, uint32_t build_threads)
{
    memset(c, 0, sizeof *c);
    c->build_threads = build_threads;
}

static void entry_fini(struct worker_cache_entry *e)
{
    render_setup_fini(&e->rs);
    scene_destroy(&e->sc);
    memset(e, 0, sizeof *e);
}

void worker_cache_fini(struct worker_cache *c)
{
    for (int i = 0; i < WORKER_CACHE_SLOTS; i++)
        entry_fini(&c->e[i]);
}

/* The entry of (job, hash), or NULL. */
static struct worker_cache_entry *find(struct worker_cache *c, const struct mcs_msg_work_lease *l)
{
    for (int i = 0; i < WORKER_CACHE_SLOTS; i++) {
        struct worker_cache_entry *e = &c->e[i];
        if (e->used && e->job_id == l->job_id && strcmp(e->hash, l->scene_hash) == 0)
            return e;
    }
    return NULL;
}

/* A free entry, else the least recently used one, emptied. */
static struct worker_cache_entry *victim(struct worker_cache *c)
{
    struct worker_cache_entry *v = &c->e[0];
    for (int i = 0; i < WORKER_CACHE_SLOTS; i++) {
        if (!c->e[i].used)
            return &c->e[i];
        if (c->e[i].last_used < v->last_used)
            v = &c->e[i];
    }
    entry_fini(v);
    return v;
}

/* Load the scene and check its content hash against the lease's. */
static mcs_result load_verified(struct worker_cache_entry *e, const struct mcs_msg_work_lease *l,
                                char err[MCS_ERR_LEN])
{
    char serr[SCENE_ERR_LEN] = "";
    mcs_result rc = scene_load(l->scene_path, &e->sc, serr);
    uint64_t h = 0;
    if (rc == MCS_OK)
        rc = scene_content_hash(e->sc, &h, serr);
    if (rc != MCS_OK)
        return mcs_fail(err, rc, "%s: %s", l->scene_path, *serr ? serr : mcs_strerror(rc));
    char got[SCENE_HASH_STR_LEN];
    scene_hash_format(h, got);
    if (strcmp(got, l->scene_hash) != 0)
        return mcs_fail(err, MCS_ERR_MISMATCH,
                        "%s: content hash %s differs from the job's %s (scene changed or another "
                        "scene at that path)", l->scene_path, got, l->scene_hash);
    return MCS_OK;
}

/* Build the setup for the lease's render parameters; the film must come out as leased. */
static mcs_result build_setup(struct worker_cache_entry *e, const struct mcs_msg_work_lease *l,
                              uint32_t build_threads, char err[MCS_ERR_LEN])
{
    struct render_params p = {.width = l->width,
                              .height = l->height,
                              .maxdepth = (int32_t)l->maxdepth,
                              .seed = l->seed,
                              .layout = &l->layout,
                              .build_threads = build_threads,
                              .select = LIGHTS_SELECT_POWER};
    char rerr[MCS_ERR_LEN] = "";
    mcs_result rc = render_setup_init(&e->rs, e->sc, &p, rerr);
    if (rc != MCS_OK)
        return mcs_fail(err, rc, "%s: %s", l->scene_path, *rerr ? rerr : mcs_strerror(rc));
    if (e->rs.job.camera.width != l->width || e->rs.job.camera.height != l->height)
        return mcs_fail(err, MCS_ERR_MISMATCH, "%s: film %ux%u, the lease asks for %ux%u",
                        l->scene_path, e->rs.job.camera.width, e->rs.job.camera.height,
                        l->width, l->height);
    /* The job's film scale is the one its submitter described (the scene's, as a double). */
    e->rs.job.film_scale = (float)l->film_scale;
    return MCS_OK;
}

mcs_result worker_cache_get(struct worker_cache *c, const struct mcs_msg_work_lease *l,
                            const struct render_job **job, char err[MCS_ERR_LEN])
{
    *job = NULL;
    c->clock++;
    struct worker_cache_entry *e = find(c, l);
    if (e) {
        e->last_used = c->clock;
        if (e->refused)
            return mcs_fail(err, MCS_ERR_MISMATCH, "job %llu was refused earlier",
                            (unsigned long long)l->job_id);
        *job = &e->rs.job;
        return MCS_OK;
    }
    e = victim(c);
    e->used = true;
    e->job_id = l->job_id;
    e->last_used = c->clock;
    snprintf(e->hash, sizeof e->hash, "%s", l->scene_hash);
    mcs_log_info("job %llu: loading %s", (unsigned long long)l->job_id, l->scene_path);
    mcs_result rc = load_verified(e, l, err);
    if (rc == MCS_OK)
        rc = build_setup(e, l, c->build_threads, err);
    if (rc != MCS_OK) {
        render_setup_fini(&e->rs);
        scene_destroy(&e->sc);
        e->refused = true;
        return rc;
    }
    *job = &e->rs.job;
    return MCS_OK;
}
