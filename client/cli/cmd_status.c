/*
 * mcstat status / mcstat health: what mcstatd is doing.
 *
 * `status` prints one row per job (JOB_LIST) or the row of one job (JOB_STATUS): id, state,
 * variant, film, iterations, mean spp, elapsed wall time and the estimated relMSE of the
 * noisy mean; --json prints the daemon's STATUS document instead (for one job or all).
 * `health` sends HEALTH and exits 0 only when the daemon answers and says "ok".
 */
#include <getopt.h>
#include <jansson.h>
#include <limits.h>
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "cli.h"
#include "cli_job.h"
#include "mcs_log.h"

#define STATUS_NODE    "mcstat status"
#define HEALTH_OK      "ok" /* the HEALTH document's "status" when the daemon is serving */
#define STATUS_JOB_MAX UINT64_MAX

struct status_opts {
    const char *addr;
    uint64_t job; /* 0: every job */
    bool json;
};

static void status_usage(FILE *f)
{
    fprintf(f, "usage: mcstat status [JOB] [--json] [--connect ADDR]\n\n"
               "Print mcstatd's jobs, one per line (or the job JOB): id, state, variant, film\n"
               "size, iterations done, mean samples per pixel, elapsed wall time and the\n"
               "estimated relMSE of the noisy mean.\n\n"
               "options:\n"
               "  --json          print the daemon's STATUS document (JSON) instead\n"
               "  --connect ADDR  HOST:PORT or unix:PATH (default $" CLI_CONN_ENV
               ", else " CLI_CONN_DEFAULT_ADDR ")\n"
               "  -h, --help      this help\n\n" CLI_EXIT_HELP("no daemon, or no such job"));
}

static void health_usage(FILE *f)
{
    fprintf(f, "usage: mcstat health [--json] [--connect ADDR]\n\n"
               "Ask mcstatd whether it is serving (HEALTH) and print its answer.\n\n"
               "options:\n"
               "  --json          print the daemon's HEALTH document (JSON)\n"
               "  --connect ADDR  HOST:PORT or unix:PATH (default $" CLI_CONN_ENV
               ", else " CLI_CONN_DEFAULT_ADDR ")\n"
               "  -h, --help      this help\n\n" CLI_EXIT_HELP(
                   "no daemon, or it is not healthy (stopping)"));
}

enum { OPT_JSON = UCHAR_MAX + 1, OPT_CONNECT };

/* 1: help printed; 0: parsed; -1: usage error (reported). `cmd` is "status" or "health". */
static int parse_args(const char *cmd, int argc, char **argv, struct status_opts *o)
{
    static const struct option longopts[] = {{"json", no_argument, NULL, OPT_JSON},
                                             {"connect", required_argument, NULL, OPT_CONNECT},
                                             {"help", no_argument, NULL, 'h'},
                                             {NULL, 0, NULL, 0}};
    const bool status = strcmp(cmd, "status") == 0;
    memset(o, 0, sizeof *o);
    opterr = 0;
    optind = 1;
    for (int ch; (ch = getopt_long(argc, argv, ":h", longopts, NULL)) != -1;) {
        if (ch == 'h') {
            (status ? status_usage : health_usage)(stdout);
            return 1;
        }
        if (ch == OPT_JSON)
            o->json = true;
        else if (ch == OPT_CONNECT)
            o->addr = optarg;
        else {
            cli_option_error(cmd, ch, argv, longopts);
            return -1;
        }
    }
    if (status && optind < argc &&
        cli_parse_u64("JOB", argv[optind++], 1, STATUS_JOB_MAX, &o->job) != 0)
        return -1;
    if (optind < argc) {
        mcs_log_error("unexpected argument '%s' (see 'mcstat %s --help')", argv[optind], cmd);
        return -1;
    }
    return 0;
}

static void print_header(void)
{
    printf("%-6s %-9s %-10s %-11s %5s %9s %9s %10s\n", "JOB", "STATE", "VARIANT", "FILM", "ITER",
           "MEAN_SPP", "ELAPSED", "EST_RELMSE");
}

static void print_row(const struct mcs_msg_job_info *j)
{
    char film[sizeof "32768x32768"], est[sizeof "-1.0000e+300"];
    snprintf(film, sizeof film, "%ux%u", j->width, j->height);
    if (isfinite(j->relmse_estimate))
        snprintf(est, sizeof est, "%.4g", j->relmse_estimate);
    else
        snprintf(est, sizeof est, "-");
    printf("%-6llu %-9s %-10s %-11s %5u %9.1f %8.1fs %10s\n", (unsigned long long)j->job_id,
           cli_job_state_name(j->state), j->variant, film, j->iteration, j->mean_spp, j->elapsed_s,
           est);
}

