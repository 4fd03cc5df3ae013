/*
 * pbrt_lexer: tokenizer for pbrt-v3 scene text (see pbrt_lexer.h).
 *
 * One pass over an owned, NUL-terminated buffer. A bare token runs until whitespace, a quote,
 * a bracket or '#'; it is a word when it starts with a letter, otherwise it must be a complete
 * decimal number (strtod must consume all of it, and hex/inf/nan forms are refused) whose
 * magnitude fits a finite float (the renderer's type for every value).
 */
#include "pbrt_lexer.h"

#include "fileio.h"
#include "mcs_log.h"

#include <ctype.h>
#include <float.h>
#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define PBRT_NUMBER_MAX_LEN 128 /* bytes of a bare number token: a double needs < 30 */

static mcs_result lexer_error(const struct pbrt_lexer *lx, int line, int col, mcs_result r,
                              char *err, size_t err_len, const char *fmt, ...) MCS_PRINTF(7, 8);

void pbrt_vformat_error(char *err, size_t err_len, const char *file, int line, int column,
                        const char *fmt, va_list ap)
{
    if (!err || err_len == 0)
        return;
    int n = snprintf(err, err_len, "%s:%d:%d: error: ", file, line, column);
    if (n >= 0 && (size_t)n < err_len)
        vsnprintf(err + n, err_len - (size_t)n, fmt, ap);
}

static mcs_result lexer_error(const struct pbrt_lexer *lx, int line, int col, mcs_result r,
                              char *err, size_t err_len, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    pbrt_vformat_error(err, err_len, lx->name, line, col, fmt, ap);
    va_end(ap);
    return r;
}

static mcs_result lexer_take(struct pbrt_lexer *lx, char *buf, size_t len, const char *name)
{
    memset(lx, 0, sizeof(*lx));
    lx->name = strdup(name);
    if (!lx->name) {
        free(buf);
        return MCS_ERR_OUT_OF_MEMORY;
    }
    lx->buf = buf;
    lx->len = len;
    lx->line = 1;
    lx->column = 1;
    return MCS_OK;
}

mcs_result pbrt_lexer_open_memory(struct pbrt_lexer *lx, const char *text, size_t len,
                                  const char *name, char *err, size_t err_len)
{
    if (len > PBRT_MAX_FILE_SIZE) {
        if (err)
            snprintf(err, err_len, "%s: error: scene text larger than %zu bytes", name,
                     PBRT_MAX_FILE_SIZE);
        return MCS_ERR_TOO_BIG;
    }
    char *buf = malloc(len + 1);
    if (!buf)
        return MCS_ERR_OUT_OF_MEMORY;
    if (len > 0)
        memcpy(buf, text, len);
    buf[len] = '\0';
    return lexer_take(lx, buf, len, name);
}

mcs_result pbrt_lexer_open_file(struct pbrt_lexer *lx, const char *path, char *err, size_t err_len)
{
    memset(lx, 0, sizeof(*lx));
    char *buf = NULL;
    size_t len = 0;
    mcs_result r = fileio_read_all(path, PBRT_MAX_FILE_SIZE, &buf, &len, err, err_len);
    if (r != MCS_OK)
        return r;
    return lexer_take(lx, buf, len, path);
}

void pbrt_lexer_fini(struct pbrt_lexer *lx)
{
    if (!lx)
        return;
    free(lx->name);
    free(lx->buf);
    lx->name = NULL;
    lx->buf = NULL;
}

bool pbrt_token_is(const struct pbrt_token *tok, const char *s)
{
    size_t n = strlen(s);
    return tok->len == n && memcmp(tok->text, s, n) == 0;
}

/* Advance one byte, keeping line and column. */
static void lexer_advance(struct pbrt_lexer *lx)
{
    if (lx->buf[lx->pos] == '\n') {
        lx->line++;
        lx->column = 1;
    } else {
        lx->column++;
    }
    lx->pos++;
}

static void lexer_skip_space_and_comments(struct pbrt_lexer *lx)
{
    while (lx->pos < lx->len) {
        char c = lx->buf[lx->pos];
        if (c == '#') {
            while (lx->pos < lx->len && lx->buf[lx->pos] != '\n')
                lexer_advance(lx);
        } else if (isspace((unsigned char)c)) {
            lexer_advance(lx);
        } else {
            break;
        }
    }
}

static bool lexer_is_delim(char c)
{
    return c == '\0' || c == '"' || c == '[' || c == ']' || c == '#' || isspace((unsigned char)c);
}

/* Resolve one escape after the backslash; -1 for an unknown one. */
static int lexer_escape(char c)
{
    switch (c) {
    case 'n':
        return '\n';
    case 't':
        return '\t';
    case 'r':
        return '\r';
    case 'b':
        return '\b';
    case 'f':
        return '\f';
    case '\\':
    case '"':
    case '\'':
        return c;
    default:
        return -1;
    }
}

