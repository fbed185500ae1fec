#!/usr/bin/env bash
# Installs what is needed, builds fvr and runs every test (CTest). GPU tests build where the
# CUDA toolkit is present and skip, with a message, where no GPU is.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
bash scripts/build.sh "$@"
ctest --preset release -j"$(nproc)"
