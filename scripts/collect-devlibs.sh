#!/usr/bin/env bash
# Gathers what scripts/gpu-run.sh needs on a bare GPU machine into .devrun/ (git-ignored): the
# CUDA test and benchmark binaries in bin/, and in lib/ the shared libraries they load that such
# a machine lacks (FFTW, OpenMP, ...); see scripts/devrun-collect.sh. The viewer's and the
# Python package's folders (.devrun/viewer, .devrun/python) are left as they are.
#   scripts/collect-devlibs.sh [BUILD_DIR]   (default: build-cuda)
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/devrun-collect.sh
build=${1:-build-cuda}
collect_binaries .devrun "build the targets test_cuda and fvr_bench_cuda first" \
  "$build/tests/test_cuda" "$build/bench/fvr_bench_cuda"
