/*
 * mcs_exr_internal: what the parts of mcs_exr share (private to lib/mcs_exr_*.c; the only
 * header besides those files that includes OpenEXR).
 *
 *   mcs_exr_core.c   streams, error mapping, the thread runner
 *   mcs_exr_image.c  struct mcs_exr_image: channels and attributes
 *   mcs_exr_write.c  writing (through mcs_outfile), compressions, RGB writing
 *   mcs_exr_read.c   reading, RGB reading
 *
 * All I/O goes through our own stream callbacks (pread/pwrite on a descriptor we own, or a
 * memory buffer), so the core's user_data is always our struct mcs_exr_stream: that is where
 * its error callback leaves the message, and where short reads are noted (a short read during
 * a failed open means a truncated file).
 */
#ifndef MCS_EXR_INTERNAL_H
#define MCS_EXR_INTERNAL_H

#include <stdbool.h>
#include <stdint.h>

#include <openexr.h>

#include "mcs_exr.h"

#define EXR_PART                0 /* we write, and read, the first part only */
#define EXR_ELEM_BYTES          4 /* in-memory element: float or uint32_t */
#define EXR_PARALLEL_MIN_CHUNKS 8 /* fewer chunks decode faster on one thread */

struct mcs_exr_stream {
    int fd;                /* descriptor (the reader's own, or the writer's mcs_outfile), or -1 */
    const uint8_t *mem;    /* memory source (borrowed) */
    uint64_t size;         /* bytes of the source (reading) */
    bool short_read;       /* a read asked for bytes past the end */
    exr_result_t code;     /* first error the core reported */
    char msg[MCS_ERR_LEN]; /* and its message */
};

/** Zero s, fd -1. */
void mcs_exr_stream_init(struct mcs_exr_stream *s);

/** A context initializer whose user_data is s and whose error handler records into s; the
 * caller adds its read or write callbacks. */
exr_context_initializer_t mcs_exr_stream_initializer(struct mcs_exr_stream *s);

/** A core failure rv as an mcs_result (read or write mapping), with the core's own message
 * when it gave one, formatted as "<what>: <why> (<code>)". */
mcs_result mcs_exr_core_fail(char *err, const struct mcs_exr_stream *s, exr_result_t rv,
                             bool reading, const char *what);

/** Non-empty and shorter than MCS_EXR_NAME_MAX. */
bool mcs_exr_valid_name(const char *name);

/** A header attribute the core owns (never copied into an image, never set from one). */
bool mcs_exr_reserved_attr(const char *name);

/** width · height of img. */
size_t mcs_exr_plane_elems(const struct mcs_exr_image *img);

/** In-memory type the core converts to and from: float for FLOAT and HALF, uint32 for UINT. */
uint16_t mcs_exr_memory_pixel(uint16_t file_type);

typedef exr_result_t (*mcs_exr_thread_fn)(void *arg, int32_t t, int32_t nt);

/** Run fn(arg, t, nt) on `threads` OpenMP threads (0: the default; one thread for fewer than
 * EXR_PARALLEL_MIN_CHUNKS chunks); any failure is returned. */
exr_result_t mcs_exr_run_threads(int32_t nchunks, uint32_t threads, mcs_exr_thread_fn fn,
                                 void *arg);

#endif
