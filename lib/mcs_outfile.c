/*
 * mcs_outfile: unique temporary file, fsync, rename, fsync of the directory (mcs_outfile.h).
 *
 * The temporary name carries 64 random bits (getrandom, else time, pid and a counter), so no
 * other process can plant anything at it in advance; O_EXCL|O_NOFOLLOW makes the open fail
 * rather than reuse or follow whatever sits at a name that was guessed anyway, and a new name
 * is drawn (up to OUTFILE_TRIES times).
 */
#include "mcs_outfile.h"

#include <errno.h>
#include <fcntl.h>
#include <stdatomic.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>
#include <sys/random.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#define OUTFILE_TRIES      64                    /* fresh names drawn before giving up on EEXIST */
#define OUTFILE_TMP_SUFFIX ".tmp"                /* after the random part: "<path>.<16 hex>.tmp" */
#define OUTFILE_HEX_DIGITS 16                    /* 64 random bits */
#define OUTFILE_MIX        0x9e3779b97f4a7c15ull /* golden-ratio odd constant: fallback mixing */

/* The directory part of path ("." when it has none, "/" for a top-level file). */
static mcs_result split_dir(const char *path, char dir[MCS_OUTFILE_PATH_MAX], char *err)
{
    if (!path || !path[0])
        return mcs_fail(err, MCS_ERR_INVALID_ARGUMENT, "empty output path");
    const size_t len = strnlen(path, MCS_OUTFILE_PATH_MAX);
    if (len >= MCS_OUTFILE_PATH_MAX)
        return mcs_fail(err, MCS_ERR_INVALID_ARGUMENT, "output path too long (%zu bytes max)",
                        (size_t)MCS_OUTFILE_PATH_MAX - 1);
    const char *slash = strrchr(path, '/');
    if (slash && slash[1] == '\0')
        return mcs_fail(err, MCS_ERR_INVALID_ARGUMENT, "%s: output is a directory", path);
    if (!slash) {
        snprintf(dir, MCS_OUTFILE_PATH_MAX, ".");
        return MCS_OK;
    }
    const size_t n = slash == path ? 1 : (size_t)(slash - path);
    memcpy(dir, path, n);
    dir[n] = '\0';
    return MCS_OK;
}

static bool same_file(const struct stat *a, const struct stat *b)
{
    return a->st_dev == b->st_dev && a->st_ino == b->st_ino;
}

mcs_result mcs_outfile_precheck(const char *out_path, const char *const *inputs, size_t ninputs,
                                char err[MCS_ERR_LEN])
{
    char dir[MCS_OUTFILE_PATH_MAX];
    mcs_result r = split_dir(out_path, dir, err);
    if (r != MCS_OK)
        return r;
    struct stat ds, os;
    if (stat(dir, &ds) != 0 || !S_ISDIR(ds.st_mode))
        return mcs_fail(err, MCS_ERR_IO, "%s: output directory %s does not exist", out_path, dir);
    if (access(dir, W_OK | X_OK) != 0)
        return mcs_fail(err, MCS_ERR_IO, "%s: output directory %s is not writable: %s", out_path,
                        dir, strerror(errno));
    if (stat(out_path, &os) != 0)
        return MCS_OK; /* a new file cannot be an input */
    if (S_ISDIR(os.st_mode))
        return mcs_fail(err, MCS_ERR_INVALID_ARGUMENT, "%s: output is a directory", out_path);
    for (size_t i = 0; inputs && i < ninputs; i++) {
        struct stat is;
        if (inputs[i] && stat(inputs[i], &is) == 0 && same_file(&is, &os))
            return mcs_fail(err, MCS_ERR_INVALID_ARGUMENT,
                            "%s: output is the same file as input %s", out_path, inputs[i]);
    }
    return MCS_OK;
}

/* 64 unpredictable bits; without getrandom, a mix of time, pid and a process-wide counter. */
static uint64_t random_bits(void)
{
    static atomic_uint_fast64_t counter;
    uint64_t v = 0;
    if (getrandom(&v, sizeof v, GRND_NONBLOCK) == (ssize_t)sizeof v)
        return v;
    struct timespec ts;
    clock_gettime(CLOCK_REALTIME, &ts);
    v = (uint64_t)ts.tv_nsec ^ ((uint64_t)ts.tv_sec << 30) ^ ((uint64_t)getpid() << 16);
    return (v + atomic_fetch_add(&counter, 1)) * OUTFILE_MIX;
}

