/*
 * scene_needs: which G-buffer features a scene's description lets a job leave out.
 *
 * Albedo is left out when it is the same in every sample of every pixel, so its term of the
 * range exponent, −‖ā_i − ā_j‖²/(2σ²), is an exact 0 and the denoised image keeps its bits:
 *   - every material a shape uses is matte (albedo Kd) or mirror (albedo Kr) with one and the
 *     same constant reflectance (no texture), so every hit gives the same albedo;
 *   - no camera ray can miss (a miss records albedo 0): there is no infinite light and the
 *     pinhole camera sits inside a closed mesh (every edge shared by exactly two of its
 *     triangles, the camera inside by ray parity). The check is conservative: a scene it cannot
 *     prove closed keeps its albedo.
 * Normals are always kept: they are constant only when the camera sees one plane, which only
 * the samples can tell.
 *
 * Colour is left out (the job is computed and sent on one radiance channel, layout channel mask
 * R: mcs_layout.h) when the scene is grey: every light's radiance or intensity and every RGB
 * parameter of every material a shape uses is R = G = B, constant or through a texture that is
 * (constants, checkerboards of grey ones, image maps whose every texel is grey). Then every
 * sample is R = G = B bit for bit, since the renderer treats the channels alike. An image
 * (texture or environment) with a coloured texel makes it a "maybe": only the samples can tell
 * whether the camera sees that colour, so the worker checks every sample and a pixel falls back
 * to RGB at its first coloured one (mcs_stats.h, grey mode): nothing is lost either way.
 */
#ifndef MCS_WORKER_SCENE_NEEDS_H
#define MCS_WORKER_SCENE_NEEDS_H

#include <stdint.h>

#include "scene.h"

#define SCENE_NEEDS_WHY_MAX 160 /* bytes of the reason text, NUL included */

enum scene_grey {
    SCENE_GREY_NO = 0,    /* some constant colour: every channel is needed */
    SCENE_GREY_YES = 1,   /* every input grey: so is every sample */
    SCENE_GREY_MAYBE = 2, /* grey but for image texels: try grey, check the samples */
};

struct scene_needs {
    uint32_t features;             /* enum mcs_feature mask the scene needs */
    char why[SCENE_NEEDS_WHY_MAX]; /* why the other default features are left out; "" none */
    enum scene_grey grey;          /* whether colour can be left out */
    uint32_t channels;             /* MCS_LAYOUT_CHANNELS_R unless grey is SCENE_GREY_NO (RGB) */
    char channels_why[SCENE_NEEDS_WHY_MAX]; /* why colour is left out; "" when it is not */
};

/** Decide what sc needs (pure: reads the loaded scene only). */
void scene_needs_analyse(const struct scene *sc, struct scene_needs *out);

#endif
