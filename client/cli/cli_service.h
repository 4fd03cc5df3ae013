/*
 * cli_service: an embedded service for a built-in (`mcstat demo`, `mcstat reference`) —
 * mcstatd and N mcstat-worker processes on a Unix socket in a fresh temporary directory,
 * and one client connection to the daemon.
 *
 * The socket always lives in the temporary directory (a Unix socket path is limited to about
 * 100 bytes); the daemon's state directory and the logs go where the caller says, by default
 * into the temporary directory too. cli_service_stop stops every process (SIGTERM, then
 * SIGKILL after a bound: the daemon checkpoints on SIGTERM), closes the connection and
 * removes the temporary directory unless asked to keep it. Errors are reported through
 * mcs_log; nothing here exits the process. Signals are the caller's (cli_signals_catch).
 */
#ifndef CLI_SERVICE_H
#define CLI_SERVICE_H

#include <stdbool.h>
#include <stdint.h>

#include "cli_child.h"
#include "cli_conn.h"

#define CLI_SERVICE_TMP_MAX     512 /* bytes of the temporary directory's path */
#define CLI_SERVICE_SOCK_NAME   "mcstatd.sock"
#define CLI_SERVICE_MAX_WORKERS (CLI_CHILDREN_MAX - 1)
#define CLI_SERVICE_PATH_MAX    4096

/** What to start. */
struct cli_service_opts {
    const char *tmp_prefix; /* temporary directory's name before its XXXXXX, e.g. "mcstat-demo" */
    const char *state_dir;  /* the daemon's state directory; NULL: TMP/state */
    const char *log_dir;    /* mcstatd.log, worker-K.log; NULL: TMP */
    const char *device;     /* the daemon's denoise device (auto, cpu, opencl[:P:D]) */
    const char *node;       /* the client's node name in HELLO */
    uint64_t workers;       /* 1..CLI_SERVICE_MAX_WORKERS */
    uint64_t threads;       /* render threads per worker; 0: the online cores shared out */
};

/** What was started, for the cleanup on every path. Zero it (conn.fd = -1) before start. */
struct cli_service {
    char tmp[CLI_SERVICE_TMP_MAX], sock[CLI_SERVICE_TMP_MAX + sizeof CLI_SERVICE_SOCK_NAME];
    char log_dir[CLI_SERVICE_PATH_MAX];
    struct cli_children ch;
    struct cli_conn conn;
    uint64_t threads; /* render threads each worker was given */
};

/** Empty s for cli_service_start (and a cleanup that finds nothing to stop). */
void cli_service_init(struct cli_service *s);

/**
 * Make the temporary directory, start mcstatd, connect once it listens, start the workers.
 * 0, or -1 (reported; a signal caught meanwhile also ends the wait with -1). Whatever
 * started is left in s for cli_service_stop, which is mandatory either way.
 */
int cli_service_start(struct cli_service *s, const struct cli_service_opts *o);

/** The name of a child process that has ended since the last call, or NULL. */
const char *cli_service_ended(struct cli_service *s);

/** Stop every process, close the connection, remove the temporary directory unless kept. */
void cli_service_stop(struct cli_service *s, bool keep_tmp);

/** rm -r path (files and directories, links not followed). 0, or -1 with errno set. */
int cli_remove_tree(const char *path);

#endif
