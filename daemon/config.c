/*
 * config: the table of mcstatd's settings and its INI / KEY=VALUE readers.
 *
 * One row per key (Redis createIntConfig style): the defaults, bounds and documentation of
 * config/mcstatd.conf come from here and nowhere else. Integer values are decimal and checked
 * against [min, max]; strings are copied.
 */
#include "config.h"

#include <errno.h>
#include <ini.h>
#include <stddef.h>
#include <stdlib.h>
#include <string.h>

#include "mcs_denoise.h"
#include "mcs_proto.h"

#define KIB (INT64_C(1) << 10)
#define MIB (INT64_C(1) << 20)
#define GIB (INT64_C(1) << 30)
#define MS_PER_S INT64_C(1000)
#define MS_PER_DAY (INT64_C(86400) * MS_PER_S)
#define CONFIG_SECTION "mcstatd"
/* The largest square tile a lease can carry (MCS_PROTO_MAX_TILE_PIXELS = 128²). */
#define MCS_CONFIG_MAX_TILE 128

enum config_type { CONFIG_INT, CONFIG_STR };

struct config_row {
    const char *name;
    enum config_type type;
    int64_t min, max;      /* integer bounds (inclusive) */
    int64_t def_int;       /* integer default */
    const char *def_str;   /* string default */
    size_t offset;         /* field in struct config */
};

