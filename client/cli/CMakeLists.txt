# mcstat: the thin CLI (links libmcstat only; runs heavy subcommands git-style).
file(GLOB MCSTAT_CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.c)
add_executable(mcstat_cli ${MCSTAT_CLI_SOURCES})
set_target_properties(mcstat_cli PROPERTIES OUTPUT_NAME mcstat)
# jansson: the describe answer, HEALTH/STATUS JSON (submit, status, health).
pkg_check_modules(CLI_JANSSON REQUIRED IMPORTED_TARGET jansson)
target_link_libraries(mcstat_cli PRIVATE mcstat PkgConfig::CLI_JANSSON)
# The demo's default scene and reference live in the source tree.
target_compile_definitions(mcstat_cli PRIVATE MCSTAT_SCENES_DIR="${CMAKE_SOURCE_DIR}/tests/scenes")