mcs_result mcs_outfile_open(struct mcs_outfile *f, const char *out_path, char err[MCS_ERR_LEN])
{
    if (!f)
        return mcs_fail(err, MCS_ERR_MISSING_CONTEXT, "no output file");
    memset(f, 0, sizeof *f);
    f->fd = -1;
    char dir[MCS_OUTFILE_PATH_MAX];
    mcs_result r = split_dir(out_path, dir, err);
    if (r != MCS_OK)
        return r;
    snprintf(f->path, sizeof f->path, "%s", out_path);
    int e = EEXIST;
    for (int t = 0; t < OUTFILE_TRIES && f->fd < 0 && e == EEXIST; t++) {
        const int n =
            snprintf(f->tmp_path, sizeof f->tmp_path, "%s.%0*llx%s", out_path, OUTFILE_HEX_DIGITS,
                     (unsigned long long)random_bits(), OUTFILE_TMP_SUFFIX);
        if (n < 0 || (size_t)n >= sizeof f->tmp_path)
            return mcs_fail(err, MCS_ERR_INVALID_ARGUMENT, "%s: path too long", out_path);
        f->fd = open(f->tmp_path, O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC,
                     MCS_OUTFILE_MODE);
        e = f->fd < 0 ? errno : 0;
    }
    if (f->fd < 0)
        return mcs_fail(err, MCS_ERR_IO, "%s: cannot create a temporary file: %s", out_path,
                        strerror(e));
    f->pending = true;
    return MCS_OK;
}

/* fsync the directory holding path, so that the rename itself survives a crash. */
static mcs_result sync_dir(const char *path, char *err)
{
    char dir[MCS_OUTFILE_PATH_MAX];
    mcs_result r = split_dir(path, dir, err);
    if (r != MCS_OK)
        return r;
    const int fd = open(dir, O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    if (fd < 0)
        return mcs_fail(err, MCS_ERR_IO, "%s: open directory %s: %s", path, dir, strerror(errno));
    /* EINVAL: a file system that cannot sync directories; there is nothing more to do. */
    const int rc = fsync(fd) == 0 || errno == EINVAL ? 0 : errno;
    close(fd);
    return rc ? mcs_fail(err, MCS_ERR_IO, "%s: fsync directory %s: %s", path, dir, strerror(rc))
              : MCS_OK;
}

mcs_result mcs_outfile_commit(struct mcs_outfile *f, char err[MCS_ERR_LEN])
{
    if (!f || !f->pending || f->fd < 0)
        return mcs_fail(err, MCS_ERR_MISSING_CONTEXT, "no open output file");
    mcs_result r = MCS_OK;
    if (fsync(f->fd) != 0)
        r = mcs_fail(err, MCS_ERR_IO, "%s: fsync: %s", f->tmp_path, strerror(errno));
    if (close(f->fd) != 0 && r == MCS_OK)
        r = mcs_fail(err, MCS_ERR_IO, "%s: close: %s", f->tmp_path, strerror(errno));
    f->fd = -1;
    if (r == MCS_OK && rename(f->tmp_path, f->path) != 0)
        r = mcs_fail(err, MCS_ERR_IO, "%s: rename: %s", f->path, strerror(errno));
    if (r != MCS_OK) {
        mcs_outfile_abort(f);
        return r;
    }
    f->pending = false;
    return sync_dir(f->path, err);
}

void mcs_outfile_abort(struct mcs_outfile *f)
{
    if (!f)
        return;
    if (f->fd >= 0)
        close(f->fd);
    f->fd = -1;
    if (f->pending)
        unlink(f->tmp_path);
    f->pending = false;
}

mcs_result mcs_outfile_write_all(const char *path, const void *data, size_t len,
                                 char err[MCS_ERR_LEN])
{
    if (!data && len)
        return mcs_fail(err, MCS_ERR_MISSING_CONTEXT, "%s: no data", path ? path : "?");
    struct mcs_outfile f;
    mcs_result r = mcs_outfile_open(&f, path, err);
    if (r != MCS_OK)
        return r;
    size_t done = 0;
    while (done < len) {
        const ssize_t k = write(f.fd, (const char *)data + done, len - done);
        if (k < 0 && errno == EINTR)
            continue;
        if (k <= 0) {
            r = mcs_fail(err, MCS_ERR_IO, "%s: write: %s", f.tmp_path,
                         k < 0 ? strerror(errno) : "no progress");
            mcs_outfile_abort(&f);
            return r;
        }
        done += (size_t)k;
    }
    return mcs_outfile_commit(&f, err);
}
