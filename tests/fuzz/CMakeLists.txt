# libFuzzer targets (-DMCSTAT_FUZZ=ON, clang only): every tests/fuzz/fuzz_<name>.c is one
# executable fuzz_<name> defining LLVMFuzzerTestOneInput. The libraries it exercises (libmcstat
# and, when it exists, the worker library mcsworker) are instrumented for coverage and built
# with ASan + UBSan in this build tree, so a fuzz build is a build of its own:
#   CC=clang-14 cmake -S . -B build-fuzz -DMCSTAT_FUZZ=ON && cmake --build build-fuzz --target fuzz_exr
#   build-fuzz/bin/fuzz_exr -max_total_time=60 corpus_dir/
# Fuzzers are not ctest tests: they run until stopped.
if(NOT CMAKE_C_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "MCSTAT_FUZZ=ON needs clang (e.g. CC=clang-14), not ${CMAKE_C_COMPILER_ID}")
endif()

set(MCSTAT_FUZZ_SANITIZERS -fsanitize=address,undefined -fno-sanitize-recover=all)
# Instrumentation keeps clang from vectorising `omp simd` loops, and -Werror would turn its
# "loop not vectorized" remark into a failed build: that remark says nothing about the code.
set(MCSTAT_FUZZ_COMPILE -fsanitize=fuzzer-no-link ${MCSTAT_FUZZ_SANITIZERS} -fno-omit-frame-pointer -g
    -Wno-pass-failed)

set(MCSTAT_FUZZ_LIBS mcstat)
if(TARGET mcsworker)
  list(APPEND MCSTAT_FUZZ_LIBS mcsworker)
endif()
foreach(lib ${MCSTAT_FUZZ_LIBS})
  target_compile_options(${lib} PRIVATE ${MCSTAT_FUZZ_COMPILE})
  target_link_options(${lib} INTERFACE ${MCSTAT_FUZZ_SANITIZERS})
endforeach()

file(GLOB MCSTAT_FUZZ_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_*.c)
foreach(src ${MCSTAT_FUZZ_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_compile_options(${name} PRIVATE -fsanitize=fuzzer ${MCSTAT_FUZZ_COMPILE})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer ${MCSTAT_FUZZ_SANITIZERS})
  target_link_libraries(${name} PRIVATE ${MCSTAT_FUZZ_LIBS})
endforeach()
