#!/usr/bin/env bash
# Makes the Debian package of a build (cpack -G DEB; default build/, after scripts/build.sh) and
# checks it: its control fields and files; unpacked into a scratch folder (dpkg-deb -x), the
# fvr command (--version, a phantom render) and the Python package. With --install (as root,
# e.g. in CI): installs it with apt-get, which brings its Depends from the archive, runs
# /usr/bin/fvr and python3 -c 'import fvr', builds tests/consumer against the installed
# package (find_package(fvr)), and removes the package again.
#   scripts/package.sh [--install] [BUILD_DIR]
set -euo pipefail
cd "$(dirname "$0")/.."
install=0
[ "${1:-}" = --install ] && { install=1; shift; }
B=${1:-build}
start=$(date +%s)
rm -f "$B"/fvr_*.deb
(cd "$B" && cpack -G DEB >cpack.log 2>&1) || { cat "$B/cpack.log"; exit 1; }
deb=$(realpath "$(ls "$B"/fvr_*.deb)")
echo "package.sh: $deb ($(du -h "$deb" | cut -f1))"
dpkg-deb -f "$deb" Package Version Architecture Depends Recommends
files=$(dpkg-deb -c "$deb" | awk '{print $NF}')
grep -E '/bin/fvr$|/fvr\.hpp$|/libfvr_render\.a$|/fvrConfig\.cmake$|/_fvr[^/]*\.so$|/__init__\.py$' <<<"$files"
for want in /usr/bin/fvr /usr/include/fvr/fvr.hpp /fvrConfig.cmake /fvrConfigVersion.cmake; do
  grep -q -- "$want\$" <<<"$files" || { echo "package.sh: the package has no $want" >&2; exit 1; }
done
dpkg-deb -f "$deb" Depends | grep -q libfftw3 || { echo "package.sh: Depends names no FFTW" >&2; exit 1; }

tmp=$(realpath -m "$B/package-check")
rm -rf "$tmp"; mkdir -p "$tmp"
dpkg-deb -x "$deb" "$tmp/root"
"$tmp/root/usr/bin/fvr" --version
"$tmp/root/usr/bin/fvr" render phantom:shepp-logan:64 --view 30,20 -o "$tmp/view.png"
[ -s "$tmp/view.png" ] || { echo "package.sh: no image from the packaged fvr" >&2; exit 1; }
pydir=$(cd "$tmp/root/usr" && ls -d lib/python3*/*-packages 2>/dev/null | head -1 || true)
if [ -n "$pydir" ]; then
  PYTHONPATH="$tmp/root/usr/$pydir" PYTHONDONTWRITEBYTECODE=1 /usr/bin/python3 \
    tests/consumer/check.py "$tmp/root/usr/"
fi

if [ "$install" = 1 ]; then
  export DEBIAN_FRONTEND=noninteractive
  apt-get install -y -qq "$deb"
  /usr/bin/fvr --version | head -1
  /usr/bin/fvr render phantom:gaussians:48 --view 30,20 -o "$tmp/installed.nrrd"
  [ -z "$pydir" ] || PYTHONDONTWRITEBYTECODE=1 /usr/bin/python3 tests/consumer/check.py /usr/lib/
  rc=0
  cmake -S tests/consumer -B "$tmp/consumer" -G Ninja -DCMAKE_BUILD_TYPE=Release >"$tmp/consumer.log" 2>&1 &&
    cmake --build "$tmp/consumer" >>"$tmp/consumer.log" 2>&1 && "$tmp/consumer/fvr_consumer" || rc=$?
  apt-get remove -y -qq fvr >/dev/null
  [ "$rc" = 0 ] || { tail -30 "$tmp/consumer.log"; echo "package.sh: the consumer failed against the installed package" >&2; exit 1; }
fi
echo "package.sh: ok, $(( $(date +%s) - start )) s"
