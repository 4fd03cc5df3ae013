/*
 * dn_device: OpenCL platform, device, context, queue and program build for the denoise engine.
 *
 * Divisions: error names and mapping; PoCL cache directory; platform/device selection;
 * program build. See dn_device.h for contracts.
 */
#include "dn_device.h"

#include <errno.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include "mcs_log.h"

#define PATH_BYTES          4096       /* bytes of a path we build */
#define BUILD_LOG_MAX_BYTES (1u << 20) /* cap on a build log we print */
#define CACHE_DIR_MODE      0700       /* private: the cache holds compiled code */
#define MAX_PLATFORMS       16
#define MAX_DEVICES         64
#define MS_PER_S            1e3
#define NS_PER_MS           1e6

/* Error names and mapping */

/* X(name, value): the OpenCL 1.2 status codes plus the ICD loader's "no platform". */
#define DN_STATUS_LIST(X)                                                                          \
    X(CL_SUCCESS, 0)                                                                               \
    X(CL_DEVICE_NOT_FOUND, -1)                                                                     \
    X(CL_DEVICE_NOT_AVAILABLE, -2)                                                                 \
    X(CL_COMPILER_NOT_AVAILABLE, -3)                                                               \
    X(CL_MEM_OBJECT_ALLOCATION_FAILURE, -4)                                                        \
    X(CL_OUT_OF_RESOURCES, -5)                                                                     \
    X(CL_OUT_OF_HOST_MEMORY, -6)                                                                   \
    X(CL_PROFILING_INFO_NOT_AVAILABLE, -7)                                                         \
    X(CL_MEM_COPY_OVERLAP, -8)                                                                     \
    X(CL_IMAGE_FORMAT_MISMATCH, -9)                                                                \
    X(CL_IMAGE_FORMAT_NOT_SUPPORTED, -10)                                                          \
    X(CL_BUILD_PROGRAM_FAILURE, -11)                                                               \
    X(CL_MAP_FAILURE, -12)                                                                         \
    X(CL_MISALIGNED_SUB_BUFFER_OFFSET, -13)                                                        \
    X(CL_EXEC_STATUS_ERROR_FOR_EVENTS_IN_WAIT_LIST, -14)                                           \
    X(CL_COMPILE_PROGRAM_FAILURE, -15)                                                             \
    X(CL_LINKER_NOT_AVAILABLE, -16)                                                                \
    X(CL_LINK_PROGRAM_FAILURE, -17)                                                                \
    X(CL_DEVICE_PARTITION_FAILED, -18)                                                             \
    X(CL_KERNEL_ARG_INFO_NOT_AVAILABLE, -19)                                                       \
    X(CL_INVALID_VALUE, -30)                                                                       \
    X(CL_INVALID_DEVICE_TYPE, -31)                                                                 \
    X(CL_INVALID_PLATFORM, -32)                                                                    \
    X(CL_INVALID_DEVICE, -33)                                                                      \
    X(CL_INVALID_CONTEXT, -34)                                                                     \
    X(CL_INVALID_QUEUE_PROPERTIES, -35)                                                            \
    X(CL_INVALID_COMMAND_QUEUE, -36)                                                               \
    X(CL_INVALID_HOST_PTR, -37)                                                                    \
    X(CL_INVALID_MEM_OBJECT, -38)                                                                  \
    X(CL_INVALID_IMAGE_FORMAT_DESCRIPTOR, -39)                                                     \
    X(CL_INVALID_IMAGE_SIZE, -40)                                                                  \
    X(CL_INVALID_SAMPLER, -41)                                                                     \
    X(CL_INVALID_BINARY, -42)                                                                      \
    X(CL_INVALID_BUILD_OPTIONS, -43)                                                               \
    X(CL_INVALID_PROGRAM, -44)                                                                     \
    X(CL_INVALID_PROGRAM_EXECUTABLE, -45)                                                          \
    X(CL_INVALID_KERNEL_NAME, -46)                                                                 \
    X(CL_INVALID_KERNEL_DEFINITION, -47)                                                           \
    X(CL_INVALID_KERNEL, -48)                                                                      \
    X(CL_INVALID_ARG_INDEX, -49)                                                                   \
    X(CL_INVALID_ARG_VALUE, -50)                                                                   \
    X(CL_INVALID_ARG_SIZE, -51)                                                                    \
    X(CL_INVALID_KERNEL_ARGS, -52)                                                                 \
    X(CL_INVALID_WORK_DIMENSION, -53)                                                              \
    X(CL_INVALID_WORK_GROUP_SIZE, -54)                                                             \
    X(CL_INVALID_WORK_ITEM_SIZE, -55)                                                              \
    X(CL_INVALID_GLOBAL_OFFSET, -56)                                                               \
    X(CL_INVALID_EVENT_WAIT_LIST, -57)                                                             \
    X(CL_INVALID_EVENT, -58)                                                                       \
    X(CL_INVALID_OPERATION, -59)                                                                   \
    X(CL_INVALID_GL_OBJECT, -60)                                                                   \
    X(CL_INVALID_BUFFER_SIZE, -61)                                                                 \
    X(CL_INVALID_MIP_LEVEL, -62)                                                                   \
    X(CL_INVALID_GLOBAL_WORK_SIZE, -63)                                                            \
    X(CL_INVALID_PROPERTY, -64)                                                                    \
    X(CL_INVALID_IMAGE_DESCRIPTOR, -65)                                                            \
    X(CL_INVALID_COMPILER_OPTIONS, -66)                                                            \
    X(CL_INVALID_LINKER_OPTIONS, -67)                                                              \
    X(CL_INVALID_DEVICE_PARTITION_COUNT, -68)                                                      \
    X(CL_PLATFORM_NOT_FOUND_KHR, -1001)

