/*
 * cl_runtime: the OpenCL side of the denoise engine: cache directory, platform and device
 * selection, context and queue, program build with the build log on failure, and the mapping
 * of every cl* status to an mcs_result (CL_CHECK).
 *
 * One struct mcs_cl per engine. It is filled once at start-up (cl_runtime_open, then
 * cl_kernels_build) and then only used: nothing here is created per request (STYLE.md 15).
 * The context's notify callback marks the device dead; later calls fail fast on it.
 * Thread-safety: one struct mcs_cl is used by one thread at a time.
 */
#ifndef CL_RUNTIME_H
#define CL_RUNTIME_H

#define CL_TARGET_OPENCL_VERSION 120
#include <CL/cl.h>

#include <stdatomic.h>
#include <stddef.h>

#include "cl_kernels.h"
#include "mcs_log.h"
#include "mcs_result.h"

#define CL_RUNTIME_NAME_MAX         256        /* bytes kept of platform/device/driver names */
#define CL_RUNTIME_ANY              (-1)       /* platform or device index: the first usable one */
#define CL_RUNTIME_HASH_MAX         80         /* bytes of a source-hash string, NUL included */
#define CL_RUNTIME_MAX_SOURCES      16         /* kernel files in one program */
#define CL_RUNTIME_MAX_SOURCE_BYTES (1u << 20) /* cap on one --kernel-dir file */

struct mcs_cl {
    cl_platform_id platform;
    cl_device_id device;
    cl_context context;
    cl_command_queue queue; /* in-order, profiling enabled */
    cl_program program;     /* every kernel of the engine, built once */
    struct cl_kernels k;    /* the kernels of `program` (cl_kernels.c's table) */
    atomic_int dead;        /* set by the notify callback: the device is unusable */
    int platform_index, device_index;
    char platform_name[CL_RUNTIME_NAME_MAX];
    char device_name[CL_RUNTIME_NAME_MAX];
    char driver_version[CL_RUNTIME_NAME_MAX];
    char source_hash[CL_RUNTIME_HASH_MAX]; /* "sha256:<hex>" embedded, "fnv1a64:<hex>" dir */
    double open_ms;                        /* platform query + context + queue */
    double build_ms;                       /* clBuildProgram, kernels and warm-up launches */
    double warm_ms;                        /* of which the warm-up (PoCL compiles per kernel) */
};

/** The program source: the kernel files in program order (embedded or --kernel-dir). */
struct cl_runtime_sources {
    unsigned count;
    const char *name[CL_RUNTIME_MAX_SOURCES];
    const char *text[CL_RUNTIME_MAX_SOURCES]; /* borrowed (embedded) or owned (dir) */
    size_t length[CL_RUNTIME_MAX_SOURCES];
    char *owned[CL_RUNTIME_MAX_SOURCES]; /* freed by cl_runtime_sources_fini */
    char hash[CL_RUNTIME_HASH_MAX];
};

/**
 * Point PoCL's kernel cache at a writable directory when POCL_CACHE_DIR is unset: PoCL 3.1
 * reports no device at all when it cannot create its cache (ECOSYSTEM.md §4, §7.5). Tries
 * $XDG_CACHE_HOME/mcstat/pocl, $HOME/.cache/mcstat/pocl, then /tmp/mcstat-pocl-$UID, creating
 * them. Must run before the first cl* call of the process (single-threaded start-up: it calls
 * setenv). Leaves an existing POCL_CACHE_DIR alone. Returns MCS_OK even when no candidate
 * works (PoCL then reports no device and auto falls back); the chosen path is logged at debug.
 */
mcs_result cl_runtime_prepare_cache(void);

/**
 * Select platform and device (CL_RUNTIME_ANY: the first platform that has an available device
 * with a compiler, and its first such device), create context and queue. On failure nothing
 * stays allocated; MCS_ERR_CL_PLATFORM when no such platform/device exists (err says what was
 * seen), other MCS_ERR_CL_* from the runtime. On success cl_runtime_close is mandatory.
 */
mcs_result cl_runtime_open(struct mcs_cl *cl, int platform_index, int device_index,
                           char err[MCS_ERR_LEN]);

/** Release everything in *cl (kernels, program, queue, context) and zero it. Safe twice. */
void cl_runtime_close(struct mcs_cl *cl);

/**
 * The kernel files: the embedded ones (kernel_dir NULL or "") or files of the same names read
 * from kernel_dir (each at most CL_RUNTIME_MAX_SOURCE_BYTES). MCS_ERR_NOT_FOUND / MCS_ERR_IO /
 * MCS_ERR_TOO_BIG with the path in err. On success cl_runtime_sources_fini is mandatory.
 */
mcs_result cl_runtime_sources_load(struct cl_runtime_sources *s, const char *kernel_dir,
                                   char err[MCS_ERR_LEN]);
void cl_runtime_sources_fini(struct cl_runtime_sources *s);

/**
 * Build cl->program from `count` source strings with `options`. On a build failure the build
 * log is printed (error level) and MCS_ERR_CL_BUILD returned. Sets cl->build_ms (the build
 * alone; cl_kernels_build adds kernel creation).
 */
mcs_result cl_runtime_build(struct mcs_cl *cl, unsigned count, const char **text,
                            const size_t *length, const char *options, char err[MCS_ERR_LEN]);

/** Symbolic name of an OpenCL status ("CL_OUT_OF_RESOURCES"); "CL_UNKNOWN_ERROR" otherwise. */
const char *cl_runtime_errname(cl_int status);

/** The mcs_result class of an OpenCL status (memory, build, platform, else runtime). */
mcs_result cl_runtime_result(cl_int status);

/** Log "<what> failed: <CL name> (<status>) at file:line" and return cl_runtime_result. */
mcs_result cl_runtime_fail(cl_int status, const char *what, const char *file, int line);

/**
 * CL_CHECK(call): evaluate a cl* call; on failure set `rc` (an mcs_result in scope) to its
 * mapped code, log the CL error name, and `goto fail` (the function's one cleanup label).
 */
#define CL_CHECK(call)                                                                             \
    do {                                                                                           \
        cl_int cl_check_status_ = (call);                                                          \
        if (cl_check_status_ != CL_SUCCESS) {                                                      \
            rc = cl_runtime_fail(cl_check_status_, #call, __FILE__, __LINE__);                     \
            goto fail;                                                                             \
        }                                                                                          \
    } while (0)

/** Like CL_CHECK for calls that return an object and report through an errcode_ret. */
#define CL_CHECK_ERR(status, what)                                                                 \
    do {                                                                                           \
        if ((status) != CL_SUCCESS) {                                                              \
            rc = cl_runtime_fail((status), (what), __FILE__, __LINE__);                            \
            goto fail;                                                                             \
        }                                                                                          \
    } while (0)

/** Format a message into a caller's err[MCS_ERR_LEN] (NULL: dropped), truncating. */
void cl_runtime_errf(char *err, const char *fmt, ...) MCS_PRINTF(2, 3);

/** Milliseconds of a monotonic clock (for the timings the engine reports). */
double cl_runtime_now_ms(void);

/** CPU milliseconds of the whole process, every thread (PoCL's workers included). */
double cl_runtime_cpu_ms(void);

#endif
