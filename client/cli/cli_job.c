/*
 * cli_job: scene description, JOB_SUBMIT, waiting for a job, and fetching its outputs.
 *
 * The scene is described by running `mcstat-render --describe SCENE --json` beside mcstat
 * with its stdout on a pipe (the answer is one small JSON object, read up to a cap) and
 * parsing it with jansson. Outputs are fetched chunk by chunk (MCS_PROTO_MAX_CHUNK) straight
 * into an mcs_outfile temporary, which is renamed over the output only when the whole file
 * has arrived.
 */
#include "cli_job.h"

#include <errno.h>
#include <jansson.h>
#include <limits.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include "cli.h"
#include "mcs_layout.h"
#include "mcs_log.h"
#include "mcs_outfile.h"

#define DESCRIBE_PROGRAM "mcstat-render"
#define DESCRIBE_MAX     4096 /* bytes of the describe answer read (it is ~150) */
#define NS_PER_MS        1000000L
#define MS_PER_S         1000
#define FETCH_NOT_SERVED (-1) /* fetch_file: the daemon has no such output */

const struct cli_fetch_names cli_fetch_default_names = {
    {"result.exr", "stats.exr", "convergence.csv", "preview.png", "spp.png"}};

static const char *const state_names[] = {[MCS_JOB_QUEUED] = "queued",
                                          [MCS_JOB_RUNNING] = "running",
                                          [MCS_JOB_DONE] = "done",
                                          [MCS_JOB_CANCELLED] = "cancelled",
                                          [MCS_JOB_FAILED] = "failed"};

const char *cli_job_state_name(uint8_t state)
{
    if (state >= sizeof state_names / sizeof state_names[0] || !state_names[state])
        return "unknown";
    return state_names[state];
}

int cli_parse_u64(const char *opt, const char *s, uint64_t min, uint64_t max, uint64_t *out)
{
    char *end = NULL;
    errno = 0;
    const unsigned long long v = strtoull(s, &end, 10);
    if (s[0] < '0' || s[0] > '9' || *end != '\0' || errno != 0 || v < min || v > max) {
        mcs_log_error("invalid value '%s' for '%s' (want an integer from %llu to %llu)", s, opt,
                      (unsigned long long)min, (unsigned long long)max);
        return -1;
    }
    *out = v;
    return 0;
}

int cli_parse_positive(const char *opt, const char *s, double *out)
{
    char *end = NULL;
    errno = 0;
    const double v = strtod(s, &end);
    if (end == s || *end != '\0' || errno != 0 || !isfinite(v) || v <= 0) {
        mcs_log_error("invalid value '%s' for '%s' (want a number > 0)", s, opt);
        return -1;
    }
    *out = v;
    return 0;
}

int cli_make_dirs(const char *path)
{
    char buf[PATH_MAX];
    if (snprintf(buf, sizeof buf, "%s", path) >= (int)sizeof buf) {
        errno = ENAMETOOLONG;
        return -1;
    }
    for (char *p = buf + 1; *p; p++) {
        if (*p != '/')
            continue;
        *p = '\0';
        if (mkdir(buf, 0777) != 0 && errno != EEXIST)
            return -1;
        *p = '/';
    }
    return mkdir(buf, 0777) != 0 && errno != EEXIST ? -1 : 0;
}

int cli_connect(const char *addr, const char *node, struct cli_conn *c)
{
    char err[MCS_ERR_LEN];
    if (cli_conn_open(c, cli_conn_default(addr), node, err) != MCS_OK) {
        mcs_log_error("%s", err);
        return CLI_EXIT_FAILURE;
    }
    return 0;
}

/* ---- describe -------------------------------------------------------------------------- */

