#!/usr/bin/env bash
# On a GPU machine, in one go: build (unless .devrun/ holds prebuilt binaries, see
# scripts/collect-devlibs.sh), the CUDA tests, compute-sanitizer memcheck on a small case, the
# benchmarks, the PyTorch peer comparison, the viewer's CUDA-OpenGL interop test
# (scripts/gpu-viewer.sh) and the Python package's GPU tests (scripts/gpu-python.sh). Logs go
# to $OUT (default: gpu-run-out/), the last two in $OUT/viewer and $OUT/python.
#   scripts/gpu-run.sh [info] [tests] [memcheck] [bench] [peer] [viewer] [python]
#   (default: all of them)
# FVR_BENCH_SIZES (default 128,256,512,1024) and FVR_PEER_SIZES (128,256,512) pick the sizes;
# T_TESTS, T_MEMCHECK, T_BENCH, T_PEER the time limits of the stages, in seconds.
set -uo pipefail
cd "$(dirname "$0")/.."
OUT=${OUT:-$PWD/gpu-run-out}
mkdir -p "$OUT"
stages=${*:-info tests memcheck bench peer viewer python}
has() { [[ " $stages " == *" $1 "* ]]; }

if [[ -x .devrun/bin/test_cuda && -x .devrun/bin/fvr_bench_cuda ]]; then
  tests=.devrun/bin/test_cuda bench=.devrun/bin/fvr_bench_cuda
  export LD_LIBRARY_PATH="$PWD/.devrun/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
else
  cmake -S . -B build-gpu -G Ninja -DCMAKE_BUILD_TYPE=Release -DFVR_WITH_CUDA=ON \
    -DFVR_BUILD_BENCH=ON >"$OUT/build.log" 2>&1 &&
    cmake --build build-gpu --target test_cuda fvr_bench_cuda >>"$OUT/build.log" 2>&1 ||
    { tail -40 "$OUT/build.log"; exit 1; }
  tests=build-gpu/tests/test_cuda bench=build-gpu/bench/fvr_bench_cuda
fi
# The machine's cudart and cuFFT: the toolkit's, else the ones of the Python wheels.
if ldd "$tests" | grep -q "not found"; then
  for d in /usr/local/cuda/lib64 /usr/local/cuda/targets/x86_64-linux/lib \
    $(dirname "$(find / -xdev -name 'libcufft.so.12*' 2>/dev/null | head -1)" 2>/dev/null) \
    $(dirname "$(find / -xdev -name 'libcudart.so.13*' 2>/dev/null | head -1)" 2>/dev/null); do
    [[ -d $d ]] && export LD_LIBRARY_PATH="$LD_LIBRARY_PATH:$d"
  done
fi

export PATH="$PATH:/usr/local/cuda/bin" PYTHONUNBUFFERED=1
status=0
step() {  # step NAME TIMEOUT_S COMMAND...: runs, logs to $OUT/NAME.log, remembers failures
  local name=$1 limit=$2
  shift 2
  echo "=== $name: $*"
  timeout "$limit" "$@" >"$OUT/$name.log" 2>&1
  local rc=$?
  tail -n "${TAIL:-25}" "$OUT/$name.log"
  echo "=== $name: exit $rc"
  [[ $rc -eq 0 ]] || status=1
}

if has info; then
  {
    date -u
    nvidia-smi --query-gpu=name,memory.total,memory.used,clocks.sm,clocks.max.sm,clocks.mem,power.limit,driver_version --format=csv
    ldd "$tests" | grep -E "cu|fftw|gomp|not found"
    python3 -c 'import torch; print("torch", torch.__version__, torch.version.cuda)' 2>&1
    command -v compute-sanitizer
  } >"$OUT/info.log" 2>&1
  cat "$OUT/info.log"
fi
has tests && TAIL=40 step test_cuda "${T_TESTS:-300}" "$tests" --gtest_color=no
has memcheck && step memcheck "${T_MEMCHECK:-300}" compute-sanitizer --tool memcheck --error-exitcode 9 \
  "$tests" --gtest_filter='CudaSanitizer.*' --gtest_color=no
has bench && TAIL=70 step bench "${T_BENCH:-480}" "$bench" --sizes "${FVR_BENCH_SIZES:-128,256,512,1024}" \
  --largest --json "$OUT/bench.json"
has peer && TAIL=30 step peer "${T_PEER:-480}" python3 bench/peer_torch.py --bench "$bench" \
  --sizes "${FVR_PEER_SIZES:-128,256,512}" --json "$OUT/peer.json"
has viewer && TAIL=30 step viewer "${T_VIEWER:-240}" env OUT="$OUT/viewer" bash scripts/gpu-viewer.sh
has python && TAIL=30 step python "${T_PYTHON:-420}" env OUT="$OUT/python" bash scripts/gpu-python.sh
exit $status
