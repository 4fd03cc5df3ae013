/*
 * ply: binary little-endian PLY triangle meshes (see ply.h for what is accepted).
 *
 * Three steps over one in-memory buffer: parse the text header into element/property
 * declarations; walk the body element by element with a bounds-checked cursor (every read
 * checks the bytes left, so truncation is an error, never an overread); for the vertex element
 * pick x y z / normals / uvs by property index, and for the face element count triangles in
 * a first pass (so the index array is allocated once) and fill them in a second.
 */
#include "ply.h"

#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fileio.h"
#include "mcs_log.h"

#define PLY_NAME_MAX          64 /* bytes of an element or property name, NUL included */
#define PLY_MAX_WORDS         8  /* words on one header line */
#define PLY_MAX_ELEMENT_COUNT ((uint64_t)1 << 32) /* records of one element */
#define PLY_TRI_VERTS         3

enum ply_type {
    PLY_NONE = 0,
    PLY_INT8,
    PLY_UINT8,
    PLY_INT16,
    PLY_UINT16,
    PLY_INT32,
    PLY_UINT32,
    PLY_FLOAT32,
    PLY_FLOAT64,
};

static const struct {
    const char *name;
    enum ply_type type;
    size_t size;
} ply_types[] = {
    {"char", PLY_INT8, 1},       {"int8", PLY_INT8, 1},       {"uchar", PLY_UINT8, 1},
    {"uint8", PLY_UINT8, 1},     {"short", PLY_INT16, 2},     {"int16", PLY_INT16, 2},
    {"ushort", PLY_UINT16, 2},   {"uint16", PLY_UINT16, 2},   {"int", PLY_INT32, 4},
    {"int32", PLY_INT32, 4},     {"uint", PLY_UINT32, 4},     {"uint32", PLY_UINT32, 4},
    {"float", PLY_FLOAT32, 4},   {"float32", PLY_FLOAT32, 4}, {"double", PLY_FLOAT64, 8},
    {"float64", PLY_FLOAT64, 8},
};
#define PLY_NUM_TYPES (sizeof(ply_types) / sizeof(ply_types[0]))

/* What a vertex property feeds. */
enum ply_role {
    PLY_ROLE_NONE = -1,
    PLY_ROLE_X = 0,
    PLY_ROLE_Y,
    PLY_ROLE_Z,
    PLY_ROLE_NX,
    PLY_ROLE_NY,
    PLY_ROLE_NZ,
    PLY_ROLE_U,
    PLY_ROLE_V,
    PLY_NUM_ROLES,
};

/* Vertex property names per role; several spellings for uvs. */
static const struct {
    const char *name;
    enum ply_role role;
} ply_role_names[] = {
    {"x", PLY_ROLE_X},         {"y", PLY_ROLE_Y},         {"z", PLY_ROLE_Z},
    {"nx", PLY_ROLE_NX},       {"ny", PLY_ROLE_NY},       {"nz", PLY_ROLE_NZ},
    {"u", PLY_ROLE_U},         {"v", PLY_ROLE_V},         {"s", PLY_ROLE_U},
    {"t", PLY_ROLE_V},         {"texture_u", PLY_ROLE_U}, {"texture_v", PLY_ROLE_V},
    {"texture_s", PLY_ROLE_U}, {"texture_t", PLY_ROLE_V},
};

struct ply_property {
    char name[PLY_NAME_MAX];
    enum ply_type type;       /* scalar type, or the item type of a list */
    enum ply_type count_type; /* PLY_NONE for a scalar */
};

struct ply_element {
    char name[PLY_NAME_MAX];
    uint64_t count;
    struct ply_property props[PLY_MAX_PROPERTIES];
    int num_props;
};

struct ply_header {
    struct ply_element elems[PLY_MAX_ELEMENTS];
    int num_elems;
    size_t data_offset;
};

struct ply_cursor {
    const uint8_t *p;
    const uint8_t *end;
};

struct ply_ctx {
    const char *name;
    char *err;
    size_t err_len;
};

static mcs_result ply_fail(const struct ply_ctx *c, mcs_result r, const char *fmt, ...)
    MCS_PRINTF(3, 4);

