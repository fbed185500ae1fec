#!/usr/bin/env bash
# Installs what is needed, builds fvr and renders an oblique X-ray-like projection of the
# built-in 3D Shepp-Logan phantom (256^3, band-limited voxels, the default kb:5 filter) to
# fvr-phantom.png.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
bash scripts/build.sh "$@"
./build/fvr render phantom:shepp-logan:256 --view 30,20 --size 384 --pixel 0.75 -o fvr-phantom.png
