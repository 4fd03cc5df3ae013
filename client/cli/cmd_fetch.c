/*
 * mcstat fetch: download a finished job's outputs (RESULT_FETCH, chunked) into a directory.
 *
 * Files keep the daemon's names — result.exr (denoised RGB plus the noisy, variance and
 * feature layers), stats.exr (the final statistics) and convergence.csv (one row per
 * iteration) — and each appears whole or not at all (lib/mcs_outfile). Their paths are
 * printed on stdout, one per line.
 */
#include <getopt.h>
#include <limits.h>
#include <stdio.h>
#include <string.h>

#include "cli.h"
#include "cli_job.h"
#include "mcs_log.h"

#define FETCH_NODE    "mcstat fetch"
#define FETCH_JOB_MAX UINT64_MAX

struct fetch_opts {
    const char *addr, *dir;
    uint64_t job;
};

static void fetch_usage(FILE *f)
{
    fprintf(f, "usage: mcstat fetch JOB -o DIR [--connect ADDR]\n\n"
               "Download the outputs of the finished job JOB into DIR (created when missing):\n"
               "result.exr, stats.exr and convergence.csv. Each file is written whole or not\n"
               "at all; their paths are printed, one per line.\n\n"
               "options:\n"
               "  -o, --out DIR   output directory\n"
               "  --connect ADDR  HOST:PORT or unix:PATH (default $" CLI_CONN_ENV
               ", else " CLI_CONN_DEFAULT_ADDR ")\n"
               "  -h, --help      this help\n\n" CLI_EXIT_HELP(
                   "no daemon, no such finished job, or a file could not be written"));
}

enum { OPT_CONNECT = UCHAR_MAX + 1 };

/* 1: help printed; 0: parsed; -1: usage error (reported). */
static int parse_args(int argc, char **argv, struct fetch_opts *o)
{
    static const struct option longopts[] = {{"out", required_argument, NULL, 'o'},
                                             {"connect", required_argument, NULL, OPT_CONNECT},
                                             {"help", no_argument, NULL, 'h'},
                                             {NULL, 0, NULL, 0}};
    memset(o, 0, sizeof *o);
    opterr = 0;
    optind = 1;
    for (int ch; (ch = getopt_long(argc, argv, ":ho:", longopts, NULL)) != -1;) {
        if (ch == 'h') {
            fetch_usage(stdout);
            return 1;
        }
        if (ch == 'o')
            o->dir = optarg;
        else if (ch == OPT_CONNECT)
            o->addr = optarg;
        else {
            cli_option_error("fetch", ch, argv, longopts);
            return -1;
        }
    }
    if (optind >= argc || !o->dir) {
        mcs_log_error("need a job id and -o DIR (see 'mcstat fetch --help')");
        return -1;
    }
    if (cli_parse_u64("JOB", argv[optind++], 1, FETCH_JOB_MAX, &o->job) != 0)
        return -1;
    if (optind < argc) {
        mcs_log_error("unexpected argument '%s' (see 'mcstat fetch --help')", argv[optind]);
        return -1;
    }
    return 0;
}

int cmd_fetch(int argc, char **argv)
{
    mcs_log_set_prefix("mcstat fetch");
    struct fetch_opts o;
    const int parsed = parse_args(argc, argv, &o);
    if (parsed != 0)
        return parsed > 0 ? CLI_EXIT_OK : CLI_EXIT_USAGE;
    struct cli_conn c;
    if (cli_connect(o.addr, FETCH_NODE, &c) != 0)
        return CLI_EXIT_FAILURE;
    const int rc = cli_job_fetch(&c, o.job, o.dir, &cli_fetch_default_names, false);
    cli_conn_close(&c);
    return rc == 0 ? CLI_EXIT_OK : CLI_EXIT_FAILURE;
}
