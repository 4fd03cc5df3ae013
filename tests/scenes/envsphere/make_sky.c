/*
 * make_sky: writes sky.exr, the 128 × 64 lat-long environment map of the envsphere scene.
 *
 * The map is committed so the scene needs no build step; the build makes this program as
 * BUILD/bin/make_sky, and the test test_asset_sky checks that it rebuilds sky.exr with the
 * same decoded pixels (`make_sky --compare A B`: same size and bit-identical float RGB; the
 * compressed bytes may differ with the zlib build). To change the map:
 * BUILD/bin/make_sky tests/scenes/envsphere/sky.exr
 *
 * Light space as pbrt-v3's infinite light reads it: column s = φ/2π, row t = θ/π, row 0 is +z
 * (the zenith once the scene rotates +z to world +y). Content, in linear RGB: a sky that darkens
 * from the horizon (0.6, 0.75, 1.0) to the zenith (0.15, 0.3, 0.8), a brown ground below the
 * horizon (0.15, 0.12, 0.09), and a sun of angular radius SKY_SUN_RADIUS_DEG at elevation
 * SKY_SUN_ELEVATION_DEG with radiance SKY_SUN_RADIANCE, so small and bright that only
 * importance sampling the map renders it with low noise.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "mcs_exr.h"

#define SKY_W                 128
#define SKY_H                 64
#define SKY_SUN_RADIUS_DEG    4.0
#define SKY_SUN_ELEVATION_DEG 40.0
#define SKY_SUN_AZIMUTH_DEG   60.0
#define SKY_SUN_RADIANCE      400.0f
#define SKY_PI                3.14159265358979323846

#define SKY_COMPARE_ARGS 4 /* make_sky --compare A B */

/* 0 when a and b decode to the same size and bit-identical RGB, else 1 with a message. */
static int compare(const char *a, const char *b)
{
    float *pa = NULL, *pb = NULL;
    uint32_t wa = 0, ha = 0, wb = 0, hb = 0;
    char err[MCS_ERR_LEN] = "";
    int rc = 1;
    if (mcs_exr_read_rgb(a, NULL, MCS_EXR_RGB_PLANAR, &pa, &wa, &ha, err) != MCS_OK ||
        mcs_exr_read_rgb(b, NULL, MCS_EXR_RGB_PLANAR, &pb, &wb, &hb, err) != MCS_OK)
        fprintf(stderr, "make_sky: %s\n", err);
    else if (wa != wb || ha != hb)
        fprintf(stderr, "make_sky: %s is %ux%u, %s is %ux%u\n", a, wa, ha, b, wb, hb);
    else if (memcmp(pa, pb, 3 * (size_t)wa * ha * sizeof *pa) != 0)
        fprintf(stderr, "make_sky: %s and %s differ in their pixels\n", a, b);
    else
        rc = 0;
    free(pa);
    free(pb);
    return rc;
}

int main(int argc, char **argv)
{
    if (argc == SKY_COMPARE_ARGS && strcmp(argv[1], "--compare") == 0)
        return compare(argv[2], argv[3]);
    const char *path = argc > 1 ? argv[1] : "sky.exr";
    size_t np = (size_t)SKY_W * SKY_H;
    float *rgb = malloc(3 * np * sizeof *rgb);
    if (!rgb)
        return 1;
    double sun_t = (90.0 - SKY_SUN_ELEVATION_DEG) * SKY_PI / 180.0;
    double sun_p = SKY_SUN_AZIMUTH_DEG * SKY_PI / 180.0;
    double sun_dir[3] = {sin(sun_t) * cos(sun_p), sin(sun_t) * sin(sun_p), cos(sun_t)};
    double cos_sun = cos(SKY_SUN_RADIUS_DEG * SKY_PI / 180.0);
    for (int y = 0; y < SKY_H; y++) {
        double theta = SKY_PI * (y + 0.5) / SKY_H;
        for (int x = 0; x < SKY_W; x++) {
            double phi = 2.0 * SKY_PI * (x + 0.5) / SKY_W;
            double d[3] = {sin(theta) * cos(phi), sin(theta) * sin(phi), cos(theta)};
            float c[3];
            if (d[2] < 0.0) {
                c[0] = 0.15f, c[1] = 0.12f, c[2] = 0.09f;
            } else {
                float h = (float)d[2]; /* 0 at the horizon, 1 at the zenith */
                c[0] = 0.6f + (0.15f - 0.6f) * h;
                c[1] = 0.75f + (0.3f - 0.75f) * h;
                c[2] = 1.0f + (0.8f - 1.0f) * h;
            }
            if (d[0] * sun_dir[0] + d[1] * sun_dir[1] + d[2] * sun_dir[2] >= cos_sun)
                c[0] = c[1] = c[2] = SKY_SUN_RADIANCE;
            for (int k = 0; k < 3; k++)
                rgb[k * np + (size_t)y * SKY_W + x] = c[k];
        }
    }
    char err[MCS_ERR_LEN] = "";
    mcs_result r = mcs_exr_write_rgb(path, rgb, SKY_W, SKY_H, MCS_EXR_FLOAT, err);
    free(rgb);
    if (r != MCS_OK) {
        fprintf(stderr, "make_sky: %s: %s\n", path, err);
        return 1;
    }
    return 0;
}
