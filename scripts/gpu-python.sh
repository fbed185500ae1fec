#!/usr/bin/env bash
# On a GPU machine: builds the Python module fvr._fvr for that machine's python3 from the
# prebuilt CUDA static libraries in .devrun/python/ (scripts/collect-python-devlibs.sh) and the
# module source, then runs the Python tests there: the GPU cases (PyTorch, CuPy, DLPack, the
# CUDA array interface, against the CPU backend) and every case that needs no file formats.
# Logs go to $OUT (default: gpu-python-out/). Exits 0 with "skipped" where Python.h, a C++
# compiler, NumPy or the CUDA runtime is missing.
#   scripts/gpu-python.sh [PYTEST ARGS...]   (default: python/tests -rs)
# PYTHON picks the interpreter (default python3), CXX the compiler (default g++), T_PYTEST the
# time limit of the tests in seconds (default 480).
set -uo pipefail
cd "$(dirname "$0")/.."
OUT=${OUT:-$PWD/gpu-python-out}
mkdir -p "$OUT"
PY=${PYTHON:-python3}
CXX=${CXX:-g++}
dev=$PWD/.devrun/python
skip() { echo "gpu-python: skipped: $*" | tee "$OUT/skipped.log"; exit 0; }

[[ -f $dev/lib/libfvr_render.a ]] ||
  { echo "gpu-python: no $dev: run scripts/collect-python-devlibs.sh where fvr was built" >&2; exit 1; }
command -v "$PY" >/dev/null || skip "no $PY"
inc=$("$PY" -c 'import sysconfig; print(sysconfig.get_paths()["include"])')
[[ -f $inc/Python.h ]] || skip "no Python.h for $("$PY" --version 2>&1) (in $inc); install its dev package"
command -v "$CXX" >/dev/null || skip "no C++ compiler ($CXX)"
"$PY" -c 'import numpy' 2>/dev/null || skip "no NumPy for $PY"
suffix=$("$PY" -c 'import sysconfig; print(sysconfig.get_config_var("EXT_SUFFIX"))')

# pybind11: PyTorch's copy where present (it is made for this Python), else the carried one.
pyb=$("$PY" - <<'EOF' 2>/dev/null
import os
import torch
d = os.path.join(os.path.dirname(torch.__file__), "include")
print(d if os.path.isfile(os.path.join(d, "pybind11", "numpy.h")) else "")
EOF
)
[[ -n $pyb ]] || pyb=$dev/include

# cudart and cuFFT of this machine: the toolkit's, else those of the Python wheels.
find_lib() {
  local name=$1 d
  for d in /usr/local/cuda/lib64 /usr/local/cuda/targets/x86_64-linux/lib /usr/local/cuda/lib; do
    [[ -e $d/$name ]] && { echo "$d/$name"; return; }
  done
  find / -xdev -name "$name" 2>/dev/null | head -1
}
cudart=$(find_lib libcudart.so.13)
cufft=$(find_lib libcufft.so.12)
[[ -n $cudart && -n $cufft ]] || skip "no libcudart.so.13 / libcufft.so.12 on this machine"

pkg=$PWD/build-gpu-python/fvr
mkdir -p "$pkg"
cp python/fvr/__init__.py python/fvr/_fvr.pyi python/fvr/py.typed "$pkg/"
{
  date -u
  nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv 2>&1
  "$PY" --version
  "$PY" -c 'import torch; print("torch", torch.__version__, torch.version.cuda, torch.cuda.is_available())' 2>&1
  "$PY" -c 'import cupy; print("cupy", cupy.__version__)' 2>&1
  echo "pybind11 from $pyb; cudart $cudart; cufft $cufft"
} >"$OUT/info.log" 2>&1
cat "$OUT/info.log"

echo "=== build: $pkg/_fvr$suffix"
# No file formats here (no ITK on GPU machines): FVR_PYTHON_IO=0, as test_cuda links no fvr_io.
"$CXX" -O2 -std=c++20 -shared -fPIC -fopenmp -fvisibility=hidden -DFVR_PYTHON_IO=0 \
  -isystem "$inc" -isystem "$pyb" -isystem "$dev/include" -Iinclude -Isrc \
  python/src/module.cpp -o "$pkg/_fvr$suffix" \
  "$dev/lib/libfvr_render.a" "$dev/lib/libfvr_phantom.a" "$dev/lib/libfvr_common.a" \
  "$dev/lib/libfftw3f_omp.so.3" "$dev/lib/libfftw3f.so.3" "$cudart" "$cufft" \
  -Wl,-rpath,"$dev/lib:$(dirname "$cudart"):$(dirname "$cufft")" >"$OUT/build.log" 2>&1 ||
  { tail -40 "$OUT/build.log"; echo "=== build: failed"; exit 1; }
echo "=== build: ok"

export PYTHONPATH="$PWD/build-gpu-python${PYTHONPATH:+:$PYTHONPATH}" PYTHONUNBUFFERED=1
export FVR_SOURCE_DIR=$PWD MPLBACKEND=Agg PYTHONDONTWRITEBYTECODE=1
"$PY" -c 'import pytest' 2>/dev/null || export PYTHONPATH="$PYTHONPATH:$dev/site"
"$PY" -c 'import fvr; print(fvr.build_info())' 2>&1 | tee "$OUT/build_info.log"

args=("$@")
[[ ${#args[@]} -gt 0 ]] || args=(python/tests -rs)
echo "=== pytest ${args[*]}"
timeout "${T_PYTEST:-480}" "$PY" -m pytest -v -p no:cacheprovider "${args[@]}" >"$OUT/pytest.log" 2>&1
rc=$?
tail -n 60 "$OUT/pytest.log"
echo "=== pytest: exit $rc"
# The overhead benchmark on this machine's CPU and GPU (host output), for the record.
timeout 300 "$PY" bench/python_overhead.py --backend cuda --calls 1000 --repeats 5 \
  --json "$OUT/python_overhead_cuda.json" >"$OUT/python_overhead_cuda.log" 2>&1
cat "$OUT/python_overhead_cuda.log"
exit $rc
