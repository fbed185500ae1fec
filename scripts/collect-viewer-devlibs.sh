#!/usr/bin/env bash
# Gathers what scripts/gpu-viewer.sh needs on a bare GPU machine into .devrun/viewer/ (inside
# the git-ignored .devrun/, beside what collect-devlibs.sh puts there): the interop test binary
# in bin/ and in lib/ the shared libraries it loads that such a machine may lack (GLVND's
# libOpenGL / libEGL / libGLdispatch, FFTW, OpenMP, ...). The C/C++ runtime, the NVIDIA driver
# (libEGL_nvidia, libcuda) and the CUDA toolkit's libraries are left to the machine.
#   scripts/collect-viewer-devlibs.sh [BUILD_DIR]   (default: build-view-cuda)
set -euo pipefail
cd "$(dirname "$0")/.."
build=${1:-build-view-cuda}
dest=.devrun/viewer
bins=("$build/tests/test_viewer_interop")
for b in "${bins[@]}"; do
  [[ -x $b ]] || { echo "missing $b: configure $build with -DFVR_WITH_CUDA=ON and build test_viewer_interop" >&2; exit 1; }
done
rm -rf "$dest"
mkdir -p "$dest/bin" "$dest/lib"
cp "${bins[@]}" "$dest/bin/"
skip='^(linux-vdso|libc\.so|libm\.so|libstdc\+\+|libgcc_s|libpthread|libdl\.so|librt\.so|ld-linux|libcuda\.so|libcudart|libcufft|libnvidia|libEGL_nvidia|libGLX)'
for b in "${bins[@]}"; do
  ldd "$b" | awk '/=> \// {print $1, $3}' | while read -r name path; do
    [[ $name =~ $skip ]] && continue
    cp -L "$path" "$dest/lib/$name"
  done
done
ls -l "$dest/bin" "$dest/lib"
du -sh "$dest" .devrun
