#!/usr/bin/env bash
# fvr view end to end: frames saved through the display path (GL texture + mapping shader +
# read-back), headless (EGL) and in a window under Xvfb, against fvr render of the same views
# with the same mapping; documented drags and keys; GIF export; errors.
#   test_viewer.sh FVR IMGTOOL TMPDIR
set -euo pipefail
fvr=$1 tool=$2 tmp=$3
rm -rf "$tmp"
mkdir -p "$tmp"
cd "$tmp"

# The one tolerance, in grey levels of 8-bit PNGs: the viewer maps in fp32 in the shader and GL
# rounds to 8 bits; fvr render maps in double and rounds with lround. They may differ by one
# level where a value falls on a rounding boundary; any other difference is a bug.
TOL=1
IN=phantom:shepp-logan:48
MAP=window:30,15
fail() { echo "FAIL: $*" >&2; exit 1; }
same() { "$tool" diff "$1" "$2" "$TOL" || fail "$1 differs from $2"; }
render() { local out=$1; shift; "$fvr" render "$IN" --map "$MAP" -q -o "$out" "$@"; }
# expect_error DIR CMD...: fails with one "fvr: error:" line, non-zero, writes nothing in DIR.
expect_error() {
  local dir=$1 rc=0
  shift
  "$@" >out.txt 2>err.txt || rc=$?
  [[ $rc -ne 0 ]] || fail "no error from: $*"
  [[ $(wc -l <err.txt) -eq 1 ]] && grep -q '^fvr: error: ' err.txt || { cat err.txt; fail "not one error line: $*"; }
  [[ -z $(ls -A "$dir") ]] || fail "partial output in $dir after: $*"
  cat err.txt
}

# ---- headless: scripted views and the documented input, against fvr render -------------------
mkdir h
cat >views.txt <<'END'
view 30,20
save v1.png
euler 10,40,70
save v2.png
axis -y
exp 0.05
map window:0.6,0.7
save v3.png
exp off
map window:30,15
# the documented drags, window 800x600 (radius 300): 150 px = sin 30 degrees
view 0,0
drag 400,300 550,300
save drag_right.png
view 0,0
drag 400,300 400,450 3
save drag_down.png
key i
save key_i.png
key r
key f
key p
key c
save keys_fpc.png
END
"$fvr" view "$IN" --map "$MAP" --headless --script views.txt --out-dir h --window-size 800x600 \
  --view 0,0 >log.txt
cat log.txt
render r1.png --view 30,20
render r2.png --euler 10,40,70
"$fvr" render "$IN" --axis -y --exp 0.05 --map window:0.6,0.7 -q -o r3.png
render rdr.png --view 30,0
render rdd.png --view 0,-30
render rki.png --view 0,-30 --invert
render rk.png --view 0,0 --invert --filter sinc --pad 3 --no-compensation
same h/v1.png r1.png
same h/v2.png r2.png
same h/v3.png r3.png
same h/drag_right.png rdr.png
same h/drag_down.png rdd.png
same h/key_i.png rki.png
same h/keys_fpc.png rk.png
! "$tool" diff h/drag_right.png rdd.png "$TOL" >/dev/null || fail "different views compare equal"

# ---- headless turntable and GIF ---------------------------------------------------------------
mkdir t
"$fvr" view "$IN" --map "$MAP" --headless --turntable 4 --elevation 10 --out-dir t --gif t/spin.gif -q
render rt.png --turntable 4 --elevation 10
for i in 0 1 2 3; do same "t/turntable_00$i.png" "rt_00$i.png"; done
"$tool" gif t/spin.gif t/turntable_000.png t/turntable_001.png t/turntable_002.png \
  t/turntable_003.png || fail "GIF frames differ from the PNG frames"

# ---- the window under Xvfb: events through the GLFW path's handlers ---------------------------
command -v xvfb-run >/dev/null || fail "xvfb-run is missing (scripts/install-deps.sh installs xvfb)"
mkdir w
cat >events.txt <<'END'
save w0.png
drag 400,300 550,300
save w1.png
key i
save w2.png
scroll 2
save w3.png
screenshot shot.png
quit
END
xvfb-run -a -s "-screen 0 1024x768x24" "$fvr" view "$IN" --map "$MAP" --view 0,0 \
  --window-size 800x600 --events events.txt --out-dir w
render rw0.png --view 0,0
render rw2.png --view 30,0 --invert
same w/w0.png rw0.png
same w/w1.png rdr.png
same w/w2.png rw2.png
same w/w3.png rw2.png  # the wheel zooms the display only
[[ $("$tool" size w/shot.png) == "800 600 3" ]] || fail "screenshot is not the 800x600 window"

# ---- errors: one line, non-zero exit, nothing written -----------------------------------------
mkdir e
expect_error e env -u DISPLAY -u WAYLAND_DISPLAY "$fvr" view "$IN" --out-dir e
grep -q -- '--headless' err.txt || fail "the no-display message does not point to --headless"
expect_error e "$fvr" view "$IN" --headless --out-dir e
printf 'view 30,20\nsave a.png\nspin 3\n' >bad.txt
expect_error e "$fvr" view "$IN" --headless --script bad.txt --out-dir e
grep -q 'line 3' err.txt || fail "the script error does not name the line"
printf 'save ../escape.png\n' >bad2.txt
expect_error e "$fvr" view "$IN" --headless --script bad2.txt --out-dir e
printf 'screenshot s.png\n' >bad3.txt
expect_error e "$fvr" view "$IN" --headless --script bad3.txt --out-dir e
expect_error e "$fvr" view "$IN" --headless --turntable 2 --out-dir missing_dir
expect_error e "$fvr" view "$IN" --headless --script views.txt --gif e/x.gif --out-dir e
expect_error e "$fvr" view "$IN" --headless --turntable 2 --mp4 e/x.txt --out-dir e
expect_error e env PATH=/nonexistent "$fvr" view "$IN" --headless --turntable 2 --mp4 e/x.mp4 --out-dir e
grep -q ffmpeg err.txt || fail "the MP4 message does not name ffmpeg"
expect_error e "$fvr" view no_such_volume.nrrd --headless --turntable 2 --out-dir e
expect_error e "$fvr" view "$IN" --headless --turntable 2 --map window:0,1 --out-dir e
expect_error e "$fvr" view "$IN" --headless --turntable 2 --pad 9 --out-dir e
echo "viewer end to end: all checks passed"
