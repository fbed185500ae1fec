#!/usr/bin/env bash
# The GPU runs, in one script.
#
# On a GPU machine with fvr's dependencies: builds with a CMake preset (default `cuda`), installs
# into <build>/gpu-prefix, and runs the stages there. On a bare GPU machine (the toolkit and the
# driver, none of fvr's dependencies): carry a prefix made where fvr builds, with
#     scripts/gpu.sh pack [BUILD_DIR] [PART...]      (here; default build-cuda, all parts)
# which runs `cmake --install` of the built tree into .devrun/prefix (git-ignored) with the GPU
# test binaries (FVR_INSTALL_GPU_TESTS) and adds the shared libraries they load that such a
# machine lacks (FFTW, OpenMP, GLVND), and for the Python stage the pybind11, DLPack and pytest
# sources. PARTs: tests bench viewer python (each adds its binaries; 64 MiB is what a carried
# folder may hold, so pick what the run needs). Then, on the GPU machine:
#     scripts/gpu.sh [STAGE...]                      (default: all stages)
# STAGEs: info; tests (ctest -L gpu over the installed test binaries: test_cuda, memcheck of its
# sanitizer case, the viewer's interop test where carried); bench (fvr_bench_cuda); peer (the
# PyTorch comparison, in the same session as bench); python (the module built there against
# the installed static libraries, and the Python tests). Logs go to $OUT (default gpu-out/).
# FVR_PRESET picks the preset; FVR_BENCH_SIZES (128,256,512,1024) and FVR_PEER_SIZES
# (128,256,512) the sizes; FVR_BENCH_ARGS more benchmark arguments; T_<STAGE> time limits (s).
set -uo pipefail
cd "$(dirname "$0")/.."

