#!/bin/sh
# Re-render reference.exr, the high-spp reference `mcstat demo` measures against.
# Usage (from the repository root, after building): sh tests/scenes/cornell-box/make_reference.sh
# The seed differs from the demo's default so that the reference's own noise is independent of
# the image it is compared with. Layout "noisy" keeps only the mean image and the counts.
set -eu
here=$(dirname "$0")
bin=${MCSTAT_BIN:-build/bin}
"$bin/mcstat" render "$here/scene.pbrt" --spp "${SPP:-4096}" --seed 20261214 --layout noisy \
  -o "$here/reference.exr"
