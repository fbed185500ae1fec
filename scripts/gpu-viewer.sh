#!/usr/bin/env bash
# On a GPU machine: the viewer's CUDA-OpenGL interop path through EGL and the NVIDIA driver (no
# X server): its frames against the CUDA renderer's host images and the CPU backend, and the
# display time it adds to a 512 x 512 view. Runs .devrun/viewer/bin/test_viewer_interop (built
# elsewhere, see scripts/collect-viewer-devlibs.sh), else builds it. Logs go to $OUT
# (default: gpu-viewer-out/).
#   scripts/gpu-viewer.sh
set -uo pipefail
cd "$(dirname "$0")/.."
OUT=${OUT:-$PWD/gpu-viewer-out}
mkdir -p "$OUT"
if [[ -x .devrun/viewer/bin/test_viewer_interop ]]; then
  test=.devrun/viewer/bin/test_viewer_interop
  export LD_LIBRARY_PATH="$PWD/.devrun/viewer/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
else
  cmake -S . -B build-gpu-viewer -G Ninja -DCMAKE_BUILD_TYPE=Release -DFVR_WITH_CUDA=ON \
    -DFVR_WITH_VIEWER=ON -DFVR_BUILD_BENCH=OFF >"$OUT/build.log" 2>&1 &&
    cmake --build build-gpu-viewer --target test_viewer_interop >>"$OUT/build.log" 2>&1 ||
    { tail -40 "$OUT/build.log"; exit 1; }
  test=build-gpu-viewer/tests/test_viewer_interop
fi
# The machine's cudart and cuFFT: the toolkit's, else the ones of the Python wheels.
if ldd "$test" | grep -q "not found"; then
  for d in /usr/local/cuda/lib64 /usr/local/cuda/targets/x86_64-linux/lib \
    $(dirname "$(find / -xdev -name 'libcufft.so.12*' 2>/dev/null | head -1)" 2>/dev/null) \
    $(dirname "$(find / -xdev -name 'libcudart.so.13*' 2>/dev/null | head -1)" 2>/dev/null); do
    [[ -d $d ]] && export LD_LIBRARY_PATH="$LD_LIBRARY_PATH:$d"
  done
fi
# GLVND finds the NVIDIA EGL driver through a vendor file; where the driver's libEGL_nvidia is
# present but no vendor file names it (containers), point GLVND at it.
vendor_dirs="/usr/share/glvnd/egl_vendor.d /etc/glvnd/egl_vendor.d"
if ! grep -qs nvidia $(for d in $vendor_dirs; do ls "$d"/*.json 2>/dev/null; done) /dev/null; then
  lib=$(ldconfig -p 2>/dev/null | awk '/libEGL_nvidia\.so\.0/ {print $NF; exit}')
  [[ -z $lib ]] && lib=$(find / -xdev -name 'libEGL_nvidia.so.0' 2>/dev/null | head -1)
  if [[ -n $lib ]]; then
    printf '{"file_format_version":"1.0.0","ICD":{"library_path":"%s"}}\n' "$lib" >"$OUT/10_nvidia.json"
    export __EGL_VENDOR_LIBRARY_FILENAMES="$OUT/10_nvidia.json"
  fi
fi
{
  date -u
  nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv
  echo "test: $test"
  ldd "$test" | grep -E "EGL|OpenGL|GLdispatch|cu|fftw|not found"
  echo "EGL vendor files:"; ls $vendor_dirs 2>/dev/null; echo "__EGL_VENDOR_LIBRARY_FILENAMES=${__EGL_VENDOR_LIBRARY_FILENAMES:-}"
  ls -l /dev/nvidia* 2>/dev/null | head -5
} >"$OUT/info.log" 2>&1
cat "$OUT/info.log"
echo "=== test_viewer_interop"
timeout "${T_VIEWER:-300}" "$test" --gtest_color=no --gtest_output="json:$OUT/viewer_interop.json" \
  >"$OUT/viewer_interop.log" 2>&1
rc=$?
cat "$OUT/viewer_interop.log"
echo "=== test_viewer_interop: exit $rc"
exit $rc