static mcs_result lexer_string(struct pbrt_lexer *lx, struct pbrt_token *tok, char *err,
                               size_t err_len)
{
    lexer_advance(lx); /* opening quote */
    size_t start = lx->pos, out = 0;
    bool escaped = false;
    while (lx->pos < lx->len && lx->buf[lx->pos] != '"') {
        char c = lx->buf[lx->pos];
        if (c == '\n')
            return lexer_error(lx, tok->line, tok->column, MCS_ERR_SCENE_SYNTAX, err, err_len,
                               "unterminated string (newline before the closing quote)");
        if (out >= PBRT_MAX_TOKEN_LEN)
            return lexer_error(lx, tok->line, tok->column, MCS_ERR_TOO_BIG, err, err_len,
                               "string longer than %d bytes", PBRT_MAX_TOKEN_LEN);
        if (c == '\\') {
            int line = lx->line, col = lx->column;
            lexer_advance(lx);
            int e = lx->pos < lx->len ? lexer_escape(lx->buf[lx->pos]) : -1;
            if (e < 0)
                return lexer_error(lx, line, col, MCS_ERR_SCENE_SYNTAX, err, err_len,
                                   "unknown escape sequence in string");
            c = (char)e;
            escaped = true;
        }
        lx->scratch[out++] = c;
        lexer_advance(lx);
    }
    if (lx->pos >= lx->len)
        return lexer_error(lx, tok->line, tok->column, MCS_ERR_SCENE_SYNTAX, err, err_len,
                           "unterminated string (end of file before the closing quote)");
    tok->type = PBRT_TOK_STRING;
    tok->text = escaped ? lx->scratch : lx->buf + start;
    tok->len = out;
    lexer_advance(lx); /* closing quote */
    return MCS_OK;
}

/* A bare number: decimal only, fully consumed by strtod, finite. */
static mcs_result lexer_number(struct pbrt_lexer *lx, struct pbrt_token *tok, char *err,
                               size_t err_len)
{
    char tmp[PBRT_NUMBER_MAX_LEN + 1];
    bool ok = tok->len <= PBRT_NUMBER_MAX_LEN;
    for (size_t i = 0; ok && i < tok->len; i++) {
        char c = tok->text[i];
        ok = isdigit((unsigned char)c) || c == '+' || c == '-' || c == '.' || c == 'e' || c == 'E';
    }
    if (ok) {
        memcpy(tmp, tok->text, tok->len);
        tmp[tok->len] = '\0';
        char *end = NULL;
        errno = 0;
        tok->number = strtod(tmp, &end);
        ok = end == tmp + tok->len && tok->len > 0 && isfinite(tok->number);
    }
    int shown = (int)(tok->len > PBRT_NUMBER_MAX_LEN ? PBRT_NUMBER_MAX_LEN : tok->len);
    if (!ok)
        return lexer_error(lx, tok->line, tok->column, MCS_ERR_SCENE_SYNTAX, err, err_len,
                           "malformed number '%.*s'", shown, tok->text);
    /* Every number ends up a float: beyond FLT_MAX it would become Inf there, silently. */
    if (fabs(tok->number) > FLT_MAX)
        return lexer_error(lx, tok->line, tok->column, MCS_ERR_SCENE_SYNTAX, err, err_len,
                           "number '%.*s' is outside the float range (magnitude at most %g)",
                           shown, tok->text, (double)FLT_MAX);
    tok->type = PBRT_TOK_NUMBER;
    return MCS_OK;
}

static mcs_result lexer_bare(struct pbrt_lexer *lx, struct pbrt_token *tok, char *err,
                             size_t err_len)
{
    size_t start = lx->pos;
    while (!lexer_is_delim(lx->buf[lx->pos])) {
        if (lx->pos - start >= PBRT_MAX_TOKEN_LEN)
            return lexer_error(lx, tok->line, tok->column, MCS_ERR_TOO_BIG, err, err_len,
                               "token longer than %d bytes", PBRT_MAX_TOKEN_LEN);
        lexer_advance(lx);
    }
    tok->text = lx->buf + start;
    tok->len = lx->pos - start;
    if (isalpha((unsigned char)tok->text[0])) {
        tok->type = PBRT_TOK_WORD;
        return MCS_OK;
    }
    return lexer_number(lx, tok, err, err_len);
}

static mcs_result lexer_scan(struct pbrt_lexer *lx, struct pbrt_token *tok, char *err,
                             size_t err_len)
{
    lexer_skip_space_and_comments(lx);
    memset(tok, 0, sizeof(*tok));
    tok->line = lx->line;
    tok->column = lx->column;
    tok->text = lx->buf + lx->pos;
    if (lx->pos >= lx->len) {
        tok->type = PBRT_TOK_EOF;
        return MCS_OK;
    }
    char c = lx->buf[lx->pos];
    if (c == '"')
        return lexer_string(lx, tok, err, err_len);
    if (c == '[' || c == ']') {
        tok->type = c == '[' ? PBRT_TOK_LBRACKET : PBRT_TOK_RBRACKET;
        tok->len = 1;
        lexer_advance(lx);
        return MCS_OK;
    }
    if (c == '\0')
        return lexer_error(lx, tok->line, tok->column, MCS_ERR_SCENE_SYNTAX, err, err_len,
                           "NUL byte in scene text");
    return lexer_bare(lx, tok, err, err_len);
}

mcs_result pbrt_lexer_next(struct pbrt_lexer *lx, struct pbrt_token *tok, char *err, size_t err_len)
{
    if (lx->has_peek) {
        *tok = lx->peeked;
        lx->has_peek = false;
        return MCS_OK;
    }
    return lexer_scan(lx, tok, err, err_len);
}

mcs_result pbrt_lexer_peek(struct pbrt_lexer *lx, struct pbrt_token *tok, char *err, size_t err_len)
{
    if (!lx->has_peek) {
        mcs_result r = lexer_scan(lx, &lx->peeked, err, err_len);
        if (r != MCS_OK)
            return r;
        lx->has_peek = true;
    }
    *tok = lx->peeked;
    return MCS_OK;
}
