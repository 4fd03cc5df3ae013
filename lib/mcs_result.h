/*
 * mcs_result: the one result type of mcstat.
 *
 * Every fallible function returns an mcs_result; MCS_OK is 0 and every error is positive.
 * The codes come from one X-macro list that also generates mcs_strerror() and mcs_errname().
 * The list is append-only: a number, once given, is never reused or renumbered (it travels on
 * the wire in MCSP status fields). Codes are grouped by range, SQLite style:
 *   1xx generic and I/O, 2xx protocol, 3xx OpenCL, 4xx scene and input files, 5xx numerics.
 */
#ifndef MCS_RESULT_H
#define MCS_RESULT_H

#include <stdint.h>

typedef int32_t mcs_result;

/* X(name, number, message) */
#define MCS_RESULT_LIST(X)                                                                         \
    X(MCS_OK, 0, "success")                                                                        \
    X(MCS_ERR_MISSING_CONTEXT, 100, "missing context argument")                                    \
    X(MCS_ERR_INVALID_ARGUMENT, 101, "invalid argument")                                           \
    X(MCS_ERR_OUT_OF_MEMORY, 102, "out of memory")                                                 \
    X(MCS_ERR_IO, 103, "input/output error")                                                       \
    X(MCS_ERR_NOT_FOUND, 104, "file or object not found")                                          \
    X(MCS_ERR_TOO_BIG, 105, "size exceeds its limit")                                              \
    X(MCS_ERR_UNSUPPORTED, 106, "unsupported feature")                                             \
    X(MCS_ERR_MISMATCH, 107, "sizes or layouts do not match")                                      \
    X(MCS_ERR_INTERNAL, 108, "internal error")                                                     \
    X(MCS_ERR_CONFIG, 109, "invalid configuration")                                                \
    X(MCS_ERR_PROTO_MAGIC, 200, "bad protocol magic")                                              \
    X(MCS_ERR_PROTO_VERSION, 201, "unsupported protocol version")                                  \
    X(MCS_ERR_PROTO_TRUNCATED, 202, "truncated message")                                           \
    X(MCS_ERR_PROTO_MALFORMED, 203, "malformed message")                                           \
    X(MCS_ERR_PROTO_TYPE, 204, "unknown message type")                                             \
    X(MCS_ERR_PROTO_CHECKSUM, 205, "payload checksum mismatch")                                    \
    X(MCS_ERR_PROTO_OVERSIZE, 206, "length or count beyond its protocol limit")                    \
    X(MCS_ERR_PROTO_STATE, 207, "message not allowed in this connection state")                    \
    X(MCS_ERR_PROTO_CODEC, 208, "compressed block does not decode")                                \
    X(MCS_ERR_PROTO_AUTH, 209, "authentication failed or method unsupported")                      \
    X(MCS_ERR_PROTO_BUSY, 210, "server at its connection or job limit")                            \
    X(MCS_ERR_CL_PLATFORM, 300, "no usable OpenCL platform or device")                             \
    X(MCS_ERR_CL_BUILD, 301, "OpenCL program build failed")                                        \
    X(MCS_ERR_CL_RUNTIME, 302, "OpenCL runtime error")                                             \
    X(MCS_ERR_CL_MEMORY, 303, "OpenCL memory allocation failed")                                   \
    X(MCS_ERR_SCENE_SYNTAX, 400, "scene syntax error")                                             \
    X(MCS_ERR_SCENE_SEMANTIC, 401, "invalid scene content")                                        \
    X(MCS_ERR_FILE_FORMAT, 402, "malformed or unsupported file format")                            \
    X(MCS_ERR_FILE_CORRUPT, 403, "corrupt or truncated file")                                      \
    X(MCS_ERR_EMBREE, 404, "Embree error")                                                         \
    X(MCS_ERR_NONFINITE, 500, "non-finite value")                                                  \
    X(MCS_ERR_LAYOUT, 501, "statistics layout cannot serve the request")

enum mcs_result_code {
#define MCS_RESULT_ENUM(name, num, msg) name = num,
    MCS_RESULT_LIST(MCS_RESULT_ENUM)
#undef MCS_RESULT_ENUM
};

/** Human-readable message for a result; "unknown error" for a number not in the list. Never NULL.
 */
const char *mcs_strerror(mcs_result r);

/** Symbolic name of a result ("MCS_ERR_IO"); "MCS_ERR_UNKNOWN" for a number not in the list. */
const char *mcs_errname(mcs_result r);

/** Size of caller-provided error-message buffers (anet style). */
#define MCS_ERR_LEN 256

#if defined(__GNUC__)
#define MCS_RESULT_PRINTF(fmt, args) __attribute__((format(printf, fmt, args)))
#else
#define MCS_RESULT_PRINTF(fmt, args)
#endif

/**
 * Report and return in one step: format the reason into err[MCS_ERR_LEN] (when err is not
 * NULL; truncated to fit) and return `code` unchanged.
 */
mcs_result mcs_fail(char *err, mcs_result code, const char *fmt, ...) MCS_RESULT_PRINTF(3, 4);

#endif