#define DN_STATUS_NO_PLATFORM (-1001) /* cl_khr_icd: the loader found no platform */

const char *dn_device_errname(cl_int status)
{
    switch (status) {
#define DN_STATUS_CASE(name, value)                                                                \
    case value:                                                                                    \
        return #name;
        DN_STATUS_LIST(DN_STATUS_CASE)
#undef DN_STATUS_CASE
    default:
        return "CL_UNKNOWN_ERROR";
    }
}

mcs_result dn_device_result(cl_int status)
{
    switch (status) {
    case CL_SUCCESS:
        return MCS_OK;
    case CL_MEM_OBJECT_ALLOCATION_FAILURE:
    case CL_OUT_OF_RESOURCES:
    case CL_OUT_OF_HOST_MEMORY:
    case CL_INVALID_BUFFER_SIZE:
        return MCS_ERR_CL_MEMORY;
    case CL_BUILD_PROGRAM_FAILURE:
    case CL_COMPILE_PROGRAM_FAILURE:
    case CL_LINK_PROGRAM_FAILURE:
    case CL_INVALID_BUILD_OPTIONS:
    case CL_INVALID_COMPILER_OPTIONS:
    case CL_COMPILER_NOT_AVAILABLE:
    case CL_INVALID_KERNEL_NAME:
        return MCS_ERR_CL_BUILD;
    case CL_DEVICE_NOT_FOUND:
    case CL_DEVICE_NOT_AVAILABLE:
    case DN_STATUS_NO_PLATFORM:
        return MCS_ERR_CL_PLATFORM;
    default:
        return MCS_ERR_CL_RUNTIME;
    }
}

mcs_result dn_device_fail(cl_int status, const char *what, const char *file, int line)
{
    mcs_log_error("OpenCL: %s failed: %s (%d) at %s:%d", what, dn_device_errname(status),
                  (int)status, file, line);
    return dn_device_result(status);
}

void dn_device_errf(char *err, const char *fmt, ...)
{
    if (!err)
        return;
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(err, MCS_ERR_LEN, fmt, ap);
    va_end(ap);
}

double dn_device_now_ms(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec * MS_PER_S + (double)ts.tv_nsec / NS_PER_MS;
}

double dn_device_cpu_ms(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return (double)ts.tv_sec * MS_PER_S + (double)ts.tv_nsec / NS_PER_MS;
}

/* PoCL cache directory */

/* mkdir -p with CACHE_DIR_MODE; true when path is then a directory we may write. */
static int make_dirs(const char *path)
{
    char buf[PATH_BYTES];
    int w = snprintf(buf, sizeof buf, "%s", path);
    if (w < 0 || (size_t)w >= sizeof buf)
        return 0;
    for (char *p = buf + 1; *p; p++) {
        if (*p != '/')
            continue;
        *p = '\0';
        if (mkdir(buf, CACHE_DIR_MODE) != 0 && errno != EEXIST)
            return 0;
        *p = '/';
    }
    if (mkdir(buf, CACHE_DIR_MODE) != 0 && errno != EEXIST)
        return 0;
    return access(buf, W_OK | X_OK) == 0;
}

/* A shared /tmp path must be ours: another user could have planted it (or a link to it). */
static int owned_by_us(const char *path)
{
    struct stat sb;
    return lstat(path, &sb) == 0 && S_ISDIR(sb.st_mode) && sb.st_uid == getuid();
}

