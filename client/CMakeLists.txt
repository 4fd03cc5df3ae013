# client/: the thin CLI `mcstat` and the render worker.
add_subdirectory(cli)
add_subdirectory(worker)
