/*
 * fileio: whole-file reads with a size cap (see fileio.h). The file is opened without blocking
 * and must be regular; its size is taken from it before anything is allocated, and a file that
 * shrinks while being read is a short read.
 */
#include "fileio.h"

#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>
#include <xxhash.h>

#define FILEIO_HASH_BLOCK ((size_t)1 << 20) /* bytes read per step of the content hash */

/* Open a regular file for reading: O_NONBLOCK so a FIFO's open returns at once, then fstat. */
static mcs_result fileio_open(const char *path, FILE **out, char *err, size_t err_len)
{
    *out = NULL;
    int fd = open(path, O_RDONLY | O_NONBLOCK | O_CLOEXEC);
    if (fd < 0) {
        mcs_result r = errno == ENOENT ? MCS_ERR_NOT_FOUND : MCS_ERR_IO;
        if (err)
            snprintf(err, err_len, "%s: cannot open: %s", path, strerror(errno));
        return r;
    }
    struct stat st;
    if (fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
        if (err)
            snprintf(err, err_len, "%s: not a regular file", path);
        close(fd);
        return MCS_ERR_IO;
    }
    FILE *f = fdopen(fd, "rb");
    if (!f) {
        if (err)
            snprintf(err, err_len, "%s: cannot open: %s", path, strerror(errno));
        close(fd);
        return MCS_ERR_IO;
    }
    *out = f;
    return MCS_OK;
}

mcs_result fileio_check_regular(const char *path, char *err, size_t err_len)
{
    FILE *f = NULL;
    mcs_result r = fileio_open(path, &f, err, err_len);
    if (f)
        fclose(f);
    return r;
}

mcs_result fileio_read_all(const char *path, size_t max_size, char **buf, size_t *len, char *err,
                           size_t err_len)
{
    *buf = NULL;
    *len = 0;
    FILE *f = NULL;
    mcs_result r = fileio_open(path, &f, err, err_len);
    if (r != MCS_OK)
        return r;
    r = MCS_ERR_IO;
    const char *why = NULL;
    long size = -1;
    if (fseek(f, 0, SEEK_END) == 0)
        size = ftell(f);
    if (size < 0 || fseek(f, 0, SEEK_SET) != 0) {
        why = strerror(errno);
        goto fail;
    }
    if ((unsigned long)size > max_size) {
        r = MCS_ERR_TOO_BIG;
        why = "file too large";
        goto fail;
    }
    *buf = malloc((size_t)size + 1);
    if (!*buf) {
        r = MCS_ERR_OUT_OF_MEMORY;
        why = "out of memory";
        goto fail;
    }
    if (fread(*buf, 1, (size_t)size, f) != (size_t)size) {
        why = "short read";
        goto fail;
    }
    (*buf)[size] = '\0';
    *len = (size_t)size;
    fclose(f);
    return MCS_OK;
fail:
    free(*buf);
    *buf = NULL;
    fclose(f);
    if (err)
        snprintf(err, err_len, "%s: %s", path, why);
    return r;
}

mcs_result fileio_hash(const char *path, uint64_t *hash, uint64_t *size, char *err, size_t err_len)
{
    FILE *f = NULL;
    mcs_result r = fileio_open(path, &f, err, err_len);
    if (r != MCS_OK)
        return r;
    XXH3_state_t *st = XXH3_createState();
    char *block = malloc(FILEIO_HASH_BLOCK);
    r = st && block && XXH3_64bits_reset(st) == XXH_OK ? MCS_OK : MCS_ERR_OUT_OF_MEMORY;
    uint64_t total = 0;
    while (r == MCS_OK) {
        size_t n = fread(block, 1, FILEIO_HASH_BLOCK, f);
        if (n > 0 && XXH3_64bits_update(st, block, n) != XXH_OK)
            r = MCS_ERR_INTERNAL;
        total += n;
        if (n < FILEIO_HASH_BLOCK)
            break;
    }
    if (r == MCS_OK && ferror(f))
        r = MCS_ERR_IO;
    if (r == MCS_OK) {
        *hash = XXH3_64bits_digest(st);
        *size = total;
    } else if (err) {
        snprintf(err, err_len, "%s: %s", path, r == MCS_ERR_IO ? "read error" : mcs_strerror(r));
    }
    free(block);
    XXH3_freeState(st);
    fclose(f);
    return r;
}
