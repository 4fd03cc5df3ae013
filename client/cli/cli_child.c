/*
 * cli_child: starting, watching and stopping background siblings; catching stop signals.
 */
#include "cli_child.h"

#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <signal.h>
#include <stdio.h>
#include <string.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include "cli.h"
#include "mcs_log.h"

#define CHILD_POLL_NS 20000000L /* 20 ms between checks while stopping */
#define NS_PER_S      1e9
#define LOG_MODE      0600

static const int caught_signals[] = {SIGTERM, SIGINT, SIGHUP};
static volatile sig_atomic_t caught;

static void on_signal(int sig)
{
    caught = sig;
}

void cli_signals_catch(void)
{
    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;
    sigemptyset(&sa.sa_mask);
    sa.sa_flags = 0; /* no SA_RESTART: blocking calls return EINTR so the caller notices */
    for (size_t i = 0; i < sizeof caught_signals / sizeof caught_signals[0]; i++)
        sigaction(caught_signals[i], &sa, NULL);
}

int cli_signal_caught(void)
{
    return (int)caught;
}

void cli_die_of_signal(int sig)
{
    signal(sig, SIG_DFL);
    fflush(NULL);
    raise(sig);
}

int cli_children_start(struct cli_children *ch, const char *program, char **argv,
                       const char *log_path)
{
    if (ch->n >= CLI_CHILDREN_MAX) {
        mcs_log_error("too many processes");
        return -1;
    }
    char path[PATH_MAX];
    snprintf(path, sizeof path, "%s/%s", cli_self_dir(), program);
    const int log = open(log_path, O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, LOG_MODE);
    if (log < 0) {
        mcs_log_error("cannot open %s: %s", log_path, strerror(errno));
        return -1;
    }
    fflush(NULL);
    const pid_t parent = getpid();
    const pid_t pid = fork();
    if (pid == 0) {
        /* A parent killed outright (SIGKILL, a crash) cannot stop its children: the kernel
         * sends them SIGTERM instead, so a daemon checkpoints and workers finish their lease
         * rather than run on as orphans. The check after it closes the race with a parent that
         * died before the request was made. */
        if (prctl(PR_SET_PDEATHSIG, SIGTERM) != 0 || getppid() != parent)
            _exit(CLI_EXIT_FAILURE);
        dup2(log, STDOUT_FILENO);
        dup2(log, STDERR_FILENO);
        argv[0] = path;
        execv(path, argv);
        mcs_log_error("cannot run %s: %s", path, strerror(errno));
        _exit(CLI_EXIT_FAILURE);
    }
    close(log);
    if (pid < 0) {
        mcs_log_error("fork failed: %s", strerror(errno));
        return -1;
    }
    ch->pid[ch->n] = pid;
    ch->name[ch->n++] = program;
    return 0;
}

const char *cli_children_ended(struct cli_children *ch)
{
    for (int i = 0; i < ch->n; i++)
        if (ch->pid[i] > 0 && waitpid(ch->pid[i], NULL, WNOHANG) == ch->pid[i]) {
            ch->pid[i] = 0;
            return ch->name[i];
        }
    return NULL;
}

static int live_children(struct cli_children *ch)
{
    int live = 0;
    for (int i = 0; i < ch->n; i++) {
        if (ch->pid[i] > 0 && waitpid(ch->pid[i], NULL, WNOHANG) == ch->pid[i])
            ch->pid[i] = 0;
        live += ch->pid[i] > 0;
    }
    return live;
}

void cli_children_stop(struct cli_children *ch, double timeout_s)
{
    for (int i = ch->n - 1; i >= 0; i--) /* workers first, the daemon (started first) last */
        if (ch->pid[i] > 0)
            kill(ch->pid[i], SIGTERM);
    const struct timespec nap = {0, CHILD_POLL_NS};
    for (double t = 0; t < timeout_s && live_children(ch) > 0; t += CHILD_POLL_NS / NS_PER_S)
        nanosleep(&nap, NULL);
    for (int i = 0; i < ch->n; i++)
        if (ch->pid[i] > 0) {
            mcs_log_warn("%s did not stop within %.0f s: killed", ch->name[i], timeout_s);
            kill(ch->pid[i], SIGKILL);
            while (waitpid(ch->pid[i], NULL, 0) < 0 && errno == EINTR)
                continue;
            ch->pid[i] = 0;
        }
}
