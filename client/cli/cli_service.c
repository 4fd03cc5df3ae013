/*
 * cli_service: an embedded mcstatd and its workers for a built-in.
 */
#include "cli_service.h"

#include <errno.h>
#include <ftw.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "mcs_log.h"

#define SERVICE_START_S     60.0 /* the daemon listens within this (OpenCL build included) */
#define SERVICE_STOP_S      30.0 /* a process stops within this after SIGTERM */
#define SERVICE_POLL_NS     50000000L
#define SERVICE_WORKER_ARGS 8
#define SERVICE_DAEMON_ARGS 14
#define SERVICE_U64_TEXT    sizeof "18446744073709551615"
#define NS_PER_S            1e9

void cli_service_init(struct cli_service *s)
{
    memset(s, 0, sizeof *s);
    s->conn.fd = -1;
}

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + (double)ts.tv_nsec / NS_PER_S;
}

static int make_tmp(struct cli_service *s, const char *prefix)
{
    const char *base = getenv("TMPDIR");
    base = base && base[0] ? base : "/tmp";
    if (snprintf(s->tmp, sizeof s->tmp, "%s/%s.XXXXXX", base, prefix) >= (int)sizeof s->tmp) {
        mcs_log_error("TMPDIR %s is too long", base);
        s->tmp[0] = '\0';
        return -1;
    }
    if (!mkdtemp(s->tmp)) {
        mcs_log_error("cannot create a temporary directory %s: %s", s->tmp, strerror(errno));
        s->tmp[0] = '\0';
        return -1;
    }
    snprintf(s->sock, sizeof s->sock, "%s/" CLI_SERVICE_SOCK_NAME, s->tmp);
    return 0;
}

static const char *log_file(const struct cli_service *s, const char *name, char *buf, size_t size)
{
    if ((size_t)snprintf(buf, size, "%s/%s", s->log_dir, name) >= size)
        buf[0] = '\0'; /* cli_children_start then reports that it cannot open "" */
    return buf;
}

/* mcstatd on the Unix socket only. */
static int start_daemon(struct cli_service *s, const struct cli_service_opts *o)
{
    char state[CLI_SERVICE_PATH_MAX], log[CLI_SERVICE_PATH_MAX];
    if (o->state_dir)
        snprintf(state, sizeof state, "%s", o->state_dir);
    else
        snprintf(state, sizeof state, "%s/state", s->tmp);
    char *argv[SERVICE_DAEMON_ARGS] = {NULL,        "--unix",   s->sock, "--listen",
                                       "",          "--state-dir", state,   "--device",
                                       (char *)o->device, "--set", "log_level=warn", NULL};
    return cli_children_start(&s->ch, "mcstatd", argv,
                              log_file(s, "mcstatd.log", log, sizeof log));
}

/* Connect once the daemon listens; fails when it ends, a signal comes or time runs out. */
static int await_daemon(struct cli_service *s, const char *node)
{
    char addr[CLI_SERVICE_PATH_MAX + sizeof "unix:"], err[MCS_ERR_LEN] = "";
    snprintf(addr, sizeof addr, "unix:%s", s->sock);
    const struct timespec nap = {0, SERVICE_POLL_NS};
    for (double t0 = now_s(); now_s() - t0 < SERVICE_START_S && !cli_signal_caught();) {
        if (access(s->sock, F_OK) == 0 && cli_conn_open(&s->conn, addr, node, err) == MCS_OK)
            return 0;
        const char *ended = cli_children_ended(&s->ch);
        if (ended) {
            mcs_log_error("%s ended at start-up (see %s/mcstatd.log)", ended, s->log_dir);
            return -1;
        }
        nanosleep(&nap, NULL);
    }
    if (!cli_signal_caught())
        mcs_log_error("mcstatd did not listen on %s within %.0f s%s%s", s->sock, SERVICE_START_S,
                      err[0] ? ": " : "", err);
    return -1;
}

static int start_workers(struct cli_service *s, const struct cli_service_opts *o)
{
    long cores = sysconf(_SC_NPROCESSORS_ONLN);
    s->threads = o->threads;
    if (s->threads == 0)
        s->threads = cores > (long)o->workers ? (uint64_t)cores / o->workers : 1;
    char addr[CLI_SERVICE_PATH_MAX + sizeof "unix:"], nthreads[SERVICE_U64_TEXT];
    snprintf(addr, sizeof addr, "unix:%s", s->sock);
    snprintf(nthreads, sizeof nthreads, "%llu", (unsigned long long)s->threads);
    for (uint64_t i = 0; i < o->workers; i++) {
        char log[CLI_SERVICE_PATH_MAX], name[sizeof "worker-.log" + SERVICE_U64_TEXT];
        snprintf(name, sizeof name, "worker-%llu.log", (unsigned long long)i + 1);
        char *argv[SERVICE_WORKER_ARGS] = {NULL,     "--connect",   addr,   "--threads",
                                           nthreads, "--log-level", "warn", NULL};
        if (cli_children_start(&s->ch, "mcstat-worker", argv, log_file(s, name, log, sizeof log)))
            return -1;
    }
    return 0;
}

int cli_service_start(struct cli_service *s, const struct cli_service_opts *o)
{
    if (make_tmp(s, o->tmp_prefix) != 0)
        return -1;
    snprintf(s->log_dir, sizeof s->log_dir, "%s", o->log_dir ? o->log_dir : s->tmp);
    return start_daemon(s, o) == 0 && await_daemon(s, o->node) == 0 && start_workers(s, o) == 0
               ? 0
               : -1;
}

const char *cli_service_ended(struct cli_service *s)
{
    return cli_children_ended(&s->ch);
}

static int remove_entry(const char *path, const struct stat *sb, int flag, struct FTW *ftw)
{
    (void)sb;
    (void)flag;
    (void)ftw;
    return remove(path);
}

int cli_remove_tree(const char *path)
{
    return nftw(path, remove_entry, FOPEN_MAX, FTW_DEPTH | FTW_PHYS);
}

void cli_service_stop(struct cli_service *s, bool keep_tmp)
{
    cli_conn_close(&s->conn);
    cli_children_stop(&s->ch, SERVICE_STOP_S);
    if (!s->tmp[0])
        return;
    if (keep_tmp)
        printf("   kept %s (daemon state and logs)\n", s->tmp);
    else
        cli_remove_tree(s->tmp);
}
