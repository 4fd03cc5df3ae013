/*
 * The thin `mcstat` CLI: shared declarations of its built-in subcommands.
 *
 * Each built-in is `int cmd_<name>(int argc, char **argv)` with argv[0] the subcommand name;
 * it returns the process exit status. Heavy subcommands are separate executables found beside
 * `mcstat` (git style) and are listed in mcstat.c's table of external commands.
 */
#ifndef MCS_CLI_H
#define MCS_CLI_H

#define CLI_EXIT_OK      0
#define CLI_EXIT_FAILURE 1
#define CLI_EXIT_USAGE   2

int cmd_demo(int argc, char **argv);
int cmd_metrics(int argc, char **argv);

/** Directory holding the running executable (for sibling lookup); "" if unknown. */
const char *cli_self_dir(void);

/** Run the sibling executable `name` with argv (argv[0] replaced); returns its exit status. */
int cli_run_sibling(const char *name, int argc, char **argv);

#endif
