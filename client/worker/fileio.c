/*
 * fileio: whole-file reads with a size cap (see fileio.h). The size is taken from the file
 * before anything is allocated, and a file that shrinks while being read is a short read.
 */
#include "fileio.h"

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

mcs_result fileio_read_all(const char *path, size_t max_size, char **buf, size_t *len, char *err,
                           size_t err_len)
{
    *buf = NULL;
    *len = 0;
    FILE *f = fopen(path, "rb");
    if (!f) {
        mcs_result r = errno == ENOENT ? MCS_ERR_NOT_FOUND : MCS_ERR_IO;
        if (err)
            snprintf(err, err_len, "%s: cannot open: %s", path, strerror(errno));
        return r;
    }
    mcs_result r = MCS_ERR_IO;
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
