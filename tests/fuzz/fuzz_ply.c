/*
 * fuzz_ply: libFuzzer target for the binary little-endian PLY reader (client/worker/ply.c).
 *
 * Each input is parsed from memory; on success every index is checked against the vertex
 * count (the reader's contract) and the mesh is freed. Anything but a typed mcs_result — a
 * crash, a leak, an ASan/UBSan report, a bad index — is a bug. Counts in the header are bounded
 * by the bytes present before any allocation, so the harness needs no limits of its own.
 * Build: -DMCSTAT_FUZZ=ON with clang; run e.g. `fuzz_ply -max_total_time=60 corpus/`.
 */
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>

#include "ply.h"

#define FUZZ_TRI_VERTS 3

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    struct ply_mesh m;
    char err[MCS_ERR_LEN];
    if (ply_read_memory(data, size, "fuzz.ply", &m, err, sizeof(err)) != MCS_OK)
        return 0;
    for (uint64_t i = 0; i < (uint64_t)FUZZ_TRI_VERTS * m.num_triangles; i++)
        if (m.indices[i] >= m.num_vertices)
            abort();
    ply_mesh_fini(&m);
    return 0;
}
