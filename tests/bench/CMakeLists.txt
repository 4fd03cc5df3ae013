# Benchmarks (-DMCSTAT_BENCH=ON; never registered with ctest, so never in the default test run).
# Every tests/bench/bench_<name>.c becomes the executable bin/bench_<name>, linked with
# libmcstat and with the component libraries listed for it below. A benchmark whose component
# library is absent from this build is skipped with a message (like tests/CMakeLists.txt's
# mcs_add_test_group). Every benchmark also links mcs_bench (mcs_bench.h: clocks, medians, the
# run-count argument), so none of them carries its own copy. `cmake --build B --target mcs_benches` builds all of them;
# `cmake --build B --target run_bench_<name>` builds and runs one. Figures go to RESULTS.md.

add_custom_target(mcs_benches)

add_library(mcs_bench STATIC mcs_bench.c)
target_include_directories(mcs_bench PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})

# mcs_add_bench(<name> SOURCES <files...> [LIBS <extra link targets...>])
function(mcs_add_bench name)
  cmake_parse_arguments(B "" "" "SOURCES;LIBS" ${ARGN})
  foreach(lib ${B_LIBS})
    if(NOT TARGET ${lib})
      message(STATUS "bench: ${name} skipped (needs target ${lib})")
      return()
    endif()
  endforeach()
  add_executable(${name} ${B_SOURCES})
  target_link_libraries(${name} PRIVATE mcs_bench mcstat ${B_LIBS})
  add_dependencies(mcs_benches ${name})
  add_custom_target(run_${name} COMMAND ${name} DEPENDS ${name} USES_TERMINAL
                    COMMENT "Running benchmark ${name}")
endfunction()

# Extra link targets of a benchmark: MCS_BENCH_LIBS_<name>. Add a line for a new component.
set(MCS_BENCH_LIBS_bench_render mcsworker)
set(MCS_BENCH_LIBS_bench_denoise mcsdenoise)
set(MCS_BENCH_LIBS_bench_budget_radius mcsdenoise)
set(MCS_BENCH_LIBS_bench_allocation mcsworker)
set(MCS_BENCH_LIBS_bench_bytes mcsworker)
# bench_wire compares the wire codec with c-blosc (only the benchmark links blosc).
pkg_check_modules(BLOSC QUIET IMPORTED_TARGET blosc)
set(MCS_BENCH_LIBS_bench_wire mcsworker PkgConfig::BLOSC)

file(GLOB mcs_bench_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench_*.c)
foreach(src ${mcs_bench_sources})
  get_filename_component(name ${src} NAME_WE)
  mcs_add_bench(${name} SOURCES ${src} LIBS ${MCS_BENCH_LIBS_${name}})
endforeach()

# The service benchmarks (bench_service_*.c) run mcstatd (and mcstat-render) from bin/.
foreach(name bench_service_ingest bench_service_overhead bench_service_swarm)
  if(TARGET ${name} AND TARGET mcstatd)
    add_dependencies(${name} mcstatd)
  endif()
endforeach()
