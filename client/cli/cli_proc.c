/*
 * Running the sibling executables (mcstat-render, mcstat-denoise) and reporting bad options.
 *
 * An external subcommand replaces `mcstat` (execv): the PID stays, so `kill -TERM` of the
 * process a user started reaches the program doing the work. (Siblings run as children, as
 * the demo runs the service, are cli_child's.)
 */
#include "cli.h"

#include <errno.h>
#include <getopt.h>
#include <limits.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "mcs_log.h"
#include "mcs_opt.h"

#define CLI_HINT_MAX 64 /* bytes of "'mcstat <cmd> --help'" */

int cli_option_error(const char *cmd, int ch, char **argv, const struct option *longopts)
{
    char hint[CLI_HINT_MAX];
    snprintf(hint, sizeof hint, "'mcstat %s --help'", cmd);
    mcs_opt_report_error(ch, argv, longopts, hint);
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
