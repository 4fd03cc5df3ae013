# daemon/denoise: the OpenCL denoise engine (library mcsdenoise) and the offline CLI
# mcstat-denoise. OpenCL appears nowhere else in the project (DESIGN.md).
#
# The kernels in kernels/ (*.cl) are embedded at build time with their SHA-256 by embed_cl.cmake
# (x264's oclobj.h idea); the list below is the program's concatenation order, helpers first.
set(MCS_DN_FILES common.cl filter.cl pixel.cl)

set(MCS_DN_PATHS "")
foreach(f ${MCS_DN_FILES})
  list(APPEND MCS_DN_PATHS ${CMAKE_CURRENT_SOURCE_DIR}/kernels/${f})
endforeach()
set(MCS_DN_GEN ${CMAKE_CURRENT_BINARY_DIR}/dn_sources_embedded.c)
string(REPLACE ";" "\\;" MCS_DN_FILES_ARG "${MCS_DN_FILES}")
add_custom_command(
  OUTPUT ${MCS_DN_GEN}
  COMMAND ${CMAKE_COMMAND} -DOUT=${MCS_DN_GEN} -DDIR=${CMAKE_CURRENT_SOURCE_DIR}/kernels
          -DFILES=${MCS_DN_FILES_ARG} -P ${CMAKE_CURRENT_SOURCE_DIR}/embed_cl.cmake
  DEPENDS ${MCS_DN_PATHS} ${CMAKE_CURRENT_SOURCE_DIR}/embed_cl.cmake
  COMMENT "Embedding OpenCL kernels with their hash"
  VERBATIM)

add_library(mcsdenoise STATIC dn_device.c dn_sources.c dn_kernels.c engine.c ${MCS_DN_GEN})
target_include_directories(mcsdenoise PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(mcsdenoise PUBLIC mcstat OpenCL::OpenCL Threads::Threads m)

add_executable(mcstat-denoise denoise_main.c)
target_link_libraries(mcstat-denoise PRIVATE mcsdenoise)
