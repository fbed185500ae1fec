#!/usr/bin/env bash
# Gathers what scripts/gpu-python.sh needs to build the Python module on a bare GPU machine into
# .devrun/python/ (git-ignored; the machine's Python may differ from ours, so the module itself
# is built there): the CUDA build's static libraries (renderers, phantoms, shared math), in lib/
# the shared libraries they load that such a machine lacks (FFTW, OpenMP), and in include/ the
# generated config header, pybind11's and DLPack's headers, and (in site/) pytest as a pure
# Python fallback. The module source and fvr's own headers travel with the working tree.
# Run after scripts/collect-devlibs.sh, which empties .devrun/.
#   scripts/collect-python-devlibs.sh [BUILD_DIR]   (default: build-py-cuda, a CUDA build that
#                                                    has built the targets fvr_render and fvr_phantom)
set -euo pipefail
cd "$(dirname "$0")/.."
build=${1:-build-py-cuda}
dest=.devrun/python
libs=("$build/src/core/libfvr_render.a" "$build/src/phantom/libfvr_phantom.a"
      "$build/src/common/libfvr_common.a")
for f in "${libs[@]}"; do
  [[ -f $f ]] || { echo "missing $f: build the targets fvr_render and fvr_phantom in $build (CUDA on)" >&2; exit 1; }
done
grep -q '^#define FVR_HAVE_CUDA 1' "$build/generated/fvr_config.hpp" ||
  { echo "$build is not a CUDA build (FVR_HAVE_CUDA is 0)" >&2; exit 1; }

rm -rf "$dest"
mkdir -p "$dest/lib" "$dest/include" "$dest/site"
cp "${libs[@]}" "$dest/lib/"
cp "$build/generated/fvr_config.hpp" "$dest/include/"

# The shared libraries the static ones need, as this machine resolves them (not the C/C++
# runtime, the driver, cudart or cuFFT: those are the GPU machine's own).
for name in libfftw3f.so.3 libfftw3f_omp.so.3 libgomp.so.1; do
  path=$(ldconfig -p | awk -v n="$name" '$1 == n && /x86-64/ && !f {print $NF; f = 1}')
  [[ -n $path ]] || { echo "cannot find $name" >&2; exit 1; }
  cp -L "$path" "$dest/lib/$name"
done

# Headers: pybind11 (the one CMake found for this build), DLPack.
pyb=
for d in $(sed -n 's/^pybind11_INCLUDE_DIRS:[A-Z]*=//p' "$build/CMakeCache.txt" | tr ';' ' '); do
  [[ -f $d/pybind11/pybind11.h ]] && { pyb=$d; break; }
done
[[ -n $pyb ]] || { echo "no pybind11 headers in $build's cache" >&2; exit 1; }
cp -r "$pyb/pybind11" "$dest/include/"
dl=$(sed -n 's/^FVR_DLPACK_INCLUDE_DIR:[A-Z]*=//p' "$build/CMakeCache.txt" | head -1)
cp -r "$dl/dlpack" "$dest/include/"

# pytest and what it imports, pure Python: used only where the GPU machine has no pytest.
py=$(sed -n 's/^Python3_EXECUTABLE:[A-Z]*=//p' "$build/CMakeCache.txt" | head -1)
"${py:-python3}" - "$dest/site" <<'EOF'
import os, shutil, sys
import pytest, _pytest.python  # noqa: F401
dest = sys.argv[1]
for name in ("pytest", "_pytest", "pluggy", "iniconfig", "py", "packaging", "attr"):
    mod = sys.modules.get(name) or __import__(name)
    path = mod.__file__
    if os.path.basename(path) == "__init__.py":
        shutil.copytree(os.path.dirname(path), os.path.join(dest, name),
                        ignore=shutil.ignore_patterns("__pycache__"))
    else:
        shutil.copy(path, dest)
EOF
ls -l "$dest/lib"
du -sh "$dest"
