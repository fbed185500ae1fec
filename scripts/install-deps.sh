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
  libglfw3-dev libimgui-dev libgif-dev   # fvr view: window, panel (with its GLFW/GL3 backends), GIF
  libopengl-dev libegl-dev libgl1-mesa-dri libegl-mesa0  # OpenGL + EGL (Mesa's llvmpipe without GPU)
  xvfb xauth                   # viewer tests: a virtual X display (xvfb-run)
  python3-dev pybind11-dev libdlpack-dev  # the Python module (headers only)
  python3-numpy python3-pytest python3-matplotlib  # its tests and the example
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
