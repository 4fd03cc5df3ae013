/*
 * pbrt_params: parsing of "type name" value lists and typed lookups (see pbrt_params.h).
 *
 * Numbers are kept as double and strings as owned copies (a lexer token is only valid until
 * the next token). Arrays grow by doubling under PBRT_MAX_LIST_LEN.
 */
#include "pbrt_params.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "mcs_log.h"

#define PARAMS_INITIAL_CAP 16 /* values allocated on the first push */

/* "type name" spellings, including pbrt-v4's aliases that cost nothing to accept. */
static const struct {
    const char *spelling;
    enum pbrt_param_type type;
} params_types[] = {
    {"integer", PBRT_PARAM_INTEGER},
    {"float", PBRT_PARAM_FLOAT},
    {"rgb", PBRT_PARAM_RGB},
    {"color", PBRT_PARAM_RGB},
    {"point", PBRT_PARAM_POINT},
    {"point3", PBRT_PARAM_POINT},
    {"normal", PBRT_PARAM_NORMAL},
    {"normal3", PBRT_PARAM_NORMAL},
    {"vector", PBRT_PARAM_VECTOR},
    {"vector3", PBRT_PARAM_VECTOR},
    {"point2", PBRT_PARAM_POINT2},
    {"vector2", PBRT_PARAM_VECTOR2},
    {"string", PBRT_PARAM_STRING},
    {"bool", PBRT_PARAM_BOOL},
    {"texture", PBRT_PARAM_TEXTURE},
    {"spectrum", PBRT_PARAM_SPECTRUM},
    {"blackbody", PBRT_PARAM_BLACKBODY},
};

static bool params_is_stringy(enum pbrt_param_type t)
{
    return t == PBRT_PARAM_STRING || t == PBRT_PARAM_BOOL || t == PBRT_PARAM_TEXTURE;
}

mcs_result pbrt_param_error(const struct pbrt_param *p, mcs_result r, char *err, size_t err_len,
                            const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    pbrt_vformat_error(err, err_len, p->file, p->line, p->column, fmt, ap);
    va_end(ap);
    return r;
}

static mcs_result params_tok_error(const struct pbrt_lexer *lx, const struct pbrt_token *t,
                                   mcs_result r, char *err, size_t err_len, const char *what)
{
    if (err && err_len > 0)
        snprintf(err, err_len, "%s:%d:%d: error: %s", lx->name, t->line, t->column, what);
    return r;
}

static void params_free_one(struct pbrt_param *p)
{
    free(p->type_name);
    free(p->name);
    free(p->nums);
    for (size_t i = 0; i < p->str_count; i++)
        free(p->strs[i]);
    free(p->strs);
}

void pbrt_params_fini(struct pbrt_params *ps)
{
    if (!ps)
        return;
    for (size_t i = 0; i < ps->count; i++)
        params_free_one(&ps->items[i]);
    free(ps->items);
    ps->items = NULL;
    ps->count = 0;
}

/* Grow *ptr (elements of `size` bytes) so index `n` fits; capacity doubles. */
static mcs_result params_reserve(void **ptr, size_t *cap, size_t n, size_t size)
{
    if (n < *cap)
        return MCS_OK;
    if (n >= PBRT_MAX_LIST_LEN)
        return MCS_ERR_TOO_BIG;
    size_t ncap = *cap ? *cap * 2 : PARAMS_INITIAL_CAP;
    if (ncap > PBRT_MAX_LIST_LEN)
        ncap = PBRT_MAX_LIST_LEN;
    void *np = realloc(*ptr, ncap * size);
    if (!np)
        return MCS_ERR_OUT_OF_MEMORY;
    *ptr = np;
    *cap = ncap;
    return MCS_OK;
}