/* Run mcstat-render --describe path --json; its stdout into text[DESCRIBE_MAX]. */
static int run_describe(const char *path, char *text)
{
    char program[PATH_MAX];
    snprintf(program, sizeof program, "%s/%s", cli_self_dir(), DESCRIBE_PROGRAM);
    int fds[2];
    if (pipe(fds) != 0) {
        mcs_log_error("pipe failed: %s", strerror(errno));
        return CLI_EXIT_FAILURE;
    }
    fflush(NULL);
    const pid_t pid = fork();
    if (pid == 0) {
        close(fds[0]);
        dup2(fds[1], STDOUT_FILENO);
        close(fds[1]);
        execl(program, program, "--describe", path, "--json", (char *)NULL);
        mcs_log_error("cannot run %s: %s", program, strerror(errno));
        _exit(CLI_EXIT_FAILURE);
    }
    close(fds[1]);
    size_t len = 0;
    while (pid > 0 && len < DESCRIBE_MAX - 1) {
        const ssize_t k = read(fds[0], text + len, DESCRIBE_MAX - 1 - len);
        if (k > 0)
            len += (size_t)k;
        else if (k == 0 || errno != EINTR)
            break;
    }
    text[len] = '\0';
    close(fds[0]);
    int status = 0;
    pid_t done = pid;
    while (pid > 0 && (done = waitpid(pid, &status, 0)) < 0 && errno == EINTR)
        continue; /* a caught signal: the describe ends within milliseconds anyway */
    if (pid < 0 || done != pid || !WIFEXITED(status) || WEXITSTATUS(status) != 0) {
        mcs_log_error("cannot describe the scene %s (%s failed)", path, DESCRIBE_PROGRAM);
        return CLI_EXIT_FAILURE;
    }
    return 0;
}

/* An integer field of the describe answer within [1, max]. */
static int json_u32(json_t *o, const char *key, uint32_t max, uint32_t *out)
{
    json_t *v = json_object_get(o, key);
    if (!json_is_integer(v) || json_integer_value(v) < 0 || json_integer_value(v) > max)
        return -1;
    *out = (uint32_t)json_integer_value(v);
    return 0;
}

static int parse_describe(const char *text, struct cli_scene *out)
{
    json_error_t jerr;
    json_t *o = json_loads(text, 0, &jerr);
    json_t *scale = json_object_get(o, "film_scale"), *hash = json_object_get(o, "hash");
    int ok = o && json_u32(o, "width", MCS_PROTO_MAX_FILM_SIDE, &out->width) == 0 &&
             json_u32(o, "height", MCS_PROTO_MAX_FILM_SIDE, &out->height) == 0 &&
             json_u32(o, "maxdepth", MCS_PROTO_MAX_MAXDEPTH, &out->maxdepth) == 0 &&
             json_is_number(scale) && json_is_string(hash) &&
             strlen(json_string_value(hash)) < sizeof out->hash;
    /* Older renderers do not describe features: then the job carries every default one. */
    json_t *needed = json_object_get(o, "features_needed"),
           *why = json_object_get(o, "features_why");
    out->features = MCS_FEATURES_DEFAULT;
    if (ok && json_is_integer(needed)) {
        out->features = (uint64_t)json_integer_value(needed) & MCS_FEATURES_DEFAULT;
        if (json_is_string(why))
            snprintf(out->features_why, sizeof out->features_why, "%s", json_string_value(why));
    }
    /* Only a grey scene says channels_needed (the mask R); anything else keeps all three. */
    json_t *chan = json_object_get(o, "channels_needed");
    json_t *chan_why = json_object_get(o, "channels_why");
    out->channels = MCS_LAYOUT_CHANNELS_RGB;
    if (ok && json_is_integer(chan) && json_integer_value(chan) == MCS_LAYOUT_CHANNELS_R) {
        out->channels = MCS_LAYOUT_CHANNELS_R;
        if (json_is_string(chan_why))
            snprintf(out->channels_why, sizeof out->channels_why, "%s",
                     json_string_value(chan_why));
    }
    if (ok) {
        out->film_scale = json_number_value(scale);
        snprintf(out->hash, sizeof out->hash, "%s", json_string_value(hash));
    }
    json_decref(o);
    if (!ok)
        mcs_log_error("%s --describe gave an answer this mcstat cannot read: %.200s",
                      DESCRIBE_PROGRAM, text);
    return ok ? 0 : CLI_EXIT_FAILURE;
}

