/*
 * pbrt_parser: the driver of the pbrt-v3 interpreter (see pbrt_parser.h).
 *
 * Reads directives one by one from a stack of lexers (Include pushes one, end of file pops
 * one), checks that each is allowed in the current block (options or world), and dispatches to
 * its handler. Unknown or misplaced directives warn once, naming file:line, and their
 * arguments are skipped; every error stops the parse with a "file:line:column: error:" message.
 */
#include "pbrt_parser.h"

#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

enum pbrt_phase {
    PBRT_PHASE_ANY = 0,
    PBRT_PHASE_OPTIONS = 1, /* before WorldBegin */
    PBRT_PHASE_WORLD = 2,   /* between WorldBegin and WorldEnd */
};

static mcs_result parser_include(struct pbrt_parser *p);
static mcs_result parser_unsupported(struct pbrt_parser *p);

/* One row per directive (X-macro style table: name, handler, phase). */
static const struct {
    const char *name;
    mcs_result (*fn)(struct pbrt_parser *p);
    enum pbrt_phase phase;
} parser_directives[] = {
    {"Identity", pbrt_dir_identity, PBRT_PHASE_ANY},
    {"Translate", pbrt_dir_translate, PBRT_PHASE_ANY},
    {"Scale", pbrt_dir_scale, PBRT_PHASE_ANY},
    {"Rotate", pbrt_dir_rotate, PBRT_PHASE_ANY},
    {"LookAt", pbrt_dir_look_at, PBRT_PHASE_ANY},
    {"Transform", pbrt_dir_transform, PBRT_PHASE_ANY},
    {"ConcatTransform", pbrt_dir_concat_transform, PBRT_PHASE_ANY},
    {"CoordinateSystem", pbrt_dir_coordinate_system, PBRT_PHASE_ANY},
    {"CoordSysTransform", pbrt_dir_coord_sys_transform, PBRT_PHASE_ANY},
    {"TransformBegin", pbrt_dir_transform_begin, PBRT_PHASE_ANY},
    {"TransformEnd", pbrt_dir_transform_end, PBRT_PHASE_ANY},
    {"Include", parser_include, PBRT_PHASE_ANY},
    {"Import", parser_include, PBRT_PHASE_ANY},
    {"Camera", pbrt_dir_camera, PBRT_PHASE_OPTIONS},
    {"Film", pbrt_dir_film, PBRT_PHASE_OPTIONS},
    {"Integrator", pbrt_dir_integrator, PBRT_PHASE_OPTIONS},
    {"Sampler", pbrt_dir_sampler, PBRT_PHASE_OPTIONS},
    {"PixelFilter", pbrt_dir_ignored_options, PBRT_PHASE_OPTIONS},
    {"Accelerator", pbrt_dir_ignored_options, PBRT_PHASE_OPTIONS},
    {"WorldBegin", pbrt_dir_world_begin, PBRT_PHASE_OPTIONS},
    {"WorldEnd", pbrt_dir_world_end, PBRT_PHASE_WORLD},
    {"AttributeBegin", pbrt_dir_attribute_begin, PBRT_PHASE_WORLD},
    {"AttributeEnd", pbrt_dir_attribute_end, PBRT_PHASE_WORLD},
    {"ReverseOrientation", pbrt_dir_reverse_orientation, PBRT_PHASE_WORLD},
    {"ObjectBegin", pbrt_dir_object_begin, PBRT_PHASE_WORLD},
    {"ObjectEnd", pbrt_dir_object_end, PBRT_PHASE_WORLD},
    {"Material", pbrt_dir_material, PBRT_PHASE_WORLD},
    {"MakeNamedMaterial", pbrt_dir_make_named_material, PBRT_PHASE_WORLD},
    {"NamedMaterial", pbrt_dir_named_material, PBRT_PHASE_WORLD},
    {"Texture", pbrt_dir_texture, PBRT_PHASE_WORLD},
    {"Shape", pbrt_dir_shape, PBRT_PHASE_WORLD},
    {"LightSource", pbrt_dir_light_source, PBRT_PHASE_WORLD},
    {"AreaLightSource", pbrt_dir_area_light_source, PBRT_PHASE_WORLD},
    /* Parsed and ignored with a warning: instancing, media, motion blur */
    {"ObjectInstance", parser_unsupported, PBRT_PHASE_WORLD},
    {"MakeNamedMedium", parser_unsupported, PBRT_PHASE_ANY},
    {"MediumInterface", parser_unsupported, PBRT_PHASE_ANY},
    {"TransformTimes", parser_unsupported, PBRT_PHASE_OPTIONS},
    {"ActiveTransform", parser_unsupported, PBRT_PHASE_ANY},
};

#define PARSER_NUM_DIRECTIVES (sizeof(parser_directives) / sizeof(parser_directives[0]))

