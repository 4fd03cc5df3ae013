/*
 * pbrt_options: the directives of the options block (Camera, Film, Integrator, Sampler,
 * PixelFilter, Accelerator) and WorldBegin/WorldEnd.
 *
 * The camera is fixed when the file ends, because its screen window depends on the film's
 * aspect ratio and Film may come after Camera. Only the perspective camera exists here.
 */
#include "pbrt_parser.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#define OPTIONS_SCREEN_WINDOW_LEN 4      /* xmin xmax ymin ymax */
#define OPTIONS_MAX_RESOLUTION    65536  /* pixels per film side */
#define OPTIONS_MAX_MAXDEPTH      100000 /* path vertices; more is a typo */
#define OPTIONS_MIN_FOV_DEG       1e-3f  /* degrees; tan(fov/2) must stay finite and non-zero */
#define OPTIONS_MAX_FOV_DEG       179.0f
#define OPTIONS_INTEGRATOR_PATH    "path"    /* the integrators rendered as what they are */
#define OPTIONS_INTEGRATOR_VOLPATH "volpath" /* (no media: the path tracer is volpath) */

static mcs_result options_set_name(struct pbrt_parser *p, char **dst, const char *s)
{
    char *copy = strdup(s);
    if (!copy)
        return MCS_ERR_OUT_OF_MEMORY;
    free(*dst);
    *dst = copy;
    (void)p;
    return MCS_OK;
}

static mcs_result options_camera_params(struct pbrt_parser *p, struct pbrt_params *ps)
{
    struct pbrt_camera_opts *c = &p->camera;
    float halffov = -1.0f;
    mcs_result r = pbrt_param_float(ps, "fov", &c->fov_deg, p->err, p->err_len);
    if (r == MCS_OK)
        r = pbrt_param_float(ps, "halffov", &halffov, p->err, p->err_len);
    if (r == MCS_OK)
        r = pbrt_param_float(ps, "frameaspectratio", &c->frame_aspect, p->err, p->err_len);
    if (r != MCS_OK)
        return r;
    if (halffov > 0.0f)
        c->fov_deg = 2.0f * halffov;
    const double *win = NULL;
    size_t n = 0;
    r = pbrt_param_array(ps, "screenwindow", 1, &win, &n, p->err, p->err_len);
    if (r != MCS_OK)
        return r;
    if (win && n != OPTIONS_SCREEN_WINDOW_LEN)
        return pbrt_error(p, MCS_ERR_SCENE_SEMANTIC, "Camera \"screenwindow\" needs 4 values");
    c->has_window = win != NULL;
    for (size_t i = 0; win && i < OPTIONS_SCREEN_WINDOW_LEN; i++)
        c->window[i] = (float)win[i];
    if (!(c->fov_deg >= OPTIONS_MIN_FOV_DEG && c->fov_deg <= OPTIONS_MAX_FOV_DEG))
        return pbrt_error(p, MCS_ERR_SCENE_SEMANTIC, "Camera fov %g is outside [%g, %g] degrees",
                          (double)c->fov_deg, (double)OPTIONS_MIN_FOV_DEG,
                          (double)OPTIONS_MAX_FOV_DEG);
    /* A thin lens is not modelled: say so rather than render a pinhole silently */
    pbrt_warn_unused(p, ps, "Camera");
    return MCS_OK;
}

/* Camera: the CTM now is world→camera (pbrt-v3), and names the "camera" coordinate system. */
mcs_result pbrt_dir_camera(struct pbrt_parser *p)
{
    char type[PBRT_MAX_TOKEN_LEN + 1];
    struct pbrt_params ps;
    mcs_result r = pbrt_expect_typed(p, type, sizeof(type), &ps);
    if (r != MCS_OK)
        return r;
    if (strcmp(type, "perspective") != 0)
        pbrt_warn(p, "Camera \"%s\" is not supported; using a perspective camera", type);
    struct scene_camera *cam = &p->scene->camera;
    cam->world_to_camera = p->gs.ctm;
    if (!m4_inverse(&cam->world_to_camera, &cam->camera_to_world)) {
        pbrt_params_fini(&ps);
        return pbrt_error(p, MCS_ERR_SCENE_SEMANTIC, "the camera transform is singular");
    }
    p->camera.seen = true;
    p->camera.fov_deg = SCENE_DEFAULT_FOV_DEG;
    r = options_camera_params(p, &ps);
    pbrt_params_fini(&ps);
    if (r != MCS_OK)
        return r;
    return pbrt_coordsys_set(p, "camera", &cam->camera_to_world);
}

mcs_result pbrt_dir_film(struct pbrt_parser *p)
{
    char type[PBRT_MAX_TOKEN_LEN + 1];
    struct pbrt_params ps;
    mcs_result r = pbrt_expect_typed(p, type, sizeof(type), &ps);
    if (r != MCS_OK)
        return r;
    struct scene_film *f = &p->scene->film;
    const char *filename = SCENE_DEFAULT_FILENAME;
    r = pbrt_param_int(&ps, "xresolution", &f->xres, p->err, p->err_len);
    if (r == MCS_OK)
        r = pbrt_param_int(&ps, "yresolution", &f->yres, p->err, p->err_len);
    if (r == MCS_OK)
        r = pbrt_param_float(&ps, "scale", &f->scale, p->err, p->err_len);
    if (r == MCS_OK)
        r = pbrt_param_string(&ps, "filename", &filename, p->err, p->err_len);
    if (r == MCS_OK)
        r = options_set_name(p, &f->filename, filename);
    if (r == MCS_OK && (f->xres < 1 || f->yres < 1 || f->xres > OPTIONS_MAX_RESOLUTION ||
                        f->yres > OPTIONS_MAX_RESOLUTION))
        r = pbrt_error(p, MCS_ERR_SCENE_SEMANTIC, "Film resolution %dx%d outside 1..%d", f->xres,
                       f->yres, OPTIONS_MAX_RESOLUTION);
    if (r == MCS_OK && !(isfinite(f->scale) && f->scale >= 0.0f))
        r = pbrt_error(p, MCS_ERR_SCENE_SEMANTIC, "Film scale must be finite and >= 0");
    if (r == MCS_OK)
        pbrt_warn_unused(p, &ps, "Film");
    pbrt_params_fini(&ps);
    return r;
}

