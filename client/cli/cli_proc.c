/*
 * Running the sibling executables (mcstat-render, mcstat-denoise) and reporting bad options.
 *
 * An external subcommand replaces `mcstat` (execv): the PID stays, so `kill -TERM` of the
 * process a user started reaches the program doing the work. A built-in that chains several
 * siblings (the demo) runs them as children and forwards the terminating signals it receives,
 * waiting with sigwaitinfo on a blocked set so that no signal can slip in between a check and
 * the wait.
 */
#include "cli.h"

#include <errno.h>
#include <getopt.h>
#include <limits.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>

#include "mcs_log.h"

#define CLI_EXEC_FAILED 127 /* child's exit status when execv fails (shell convention) */

/* Signals a user sends to stop a command; forwarded to a running step. */
static const int forwarded_signals[] = {SIGTERM, SIGINT, SIGHUP};

/* The long option whose val is `val` (NULL: none). */
static const struct option *long_option(const struct option *longopts, int val)
{
    for (const struct option *o = longopts; o->name; o++)
        if (o->val == val)
            return o;
    return NULL;
}

int cli_option_error(const char *cmd, int ch, char **argv, const struct option *longopts)
{
    const struct option *known = optopt ? long_option(longopts, optopt) : NULL;
    if (ch == ':') { /* the option is the last word: name it as written ("-o" or "--out") */
        mcs_log_error("missing value for '%s' (see 'mcstat %s --help')", argv[optind - 1], cmd);
    } else if (known) { /* "--json=1": a known option given a value */
        mcs_log_error("option '--%s' takes no value (see 'mcstat %s --help')", known->name, cmd);
    } else if (optopt > 0 && optopt <= UCHAR_MAX) {
        mcs_log_error("unknown option '-%c' (see 'mcstat %s --help')", optopt, cmd);
    } else { /* an unknown long option, just consumed; "--x=1" is named without its value */
        const char *word = argv[optind - 1];
        mcs_log_error("unknown option '%.*s' (see 'mcstat %s --help')", (int)strcspn(word, "="),
                      word, cmd);
    }
    return CLI_EXIT_USAGE;
}

const char *cli_self_dir(void)
{
    static char dir[PATH_MAX];
    if (dir[0])
        return dir;
    ssize_t len = readlink("/proc/self/exe", dir, sizeof dir - 1);
    if (len <= 0) {
        dir[0] = '\0';
        return dir;
    }
    dir[len] = '\0';
    char *slash = strrchr(dir, '/');
    if (slash)
        *slash = '\0';
    return dir;
}

/* argv with argv[0] replaced by the sibling's path, NULL-terminated; NULL on failure. */
static char **sibling_args(const char *name, int argc, char **argv, char path[PATH_MAX])
{
    const int w = snprintf(path, PATH_MAX, "%s/%s", cli_self_dir(), name);
    if (w < 0 || w >= PATH_MAX) {
        mcs_log_error("path of %s is too long", name);
        return NULL;
    }
    char **args = calloc((size_t)argc + 1, sizeof *args);
    if (!args) {
        mcs_log_error("out of memory");
        return NULL;
    }
    args[0] = path;
    for (int i = 1; i < argc; i++)
        args[i] = argv[i];
    return args;
}

int cli_exec_sibling(const char *name, int argc, char **argv)
{
    char path[PATH_MAX];
    char **args = sibling_args(name, argc, argv, path);
    if (!args)
        return CLI_EXIT_FAILURE;
    fflush(NULL);
    execv(path, args);
    mcs_log_error("cannot run %s: %s", path, strerror(errno));
    free(args);
    return CLI_EXIT_FAILURE;
}

static void forwarded_set(sigset_t *set)
{
    sigemptyset(set);
    for (size_t i = 0; i < sizeof forwarded_signals / sizeof forwarded_signals[0]; i++)
        sigaddset(set, forwarded_signals[i]);
}

/* Wait for `pid` with `wait_set` blocked; forwards its signals. Returns the last forwarded
 * signal (0: none) and the child's wait status in *status, or -1 when waiting failed. */
static int wait_forwarding(pid_t pid, const sigset_t *wait_set, int *status)
{
    int forwarded = 0;
    for (;;) {
        const pid_t done = waitpid(pid, status, WNOHANG);
        if (done == pid)
            return forwarded;
        if (done < 0 && errno != EINTR) {
            mcs_log_error("waitpid failed: %s", strerror(errno));
            return -1;
        }
        siginfo_t info;
        const int sig = sigwaitinfo(wait_set, &info);
        if (sig > 0 && sig != SIGCHLD) {
            kill(pid, sig);
            forwarded = sig;
        }
    }
}

/* Die of `sig` as if it had not been caught (the step it stopped has ended). */
static void die_of(int sig, const sigset_t *old_mask)
{
    signal(sig, SIG_DFL);
    sigprocmask(SIG_SETMASK, old_mask, NULL);
    raise(sig);
}

int cli_run_sibling(const char *name, int argc, char **argv)
{
    char path[PATH_MAX];
    char **args = sibling_args(name, argc, argv, path);
    if (!args)
        return CLI_EXIT_FAILURE;
    sigset_t wait_set, old_mask;
    forwarded_set(&wait_set);
    sigaddset(&wait_set, SIGCHLD); /* wakes the wait when the child ends */
    fflush(NULL);
    sigprocmask(SIG_BLOCK, &wait_set, &old_mask);
    const pid_t pid = fork();
    if (pid == 0) {
        sigprocmask(SIG_SETMASK, &old_mask, NULL); /* execv keeps the mask */
        execv(path, args);
        mcs_log_error("cannot run %s: %s", path, strerror(errno));
        _exit(CLI_EXEC_FAILED);
    }
    free(args);
    int status = 0, forwarded = -1;
    if (pid < 0)
        mcs_log_error("fork failed: %s", strerror(errno));
    else
        forwarded = wait_forwarding(pid, &wait_set, &status);
    if (forwarded > 0)
        die_of(forwarded, &old_mask);
    sigprocmask(SIG_SETMASK, &old_mask, NULL);
    if (forwarded < 0)
        return CLI_EXIT_FAILURE;
    if (WIFEXITED(status))
        return WEXITSTATUS(status) == CLI_EXEC_FAILED ? CLI_EXIT_FAILURE : WEXITSTATUS(status);
    mcs_log_error("%s was killed by signal %d", name, WIFSIGNALED(status) ? WTERMSIG(status) : 0);
    return CLI_EXIT_FAILURE;
}
