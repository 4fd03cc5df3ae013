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
 */
#ifndef MCS_WORKER_SCENE_NEEDS_H
#define MCS_WORKER_SCENE_NEEDS_H

#include <stdint.h>

#include "scene.h"

#define SCENE_NEEDS_WHY_MAX 160 /* bytes of the reason text, NUL included */

struct scene_needs {
    uint32_t features;             /* enum mcs_feature mask the scene needs */
    char why[SCENE_NEEDS_WHY_MAX]; /* why the other default features are left out; "" none */
};

/** Decide what sc needs (pure: reads the loaded scene only). */
void scene_needs_analyse(const struct scene *sc, struct scene_needs *out);

#endif
