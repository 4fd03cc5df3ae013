/*
 * vecmath: small value types of the render worker: 3-vectors (float) and 4×4 transforms
 * (double, row-major, acting on column vectors: p' = M·p).
 *
 * Everything is static inline and allocation-free. Conventions follow pbrt-v3: points and
 * vectors transform with M, normals with the inverse transpose.
 */
#ifndef MCS_WORKER_VECMATH_H
#define MCS_WORKER_VECMATH_H

#include <math.h>
#include <stdbool.h>

#define VM_PI 3.14159265358979323846
#define VM_INV_PI 0.31830988618379067154
#define VM_INV_2PI 0.15915494309189533577
#define VM_INV_4PI 0.07957747154594766788

struct vec3 {
    float x, y, z;
};

struct vec2 {
    float x, y;
};

static inline struct vec3 v3(float x, float y, float z)
{
    struct vec3 r = {x, y, z};
    return r;
}
static inline struct vec3 v3_add(struct vec3 a, struct vec3 b)
{
    return v3(a.x + b.x, a.y + b.y, a.z + b.z);
}
static inline struct vec3 v3_sub(struct vec3 a, struct vec3 b)
{
    return v3(a.x - b.x, a.y - b.y, a.z - b.z);
}
static inline struct vec3 v3_mul(struct vec3 a, struct vec3 b)
{
    return v3(a.x * b.x, a.y * b.y, a.z * b.z);
}
static inline struct vec3 v3_scale(struct vec3 a, float s)
{
    return v3(a.x * s, a.y * s, a.z * s);
}
static inline struct vec3 v3_neg(struct vec3 a)
{
    return v3(-a.x, -a.y, -a.z);
}
static inline float v3_dot(struct vec3 a, struct vec3 b)
{
    return a.x * b.x + a.y * b.y + a.z * b.z;
}
static inline struct vec3 v3_cross(struct vec3 a, struct vec3 b)
{
    return v3(a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x);
}
static inline float v3_length(struct vec3 a)
{
    return sqrtf(v3_dot(a, a));
}
/** a/|a|; the zero vector stays zero. */
static inline struct vec3 v3_normalize(struct vec3 a)
{
    float len = v3_length(a);
    return len > 0.0f ? v3_scale(a, 1.0f / len) : a;
}
static inline float v3_max_component(struct vec3 a)
{
    return fmaxf(a.x, fmaxf(a.y, a.z));
}
static inline bool v3_is_black(struct vec3 a)
{
    return a.x == 0.0f && a.y == 0.0f && a.z == 0.0f;
}
static inline float v3_luminance(struct vec3 a)
{
    return 0.2126f * a.x + 0.7152f * a.y + 0.0722f * a.z;
}
static inline struct vec3 v3_lerp(float t, struct vec3 a, struct vec3 b)
{
    return v3_add(v3_scale(a, 1.0f - t), v3_scale(b, t));
}
/** n flipped to lie in the hemisphere of v. */
static inline struct vec3 v3_face_forward(struct vec3 n, struct vec3 v)
{
    return v3_dot(n, v) < 0.0f ? v3_neg(n) : n;
}

/** An orthonormal basis (s, t, n) around unit n (Duff et al. 2017, branchless). */
static inline void v3_basis(struct vec3 n, struct vec3 *s, struct vec3 *t)
{
    float sign = copysignf(1.0f, n.z);
    float a = -1.0f / (sign + n.z);
    float b = n.x * n.y * a;
    *s = v3(1.0f + sign * n.x * n.x * a, sign * b, -sign * n.x);
    *t = v3(b, sign + n.y * n.y * a, -n.y);
}

struct mat4 {
    double m[4][4]; /* row-major: m[row][col] */
};

static inline struct mat4 m4_identity(void)
{
    struct mat4 r = {{{1, 0, 0, 0}, {0, 1, 0, 0}, {0, 0, 1, 0}, {0, 0, 0, 1}}};
    return r;
}

static inline struct mat4 m4_mul(const struct mat4 *a, const struct mat4 *b)
{
    struct mat4 r;
    for (int i = 0; i < 4; i++)
        for (int j = 0; j < 4; j++)
            r.m[i][j] = a->m[i][0] * b->m[0][j] + a->m[i][1] * b->m[1][j] +
                        a->m[i][2] * b->m[2][j] + a->m[i][3] * b->m[3][j];
    return r;
}

static inline struct mat4 m4_transpose(const struct mat4 *a)
{
    struct mat4 r;
    for (int i = 0; i < 4; i++)
        for (int j = 0; j < 4; j++)
            r.m[i][j] = a->m[j][i];
    return r;
}

