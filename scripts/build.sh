#!/usr/bin/env bash
# Configures and builds fvr into build/ (the release preset of CMakePresets.json). Extra
# arguments go to CMake's configure.
set -euo pipefail
cd "$(dirname "$0")/.."
cmake --preset release "$@"
cmake --build --preset release -j"$(nproc)"
