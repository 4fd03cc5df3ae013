/*
 * mcstat-worker: the networked render worker (`mcstat worker ...` runs it git-style).
 *
 *   mcstat-worker --connect HOST:PORT|unix:PATH [--threads N] [--log-level L]
 *
 * Leases tiles from mcstatd, renders exactly the samples each lease names on all render
 * threads and returns their statistics (worker_loop.h). It runs until SIGTERM or SIGINT:
 * the lease being rendered is finished and sent, then BYE, exit 0. While the daemon is away
 * it reconnects with exponential backoff; a BYE from the daemon (shutdown) is a reconnect too.
 *
 * Exit status: 0 stopped by a signal, 1 could not run, 2 bad usage.
 */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <fcntl.h>
#include <getopt.h>
#include <inttypes.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "mcs_log.h"
#include "mcs_opt.h"
#include "render.h"
#include "worker_loop.h"

#define WORKER_PROG       "mcstat-worker"
#define WORKER_EXIT_OK    0
#define WORKER_EXIT_FAIL  1
#define WORKER_EXIT_USAGE 2
#define WORKER_NODE_MAX   64 /* bytes of the node name, NUL included (MCS_PROTO_NAME_MAX) */

static volatile sig_atomic_t worker_stop; /* set by the handler only */
static int worker_wake_wr = -1;           /* the handler writes here to wake the I/O thread */

static void worker_on_signal(int sig)
{
    (void)sig;
    int saved = errno;
    worker_stop = 1;
    const char byte = 1;
    ssize_t k = write(worker_wake_wr, &byte, 1);
    (void)k;
    errno = saved;
}

static void worker_usage(FILE *f)
{
    fprintf(f,
            "usage: mcstat worker --connect HOST:PORT|unix:PATH [options]\n"
            "\n"
            "Render tiles for an mcstatd daemon: lease, render exactly the leased samples, send\n"
            "their statistics back. Runs until SIGTERM/SIGINT (finishes and sends the tile in\n"
            "hand, then exits); reconnects with backoff while the daemon is away.\n"
            "\n"
            "options:\n"
            "  -c, --connect ADDR  the daemon: HOST:PORT (e.g. 127.0.0.1:7411) or unix:PATH\n"
            "  --threads N         render threads (default: the online cores, here %u)\n"
            "  --log-level L       error, warn, info (default), debug\n"
            "  -V, --version       print the version\n"
            "  -h, --help          this text\n"
            "\n"
            "exit status: 0 stopped by a signal, 1 could not run, 2 bad usage\n",
            (unsigned)render_online_cores());
}

enum { WORKER_OPT_THREADS = 256, WORKER_OPT_LOG_LEVEL };

static const struct option worker_longopts[] = {
    {"connect", required_argument, NULL, 'c'},
    {"threads", required_argument, NULL, WORKER_OPT_THREADS},
    {"log-level", required_argument, NULL, WORKER_OPT_LOG_LEVEL},
    {"version", no_argument, NULL, 'V'},
    {"help", no_argument, NULL, 'h'},
    {NULL, 0, NULL, 0}};

static bool worker_threads(const char *s, uint32_t *out)
{
    char *end = NULL;
    errno = 0;
    unsigned long v = s && *s >= '0' && *s <= '9' ? strtoul(s, &end, 10) : 0;
    if (errno != 0 || !end || *end != '\0' || v < 1 || v > RENDER_THREADS_MAX) {
        mcs_log_error("--threads: '%s' is not an integer in [1, %d]", s ? s : "",
                      RENDER_THREADS_MAX);
        return false;
    }
    *out = (uint32_t)v;
    return true;
}

static bool worker_option(struct worker_options *o, int ch, const char *v, const char **addr)
{
    int lvl;
    switch (ch) {
    case 'c': *addr = v; return true;
    case WORKER_OPT_THREADS: return worker_threads(v, &o->threads);
    case WORKER_OPT_LOG_LEVEL:
        lvl = mcs_log_level_parse(v);
        if (lvl < 0) {
            mcs_log_error("--log-level: expected error, warn, info or debug, got '%s'", v);
            return false;
        }
        mcs_log_set_level((enum mcs_log_level)lvl);
        return true;
    default: return false;
    }
}

/* Returns -1 to go on, else the exit status. */
static int worker_parse(struct worker_options *o, int argc, char **argv)
{
    const char *addr = NULL;
    opterr = 0;
    for (;;) {
        int ch = getopt_long(argc, argv, ":c:Vh", worker_longopts, NULL);
        if (ch == -1)
            break;
        if (ch == '?' || ch == ':') {
            mcs_opt_report_error(ch, argv, worker_longopts, "--help");
            return WORKER_EXIT_USAGE;
        }
        if (ch == 'h') {
            worker_usage(stdout);
            return WORKER_EXIT_OK;
        }
        if (ch == 'V') {
            printf("%s %s\n", WORKER_PROG, MCSTAT_VERSION);
            return WORKER_EXIT_OK;
        }
        if (!worker_option(o, ch, optarg, &addr))
            return WORKER_EXIT_USAGE;
    }
    if (optind < argc) {
        mcs_log_error("unexpected argument '%s' (see --help)", argv[optind]);
        return WORKER_EXIT_USAGE;
    }
    if (!addr) {
        mcs_log_error("no daemon given (--connect HOST:PORT or unix:PATH; see --help)");
        return WORKER_EXIT_USAGE;
    }
    char err[MCS_ERR_LEN] = "";
    if (worker_addr_parse(addr, &o->addr, err) != MCS_OK) {
        mcs_log_error("--connect: %s", err);
        return WORKER_EXIT_USAGE;
    }
    return -1;
}

/* The wake-up pipe (non-blocking both ends) and the stop signals. */
static bool worker_signals(int pipefd[2])
{
    if (pipe(pipefd) != 0) {
        mcs_log_error("pipe: %s", strerror(errno));
        return false;
    }
    for (int i = 0; i < 2; i++)
        if (fcntl(pipefd[i], F_SETFL, O_NONBLOCK) != 0 || fcntl(pipefd[i], F_SETFD, FD_CLOEXEC))
            return false;
    worker_wake_wr = pipefd[1];
    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = worker_on_signal;
    sigemptyset(&sa.sa_mask);
    return sigaction(SIGTERM, &sa, NULL) == 0 && sigaction(SIGINT, &sa, NULL) == 0;
}

int main(int argc, char **argv)
{
    mcs_log_set_prefix(WORKER_PROG);
    struct worker_options o = {.threads = 0};
    int rc = worker_parse(&o, argc, argv);
    if (rc >= 0)
        return rc;
    if (o.threads == 0)
        o.threads = render_online_cores();
    char node[WORKER_NODE_MAX] = WORKER_PROG;
    if (gethostname(node, sizeof node) != 0)
        snprintf(node, sizeof node, "%s", WORKER_PROG);
    node[sizeof node - 1] = '\0';
    o.node = node;
    int pipefd[2] = {-1, -1};
    if (!worker_signals(pipefd)) {
        mcs_log_error("cannot set up the stop signals");
        return WORKER_EXIT_FAIL;
    }
    rc = worker_run(&o, &worker_stop, pipefd[0], pipefd[1]);
    close(pipefd[0]);
    close(pipefd[1]);
    return rc;
}
