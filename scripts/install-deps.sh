#!/usr/bin/env bash
# Installs what fvr needs to build and test on Debian 12 (run as root). Safe to run again.
set -euo pipefail
packages=(
  build-essential cmake ninja-build pkg-config git
  libfftw3-dev                 # FFTW: the CPU FFTs (single precision, threads)
  libinsighttoolkit5-dev       # ITK: NRRD, MetaImage, NIfTI, DICOM, TIFF, VTK volumes
  libpugixml-dev zlib1g-dev    # VTK XML (.vti) volumes
  libpng-dev libtiff-dev
  libcli11-dev nlohmann-json3-dev  # command line and JSON output
  libgtest-dev                 # tests
)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi
