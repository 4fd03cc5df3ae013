/*
 * mcstatd: the mcstat render-denoise daemon.
 *
 *   mcstatd [--config FILE] [--set KEY=VALUE]... [--listen HOST:PORT] [--unix PATH]
 *           [--state-dir DIR] [--port-file FILE] [--device DEV]
 *
 * Start-up order: configuration, descriptor limit, jobs resumed from their checkpoints,
 * listeners, then the loop, with the denoise engine built on the thread pool meanwhile (its
 * programs are built once; a cold start compiles every kernel, which can take minutes, and
 * HELLO, HEALTH, STATUS and leases are served during it). SIGTERM or SIGINT: stop leasing, tell
 * every peer BYE, let the engine build and running iteration ends finish (each writes its
 * checkpoint), exit 0. Exit codes: 0 clean stop, 1 runtime failure, 2 usage or config.
 */
#include <dirent.h>
#include <getopt.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>

#include "checkpoint.h"
#include "engine.h"
#include "ingest.h"
#include "iteration.h"
#include "mcs_clock.h"
#include "mcs_log.h"
#include "mcstatd.h"
#include "scheduler.h"
#include "server.h"

#define EXIT_USAGE   2
#define PROGRAM_NAME "mcstatd"

double mcstatd_now_ms(struct mcstatd *d)
{
    (void)d;
    return mcs_clock_now_ms();
}

struct job *mcstatd_find_job(struct mcstatd *d, uint64_t id)
{
    for (struct job *j = d->jobs; j; j = j->next)
        if (j->id == id)
            return j;
    return NULL;
}

static void close_handle(uv_handle_t *h, void *arg)
{
    (void)arg;
    if (!uv_is_closing(h))
        uv_close(h, NULL);
}

void mcstatd_maybe_exit(struct mcstatd *d)
{
    if (!d->stopping || d->iterations_running > 0 || d->ingest_inflight > 0 ||
        d->engine_state == ENGINE_WARMING)
        return;
    struct conn *c = d->conns;
    while (c) {
        struct conn *next = c->next;
        server_close(c);
        c = next;
    }
    server_stop_listening(d);
    uv_walk(d->loop, close_handle, NULL);
}

static void on_signal(uv_signal_t *s, int signum)
{
    struct mcstatd *d = s->data;
    if (d->stopping)
        return;
    mcs_log_info("signal %d: stopping (no new leases; running iterations finish)", signum);
    d->stopping = true;
    server_stop_listening(d);
    struct mcs_msg m;
    memset(&m, 0, sizeof m);
    m.type = MCS_MSG_BYE;
    m.u.error.code = MCS_OK;
    snprintf(m.u.error.text, sizeof m.u.error.text, "daemon shutting down");
    for (struct conn *c = d->conns; c; c = c->next)
        if (c->state == CONN_READY)
            server_send(c, 0, 0, &m);
    mcstatd_maybe_exit(d);
}

static void on_sweep(uv_timer_t *t)
{
    struct mcstatd *d = t->data;
    double now = mcstatd_now_ms(d);
    sched_sweep(d, now);
    server_sweep(d, now);
}

static void usage(FILE *f)
{
    fprintf(f, "usage: " PROGRAM_NAME " [--config FILE] [--set KEY=VALUE]... [--listen HOST:PORT]\n"
               "               [--unix PATH] [--state-dir DIR] [--port-file FILE] [--device DEV]\n"
               "Keys are those of config/mcstatd.conf; the options are shorthands for them.\n");
}

static int parse_args(int argc, char **argv, struct config *cfg)
{
    static const struct option opts[] = {
        {"config", required_argument, NULL, 'c'},  {"set", required_argument, NULL, 's'},
        {"listen", required_argument, NULL, 'l'},  {"unix", required_argument, NULL, 'u'},
        {"state-dir", required_argument, NULL, 'd'}, {"port-file", required_argument, NULL, 'p'},
        {"device", required_argument, NULL, 'D'},  {"help", no_argument, NULL, 'h'},
        {NULL, 0, NULL, 0}};
    static const char *const keys[] = {['l'] = "listen", ['u'] = "unix_socket",
                                       ['d'] = "state_dir", ['p'] = "port_file",
                                       ['D'] = "device"};
    char err[MCS_ERR_LEN];
    int o;
    while ((o = getopt_long(argc, argv, "c:s:h", opts, NULL)) != -1) {
        mcs_result rc = MCS_OK;
        if (o == 'h') {
            usage(stdout);
            exit(0);
        } else if (o == 'c') {
            rc = config_load_file(cfg, optarg, err);
        } else if (o == 's') {
            rc = config_set_pair(cfg, optarg, err);
        } else if (o == 'l' || o == 'u' || o == 'd' || o == 'p' || o == 'D') {
            rc = config_set(cfg, keys[o], optarg, err);
        } else {
            usage(stderr);
            return EXIT_USAGE;
        }
        if (rc != MCS_OK) {
            mcs_log_error("%s", err);
            return EXIT_USAGE;
        }
    }
    if (optind < argc) {
        mcs_log_error("unexpected argument '%s'", argv[optind]);
        return EXIT_USAGE;
    }
    int level = mcs_log_level_parse(cfg->log_level);
    if (level < 0) {
        mcs_log_error("log_level: unknown level '%s'", cfg->log_level);
        return EXIT_USAGE;
    }
    mcs_log_set_level((enum mcs_log_level)level);
    return 0;
}

static void raise_nofile(const struct config *cfg)
{
    struct rlimit rl;
    if (getrlimit(RLIMIT_NOFILE, &rl) != 0 || rl.rlim_cur >= (rlim_t)cfg->nofile_limit)
        return;
    rlim_t want = (rlim_t)cfg->nofile_limit;
    rl.rlim_cur = rl.rlim_max != RLIM_INFINITY && want > rl.rlim_max ? rl.rlim_max : want;
    if (setrlimit(RLIMIT_NOFILE, &rl) != 0)
        mcs_log_warn("cannot raise the descriptor limit to %lld", (long long)cfg->nofile_limit);
}

/* Every job directory under state_dir/jobs with a good checkpoint comes back. */
static void resume_jobs(struct mcstatd *d)
{
    char jobs[JOB_PATH_MAX];
    snprintf(jobs, sizeof jobs, "%s/jobs", d->cfg.state_dir);
    DIR *dp = opendir(jobs);
    if (!dp)
        return;
    struct dirent *e;
    struct job **tail = &d->jobs;
    double now = mcstatd_now_ms(d);
    while ((e = readdir(dp)) != NULL) {
        char dir[JOB_PATH_MAX], err[MCS_ERR_LEN];
        if (e->d_name[0] == '.' ||
            (size_t)snprintf(dir, sizeof dir, "%s/%s", jobs, e->d_name) >= sizeof dir)
            continue;
        struct job *j = NULL;
        uint32_t used = 0;
        if (checkpoint_load(dir, (uint32_t)d->cfg.tile_size, &j, &used, err) != MCS_OK) {
            mcs_log_warn("%s", err);
            continue;
        }
        j->resumed_at_ms = now;
        if (j->state == JOB_RUNNING || j->state == JOB_ITERATING) {
            j->state = JOB_RUNNING;
            job_reset_tiles(j, now);
        }
        mcs_log_info("job %llu resumed at iteration %u (%s)", (unsigned long long)j->id, used,
                     job_state_name(j->state));
        if (j->id > d->next_job_id)
            d->next_job_id = j->id;
        *tail = j;
        tail = &j->next;
        d->njobs++;
    }
    closedir(dp);
}

static int write_port_file(const struct mcstatd *d)
{
    if (!d->cfg.port_file[0])
        return 0;
    FILE *f = fopen(d->cfg.port_file, "w");
    if (!f || fprintf(f, "%d\n", d->bound_port) < 0 || fclose(f) != 0) {
        mcs_log_error("%s: cannot write the port file", d->cfg.port_file);
        return 1;
    }
    return 0;
}

/* Thread pool: the budget's program for config budget_radius, built with the engine so that
 * the first adaptive iteration does not wait for it (a cold PoCL cache compiles it in 10-25 s
 * on two cores). A failed build leaves the image's radius: budgets are still made. */
static void engine_budget_window(struct mcstatd *d)
{
    char why[MCS_ERR_LEN] = "";
    const uint32_t r = (uint32_t)d->cfg.budget_radius;
    if (mcs_denoise_engine_set_budget_radius(d->engine, r, why) != MCS_OK)
        mcs_log_warn("budget radius %u: %s; budgets use radius %u", r, why,
                     mcs_denoise_engine_budget_radius(d->engine));
}

/* Thread pool: build the engine (after the configured test delay). Touches only the engine
 * fields of d, which the loop reads after engine_built. */
static void engine_build(uv_work_t *req)
{
    struct mcstatd *d = req->data;
    if (d->cfg.engine_build_delay_ms > 0)
        uv_sleep((unsigned int)d->cfg.engine_build_delay_ms);
    struct mcs_denoise_engine_options eo = {.device = d->cfg.device, .variance_out = true};
    d->engine_rc = mcs_denoise_engine_create(&eo, &d->engine, d->engine_error);
    if (d->engine_rc == MCS_OK)
        engine_budget_window(d);
}

