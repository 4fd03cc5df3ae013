/*
 * The thin `mcstat` CLI: shared declarations of its built-in subcommands.
 *
 * Each built-in is `int cmd_<name>(int argc, char **argv)` with argv[0] the subcommand name;
 * it returns the process exit status (CLI_EXIT_*, documented in every --help). Heavy
 * subcommands are separate executables found beside `mcstat` (git style) and are listed in
 * mcstat.c's table of external commands. Built-ins parse with getopt_long (optstring starting
 * with ':', so a missing value is told apart from an unknown option; long-only options take
 * vals above UCHAR_MAX) and report a bad option with cli_option_error; their messages go to
 * stderr through mcs_log, prefixed "mcstat <name>".
 */
#ifndef MCS_CLI_H
#define MCS_CLI_H

#define CLI_EXIT_OK      0 /* success */
#define CLI_EXIT_FAILURE 1 /* an input, a step or a check failed */
#define CLI_EXIT_USAGE   2 /* bad command line */

/* The exit-status paragraph every --help ends with; `failure` says what 1 means there. */
#define CLI_EXIT_HELP(failure) "exit status: 0 success, 1 " failure ", 2 usage error\n"

int cmd_demo(int argc, char **argv);
int cmd_metrics(int argc, char **argv);
int cmd_submit(int argc, char **argv);
int cmd_status(int argc, char **argv);
int cmd_health(int argc, char **argv);
int cmd_fetch(int argc, char **argv);
int cmd_report(int argc, char **argv);
int cmd_compare(int argc, char **argv);
int cmd_reference(int argc, char **argv);

struct option;

/**
 * Report getopt_long's error return `ch` ('?': unknown option or a value given to an option
 * that takes none, ':': missing value) for the option getopt_long just read from argv with
 * `longopts`, as "unknown option '--x'", "option '--json' takes no value" or "missing value
 * for '--out'", with a pointer to `mcstat <cmd> --help`. Returns CLI_EXIT_USAGE.
 */
int cli_option_error(const char *cmd, int ch, char **argv, const struct option *longopts);

/** Directory holding the running executable (for sibling lookup); "" if unknown. */
const char *cli_self_dir(void);

/**
 * Replace this process with the sibling executable `name` run with argv (argv[0] replaced),
 * so that the PID, and with it every signal sent to `mcstat`, goes to the sibling itself.
 * Returns (CLI_EXIT_FAILURE, reported) only when the sibling cannot be started.
 */
int cli_exec_sibling(const char *name, int argc, char **argv);

#endif
