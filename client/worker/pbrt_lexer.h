/*
 * pbrt_lexer: the tokens of a pbrt-v3 scene file.
 *
 * Tokens are quoted strings ("..." with \-escapes), [ and ], bare numbers (-4.37114e-008, -0,
 * .5) and bare words (directive names, true/false); # starts a comment to the end of the line.
 * The lexer reads a whole file (or copies a memory buffer) into one NUL-terminated buffer it
 * owns; token text points into that buffer (or, for an unescaped string, into the lexer's
 * scratch), valid until the next pbrt_lexer_next, pbrt_lexer_peek or pbrt_lexer_fini. Positions are
 * 1-based line and column (bytes).
 */
#ifndef MCS_WORKER_PBRT_LEXER_H
#define MCS_WORKER_PBRT_LEXER_H

#include <stdarg.h>
#include <stdbool.h>
#include <stddef.h>

#include "mcs_result.h"

/** Largest scene file read (bytes): the shared scenes' largest is a few MiB. */
#define PBRT_MAX_FILE_SIZE ((size_t)512 * 1024 * 1024)
/** Longest token (bytes): strings are names and paths; numbers are short. */
#define PBRT_MAX_TOKEN_LEN 4096

enum pbrt_token_type {
    PBRT_TOK_EOF = 0,
    PBRT_TOK_STRING,   /* "..." (text without the quotes, escapes resolved) */
    PBRT_TOK_NUMBER,   /* a bare number; `number` holds its value */
    PBRT_TOK_WORD,     /* a bare word starting with a letter: a directive, true, false */
    PBRT_TOK_LBRACKET, /* [ */
    PBRT_TOK_RBRACKET, /* ] */
};

struct pbrt_token {
    enum pbrt_token_type type;
    const char *text; /* not NUL-terminated; borrowed (see file header) */
    size_t len;       /* bytes of text */
    double number;    /* PBRT_TOK_NUMBER only */
    int line;         /* 1-based */
    int column;       /* 1-based, bytes */
};

struct pbrt_lexer {
    char *name;                       /* file name for messages, owned */
    char *buf;                        /* the whole text, NUL-terminated, owned */
    size_t len;                       /* bytes in buf (without the NUL) */
    size_t pos;                       /* next byte to read */
    int line;                         /* of buf[pos] */
    int column;                       /* of buf[pos] */
    char scratch[PBRT_MAX_TOKEN_LEN]; /* unescaped string tokens */
    struct pbrt_token peeked;         /* valid when has_peek */
    bool has_peek;
};

/**
 * Read `path` whole. MCS_ERR_NOT_FOUND (no such file), MCS_ERR_IO, MCS_ERR_TOO_BIG (over
 * PBRT_MAX_FILE_SIZE), MCS_ERR_OUT_OF_MEMORY; err (err_len bytes) gets "path: reason"
 * (fileio_read_all). On failure there is nothing to finalise.
 */
mcs_result pbrt_lexer_open_file(struct pbrt_lexer *lx, const char *path, char *err, size_t err_len);

/** Copy `len` bytes of text (borrowed for the call only); `name` is used in messages. */
mcs_result pbrt_lexer_open_memory(struct pbrt_lexer *lx, const char *text, size_t len,
                                  const char *name, char *err, size_t err_len);

/** Free what the lexer owns. Safe on a zeroed lexer. */
void pbrt_lexer_fini(struct pbrt_lexer *lx);

/**
 * The next token (PBRT_TOK_EOF at the end, repeatedly). MCS_ERR_SCENE_SYNTAX for an
 * unterminated string, a bad escape, a malformed number or a stray character, and
 * MCS_ERR_TOO_BIG for a token over PBRT_MAX_TOKEN_LEN; err gets
 * "file:line:column: error: ...".
 */
mcs_result pbrt_lexer_next(struct pbrt_lexer *lx, struct pbrt_token *tok, char *err,
                           size_t err_len);

/** As pbrt_lexer_next, without consuming the token. */
mcs_result pbrt_lexer_peek(struct pbrt_lexer *lx, struct pbrt_token *tok, char *err,
                           size_t err_len);

/** Write "file:line:column: error: " and the message into err (err_len bytes; NULL: no-op). */
void pbrt_vformat_error(char *err, size_t err_len, const char *file, int line, int column,
                        const char *fmt, va_list ap);

/** True when the token's text equals the NUL-terminated `s`. */
bool pbrt_token_is(const struct pbrt_token *tok, const char *s);

#endif
