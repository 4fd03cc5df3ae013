# daemon/: the denoise engine (denoise/, also linked by the offline `mcstat denoise`) and
# mcstatd, the service.
add_subdirectory(denoise)