/* ---- messages ------------------------------------------------------------------------------ */

static mcs_result parser_verror(struct pbrt_parser *p, int line, int column, mcs_result r,
                                const char *fmt, va_list ap)
{
    pbrt_vformat_error(p->err, p->err_len, pbrt_lx(p)->name, line, column, fmt, ap);
    return r;
}

mcs_result pbrt_error_at(struct pbrt_parser *p, int line, int column, mcs_result r, const char *fmt,
                         ...)
{
    va_list ap;
    va_start(ap, fmt);
    parser_verror(p, line, column, r, fmt, ap);
    va_end(ap);
    return r;
}

mcs_result pbrt_error(struct pbrt_parser *p, mcs_result r, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    parser_verror(p, p->dir_line, p->dir_column, r, fmt, ap);
    va_end(ap);
    return r;
}

void pbrt_warn(struct pbrt_parser *p, const char *fmt, ...)
{
    char msg[SCENE_ERR_LEN];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof(msg), fmt, ap);
    va_end(ap);
    mcs_log_warn("%s:%d: %s", pbrt_lx(p)->name, p->dir_line, msg);
    p->scene->num_warnings++;
}

void pbrt_warn_unused(struct pbrt_parser *p, const struct pbrt_params *ps, const char *what)
{
    p->scene->num_warnings += pbrt_params_warn_unused(ps, what);
}

/* ---- helpers shared by the handlers ------------------------------------------------------- */

mcs_result pbrt_resolve_path(struct pbrt_parser *p, const char *rel, char *out)
{
    const char *dir = p->dirs[p->depth - 1];
    int n = rel[0] == '/' ? snprintf(out, PBRT_MAX_PATH, "%s", rel)
                          : snprintf(out, PBRT_MAX_PATH, "%s/%s", dir, rel);
    if (n < 0 || n >= PBRT_MAX_PATH)
        return pbrt_error(p, MCS_ERR_TOO_BIG, "path longer than %d bytes", PBRT_MAX_PATH);
    return MCS_OK;
}

mcs_result pbrt_record_file(struct pbrt_parser *p, const char *path)
{
    struct scene *s = p->scene;
    mcs_result r = pbrt_reserve(p, (void **)&s->files, &p->files_cap, s->num_files,
                                sizeof(*s->files), PBRT_MAX_FILES, "files");
    if (r != MCS_OK)
        return r;
    s->files[s->num_files].path = strdup(path);
    if (!s->files[s->num_files].path)
        return MCS_ERR_OUT_OF_MEMORY;
    s->num_files++;
    return MCS_OK;
}

mcs_result pbrt_expect_string(struct pbrt_parser *p, char *out, size_t cap)
{
    struct pbrt_token t;
    mcs_result r = pbrt_lexer_next(pbrt_lx(p), &t, p->err, p->err_len);
    if (r != MCS_OK)
        return r;
    if (t.type != PBRT_TOK_STRING)
        return pbrt_error_at(p, t.line, t.column, MCS_ERR_SCENE_SYNTAX,
                             "expected a quoted string after the directive");
    if (t.len >= cap)
        return pbrt_error_at(p, t.line, t.column, MCS_ERR_TOO_BIG, "string too long");
    memcpy(out, t.text, t.len);
    out[t.len] = '\0';
    return MCS_OK;
}

mcs_result pbrt_expect_numbers(struct pbrt_parser *p, size_t n, double *out)
{
    struct pbrt_lexer *lx = pbrt_lx(p);
    struct pbrt_token t;
    mcs_result r = pbrt_lexer_peek(lx, &t, p->err, p->err_len);
    if (r != MCS_OK)
        return r;
    bool bracket = t.type == PBRT_TOK_LBRACKET;
    if (bracket)
        pbrt_lexer_next(lx, &t, p->err, p->err_len);
    for (size_t i = 0; i < n; i++) {
        r = pbrt_lexer_next(lx, &t, p->err, p->err_len);
        if (r != MCS_OK)
            return r;
        if (t.type != PBRT_TOK_NUMBER)
            return pbrt_error_at(p, t.line, t.column, MCS_ERR_SCENE_SYNTAX,
                                 "expected %zu numbers, found %zu", n, i);
        out[i] = t.number;
    }
    if (!bracket)
        return MCS_OK;
    r = pbrt_lexer_next(lx, &t, p->err, p->err_len);
    if (r != MCS_OK)
        return r;
    if (t.type != PBRT_TOK_RBRACKET)
        return pbrt_error_at(p, t.line, t.column, MCS_ERR_SCENE_SYNTAX,
                             "expected ']' after %zu numbers", n);
    return MCS_OK;
}

mcs_result pbrt_parse_params(struct pbrt_parser *p, struct pbrt_params *ps)
{
    return pbrt_params_parse(pbrt_lx(p), ps, p->err, p->err_len);
}