static mcs_result ply_fail(const struct ply_ctx *c, mcs_result r, const char *fmt, ...)
{
    if (!c->err || c->err_len == 0)
        return r;
    int n = snprintf(c->err, c->err_len, "%s: ", c->name);
    if (n >= 0 && (size_t)n < c->err_len) {
        va_list ap;
        va_start(ap, fmt);
        vsnprintf(c->err + n, c->err_len - (size_t)n, fmt, ap);
        va_end(ap);
    }
    return r;
}

static size_t ply_type_size(enum ply_type t)
{
    for (size_t i = 0; i < PLY_NUM_TYPES; i++)
        if (ply_types[i].type == t)
            return ply_types[i].size;
    return 0;
}

static enum ply_type ply_type_parse(const char *s)
{
    for (size_t i = 0; i < PLY_NUM_TYPES; i++)
        if (strcmp(ply_types[i].name, s) == 0)
            return ply_types[i].type;
    return PLY_NONE;
}

/* ---- header -------------------------------------------------------------------------------- */

/* Split a header line (NUL-terminated, modified) into words. */
static int ply_split(char *line, char *words[PLY_MAX_WORDS])
{
    int n = 0;
    char *s = line;
    while (*s) {
        while (*s == ' ' || *s == '\t')
            *s++ = '\0';
        if (!*s)
            break;
        if (n == PLY_MAX_WORDS)
            return -1;
        words[n++] = s;
        while (*s && *s != ' ' && *s != '\t')
            s++;
    }
    return n;
}

static mcs_result ply_header_element(const struct ply_ctx *c, struct ply_header *h, char **w, int n)
{
    if (n != 3 || strlen(w[1]) >= PLY_NAME_MAX)
        return ply_fail(c, MCS_ERR_FILE_FORMAT, "malformed 'element' line");
    if (h->num_elems >= PLY_MAX_ELEMENTS)
        return ply_fail(c, MCS_ERR_TOO_BIG, "more than %d elements", PLY_MAX_ELEMENTS);
    char *end = NULL;
    errno = 0;
    unsigned long long count = strtoull(w[2], &end, 10);
    if (*end != '\0' || w[2][0] == '-' || errno == ERANGE)
        return ply_fail(c, MCS_ERR_FILE_FORMAT, "bad element count '%s'", w[2]);
    if (count > PLY_MAX_ELEMENT_COUNT)
        return ply_fail(c, MCS_ERR_TOO_BIG, "element '%s' has too many records", w[1]);
    struct ply_element *e = &h->elems[h->num_elems++];
    memset(e, 0, sizeof(*e));
    snprintf(e->name, sizeof(e->name), "%s", w[1]);
    e->count = count;
    return MCS_OK;
}

static mcs_result ply_header_property(const struct ply_ctx *c, struct ply_header *h, char **w,
                                      int n)
{
    if (h->num_elems == 0)
        return ply_fail(c, MCS_ERR_FILE_FORMAT, "'property' before any 'element'");
    struct ply_element *e = &h->elems[h->num_elems - 1];
    if (e->num_props >= PLY_MAX_PROPERTIES)
        return ply_fail(c, MCS_ERR_TOO_BIG, "more than %d properties", PLY_MAX_PROPERTIES);
    struct ply_property *pr = &e->props[e->num_props];
    bool list = n == 5 && strcmp(w[1], "list") == 0;
    if ((!list && n != 3) || strlen(w[n - 1]) >= PLY_NAME_MAX)
        return ply_fail(c, MCS_ERR_FILE_FORMAT, "malformed 'property' line");
    pr->count_type = list ? ply_type_parse(w[2]) : PLY_NONE;
    pr->type = ply_type_parse(w[list ? 3 : 1]);
    if (pr->type == PLY_NONE || (list && pr->count_type == PLY_NONE))
        return ply_fail(c, MCS_ERR_FILE_FORMAT, "unknown property type in '%s'", w[n - 1]);
    if (list && (pr->count_type == PLY_FLOAT32 || pr->count_type == PLY_FLOAT64))
        return ply_fail(c, MCS_ERR_FILE_FORMAT, "list count of '%s' is not an integer", w[n - 1]);
    snprintf(pr->name, sizeof(pr->name), "%s", w[n - 1]);
    e->num_props++;
    return MCS_OK;
}