# ---- pack (where fvr builds) ------------------------------------------------------------------
if [[ ${1:-} == pack ]]; then
  set -e
  build=${2:-build-cuda}
  shift $(($# >= 2 ? 2 : 1))
  parts=${*:-tests bench viewer python}
  want() { [[ " $parts " == *" $1 "* ]]; }
  grep -q '^#define FVR_HAVE_CUDA 1' "$build/generated/fvr_config.hpp" ||
    { echo "gpu.sh pack: $build is not a CUDA build" >&2; exit 1; }
  targets=()
  want tests && targets+=(test_cuda)
  want bench && targets+=(fvr_bench_cuda)
  want viewer && targets+=(test_viewer_interop)
  want python && targets+=(fvr_render fvr_phantom)
  cmake -DFVR_INSTALL_GPU_TESTS=ON "$build" >/dev/null
  cmake --build "$build" --target "${targets[@]}"
  prefix=$PWD/.devrun/prefix
  rm -rf .devrun
  cmake --install "$build" --prefix "$prefix" --component gpu >/dev/null
  want python && cmake --install "$build" --prefix "$prefix" --component dev >/dev/null
  # Only the parts asked for.
  want tests || rm -f "$prefix/libexec/fvr/test_cuda"
  want bench || rm -f "$prefix/libexec/fvr/fvr_bench_cuda"
  want viewer || rm -f "$prefix/libexec/fvr/test_viewer_interop"
  if want python; then  # the static libraries the module links; the others stay here
    find "$prefix/lib" -name '*.a' ! -name libfvr_render.a ! -name libfvr_phantom.a \
      ! -name libfvr_common.a -delete
    rm -rf "$prefix/lib/cmake"
  fi
  # Shared libraries the binaries and the module load that a bare machine lacks: not the C/C++
  # runtime, the driver (libcuda, libEGL_nvidia, libGLX) or the toolkit's cudart and cuFFT.
  skip='^(linux-vdso|libc\.so|libm\.so|libstdc\+\+|libgcc_s|libpthread|libdl\.so|librt\.so|ld-linux|libcuda\.so|libcudart|libcufft|libnvidia|libEGL_nvidia|libGLX)'
  mkdir -p "$prefix/lib"
  for b in "$prefix"/libexec/fvr/*; do
    ldd "$b" | awk '/=> \// {print $1, $3}' | while read -r name path; do
      [[ $name =~ $skip ]] || cp -L "$path" "$prefix/lib/$name"
    done
  done
  if want python; then
    for name in libfftw3f.so.3 libfftw3f_omp.so.3 libfftw3.so.3 libfftw3_omp.so.3 libgomp.so.1; do
      path=$(ldconfig -p | awk -v n="$name" '$1 == n && /x86-64/ && !f {print $NF; f = 1}')
      cp -L "$path" "$prefix/lib/$name"
    done
    dev=$prefix/share/fvr/python-build
    mkdir -p "$dev/include" "$dev/site"
    pyb=$(sed -n 's/^pybind11_INCLUDE_DIRS:[A-Z]*=//p' "$build/CMakeCache.txt" | tr ';' '\n' |
      while read -r d; do [[ -f $d/pybind11/pybind11.h ]] && { echo "$d"; break; }; done)
    cp -r "$pyb/pybind11" "$dev/include/"
    dl=$(sed -n 's/^FVR_DLPACK_INCLUDE_DIR:[A-Z]*=//p' "$build/CMakeCache.txt" | head -1)
    cp -r "$dl/dlpack" "$dev/include/"
    py=$(sed -n 's/^Python3_EXECUTABLE:[A-Z]*=//p' "$build/CMakeCache.txt" | head -1)
    "${py:-python3}" - "$dev/site" <<'EOF'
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
  fi
  du -sh .devrun
  exit 0
fi

# ---- the stages (on the GPU machine) ------------------------------------------------------------
OUT=${OUT:-$PWD/gpu-out}
mkdir -p "$OUT"
stages=${*:-info tests bench peer python}
has() { [[ " $stages " == *" $1 "* ]]; }
export PATH="$PATH:/usr/local/cuda/bin" PYTHONUNBUFFERED=1

if [[ -d .devrun/prefix ]]; then
  prefix=$PWD/.devrun/prefix
else
  preset=${FVR_PRESET:-cuda}
  build=$(cmake --preset "$preset" -DFVR_INSTALL_GPU_TESTS=ON 2>&1 | tee "$OUT/configure.log" |
    sed -n 's/^-- Build files have been written to: //p')
  [[ -n $build ]] || { tail -30 "$OUT/configure.log"; exit 1; }
  cmake --build --preset "$preset" >"$OUT/build.log" 2>&1 || { tail -40 "$OUT/build.log"; exit 1; }
  prefix=$build/gpu-prefix
  for c in gpu dev; do cmake --install "$build" --prefix "$prefix" --component $c >/dev/null; done
fi
bin=$prefix/libexec/fvr
export LD_LIBRARY_PATH="$prefix/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
# The machine's cudart and cuFFT: the toolkit's, else those of the Python wheels.
find_lib() {
  local d
  for d in /usr/local/cuda/lib64 /usr/local/cuda/targets/x86_64-linux/lib; do
    [[ -e $d/$1 ]] && { echo "$d/$1"; return; }
  done
  find / -xdev -name "$1" 2>/dev/null | head -1
}
cudart=$(find_lib libcudart.so.13)
cufft=$(find_lib libcufft.so.12)
for l in "$cudart" "$cufft"; do
  [[ -n $l ]] && export LD_LIBRARY_PATH="$LD_LIBRARY_PATH:$(dirname "$l")"
done
# GLVND finds the NVIDIA EGL driver through a vendor file; where the driver's libEGL_nvidia is
# present but no vendor file names it (containers), point GLVND at it (the viewer's test).
vendor_dirs="/usr/share/glvnd/egl_vendor.d /etc/glvnd/egl_vendor.d"
if ! grep -qs nvidia $(for d in $vendor_dirs; do ls "$d"/*.json 2>/dev/null; done) /dev/null; then
  lib=$(ldconfig -p 2>/dev/null | awk '/libEGL_nvidia\.so\.0/ {print $NF; exit}')
  if [[ -n $lib ]]; then
    printf '{"file_format_version":"1.0.0","ICD":{"library_path":"%s"}}\n' "$lib" >"$OUT/10_nvidia.json"
    export __EGL_VENDOR_LIBRARY_FILENAMES="$OUT/10_nvidia.json"
  fi
fi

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
    nvidia-smi --query-gpu=name,memory.total,clocks.sm,clocks.max.sm,driver_version --format=csv
    ls "$bin"
    for b in "$bin"/*; do ldd "$b" | grep -E "not found"; done
    python3 -c 'import torch; print("torch", torch.__version__, torch.version.cuda)' 2>&1
    command -v compute-sanitizer ncu
  } >"$OUT/info.log" 2>&1
  cat "$OUT/info.log"
fi

if has tests; then
  # ctest over the installed test binaries: a CTestTestfile written for this prefix.
  t=$OUT/ctest
  mkdir -p "$t"
  {
    echo "# The GPU tests of $prefix (scripts/gpu.sh)"
    if [[ -x $bin/test_cuda ]]; then
      echo "add_test(test_cuda \"$bin/test_cuda\" --gtest_color=no)"
      echo "set_tests_properties(test_cuda PROPERTIES LABELS \"cuda;gpu\" TIMEOUT ${T_TESTS:-400})"
      if command -v compute-sanitizer >/dev/null; then
        echo "add_test(memcheck compute-sanitizer --tool memcheck --error-exitcode 9 \"$bin/test_cuda\" --gtest_filter=CudaSanitizer.* --gtest_color=no)"
        echo "set_tests_properties(memcheck PROPERTIES LABELS \"cuda;gpu;memcheck\" TIMEOUT 300)"
      fi
    fi
    if [[ -x $bin/test_viewer_interop ]]; then
      echo "add_test(test_viewer_interop \"$bin/test_viewer_interop\" --gtest_color=no)"
      echo "set_tests_properties(test_viewer_interop PROPERTIES LABELS \"viewer;gpu\" TIMEOUT 300)"
    fi
  } >"$t/CTestTestfile.cmake"
  TAIL=60 step tests $((${T_TESTS:-400} + 400)) ctest --test-dir "$t" -L gpu --output-on-failure -V
fi
if has bench; then
  TAIL=90 step bench "${T_BENCH:-480}" "$bin/fvr_bench_cuda" \
    --sizes "${FVR_BENCH_SIZES:-128,256,512,1024}" ${FVR_BENCH_ARGS:-} --json "$OUT/bench.json"
fi
if has peer; then
  TAIL=30 step peer "${T_PEER:-480}" python3 bench/peer_torch.py --bench "$bin/fvr_bench_cuda" \
    --sizes "${FVR_PEER_SIZES:-128,256,512}" --json "$OUT/peer.json"
fi

if has python; then
  # The module for this machine's python3, from the installed static libraries and headers.
  py=${PYTHON:-python3}
  dev=$prefix/share/fvr/python-build
  inc=$("$py" -c 'import sysconfig; print(sysconfig.get_paths()["include"])')
  suffix=$("$py" -c 'import sysconfig; print(sysconfig.get_config_var("EXT_SUFFIX"))')
  pyb=$("$py" -c 'import os, torch; d = os.path.join(os.path.dirname(torch.__file__), "include"); print(d if os.path.isfile(os.path.join(d, "pybind11", "numpy.h")) else "")' 2>/dev/null)
  [[ -n $pyb ]] || pyb=$dev/include
  pkg=$OUT/python/fvr
  mkdir -p "$pkg"
  cp python/fvr/__init__.py python/fvr/_fvr.pyi python/fvr/py.typed "$pkg/"
  echo "=== python: build $pkg/_fvr$suffix"
  # No file formats on a bare machine: FVR_PYTHON_IO=0 (test_cuda links no fvr_io either).
  # The files compile in parallel, then link against the installed static libraries and the
  # FFTW libraries they need (single precision: the renderers; double: the phantoms).
  objs=$OUT/python-obj
  mkdir -p "$objs"
  compile() {
    g++ -O2 -std=c++20 -fPIC -fopenmp -fvisibility=hidden -DFVR_PYTHON_IO=0 -isystem "$inc" \
      -isystem "$pyb" -isystem "$dev/include" -I"$prefix/include" -I"$prefix/include/fvr" \
      -c "$1" -o "$objs/$(basename "$1" .cpp).o"
  }
  export -f compile
  export inc pyb dev prefix objs
  if printf '%s\n' python/src/*.cpp | xargs -P "$(nproc)" -I{} bash -c 'compile {}' \
    >"$OUT/python-build.log" 2>&1 &&
    g++ -shared -fopenmp "$objs"/*.o -o "$pkg/_fvr$suffix" \
      "$prefix/lib/libfvr_render.a" "$prefix/lib/libfvr_phantom.a" "$prefix/lib/libfvr_common.a" \
      -L"$prefix/lib" -l:libfftw3f_omp.so.3 -l:libfftw3f.so.3 -l:libfftw3_omp.so.3 \
      -l:libfftw3.so.3 "$cudart" "$cufft" \
      -Wl,-rpath,"$prefix/lib:$(dirname "$cudart"):$(dirname "$cufft")" \
      >>"$OUT/python-build.log" 2>&1 &&
    "$py" -c "import sys; sys.path.insert(0, '$OUT/python'); import fvr" >>"$OUT/python-build.log" 2>&1; then
    export PYTHONPATH="$OUT/python${PYTHONPATH:+:$PYTHONPATH}" FVR_SOURCE_DIR=$PWD
    export MPLBACKEND=Agg PYTHONDONTWRITEBYTECODE=1
    "$py" -c 'import pytest' 2>/dev/null || export PYTHONPATH="$PYTHONPATH:$dev/site"
    TAIL=60 step python "${T_PYTHON:-480}" "$py" -m pytest -v -rs -p no:cacheprovider python/tests
  else
    tail -30 "$OUT/python-build.log"
    echo "=== python: build failed"
    status=1
  fi
fi
exit $status
