# mcstat: render-denoise service. One build for the library, daemon, client and tests.
cmake_minimum_required(VERSION 3.20)
project(mcstat VERSION 0.1.0 LANGUAGES C)

set(CMAKE_C_STANDARD 11)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

option(MCSTAT_SANITIZE "Build with ASan + UBSan (no recovery)" OFF)
option(MCSTAT_FUZZ "Build libFuzzer targets (needs clang)" OFF)
option(MCSTAT_BENCH "Build the benchmarks in tests/bench" OFF)
option(MCSTAT_TESTS "Build the tests" ON)
set(MCSTAT_SHARED_DIR "${CMAKE_SOURCE_DIR}/../shared" CACHE PATH
    "Third-party scenes (DESIGN.md 'Shared data'); tests SKIP when absent")

# Binaries side by side so `mcstat` finds `mcstat-render` etc. git-style.
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

add_compile_options(-Wall -Wextra -Wpedantic -Werror)
add_compile_definitions(_GNU_SOURCE)
if(MCSTAT_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined -fno-sanitize-recover=all)
endif()

find_package(PkgConfig REQUIRED)
find_package(Threads REQUIRED)
find_package(OpenMP REQUIRED COMPONENTS C)
find_package(OpenEXR 3.1 CONFIG REQUIRED)
find_package(embree 3 REQUIRED)
find_package(OpenCL REQUIRED)
pkg_check_modules(STB REQUIRED IMPORTED_TARGET stb)
# The service: libuv (daemon event loop), xxHash (MCSP payload checksums), zstd (tile planes).
pkg_check_modules(LIBUV REQUIRED IMPORTED_TARGET libuv)
pkg_check_modules(XXHASH REQUIRED IMPORTED_TARGET libxxhash)
pkg_check_modules(ZSTD REQUIRED IMPORTED_TARGET libzstd)

add_subdirectory(lib)
add_subdirectory(daemon)
add_subdirectory(client)
if(MCSTAT_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(MCSTAT_FUZZ) # independent of the tests: a fuzz build is a clang build of its own
  add_subdirectory(tests/fuzz)
endif()
