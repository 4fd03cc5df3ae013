/*
 * scene: a loaded pbrt-v3 scene (the subset of ../shared/scenes/README.md), in world space.
 *
 * scene_load() parses the .pbrt file (and its Includes, PLY meshes and image files) into one
 * `struct scene` that owns every array it points to; scene_destroy() frees it all. After
 * loading the scene is read-only: any number of render threads may read it concurrently.
 *
 * Everything is already in world space: mesh positions and normals are transformed, spheres carry
 * their object-to-world matrix, lights their world positions/directions. Units are pbrt's: scene
 * units for lengths, degrees only where a field name ends in _deg, radiometric quantities in
 * linear RGB exactly as given in the file times its "scale" parameter.
 *
 * Conventions copied from pbrt-v3 (the renderer must follow them or images come out wrong):
 *  - Camera: left-handed; the camera looks down +z, +y is up, +x is right in the image. A
 *    continuous raster position (px, py), (0, 0) = top-left corner of the image, x right, y down,
 *    maps to screen space
 *        sx = sw[0] + (px / xres)·(sw[1] − sw[0]),   sy = sw[3] − (py / yres)·(sw[3] − sw[2])
 *    with sw = camera.screen_window, then to the camera-space direction
 *        d = (sx·tan(fov/2), sy·tan(fov/2), 1)
 *    and the world ray is origin camera_to_world·(0,0,0), direction normalize(camera_to_world·d).
 *    The default screen window is [−a, a]×[−1, 1] for a = xres/yres ≥ 1, else [−1, 1]×[−1/a, 1/a]:
 *    fov spans the *shorter* image axis (staircase is portrait).
 *  - Triangles: the geometric normal is ng = normalize(cross(p0 − p2, p1 − p2)); if the mesh has
 *    per-vertex normals, ng is flipped to the side of the interpolated shading normal; otherwise
 *    it is negated when mesh->flip_normal. Diffuse area lights emit only where dot(ng, w) > 0
 *    (w towards the viewer) unless two_sided.
 *  - Spheres: outward normals, negated when sphere->reverse_orientation.
 *  - UVs: a triangle without uvs uses (0,0), (1,0), (1,1) at its vertices 0, 1, 2; a sphere's
 *    (u, v) = (φ/2π, 1 − θ/π) in object space with φ = atan2(y, x) in [0, 2π) and
 *    θ = acos(z/r), so v = 0 at z = −r (pbrt-v3's full sphere).
 *  - Roughness: when a material's remap_roughness is true the renderer maps the given value with
 *    pbrt-v3's TrowbridgeReitzDistribution::RoughnessToAlpha; otherwise it is α directly.
 */
#ifndef MCS_WORKER_SCENE_H
#define MCS_WORKER_SCENE_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "mcs_result.h"
#include "texture.h"
#include "vecmath.h"

/** Size of scene_load's error buffer (paths plus "file:line:column: error: ..."). */
#define SCENE_ERR_LEN 1024

/* pbrt-v3 defaults (core/api.cpp and the plugin Create functions). */
#define SCENE_DEFAULT_MAXDEPTH 5     /* Integrator "maxdepth" */
#define SCENE_DEFAULT_SPP      16    /* Sampler "pixelsamples" */
#define SCENE_DEFAULT_XRES     1280  /* Film "xresolution", pixels */
#define SCENE_DEFAULT_YRES     720   /* Film "yresolution", pixels */
#define SCENE_DEFAULT_FOV_DEG  90.0f /* Camera "fov" */
#define SCENE_DEFAULT_FILENAME "pbrt.exr"

/* ---------------------------------------------------------------------------------------------
 * Camera, film, integrator
 */

struct scene_camera {
    struct mat4 camera_to_world; /* inverse of the CTM at the Camera directive */
    struct mat4 world_to_camera; /* the CTM at the Camera directive (Transform/LookAt) */
    float fov_deg;               /* full field of view across the shorter image axis, degrees */
    float screen_window[4];      /* xmin, xmax, ymin, ymax in screen space (see file header) */
};

struct scene_film {
    int xres;       /* pixels, ≥ 1 */
    int yres;       /* pixels, ≥ 1 */
    float scale;    /* "scale": multiplies every sample (DESIGN.md "Samples"), default 1 */
    char *filename; /* "filename" as given (informational), owned, never NULL */
};

struct scene_integrator {
    char *name;   /* "path", "bdpt", ... (informational: every type renders as a path tracer) */
    int maxdepth; /* "maxdepth", default SCENE_DEFAULT_MAXDEPTH */
    int spp;      /* Sampler "pixelsamples" (informational), default SCENE_DEFAULT_SPP */
};

