/*
 * camera: set-up of pbrt-v3's perspective camera (see camera.h for the conventions).
 *
 * All per-ray work is folded into five numbers: the screen window scaled by tan(fov/2) and
 * divided by the raster size, so camera_ray is two multiply-adds and a normalisation.
 */
#include "camera.h"

#include <math.h>

#define CAMERA_DEG_TO_RAD (VM_PI / 180.0)

mcs_result camera_init(struct camera *c, const struct mat4 *world_to_camera, double fov_deg,
                       uint32_t width, uint32_t height, const float *screen_window)
{
    if (!c || !world_to_camera)
        return MCS_ERR_MISSING_CONTEXT;
    if (width == 0 || height == 0 || !(fov_deg >= CAMERA_FOV_MIN_DEG) ||
        !(fov_deg <= CAMERA_FOV_MAX_DEG))
        return MCS_ERR_INVALID_ARGUMENT;
    struct mat4 cam_to_world;
    if (!m4_inverse(world_to_camera, &cam_to_world))
        return MCS_ERR_INVALID_ARGUMENT;

    /* Screen window: fov on the shorter axis (pbrt-v3 Camera "screenwindow" default) */
    double aspect = (double)width / (double)height;
    double x_min = aspect > 1.0 ? -aspect : -1.0, x_max = -x_min;
    double y_min = aspect > 1.0 ? -1.0 : -1.0 / aspect, y_max = -y_min;
    if (screen_window) {
        x_min = screen_window[0];
        x_max = screen_window[1];
        y_min = screen_window[2];
        y_max = screen_window[3];
        if (!(x_max > x_min) || !(y_max > y_min))
            return MCS_ERR_INVALID_ARGUMENT;
    }
    double tan_half = tan(0.5 * fov_deg * CAMERA_DEG_TO_RAD);

    c->origin = m4_point(&cam_to_world, v3(0, 0, 0));
    c->axis[0] = m4_vector(&cam_to_world, v3(1, 0, 0));
    c->axis[1] = m4_vector(&cam_to_world, v3(0, 1, 0));
    c->axis[2] = m4_vector(&cam_to_world, v3(0, 0, 1));
    c->screen_x0 = (float)(x_min * tan_half);
    c->screen_dx = (float)((x_max - x_min) * tan_half / width);
    c->screen_y0 = (float)(y_max * tan_half);
    c->screen_dy = (float)((y_max - y_min) * tan_half / height);
    c->width = width;
    c->height = height;
    return MCS_OK;
}