/** Inverse by Gauss-Jordan elimination with partial pivoting; false when singular. */
static inline bool m4_inverse(const struct mat4 *a, struct mat4 *out)
{
    double w[4][8];
    for (int i = 0; i < 4; i++)
        for (int j = 0; j < 4; j++) {
            w[i][j] = a->m[i][j];
            w[i][j + 4] = i == j ? 1.0 : 0.0;
        }
    for (int c = 0; c < 4; c++) {
        int piv = c;
        for (int r = c + 1; r < 4; r++)
            if (fabs(w[r][c]) > fabs(w[piv][c]))
                piv = r;
        if (w[piv][c] == 0.0 || !isfinite(w[piv][c]))
            return false;
        if (piv != c)
            for (int j = 0; j < 8; j++) {
                double t = w[c][j];
                w[c][j] = w[piv][j];
                w[piv][j] = t;
            }
        double inv = 1.0 / w[c][c];
        for (int j = 0; j < 8; j++)
            w[c][j] *= inv;
        for (int r = 0; r < 4; r++) {
            if (r == c)
                continue;
            double f = w[r][c];
            for (int j = 0; j < 8; j++)
                w[r][j] -= f * w[c][j];
        }
    }
    for (int i = 0; i < 4; i++)
        for (int j = 0; j < 4; j++)
            out->m[i][j] = w[i][j + 4];
    return true;
}

static inline struct mat4 m4_translate(double x, double y, double z)
{
    struct mat4 r = m4_identity();
    r.m[0][3] = x;
    r.m[1][3] = y;
    r.m[2][3] = z;
    return r;
}

static inline struct mat4 m4_scale(double x, double y, double z)
{
    struct mat4 r = m4_identity();
    r.m[0][0] = x;
    r.m[1][1] = y;
    r.m[2][2] = z;
    return r;
}

/** Rotation by `degrees` about axis (x, y, z), as pbrt-v3's Rotate. */
static inline struct mat4 m4_rotate(double degrees, double x, double y, double z)
{
    double len = sqrt(x * x + y * y + z * z);
    struct mat4 r = m4_identity();
    if (len == 0.0)
        return r;
    x /= len;
    y /= len;
    z /= len;
    double th = degrees * VM_PI / 180.0, s = sin(th), c = cos(th);
    r.m[0][0] = x * x + (1 - x * x) * c;
    r.m[0][1] = x * y * (1 - c) - z * s;
    r.m[0][2] = x * z * (1 - c) + y * s;
    r.m[1][0] = x * y * (1 - c) + z * s;
    r.m[1][1] = y * y + (1 - y * y) * c;
    r.m[1][2] = y * z * (1 - c) - x * s;
    r.m[2][0] = x * z * (1 - c) - y * s;
    r.m[2][1] = y * z * (1 - c) + x * s;
    r.m[2][2] = z * z + (1 - z * z) * c;
    return r;
}

static inline struct vec3 m4_point(const struct mat4 *a, struct vec3 p)
{
    double x = a->m[0][0] * p.x + a->m[0][1] * p.y + a->m[0][2] * p.z + a->m[0][3];
    double y = a->m[1][0] * p.x + a->m[1][1] * p.y + a->m[1][2] * p.z + a->m[1][3];
    double z = a->m[2][0] * p.x + a->m[2][1] * p.y + a->m[2][2] * p.z + a->m[2][3];
    double w = a->m[3][0] * p.x + a->m[3][1] * p.y + a->m[3][2] * p.z + a->m[3][3];
    if (w != 1.0 && w != 0.0)
        return v3((float)(x / w), (float)(y / w), (float)(z / w));
    return v3((float)x, (float)y, (float)z);
}

static inline struct vec3 m4_vector(const struct mat4 *a, struct vec3 v)
{
    return v3((float)(a->m[0][0] * v.x + a->m[0][1] * v.y + a->m[0][2] * v.z),
              (float)(a->m[1][0] * v.x + a->m[1][1] * v.y + a->m[1][2] * v.z),
              (float)(a->m[2][0] * v.x + a->m[2][1] * v.y + a->m[2][2] * v.z));
}

/** Transform a normal by the inverse `inv` of the point transform (n' = inv^T · n). */
static inline struct vec3 m4_normal(const struct mat4 *inv, struct vec3 n)
{
    return v3((float)(inv->m[0][0] * n.x + inv->m[1][0] * n.y + inv->m[2][0] * n.z),
              (float)(inv->m[0][1] * n.x + inv->m[1][1] * n.y + inv->m[2][1] * n.z),
              (float)(inv->m[0][2] * n.x + inv->m[1][2] * n.y + inv->m[2][2] * n.z));
}

#endif