/* ---------------------------------------------------------------------------------------------
 * Materials. Every parameter holds pbrt-v3's default when the file does not give it; parameters
 * a type does not use keep these neutral defaults and must be ignored.
 */

enum scene_material_type {
    SCENE_MATERIAL_MATTE = 0,     /* kd, sigma (Oren-Nayar σ in degrees; 0 = Lambert) */
    SCENE_MATERIAL_PLASTIC = 1,   /* kd, ks, uroughness = vroughness ("roughness"), remap */
    SCENE_MATERIAL_METAL = 2,     /* eta (rgb), k (rgb), uroughness, vroughness, remap */
    SCENE_MATERIAL_GLASS = 3,     /* kr, kt, index, uroughness, vroughness, remap */
    SCENE_MATERIAL_MIRROR = 4,    /* kr */
    SCENE_MATERIAL_SUBSTRATE = 5, /* kd, ks, uroughness, vroughness, remap */
    SCENE_MATERIAL_UBER = 6, /* kd, ks, kr, kt, index, uroughness, vroughness, opacity, remap */
};

/* pbrt-v3 material defaults. */
#define SCENE_MATTE_KD            0.5f
#define SCENE_PLASTIC_KD          0.25f
#define SCENE_PLASTIC_KS          0.25f
#define SCENE_PLASTIC_ROUGHNESS   0.1f
#define SCENE_METAL_ROUGHNESS     0.01f
#define SCENE_GLASS_INDEX         1.5f
#define SCENE_MIRROR_KR           0.9f
#define SCENE_SUBSTRATE_KD        0.5f
#define SCENE_SUBSTRATE_KS        0.5f
#define SCENE_SUBSTRATE_ROUGHNESS 0.1f
#define SCENE_UBER_KD             0.25f
#define SCENE_UBER_KS             0.25f
#define SCENE_UBER_ROUGHNESS      0.1f
/* pbrt-v3's metal default is copper (spectral CopperN/CopperK); these are its RGB reductions. */
#define SCENE_COPPER_ETA_R 0.200438f
#define SCENE_COPPER_ETA_G 0.924033f
#define SCENE_COPPER_ETA_B 1.10221f
#define SCENE_COPPER_K_R   3.91295f
#define SCENE_COPPER_K_G   2.45285f
#define SCENE_COPPER_K_B   2.14219f

struct scene_material {
    enum scene_material_type type;
    char *name;                     /* MakeNamedMaterial name, owned; NULL for an anonymous one */
    struct texture_ref kd;          /* diffuse reflectance */
    struct texture_ref ks;          /* specular/glossy reflectance (plastic, substrate, uber) */
    struct texture_ref kr;          /* specular reflection (glass 1, mirror 0.9, uber 0) */
    struct texture_ref kt;          /* specular transmission (glass 1, uber 0) */
    struct texture_ref opacity;     /* uber only, default 1 */
    struct texture_ref eta;         /* metal: conductor index of refraction per channel */
    struct texture_ref k;           /* metal: absorption coefficient per channel */
    struct texture_fref index;      /* dielectric IOR ("index" or float "eta"): glass, uber 1.5 */
    struct texture_fref uroughness; /* roughness along u (see remap_roughness) */
    struct texture_fref vroughness; /* roughness along v */
    struct texture_fref sigma;      /* matte: Oren-Nayar σ, degrees, default 0 */
    bool remap_roughness;           /* "remaproughness", default true */
    bool has_bumpmap;               /* "bumpmap" was given and is ignored (warned at load) */
};

/* ---------------------------------------------------------------------------------------------
 * Shapes. Area emission is a property of the shape (pbrt-v3 AreaLightSource "diffuse").
 */

struct scene_emission {
    bool present;   /* the shape is an emitter */
    bool two_sided; /* "twosided", default false: emit only on the normal's side */
    struct vec3 L;  /* emitted radiance ("L" × "scale"), W/(m²·sr) in linear RGB */
};