static mcs_result ply_header_format(const struct ply_ctx *c, char **w, int n)
{
    if (n != 3)
        return ply_fail(c, MCS_ERR_FILE_FORMAT, "malformed 'format' line");
    if (strcmp(w[1], "ascii") == 0)
        return ply_fail(c, MCS_ERR_FILE_FORMAT,
                        "ASCII PLY is not supported (only binary_little_endian)");
    if (strcmp(w[1], "binary_big_endian") == 0)
        return ply_fail(c, MCS_ERR_FILE_FORMAT,
                        "big-endian PLY is not supported (only binary_little_endian)");
    if (strcmp(w[1], "binary_little_endian") != 0 || strcmp(w[2], "1.0") != 0)
        return ply_fail(c, MCS_ERR_FILE_FORMAT, "unknown PLY format '%s %s'", w[1], w[2]);
    return MCS_OK;
}

/* One header line (without its terminator); *done is set by end_header. */
static mcs_result ply_header_line(const struct ply_ctx *c, struct ply_header *h, char *line,
                                  int lineno, bool *have_format, bool *done)
{
    char *w[PLY_MAX_WORDS];
    int n = ply_split(line, w);
    if (n < 0)
        return ply_fail(c, MCS_ERR_FILE_FORMAT, "header line %d has too many words", lineno);
    if (lineno == 1)
        return n == 1 && strcmp(w[0], "ply") == 0
                   ? MCS_OK
                   : ply_fail(c, MCS_ERR_FILE_FORMAT, "not a PLY file (no 'ply' magic)");
    if (n == 0 || strcmp(w[0], "comment") == 0 || strcmp(w[0], "obj_info") == 0)
        return MCS_OK;
    if (strcmp(w[0], "format") == 0) {
        *have_format = true;
        return ply_header_format(c, w, n);
    }
    if (!*have_format)
        return ply_fail(c, MCS_ERR_FILE_FORMAT, "'%s' before the 'format' line", w[0]);
    if (strcmp(w[0], "element") == 0)
        return ply_header_element(c, h, w, n);
    if (strcmp(w[0], "property") == 0)
        return ply_header_property(c, h, w, n);
    if (strcmp(w[0], "end_header") == 0 && n == 1) {
        *done = true;
        return MCS_OK;
    }
    return ply_fail(c, MCS_ERR_FILE_FORMAT, "unknown header keyword '%s' on line %d", w[0], lineno);
}

static mcs_result ply_header_parse(const struct ply_ctx *c, const uint8_t *data, size_t len,
                                   struct ply_header *h)
{
    size_t limit = len < PLY_MAX_HEADER_LEN ? len : PLY_MAX_HEADER_LEN;
    char line[PLY_MAX_HEADER_LEN];
    bool have_format = false, done = false;
    size_t pos = 0;
    for (int lineno = 1; !done; lineno++) {
        size_t start = pos;
        while (pos < limit && data[pos] != '\n')
            pos++;
        if (pos >= limit)
            return ply_fail(c, len < PLY_MAX_HEADER_LEN ? MCS_ERR_FILE_CORRUPT : MCS_ERR_TOO_BIG,
                            "PLY header without end_header in the first %zu bytes", limit);
        size_t n = pos - start;
        if (n > 0 && data[start + n - 1] == '\r')
            n--;
        memcpy(line, data + start, n);
        line[n] = '\0';
        if (memchr(line, '\0', n))
            return ply_fail(c, MCS_ERR_FILE_FORMAT, "NUL byte in the PLY header");
        pos++; /* '\n' */
        mcs_result r = ply_header_line(c, h, line, lineno, &have_format, &done);
        if (r != MCS_OK)
            return r;
    }
    h->data_offset = pos;
    return MCS_OK;
}

/* ---- body ---------------------------------------------------------------------------------- */