/* Split "type name" into the parameter's type and name. */
static mcs_result params_decl(struct pbrt_param *p, const struct pbrt_lexer *lx,
                              const struct pbrt_token *t, char *err, size_t err_len)
{
    const char *s = t->text, *end = t->text + t->len;
    while (s < end && (*s == ' ' || *s == '\t'))
        s++;
    const char *ty = s;
    while (s < end && *s != ' ' && *s != '\t')
        s++;
    size_t ty_len = (size_t)(s - ty);
    while (s < end && (*s == ' ' || *s == '\t'))
        s++;
    const char *nm = s;
    while (s < end && *s != ' ' && *s != '\t')
        s++;
    size_t nm_len = (size_t)(s - nm);
    while (s < end && (*s == ' ' || *s == '\t'))
        s++;
    if (ty_len == 0 || nm_len == 0 || s != end)
        return params_tok_error(lx, t, MCS_ERR_SCENE_SYNTAX, err, err_len,
                                "expected a parameter declaration \"type name\"");
    p->type_name = strndup(ty, ty_len);
    p->name = strndup(nm, nm_len);
    if (!p->type_name || !p->name)
        return MCS_ERR_OUT_OF_MEMORY;
    for (size_t i = 0; i < sizeof(params_types) / sizeof(params_types[0]); i++)
        if (strcmp(p->type_name, params_types[i].spelling) == 0) {
            p->type = params_types[i].type;
            return MCS_OK;
        }
    return pbrt_param_error(p, MCS_ERR_SCENE_SYNTAX, err, err_len, "unknown parameter type '%s'",
                            p->type_name);
}

/* Append one value token to p, checking its kind against the declared type. */
static mcs_result params_push(struct pbrt_param *p, size_t *cap, const struct pbrt_lexer *lx,
                              const struct pbrt_token *t, char *err, size_t err_len)
{
    /* A spectrum is numbers (λ, value pairs) or a file name: both parse, neither is used */
    bool stringy = params_is_stringy(p->type) ||
                   (p->type == PBRT_PARAM_SPECTRUM && t->type == PBRT_TOK_STRING);
    bool bare_bool = t->type == PBRT_TOK_WORD && p->type == PBRT_PARAM_BOOL &&
                     (pbrt_token_is(t, "true") || pbrt_token_is(t, "false"));
    if (stringy && t->type != PBRT_TOK_STRING && !bare_bool)
        return pbrt_param_error(p, MCS_ERR_SCENE_SYNTAX, err, err_len,
                                "parameter \"%s %s\" expects quoted strings (value at %d:%d)",
                                p->type_name, p->name, t->line, t->column);
    if (!stringy && t->type != PBRT_TOK_NUMBER)
        return pbrt_param_error(p, MCS_ERR_SCENE_SYNTAX, err, err_len,
                                "parameter \"%s %s\" expects numbers (value at %d:%d)",
                                p->type_name, p->name, t->line, t->column);
    size_t n = stringy ? p->str_count : p->num_count;
    mcs_result r = stringy ? params_reserve((void **)&p->strs, cap, n, sizeof(char *))
                           : params_reserve((void **)&p->nums, cap, n, sizeof(double));
    if (r == MCS_ERR_TOO_BIG)
        return params_tok_error(lx, t, r, err, err_len, "parameter list too long");
    if (r != MCS_OK)
        return r;
    if (stringy) {
        p->strs[n] = strndup(t->text, t->len);
        if (!p->strs[n])
            return MCS_ERR_OUT_OF_MEMORY;
        p->str_count++;
    } else {
        p->nums[n] = t->number;
        p->num_count++;
    }
    return MCS_OK;
}

/* The value after "type name": a [ ] list or one bare value. */
static mcs_result params_value(struct pbrt_param *p, struct pbrt_lexer *lx, char *err,
                               size_t err_len)
{
    struct pbrt_token t;
    size_t cap = 0;
    mcs_result r = pbrt_lexer_next(lx, &t, err, err_len);
    if (r != MCS_OK)
        return r;
    if (t.type != PBRT_TOK_LBRACKET) {
        if (t.type == PBRT_TOK_NUMBER || t.type == PBRT_TOK_STRING || t.type == PBRT_TOK_WORD)
            return params_push(p, &cap, lx, &t, err, err_len);
        return pbrt_param_error(p, MCS_ERR_SCENE_SYNTAX, err, err_len,
                                "parameter \"%s %s\" has no value", p->type_name, p->name);
    }
    int open_line = t.line, open_col = t.column;
    for (;;) {
        r = pbrt_lexer_next(lx, &t, err, err_len);
        if (r != MCS_OK)
            return r;
        if (t.type == PBRT_TOK_RBRACKET)
            break;
        if (t.type == PBRT_TOK_EOF || t.type == PBRT_TOK_LBRACKET ||
            (t.type == PBRT_TOK_WORD && p->type != PBRT_PARAM_BOOL)) {
            if (err)
                snprintf(err, err_len, "%s:%d:%d: error: unbalanced '[' (opened at %d:%d)",
                         lx->name, t.line, t.column, open_line, open_col);
            return MCS_ERR_SCENE_SYNTAX;
        }
        r = params_push(p, &cap, lx, &t, err, err_len);
        if (r != MCS_OK)
            return r;
    }
    if (p->num_count == 0 && p->str_count == 0)
        return pbrt_param_error(p, MCS_ERR_SCENE_SYNTAX, err, err_len,
                                "parameter \"%s %s\" has an empty value", p->type_name, p->name);
    return MCS_OK;
}

