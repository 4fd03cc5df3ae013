/*
 * dn_sources: the kernel files of the engine's program, embedded or read from a directory
 * (see dn_sources.h).
 */
#include "dn_sources.h"

#include <errno.h>
#include <inttypes.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "dn_device.h"

#define PATH_BYTES     4096 /* bytes of a path we build */
#define FNV1A64_OFFSET 0xcbf29ce484222325ull
#define FNV1A64_PRIME  0x100000001b3ull

static uint64_t fnv1a64(uint64_t h, const char *p, size_t n)
{
    for (size_t i = 0; i < n; i++) {
        h ^= (unsigned char)p[i];
        h *= FNV1A64_PRIME;
    }
    return h;
}

/* Read a whole file of at most DN_SOURCES_MAX_BYTES into a NUL-terminated buffer. */
static mcs_result read_file(const char *path, char **out, size_t *len, char err[MCS_ERR_LEN])
{
    FILE *f = fopen(path, "rb");
    if (!f) {
        dn_device_errf(err, "cannot open %s: %s", path, strerror(errno));
        return errno == ENOENT ? MCS_ERR_NOT_FOUND : MCS_ERR_IO;
    }
    char *buf = malloc(DN_SOURCES_MAX_BYTES + 1);
    if (!buf) {
        fclose(f);
        return MCS_ERR_OUT_OF_MEMORY;
    }
    size_t n = fread(buf, 1, DN_SOURCES_MAX_BYTES + 1, f);
    int bad = ferror(f);
    fclose(f);
    if (bad || n > DN_SOURCES_MAX_BYTES) {
        free(buf);
        dn_device_errf(err, "%s: %s", path, bad ? "read error" : "larger than 1 MiB");
        return bad ? MCS_ERR_IO : MCS_ERR_TOO_BIG;
    }
    buf[n] = '\0';
    *out = buf;
    *len = n;
    return MCS_OK;
}

mcs_result dn_sources_load(struct dn_sources *s, const char *kernel_dir, char err[MCS_ERR_LEN])
{
    memset(s, 0, sizeof *s);
    if (dn_source_count > DN_SOURCES_MAX)
        return MCS_ERR_INTERNAL;
    s->count = dn_source_count;
    if (!kernel_dir || !*kernel_dir) {
        for (unsigned i = 0; i < s->count; i++) {
            s->name[i] = dn_source_table[i].name;
            s->text[i] = dn_source_table[i].text;
            s->length[i] = dn_source_table[i].length;
        }
        snprintf(s->hash, sizeof s->hash, "sha256:%s", dn_source_hash);
        return MCS_OK;
    }
    uint64_t h = FNV1A64_OFFSET;
    for (unsigned i = 0; i < s->count; i++) {
        char path[PATH_BYTES];
        int w = snprintf(path, sizeof path, "%s/%s", kernel_dir, dn_source_table[i].name);
        if (w < 0 || (size_t)w >= sizeof path) {
            dn_sources_fini(s);
            dn_device_errf(err, "kernel directory path is too long");
            return MCS_ERR_TOO_BIG;
        }
        mcs_result rc = read_file(path, &s->owned[i], &s->length[i], err);
        if (rc != MCS_OK) {
            dn_sources_fini(s);
            return rc;
        }
        s->name[i] = dn_source_table[i].name;
        s->text[i] = s->owned[i];
        h = fnv1a64(h, s->text[i], s->length[i]);
    }
    snprintf(s->hash, sizeof s->hash, "fnv1a64:%016" PRIx64, h);
    return MCS_OK;
}

void dn_sources_fini(struct dn_sources *s)
{
    if (!s)
        return;
    for (unsigned i = 0; i < DN_SOURCES_MAX; i++)
        free(s->owned[i]);
    memset(s, 0, sizeof *s);
}
