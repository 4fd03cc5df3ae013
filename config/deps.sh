#!/bin/sh
# Install every Debian 12 package mcstat needs to build, test and run.
# Idempotent; runs as root (no sudo needed) or through sudo where present.
# Nothing else in the project installs anything.
set -eu

PACKAGES="
  build-essential cmake pkg-config git ca-certificates
  libembree-dev
  libopenexr-dev openexr
  ocl-icd-opencl-dev opencl-headers pocl-opencl-icd clinfo
  libcmocka-dev libinih-dev libjansson-dev libzstd-dev libsodium-dev
  libmicrohttpd-dev libstb-dev
  libuv1-dev libxxhash-dev libblosc-dev
  clang-14 libclang-rt-14-dev libomp-14-dev
  gnuplot-nox
"

if [ "$(id -u)" -eq 0 ]; then
  SUDO=""
elif command -v sudo >/dev/null 2>&1; then
  SUDO="sudo"
else
  echo "deps.sh: must run as root or with sudo available" >&2
  exit 1
fi

# A package counts as present only when dpkg says "install ok installed".
missing=""
for p in $PACKAGES; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "ok installed" || missing="$missing $p"
done

if [ -z "$missing" ]; then
  echo "deps.sh: all packages already installed"
  exit 0
fi

export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update
# shellcheck disable=SC2086
$SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends $PACKAGES
echo "deps.sh: done"