int cli_scene_describe(const char *path, struct cli_scene *out)
{
    memset(out, 0, sizeof *out);
    char abs[PATH_MAX];
    if (!realpath(path, abs)) {
        mcs_log_error("cannot open the scene %s: %s", path, strerror(errno));
        return CLI_EXIT_FAILURE;
    }
    if (strlen(abs) >= sizeof out->path) {
        mcs_log_error("scene path %s is too long", abs);
        return CLI_EXIT_FAILURE;
    }
    snprintf(out->path, sizeof out->path, "%s", abs);
    char text[DESCRIBE_MAX];
    int rc = run_describe(abs, text);
    return rc != 0 ? rc : parse_describe(text, out);
}

/* ---- submit and wait ------------------------------------------------------------------- */

/* Append one typed option to m's options block (fill_submit sends at most a handful). */
static struct mcs_msg_option *add_option(struct mcs_msg_job_submit *m, uint8_t type,
                                         const char *key)
{
    struct mcs_msg_option *o = &m->options[m->noptions++];
    o->type = type;
    snprintf(o->key, sizeof o->key, "%s", key);
    return o;
}

static void add_u64(struct mcs_msg_job_submit *m, const char *key, uint64_t v)
{
    add_option(m, MCS_OPT_U64, key)->u64 = v;
}

static void add_string(struct mcs_msg_job_submit *m, const char *key, const char *v)
{
    struct mcs_msg_option *o = add_option(m, MCS_OPT_STRING, key);
    snprintf(o->str, sizeof o->str, "%s", v);
}

/* The options of spec s on scene sc: only what differs from the daemon's defaults travels. */
static void fill_options(const struct cli_scene *sc, const struct cli_job_spec *s,
                         struct mcs_msg_job_submit *m)
{
    if (s->spp_per_iter)
        add_u64(m, "spp_per_iteration", s->spp_per_iter);
    if (s->eval_every)
        add_u64(m, "eval_every", s->eval_every);
    if (!s->all_features && sc->features != MCS_FEATURES_DEFAULT) {
        add_u64(m, "features", sc->features);
        add_string(m, "features_why", sc->features_why);
    }
    if (!s->all_features && sc->channels == MCS_LAYOUT_CHANNELS_R) {
        add_u64(m, "channels", MCS_LAYOUT_CHANNELS_R);
        add_string(m, "channels_why", sc->channels_why);
    }
    if (s->guard_off)
        add_option(m, MCS_OPT_BOOL, "guard")->b = false;
    if (s->lagged_budget)
        add_option(m, MCS_OPT_BOOL, "lagged_budget")->b = true;
    if (s->absolute_allocation)
        add_string(m, "allocation", "absolute");
}

static int fill_submit(const struct cli_scene *sc, const struct cli_job_spec *s,
                       struct mcs_msg_job_submit *m)
{
    snprintf(m->scene_path, sizeof m->scene_path, "%s", sc->path);
    snprintf(m->scene_hash, sizeof m->scene_hash, "%s", sc->hash);
    m->width = s->width ? s->width : sc->width;
    m->height = s->height ? s->height : sc->height;
    m->maxdepth = sc->maxdepth;
    m->film_scale = sc->film_scale;
    m->seed = s->seed;
    snprintf(m->variant, sizeof m->variant, "%s", s->variant);
    m->stop.kind = s->stop_kind;
    m->stop.spp = s->stop_spp;
    m->stop.value = s->stop_value;
    if (s->reference) {
        char abs[PATH_MAX];
        if (!realpath(s->reference, abs)) {
            mcs_log_error("cannot open the reference %s: %s", s->reference, strerror(errno));
            return CLI_EXIT_FAILURE;
        }
        snprintf(m->reference_path, sizeof m->reference_path, "%s", abs);
    }
    fill_options(sc, s, m);
    return 0;
}

int cli_job_submit(struct cli_conn *c, const struct cli_scene *sc, const struct cli_job_spec *s,
                   uint64_t *job_id)
{
    static struct mcs_msg m; /* paths and options: too large for a small stack frame */
    struct mcs_msg r;
    char err[MCS_ERR_LEN];
    memset(&m, 0, sizeof m);
    m.type = MCS_MSG_JOB_SUBMIT;
    if (fill_submit(sc, s, &m.u.job_submit) != 0)
        return CLI_EXIT_FAILURE;
    mcs_result rc = cli_conn_request(c, &m, MCS_MSG_JOB_ACCEPTED, &r, err);
    if (rc != MCS_OK) {
        mcs_log_error("%s: %s", c->addr, err);
        return CLI_EXIT_FAILURE;
    }
    *job_id = r.u.job_ref.job_id;
    mcs_msg_free(&r);
    return 0;
}

