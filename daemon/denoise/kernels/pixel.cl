/*
 * pixel.cl: the per-pixel kernels of the pipeline (lib/mcs_denoise.h): the discriminator pass
 * and the replication of image pixels into the border padding of work planes.
 *
 * Both take plane indices of the packed frame, its plane stride and pitch, and `origin`, the
 * index of image pixel (0, 0) inside a plane (mcs_denoise_index(geom, 0, 0)).
 */

/* lib/mcs_denoise_filter.c's GUARD_CASCADE_SHARE: the cascade's bound is this share of the
 * cap, 1/√c_min (lib/DENOISE.md "Guard"); a power of two, so the product is exact. */
#define MCS_GUARD_CASCADE_SHARE 0.5f
#define MCS_NO_CAP              FLT_MAX /* lib/mcs_denoise.h MCS_DENOISE_NO_CAP: no guard */

/*
 * Discriminator of test k = gid1 (3 channels): T_c = max(TN · S2T_c, min(TN · VDEN_c, H_c))
 * when cascaded (vden ≥ 0), else TN · S2T_c, with H = C/2 for the guard's cap C (the
 * one-sample bound of the centre's own interval) and H = C = NO_CAP without the guard: the
 * reference's float multiplies and selects, so the same bits.
 * Plane table pl = [tn, (s2t, vden, disc, cap) per test]. gid0 < count enumerates the
 * region's pixels row by row, nx per row, from image pixel (rx0, ry0).
 */
__kernel void mcs_disc(__global float *data, __constant int *pl, long pstride, int pitch,
                       int origin, int rx0, int ry0, int nx, int count)
{
    const int n = (int)get_global_id(0);
    if (n >= count)
        return;
    const int k = (int)get_global_id(1);
    const long i = (long)origin + (long)(ry0 + n / nx) * pitch + rx0 + n % nx;
    const float t = data[(long)pl[0] * pstride + i];
    const int s2t = pl[1 + 4 * k], vden = pl[2 + 4 * k], disc = pl[3 + 4 * k];
    const int cap = pl[4 + 4 * k];
    for (int c = 0; c < 3; c++) {
        const float a = t * data[(long)(s2t + c) * pstride + i];
        float v = a;
        if (vden >= 0) {
            const float d = t * data[(long)(vden + c) * pstride + i];
            const float cc = data[(long)(cap + c) * pstride + i];
            const float h = cc < MCS_NO_CAP ? MCS_GUARD_CASCADE_SHARE * cc : cc;
            const float b = d < h ? d : h;
            v = a > b ? a : b;
        }
        data[(long)(disc + c) * pstride + i] = v;
    }
}

/*
 * Padding cell n < count of the band [bx0, bx0 + bw) × [by0, …) (image coordinates, outside
 * the image) of plane planes[gid1] gets a copy of its clamp-to-edge source pixel. The host
 * launches it over the bands whose sources lie in the rectangle a pass wrote.
 */
__kernel void mcs_pad(__global float *data, __constant int *planes, long pstride, int pitch,
                      int origin, int width, int height, int bx0, int by0, int bw, int count)
{
    const int n = (int)get_global_id(0);
    if (n >= count)
        return;
    const int x = bx0 + n % bw;
    const int y = by0 + n / bw;
    const int sx = clamp(x, 0, width - 1);
    const int sy = clamp(y, 0, height - 1);
    __global float *p = data + (long)planes[get_global_id(1)] * pstride + origin;
    p[(long)y * pitch + x] = p[(long)sy * pitch + sx];
}