/* Little-endian loads, explicit (no struct overlays, no alignment assumptions). */
static inline uint32_t ply_le32(const uint8_t *p)
{
    return (uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24;
}

static inline uint64_t ply_le64(const uint8_t *p)
{
    return (uint64_t)ply_le32(p) | (uint64_t)ply_le32(p + 4) << 32;
}

/* Read one value of type t as double; false when the buffer ends first. */
static bool ply_read(struct ply_cursor *cur, enum ply_type t, double *out)
{
    size_t size = ply_type_size(t);
    if ((size_t)(cur->end - cur->p) < size)
        return false;
    const uint8_t *p = cur->p;
    uint32_t u32;
    uint64_t u64;
    float f;
    double d;
    switch (t) {
    case PLY_INT8:
        *out = (int8_t)p[0];
        break;
    case PLY_UINT8:
        *out = p[0];
        break;
    case PLY_INT16:
        *out = (int16_t)(uint16_t)(p[0] | p[1] << 8);
        break;
    case PLY_UINT16:
        *out = (uint16_t)(p[0] | p[1] << 8);
        break;
    case PLY_INT32:
        *out = (int32_t)ply_le32(p);
        break;
    case PLY_UINT32:
        *out = ply_le32(p);
        break;
    case PLY_FLOAT32:
        u32 = ply_le32(p);
        memcpy(&f, &u32, sizeof(f));
        *out = f;
        break;
    case PLY_FLOAT64:
        u64 = ply_le64(p);
        memcpy(&d, &u64, sizeof(d));
        *out = d;
        break;
    default:
        return false;
    }
    cur->p += size;
    return true;
}

/* Skip one property (scalar or list); false on truncation or a bad list count. */
static bool ply_skip_property(struct ply_cursor *cur, const struct ply_property *pr)
{
    if (pr->count_type == PLY_NONE) {
        double v;
        return ply_read(cur, pr->type, &v);
    }
    double count;
    if (!ply_read(cur, pr->count_type, &count) || count < 0)
        return false;
    size_t bytes = (size_t)count * ply_type_size(pr->type);
    if ((size_t)(cur->end - cur->p) < bytes)
        return false;
    cur->p += bytes;
    return true;
}

/* Smallest size of one record (lists counted as empty): for the truncation check that comes
 * before any allocation sized by the element count. */
static size_t ply_min_record(const struct ply_element *e)
{
    size_t n = 0;
    for (int i = 0; i < e->num_props; i++)
        n += ply_type_size(e->props[i].count_type != PLY_NONE ? e->props[i].count_type
                                                              : e->props[i].type);
    return n;
}

static mcs_result ply_check_room(const struct ply_ctx *c, const struct ply_element *e,
                                 const struct ply_cursor *cur)
{
    size_t left = (size_t)(cur->end - cur->p), rec = ply_min_record(e);
    if (rec > 0 && e->count > left / rec)
        return ply_fail(c, MCS_ERR_FILE_CORRUPT, "truncated: %llu '%s' records do not fit",
                        (unsigned long long)e->count, e->name);
    return MCS_OK;
}

static mcs_result ply_skip_element(const struct ply_ctx *c, const struct ply_element *e,
                                   struct ply_cursor *cur)
{
    mcs_result r = ply_check_room(c, e, cur);
    if (r != MCS_OK || e->num_props == 0)
        return r;
    for (uint64_t i = 0; i < e->count; i++)
        for (int k = 0; k < e->num_props; k++)
            if (!ply_skip_property(cur, &e->props[k]))
                return ply_fail(c, MCS_ERR_FILE_CORRUPT, "truncated in element '%s'", e->name);
    return MCS_OK;
}

/* ---- vertex element ------------------------------------------------------------------------ */

static enum ply_role ply_role_of(const char *name)
{
    for (size_t i = 0; i < sizeof(ply_role_names) / sizeof(ply_role_names[0]); i++)
        if (strcmp(ply_role_names[i].name, name) == 0)
            return ply_role_names[i].role;
    return PLY_ROLE_NONE;
}

/* Map each vertex property to its role; check that x y z exist and groups are complete. */
static mcs_result ply_vertex_roles(const struct ply_ctx *c, const struct ply_element *e,
                                   enum ply_role roles[PLY_MAX_PROPERTIES], bool *has_n,
                                   bool *has_uv)
{
    bool seen[PLY_NUM_ROLES] = {false};
    for (int k = 0; k < e->num_props; k++) {
        roles[k] = ply_role_of(e->props[k].name);
        if (roles[k] == PLY_ROLE_NONE)
            continue;
        if (e->props[k].count_type != PLY_NONE)
            return ply_fail(c, MCS_ERR_FILE_FORMAT, "vertex property '%s' is a list",
                            e->props[k].name);
        if (seen[roles[k]]) /* a second spelling of u/v: keep the first */
            roles[k] = PLY_ROLE_NONE;
        else
            seen[roles[k]] = true;
    }
    if (!seen[PLY_ROLE_X] || !seen[PLY_ROLE_Y] || !seen[PLY_ROLE_Z])
        return ply_fail(c, MCS_ERR_FILE_FORMAT, "vertex element lacks x, y or z");
    *has_n = seen[PLY_ROLE_NX] && seen[PLY_ROLE_NY] && seen[PLY_ROLE_NZ];
    *has_uv = seen[PLY_ROLE_U] && seen[PLY_ROLE_V];
    /* An incomplete group (nx without nz, u without v) is ignored rather than half-used */
    for (int k = 0; k < e->num_props; k++) {
        bool normal = roles[k] >= PLY_ROLE_NX && roles[k] <= PLY_ROLE_NZ;
        bool uv = roles[k] == PLY_ROLE_U || roles[k] == PLY_ROLE_V;
        if ((normal && !*has_n) || (uv && !*has_uv))
            roles[k] = PLY_ROLE_NONE;
    }
    return MCS_OK;
}

static mcs_result ply_vertex_alloc(struct ply_mesh *m, uint32_t n, bool has_n, bool has_uv)
{
    m->positions = calloc((size_t)n + 1, sizeof(*m->positions));
    m->normals = has_n ? calloc(n ? n : 1, sizeof(*m->normals)) : NULL;
    m->uvs = has_uv ? calloc(n ? n : 1, sizeof(*m->uvs)) : NULL;
    if (!m->positions || (has_n && !m->normals) || (has_uv && !m->uvs))
        return MCS_ERR_OUT_OF_MEMORY;
    m->num_vertices = n;
    return MCS_OK;
}

static mcs_result ply_vertices(const struct ply_ctx *c, const struct ply_element *e,
                               struct ply_cursor *cur, struct ply_mesh *m)
{
    enum ply_role roles[PLY_MAX_PROPERTIES];
    bool has_n = false, has_uv = false;
    mcs_result r = ply_vertex_roles(c, e, roles, &has_n, &has_uv);
    if (r == MCS_OK && e->count > PLY_MAX_VERTICES)
        r = ply_fail(c, MCS_ERR_TOO_BIG, "more than %u vertices", PLY_MAX_VERTICES);
    if (r == MCS_OK)
        r = ply_check_room(c, e, cur);
    if (r == MCS_OK)
        r = ply_vertex_alloc(m, (uint32_t)e->count, has_n, has_uv);
    if (r != MCS_OK)
        return r;
    for (uint32_t i = 0; i < m->num_vertices; i++) {
        double v[PLY_NUM_ROLES] = {0};
        for (int k = 0; k < e->num_props; k++) {
            bool ok = roles[k] == PLY_ROLE_NONE ? ply_skip_property(cur, &e->props[k])
                                                : ply_read(cur, e->props[k].type, &v[roles[k]]);
            if (!ok)
                return ply_fail(c, MCS_ERR_FILE_CORRUPT, "truncated in vertex %u", i);
        }
        for (int k = 0; k < PLY_NUM_ROLES; k++)
            if (!isfinite((float)v[k]))
                return ply_fail(c, MCS_ERR_FILE_CORRUPT, "vertex %u has a non-finite value", i);
        m->positions[i] = v3((float)v[PLY_ROLE_X], (float)v[PLY_ROLE_Y], (float)v[PLY_ROLE_Z]);
        if (has_n)
            m->normals[i] = v3((float)v[PLY_ROLE_NX], (float)v[PLY_ROLE_NY], (float)v[PLY_ROLE_NZ]);
        if (has_uv) {
            m->uvs[i].x = (float)v[PLY_ROLE_U];
            m->uvs[i].y = (float)v[PLY_ROLE_V];
        }
    }
    return MCS_OK;
}

/* ---- face element -------------------------------------------------------------------------- */

static bool ply_is_integer(enum ply_type t)
{
    return t != PLY_NONE && t != PLY_FLOAT32 && t != PLY_FLOAT64;
}

static int ply_face_list(const struct ply_element *e)
{
    for (int k = 0; k < e->num_props; k++)
        if (e->props[k].count_type != PLY_NONE &&
            (strcmp(e->props[k].name, "vertex_indices") == 0 ||
             strcmp(e->props[k].name, "vertex_index") == 0))
            return k;
    return -1;
}

/* One face record: its polygon into poly (*n vertices; 0..2 means dropped). */
static mcs_result ply_face_record(const struct ply_ctx *c, const struct ply_element *e, int list,
                                  struct ply_cursor *cur, uint64_t face, uint32_t num_vertices,
                                  uint32_t poly[PLY_MAX_FACE_VERTICES], uint32_t *n)
{
    for (int k = 0; k < e->num_props; k++) {
        const struct ply_property *pr = &e->props[k];
        if (k != list) {
            if (!ply_skip_property(cur, pr))
                return ply_fail(c, MCS_ERR_FILE_CORRUPT, "truncated in face %llu",
                                (unsigned long long)face);
            continue;
        }
        double count;
        if (!ply_read(cur, pr->count_type, &count) || count < 0)
            return ply_fail(c, MCS_ERR_FILE_CORRUPT, "bad vertex count in face %llu",
                            (unsigned long long)face);
        if (count > PLY_MAX_FACE_VERTICES)
            return ply_fail(c, MCS_ERR_TOO_BIG, "face %llu has %.0f vertices (at most %d)",
                            (unsigned long long)face, count, PLY_MAX_FACE_VERTICES);
        *n = (uint32_t)count;
        for (uint32_t j = 0; j < *n; j++) {
            double idx;
            if (!ply_read(cur, pr->type, &idx))
                return ply_fail(c, MCS_ERR_FILE_CORRUPT, "truncated in face %llu",
                                (unsigned long long)face);
            if (idx < 0 || idx >= (double)num_vertices)
                return ply_fail(c, MCS_ERR_FILE_CORRUPT,
                                "face %llu: vertex index %.0f out of range [0, %u)",
                                (unsigned long long)face, idx, num_vertices);
            poly[j] = (uint32_t)idx;
        }
    }
    return MCS_OK;
}

/* Walk the faces; with out == NULL only count triangles (pass 1), else write them (pass 2). */
static mcs_result ply_face_pass(const struct ply_ctx *c, const struct ply_element *e, int list,
                                struct ply_cursor *cur, uint32_t num_vertices, uint32_t *out,
                                uint64_t *num_tris, uint32_t *dropped)
{
    uint32_t poly[PLY_MAX_FACE_VERTICES];
    uint64_t tris = 0;
    *dropped = 0;
    for (uint64_t f = 0; f < e->count; f++) {
        uint32_t n = 0;
        mcs_result r = ply_face_record(c, e, list, cur, f, num_vertices, poly, &n);
        if (r != MCS_OK)
            return r;
        if (n < PLY_TRI_VERTS) {
            (*dropped)++;
            continue;
        }
        for (uint32_t j = 1; j + 1 < n; j++, tris++) {
            if (tris >= PLY_MAX_TRIANGLES)
                return ply_fail(c, MCS_ERR_TOO_BIG, "more than %u triangles", PLY_MAX_TRIANGLES);
            if (out) { /* fan around the first vertex: quads become (0 1 2), (0 2 3) */
                out[3 * tris + 0] = poly[0];
                out[3 * tris + 1] = poly[j];
                out[3 * tris + 2] = poly[j + 1];
            }
        }
    }
    *num_tris = tris;
    return MCS_OK;
}

static mcs_result ply_faces(const struct ply_ctx *c, const struct ply_element *e,
                            struct ply_cursor *cur, uint32_t num_vertices, struct ply_mesh *m)
{
    int list = ply_face_list(e);
    if (list < 0)
        return ply_fail(c, MCS_ERR_FILE_FORMAT, "face element without a vertex_indices list");
    if (!ply_is_integer(e->props[list].type))
        return ply_fail(c, MCS_ERR_FILE_FORMAT, "vertex_indices items are not integers");
    mcs_result r = ply_check_room(c, e, cur);
    if (r != MCS_OK)
        return r;
    struct ply_cursor first = *cur;
    uint64_t tris = 0;
    r = ply_face_pass(c, e, list, cur, num_vertices, NULL, &tris, &m->num_dropped_faces);
    if (r != MCS_OK)
        return r;
    m->indices = malloc((size_t)(tris ? tris : 1) * PLY_TRI_VERTS * sizeof(uint32_t));
    if (!m->indices)
        return MCS_ERR_OUT_OF_MEMORY;
    m->num_triangles = (uint32_t)tris;
    return ply_face_pass(c, e, list, &first, num_vertices, m->indices, &tris,
                         &m->num_dropped_faces);
}

/* ---- entry points -------------------------------------------------------------------------- */

static mcs_result ply_body(const struct ply_ctx *c, const struct ply_header *h,
                           struct ply_cursor *cur, struct ply_mesh *m)
{
    const struct ply_element *vert = NULL, *face = NULL;
    for (int i = 0; i < h->num_elems; i++) {
        if (!vert && strcmp(h->elems[i].name, "vertex") == 0)
            vert = &h->elems[i];
        else if (!face && strcmp(h->elems[i].name, "face") == 0)
            face = &h->elems[i];
    }
    if (!vert || !face)
        return ply_fail(c, MCS_ERR_FILE_FORMAT, "no '%s' element", vert ? "face" : "vertex");
    if (vert->count > PLY_MAX_VERTICES)
        return ply_fail(c, MCS_ERR_TOO_BIG, "more than %u vertices", PLY_MAX_VERTICES);
    for (int i = 0; i < h->num_elems; i++) {
        const struct ply_element *e = &h->elems[i];
        mcs_result r = e == vert   ? ply_vertices(c, e, cur, m)
                       : e == face ? ply_faces(c, e, cur, (uint32_t)vert->count, m)
                                   : ply_skip_element(c, e, cur);
        if (r != MCS_OK)
            return r;
    }
    return MCS_OK;
}

void ply_mesh_fini(struct ply_mesh *mesh)
{
    if (!mesh)
        return;
    free(mesh->positions);
    free(mesh->normals);
    free(mesh->uvs);
    free(mesh->indices);
    memset(mesh, 0, sizeof(*mesh));
}

mcs_result ply_read_memory(const void *data, size_t len, const char *name, struct ply_mesh *mesh,
                           char *err, size_t err_len)
{
    struct ply_ctx c = {name ? name : "PLY", err, err_len};
    if (!mesh || (!data && len > 0))
        return MCS_ERR_INVALID_ARGUMENT;
    memset(mesh, 0, sizeof(*mesh));
    struct ply_header *h = calloc(1, sizeof(*h)); /* ~200 KiB: not on the stack */
    if (!h)
        return MCS_ERR_OUT_OF_MEMORY;
    mcs_result r = ply_header_parse(&c, data, len, h);
    if (r == MCS_OK) {
        struct ply_cursor cur = {(const uint8_t *)data + h->data_offset,
                                 (const uint8_t *)data + len};
        r = ply_body(&c, h, &cur, mesh);
    }
    free(h);
    if (r != MCS_OK)
        ply_mesh_fini(mesh);
    return r;
}

mcs_result ply_read_file(const char *path, struct ply_mesh *mesh, char *err, size_t err_len)
{
    if (!path || !mesh)
        return MCS_ERR_INVALID_ARGUMENT;
    memset(mesh, 0, sizeof(*mesh));
    char *buf = NULL;
    size_t len = 0;
    mcs_result r = fileio_read_all(path, PLY_MAX_FILE_SIZE, &buf, &len, err, err_len);
    if (r == MCS_OK)
        r = ply_read_memory(buf, len, path, mesh, err, err_len);
    free(buf);
    return r;
}
