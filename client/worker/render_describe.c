/*
 * render_describe: the scene summary of `mcstat-render --describe` (see render_describe.h).
 */
#include "render_describe.h"

#include "mcs_layout.h"
#include "scene_needs.h"

#define DESCRIBE_FLOAT_DIGITS 9    /* %.9g gives a float back exactly */
#define DESCRIBE_CTRL_MAX     0x1f /* characters JSON must write as \u00XX */

/* A JSON string: quotes, backslashes and control characters escaped. */
static void describe_json_string(FILE *f, const char *s)
{
    fputc('"', f);
    for (const unsigned char *c = (const unsigned char *)(s ? s : ""); *c; c++) {
        if (*c == '"' || *c == '\\')
            fprintf(f, "\\%c", *c);
        else if (*c <= DESCRIBE_CTRL_MAX)
            fprintf(f, "\\u%04x", *c);
        else
            fputc(*c, f);
    }
    fputc('"', f);
}

mcs_result render_describe(const struct scene *sc, bool json, FILE *f, char *err)
{
    if (!sc || !f)
        return MCS_ERR_INVALID_ARGUMENT;
    uint64_t hash = 0;
    mcs_result r = scene_content_hash(sc, &hash, err);
    if (r != MCS_OK)
        return r;
    char hs[SCENE_HASH_STR_LEN];
    scene_hash_format(hash, hs);
    const char *name = sc->integrator.name ? sc->integrator.name : "";
    struct scene_needs needs;
    scene_needs_analyse(sc, &needs);
    if (json) {
        fprintf(f,
                "{\"width\":%d,\"height\":%d,\"maxdepth\":%d,\"film_scale\":%.*g,\"integrator\":",
                sc->film.xres, sc->film.yres, sc->integrator.maxdepth, DESCRIBE_FLOAT_DIGITS,
                (double)sc->film.scale);
        describe_json_string(f, name);
        fprintf(f, ",\"hash\":\"%s\",\"features_needed\":%u,\"features_why\":", hs,
                needs.features);
        describe_json_string(f, needs.why);
        if (needs.channels != MCS_LAYOUT_CHANNELS_RGB) { /* only a grey scene says it */
            fprintf(f, ",\"channels_needed\":%u,\"channels_why\":", needs.channels);
            describe_json_string(f, needs.channels_why);
        }
        fputs("}\n", f);
    } else {
        fprintf(f,
                "width: %d\nheight: %d\nmaxdepth: %d\nfilm_scale: %.*g\nintegrator: %s\nhash: %s\n"
                "features_needed: %s%s\nfeatures_why: %s\n",
                sc->film.xres, sc->film.yres, sc->integrator.maxdepth, DESCRIBE_FLOAT_DIGITS,
                (double)sc->film.scale, name, hs,
                needs.features & MCS_FEATURE_ALBEDO ? "albedo " : "",
                needs.features & MCS_FEATURE_NORMAL ? "normal" : "", needs.why);
        if (needs.channels != MCS_LAYOUT_CHANNELS_RGB)
            fprintf(f, "channels_needed: R\nchannels_why: %s\n", needs.channels_why);
    }
    return fflush(f) == 0 && !ferror(f) ? MCS_OK : MCS_ERR_IO;
}
