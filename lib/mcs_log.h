/*
 * mcs_log: a small leveled logger writing one line per message to stderr (or a caller's stream).
 *
 * Lines look like "mcstat: warning: message". The level and stream are process-wide settings
 * (set once at start-up by main, before threads start); logging itself is thread-safe because
 * each message is written with a single fprintf call.
 */
#ifndef MCS_LOG_H
#define MCS_LOG_H

#include <stdio.h>

enum mcs_log_level {
    MCS_LOG_ERROR = 0,
    MCS_LOG_WARN = 1,
    MCS_LOG_INFO = 2,
    MCS_LOG_DEBUG = 3,
};

#define MCS_LOG_LEVEL_COUNT (MCS_LOG_DEBUG + 1)

/**
 * Messages above `level` are dropped. Default: MCS_LOG_INFO. A value beyond MCS_LOG_DEBUG
 * keeps every message (it is stored as MCS_LOG_DEBUG); a negative one keeps errors only.
 */
void mcs_log_set_level(enum mcs_log_level level);
enum mcs_log_level mcs_log_get_level(void);

/** Program name printed as the line prefix (borrowed; must outlive logging). Default "mcstat". */
void mcs_log_set_prefix(const char *prefix);

/** Destination stream (borrowed). Default: stderr. */
void mcs_log_set_stream(FILE *stream);

/** Parse "error", "warn", "info" or "debug"; returns -1 when the name is unknown or NULL. */
int mcs_log_level_parse(const char *name);

/** The level's name in log lines ("warning"); "unknown" for a value outside the enum. */
const char *mcs_log_level_name(enum mcs_log_level level);

#if defined(__GNUC__)
#define MCS_PRINTF(fmt, args) __attribute__((format(printf, fmt, args)))
#else
#define MCS_PRINTF(fmt, args)
#endif

/**
 * Write "prefix: level: message" when level ≤ the current level. A level outside the enum (a
 * caller's bug) is not dropped for it: it is written as MCS_LOG_ERROR would be, named "unknown".
 */
void mcs_log(enum mcs_log_level level, const char *fmt, ...) MCS_PRINTF(2, 3);

#define mcs_log_error(...) mcs_log(MCS_LOG_ERROR, __VA_ARGS__)
#define mcs_log_warn(...)  mcs_log(MCS_LOG_WARN, __VA_ARGS__)
#define mcs_log_info(...)  mcs_log(MCS_LOG_INFO, __VA_ARGS__)
#define mcs_log_debug(...) mcs_log(MCS_LOG_DEBUG, __VA_ARGS__)

#endif
