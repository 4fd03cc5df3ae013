/*
 * mcs_opt: one wording for command-line option errors in every mcstat program.
 *
 * Every program parses its options with getopt_long, opterr = 0 and an optstring starting
 * with ':' (so a missing value is told apart from an unknown option), and hands getopt_long's
 * error return to mcs_opt_report_error, which logs (mcs_log, error level) one of:
 *   unknown option '--x' / unknown option '-x'
 *   option '--json' takes no value
 *   missing value for '--out'
 * followed by "(see HINT)", e.g. "(see --help)" or "(see 'mcstat submit --help')".
 */
#ifndef MCS_OPT_H
#define MCS_OPT_H

#include <getopt.h>

/**
 * Report getopt_long's error return ch ('?' or ':') for the option it just read from argv with
 * longopts. hint (e.g. "--help") names where the usage is explained.
 */
void mcs_opt_report_error(int ch, char **argv, const struct option *longopts, const char *hint);

#endif