static int print_json(struct cli_conn *c, uint16_t type, uint64_t job, uint16_t want)
{
    struct mcs_msg m, r;
    char err[MCS_ERR_LEN];
    memset(&m, 0, sizeof m);
    m.type = type;
    m.u.status.job_id = job;
    if (cli_conn_request(c, &m, want, &r, err) != MCS_OK) {
        mcs_log_error("%s", err);
        return CLI_EXIT_FAILURE;
    }
    printf("%.*s\n", (int)r.u.json.len, r.u.json.json);
    mcs_msg_free(&r);
    return 0;
}

static int print_table(struct cli_conn *c, uint64_t job)
{
    struct mcs_msg m, r;
    char err[MCS_ERR_LEN];
    memset(&m, 0, sizeof m);
    m.type = job ? MCS_MSG_JOB_STATUS : MCS_MSG_JOB_LIST;
    if (job)
        m.u.job_ref.job_id = job; /* JOB_LIST keeps max_jobs 0: the daemon's limit */
    const uint16_t want = job ? MCS_MSG_JOB_INFO : MCS_MSG_JOB_LIST_REPLY;
    if (cli_conn_request(c, &m, want, &r, err) != MCS_OK) {
        mcs_log_error("%s", err);
        return CLI_EXIT_FAILURE;
    }
    print_header();
    if (job)
        print_row(&r.u.job_info);
    for (uint32_t i = 0; !job && i < r.u.job_list_reply.njobs; i++)
        print_row(&r.u.job_list_reply.jobs[i]);
    mcs_msg_free(&r);
    return 0;
}

int cmd_status(int argc, char **argv)
{
    mcs_log_set_prefix("mcstat status");
    struct status_opts o;
    const int parsed = parse_args("status", argc, argv, &o);
    if (parsed != 0)
        return parsed > 0 ? CLI_EXIT_OK : CLI_EXIT_USAGE;
    struct cli_conn c;
    if (cli_connect(o.addr, STATUS_NODE, &c) != 0)
        return CLI_EXIT_FAILURE;
    int rc = o.json ? print_json(&c, MCS_MSG_STATUS, o.job, MCS_MSG_STATUS_REPLY)
                    : print_table(&c, o.job);
    cli_conn_close(&c);
    return rc == 0 && fflush(stdout) == 0 ? CLI_EXIT_OK : CLI_EXIT_FAILURE;
}

/* Print the HEALTH document in a line; 0 when its status is "ok". */
static int health_summary(struct cli_conn *c, bool json)
{
    struct mcs_msg m, r;
    char err[MCS_ERR_LEN];
    memset(&m, 0, sizeof m);
    m.type = MCS_MSG_HEALTH;
    if (cli_conn_request(c, &m, MCS_MSG_HEALTH_REPLY, &r, err) != MCS_OK) {
        mcs_log_error("%s", err);
        return CLI_EXIT_FAILURE;
    }
    json_error_t jerr;
    json_t *doc = json_loadb(r.u.json.json, r.u.json.len, 0, &jerr);
    const char *st = json_string_value(json_object_get(doc, "status"));
    const bool ok = st && strcmp(st, HEALTH_OK) == 0;
    if (json)
        printf("%.*s\n", (int)r.u.json.len, r.u.json.json);
    else
        printf("%s: %s, up %.1f s, %lld connections, %lld jobs, %lld leases\n", c->addr,
               st ? st : "unreadable answer", json_number_value(json_object_get(doc, "uptime_s")),
               (long long)json_integer_value(json_object_get(doc, "connections")),
               (long long)json_integer_value(json_object_get(doc, "jobs")),
               (long long)json_integer_value(json_object_get(doc, "leases")));
    json_decref(doc);
    mcs_msg_free(&r);
    if (!ok)
        mcs_log_error("%s is not healthy (%s)", c->addr, st ? st : "no status in its answer");
    return ok ? 0 : CLI_EXIT_FAILURE;
}

int cmd_health(int argc, char **argv)
{
    mcs_log_set_prefix("mcstat health");
    struct status_opts o;
    const int parsed = parse_args("health", argc, argv, &o);
    if (parsed != 0)
        return parsed > 0 ? CLI_EXIT_OK : CLI_EXIT_USAGE;
    struct cli_conn c;
    if (cli_connect(o.addr, STATUS_NODE, &c) != 0)
        return CLI_EXIT_FAILURE;
    int rc = health_summary(&c, o.json);
    cli_conn_close(&c);
    return rc == 0 && fflush(stdout) == 0 ? CLI_EXIT_OK : CLI_EXIT_FAILURE;
}