mcs_result pbrt_params_parse(struct pbrt_lexer *lx, struct pbrt_params *ps, char *err,
                             size_t err_len)
{
    memset(ps, 0, sizeof(*ps));
    size_t cap = 0;
    mcs_result r = MCS_OK;
    for (;;) {
        struct pbrt_token t;
        r = pbrt_lexer_peek(lx, &t, err, err_len);
        if (r != MCS_OK)
            goto fail;
        if (t.type != PBRT_TOK_STRING)
            return MCS_OK;
        if (ps->count >= PBRT_MAX_PARAMS) {
            r = params_tok_error(lx, &t, MCS_ERR_TOO_BIG, err, err_len,
                                 "too many parameters on one directive");
            goto fail;
        }
        if (ps->count >= cap) {
            size_t ncap = cap ? cap * 2 : PARAMS_INITIAL_CAP;
            struct pbrt_param *np = realloc(ps->items, ncap * sizeof(*np));
            if (!np) {
                r = MCS_ERR_OUT_OF_MEMORY;
                goto fail;
            }
            ps->items = np;
            cap = ncap;
        }
        pbrt_lexer_next(lx, &t, err, err_len); /* the peeked token: cannot fail */
        struct pbrt_param *p = &ps->items[ps->count++];
        memset(p, 0, sizeof(*p));
        p->file = lx->name;
        p->line = t.line;
        p->column = t.column;
        r = params_decl(p, lx, &t, err, err_len);
        if (r == MCS_OK)
            r = params_value(p, lx, err, err_len);
        if (r != MCS_OK)
            goto fail;
    }
fail:
    pbrt_params_fini(ps);
    return r;
}

struct pbrt_param *pbrt_params_find(struct pbrt_params *ps, const char *name)
{
    /* The last occurrence wins, as a later value overrides an earlier one in pbrt-v3 */
    for (size_t i = ps->count; i-- > 0;)
        if (strcmp(ps->items[i].name, name) == 0) {
            ps->items[i].used = true;
            return &ps->items[i];
        }
    return NULL;
}

static mcs_result params_wrong_type(const struct pbrt_param *p, const char *want, char *err,
                                    size_t err_len)
{
    return pbrt_param_error(p, MCS_ERR_SCENE_SEMANTIC, err, err_len,
                            "parameter \"%s\" must be %s, not %s", p->name, want, p->type_name);
}

static mcs_result params_wrong_count(const struct pbrt_param *p, size_t want, size_t got, char *err,
                                     size_t err_len)
{
    return pbrt_param_error(p, MCS_ERR_SCENE_SEMANTIC, err, err_len,
                            "parameter \"%s %s\" needs %zu value%s, got %zu", p->type_name, p->name,
                            want, want == 1 ? "" : "s", got);
}

mcs_result pbrt_param_float(struct pbrt_params *ps, const char *name, float *inout, char *err,
                            size_t err_len)
{
    struct pbrt_param *p = pbrt_params_find(ps, name);
    if (!p)
        return MCS_OK;
    if (p->type != PBRT_PARAM_FLOAT && p->type != PBRT_PARAM_INTEGER)
        return params_wrong_type(p, "float", err, err_len);
    if (p->num_count != 1)
        return params_wrong_count(p, 1, p->num_count, err, err_len);
    *inout = (float)p->nums[0];
    return MCS_OK;
}

mcs_result pbrt_param_int(struct pbrt_params *ps, const char *name, int *inout, char *err,
                          size_t err_len)
{
    struct pbrt_param *p = pbrt_params_find(ps, name);
    if (!p)
        return MCS_OK;
    if (p->type != PBRT_PARAM_FLOAT && p->type != PBRT_PARAM_INTEGER)
        return params_wrong_type(p, "integer", err, err_len);
    if (p->num_count != 1)
        return params_wrong_count(p, 1, p->num_count, err, err_len);
    double v = p->nums[0];
    if (v != floor(v) || v < (double)INT32_MIN || v > (double)INT32_MAX)
        return pbrt_param_error(p, MCS_ERR_SCENE_SEMANTIC, err, err_len,
                                "parameter \"%s\" must be a 32-bit integer", p->name);
    *inout = (int)v;
    return MCS_OK;
}

