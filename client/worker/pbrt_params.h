/*
 * pbrt_params: the parameter list of one directive ("type name" value ...) and typed lookups.
 *
 * A value is a [ ] list or a single bare number/string (pbrt-v3-scenes files write
 * "integer maxdepth" 20). Values are checked against the declared type while parsing (numbers
 * for integer/float/rgb/point/normal/vector, strings for string/texture/bool). Lookups mark a
 * parameter used, keep the caller's default when it is absent, and fail on a wrong type or
 * count; pbrt_params_warn_unused then names every parameter no lookup asked for.
 */
#ifndef MCS_WORKER_PBRT_PARAMS_H
#define MCS_WORKER_PBRT_PARAMS_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "mcs_result.h"
#include "pbrt_lexer.h"
#include "vecmath.h"

/** Most values in one parameter list (an inline trianglemesh "P" of 32M points). */
#define PBRT_MAX_LIST_LEN ((size_t)96 * 1024 * 1024)
/** Most parameters on one directive. */
#define PBRT_MAX_PARAMS 256

enum pbrt_param_type {
    PBRT_PARAM_INTEGER = 0,
    PBRT_PARAM_FLOAT,
    PBRT_PARAM_RGB,    /* also "color" */
    PBRT_PARAM_POINT,  /* also "point3" */
    PBRT_PARAM_NORMAL, /* also "normal3" */
    PBRT_PARAM_VECTOR, /* also "vector3" */
    PBRT_PARAM_POINT2,
    PBRT_PARAM_VECTOR2,
    PBRT_PARAM_STRING,
    PBRT_PARAM_BOOL,
    PBRT_PARAM_TEXTURE,
    PBRT_PARAM_SPECTRUM,  /* parsed, unsupported: lookups warn and keep the default */
    PBRT_PARAM_BLACKBODY, /* likewise */
};

struct pbrt_param {
    enum pbrt_param_type type;
    char *type_name; /* as written ("color"), owned */
    char *name;      /* owned */
    double *nums;    /* numeric types: num_count values, owned */
    size_t num_count;
    char **strs; /* string, texture, bool: str_count NUL-terminated strings, owned */
    size_t str_count;
    bool used;        /* some lookup asked for it */
    const char *file; /* borrowed from the lexer: valid while the directive is processed */
    int line, column; /* of the "type name" string */
};

struct pbrt_params {
    struct pbrt_param *items; /* count parameters, owned */
    size_t count;
};

/**
 * Parse parameters until the next token is not a string. Errors (MCS_ERR_SCENE_SYNTAX):
 * a malformed "type name", an unknown type, a value of the wrong kind, an unbalanced [ ], an
 * empty value; MCS_ERR_TOO_BIG over PBRT_MAX_LIST_LEN / PBRT_MAX_PARAMS. On failure *ps is
 * finalised already.
 */
mcs_result pbrt_params_parse(struct pbrt_lexer *lx, struct pbrt_params *ps, char *err,
                             size_t err_len);

void pbrt_params_fini(struct pbrt_params *ps);

/** The parameter called name (any type), marking it used; NULL when absent. */
struct pbrt_param *pbrt_params_find(struct pbrt_params *ps, const char *name);

/* Typed lookups: *inout keeps its value when the parameter is absent. A present parameter of
 * an incompatible type or with the wrong number of values gives MCS_ERR_SCENE_SEMANTIC with
 * "file:line:column: error: ..." in err. integer values are accepted for float parameters,
 * integral float values for integer ones, rgb/color alike. */
mcs_result pbrt_param_float(struct pbrt_params *ps, const char *name, float *inout, char *err,
                            size_t err_len);
mcs_result pbrt_param_int(struct pbrt_params *ps, const char *name, int *inout, char *err,
                          size_t err_len);
mcs_result pbrt_param_bool(struct pbrt_params *ps, const char *name, bool *inout, char *err,
                           size_t err_len);
/** *inout is borrowed from ps (valid until pbrt_params_fini). */
mcs_result pbrt_param_string(struct pbrt_params *ps, const char *name, const char **inout,
                             char *err, size_t err_len);
/** rgb/color; a spectrum/blackbody value warns (counted in *warnings) and keeps *inout. */
mcs_result pbrt_param_rgb(struct pbrt_params *ps, const char *name, struct vec3 *inout,
                          uint32_t *warnings, char *err, size_t err_len);
/** point/normal/vector with exactly 3 values. */
mcs_result pbrt_param_vec3(struct pbrt_params *ps, const char *name, struct vec3 *inout, char *err,
                           size_t err_len);
/**
 * A numeric array: *values and *count borrowed from ps (NULL/0 when absent). `group` is the
 * number of values per element (3 for P, 2 for uv): a count not a multiple of it is an error.
 */
mcs_result pbrt_param_array(struct pbrt_params *ps, const char *name, size_t group,
                            const double **values, size_t *count, char *err, size_t err_len);

/** Warn "file:line: <what>: parameter "type name" ignored" for each unused one;
 *  returns the number of warnings printed. */
uint32_t pbrt_params_warn_unused(const struct pbrt_params *ps, const char *what);

/** Format "file:line:column: error: " + message into err for a parameter; returns r. */
mcs_result pbrt_param_error(const struct pbrt_param *p, mcs_result r, char *err, size_t err_len,
                            const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 5, 6)))
#endif
    ;

#endif
