# Tests: every tests/unit/test_<module>.c is one cmocka executable and one ctest test.
# A test that needs something absent exits 77 before cmocka starts (SKIP_RETURN_CODE).
find_package(cmocka REQUIRED)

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
  set_tests_properties(${name} PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT ${T_TIMEOUT}
                       ENVIRONMENT "${MCSTAT_TEST_ENV}" LABELS "${T_LABELS}")
endfunction()

file(GLOB MCSTAT_UNIT_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/unit/test_*.c)
foreach(src ${MCSTAT_UNIT_TESTS})
  get_filename_component(name ${src} NAME_WE)
  mcs_add_test(${name} SOURCES ${src} LABELS unit)
endforeach()

if(MCSTAT_BENCH)
  add_subdirectory(bench)
endif()
