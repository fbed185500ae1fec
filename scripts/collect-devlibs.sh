#!/usr/bin/env bash
# Gathers what scripts/gpu-run.sh needs on a bare GPU machine into .devrun/ (git-ignored): the
# CUDA test and benchmark binaries in bin/, and in lib/ the shared libraries they load that such
# a machine lacks (FFTW, OpenMP, ...). The C/C++ runtime, the driver and the CUDA toolkit's own
# libraries (cudart, cuFFT) are left to the machine.
#   scripts/collect-devlibs.sh [BUILD_DIR]   (default: build-cuda)
set -euo pipefail
cd "$(dirname "$0")/.."
build=${1:-build-cuda}
dest=.devrun
bins=("$build/tests/test_cuda" "$build/bench/fvr_bench_cuda")
for b in "${bins[@]}"; do
  [[ -x $b ]] || { echo "missing $b: build the targets test_cuda and fvr_bench_cuda first" >&2; exit 1; }
done
rm -rf "$dest"
mkdir -p "$dest/bin" "$dest/lib"
cp "${bins[@]}" "$dest/bin/"
skip='^(linux-vdso|libc\.so|libm\.so|libstdc\+\+|libgcc_s|libpthread|libdl\.so|librt\.so|ld-linux|libcuda\.so|libcudart|libcufft)'
for b in "${bins[@]}"; do
  ldd "$b" | awk '/=> \// {print $1, $3}' | while read -r name path; do
    [[ $name =~ $skip ]] && continue
    cp -L "$path" "$dest/lib/$name"
  done
done
ls -l "$dest/bin" "$dest/lib"
du -sh "$dest"
