#!/usr/bin/env bash
# Builds fvr's libFuzzer targets (clang, ASan + UBSan) in build-fuzz/, seeds their corpora
# there and runs each target for N seconds; exits non-zero if any target found a crash, a
# hang or a memory blow-up, leaving the inputs in build-fuzz/crashes/<target>/.
#
#   scripts/fuzz.sh [--seconds N] [--jobs J] [--targets "fuzz_vti fuzz_raw ..."]
#
# N: seconds per target (default 60); J: targets run side by side (default 1). CI runs
# `scripts/fuzz.sh --seconds 30 --jobs 2`: on 2 cores a build of 2 to 4 minutes (from scratch)
# and 90 s of fuzzing, 4 to 6 minutes in all.
# The corpora (build-fuzz/corpus/<target>) persist between runs and grow. Installs clang and
# the libFuzzer/sanitizer runtimes with apt-get when missing (Debian 12, as root).
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=60 jobs=1 targets=""
while [ $# -gt 0 ]; do
  case "$1" in
    --seconds) seconds=$2; shift 2 ;;
    --jobs) jobs=$2; shift 2 ;;
    --targets) targets=$2; shift 2 ;;
    -h|--help) sed -n '2,12p' "$0"; exit 0 ;;
    *) echo "fuzz.sh: unknown argument '$1'" >&2; exit 2 ;;
  esac
done
start=$(date +%s)

# ---- tools: clang with libFuzzer and the sanitizer runtimes (Debian: libclang-rt-dev) ----------
can_fuzz() {
  local d; d=$(mktemp -d)
  printf 'extern "C" int LLVMFuzzerTestOneInput(const unsigned char*, unsigned long) { return 0; }\n' \
    > "$d/t.cpp"
  local rc=0
  clang++ -fsanitize=fuzzer,address,undefined "$d/t.cpp" -o "$d/t" >/dev/null 2>&1 || rc=1
  rm -rf "$d"
  return $rc
}
if ! command -v clang++ >/dev/null || ! can_fuzz; then
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends clang libclang-rt-dev llvm
  can_fuzz || { echo "fuzz.sh: clang cannot build a libFuzzer target" >&2; exit 2; }
fi
bash scripts/install-deps.sh  # fvr's own build dependencies (ITK, FFTW, ...)

# ---- build -------------------------------------------------------------------------------------
# The asan preset (CMakePresets.json): clang, ASan + UBSan, build-fuzz/. The same build holds the
# tests that scripts/asan-test.sh runs under the sanitizers; only the targets below are built here.
B=build-fuzz
mkdir -p "$B"
cmake --preset asan >"$B/configure.log" 2>&1 || { cat "$B/configure.log"; exit 2; }
grep "fuzz_.* left out" "$B/configure.log" || true
cmake --build "$B" -j"$(nproc)" --target fuzzers fvr_cli
built=$(cd "$B/fuzz" && ls fuzz_* 2>/dev/null | grep -v '\.' || true)
[ -n "$targets" ] || targets=$built
build_s=$(( $(date +%s) - start ))

# ---- corpora -----------------------------------------------------------------------------------
# ASan's leak check at exit would flag ITK's singletons in the phantom writer: off there.
ASAN_OPTIONS=detect_leaks=0 python3 fuzz/make_corpus.py --fvr "$B/fvr" --out "$B/seeds" \
  --data "${FVR_DATA_DIR:-../shared/data}" --hostile "${FVR_HOSTILE_DIR:-../shared/hostile}" \
  --regressions tests/fuzz

