#!/usr/bin/env bash
# Hostile and broken input, end to end:
#   bash test_hostile.sh FVR_BINARY TEMP_DIR [HOSTILE_DIR [DATA_DIR]]
# Every case must end in one "fvr: error:" line, the exit code of its category (3 argument, 4
# file content, 5 file access), within a time limit, with no output file and the inputs
# unchanged. Prints one line per case and
# "N passed, M failed"; exits non-zero on any failure.
set -u
if [ $# -lt 2 ]; then
  echo "usage: $0 FVR_BINARY TEMP_DIR [HOSTILE_DIR]" >&2
  exit 2
fi
FVR=$(cd "$(dirname "$1")" && pwd)/$(basename "$1")
TMP=$2
HOSTILE=${3:-}
DATA=${4:-}
rm -rf "$TMP"
mkdir -p "$TMP/in" "$TMP/out" || exit 2
cd "$TMP" || exit 2

pass=0
fail=0
skipped=0
ok() { echo "ok    $1"; pass=$((pass + 1)); }
bad() { echo "FAIL  $1: $2"; fail=$((fail + 1)); }

# Checksums of every file under the folders given, to prove the inputs unchanged.
sums() { find "$@" -type f -print0 2>/dev/null | sort -z | xargs -0 -r sha256sum; }

# The exit codes of the categories (fvr --help, README "Reliability").
ARGUMENT=3 FORMAT=4 FILE=5

# refuse NAME LIMIT_S PATTERN COMMAND...: a non-zero exit below 128 within LIMIT_S seconds (one
# of the codes in RC where the caller sets RC, e.g. RC=$FORMAT refuse ...), exactly one stderr
# line "fvr: error: ..." matching PATTERN (grep -E, case-insensitive), nothing left in out/
# (staging folders included) and nothing changed in in/.
refuse() {
  local name=$1 limit=$2 pattern=$3
  shift 3
  rm -rf out
  mkdir out
  local before after
  before=$(sums in "${INPUTS_EXTRA[@]}")
  timeout -s KILL "$limit" "$@" >stdout.txt 2>stderr.txt
  local rc=$?
  after=$(sums in "${INPUTS_EXTRA[@]}")
  local lines
  lines=$(wc -l <stderr.txt)
  if [ $rc -eq 137 ]; then
    bad "$name" "still running after ${limit} s"
  elif [ $rc -eq 0 ]; then
    bad "$name" "exit code 0"
  elif [ $rc -ge 128 ]; then
    bad "$name" "killed by signal $((rc - 128)): $(head -c 300 stderr.txt)"
  elif [ -n "${RC:-}" ] && [[ " $RC " != *" $rc "* ]]; then
    bad "$name" "exit code $rc, expected ${RC// / or }: $(head -c 300 stderr.txt)"
  elif [ "$lines" -ne 1 ] || ! grep -q '^fvr: error: ' stderr.txt; then
    bad "$name" "stderr is not one error line: $(head -c 400 stderr.txt)"
  elif ! grep -qiE "$pattern" stderr.txt; then
    bad "$name" "message lacks '$pattern': $(cat stderr.txt)"
  elif [ -n "$(ls -A out)" ]; then
    bad "$name" "left files: $(ls -A out | tr '\n' ' ')"
  elif [ "$before" != "$after" ]; then
    bad "$name" "an input file changed"
  else
    ok "$name (rc $rc: $(cut -c1-110 stderr.txt))"
  fi
}
INPUTS_EXTRA=()

# ---- the shared hostile files --------------------------------------------------------------------
if [ -n "$HOSTILE" ] && [ -d "$HOSTILE" ]; then
  INPUTS_EXTRA=("$HOSTILE")
  for f in "$HOSTILE"/*; do
    base=$(basename "$f")
    case "$base" in README.md | *.raw) continue ;; esac
    # A damaged file (or one that names a data file it may not read): never an internal error.
    RC="$FORMAT $FILE" refuse "hostile info $base" 5 "$base" "$FVR" info "$f"
    RC="$FORMAT $FILE" refuse "hostile render $base" 5 "$base" "$FVR" render "$f" --size 32x32 -q -o out/x.nrrd
  done
  INPUTS_EXTRA=()
else
  echo "skip  the shared hostile files: folder '${HOSTILE:-<not given>}' is absent"
  skipped=$((skipped + 1))
fi

# ---- outputs never replace inputs ------------------------------------------------------------------
# A detached header's data file (.nhdr and .mhd both write NAME.raw) must not overwrite the
# input's data file of the same name, in either direction, nor the header itself.
"$FVR" phantom gaussians --size 24 -o in/vol.mhd >/dev/null || exit 2
"$FVR" phantom gaussians --size 24 -o in/head.nhdr >/dev/null || exit 2
[ -f in/vol.raw ] && [ -f in/head.raw ] || { echo "phantom writer made no .raw files" >&2; exit 2; }
overwrite() {  # NAME INPUT OUTPUT: run in in/, where the input's data file lies
  local name=$1 input=$2 output=$3
  rm -rf out
  mkdir out
  local before after
  before=$(sums in)
  (cd in && timeout -s KILL 10 "$FVR" render "$input" --size 8 -q -o "$output") >stdout.txt 2>stderr.txt
  local rc=$?
  after=$(sums in)
  if [ $rc -ne "$FILE" ]; then
    bad "$name" "exit code $rc, expected $FILE"
  elif [ "$(wc -l <stderr.txt)" -ne 1 ] || ! grep -qi 'would overwrite' stderr.txt; then
    bad "$name" "not the overwrite error: $(head -c 300 stderr.txt)"
  elif [ "$before" != "$after" ]; then
    bad "$name" "the input changed"
  elif ls -A in | grep -q '\.tmp-'; then
    bad "$name" "left a staging folder"
  else
    ok "$name ($(cut -c1-100 stderr.txt))"
  fi
}
overwrite "mhd input, nhdr output over its .raw" vol.mhd vol.nhdr
overwrite "nhdr input, mhd output over its .raw" head.nhdr head.mhd
overwrite "mhd input over itself" vol.mhd vol.mhd
overwrite "nhdr input over itself" head.nhdr head.nhdr
ln -sf vol.mhd in/link.mhd
overwrite "output through a symlink to the input" vol.mhd link.mhd

# ---- files that are not regular, or lie outside ----------------------------------------------------
ln -sf /dev/zero in/zero.nrrd
RC=$FILE refuse "symlink to /dev/zero" 5 "not a regular file" "$FVR" render in/zero.nrrd -q -o out/x.nrrd
mkfifo in/fifo.nrrd
RC=$FILE refuse "FIFO" 5 "not a regular file" "$FVR" info in/fifo.nrrd
rm -f in/fifo.nrrd
mkdir -p in/sub
printf 'ObjectType = Image\nNDims = 3\nDimSize = 4 4 4\nElementType = MET_UCHAR\nElementDataFile = ../outside.raw\n' >in/sub/ext.mhd
python3 -c "import sys; sys.stdout.buffer.write(bytes(range(64)))" >in/outside.raw  # voxels 0 .. 63
RC=$FILE refuse "data file outside the header's folder" 5 "outside" "$FVR" info in/sub/ext.mhd
printf 'ObjectType = Image\nNDims = 3\nDimSize = 4 4 4\nElementType = MET_UCHAR\nElementDataFile = /etc/passwd\n' >in/sub/passwd.mhd
RC=$FILE refuse "data file /etc/passwd" 5 "outside" "$FVR" render in/sub/passwd.mhd -q -o out/x.nrrd
# Read, not just accepted: the values are those of the outside file.
if timeout 10 "$FVR" info in/sub/ext.mhd --allow-external-data >stdout.txt 2>stderr.txt &&
  grep -q "^dims: *4 x 4 x 4 voxels" stdout.txt && grep -q "^values: *min 0, max 63, mean 31.5$" stdout.txt &&
  grep -q "^files: *2 (header and data)" stdout.txt && [ ! -s stderr.txt ]; then
  ok "--allow-external-data reads it (4 x 4 x 4, values 0 .. 63)"
else
  bad "--allow-external-data reads it" "$(head -c 300 stderr.txt) $(grep -E '^(dims|values|files):' stdout.txt | tr '\n' ' ')"
fi

# ---- DICOM series with a duplicated or a missing slice ------------------------------------------------
DICOM="$DATA/mr_head_dicom_vsseg"
if [ -n "$DATA" ] && [ -d "$DICOM" ]; then
  rm -rf in/dup in/gap
  mkdir -p in/dup in/gap
  cp "$DICOM"/*.dcm in/dup/
  cp "$DICOM"/*.dcm in/gap/
  first=$(ls in/dup | head -1)
  cp "in/dup/$first" "in/dup/zz-copy-of-$first"
  rm "in/gap/$(ls in/gap | sed -n 20p)"
  RC=$FORMAT refuse "DICOM series with a duplicated slice" 20 "same position|duplicat" "$FVR" info in/dup
  RC=$FORMAT refuse "DICOM series with a missing slice" 20 "uneven|missing" "$FVR" render in/gap -q -o out/x.nrrd
  # Every slice read, in one volume: as many planes and files as the folder has .dcm files.
  n=$(ls "$DICOM"/*.dcm | wc -l)
  if timeout 20 "$FVR" info "$DICOM" >stdout.txt 2>stderr.txt &&
    grep -q "^format: *DICOM$" stdout.txt && grep -qE "^dims: *[0-9]+ x [0-9]+ x $n voxels" stdout.txt &&
    grep -q "^files: *$n (header and data)" stdout.txt && [ ! -s stderr.txt ]; then
    ok "the intact DICOM series reads ($n slices)"
  else
    bad "the intact DICOM series reads" "$(head -c 300 stderr.txt) $(grep -E '^(format|dims|files):' stdout.txt | tr '\n' ' ')"
  fi
  rm -rf in/dup in/gap
else
  echo "skip  DICOM series checks: '${DATA:-<not given>}/mr_head_dicom_vsseg' is absent"
  skipped=$((skipped + 1))
fi

# ---- geometry and values out of bounds ----------------------------------------------------------------
nrrd() {  # FILE SPACINGS: a 4x4x4 uint8 NRRD with the given spacings line
  printf 'NRRD0004\ntype: uint8\ndimension: 3\nsizes: 4 4 4\nspacings: %s\nencoding: raw\n\n' "$2" >"$1"
  head -c 64 /dev/urandom >>"$1"
}
for sp in "1e300 1 1" "1e12 1 1" "1e-12 1 1" "0 1 1" "-1 1 1" "nan 1 1" "inf 1 1"; do
  nrrd in/sp.nrrd "$sp"
  RC=$FORMAT refuse "spacing '$sp' (info)" 5 "spacing" "$FVR" info in/sp.nrrd
  RC=$FORMAT refuse "spacing '$sp' (render)" 5 "spacing" "$FVR" render in/sp.nrrd --size 16 -q -o out/x.nrrd
done
nrrd in/wide.nrrd "1e6 1 1"
RC=$ARGUMENT refuse "default detector too large" 5 "detector" "$FVR" render in/wide.nrrd -q -o out/x.nrrd
python3 -c "import struct,sys; sys.stdout.buffer.write(struct.pack('<64f', *([3e38]*64)))" >in/big.raw
RC=$ARGUMENT refuse "values that overflow float32" 10 "too large" "$FVR" render in/big.raw --raw-dims 4,4,4 -q -o out/x.nrrd

# ---- options -----------------------------------------------------------------------------------------
RC=$ARGUMENT refuse "--threads 65536" 5 "threads" "$FVR" render phantom:gaussians:32 --threads 65536 -q -o out/x.png
RC=$ARGUMENT refuse "--threads 40000" 5 "threads" "$FVR" render phantom:gaussians:32 --threads 40000 -q -o out/x.png
RC=$ARGUMENT refuse "--pixel 1e-12" 5 "pixel" "$FVR" render phantom:gaussians:32 --size 64 --pixel 1e-12 -q -o out/x.png
RC=$ARGUMENT refuse "--turntable 200000000" 10 "views" "$FVR" render phantom:gaussians:32 --turntable 200000000 --size 1x1 -q -o out/x.nrrd
RC=$ARGUMENT refuse "--step 1e-300" 5 "step" "$FVR" render phantom:gaussians:32 --method raycast --step 1e-300 -q -o out/x.png
RC=$ARGUMENT refuse "--filter kb:0" 5 "kb" "$FVR" render phantom:gaussians:32 --filter kb:0 -q -o out/x.png
RC=$ARGUMENT refuse "--centre 1e300" 5 "centre" "$FVR" render phantom:gaussians:32 --centre 1e300,0,0 -q -o out/x.png
RC=$ARGUMENT refuse "--read-timeout -1" 5 "timeout" "$FVR" render in/wide.nrrd --read-timeout -1 -q -o out/x.png

# ---- outputs stay whole ----------------------------------------------------------------------------------
# A turntable killed while it writes its PNGs leaves nothing: the set is staged and moved as one,
# and SIGTERM removes the staging folder, then ends fvr by the signal (exit status 128 + 15).
# The signal is sent once the staging folder holds some PNGs but not all: writing the 4000
# takes seconds (3 s for 3000 on the development machine), after seconds of rendering.
rm -rf out
mkdir out
"$FVR" render phantom:gaussians:48 --turntable 4000 --size 96 -q -o out/t.png >/dev/null 2>&1 &
pid=$!
staged=0
for _ in $(seq 1 3000); do
  stage=$(ls -A out | grep '\.tmp-' | head -1)
  if [ -n "$stage" ]; then
    staged=$(ls -A "out/$stage" 2>/dev/null | grep -c '\.png$')
    [ "$staged" -gt 0 ] && break
  fi
  kill -0 "$pid" 2>/dev/null || break
  sleep 0.01
done
kill -TERM "$pid" 2>/dev/null
wait "$pid" 2>/dev/null
rc=$?
if [ "$staged" -eq 0 ] || [ "$staged" -ge 4000 ]; then
  bad "SIGTERM during a PNG series" "not killed while writing: $staged of 4000 PNGs staged (exit code $rc)"
elif [ $rc -ne 143 ]; then
  bad "SIGTERM during a PNG series" "exit code $rc, expected 143 (SIGTERM)"
elif [ -n "$(ls -A out)" ]; then
  bad "SIGTERM during a PNG series" "left: $(ls -A out | head -5 | tr '\n' ' ')"
else
  ok "SIGTERM during a PNG series (killed with $staged of 4000 staged): exit 143, nothing left"
fi

# Two renders of one series at once: the folder holds one whole set, never a mixture. The files
# are compared byte for byte with renders made alone. FFTW_MEASURE may plan the inverse FFT
# differently under load, and a PNG then differs from the lone render in the odd grey level
# (rounding; seen in CI once in 40 files even with the point-sampled phantom). So a set passes
# when no file matches the other run, at least 36 of 40 match this one, and there are 40.
rm -rf out ref_a ref_b
mkdir out ref_a ref_b
"$FVR" render phantom:shepp-logan-hard:48 --turntable 40 --elevation 10 --size 48 -q -o ref_a/s.png
"$FVR" render phantom:shepp-logan-hard:48 --turntable 40 --elevation 50 --size 48 -q -o ref_b/s.png
"$FVR" render phantom:shepp-logan-hard:48 --turntable 40 --elevation 10 --size 48 -q -o out/s.png &
p1=$!
"$FVR" render phantom:shepp-logan-hard:48 --turntable 40 --elevation 50 --size 48 -q -o out/s.png &
p2=$!
wait $p1 $p2
from_a=0
from_b=0
for f in ref_a/*.png; do
  n=$(basename "$f")
  if cmp -s "out/$n" "ref_a/$n"; then from_a=$((from_a + 1)); fi
  if cmp -s "out/$n" "ref_b/$n"; then from_b=$((from_b + 1)); fi
done
if { { [ $from_a -ge 36 ] && [ $from_b -eq 0 ]; } || { [ $from_b -ge 36 ] && [ $from_a -eq 0 ]; }; } &&
  [ "$(ls -A out | wc -l)" -eq 40 ]; then
  ok "two concurrent renders of one PNG series leave one whole set"
else
  bad "concurrent PNG series" "$from_a files of one run and $from_b of the other; $(ls -A out | wc -l) entries"
fi

echo "$pass passed, $fail failed${skipped:+, $skipped skipped}"
[ $fail -eq 0 ]
