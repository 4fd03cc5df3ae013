/*
 * camera: pbrt-v3's perspective camera, generating primary rays from raster positions.
 *
 * Conventions copied from pbrt-v3 (so images are not mirrored): camera space looks down +z in a
 * left-handed frame; the screen window is [−a, a] × [−1, 1] for a landscape film of aspect
 * a = width/height and [−1, 1] × [−1/a, 1/a] for a portrait one, so `fov` spans the *shorter*
 * image axis; raster y grows downwards (screen y = +1 is raster row 0). A film resized with
 * --res keeps the same rule on its own aspect.
 *
 * The camera is a small value computed once per job and read by every render thread.
 */
#ifndef MCS_WORKER_CAMERA_H
#define MCS_WORKER_CAMERA_H

#include <stdint.h>

#include "mcs_result.h"
#include "vecmath.h"

#define CAMERA_FOV_MIN_DEG 1e-3  /* degrees; a narrower fov is a scene error */
#define CAMERA_FOV_MAX_DEG 179.0 /* degrees; wider makes tan(fov/2) explode */

struct camera {
    struct vec3 origin;         /* world position of the eye */
    struct vec3 axis[3];        /* world images of camera x, y, z (columns of camera→world) */
    float screen_x0, screen_dx; /* screen x = screen_x0 + raster x · screen_dx (times tan) */
    float screen_y0, screen_dy; /* screen y = screen_y0 − raster y · screen_dy (times tan) */
    uint32_t width, height;     /* film, pixels */
};

/**
 * Set up the camera from pbrt's world→camera matrix (the CTM at the Camera directive), the
 * field of view in degrees, the film size and the screen window {xmin, xmax, ymin, ymax}
 * (NULL: the default for this film's aspect, see above). MCS_ERR_INVALID_ARGUMENT for a
 * singular matrix, a fov outside [CAMERA_FOV_MIN_DEG, CAMERA_FOV_MAX_DEG], an empty film or an
 * empty screen window.
 */
mcs_result camera_init(struct camera *c, const struct mat4 *world_to_camera, double fov_deg,
                       uint32_t width, uint32_t height, const float *screen_window);

/**
 * Primary ray through raster position (rx, ry) (pixel (x, y) covers [x, x+1) × [y, y+1)):
 * origin and unit direction in world space. Thread-safe (reads only).
 */
static inline void camera_ray(const struct camera *c, float rx, float ry, struct vec3 *org,
                              struct vec3 *dir)
{
    float sx = c->screen_x0 + rx * c->screen_dx;
    float sy = c->screen_y0 - ry * c->screen_dy;
    struct vec3 d = v3_add(v3_add(v3_scale(c->axis[0], sx), v3_scale(c->axis[1], sy)), c->axis[2]);
    *org = c->origin;
    *dir = v3_normalize(d);
}

#endif