/* Loop: the engine is ready or has failed; ends of iteration waiting for it go on. */
static void engine_built(uv_work_t *req, int status)
{
    struct mcstatd *d = req->data;
    if (status != 0 && d->engine_rc == MCS_OK) {
        mcs_denoise_engine_destroy(&d->engine);
        d->engine_rc = MCS_ERR_INTERNAL;
        snprintf(d->engine_error, sizeof d->engine_error, "the build was cancelled");
    }
    if (d->engine_rc == MCS_OK) {
        const struct mcs_denoise_engine_info *ei = mcs_denoise_engine_info(d->engine);
        mcs_log_info("denoise engine: %s (open %.0f ms, build %.0f ms)", ei->device, ei->open_ms,
                     ei->build_ms);
        d->engine_state = ENGINE_READY;
    } else {
        mcs_log_error("denoise engine: %s (jobs fail until a restart)", d->engine_error);
        d->engine_state = ENGINE_FAILED;
    }
    iter_engine_settled(d);
    mcstatd_maybe_exit(d);
}

static int start_engine_build(struct mcstatd *d)
{
    mcs_log_info("denoise engine: opening device '%s' and building the kernels (serving "
                 "meanwhile)",
                 d->cfg.device && d->cfg.device[0] ? d->cfg.device : "auto");
    d->engine_state = ENGINE_WARMING;
    d->engine_req.data = d;
    if (uv_queue_work(d->loop, &d->engine_req, engine_build, engine_built) != 0) {
        mcs_log_error("denoise engine: cannot queue its build on the thread pool");
        return 1;
    }
    return 0;
}

#define LOG_PORT_MAX 24 /* " (port 65535)" and room */

/* One line naming each endpoint the daemon serves ("" disables TCP, "" disables the socket). */
static void log_listening(const struct mcstatd *d)
{
    const bool tcp = d->cfg.listen[0] != '\0', unix_sock = d->cfg.unix_socket[0] != '\0';
    char port[LOG_PORT_MAX] = "";
    if (tcp)
        snprintf(port, sizeof port, " (port %d)", d->bound_port);
    mcs_log_info("listening on %s%s%s%s, state in %s", d->cfg.listen, port,
                 tcp && unix_sock ? " and " : "", d->cfg.unix_socket, d->cfg.state_dir);
}

static int start(struct mcstatd *d)
{
    char err[MCS_ERR_LEN] = "";
    resume_jobs(d);
    if (server_listen(d, err) != MCS_OK) {
        mcs_log_error("%s", err);
        return EXIT_USAGE;
    }
    if (start_engine_build(d) != 0)
        return 1;
    uv_timer_init(d->loop, &d->sweep);
    d->sweep.data = d;
    uv_timer_start(&d->sweep, on_sweep, (uint64_t)d->cfg.sweep_interval_ms,
                   (uint64_t)d->cfg.sweep_interval_ms);
    uv_signal_init(d->loop, &d->sigterm);
    uv_signal_init(d->loop, &d->sigint);
    d->sigterm.data = d->sigint.data = d;
    uv_signal_start(&d->sigterm, on_signal, SIGTERM);
    uv_signal_start(&d->sigint, on_signal, SIGINT);
    log_listening(d);
    return write_port_file(d);
}

int main(int argc, char **argv)
{
    mcs_log_set_prefix(PROGRAM_NAME);
    static struct mcstatd d; /* large (message scratch); one per process */
    if (config_init(&d.cfg) != MCS_OK)
        return 1;
    int rc = parse_args(argc, argv, &d.cfg);
    if (rc == 0) {
        /* A write to a peer that has gone (workers that say BYE and close at once) must fail
         * with EPIPE and close that connection, not end the daemon by SIGPIPE without a word. */
        signal(SIGPIPE, SIG_IGN);
        raise_nofile(&d.cfg);
        d.loop = uv_default_loop();
        d.started_ms = mcstatd_now_ms(&d);
        uv_mutex_init(&d.engine_lock);
        uv_mutex_init(&d.merge_lock);
        rc = start(&d);
        if (rc == 0)
            uv_run(d.loop, UV_RUN_DEFAULT);
        else
            uv_walk(d.loop, close_handle, NULL), uv_run(d.loop, UV_RUN_DEFAULT);
        uv_loop_close(d.loop);
        uv_mutex_destroy(&d.engine_lock);
        uv_mutex_destroy(&d.merge_lock);
    }
    while (d.lease_head)
        sched_release(&d, d.lease_head);
    while (d.jobs) {
        struct job *j = d.jobs;
        d.jobs = j->next;
        job_destroy(&j);
    }
    mcs_denoise_engine_destroy(&d.engine);
    mcs_wire_pool_fini(&d.tile_pool);
    ingest_fini(&d);
    config_fini(&d.cfg);
    return rc;
}
