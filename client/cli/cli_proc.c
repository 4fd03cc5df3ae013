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