mcs_result pbrt_expect_typed(struct pbrt_parser *p, char *type, size_t cap, struct pbrt_params *ps)
{
    mcs_result r = pbrt_expect_string(p, type, cap);
    return r == MCS_OK ? pbrt_parse_params(p, ps) : r;
}

mcs_result pbrt_reserve(struct pbrt_parser *p, void **array, uint32_t *cap, uint32_t count,
                        size_t elem_size, uint32_t max, const char *what)
{
    if (count < *cap)
        return MCS_OK;
    if (count >= max)
        return pbrt_error(p, MCS_ERR_TOO_BIG, "more than %u %s", max, what);
    uint32_t ncap = *cap ? *cap * 2 : 8;
    if (ncap > max || ncap < *cap)
        ncap = max;
    void *np = realloc(*array, (size_t)ncap * elem_size);
    if (!np)
        return MCS_ERR_OUT_OF_MEMORY;
    /* Zero the new tail so partially built entries are always safe to free */
    memset((char *)np + (size_t)*cap * elem_size, 0, (size_t)(ncap - *cap) * elem_size);
    *array = np;
    *cap = ncap;
    return MCS_OK;
}

mcs_result pbrt_name_add(struct pbrt_parser *p, enum pbrt_name_kind kind, const char *name,
                         uint32_t index)
{
    mcs_result r = pbrt_reserve(p, (void **)&p->names, &p->names_cap, p->num_names,
                                sizeof(*p->names), PBRT_MAX_NAMES, "names");
    if (r != MCS_OK)
        return r;
    char *copy = strdup(name);
    if (!copy)
        return MCS_ERR_OUT_OF_MEMORY;
    p->names[p->num_names].kind = kind;
    p->names[p->num_names].name = copy;
    p->names[p->num_names].index = index;
    p->num_names++;
    return MCS_OK;
}

bool pbrt_name_find(const struct pbrt_parser *p, enum pbrt_name_kind kind, const char *name,
                    uint32_t *index)
{
    for (uint32_t i = p->num_names; i-- > 0;)
        if (p->names[i].kind == kind && strcmp(p->names[i].name, name) == 0) {
            *index = p->names[i].index;
            return true;
        }
    return false;
}

/* ---- lexer stack --------------------------------------------------------------------------- */

static char *parser_dirname(const char *path)
{
    const char *slash = strrchr(path, '/');
    if (!slash)
        return strdup(".");
    if (slash == path)
        return strdup("/");
    return strndup(path, (size_t)(slash - path));
}

static mcs_result parser_push_file(struct pbrt_parser *p, const char *path)
{
    struct pbrt_lexer *lx = &p->lexers[p->depth];
    char msg[SCENE_ERR_LEN];
    mcs_result r = pbrt_lexer_open_file(lx, path, msg, sizeof(msg));
    if (r != MCS_OK) {
        if (p->depth == 0)
            snprintf(p->err, p->err_len, "%s", msg);
        else
            pbrt_error(p, r, "cannot read Include file: %s", msg);
        return r;
    }
    p->dirs[p->depth] = parser_dirname(path);
    p->depth++;
    if (!p->dirs[p->depth - 1])
        return MCS_ERR_OUT_OF_MEMORY;
    return pbrt_record_file(p, path);
}

static void parser_pop(struct pbrt_parser *p)
{
    p->depth--;
    pbrt_lexer_fini(&p->lexers[p->depth]);
    free(p->dirs[p->depth]);
    p->dirs[p->depth] = NULL;
}

static mcs_result parser_include(struct pbrt_parser *p)
{
    char rel[PBRT_MAX_TOKEN_LEN + 1], path[PBRT_MAX_PATH];
    mcs_result r = pbrt_expect_string(p, rel, sizeof(rel));
    if (r == MCS_OK)
        r = pbrt_resolve_path(p, rel, path);
    if (r != MCS_OK)
        return r;
    if (p->depth >= PBRT_MAX_INCLUDE_DEPTH)
        return pbrt_error(p, MCS_ERR_TOO_BIG,
                          "Include nested deeper than %d files (recursive Include?)",
                          PBRT_MAX_INCLUDE_DEPTH);
    return parser_push_file(p, path);
}

/* ---- directive loop ------------------------------------------------------------------------ */

/* Skip the arguments of an ignored directive: everything up to the next directive word. */
static mcs_result parser_skip_args(struct pbrt_parser *p)
{
    struct pbrt_lexer *lx = pbrt_lx(p);
    for (;;) {
        struct pbrt_token t;
        mcs_result r = pbrt_lexer_peek(lx, &t, p->err, p->err_len);
        if (r != MCS_OK)
            return r;
        bool value_word =
            t.type == PBRT_TOK_WORD && (pbrt_token_is(&t, "true") || pbrt_token_is(&t, "false"));
        if (t.type == PBRT_TOK_EOF || (t.type == PBRT_TOK_WORD && !value_word))
            return MCS_OK;
        pbrt_lexer_next(lx, &t, p->err, p->err_len);
    }
}