/** A triangle mesh (trianglemesh or plymesh), transformed to world space at load time. */
struct scene_mesh {
    uint32_t num_vertices;
    uint32_t num_triangles;
    struct vec3 *positions; /* num_vertices world-space points, owned. One extra zeroed element
                               is allocated after the last so Embree may share the buffer
                               (it reads 16 bytes for a float3 vertex) */
    struct vec3 *normals;   /* NULL, or num_vertices world-space unit shading normals, owned */
    struct vec2 *uvs;       /* NULL, or num_vertices (u, v), owned */
    uint32_t *indices;      /* 3·num_triangles vertex indices, each < num_vertices, owned */
    uint32_t material;      /* index into scene->materials */
    struct scene_emission emission;
    bool reverse_orientation; /* ReverseOrientation was in effect */
    bool swaps_handedness;    /* the object-to-world transform has a negative determinant */
    bool flip_normal;         /* reverse_orientation XOR swaps_handedness: negate ng when the
                                 mesh has no normals (see file header) */
};

/** A full sphere of radius `radius` about the object-space origin (partial spheres: zmin,
 *  zmax, phimax are honoured by pbrt-v3; we warn and load the full sphere). */
struct scene_sphere {
    struct mat4 object_to_world; /* CTM at the Shape directive */
    struct mat4 world_to_object;
    float radius;       /* object space, "radius", default 1 */
    struct vec3 center; /* world-space centre (object_to_world applied to the origin) */
    float world_radius; /* world-space radius; exact only when `uniform` */
    bool uniform;       /* object_to_world is a similarity (rotation/translation/uniform
                           scale): center + world_radius describe the sphere exactly;
                           otherwise intersect in object space */
    uint32_t material;  /* index into scene->materials */
    struct scene_emission emission;
    bool reverse_orientation; /* normals point inward */
};

/* ---------------------------------------------------------------------------------------------
 * Lights (area lights are scene_emission on shapes).
 */

enum scene_light_type {
    SCENE_LIGHT_POINT = 0,
    SCENE_LIGHT_SPOT = 1,
    SCENE_LIGHT_DISTANT = 2,
    SCENE_LIGHT_INFINITE = 3,
};

#define SCENE_SPOT_CONEANGLE_DEG 30.0f /* pbrt-v3 default "coneangle" */
#define SCENE_SPOT_CONEDELTA_DEG 5.0f  /* pbrt-v3 default "conedelta" */

struct scene_light {
    enum scene_light_type type;
    union {
        struct {
            struct vec3 position; /* world space: CTM·from */
            struct vec3 I;        /* radiant intensity "I" × "scale", W/sr in linear RGB */
        } point;
        struct {
            struct vec3 position;    /* world space: CTM·from */
            struct vec3 direction;   /* unit world-space cone axis, towards CTM·to */
            struct vec3 I;           /* intensity on the axis, "I" × "scale", W/sr */
            float coneangle_deg;     /* total half-angle of the cone */
            float conedelta_deg;     /* width of the falloff band inside it */
            float cos_total_width;   /* cos(coneangle) */
            float cos_falloff_start; /* cos(coneangle − conedelta); pbrt-v3 falloff between the
                                        two is ((cosθ − cos_total)/(cos_start − cos_total))⁴ */
        } spot;
        struct {
            struct vec3 direction; /* unit world-space vector *towards* the light: CTM·(from−to) */
            struct vec3 L;         /* radiance "L" × "scale" (irradiance on a facing surface) */
        } distant;
        struct {
            struct mat4 light_to_world; /* CTM at the LightSource directive */
            struct mat4 world_to_light;
            /* L: "L" × "scale", the constant radiance, or the map's multiplier when env_map
             * is not NULL. env_map: NULL or the lat-long map (linear RGB, owned); in light
             * space (s, t) = (φ/2π, θ/π) and row 0 is +z: look it up with
             * texture_image_lookup_latlong. An 8-bit map is taken as linear, as pbrt-v3 (its
             * InfiniteAreaLight applies no sRGB decode). */
            struct vec3 L;
            struct texture_image *env_map;
            int nsamples; /* "nsamples" (informational) */
        } infinite;
    };
};

/* ---------------------------------------------------------------------------------------------
 * The scene
 */

/** What the scene uses, so the renderer builds only that (issue 3, item 2). */
enum scene_flag {
    SCENE_HAS_AREA_LIGHTS = 1u << 0,    /* some shape has emission */
    SCENE_HAS_INFINITE_LIGHT = 1u << 1, /* an infinite light (constant or mapped) */
    SCENE_HAS_ENV_MAP = 1u << 2,        /* an infinite light with env_map: build its sampling
                                           tables */
    SCENE_HAS_DELTA_LIGHTS = 1u << 3,   /* point, spot or distant lights */
    SCENE_HAS_SPHERES = 1u << 4,        /* num_spheres > 0 */
    SCENE_HAS_TEXTURES = 1u << 5,       /* some material parameter is a texture: uvs needed */
    SCENE_HAS_SPECULAR = 1u << 6,       /* some material is smooth glass or mirror */
    SCENE_HAS_TWO_SIDED_EMITTERS = 1u << 7,
};

