/*
 * mcs_exr_core: what the reader and the writer share (mcs_exr_internal.h): the error callback
 * of our streams, the mapping of the core's errors to mcs_result, names, the thread runner.
 * Every exr_result_t is checked; every error path destroys its pipeline and calls exr_finish.
 */
#include "mcs_exr_internal.h"

#include <stdio.h>
#include <string.h>

#ifdef _OPENMP
#include <omp.h>
#endif

/* Header attributes the core owns: never copied into an image, never set from one. */
static const char *const reserved_attrs[] = {"channels",
                                             "compression",
                                             "dataWindow",
                                             "displayWindow",
                                             "lineOrder",
                                             "pixelAspectRatio",
                                             "screenWindowCenter",
                                             "screenWindowWidth",
                                             "tiles",
                                             "name",
                                             "type",
                                             "version",
                                             "chunkCount"};

void mcs_exr_stream_init(struct mcs_exr_stream *s)
{
    memset(s, 0, sizeof *s);
    s->fd = -1;
}

static void stream_error(exr_const_context_t ctxt, exr_result_t code, const char *msg)
{
    void *ud = NULL;
    if (exr_get_user_data(ctxt, &ud) != EXR_ERR_SUCCESS || !ud)
        return;
    struct mcs_exr_stream *s = ud;
#pragma omp critical(mcs_exr_stream_error)
    if (s->code == EXR_ERR_SUCCESS) {
        s->code = code;
        snprintf(s->msg, sizeof s->msg, "%s", msg ? msg : "");
    }
}

exr_context_initializer_t mcs_exr_stream_initializer(struct mcs_exr_stream *s)
{
    exr_context_initializer_t ini = EXR_DEFAULT_CONTEXT_INITIALIZER;
    ini.error_handler_fn = stream_error;
    ini.user_data = s;
    return ini;
}

static mcs_result map_read_error(const struct mcs_exr_stream *s, exr_result_t rv)
{
    switch (rv) {
    case EXR_ERR_OUT_OF_MEMORY:
        return MCS_ERR_OUT_OF_MEMORY;
    case EXR_ERR_FEATURE_NOT_IMPLEMENTED:
        return MCS_ERR_UNSUPPORTED;
    case EXR_ERR_FILE_BAD_HEADER:
    case EXR_ERR_MISSING_REQ_ATTR:
    case EXR_ERR_INVALID_ATTR:
    case EXR_ERR_NAME_TOO_LONG:
    case EXR_ERR_ATTR_TYPE_MISMATCH:
    case EXR_ERR_ATTR_SIZE_MISMATCH:
        return s->short_read ? MCS_ERR_FILE_CORRUPT : MCS_ERR_FILE_FORMAT;
    default:
        return MCS_ERR_FILE_CORRUPT;
    }
}

static mcs_result map_write_error(exr_result_t rv)
{
    switch (rv) {
    case EXR_ERR_OUT_OF_MEMORY:
        return MCS_ERR_OUT_OF_MEMORY;
    case EXR_ERR_FEATURE_NOT_IMPLEMENTED:
        return MCS_ERR_UNSUPPORTED;
    case EXR_ERR_INVALID_ARGUMENT:
    case EXR_ERR_ARGUMENT_OUT_OF_RANGE:
    case EXR_ERR_NAME_TOO_LONG:
        return MCS_ERR_INVALID_ARGUMENT;
    default:
        return MCS_ERR_IO;
    }
}

mcs_result mcs_exr_core_fail(char *err, const struct mcs_exr_stream *s, exr_result_t rv,
                             bool reading, const char *what)
{
    const mcs_result code = reading ? map_read_error(s, rv) : map_write_error(rv);
    const char *why =
        s->code != EXR_ERR_SUCCESS && s->msg[0] ? s->msg : exr_get_default_error_message(rv);
    return mcs_fail(err, code, "%s: %s%s (%s)", what, s->short_read ? "truncated file: " : "", why,
                    exr_get_error_code_as_string(rv));
}

bool mcs_exr_valid_name(const char *name)
{
    return name && name[0] && strnlen(name, MCS_EXR_NAME_MAX) < MCS_EXR_NAME_MAX;
}

bool mcs_exr_reserved_attr(const char *name)
{
    for (size_t i = 0; i < sizeof reserved_attrs / sizeof reserved_attrs[0]; i++)
        if (strcmp(name, reserved_attrs[i]) == 0)
            return true;
    return false;
}

size_t mcs_exr_plane_elems(const struct mcs_exr_image *img)
{
    return (size_t)img->width * img->height;
}

uint16_t mcs_exr_memory_pixel(uint16_t file_type)
{
    return file_type == EXR_PIXEL_UINT ? EXR_PIXEL_UINT : EXR_PIXEL_FLOAT;
}

exr_result_t mcs_exr_run_threads(int32_t nchunks, uint32_t threads, mcs_exr_thread_fn fn, void *arg)
{
    exr_result_t rv = EXR_ERR_SUCCESS;
    int want = 1;
#ifdef _OPENMP
    want = threads ? (int)threads : omp_get_max_threads();
#else
    (void)threads;
#endif
#pragma omp parallel if (nchunks >= EXR_PARALLEL_MIN_CHUNKS && want > 1) num_threads(want)         \
    reduction(max                                                                                  \
              : rv)
    {
        int32_t nt = 1, t = 0;
#ifdef _OPENMP
        nt = omp_get_num_threads();
        t = omp_get_thread_num();
#endif
        const exr_result_t trv = fn(arg, t, nt);
        rv = trv > rv ? trv : rv;
    }
    return rv;
}
