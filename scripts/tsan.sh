#!/usr/bin/env bash
# ThreadSanitizer check of renderers made, used and destroyed from several threads at once
# (tests/test_threads.cpp: FFTW's planner lock). Configures the `tsan` preset of
# CMakePresets.json (the same flags by hand where there is no such preset), builds test_threads
# and what it links (the rendering core, no file formats) and runs it; a race TSan reports
# fails the run. Usage: bash scripts/tsan.sh [BUILD_DIR]   (default: the preset's build-tsan/)
# Installs clang with apt-get when it cannot build with -fsanitize=thread (Debian 12, as root).
set -euo pipefail
cd "$(dirname "$0")/.."
dir=${1:-build-tsan}
start=$(date +%s)
if ! command -v clang++ >/dev/null || ! echo 'int main(){}' |
    clang++ -x c++ -fsanitize=thread - -o /dev/null 2>/dev/null; then
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends clang libclang-rt-dev llvm libomp-dev
fi
options=(-DFVR_WITH_CUDA=OFF -DFVR_WITH_VIEWER=OFF -DFVR_BUILD_PYTHON=OFF -DFVR_BUILD_BENCH=OFF
         -DFVR_BUILD_TESTS=ON)
if [ -f CMakePresets.json ] && grep -q '"name": *"tsan"' CMakePresets.json; then
  cmake --preset tsan -B "$dir" >/dev/null
else
  cmake -S . -B "$dir" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DCMAKE_CXX_FLAGS="-fsanitize=thread -fno-omit-frame-pointer" \
    -DCMAKE_EXE_LINKER_FLAGS=-fsanitize=thread -DFVR_FFTW_THREADS=pthreads "${options[@]}" >/dev/null
fi
cmake --build "$dir" --target test_threads -j"$(nproc)"
# The renderers run with threads=1 (no OpenMP team); FFTW and the C++ runtime are not
# instrumented, their own accesses are left out. Any report exits non-zero (halt_on_error).
TSAN_OPTIONS="halt_on_error=1 second_deadlock_stack=1 ignore_noninstrumented_modules=1 ${TSAN_OPTIONS:-}" \
  "$dir/tests/test_threads"
echo "tsan.sh: $(( $(date +%s) - start )) s"
