#!/usr/bin/env bash
# Builds the asan preset (CMakePresets.json: clang, ASan + UBSan with -fno-sanitize-recover, in
# build-fuzz/, the build scripts/fuzz.sh uses) and runs the CPU tests under the sanitizers:
# `ctest --preset asan`, every C++ test and the command-line scripts (cli, hostile), less the
# mutation test of the fvr command (mutate_cli, 3 minutes without sanitizers: the fuzzers cover
# that ground), the Python tests (no Python module in a sanitizer build) and the install test.
# Any finding fails the test that made it. Extra arguments go to ctest.
# Installs clang and the sanitizer runtimes with apt-get when missing (Debian 12, as root).
set -euo pipefail
cd "$(dirname "$0")/.."
start=$(date +%s)
if ! command -v clang++ >/dev/null || ! echo 'int main(){}' |
    clang++ -x c++ -fsanitize=address,undefined - -o /dev/null 2>/dev/null; then
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends clang libclang-rt-dev llvm
fi
bash scripts/install-deps.sh
mkdir -p build-fuzz
# After scripts/fuzz.sh (CI), configuring again changes nothing it built (fuzz/itk_clang.cmake
# rewrites its patched ITK header only when the text differs): only the tests compile here.
cmake --preset asan >build-fuzz/configure-tests.log 2>&1 || { cat build-fuzz/configure-tests.log; exit 2; }
cmake --build --preset asan -j"$(nproc)"
build_s=$(( $(date +%s) - start ))
rc=0
ctest --preset asan -j"$(nproc)" "$@" || rc=$?
echo "asan-test.sh: build ${build_s} s, total $(( $(date +%s) - start )) s"
exit $rc
