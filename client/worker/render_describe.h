/*
 * render_describe: what a client needs to know about a scene without rendering it, as one JSON
 * object (`mcstat-render --describe SCENE --json`; `mcstat submit` asks for it).
 *
 * The thin CLI and the daemon never parse scenes: the film size, maxdepth, film scale, the
 * integrator's name and the content hash of every file the loader opened come from here. Only
 * the loader runs (no Embree scene is built).
 */
#ifndef MCS_WORKER_RENDER_DESCRIBE_H
#define MCS_WORKER_RENDER_DESCRIBE_H

#include <stdbool.h>
#include <stdio.h>

#include "mcs_result.h"
#include "scene.h"

/**
 * Write one line to f:
 * {"width":W,"height":H,"maxdepth":D,"film_scale":S,"integrator":"NAME","hash":"xxh3:<16 hex>",
 *  "features_needed":MASK,"features_why":"WHY"}
 * (MASK: the enum mcs_feature bits of the G-buffer features the scene needs, WHY: why the
 * other default features are left out, "" when none is: scene_needs.h; a grey scene adds
 * ,"channels_needed":1,"channels_why":"WHY": the layout channel mask R, and why)
 * (the scene's Film and Integrator; strings JSON-escaped; S with enough digits to give the same
 * float back). json = false writes the same fields as "key: value" lines. Errors: those of
 * scene_content_hash (err, SCENE_ERR_LEN bytes, may be NULL), MCS_ERR_IO (writing f).
 */
mcs_result render_describe(const struct scene *sc, bool json, FILE *f, char *err);

#endif