mcs_result pbrt_param_bool(struct pbrt_params *ps, const char *name, bool *inout, char *err,
                           size_t err_len)
{
    struct pbrt_param *p = pbrt_params_find(ps, name);
    if (!p)
        return MCS_OK;
    if (p->type != PBRT_PARAM_BOOL)
        return params_wrong_type(p, "bool", err, err_len);
    if (p->str_count != 1)
        return params_wrong_count(p, 1, p->str_count, err, err_len);
    if (strcmp(p->strs[0], "true") == 0)
        *inout = true;
    else if (strcmp(p->strs[0], "false") == 0)
        *inout = false;
    else
        return pbrt_param_error(p, MCS_ERR_SCENE_SEMANTIC, err, err_len,
                                "parameter \"bool %s\" must be \"true\" or \"false\"", p->name);
    return MCS_OK;
}

mcs_result pbrt_param_string(struct pbrt_params *ps, const char *name, const char **inout,
                             char *err, size_t err_len)
{
    struct pbrt_param *p = pbrt_params_find(ps, name);
    if (!p)
        return MCS_OK;
    if (p->type != PBRT_PARAM_STRING)
        return params_wrong_type(p, "string", err, err_len);
    if (p->str_count != 1)
        return params_wrong_count(p, 1, p->str_count, err, err_len);
    *inout = p->strs[0];
    return MCS_OK;
}

static void params_to_vec3(const double *v, struct vec3 *out)
{
    *out = v3((float)v[0], (float)v[1], (float)v[2]);
}

mcs_result pbrt_param_rgb(struct pbrt_params *ps, const char *name, struct vec3 *inout,
                          uint32_t *warnings, char *err, size_t err_len)
{
    struct pbrt_param *p = pbrt_params_find(ps, name);
    if (!p)
        return MCS_OK;
    if (p->type == PBRT_PARAM_SPECTRUM || p->type == PBRT_PARAM_BLACKBODY) {
        mcs_log_warn("%s:%d: \"%s %s\": spectral values are not supported; using the "
                     "default",
                     p->file, p->line, p->type_name, p->name);
        if (warnings)
            (*warnings)++;
        return MCS_OK;
    }
    if (p->type != PBRT_PARAM_RGB)
        return params_wrong_type(p, "rgb", err, err_len);
    if (p->num_count != 3)
        return params_wrong_count(p, 3, p->num_count, err, err_len);
    params_to_vec3(p->nums, inout);
    return MCS_OK;
}

mcs_result pbrt_param_vec3(struct pbrt_params *ps, const char *name, struct vec3 *inout, char *err,
                           size_t err_len)
{
    struct pbrt_param *p = pbrt_params_find(ps, name);
    if (!p)
        return MCS_OK;
    if (p->type != PBRT_PARAM_POINT && p->type != PBRT_PARAM_NORMAL && p->type != PBRT_PARAM_VECTOR)
        return params_wrong_type(p, "point, normal or vector", err, err_len);
    if (p->num_count != 3)
        return params_wrong_count(p, 3, p->num_count, err, err_len);
    params_to_vec3(p->nums, inout);
    return MCS_OK;
}

mcs_result pbrt_param_array(struct pbrt_params *ps, const char *name, size_t group,
                            const double **values, size_t *count, char *err, size_t err_len)
{
    *values = NULL;
    *count = 0;
    struct pbrt_param *p = pbrt_params_find(ps, name);
    if (!p)
        return MCS_OK;
    if (params_is_stringy(p->type) || p->type == PBRT_PARAM_SPECTRUM ||
        p->type == PBRT_PARAM_BLACKBODY)
        return params_wrong_type(p, "numeric", err, err_len);
    if (group > 1 && p->num_count % group != 0)
        return pbrt_param_error(p, MCS_ERR_SCENE_SEMANTIC, err, err_len,
                                "parameter \"%s %s\" has %zu values, not a multiple of %zu",
                                p->type_name, p->name, p->num_count, group);
    *values = p->nums;
    *count = p->num_count;
    return MCS_OK;
}

uint32_t pbrt_params_warn_unused(const struct pbrt_params *ps, const char *what)
{
    uint32_t n = 0;
    for (size_t i = 0; i < ps->count; i++) {
        const struct pbrt_param *p = &ps->items[i];
        if (p->used)
            continue;
        mcs_log_warn("%s:%d: %s: parameter \"%s %s\" ignored", p->file, p->line, what, p->type_name,
                     p->name);
        n++;
    }
    return n;
}