mcs_result dn_device_prepare_cache(void)
{
    const char *set = getenv("POCL_CACHE_DIR");
    if (set && *set)
        return MCS_OK;
    char path[PATH_BYTES];
    const char *xdg = getenv("XDG_CACHE_HOME");
    const char *home = getenv("HOME");
    int w;
    if (xdg && *xdg) {
        w = snprintf(path, sizeof path, "%s/mcstat/pocl", xdg);
        if (w > 0 && (size_t)w < sizeof path && make_dirs(path))
            goto found;
    }
    if (home && *home) {
        w = snprintf(path, sizeof path, "%s/.cache/mcstat/pocl", home);
        if (w > 0 && (size_t)w < sizeof path && make_dirs(path))
            goto found;
    }
    w = snprintf(path, sizeof path, "/tmp/mcstat-pocl-%u", (unsigned)getuid());
    if (w > 0 && (size_t)w < sizeof path && make_dirs(path) && owned_by_us(path))
        goto found;
    mcs_log_warn("no writable directory for the PoCL kernel cache; PoCL may report no device");
    return MCS_OK;
found:
    if (setenv("POCL_CACHE_DIR", path, 0) != 0)
        mcs_log_warn("cannot set POCL_CACHE_DIR=%s: %s", path, strerror(errno));
    else
        mcs_log_debug("POCL_CACHE_DIR=%s", path);
    return MCS_OK;
}

/* Platform and device selection */

static void CL_CALLBACK notify_dead(const char *errinfo, const void *private_info, size_t cb,
                                    void *user)
{
    (void)private_info;
    (void)cb;
    struct dn_device *dev = user;
    atomic_store(&dev->dead, 1);
    mcs_log_error("OpenCL device reported: %s", errinfo ? errinfo : "(no detail)");
}

static int device_usable(cl_device_id d)
{
    cl_bool available = CL_FALSE, compiler = CL_FALSE;
    if (clGetDeviceInfo(d, CL_DEVICE_AVAILABLE, sizeof available, &available, NULL) != CL_SUCCESS)
        return 0;
    if (clGetDeviceInfo(d, CL_DEVICE_COMPILER_AVAILABLE, sizeof compiler, &compiler, NULL) !=
        CL_SUCCESS)
        return 0;
    return available && compiler;
}

/* First usable device of platform p (or the one at device_index); -1 when none. */
static int pick_device(cl_platform_id p, int device_index, cl_device_id *out)
{
    cl_device_id dev[MAX_DEVICES];
    cl_uint n = 0;
    if (clGetDeviceIDs(p, CL_DEVICE_TYPE_ALL, MAX_DEVICES, dev, &n) != CL_SUCCESS || n == 0)
        return -1;
    if (n > MAX_DEVICES)
        n = MAX_DEVICES;
    for (cl_uint i = 0; i < n; i++) {
        if (device_index != DN_DEVICE_ANY && (cl_uint)device_index != i)
            continue;
        if (device_usable(dev[i])) {
            *out = dev[i];
            return (int)i;
        }
    }
    return -1;
}

static mcs_result select_device(struct dn_device *dev, int platform_index, int device_index,
                                char err[MCS_ERR_LEN])
{
    cl_platform_id plat[MAX_PLATFORMS];
    cl_uint np = 0;
    cl_int st = clGetPlatformIDs(MAX_PLATFORMS, plat, &np);
    if (st != CL_SUCCESS || np == 0) {
        dn_device_errf(err, "no OpenCL platform (%s)", dn_device_errname(st));
        return MCS_ERR_CL_PLATFORM;
    }
    if (np > MAX_PLATFORMS)
        np = MAX_PLATFORMS;
    if (platform_index != DN_DEVICE_ANY && (cl_uint)platform_index >= np) {
        dn_device_errf(err, "OpenCL platform %d does not exist (%u platforms)", platform_index,
                       (unsigned)np);
        return MCS_ERR_CL_PLATFORM;
    }
    for (cl_uint p = 0; p < np; p++) {
        if (platform_index != DN_DEVICE_ANY && (cl_uint)platform_index != p)
            continue;
        int d = pick_device(plat[p], device_index, &dev->device);
        if (d >= 0) {
            dev->platform = plat[p];
            dev->platform_index = (int)p;
            dev->device_index = d;
            return MCS_OK;
        }
    }
    snprintf(err, MCS_ERR_LEN,
             "%u OpenCL platform(s) but no usable device%s (PoCL also reports none when it "
             "cannot create its cache: check POCL_CACHE_DIR)",
             (unsigned)np, device_index == DN_DEVICE_ANY ? "" : " at that index");
    return MCS_ERR_CL_PLATFORM;
}

