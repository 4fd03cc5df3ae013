# daemon/: the denoise engine (denoise/, also linked by the offline `mcstat denoise`) and
# mcstatd, the service.
add_subdirectory(denoise)

# mcstatd: one libuv loop (TCP on loopback, Unix socket, timers, signals); end-of-iteration
# work on libuv's thread pool; configuration through inih, HEALTH/STATUS JSON through jansson.
pkg_check_modules(INIH REQUIRED IMPORTED_TARGET inih)
pkg_check_modules(JANSSON REQUIRED IMPORTED_TARGET jansson)
add_executable(mcstatd main.c config.c server.c conn.c ingest.c job.c scheduler.c
                       iteration.c checkpoint.c outputs.c status.c)
target_link_libraries(mcstatd PRIVATE mcsdenoise mcstat PkgConfig::LIBUV PkgConfig::INIH
                      PkgConfig::JANSSON PkgConfig::XXHASH)
