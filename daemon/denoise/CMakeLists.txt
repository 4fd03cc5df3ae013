# daemon/denoise: the OpenCL denoise engine (library mcsdenoise) and the offline CLI
# mcstat-denoise. OpenCL appears nowhere else in the project (DESIGN.md).
#
# The kernels in kernels/ (*.cl) are embedded at build time with their SHA-256 by embed_cl.cmake
# (x264's oclobj.h idea); the list below is the program's concatenation order, helpers first.
set(MCS_CL_FILES common.cl filter.cl pixel.cl)

set(MCS_CL_PATHS "")
foreach(f ${MCS_CL_FILES})
  list(APPEND MCS_CL_PATHS ${CMAKE_CURRENT_SOURCE_DIR}/kernels/${f})
endforeach()
set(MCS_CL_GEN ${CMAKE_CURRENT_BINARY_DIR}/cl_sources.c)
string(REPLACE ";" "\\;" MCS_CL_FILES_ARG "${MCS_CL_FILES}")
add_custom_command(
  OUTPUT ${MCS_CL_GEN}
  COMMAND ${CMAKE_COMMAND} -DOUT=${MCS_CL_GEN} -DDIR=${CMAKE_CURRENT_SOURCE_DIR}/kernels
          -DFILES=${MCS_CL_FILES_ARG} -P ${CMAKE_CURRENT_SOURCE_DIR}/embed_cl.cmake
  DEPENDS ${MCS_CL_PATHS} ${CMAKE_CURRENT_SOURCE_DIR}/embed_cl.cmake
  COMMENT "Embedding OpenCL kernels with their hash"
  VERBATIM)

add_library(mcsdenoise STATIC cl_runtime.c cl_kernels.c engine.c ${MCS_CL_GEN})
target_include_directories(mcsdenoise PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(mcsdenoise PUBLIC mcstat OpenCL::OpenCL Threads::Threads m)

add_executable(mcstat-denoise denoise_main.c)
target_link_libraries(mcstat-denoise PRIVATE mcsdenoise)