static void query_names(struct dn_device *dev)
{
    clGetPlatformInfo(dev->platform, CL_PLATFORM_NAME, sizeof dev->platform_name,
                      dev->platform_name, NULL);
    clGetDeviceInfo(dev->device, CL_DEVICE_NAME, sizeof dev->device_name, dev->device_name, NULL);
    clGetDeviceInfo(dev->device, CL_DRIVER_VERSION, sizeof dev->driver_version, dev->driver_version,
                    NULL);
    dev->platform_name[DN_DEVICE_NAME_MAX - 1] = '\0';
    dev->device_name[DN_DEVICE_NAME_MAX - 1] = '\0';
    dev->driver_version[DN_DEVICE_NAME_MAX - 1] = '\0';
}

mcs_result dn_device_open(struct dn_device *dev, int platform_index, int device_index,
                          char err[MCS_ERR_LEN])
{
    mcs_result rc = MCS_OK;
    cl_int st = CL_SUCCESS;
    memset(dev, 0, sizeof *dev);
    atomic_init(&dev->dead, 0);
    const double t0 = dn_device_now_ms();
    rc = select_device(dev, platform_index, device_index, err);
    if (rc != MCS_OK)
        return rc;
    query_names(dev);
    cl_context_properties props[] = {CL_CONTEXT_PLATFORM, (cl_context_properties)dev->platform, 0};
    dev->context = clCreateContext(props, 1, &dev->device, notify_dead, dev, &st);
    DN_CHECK_ERR(st, "clCreateContext");
    dev->queue = clCreateCommandQueue(dev->context, dev->device, CL_QUEUE_PROFILING_ENABLE, &st);
    DN_CHECK_ERR(st, "clCreateCommandQueue");
    dev->open_ms = dn_device_now_ms() - t0;
    return MCS_OK;
fail:
    dn_device_errf(err, "cannot open OpenCL device %s: %s", dev->device_name,
                   dn_device_errname(st));
    dn_device_close(dev);
    return rc;
}

void dn_device_close(struct dn_device *dev)
{
    if (!dev)
        return;
    if (dev->queue)
        clReleaseCommandQueue(dev->queue);
    if (dev->context)
        clReleaseContext(dev->context);
    memset(dev, 0, sizeof *dev);
}

/* Program build */

static void print_build_log(const struct dn_device *dev, cl_program program,
                            enum mcs_log_level level)
{
    size_t size = 0;
    if (clGetProgramBuildInfo(program, dev->device, CL_PROGRAM_BUILD_LOG, 0, NULL, &size) !=
            CL_SUCCESS ||
        size <= 1)
        return;
    if (size > BUILD_LOG_MAX_BYTES)
        size = BUILD_LOG_MAX_BYTES;
    char *log = malloc(size + 1);
    if (!log)
        return;
    if (clGetProgramBuildInfo(program, dev->device, CL_PROGRAM_BUILD_LOG, size, log, NULL) ==
        CL_SUCCESS) {
        log[size] = '\0';
        /* mcs_log caps a line at 1 KiB: announce through it, then print the log whole. */
        mcs_log(level, "OpenCL build log of %s (%zu bytes):", dev->device_name, strlen(log));
        fprintf(stderr, "%s\n", log);
    }
    free(log);
}

mcs_result dn_device_build(struct dn_device *dev, unsigned count, const char **text,
                           const size_t *length, const char *options, cl_program *out,
                           char err[MCS_ERR_LEN])
{
    mcs_result rc = MCS_OK;
    cl_int st = CL_SUCCESS;
    err[0] = '\0';
    cl_program program = clCreateProgramWithSource(dev->context, count, text, length, &st);
    DN_CHECK_ERR(st, "clCreateProgramWithSource");
    st = clBuildProgram(program, 1, &dev->device, options, NULL, NULL);
    if (st != CL_SUCCESS) {
        print_build_log(dev, program, MCS_LOG_ERROR);
        dn_device_errf(err, "building the kernels failed: %s (options: %s)", dn_device_errname(st),
                       options);
        rc = dn_device_result(st);
        goto fail;
    }
    if (mcs_log_get_level() >= MCS_LOG_DEBUG)
        print_build_log(dev, program, MCS_LOG_DEBUG);
    *out = program;
    return MCS_OK;
fail:
    if (!err[0])
        dn_device_errf(err, "creating the program failed: %s", dn_device_errname(st));
    if (program)
        clReleaseProgram(program);
    *out = NULL;
    return rc;
}
