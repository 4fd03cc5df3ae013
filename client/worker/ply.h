/*
 * ply: a reader for the binary little-endian PLY triangle meshes of pbrt scenes.
 *
 * Accepted: format binary_little_endian 1.0; an element "vertex" with scalar properties x y z
 * (any numeric type) and optionally nx ny nz and u v (also s t, texture_u texture_v,
 * texture_s texture_t); an element "face" with a list property vertex_indices (or
 * vertex_index) whose count is any unsigned/signed integer type and whose items are integers.
 * Triangles are kept, quads and larger polygons are split into a fan, faces of fewer than 3
 * vertices are dropped (counted). Every other element and property is skipped by its size.
 * Rejected: ASCII and big-endian files (MCS_ERR_FILE_FORMAT); a truncated or inconsistent
 * file, or a face index out of range (MCS_ERR_FILE_CORRUPT); sizes over the caps
 * (MCS_ERR_TOO_BIG). Never reads outside the buffer.
 */
#ifndef MCS_WORKER_PLY_H
#define MCS_WORKER_PLY_H

#include <stddef.h>
#include <stdint.h>

#include "mcs_result.h"
#include "vecmath.h"

#define PLY_MAX_FILE_SIZE     ((size_t)2 << 30) /* bytes */
#define PLY_MAX_HEADER_LEN    (64 * 1024)       /* bytes up to and including end_header */
#define PLY_MAX_ELEMENTS      32                /* element declarations */
#define PLY_MAX_PROPERTIES    64                /* properties per element */
#define PLY_MAX_VERTICES      (1u << 27)        /* vertices per file */
#define PLY_MAX_TRIANGLES     (1u << 28)        /* triangles per file, after splitting */
#define PLY_MAX_FACE_VERTICES 64                /* vertices of one polygon */

/** A loaded mesh in the file's own (object) space. */
struct ply_mesh {
    uint32_t num_vertices;
    uint32_t num_triangles;
    struct vec3 *positions;     /* num_vertices + 1 (a zeroed pad element for Embree), owned */
    struct vec3 *normals;       /* NULL or num_vertices, owned */
    struct vec2 *uvs;           /* NULL or num_vertices, owned */
    uint32_t *indices;          /* 3·num_triangles, each < num_vertices, owned */
    uint32_t num_dropped_faces; /* faces with fewer than 3 vertices */
};

/**
 * Parse `len` bytes at `data` (borrowed for the call). `name` is used in messages written to
 * err (err_len bytes, may be NULL) as "name: reason". On success *mesh is filled and owned by
 * the caller (ply_mesh_fini); on failure *mesh is zeroed.
 */
mcs_result ply_read_memory(const void *data, size_t len, const char *name, struct ply_mesh *mesh,
                           char *err, size_t err_len);

/** Read and parse a file (MCS_ERR_NOT_FOUND / MCS_ERR_IO when it cannot be read). */
mcs_result ply_read_file(const char *path, struct ply_mesh *mesh, char *err, size_t err_len);

/** Free what a mesh owns and zero it. NULL is a no-op. */
void ply_mesh_fini(struct ply_mesh *mesh);

#endif
