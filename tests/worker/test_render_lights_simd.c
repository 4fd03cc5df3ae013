/*
 * test_render_lights_simd: test_render_lights.c's checks on the wave loop with SIMD shading
 * ( = wave-simd, set before main runs: every set-up in the file picks it).
 */
#include <stdlib.h>

#include "render.h"

__attribute__((constructor)) static void simd_pick_loop(void)
{
    setenv(RENDER_LOOP_ENV, "wave-simd", 1);
}

#include "test_render_lights.c"