/** A file the loader opened: the entry file, Includes, PLY meshes, images (open order). */
struct scene_file {
    char *path; /* as opened (the naming file's directory + the name written in the scene), owned */
};

struct scene {
    char *path; /* the entry file as given to scene_load, owned */
    struct scene_file *files; /* num_files, in the order the loader opened them, owned */
    uint32_t num_files;
    struct scene_camera camera;
    struct scene_film film;
    struct scene_integrator integrator;

    struct scene_mesh *meshes; /* num_meshes, owned */
    uint32_t num_meshes;
    struct scene_sphere *spheres; /* num_spheres, owned */
    uint32_t num_spheres;
    struct scene_material *materials; /* num_materials ≥ 1, owned; materials[0] is pbrt-v3's
                                         default (matte, Kd 0.5) for shapes before any Material */
    uint32_t num_materials;
    struct texture *textures; /* num_textures, owned (see texture.h) */
    uint32_t num_textures;
    struct scene_light *lights; /* num_lights point/spot/distant/infinite, owned */
    uint32_t num_lights;

    uint64_t num_triangles;     /* sum of num_triangles over the meshes */
    uint32_t num_area_emitters; /* meshes + spheres with emission.present */
    uint32_t flags;             /* enum scene_flag bits */
    uint32_t num_warnings;      /* warnings printed while loading */
};

/**
 * Load the scene at `path` (a .pbrt file). Includes, PLY files and images are resolved relative
 * to the directory of the file that names them. Warnings (unsupported directives, parameters,
 * shapes, materials) go to mcs_log_warn, one per occurrence, as "file:line: ..." (after mcs_log's
 * "warning:" prefix).
 *
 * On success *out is the caller's (scene_destroy) and MCS_OK is returned. On failure *out is
 * NULL, nothing needs freeing, and err (SCENE_ERR_LEN bytes, may be NULL) holds one line
 * "file:line:column: error: ...". Errors: MCS_ERR_SCENE_SYNTAX (lexing/parsing),
 * MCS_ERR_SCENE_SEMANTIC (bad values, unbalanced Attribute/Transform blocks, missing WorldEnd,
 * unknown named material or texture), MCS_ERR_NOT_FOUND (a missing file), MCS_ERR_TOO_BIG (a
 * size cap), MCS_ERR_FILE_FORMAT / MCS_ERR_FILE_CORRUPT (PLY or image), MCS_ERR_OUT_OF_MEMORY,
 * MCS_ERR_INVALID_ARGUMENT (NULL path or out).
 */
mcs_result scene_load(const char *path, struct scene **out, char *err);

/**
 * As scene_load, from `len` bytes of scene text in memory. `name` is the file name used in
 * messages; relative Include/plymesh/image paths resolve against `base_dir` (NULL = "."). The
 * text is borrowed for the duration of the call only.
 */
mcs_result scene_load_memory(const char *text, size_t len, const char *name, const char *base_dir,
                             struct scene **out, char *err);

/** Free the scene and everything it owns; sets *s to NULL. NULL and *s == NULL are no-ops. */
void scene_destroy(struct scene **s);

#define SCENE_HASH_PREFIX  "xxh3:"
#define SCENE_HASH_STR_LEN 22 /* "xxh3:" + 16 hex digits + NUL */

/**
 * The content hash of a loaded scene: XXH3-64 over, for every file in sc->files in open order,
 * its name (little-endian u64 length, then the bytes) and its content (little-endian u64
 * length, then the little-endian u64 XXH3-64 of the bytes). The name is the path relative to the
 * entry file's directory (the entry file itself by its base name; a path outside that directory
 * as opened), so a scene directory hashes the same wherever it is mounted. Scene text loaded
 * from memory is not a file: only the files it opens count. The files are read again here
 * (fileio_hash), so a file changed after the load changes the hash. *out gets the hash.
 * Errors: those of fileio_hash (err, SCENE_ERR_LEN bytes, may be NULL, says which file);
 * MCS_ERR_INVALID_ARGUMENT (NULL arguments); MCS_ERR_OUT_OF_MEMORY.
 */
mcs_result scene_content_hash(const struct scene *sc, uint64_t *out, char *err);

/** Format a content hash as "xxh3:" and 16 lower-case hex digits. */
void scene_hash_format(uint64_t hash, char out[SCENE_HASH_STR_LEN]);

#endif