/* Integrator: only maxdepth matters; every type renders with the path tracer (DESIGN.md). */
mcs_result pbrt_dir_integrator(struct pbrt_parser *p)
{
    char type[PBRT_MAX_TOKEN_LEN + 1];
    struct pbrt_params ps;
    mcs_result r = pbrt_expect_typed(p, type, sizeof(type), &ps);
    if (r != MCS_OK)
        return r;
    struct scene_integrator *in = &p->scene->integrator;
    r = pbrt_param_int(&ps, "maxdepth", &in->maxdepth, p->err, p->err_len);
    if (r == MCS_OK && (in->maxdepth < 0 || in->maxdepth > OPTIONS_MAX_MAXDEPTH))
        r = pbrt_error(p, MCS_ERR_SCENE_SEMANTIC, "Integrator maxdepth %d outside 0..%d",
                       in->maxdepth, OPTIONS_MAX_MAXDEPTH);
    if (r == MCS_OK)
        r = options_set_name(p, &in->name, type);
    /* Said once, at the directive: the image is a path tracer's, not the named method's. */
    if (r == MCS_OK && strcmp(type, OPTIONS_INTEGRATOR_PATH) != 0 &&
        strcmp(type, OPTIONS_INTEGRATOR_VOLPATH) != 0)
        pbrt_warn(p, "integrator \"%s\" rendered by the path tracer", type);
    pbrt_params_fini(&ps);
    return r;
}

mcs_result pbrt_dir_sampler(struct pbrt_parser *p)
{
    char type[PBRT_MAX_TOKEN_LEN + 1];
    struct pbrt_params ps;
    mcs_result r = pbrt_expect_typed(p, type, sizeof(type), &ps);
    if (r != MCS_OK)
        return r;
    int spp = p->scene->integrator.spp;
    r = pbrt_param_int(&ps, "pixelsamples", &spp, p->err, p->err_len);
    if (r == MCS_OK && spp < 1)
        r = pbrt_error(p, MCS_ERR_SCENE_SEMANTIC, "Sampler pixelsamples must be >= 1");
    if (r == MCS_OK)
        p->scene->integrator.spp = spp;
    pbrt_params_fini(&ps);
    return r;
}

/* PixelFilter, Accelerator: parsed for syntax, then ignored (README: safe to ignore). */
mcs_result pbrt_dir_ignored_options(struct pbrt_parser *p)
{
    char type[PBRT_MAX_TOKEN_LEN + 1];
    struct pbrt_params ps;
    mcs_result r = pbrt_expect_typed(p, type, sizeof(type), &ps);
    if (r == MCS_OK)
        pbrt_params_fini(&ps);
    return r;
}

mcs_result pbrt_dir_world_begin(struct pbrt_parser *p)
{
    p->in_world = true;
    p->gs.ctm = m4_identity();
    struct mat4 id = m4_identity();
    return pbrt_coordsys_set(p, "world", &id);
}

mcs_result pbrt_dir_world_end(struct pbrt_parser *p)
{
    if (p->num_blocks > 0) {
        struct pbrt_block *b = &p->blocks[p->num_blocks - 1];
        pbrt_warn(p, "WorldEnd with %u block%s still open (innermost from line %d)", p->num_blocks,
                  p->num_blocks == 1 ? "" : "s", b->line);
    }
    p->in_world = false;
    p->world_ended = true;
    return MCS_OK;
}

/* The screen window: given, or [−a, a]×[−1, 1] (a ≥ 1) / [−1, 1]×[−1/a, 1/a] on the shorter
 * axis (pbrt-v3 PerspectiveCamera). */
mcs_result pbrt_finish_options(struct pbrt_parser *p)
{
    struct scene_camera *cam = &p->scene->camera;
    const struct scene_film *f = &p->scene->film;
    if (!p->camera.seen) {
        pbrt_warn(p, "no Camera directive: pbrt-v3's default perspective camera at the origin");
        cam->world_to_camera = m4_identity();
        cam->camera_to_world = m4_identity();
        p->camera.fov_deg = SCENE_DEFAULT_FOV_DEG;
    }
    cam->fov_deg = p->camera.fov_deg;
    if (p->camera.has_window) {
        memcpy(cam->screen_window, p->camera.window, sizeof(cam->screen_window));
        return MCS_OK;
    }
    float a =
        p->camera.frame_aspect > 0.0f ? p->camera.frame_aspect : (float)f->xres / (float)f->yres;
    bool wide = a > 1.0f;
    cam->screen_window[0] = wide ? -a : -1.0f;
    cam->screen_window[1] = wide ? a : 1.0f;
    cam->screen_window[2] = wide ? -1.0f : -1.0f / a;
    cam->screen_window[3] = wide ? 1.0f : 1.0f / a;
    return MCS_OK;
}