#define ROW_INT(name, min, max, def)                                                               \
    {#name, CONFIG_INT, (min), (max), (def), NULL, offsetof(struct config, name)}
#define ROW_STR(name, def) {#name, CONFIG_STR, 0, 0, 0, (def), offsetof(struct config, name)}

static const struct config_row config_table[] = {
    ROW_STR(listen, "127.0.0.1:7461"),
    ROW_STR(unix_socket, ""),
    ROW_STR(state_dir, "/var/lib/mcstatd"),
    ROW_STR(port_file, ""),
    ROW_STR(device, "auto"),
    ROW_STR(log_level, "info"),
    ROW_INT(max_connections, 1, 1000000, 4096),
    ROW_INT(nofile_limit, 64, 1048576, 65536),
    ROW_INT(max_payload, MCS_PROTO_MIN_PAYLOAD_LIMIT, MCS_PROTO_MAX_PAYLOAD, MCS_PROTO_MAX_PAYLOAD),
    ROW_INT(write_queue_cap, 64 * KIB, 4 * GIB, 64 * MIB),
    ROW_INT(handshake_timeout_ms, 10, MS_PER_DAY, 10 * MS_PER_S),
    ROW_INT(idle_timeout_ms, 10, MS_PER_DAY, 120 * MS_PER_S),
    ROW_INT(lease_timeout_ms, 10, MS_PER_DAY, 120 * MS_PER_S),
    ROW_INT(sweep_interval_ms, 5, 60 * MS_PER_S, 250),
    ROW_INT(retry_after_ms, 1, 60 * MS_PER_S, 200),
    ROW_INT(tile_size, 8, MCS_CONFIG_MAX_TILE, 64),
    ROW_INT(max_jobs, 1, 100000, 256),
    ROW_INT(max_duplicates, 0, 16, 1),
    ROW_INT(checkpoint_keep, 2, 1000, 2),
    ROW_INT(max_pixels, 1, INT64_C(1) << 28, INT64_C(64) << 20),
    ROW_INT(engine_build_delay_ms, 0, MS_PER_DAY, 0),
    ROW_INT(compress_local, 0, 1, 0),
    ROW_INT(decode_on_pool, 0, 1, 0),
    ROW_INT(budget_radius, MCS_DENOISE_BUDGET_RADIUS_MIN, MCS_DENOISE_RADIUS,
            CONFIG_BUDGET_RADIUS_DEFAULT),
};
#define CONFIG_ROWS (sizeof config_table / sizeof config_table[0])

static const struct config_row *find_row(const char *key)
{
    for (size_t i = 0; i < CONFIG_ROWS; i++)
        if (strcmp(config_table[i].name, key) == 0)
            return &config_table[i];
    return NULL;
}

static mcs_result set_string(char **field, const char *value)
{
    char *copy = strdup(value);
    if (!copy)
        return MCS_ERR_OUT_OF_MEMORY;
    free(*field);
    *field = copy;
    return MCS_OK;
}

static mcs_result set_row(struct config *c, const struct config_row *row, const char *value,
                          char err[MCS_ERR_LEN])
{
    char *base = (char *)c + row->offset;
    if (row->type == CONFIG_STR)
        return set_string((char **)(void *)base, value);
    char *end = NULL;
    errno = 0;
    long long v = strtoll(value, &end, 10);
    if (errno || end == value || *end != '\0')
        return mcs_fail(err, MCS_ERR_CONFIG, "%s: '%s' is not an integer", row->name, value);
    if (v < row->min || v > row->max)
        return mcs_fail(err, MCS_ERR_CONFIG, "%s: %lld is outside [%lld, %lld]", row->name, v,
                        (long long)row->min, (long long)row->max);
    *(int64_t *)(void *)base = (int64_t)v;
    return MCS_OK;
}

mcs_result config_set(struct config *c, const char *key, const char *value, char err[MCS_ERR_LEN])
{
    const struct config_row *row = find_row(key);
    if (!row)
        return mcs_fail(err, MCS_ERR_CONFIG, "unknown key '%s'", key);
    return set_row(c, row, value, err);
}

mcs_result config_init(struct config *c)
{
    memset(c, 0, sizeof *c);
    for (size_t i = 0; i < CONFIG_ROWS; i++) {
        const struct config_row *row = &config_table[i];
        char *base = (char *)c + row->offset;
        if (row->type == CONFIG_INT) {
            *(int64_t *)(void *)base = row->def_int;
        } else if (set_string((char **)(void *)base, row->def_str) != MCS_OK) {
            config_fini(c);
            return MCS_ERR_OUT_OF_MEMORY;
        }
    }
    return MCS_OK;
}

void config_fini(struct config *c)
{
    for (size_t i = 0; i < CONFIG_ROWS; i++) {
        if (config_table[i].type != CONFIG_STR)
            continue;
        char **field = (char **)(void *)((char *)c + config_table[i].offset);
        free(*field);
        *field = NULL;
    }
}

mcs_result config_set_pair(struct config *c, const char *pair, char err[MCS_ERR_LEN])
{
    const char *eq = strchr(pair, '=');
    char key[MCS_ERR_LEN];
    if (!eq || eq == pair || (size_t)(eq - pair) >= sizeof key)
        return mcs_fail(err, MCS_ERR_CONFIG, "'%s' is not KEY=VALUE", pair);
    memcpy(key, pair, (size_t)(eq - pair));
    key[eq - pair] = '\0';
    return config_set(c, key, eq + 1, err);
}

struct ini_ctx {
    struct config *c;
    const char *path;
    char *err;
    mcs_result rc;
};

static int config_ini_line(void *user, const char *section, const char *name, const char *value)
{
    struct ini_ctx *ctx = user;
    char why[MCS_ERR_LEN];
    if (section[0] != '\0' && strcmp(section, CONFIG_SECTION) != 0) {
        ctx->rc = mcs_fail(ctx->err, MCS_ERR_CONFIG, "%s: unknown section [%s]", ctx->path,
                           section);
        return 0;
    }
    mcs_result rc = config_set(ctx->c, name, value, why);
    if (rc != MCS_OK) {
        ctx->rc = mcs_fail(ctx->err, rc, "%s: %s", ctx->path, why);
        return 0;
    }
    return 1;
}

mcs_result config_load_file(struct config *c, const char *path, char err[MCS_ERR_LEN])
{
    char why[MCS_ERR_LEN] = "";
    struct ini_ctx ctx = {c, path, why, MCS_OK};
    int line = ini_parse(path, config_ini_line, &ctx);
    if (line < 0)
        return mcs_fail(err, MCS_ERR_CONFIG, "%s: cannot read the file", path);
    if (ctx.rc != MCS_OK)
        return mcs_fail(err, ctx.rc, "%s (line %d)", why, line);
    if (line > 0)
        return mcs_fail(err, MCS_ERR_CONFIG, "%s:%d: syntax error", path, line);
    return MCS_OK;
}
