/*
 * mcstat: the thin command-line client.
 *
 * Built-in subcommands run in this process and link libmcstat only; heavy ones (render,
 * denoise, worker) are separate executables named mcstat-<sub> found beside this one, run
 * git-style with the remaining arguments.
 */
#include "cli.h"

#include <errno.h>
#include <limits.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>

#include "mcs_log.h"

struct external_cmd {
    const char *name;    /* subcommand */
    const char *program; /* executable beside mcstat */
    const char *summary;
};

static const struct external_cmd external_cmds[] = {
    {"render", "mcstat-render", "render a pbrt-v3 scene into a statistics EXR"},
    {"denoise", "mcstat-denoise", "denoise a statistics EXR into a result EXR"},
};

struct builtin_cmd {
    const char *name;
    int (*run)(int argc, char **argv); /* argv[0] is the subcommand name */
    const char *summary;
};

static const struct builtin_cmd builtin_cmds[] = {
    {"demo", cmd_demo, "render and denoise the shipped Cornell box; print the error"},
    {"metrics", cmd_metrics, "error of an image against a reference (relMSE, MSE, RMSE, SMAPE)"},
};

static void usage(FILE *out)
{
    fprintf(out, "usage: mcstat <command> [options]\n\ncommands:\n");
    for (size_t i = 0; i < sizeof external_cmds / sizeof external_cmds[0]; i++)
        fprintf(out, "  %-10s %s\n", external_cmds[i].name, external_cmds[i].summary);
    for (size_t i = 0; i < sizeof builtin_cmds / sizeof builtin_cmds[0]; i++)
        fprintf(out, "  %-10s %s\n", builtin_cmds[i].name, builtin_cmds[i].summary);
    fprintf(out, "  %-10s %s\n", "version", "print the version");
    fprintf(out, "  %-10s %s\n", "help", "print this help");
    fprintf(out, "\n'mcstat <command> --help' describes each command.\n");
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

int cli_run_sibling(const char *name, int argc, char **argv)
{
    char path[PATH_MAX];
    int w = snprintf(path, sizeof path, "%s/%s", cli_self_dir(), name);
    if (w < 0 || (size_t)w >= sizeof path) {
        mcs_log_error("path of %s is too long", name);
        return CLI_EXIT_FAILURE;
    }
    char **args = calloc((size_t)argc + 1, sizeof *args);
    if (!args) {
        mcs_log_error("out of memory");
        return CLI_EXIT_FAILURE;
    }
    args[0] = path;
    for (int i = 1; i < argc; i++)
        args[i] = argv[i];
    fflush(NULL);
    pid_t pid = fork();
    if (pid == 0) {
        execv(path, args);
        mcs_log_error("cannot run %s: %s", path, strerror(errno));
        _exit(127);
    }
    free(args);
    if (pid < 0) {
        mcs_log_error("fork failed: %s", strerror(errno));
        return CLI_EXIT_FAILURE;
    }
    int status;
    while (waitpid(pid, &status, 0) < 0) {
        if (errno != EINTR) {
            mcs_log_error("waitpid failed: %s", strerror(errno));
            return CLI_EXIT_FAILURE;
        }
    }
    if (WIFEXITED(status))
        return WEXITSTATUS(status);
    mcs_log_error("%s was killed by signal %d", name, WIFSIGNALED(status) ? WTERMSIG(status) : 0);
    return CLI_EXIT_FAILURE;
}

int main(int argc, char **argv)
{
    mcs_log_set_prefix("mcstat");
    if (argc < 2) {
        usage(stderr);
        return CLI_EXIT_USAGE;
    }
    const char *sub = argv[1];
    if (strcmp(sub, "help") == 0 || strcmp(sub, "--help") == 0 || strcmp(sub, "-h") == 0) {
        usage(stdout);
        return CLI_EXIT_OK;
    }
    if (strcmp(sub, "version") == 0 || strcmp(sub, "--version") == 0) {
        printf("mcstat %s\n", MCSTAT_VERSION);
        return CLI_EXIT_OK;
    }
    for (size_t i = 0; i < sizeof builtin_cmds / sizeof builtin_cmds[0]; i++)
        if (strcmp(sub, builtin_cmds[i].name) == 0)
            return builtin_cmds[i].run(argc - 1, argv + 1);
    for (size_t i = 0; i < sizeof external_cmds / sizeof external_cmds[0]; i++)
        if (strcmp(sub, external_cmds[i].name) == 0)
            return cli_run_sibling(external_cmds[i].program, argc - 1, argv + 1);
    mcs_log_error("unknown command '%s' (see 'mcstat help')", sub);
    return CLI_EXIT_USAGE;
}
