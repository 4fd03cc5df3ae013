/*
 * config: mcstatd's settings, one table (STYLE.md rule 21).
 *
 * Every tunable of the daemon is a row of the table in config.c: name, type, bounds, default
 * and the field it fills. config/mcstatd.conf documents each key; the same keys are accepted
 * on the command line as --set KEY=VALUE, applied after the file, so tests and operators use
 * one vocabulary. Nothing here allocates except the string fields, which config_fini frees.
 */
#ifndef CONFIG_H
#define CONFIG_H

#include <stdint.h>

#include "mcs_result.h"

struct config {
    char *listen;                  /* TCP address HOST:PORT (loopback only); "" disables */
    char *unix_socket;             /* Unix-domain socket path (mode 0600); "" disables */
    char *state_dir;               /* job directories and checkpoints */
    char *port_file;               /* written with the bound TCP port once listening; "" none */
    char *device;                  /* denoise device: auto, cpu, opencl[:P:D] */
    char *log_level;               /* error, warn, info, debug */
    int64_t max_connections;       /* open connections at once; more get ERROR and close */
    int64_t nofile_limit;          /* RLIMIT_NOFILE raised to at least this at start */
    int64_t max_payload;           /* bytes of one message payload accepted */
    int64_t write_queue_cap;       /* bytes queued to one connection before reading pauses */
    int64_t handshake_timeout_ms;  /* HELLO must arrive within this */
    int64_t idle_timeout_ms;       /* a connection silent this long is closed */
    int64_t lease_timeout_ms;      /* a lease not renewed or answered within this expires */
    int64_t sweep_interval_ms;     /* period of the timeout sweep */
    int64_t retry_after_ms;        /* WORK_NONE tells workers to ask again after this */
    int64_t tile_size;             /* tile edge in pixels */
    int64_t max_jobs;              /* jobs held at once (running or finished) */
    int64_t max_duplicates;        /* extra leases of one outstanding tile when the queue is empty */
    int64_t checkpoint_keep;       /* checkpoints kept per job (the newest ones) */
    int64_t max_pixels;            /* pixels of one job's frame */
    int64_t engine_build_delay_ms; /* testing: the engine build starts this late (0: at once) */
    int64_t decode_on_pool;        /* 1: TILE_RESULTs are decoded, validated and merged on the
                                      thread pool (replies in order); 0: on the loop thread */
    int64_t compress_local;        /* 0: WELCOME leaves MCS_CAP_ZSTD out on Unix and loopback
                                      links (peers send raw blocks); 1: offer it there too */
    int64_t budget_radius;         /* window radius of the budget's variance pass (pass U
                                      alone); the image's passes keep MCS_DENOISE_RADIUS */
};

/* The budget's window radius by default: pass U at r = 10 costs 0.26x its CPU at the image's
 * r = 20 (317 offsets of 1257), and the denoised error at equal spp stayed within the seeds'
 * noise; r = 7 and 5 cost the caustic scene 16-30 % (tests/bench/RESULTS.md "Service"). */
#define CONFIG_BUDGET_RADIUS_DEFAULT 10

/** Fill every field with its default (strings are heap copies). On failure *c is zeroed. */
mcs_result config_init(struct config *c);

/** Free the string fields and zero *c. Safe twice. */
void config_fini(struct config *c);

/**
 * Read an INI file (keys in the [mcstatd] section or before any section). An unknown key, a
 * value out of its bounds or a syntax error gives MCS_ERR_CONFIG with "FILE:LINE: reason" in err.
 */
mcs_result config_load_file(struct config *c, const char *path, char err[MCS_ERR_LEN]);

/** Apply one KEY=VALUE (as from --set). MCS_ERR_CONFIG with the reason in err. */
mcs_result config_set_pair(struct config *c, const char *pair, char err[MCS_ERR_LEN]);

/** Apply one key and value; MCS_ERR_CONFIG for an unknown key or bad value. */
mcs_result config_set(struct config *c, const char *key, const char *value, char err[MCS_ERR_LEN]);

#endif
