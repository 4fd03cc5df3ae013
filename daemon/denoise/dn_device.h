/*
 * dn_device: the OpenCL device of the denoise engine: PoCL's cache directory, platform and
 * device selection, context and queue, building a program with the build log on failure, and
 * the mapping of every cl* status to an mcs_result (DN_CHECK). It knows nothing of the
 * engine's kernels (dn_kernels.h builds and launches them on a device).
 *
 * One struct dn_device per engine. It is filled once at start-up (dn_device_open) and then
 * only used: nothing here is created per request (STYLE.md 15). The context's notify
 * callback marks the device dead; later calls fail fast on it.
 * Thread-safety: one struct dn_device is used by one thread at a time.
 */
#ifndef DN_DEVICE_H
#define DN_DEVICE_H

#define CL_TARGET_OPENCL_VERSION 120
#include <CL/cl.h>

#include <stdatomic.h>
#include <stddef.h>

#include "mcs_log.h"
#include "mcs_result.h"

#define DN_DEVICE_NAME_MAX 256  /* bytes kept of platform/device/driver names */
#define DN_DEVICE_ANY      (-1) /* platform or device index: the first usable one */

struct dn_device {
    cl_platform_id platform;
    cl_device_id device;
    cl_context context;
    cl_command_queue queue; /* in-order, profiling enabled */
    atomic_int dead;        /* set by the notify callback: the device is unusable */
    int platform_index, device_index;
    char platform_name[DN_DEVICE_NAME_MAX];
    char device_name[DN_DEVICE_NAME_MAX];
    char driver_version[DN_DEVICE_NAME_MAX];
    double open_ms; /* platform query + context + queue */
};

/**
 * Point PoCL's kernel cache at a writable directory when POCL_CACHE_DIR is unset: PoCL 3.1
 * reports no device at all when it cannot create its cache (ECOSYSTEM.md §4, §7.5). Tries
 * $XDG_CACHE_HOME/mcstat/pocl, $HOME/.cache/mcstat/pocl, then /tmp/mcstat-pocl-$UID, creating
 * them. Must run before the first cl* call of the process (single-threaded start-up: it calls
 * setenv). Leaves an existing POCL_CACHE_DIR alone. Returns MCS_OK even when no candidate
 * works (PoCL then reports no device and auto falls back); the chosen path is logged at debug.
 */
mcs_result dn_device_prepare_cache(void);

/**
 * Select platform and device (DN_DEVICE_ANY: the first platform that has an available device
 * with a compiler, and its first such device), create context and queue. On failure nothing
 * stays allocated; MCS_ERR_CL_PLATFORM when no such platform/device exists (err says what was
 * seen), other MCS_ERR_CL_* from the runtime. On success dn_device_close is mandatory.
 */
mcs_result dn_device_open(struct dn_device *dev, int platform_index, int device_index,
                          char err[MCS_ERR_LEN]);

/** Release the queue and the context and zero *dev. Safe twice. */
void dn_device_close(struct dn_device *dev);

/**
 * Build a program for the device from `count` source strings with `options` into *out (the
 * caller releases it). On a build failure the build log is printed (error level), *out is
 * NULL and MCS_ERR_CL_BUILD returned.
 */
mcs_result dn_device_build(struct dn_device *dev, unsigned count, const char **text,
                           const size_t *length, const char *options, cl_program *out,
                           char err[MCS_ERR_LEN]);

/** Symbolic name of an OpenCL status ("CL_OUT_OF_RESOURCES"); "CL_UNKNOWN_ERROR" otherwise. */
const char *dn_device_errname(cl_int status);

/** The mcs_result class of an OpenCL status (memory, build, platform, else runtime). */
mcs_result dn_device_result(cl_int status);

/** Log "<what> failed: <CL name> (<status>) at file:line" and return dn_device_result. */
mcs_result dn_device_fail(cl_int status, const char *what, const char *file, int line);

/**
 * DN_CHECK(call): evaluate a cl* call; on failure set `rc` (an mcs_result in scope) to its
 * mapped code, log the CL error name, and `goto fail` (the function's one cleanup label).
 */
#define DN_CHECK(call)                                                                             \
    do {                                                                                           \
        cl_int dn_check_status_ = (call);                                                          \
        if (dn_check_status_ != CL_SUCCESS) {                                                      \
            rc = dn_device_fail(dn_check_status_, #call, __FILE__, __LINE__);                      \
            goto fail;                                                                             \
        }                                                                                          \
    } while (0)

/** Like DN_CHECK for calls that return an object and report through an errcode_ret. */
#define DN_CHECK_ERR(status, what)                                                                 \
    do {                                                                                           \
        if ((status) != CL_SUCCESS) {                                                              \
            rc = dn_device_fail((status), (what), __FILE__, __LINE__);                             \
            goto fail;                                                                             \
        }                                                                                          \
    } while (0)

/** Format a message into a caller's err[MCS_ERR_LEN] (NULL: dropped), truncating. */
void dn_device_errf(char *err, const char *fmt, ...) MCS_PRINTF(2, 3);

/** Milliseconds of a monotonic clock (for the timings the engine reports). */
double dn_device_now_ms(void);

/** CPU milliseconds of the whole process, every thread (PoCL's workers included). */
double dn_device_cpu_ms(void);

#endif
