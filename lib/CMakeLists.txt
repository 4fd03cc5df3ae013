# libmcstat: statistics, layouts, EXR I/O, reference denoiser, metrics, quantiles.
# No Embree, no OpenCL, no sockets here (DESIGN.md). One .c per concept; every lib/*.c is part
# of the library.
file(GLOB MCSTAT_LIB_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.c)
add_library(mcstat STATIC ${MCSTAT_LIB_SOURCES})
target_include_directories(mcstat PUBLIC ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_SOURCE_DIR}/proto)
# stb (PNG previews, mcs_png): public so tests can decode what it writes with stb_image.
target_link_libraries(mcstat PUBLIC m PkgConfig::STB PRIVATE OpenEXR::OpenEXRCore OpenMP::OpenMP_C
                      PkgConfig::XXHASH PkgConfig::ZSTD)
target_compile_definitions(mcstat PUBLIC MCSTAT_VERSION="${PROJECT_VERSION}")
