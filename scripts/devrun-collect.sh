# Sourced by the scripts/collect-*devlibs.sh scripts: copies binaries built here and the shared
# libraries they load that a bare GPU machine lacks into a folder under .devrun/ (git-ignored,
# carried to the GPU machine). The C/C++ runtime, the NVIDIA driver (libcuda, libEGL_nvidia,
# libGLX) and the CUDA toolkit's own libraries (cudart, cuFFT) are left to that machine.
#   collect_binaries DEST HINT BINARY...   (DEST/bin, DEST/lib; HINT: how to build a missing one)
collect_binaries() {
  local dest=$1 hint=$2
  shift 2
  local b name path
  for b in "$@"; do
    [[ -x $b ]] || { echo "missing $b: $hint" >&2; exit 1; }
  done
  rm -rf "$dest/bin" "$dest/lib"
  mkdir -p "$dest/bin" "$dest/lib"
  cp "$@" "$dest/bin/"
  local skip='^(linux-vdso|libc\.so|libm\.so|libstdc\+\+|libgcc_s|libpthread|libdl\.so|librt\.so|ld-linux|libcuda\.so|libcudart|libcufft|libnvidia|libEGL_nvidia|libGLX)'
  for b in "$@"; do
    ldd "$b" | awk '/=> \// {print $1, $3}' | while read -r name path; do
      [[ $name =~ $skip ]] && continue
      cp -L "$path" "$dest/lib/$name"
    done
  done
  ls -l "$dest/bin" "$dest/lib"
  du -sh "$dest" .devrun
}