static void nap_ms(long ms)
{
    const struct timespec ts = {ms / MS_PER_S, (ms % MS_PER_S) * NS_PER_MS};
    nanosleep(&ts, NULL);
}

/* The daemon's reason for a failed job (STATUS's "error" field), or "" when it gives none. */
static void failure_reason(struct cli_conn *c, uint64_t job_id, char *why, size_t size)
{
    struct mcs_msg m, r;
    char err[MCS_ERR_LEN];
    memset(&m, 0, sizeof m);
    m.type = MCS_MSG_STATUS;
    m.u.status.job_id = job_id;
    why[0] = '\0';
    if (cli_conn_request(c, &m, MCS_MSG_STATUS_REPLY, &r, err) != MCS_OK)
        return;
    json_error_t jerr;
    json_t *o = json_loadb(r.u.json.json, r.u.json.len, 0, &jerr);
    json_t *e = json_object_get(json_array_get(json_object_get(o, "job_list"), 0), "error");
    if (json_is_string(e))
        snprintf(why, size, ": %s", json_string_value(e));
    json_decref(o);
    mcs_msg_free(&r);
}

static int job_status(struct cli_conn *c, uint64_t job_id, struct mcs_msg_job_info *info)
{
    struct mcs_msg m, r;
    char err[MCS_ERR_LEN];
    memset(&m, 0, sizeof m);
    m.type = MCS_MSG_JOB_STATUS;
    m.u.job_ref.job_id = job_id;
    if (cli_conn_request(c, &m, MCS_MSG_JOB_INFO, &r, err) != MCS_OK) {
        mcs_log_error("job %llu: %s", (unsigned long long)job_id, err);
        return CLI_EXIT_FAILURE;
    }
    *info = r.u.job_info;
    mcs_msg_free(&r);
    return 0;
}

int cli_job_wait(struct cli_conn *c, uint64_t job_id, cli_job_progress_fn progress, void *user,
                 struct mcs_msg_job_info *final)
{
    uint32_t seen = UINT32_MAX;
    for (;;) {
        if (job_status(c, job_id, final) != 0)
            return CLI_EXIT_FAILURE;
        const bool changed = final->iteration != seen;
        seen = final->iteration;
        if (progress && progress(user, final, changed) != 0)
            return CLI_EXIT_FAILURE;
        if (final->state == MCS_JOB_DONE)
            return 0;
        if (final->state == MCS_JOB_FAILED || final->state == MCS_JOB_CANCELLED) {
            char why[MCS_ERR_LEN + 2];
            failure_reason(c, job_id, why, sizeof why);
            mcs_log_error("job %llu %s%s", (unsigned long long)job_id,
                          cli_job_state_name(final->state), why);
            return CLI_EXIT_FAILURE;
        }
        nap_ms(CLI_JOB_POLL_MS);
    }
}

/* ---- fetch ----------------------------------------------------------------------------- */

/* Request one chunk at offset; *d points into c's buffer until the next request. */
static mcs_result fetch_chunk(struct cli_conn *c, uint64_t job_id, uint8_t file, uint64_t offset,
                              struct mcs_msg *r, char err[MCS_ERR_LEN])
{
    struct mcs_msg m;
    memset(&m, 0, sizeof m);
    m.type = MCS_MSG_RESULT_FETCH;
    m.u.result_fetch = (struct mcs_msg_result_fetch){job_id, file, offset, MCS_PROTO_MAX_CHUNK};
    mcs_result rc = cli_conn_request(c, &m, MCS_MSG_RESULT_DATA, r, err);
    if (rc != MCS_OK)
        return rc;
    const struct mcs_msg_result_data *d = &r->u.result_data;
    if (d->job_id != job_id || d->file != file || d->offset != offset ||
        (d->len == 0 && offset < d->total))
        return mcs_fail(err, MCS_ERR_PROTO_MALFORMED, "RESULT_DATA does not match the request");
    return MCS_OK;
}

