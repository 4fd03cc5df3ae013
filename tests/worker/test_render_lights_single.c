/*
 * test_render_lights_single: test_render_lights.c's checks on the single-ray reference loop
 * ($RENDER_LOOP_ENV = single, set before main runs: every set-up in the file picks it; the
 * default loop, wave-simd, runs them in test_render_lights.c; the wave loop has the reference's
 * bits).
 */
#include <stdlib.h>

#include "render.h"

__attribute__((constructor)) static void single_pick_loop(void)
{
    setenv(RENDER_LOOP_ENV, "single", 1);
}

#include "test_render_lights.c"
