/*
 * cli_job: what `mcstat submit`, `mcstat fetch` and `mcstat demo` share — describing a scene
 * (the thin CLI never parses one: `mcstat-render --describe SCENE --json` beside it does),
 * building and sending JOB_SUBMIT, following a job until it ends, and downloading its
 * outputs with RESULT_FETCH into files written atomically (lib/mcs_outfile).
 *
 * Errors are reported through mcs_log (prefixed with the running command) and returned as
 * CLI_EXIT_FAILURE; nothing here exits the process.
 */
#ifndef CLI_JOB_H
#define CLI_JOB_H

#include <stdbool.h>
#include <stdint.h>

#include "cli_conn.h"

#define CLI_JOB_DEFAULT_SEED 1   /* job seed, as mcstat render's default */
#define CLI_JOB_POLL_MS      200 /* period of JOB_STATUS polls while waiting */

/**
 * Open a connection to `addr` (NULL: cli_conn_default) greeting as `node`. 0, or
 * CLI_EXIT_FAILURE after reporting why; on success cli_conn_close is mandatory.
 */
int cli_connect(const char *addr, const char *node, struct cli_conn *c);

/** What `mcstat-render --describe --json` says of a scene. */
struct cli_scene {
    char path[MCS_PROTO_PATH_MAX]; /* absolute path, as workers will open it */
    uint32_t width, height;        /* film */
    uint32_t maxdepth;
    double film_scale;
    char hash[MCS_PROTO_HASH_SIZE]; /* content hash workers verify */
    uint64_t features;              /* G-buffer features the scene needs (enum mcs_feature) */
    char features_why[MCS_PROTO_OPTION_STR_MAX]; /* why the others are left out; "" none */
    uint32_t channels; /* radiance channel mask (MCS_LAYOUT_CHANNELS_R: a grey scene; else RGB) */
    char channels_why[MCS_PROTO_OPTION_STR_MAX]; /* why colour is left out; "" when it is not */
};

/**
 * Resolve `path` to an absolute path and describe it with mcstat-render (its own error
 * messages pass through on stderr). 0, or CLI_EXIT_FAILURE (reported): a missing or
 * unreadable scene, a failed describe, an answer that does not parse.
 */
int cli_scene_describe(const char *path, struct cli_scene *out);

/** The job a submit asks for (a JOB_SUBMIT without the scene fields). */
struct cli_job_spec {
    const char *variant;
    uint8_t stop_kind;     /* enum mcs_proto_stop */
    uint64_t stop_spp;     /* MCS_STOP_SPP */
    double stop_value;     /* MCS_STOP_WALL seconds or MCS_STOP_THRESHOLD T */
    const char *reference; /* reference EXR (made absolute here) or NULL */
    uint64_t seed;
    uint32_t width, height;   /* 0: the scene's film */
    uint64_t spp_per_iter;    /* option spp_per_iteration; 0: the daemon's schedule */
    uint64_t eval_every;      /* option eval_every: measure every K-th iteration; 0: at images */
    bool guard_off;           /* option guard = false: the denoiser without its guard */
    bool lagged_budget;       /* option lagged_budget = true: the lagged-budget schedule */
    bool absolute_allocation; /* option allocation = "absolute": the paper's budget rule */
    bool all_features;        /* --features all: ignore what the scene lets the job leave out
                                 (G-buffer features and, on a grey scene, colour) */
};

#define CLI_JOB_EVAL_EVERY_MAX 1000000 /* the daemon's limit on eval_every */

/** Send JOB_SUBMIT for scene sc; *job_id on success. 0 or CLI_EXIT_FAILURE (reported). */
int cli_job_submit(struct cli_conn *c, const struct cli_scene *sc, const struct cli_job_spec *s,
                   uint64_t *job_id);

/**
 * Called for each JOB_INFO seen while waiting, with `changed` true when the iteration count
 * moved since the last call. Returns nonzero to stop waiting (the wait then fails).
 */
typedef int (*cli_job_progress_fn)(void *user, const struct mcs_msg_job_info *info, bool changed);

/**
 * Poll JOB_STATUS every CLI_JOB_POLL_MS until the job is done, failed or cancelled (or
 * `progress` asks to stop). *final gets the last record. 0 when the job is done; otherwise
 * CLI_EXIT_FAILURE, reported with the daemon's reason when it gives one.
 */
int cli_job_wait(struct cli_conn *c, uint64_t job_id, cli_job_progress_fn progress, void *user,
                 struct mcs_msg_job_info *final);

/** Local names of the fetched outputs, by enum mcs_proto_file (NULL: do not fetch). */
struct cli_fetch_names {
    const char *name[MCS_FILE_END];
};

/** The daemon's own names: result.exr, stats.exr, convergence.csv, preview.png, spp.png. */
extern const struct cli_fetch_names cli_fetch_default_names;

/**
 * Download the finished job's outputs into dir (created when missing) under `names`, each
 * written atomically; prints each path on stdout unless quiet. The result EXR is required;
 * another output the daemon does not serve is skipped with a warning. 0 or CLI_EXIT_FAILURE.
 */
int cli_job_fetch(struct cli_conn *c, uint64_t job_id, const char *dir,
                  const struct cli_fetch_names *names, bool quiet);

/** Name of a protocol job state ("queued", "running", ...; "unknown" outside the enum). */
const char *cli_job_state_name(uint8_t state);

/**
 * Parse the value s of option `opt` as a decimal integer in [min, max] into *out. 0, or -1
 * after reporting "invalid value 'S' for 'OPT'" (a usage error).
 */
int cli_parse_u64(const char *opt, const char *s, uint64_t min, uint64_t max, uint64_t *out);

/** Parse the value s of option `opt` as a finite number > 0; 0, or -1 (reported). */
int cli_parse_positive(const char *opt, const char *s, double *out);

/** mkdir -p (mode 0777 before the umask). 0, or -1 with errno set. */
int cli_make_dirs(const char *path);

#endif
