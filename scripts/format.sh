#!/usr/bin/env bash
# clang-format (Debian 12's, 14) over every C++ and CUDA source of the repository, with the
# style of .clang-format. `scripts/format.sh` rewrites the files; `scripts/format.sh --check`
# (CI) changes nothing and fails, naming each file, where one is not formatted.
set -euo pipefail
cd "$(dirname "$0")/.."
if ! command -v clang-format >/dev/null; then
  [[ $(id -u) -eq 0 ]] || { echo "format.sh: clang-format is missing (apt-get install clang-format)" >&2; exit 1; }
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq && apt-get install -y -qq --no-install-recommends clang-format
fi
# Tracked sources, plus new ones not yet committed; the fuzz corpora under tests/fuzz are data.
mapfile -t files < <({ git ls-files; git ls-files --others --exclude-standard; } |
  grep -E '\.(cpp|hpp|cu|cuh|h)$' | grep -v '^tests/fuzz/' | sort -u)
if [[ ${1:-} == --check ]]; then
  bad=0
  for f in "${files[@]}"; do
    [[ -f $f ]] || continue
    clang-format --style=file "$f" | cmp -s - "$f" || { echo "not formatted: $f"; bad=1; }
  done
  [[ $bad -eq 0 ]] && echo "format.sh: ${#files[@]} files formatted"
  exit $bad
fi
clang-format --style=file -i "${files[@]}"