/* Fetch one file into the open temporary f; MCS_OK when every byte has arrived. */
static mcs_result fetch_into(struct cli_conn *c, uint64_t job_id, uint8_t file,
                             struct mcs_outfile *f, char err[MCS_ERR_LEN])
{
    uint64_t offset = 0, total = 0;
    do {
        struct mcs_msg r;
        mcs_result rc = fetch_chunk(c, job_id, file, offset, &r, err);
        if (rc == MCS_OK && offset > 0 && r.u.result_data.total != total)
            rc = mcs_fail(err, MCS_ERR_MISMATCH, "the file changed while it was fetched");
        total = r.u.result_data.total;
        for (size_t done = 0; rc == MCS_OK && done < r.u.result_data.len;) {
            const ssize_t k = write(f->fd, r.u.result_data.data + done, r.u.result_data.len - done);
            if (k <= 0)
                rc = mcs_fail(err, MCS_ERR_IO, "cannot write %s: %s", f->tmp_path, strerror(errno));
            else
                done += (size_t)k;
        }
        offset += r.u.result_data.len;
        mcs_msg_free(&r);
        if (rc != MCS_OK)
            return rc;
    } while (offset < total);
    return MCS_OK;
}

/* One output into dir/name: 0, FETCH_NOT_SERVED, or CLI_EXIT_FAILURE (reported). */
static int fetch_file(struct cli_conn *c, uint64_t job_id, uint8_t file, const char *dir,
                      const char *name, bool quiet)
{
    char path[MCS_OUTFILE_PATH_MAX], err[MCS_ERR_LEN];
    if (snprintf(path, sizeof path, "%s/%s", dir, name) >= (int)sizeof path) {
        mcs_log_error("output path %s/%s is too long", dir, name);
        return CLI_EXIT_FAILURE;
    }
    struct mcs_outfile f;
    mcs_result rc = mcs_outfile_precheck(path, NULL, 0, err);
    if (rc == MCS_OK)
        rc = mcs_outfile_open(&f, path, err);
    if (rc != MCS_OK) {
        mcs_log_error("%s", err);
        return CLI_EXIT_FAILURE;
    }
    rc = fetch_into(c, job_id, file, &f, err);
    if (rc == MCS_OK)
        rc = mcs_outfile_commit(&f, err);
    mcs_outfile_abort(&f);
    if (rc == MCS_ERR_NOT_FOUND ||
        (rc == MCS_ERR_IO && file != MCS_FILE_RESULT_EXR && strstr(err, "cannot read")))
        return FETCH_NOT_SERVED;
    if (rc != MCS_OK) {
        mcs_log_error("job %llu: %s: %s", (unsigned long long)job_id, name, err);
        return CLI_EXIT_FAILURE;
    }
    if (!quiet)
        printf("%s\n", path);
    return 0;
}

int cli_job_fetch(struct cli_conn *c, uint64_t job_id, const char *dir,
                  const struct cli_fetch_names *names, bool quiet)
{
    if (cli_make_dirs(dir) != 0) {
        mcs_log_error("cannot create %s: %s", dir, strerror(errno));
        return CLI_EXIT_FAILURE;
    }
    for (uint8_t file = 0; file < MCS_FILE_END; file++) {
        if (!names->name[file])
            continue;
        const int rc = fetch_file(c, job_id, file, dir, names->name[file], quiet);
        if (rc == FETCH_NOT_SERVED && file == MCS_FILE_RESULT_EXR) {
            mcs_log_error("job %llu has no result to fetch (is it done? see 'mcstat status %llu')",
                          (unsigned long long)job_id, (unsigned long long)job_id);
            return CLI_EXIT_FAILURE;
        }
        if (rc == FETCH_NOT_SERVED)
            mcs_log_warn("job %llu: the daemon does not serve %s; skipped",
                         (unsigned long long)job_id, names->name[file]);
        else if (rc != 0)
            return rc;
    }
    return fflush(stdout) == 0 ? 0 : CLI_EXIT_FAILURE;
}
