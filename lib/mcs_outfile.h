/*
 * mcs_outfile: output files that appear whole or not at all, safe against planted links.
 *
 * Every file mcstat writes (statistics and result EXRs, daemon checkpoints) goes through here:
 *   1. mcs_outfile_precheck before any expensive work: the output's directory exists and is
 *      writable, and the output is not one of the inputs (same st_dev and st_ino);
 *   2. mcs_outfile_open creates a fresh temporary file with an unpredictable name in the
 *      output's directory (O_CREAT|O_EXCL|O_NOFOLLOW: an existing file or symlink at that name
 *      is never opened or followed, a new name is drawn instead);
 *   3. the caller writes through f->fd;
 *   4. mcs_outfile_commit fsyncs the file, renames it over the output (atomic within one file
 *      system: readers see the old file or the new one, never a mix) and fsyncs the directory;
 *      mcs_outfile_abort removes the temporary file instead.
 * Two writers to one output each write their own temporary file; the last rename wins and the
 * output is always one writer's complete file.
 *
 * Errors: MCS_ERR_IO or MCS_ERR_INVALID_ARGUMENT with a one-line reason naming the path in the
 * caller's err[MCS_ERR_LEN] (may be NULL). Thread-safety: distinct structs may be used
 * concurrently.
 */
#ifndef MCS_OUTFILE_H
#define MCS_OUTFILE_H

#include <stdbool.h>
#include <stddef.h>

#include "mcs_result.h"

#define MCS_OUTFILE_PATH_MAX 4096 /* bytes of an output path, NUL included (Linux PATH_MAX) */
#define MCS_OUTFILE_MODE     0644 /* mode of created files, before the umask */

/** A file being written. fd is -1 when nothing is open. */
struct mcs_outfile {
    int fd;                              /* temporary file, open for writing; -1 when closed */
    bool pending;                        /* tmp_path exists and is ours to commit or unlink */
    char tmp_path[MCS_OUTFILE_PATH_MAX]; /* "<path>.<random>.tmp" in the output's directory */
    char path[MCS_OUTFILE_PATH_MAX];     /* the output */
};

/**
 * Check before any work: out_path's directory exists and is writable, out_path is not a
 * directory, and out_path is not the same file (st_dev, st_ino) as any of inputs[0..ninputs)
 * (NULL entries are skipped; inputs may be NULL when ninputs is 0). MCS_ERR_IO (missing or
 * unwritable directory) or MCS_ERR_INVALID_ARGUMENT (empty or too long path, output is a
 * directory or an input), with a message in err naming the path.
 */
mcs_result mcs_outfile_precheck(const char *out_path, const char *const *inputs, size_t ninputs,
                                char err[MCS_ERR_LEN]);

/**
 * Create a unique temporary file in out_path's directory (O_CREAT|O_EXCL|O_NOFOLLOW, mode
 * MCS_OUTFILE_MODE modulo the umask) and fill *f. On failure f->fd is -1 and nothing exists.
 * On success exactly one of mcs_outfile_commit or mcs_outfile_abort must follow (abort is also
 * safe after commit).
 */
mcs_result mcs_outfile_open(struct mcs_outfile *f, const char *out_path, char err[MCS_ERR_LEN]);

/**
 * fsync the file, close it, rename it over f->path, fsync the directory. On failure the
 * temporary file is removed and an existing output is left as it was (unless only the
 * directory fsync failed: the rename has then happened). Either way f is closed afterwards.
 */
mcs_result mcs_outfile_commit(struct mcs_outfile *f, char err[MCS_ERR_LEN]);

/** Close and unlink the temporary file; a no-op after commit, on a failed open and twice. */
void mcs_outfile_abort(struct mcs_outfile *f);

/** Write len bytes of data (borrowed) to path atomically: open, write all, commit. */
mcs_result mcs_outfile_write_all(const char *path, const void *data, size_t len,
                                 char err[MCS_ERR_LEN]);

#endif
