# Tests: every tests/<group>/test_<name>.c is one cmocka executable and one ctest test, labelled
# with its group: unit/ links libmcstat, worker/ also the render worker library (mcsworker),
# kernels/ also the OpenCL denoise engine (mcsdenoise).
# A test that needs something absent exits 77 before cmocka starts (SKIP_RETURN_CODE).
find_package(cmocka REQUIRED)
set(MCSTAT_SANITIZE_TIMEOUT_FACTOR 3) # test timeouts in a sanitizer build

set(MCSTAT_TEST_ENV
    "POCL_CACHE_DIR=${CMAKE_BINARY_DIR}/pocl-cache"
    "MCSTAT_SHARED_DIR=${MCSTAT_SHARED_DIR}"
    "MCSTAT_SOURCE_DIR=${CMAKE_SOURCE_DIR}"
    "MCSTAT_BIN_DIR=${CMAKE_BINARY_DIR}/bin")

add_library(mcstat_test STATIC common/mcs_test.c)
target_include_directories(mcstat_test PUBLIC common ${CMOCKA_INCLUDE_DIR})
target_link_libraries(mcstat_test PUBLIC mcstat ${CMOCKA_LIBRARIES})

# mcs_add_test(<name> SOURCES <files...> [LIBS <targets...>] [LABELS <labels...>] [TIMEOUT s])
function(mcs_add_test name)
  cmake_parse_arguments(T "" "TIMEOUT" "SOURCES;LIBS;LABELS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE mcstat_test ${T_LIBS})
  add_test(NAME ${name} COMMAND ${name})
  if(NOT T_TIMEOUT)
    set(T_TIMEOUT 300)
  endif()
  if(MCSTAT_SANITIZE) # ASan + UBSan run the numerical tests 3-10x slower
    math(EXPR T_TIMEOUT "${T_TIMEOUT} * ${MCSTAT_SANITIZE_TIMEOUT_FACTOR}")
  endif()
  set_tests_properties(${name} PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT ${T_TIMEOUT}
                       ENVIRONMENT "${MCSTAT_TEST_ENV}" LABELS "${T_LABELS}")
endfunction()

# mcs_add_test_group(<dir> <label> [extra link targets...])
function(mcs_add_test_group dir label)
  file(GLOB srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/test_*.c)
  foreach(src ${srcs})
    get_filename_component(name ${src} NAME_WE)
    mcs_add_test(${name} SOURCES ${src} LIBS ${ARGN} LABELS ${label})
  endforeach()
endfunction()

mcs_add_test_group(unit unit)
mcs_add_test_group(proto proto)
if(TARGET mcsworker)
  mcs_add_test_group(worker worker mcsworker)
endif()
if(TARGET mcsdenoise)
  mcs_add_test_group(kernels kernels mcsdenoise)
endif()
# e2e/: whole programs (mcstat, mcstat-render, mcstat-denoise, mcstatd, mcstat-worker) run as
# processes from MCSTAT_BIN_DIR on loopback and temporary Unix sockets.
mcs_add_test_group(e2e e2e)

# Generated scene assets are rebuilt by their generators and must decode to the committed
# files' pixels (the compressed bytes may differ between zlib builds).
add_executable(make_sky scenes/envsphere/make_sky.c)
target_link_libraries(make_sky PRIVATE mcstat)
add_test(NAME test_asset_sky
         COMMAND sh -c "$<TARGET_FILE:make_sky> \"$1\" && $<TARGET_FILE:make_sky> --compare \"$1\" \"$2\""
                 sh ${CMAKE_CURRENT_BINARY_DIR}/sky.exr ${CMAKE_CURRENT_SOURCE_DIR}/scenes/envsphere/sky.exr)
set_tests_properties(test_asset_sky PROPERTIES LABELS unit)

# Long renders: left out of CI's sanitizer run (ctest -LE long).
foreach(name test_render_cornell test_render_cornell_single)
  if(TEST ${name})
    get_test_property(${name} LABELS labels)
    set_tests_properties(${name} PROPERTIES LABELS "${labels};long")
  endif()
endforeach()

if(MCSTAT_BENCH)
  add_subdirectory(bench)
endif()