# ---- run ---------------------------------------------------------------------------------------
# libFuzzer's per-input timeout: 10 s, 20 s for fuzz_read, whose ITK reads and DICOM children
# (stopped by their own 4 s deadline, entry_read.cpp) run under ASan on 2 shared cores.
timeout_of() {
  case "$1" in
    fuzz_read) echo 20 ;;
    *) echo 10 ;;
  esac
}
max_len() {
  case "$1" in
    fuzz_options) echo 512 ;;
    fuzz_rotations) echo 16384 ;;
    fuzz_vti) echo 131072 ;;
    *) echo 65536 ;;
  esac
}
run_target() {
  local t=$1 dict=""
  mkdir -p "$B/corpus/$t" "$B/crashes/$t"
  [ -f "fuzz/$t.dict" ] && dict="-dict=fuzz/$t.dict"
  [ "$t" = fuzz_read ] && [ -f fuzz/fuzz_header_check.dict ] && dict="-dict=fuzz/fuzz_header_check.dict"
  # Inputs that would not finish or grow without bound count as findings too.
  local rc=0
  "$B/fuzz/$t" "$B/corpus/$t" "$B/seeds/$t" -max_total_time="$seconds" \
    -timeout="$(timeout_of "$t")" -rss_limit_mb=4096 -max_len="$(max_len "$t")" -print_final_stats=1 \
    -artifact_prefix="$B/crashes/$t/" $dict >"$B/logs/$t.log" 2>&1 || rc=$?
  echo $rc >"$B/logs/$t.rc"
}
rm -rf "$B/logs" "$B/tmp"; mkdir -p "$B/logs" "$B/tmp"
export TMPDIR="$PWD/$B/tmp"  # the targets' scratch files; a crashed target leaves its own here
for t in $targets; do
  [ -x "$B/fuzz/$t" ] || { echo "fuzz.sh: no target $t (built: $built)" >&2; exit 2; }
  rm -rf "$B/crashes/$t"
  while [ "$(jobs -rp | wc -l)" -ge "$jobs" ]; do wait -n || true; done
  run_target "$t" &
done
wait

# ---- report ------------------------------------------------------------------------------------
fstat() { grep -o "stat::$2: *[0-9]*" "$B/logs/$1.log" | tail -1 | grep -o '[0-9]*$' || echo "?"; }
found=0
printf '%-20s %12s %10s %8s %s\n' target executions exec/s crashes result
for t in $targets; do
  rc=$(cat "$B/logs/$t.rc")
  # A read isolated in a forked child (fuzz_read's DICOM) that crashes there leaves an artifact
  # from the child's copy of libFuzzer, while the target goes on: with exit status 0 those are
  # contained crashes, kept apart and not counted.
  if [ "$rc" = 0 ] && [ -n "$(find "$B/crashes/$t" -maxdepth 1 -type f)" ]; then
    mkdir -p "$B/crashes/$t/isolated"
    find "$B/crashes/$t" -maxdepth 1 -type f -exec mv {} "$B/crashes/$t/isolated/" \;
  fi
  n=$(find "$B/crashes/$t" -maxdepth 1 -type f | wc -l)
  iso=0
  [ -d "$B/crashes/$t/isolated" ] && iso=$(find "$B/crashes/$t/isolated" -type f | wc -l)
  result=ok
  if [ "$iso" -gt 0 ]; then
    result="ok ($iso crashes contained in the child process: $B/crashes/$t/isolated/)"
  fi
  if [ "$n" -gt 0 ] || [ "$rc" != 0 ]; then
    found=1
    result="FOUND: $(grep -m1 -E 'ERROR: (AddressSanitizer|UndefinedBehaviorSanitizer|libFuzzer)|runtime error|terminate called|==ERROR' \
      "$B/logs/$t.log" | cut -c1-120)"
  fi
  printf '%-20s %12s %10s %8s %s\n' "$t" "$(fstat "$t" number_of_executed_units)" \
    "$(fstat "$t" average_exec_per_sec)" "$n" "$result"
done
echo "fuzz.sh: build ${build_s} s, total $(( $(date +%s) - start )) s; logs in $B/logs/"
if [ "$found" != 0 ]; then
  echo "fuzz.sh: crashes found; the inputs are in $B/crashes/<target>/ (log: $B/logs/<target>.log)."
  echo "Reproduce: $B/fuzz/<target> $B/crashes/<target>/<file>"
  echo "Keep each as a regression, named by what it caught, e.g.:"
  for t in $targets; do
    for f in $(find "$B/crashes/$t" -maxdepth 1 -type f | head -3); do
      echo "  cp $f tests/fuzz/$t/<what-it-caught>"
    done
  done
  exit 1
fi
