/*
 * fuzz_exr: libFuzzer target for the EXR reader (lib/mcs_exr) and the statistics and result
 * schemas (lib/mcs_exr_schema), reading from memory.
 *
 * Each input is opened with tight limits (so a hostile header cannot make the harness itself
 * allocate gigabytes), every channel is decoded, then the same bytes are parsed as a statistics
 * frame. Anything but a typed mcs_result — a crash, a leak, an ASan/UBSan report — is a bug.
 * Build: -DMCSTAT_FUZZ=ON with clang; run e.g. `fuzz_exr -max_total_time=60 corpus/`.
 */
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>

#include "mcs_exr.h"
#include "mcs_exr_schema.h"

#define FUZZ_MAX_DIM      1024 /* pixels per side */
#define FUZZ_MAX_CHANNELS 64
#define FUZZ_MAX_BYTES    ((uint64_t)32 << 20) /* decoded bytes per input */

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static const struct mcs_exr_limits fuzz_limits = {.max_width = FUZZ_MAX_DIM,
                                                  .max_height = FUZZ_MAX_DIM,
                                                  .max_channels = FUZZ_MAX_CHANNELS,
                                                  .max_bytes = FUZZ_MAX_BYTES};

/* Decode every channel into one shared plane (contents are not looked at). */
static void fuzz_decode_all(const uint8_t *data, size_t size)
{
    struct mcs_exr_reader *r = NULL;
    char err[MCS_ERR_LEN];
    if (mcs_exr_open_memory(&r, data, size, &fuzz_limits, err) != MCS_OK)
        return;
    const struct mcs_exr_image *h = mcs_exr_reader_header(r);
    float *plane = calloc((size_t)h->width * h->height, sizeof *plane);
    mcs_result res = plane ? MCS_OK : MCS_ERR_OUT_OF_MEMORY;
    for (uint32_t i = 0; i < h->nchannels && res == MCS_OK; i++)
        res = mcs_exr_reader_set_target(r, h->channels[i].name, plane, 0, 0, err);
    if (res == MCS_OK)
        mcs_exr_reader_decode(r, err);
    free(plane);
    mcs_exr_close(&r);
}

static void fuzz_frame(const uint8_t *data, size_t size)
{
    struct mcs_exr_reader *r = NULL;
    struct mcs_frame f;
    char err[MCS_ERR_LEN];
    if (mcs_exr_open_memory(&r, data, size, &fuzz_limits, err) != MCS_OK)
        return;
    if (mcs_exr_schema_frame_from_reader(r, &f, err) == MCS_OK)
        mcs_frame_fini(&f);
    mcs_exr_close(&r);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    fuzz_decode_all(data, size);
    fuzz_frame(data, size);
    return 0;
}
