/*
 * cli_child: background service processes of a built-in (the demo's mcstatd and workers),
 * and the terminating signals that must stop them.
 *
 * Children are siblings of mcstat started with their output in a log file; they stay in
 * mcstat's process group. cli_children_stop sends each SIGTERM (the daemon checkpoints and
 * says BYE, a worker finishes its tile), waits a bounded time and SIGKILLs what is left, so
 * mcstat never leaves a process behind. cli_signals_catch records SIGTERM, SIGINT and SIGHUP
 * in a flag (no SA_RESTART: a blocking wait returns EINTR) for the caller to poll.
 */
#ifndef CLI_CHILD_H
#define CLI_CHILD_H

#include <stdbool.h>
#include <sys/types.h>

#define CLI_CHILDREN_MAX 17 /* the daemon and up to 16 workers */

struct cli_children {
    pid_t pid[CLI_CHILDREN_MAX];        /* 0: ended and reaped */
    const char *name[CLI_CHILDREN_MAX]; /* program, for messages (static strings) */
    int n;
};

/**
 * Start the sibling executable `program` with the NULL-terminated argv (argv[0] replaced by
 * its path), stdout and stderr appended to log_path. 0, or -1 (reported).
 */
int cli_children_start(struct cli_children *ch, const char *program, char **argv,
                       const char *log_path);

/** The name of a child that has ended since the last call (reaped), or NULL. */
const char *cli_children_ended(struct cli_children *ch);

/** SIGTERM every live child, wait up to timeout_s, SIGKILL and reap the rest. */
void cli_children_stop(struct cli_children *ch, double timeout_s);

/** Record SIGTERM, SIGINT and SIGHUP instead of dying of them. */
void cli_signals_catch(void);

/** The last signal recorded (0: none). */
int cli_signal_caught(void);

/** Die of `sig` as if it had not been caught (after the caller cleaned up). */
void cli_die_of_signal(int sig);

#endif
