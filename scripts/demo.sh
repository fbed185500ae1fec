#!/usr/bin/env bash
# Installs what is needed, builds fvr and renders an oblique X-ray-like projection of the
# built-in 3D Shepp-Logan phantom to fvr-phantom.png.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
bash scripts/build.sh "$@"
./build/fvr render phantom:shepp-logan:128 --view 30,20 --filter kb -o fvr-phantom.png
