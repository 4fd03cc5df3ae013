/* mcs_log: leveled one-line logging; see mcs_log.h. */
#include "mcs_log.h"

#include <stdarg.h>
#include <string.h>

#define MCS_LOG_LINE_MAX 1024 /* bytes of one formatted message */

static enum mcs_log_level log_level = MCS_LOG_INFO;
static const char *log_prefix = "mcstat";
static FILE *log_stream;

static const char *const level_names[MCS_LOG_LEVEL_COUNT] = {"error", "warning", "info", "debug"};
static const char *const level_keys[MCS_LOG_LEVEL_COUNT] = {"error", "warn", "info", "debug"};

/* Levels are compared as int: the enum's underlying type may be unsigned, and a negative value
 * cast into it must not pass for a huge one. */
static int level_valid(int level)
{
    return level >= MCS_LOG_ERROR && level < MCS_LOG_LEVEL_COUNT;
}

void mcs_log_set_level(enum mcs_log_level level)
{
    const int l = (int)level;
    log_level = level_valid(l) ? level : l < 0 ? MCS_LOG_ERROR : MCS_LOG_DEBUG;
}

const char *mcs_log_level_name(enum mcs_log_level level)
{
    return level_valid((int)level) ? level_names[level] : "unknown";
}

enum mcs_log_level mcs_log_get_level(void)
{
    return log_level;
}

void mcs_log_set_prefix(const char *prefix)
{
    log_prefix = prefix ? prefix : "mcstat";
}

void mcs_log_set_stream(FILE *stream)
{
    log_stream = stream;
}

int mcs_log_level_parse(const char *name)
{
    if (!name)
        return -1;
    for (int i = 0; i < MCS_LOG_LEVEL_COUNT; i++)
        if (strcmp(name, level_keys[i]) == 0)
            return i;
    return -1;
}

void mcs_log(enum mcs_log_level level, const char *fmt, ...)
{
    if (level_valid((int)level) && level > log_level)
        return;
    char line[MCS_LOG_LINE_MAX];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(line, sizeof line, fmt, ap);
    va_end(ap);
    fprintf(log_stream ? log_stream : stderr, "%s: %s: %s\n", log_prefix, mcs_log_level_name(level),
            line);
}
