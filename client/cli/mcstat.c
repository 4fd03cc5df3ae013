/*
 * mcstat: the thin command-line client.
 *
 * Built-in subcommands run in this process and link libmcstat only; heavy ones (render,
 * denoise) are separate executables named mcstat-<sub> found beside this one, which replace
 * this process (execv) with the remaining arguments, git-style.
 */
#include "cli.h"

#include <stdio.h>
#include <string.h>

#include "mcs_log.h"

struct external_cmd {
    const char *name;    /* subcommand */
    const char *program; /* executable beside mcstat */
    const char *summary;
};

static const struct external_cmd external_cmds[] = {
    {"render", "mcstat-render", "render a pbrt-v3 scene into a statistics EXR"},
    {"denoise", "mcstat-denoise", "denoise a statistics EXR into a result EXR"},
    {"daemon", "mcstatd", "run the mcstatd daemon in the foreground"},
    {"worker", "mcstat-worker", "render tiles for a daemon (mcstat-worker)"},
};

struct builtin_cmd {
    const char *name;
    int (*run)(int argc, char **argv); /* argv[0] is the subcommand name */
    const char *summary;
};

static const struct builtin_cmd builtin_cmds[] = {
    {"demo", cmd_demo, "render and denoise the shipped Cornell box; print the error"},
    {"metrics", cmd_metrics, "error of an image against a reference (relMSE, MSE, RMSE, SMAPE)"},
    {"submit", cmd_submit, "submit a scene to the daemon as a job"},
    {"status", cmd_status, "the daemon's jobs, or one job"},
    {"health", cmd_health, "whether the daemon is serving"},
    {"fetch", cmd_fetch, "download a finished job's outputs"},
    {"report", cmd_report, "a job's error against run time: table and log-log plot"},
    {"compare", cmd_compare, "several runs (and other images) at equal error: table and plot"},
    {"reference", cmd_reference, "a long uniform render as a reference EXR (resumable)"},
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
    fprintf(out, "\n'mcstat <command> --help' describes each command.\n\n" CLI_EXIT_HELP(
                     "failure (an unreadable input, a failed step or check)"));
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
            return cli_exec_sibling(external_cmds[i].program, argc - 1, argv + 1);
    mcs_log_error("unknown %s '%s' (see 'mcstat help')", sub[0] == '-' ? "option" : "command", sub);
    return CLI_EXIT_USAGE;
}
