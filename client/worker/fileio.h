/*
 * fileio: whole-file reads with a size cap, shared by the scene text, PLY and texture readers,
 * and the streaming content hash of a scene's files.
 *
 * Only regular files are read: a named pipe, a device or a directory is refused when it is
 * opened (O_NONBLOCK, then fstat), so a scene can not make the loader wait forever on a FIFO.
 */
#ifndef MCS_WORKER_FILEIO_H
#define MCS_WORKER_FILEIO_H

#include <stddef.h>
#include <stdint.h>

#include "mcs_result.h"

/**
 * Read `path` into a new buffer of *len bytes plus a terminating NUL (so text parsers may rely
 * on it). On success *buf is the caller's (free()). Errors: MCS_ERR_NOT_FOUND, MCS_ERR_IO
 * (also: not a regular file), MCS_ERR_TOO_BIG (file over max_size bytes),
 * MCS_ERR_OUT_OF_MEMORY; err (err_len bytes, may be NULL) gets "path: reason". On failure
 * *buf is NULL.
 */
mcs_result fileio_read_all(const char *path, size_t max_size, char **buf, size_t *len, char *err,
                           size_t err_len);

/**
 * Check that `path` opens as a regular file (without reading it). Errors and err as
 * fileio_read_all.
 */
mcs_result fileio_check_regular(const char *path, char *err, size_t err_len);

/**
 * XXH3-64 of the content of `path` (a regular file), read in blocks; *size gets its length in
 * bytes. Errors and err as fileio_read_all.
 */
mcs_result fileio_hash(const char *path, uint64_t *hash, uint64_t *size, char *err,
                       size_t err_len);

#endif
