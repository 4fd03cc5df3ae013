# client/worker: the render worker. mcsworker is a static library of every client/worker/*.c
# except the *_main.c entry points (scene loader, textures, PLY, BSDFs, lights, camera, Embree
# scene, integrator, tiles), shared by mcstat-render and the worker tests.
file(GLOB MCSWORKER_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.c)
list(FILTER MCSWORKER_SOURCES EXCLUDE REGEX "_main\\.c$")
add_library(mcsworker STATIC ${MCSWORKER_SOURCES})
target_include_directories(mcsworker PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(mcsworker PUBLIC mcstat embree PkgConfig::STB PkgConfig::XXHASH Threads::Threads
                      OpenMP::OpenMP_C m)

# mcstat-render: `mcstat render` runs it git-style (DESIGN.md).
add_executable(mcstat-render ${CMAKE_CURRENT_SOURCE_DIR}/render_main.c)
target_link_libraries(mcstat-render PRIVATE mcsworker)

# mcstat-worker: the networked render worker; `mcstat worker` runs it git-style.
add_executable(mcstat-worker ${CMAKE_CURRENT_SOURCE_DIR}/worker_main.c)
target_link_libraries(mcstat-worker PRIVATE mcsworker)
