/*
 * scene_hash: the content hash of a loaded scene over every file its loader opened (scene.h).
 *
 * The daemon never parses a scene; it learns this hash from `mcstat-render --describe` and a
 * worker recomputes it after loading the scene of a lease, so a changed or different scene
 * directory is refused instead of rendered into the wrong job. Names are hashed relative to
 * the entry file's directory, so the same directory hashes alike at any mount point.
 */
#include "scene.h"

#include <inttypes.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <xxhash.h>

#include "fileio.h"

#define SCENE_HASH_U64_BYTES 8 /* a little-endian u64 in the hashed stream */

/* Feed a u64 as 8 little-endian bytes (the hash is the same on any host). */
static XXH_errorcode hash_u64(XXH3_state_t *st, uint64_t v)
{
    unsigned char b[SCENE_HASH_U64_BYTES];
    for (int i = 0; i < SCENE_HASH_U64_BYTES; i++)
        b[i] = (unsigned char)(v >> (8 * i));
    return XXH3_64bits_update(st, b, sizeof b);
}

/* Length of the entry file's directory prefix, "dir/", that the other paths may start with. */
static size_t hash_dir_prefix(const char *entry)
{
    const char *slash = strrchr(entry, '/');
    return slash ? (size_t)(slash - entry) + 1 : 0;
}

/* The hashed name of `path`: relative to the entry's directory when inside it. */
static const char *hash_name(const char *path, const char *entry, size_t prefix)
{
    if (prefix > 0 && strncmp(path, entry, prefix) == 0)
        return path + prefix;
    if (prefix == 0 && strncmp(path, "./", 2) == 0)
        return path + 2; /* the entry's directory is ".", and the loader wrote it */
    return path;
}

mcs_result scene_content_hash(const struct scene *sc, uint64_t *out, char *err)
{
    if (!sc || !out || !sc->path)
        return MCS_ERR_INVALID_ARGUMENT;
    XXH3_state_t *st = XXH3_createState();
    if (!st || XXH3_64bits_reset(st) != XXH_OK) {
        XXH3_freeState(st);
        return MCS_ERR_OUT_OF_MEMORY;
    }
    size_t prefix = hash_dir_prefix(sc->path);
    mcs_result r = MCS_OK;
    for (uint32_t i = 0; i < sc->num_files && r == MCS_OK; i++) {
        const char *name = hash_name(sc->files[i].path, sc->path, prefix);
        uint64_t h = 0, size = 0;
        r = fileio_hash(sc->files[i].path, &h, &size, err, SCENE_ERR_LEN);
        if (r == MCS_OK && (hash_u64(st, strlen(name)) != XXH_OK ||
                            XXH3_64bits_update(st, name, strlen(name)) != XXH_OK ||
                            hash_u64(st, size) != XXH_OK || hash_u64(st, h) != XXH_OK))
            r = MCS_ERR_INTERNAL;
    }
    if (r == MCS_OK)
        *out = XXH3_64bits_digest(st);
    XXH3_freeState(st);
    return r;
}

void scene_hash_format(uint64_t hash, char out[SCENE_HASH_STR_LEN])
{
    snprintf(out, SCENE_HASH_STR_LEN, SCENE_HASH_PREFIX "%016" PRIx64, hash);
}
