#!/usr/bin/env bash
# Gathers what scripts/gpu-viewer.sh needs on a bare GPU machine into .devrun/viewer/ (inside
# the git-ignored .devrun/, beside what collect-devlibs.sh puts there): the interop test binary
# in bin/ and in lib/ the shared libraries it loads that such a machine may lack (GLVND's
# libOpenGL / libEGL / libGLdispatch, FFTW, OpenMP, ...); see scripts/devrun-collect.sh.
#   scripts/collect-viewer-devlibs.sh [BUILD_DIR]   (default: build-view-cuda)
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/devrun-collect.sh
build=${1:-build-view-cuda}
collect_binaries .devrun/viewer \
  "configure $build with -DFVR_WITH_CUDA=ON and build test_viewer_interop" \
  "$build/tests/test_viewer_interop"