static mcs_result parser_unsupported(struct pbrt_parser *p)
{
    pbrt_warn(p, "directive not supported; ignored");
    return parser_skip_args(p);
}

static mcs_result parser_directive(struct pbrt_parser *p, const struct pbrt_token *t)
{
    char name[PBRT_MAX_TOKEN_LEN + 1];
    memcpy(name, t->text, t->len);
    name[t->len] = '\0';
    for (size_t i = 0; i < PARSER_NUM_DIRECTIVES; i++) {
        if (strcmp(parser_directives[i].name, name) != 0)
            continue;
        enum pbrt_phase ph = parser_directives[i].phase;
        if (p->world_ended) {
            pbrt_warn(p, "'%s' after WorldEnd ignored", name);
            return parser_skip_args(p);
        }
        if ((ph == PBRT_PHASE_OPTIONS && p->in_world) || (ph == PBRT_PHASE_WORLD && !p->in_world)) {
            pbrt_warn(p, "'%s' is not allowed %s WorldBegin; ignored", name,
                      p->in_world ? "after" : "before");
            return parser_skip_args(p);
        }
        return parser_directives[i].fn(p);
    }
    pbrt_warn(p, "unknown directive '%s' ignored", name);
    return parser_skip_args(p);
}

static mcs_result parser_run(struct pbrt_parser *p)
{
    for (;;) {
        struct pbrt_token t;
        mcs_result r = pbrt_lexer_next(pbrt_lx(p), &t, p->err, p->err_len);
        if (r != MCS_OK)
            return r;
        if (t.type == PBRT_TOK_EOF) {
            if (p->depth == 1)
                break;
            parser_pop(p);
            continue;
        }
        p->dir_line = t.line;
        p->dir_column = t.column;
        if (t.type != PBRT_TOK_WORD)
            return pbrt_error(p, MCS_ERR_SCENE_SYNTAX, "%s where a directive was expected",
                              t.type == PBRT_TOK_RBRACKET   ? "unbalanced ']'"
                              : t.type == PBRT_TOK_LBRACKET ? "'[' without a parameter"
                              : t.type == PBRT_TOK_STRING   ? "unexpected string"
                                                            : "unexpected number");
        r = parser_directive(p, &t);
        if (r != MCS_OK)
            return r;
    }
    struct pbrt_lexer *lx = pbrt_lx(p);
    p->dir_line = lx->line;
    p->dir_column = lx->column;
    if (!p->world_ended)
        return pbrt_error(p, MCS_ERR_SCENE_SEMANTIC,
                          p->in_world ? "end of file inside the world block: WorldEnd missing"
                                      : "end of file before WorldBegin: no world block");
    return pbrt_finish_options(p);
}

static void parser_fini(struct pbrt_parser *p)
{
    while (p->depth > 0)
        parser_pop(p);
    free(p->lexers);
    free(p->blocks);
    for (uint32_t i = 0; i < p->num_names; i++)
        free(p->names[i].name);
    free(p->names);
    for (uint32_t i = 0; i < p->num_coordsys; i++)
        free(p->coordsys[i].name);
    free(p->coordsys);
    pbrt_images_fini(p);
}

static mcs_result parser_open(struct pbrt_parser *p, const char *path, const char *text, size_t len,
                              const char *base_dir)
{
    if (!text)
        return parser_push_file(p, path);
    mcs_result r = pbrt_lexer_open_memory(&p->lexers[0], text, len, path, p->err, p->err_len);
    if (r != MCS_OK)
        return r;
    p->dirs[0] = strdup(base_dir ? base_dir : ".");
    p->depth = 1;
    return p->dirs[0] ? MCS_OK : MCS_ERR_OUT_OF_MEMORY;
}

mcs_result pbrt_parse(struct scene *scene, const char *path, const char *text, size_t len,
                      const char *base_dir, char *err, size_t err_len)
{
    struct pbrt_parser p;
    memset(&p, 0, sizeof(p));
    p.scene = scene;
    p.err = err;
    p.err_len = err_len;
    p.gs.ctm = m4_identity();
    p.lexers = calloc(PBRT_MAX_INCLUDE_DEPTH, sizeof(*p.lexers));
    mcs_result r = p.lexers ? MCS_OK : MCS_ERR_OUT_OF_MEMORY;
    if (r == MCS_OK)
        r = parser_open(&p, path, text, len, base_dir);
    if (r == MCS_OK)
        r = pbrt_default_material(&p);
    if (r == MCS_OK)
        r = parser_run(&p);
    if (r == MCS_OK)
        r = pbrt_images_decode(&p);
    parser_fini(&p);
    return r;
}
