/*
 * status: JSON documents of the daemon's state, job records and output chunks.
 */
#include "status.h"

#include <jansson.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "outputs.h"

#define MS_PER_S 1000.0

static const char *const engine_names[] = {
    [ENGINE_WARMING] = "warming", [ENGINE_READY] = "ready", [ENGINE_FAILED] = "failed"};

static uint8_t proto_state(enum job_state s)
{
    switch (s) {
    case JOB_RUNNING:
    case JOB_ITERATING:
        return MCS_JOB_RUNNING;
    case JOB_DONE:
        return MCS_JOB_DONE;
    case JOB_CANCELLED:
        return MCS_JOB_CANCELLED;
    default:
        return MCS_JOB_FAILED;
    }
}

void status_job_info(struct mcstatd *d, const struct job *j, struct mcs_msg_job_info *out)
{
    memset(out, 0, sizeof *out);
    out->job_id = j->id;
    out->state = proto_state(j->state);
    snprintf(out->variant, sizeof out->variant, "%s", mcs_variant_name(j->spec.variant));
    out->width = j->spec.width;
    out->height = j->spec.height;
    out->iteration = j->nrows;
    out->mean_spp = j->nrows ? j->rows[j->nrows - 1].mean_spp : 0;
    out->elapsed_s = job_wall_s(j, mcstatd_now_ms(d));
    out->relmse_estimate = j->nrows ? j->rows[j->nrows - 1].relmse_est : NAN;
}

static json_t *job_json(struct mcstatd *d, const struct job *j)
{
    struct mcs_msg_job_info info;
    status_job_info(d, j, &info);
    json_t *o = json_object();
    json_object_set_new(o, "id", json_integer((json_int_t)j->id));
    json_object_set_new(o, "state", json_string(job_state_name(j->state)));
    json_object_set_new(o, "variant", json_string(info.variant));
    json_object_set_new(o, "guard", json_boolean(!j->spec.guard_off));
    json_object_set_new(o, "lagged_budget", json_boolean(j->spec.lagged_budget));
    json_object_set_new(o, "allocation", json_string(job_allocation_name(j->spec.allocation)));
    json_object_set_new(o, "width", json_integer(j->spec.width));
    json_object_set_new(o, "height", json_integer(j->spec.height));
    json_object_set_new(o, "iterations_done", json_integer(j->nrows));
    json_object_set_new(o, "mean_spp", json_real(info.mean_spp));
    json_object_set_new(o, "elapsed_s", json_real(info.elapsed_s));
    json_object_set_new(o, "tiles", json_integer(j->ntiles));
    json_object_set_new(o, "tiles_done", json_integer(j->tiles_done));
    json_object_set_new(o, "duplicates", json_integer((json_int_t)j->duplicates));
    if (isfinite(info.relmse_estimate))
        json_object_set_new(o, "relmse_estimate", json_real(info.relmse_estimate));
    if (j->state == JOB_FAILED)
        json_object_set_new(o, "error", json_string(j->error));
    json_object_set_new(o, "dir", json_string(j->dir));
    json_t *bytes = outputs_bytes_json(j);
    if (bytes)
        json_object_set_new(o, "bytes", bytes);
    return o;
}

static json_t *counters_json(const struct mcstatd *d)
{
    json_t *o = json_object();
#define STATUS_COUNTER(name, what)                                                                 \
    json_object_set_new(o, #name, json_integer((json_int_t)d->count.name));
    MCSTATD_COUNTERS(STATUS_COUNTER)
#undef STATUS_COUNTER
    return o;
}

void status_send(struct conn *c, uint32_t rid, bool full, uint64_t job_id)
{
    struct mcstatd *d = c->d;
    json_t *o = json_object();
    json_object_set_new(o, "status", json_string(d->stopping ? "stopping" : "ok"));
    json_object_set_new(o, "uptime_s", json_real((mcstatd_now_ms(d) - d->started_ms) / MS_PER_S));
    json_object_set_new(o, "connections", json_integer(d->nconns));
    json_object_set_new(o, "jobs", json_integer(d->njobs));
    json_object_set_new(o, "leases", json_integer(d->nleases));
    json_object_set_new(o, "iterations_running", json_integer(d->iterations_running));
    json_object_set_new(o, "engine", json_string(engine_names[d->engine_state]));
    if (d->engine_state == ENGINE_FAILED)
        json_object_set_new(o, "engine_error", json_string(d->engine_error));
    if (full) {
        json_t *jobs = json_array();
        for (struct job *j = d->jobs; j; j = j->next)
            if (job_id == 0 || j->id == job_id)
                json_array_append_new(jobs, job_json(d, j));
        json_object_set_new(o, "job_list", jobs);
        json_object_set_new(o, "counters", counters_json(d));
        json_object_set_new(o, "port", json_integer(d->bound_port));
    }
    char *text = json_dumps(o, JSON_COMPACT);
    json_decref(o);
    if (!text || strlen(text) > MCS_PROTO_MAX_JSON) {
        free(text);
        server_send_error(c, rid, MCS_ERR_TOO_BIG, "status document too large");
        return;
    }
    struct mcs_msg m;
    memset(&m, 0, sizeof m);
    m.type = full ? MCS_MSG_STATUS_REPLY : MCS_MSG_HEALTH_REPLY;
    m.u.json.json = text;
    m.u.json.len = (uint32_t)strlen(text);
    server_send(c, rid, 0, &m);
    free(text);
}

static const char *const file_names[MCS_FILE_END] = {
    OUTPUTS_RESULT, OUTPUTS_STATS, OUTPUTS_CONVERGENCE, OUTPUTS_PREVIEW, OUTPUTS_SPP};

void status_send_file(struct conn *c, uint32_t rid, const struct mcs_msg_result_fetch *f)
{
    struct job *j = mcstatd_find_job(c->d, f->job_id);
    char path[JOB_PATH_MAX + 32];
    if (!j || j->state != JOB_DONE || f->file >= MCS_FILE_END ||
        outputs_path(j, file_names[f->file], path, sizeof path) != MCS_OK) {
        server_send_error(c, rid, MCS_ERR_NOT_FOUND, "job %llu has no such output (yet)",
                          (unsigned long long)f->job_id);
        return;
    }
    FILE *fp = fopen(path, "rb");
    long total = -1;
    if (fp && fseek(fp, 0, SEEK_END) == 0)
        total = ftell(fp);
    if (!fp || total < 0 || f->offset > (uint64_t)total) {
        if (fp)
            fclose(fp);
        server_send_error(c, rid, MCS_ERR_IO, "cannot read %s at %llu", file_names[f->file],
                          (unsigned long long)f->offset);
        return;
    }
    uint64_t left = (uint64_t)total - f->offset;
    uint32_t len = left < f->max_len ? (uint32_t)left : f->max_len;
    uint8_t *data = malloc(len ? len : 1);
    bool ok = data && fseek(fp, (long)f->offset, SEEK_SET) == 0 && fread(data, 1, len, fp) == len;
    fclose(fp);
    if (!ok) {
        free(data);
        server_send_error(c, rid, MCS_ERR_IO, "cannot read %s", file_names[f->file]);
        return;
    }
    struct mcs_msg m;
    memset(&m, 0, sizeof m);
    m.type = MCS_MSG_RESULT_DATA;
    m.u.result_data =
        (struct mcs_msg_result_data){f->job_id, f->file, f->offset, (uint64_t)total, len, data};
    server_send(c, rid, 0, &m);
    free(data);
}
