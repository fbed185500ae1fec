#!/usr/bin/env bash
# The front ends use the library through its public headers only (issue 11): every
# #include "..." of the command line (src/cli), the viewer (src/viewer), the Python module
# (python/src) and the benchmarks (bench) must name
#   fvr/...           a public header (include/fvr/) or the installed fvr/fvr_config.hpp,
#   fvr_config.hpp    the generated configuration header, or
#   a front end's own header: in the including file's folder or another folder of the front
#                     ends ("bench_util.hpp" in bench/lib, "cli/progress.hpp" and
#                     "viewer/core.hpp" under src/). Those headers are checked here too, so
#                     whatever a front end includes reaches the library through include/fvr/.
# Anything else (common/, core/, cpu/, cuda/, io/, phantom/: the library's internal headers)
# fails, and so does #include <X> where src/X exists. One line per offender, FILE:LINE.
#   check_public_headers.sh SOURCE_DIR
set -u
src=${1:?usage: check_public_headers.sh SOURCE_DIR}
cd "$src" || exit 2

roots=(src/cli src/viewer python/src bench)
status=0
offend() {
  echo "$1:$2: #include $3: not a public header; front ends use include/fvr/ only"
  status=1
}

# Every folder of the front ends, for the headers they share.
front_dirs=()
for root in "${roots[@]}"; do
  [[ -d $root ]] || continue
  while IFS= read -r d; do front_dirs+=("$d"); done < <(find "$root" -type d | sort)
done

# OK if `name` (no ..) is a front end's header: beside the file, in a folder of the front ends,
# or under src/ in one of them ("viewer/core.hpp").
front_end_header() {
  local dir=$1 name=$2 d
  [[ $name == *..* ]] && return 1
  [[ -f $dir/$name ]] && return 0
  for d in "${front_dirs[@]}"; do
    [[ -f $d/$name ]] && return 0
  done
  for d in "${roots[@]}"; do
    [[ $d == src/* && $name == "${d#src/}"/* && -f src/$name ]] && return 0
  done
  return 1
}

for root in "${roots[@]}"; do
  [[ -d $root ]] || continue
  while IFS= read -r file; do
    dir=$(dirname "$file")
    lineno=0
    while IFS= read -r line || [[ -n $line ]]; do
      lineno=$((lineno + 1))
      if [[ $line =~ ^[[:space:]]*#[[:space:]]*include[[:space:]]*\"([^\"]+)\" ]]; then
        name=${BASH_REMATCH[1]}
        [[ $name == fvr/* || $name == fvr_config.hpp ]] && continue
        front_end_header "$dir" "$name" && continue
        offend "$file" "$lineno" "\"$name\""
      elif [[ $line =~ ^[[:space:]]*#[[:space:]]*include[[:space:]]*\<([^\>]+)\> ]]; then
        name=${BASH_REMATCH[1]}
        [[ $name != fvr/* && -f src/$name ]] && offend "$file" "$lineno" "<$name>"
      fi
    done < "$file"
  done < <(find "$root" -type f \( -name '*.cpp' -o -name '*.hpp' -o -name '*.h' -o -name '*.cu' \
                                  -o -name '*.cuh' -o -name '*.cc' -o -name '*.c' \) | sort)
done
if [[ $status == 0 ]]; then
  echo "check_public_headers: the front ends (${roots[*]}) include public headers only"
fi
exit $status
