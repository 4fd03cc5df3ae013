/*
 * fileio: whole-file reads with a size cap, shared by the scene text and PLY readers.
 */
#ifndef MCS_WORKER_FILEIO_H
#define MCS_WORKER_FILEIO_H

#include <stddef.h>

#include "mcs_result.h"

/**
 * Read `path` into a new buffer of *len bytes plus a terminating NUL (so text parsers may rely
 * on it). On success *buf is the caller's (free()). Errors: MCS_ERR_NOT_FOUND, MCS_ERR_IO,
 * MCS_ERR_TOO_BIG (file over max_size bytes), MCS_ERR_OUT_OF_MEMORY; err (err_len bytes, may
 * be NULL) gets "path: reason". On failure *buf is NULL.
 */
mcs_result fileio_read_all(const char *path, size_t max_size, char **buf, size_t *len, char *err,
                           size_t err_len);

#endif
