/*
 * render_test: helpers shared by the render tests (tests/worker/test_render_*.c).
 *
 * A struct render_test_job is a loaded scene plus its render set-up (Embree scene, lights,
 * camera, layout), opened from a file or from scene text in memory; render_test_frame renders
 * one sample range of the whole frame into fresh accumulators. Header-only (static functions):
 * each test is its own executable.
 */
#ifndef MCS_RENDER_TEST_H
#define MCS_RENDER_TEST_H

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "mcs_layout.h"
#include "mcs_stats.h"
#include "mcs_test.h"
#include "render.h"
#include "scene.h"

#define RENDER_TEST_PATH_MAX 4096 /* bytes of a scene path */

/*
 * Sanitizer builds run ~10× slower: statistical tests divide their sample counts by this (their
 * bounds come from the measured variances, so they stay valid, only less sharp).
 */
#if defined(__SANITIZE_ADDRESS__)
#define RENDER_TEST_WORK_DIV 8
#else
#define RENDER_TEST_WORK_DIV 1
#endif
#define RENDER_TEST_NS 1e-9 /* seconds per nanosecond */

struct render_test_job {
    struct scene *sc;
    struct render_setup rs;
    struct mcs_layout layout;
};

static inline double render_test_seconds(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + (double)ts.tv_nsec * RENDER_TEST_NS;
}

/* Set up a loaded scene; w = h = 0 keeps the scene's film, maxdepth < 0 the scene's depth. */
static inline void render_test_setup(struct render_test_job *j, uint32_t w, uint32_t h,
                                     int32_t maxdepth, uint64_t seed, const char *layout)
{
    assert_int_equal(mcs_layout_from_name(layout, &j->layout), MCS_OK);
    struct render_params p = {.width = w,
                              .height = h,
                              .maxdepth = maxdepth,
                              .seed = seed,
                              .layout = &j->layout,
                              .build_threads = 0,
                              .select = LIGHTS_SELECT_POWER};
    char err[MCS_ERR_LEN] = "";
    mcs_result r = render_setup_init(&j->rs, j->sc, &p, err);
    if (r != MCS_OK)
        fail_msg("render set-up failed: %s (%s)", err, mcs_strerror(r));
}

/* Open tests/scenes/<rel> of the source tree. */
static inline void render_test_open(struct render_test_job *j, const char *rel, uint32_t w,
                                    uint32_t h, int32_t maxdepth, uint64_t seed, const char *layout)
{
    char path[RENDER_TEST_PATH_MAX], err[SCENE_ERR_LEN] = "";
    snprintf(path, sizeof path, "%s/tests/scenes/%s", mcs_test_source_dir(), rel);
    memset(j, 0, sizeof *j);
    mcs_result r = scene_load(path, &j->sc, err);
    if (r != MCS_OK)
        fail_msg("loading %s: %s", path, err);
    render_test_setup(j, w, h, maxdepth, seed, layout);
}

/* Open scene text held in memory. */
static inline void render_test_open_text(struct render_test_job *j, const char *text, uint32_t w,
                                         uint32_t h, int32_t maxdepth, uint64_t seed,
                                         const char *layout)
{
    char err[SCENE_ERR_LEN] = "";
    memset(j, 0, sizeof *j);
    mcs_result r = scene_load_memory(text, strlen(text), "memory.pbrt", NULL, &j->sc, err);
    if (r != MCS_OK)
        fail_msg("loading scene text: %s\n%s", err, text);
    render_test_setup(j, w, h, maxdepth, seed, layout);
}

static inline void render_test_close(struct render_test_job *j)
{
    render_setup_fini(&j->rs);
    scene_destroy(&j->sc);
}

/* Render samples [first, first + count) of every pixel into *st (initialised here). */
static inline void render_test_frame(struct render_test_job *j, uint32_t first, uint32_t count,
                                     uint32_t threads, uint32_t tile, struct mcs_stats *st,
                                     struct render_counters *cnt)
{
    assert_int_equal(
        mcs_stats_init(st, &j->layout, j->rs.job.camera.width, j->rs.job.camera.height), MCS_OK);
    struct render_options o = {.threads = threads, .tile_size = tile};
    assert_int_equal(render_frame(&j->rs.job, first, count, &o, st, cnt), MCS_OK);
}

#endif
