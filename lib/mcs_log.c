/* mcs_log: leveled one-line logging; see mcs_log.h. */
#include "mcs_log.h"

#include <stdarg.h>
#include <string.h>

#define MCS_LOG_LINE_MAX 1024 /* bytes of one formatted message */

static enum mcs_log_level log_level = MCS_LOG_INFO;
static const char *log_prefix = "mcstat";
static FILE *log_stream;

static const char *const level_names[] = {"error", "warning", "info", "debug"};
static const char *const level_keys[] = {"error", "warn", "info", "debug"};

void mcs_log_set_level(enum mcs_log_level level)
{
    log_level = level;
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
    for (int i = 0; i < (int)(sizeof level_keys / sizeof level_keys[0]); i++)
        if (strcmp(name, level_keys[i]) == 0)
            return i;
    return -1;
}

void mcs_log(enum mcs_log_level level, const char *fmt, ...)
{
    if (level > log_level)
        return;
    char line[MCS_LOG_LINE_MAX];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(line, sizeof line, fmt, ap);
    va_end(ap);
    fprintf(log_stream ? log_stream : stderr, "%s: %s: %s\n", log_prefix, level_names[level], line);
}
