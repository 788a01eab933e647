#!/usr/bin/env bash
# clang-tidy-14 (.clang-tidy, every enabled check an error) over the suite's own sources.
#   scripts/check-tidy.sh            the .cc files changed since the commit in .ci/tidy-base (the
#                                    last whole-tree clean run) plus the sources including a
#                                    changed header: what CI runs
#   scripts/check-tidy.sh --all      every .cc file of libavd/ and tools/ (about 10 s a file)
# Needs a configured build folder with compile_commands.json (BUILD=build by default).
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=${BUILD:-build}
TIDY=${CLANG_TIDY:-clang-tidy-14}
JOBS=${JOBS:-2}
[ -f "$BUILD/compile_commands.json" ] || cmake -S . -B "$BUILD" -G Ninja >/dev/null
# Generated sources (embedded schemas, version) must exist for the compile commands to parse.
ninja -C "$BUILD" libavd/core/version.cc libavd/core/embedded_schemas.cc >/dev/null 2>&1 || true
mapfile -t all < <(git ls-files 'libavd/*.cc' 'tools/*.cc')
if [ "${1:-}" = "--all" ]; then
  files=("${all[@]}")
else
  base=$(cat .ci/tidy-base)
  if ! git cat-file -e "$base^{commit}" 2>/dev/null; then
    # A shallow clone lacks the base: check everything rather than nothing.
    echo "check-tidy: $base is not in this clone; checking every file"
    exec "$PWD/scripts/check-tidy.sh" --all
  fi
  mapfile -t changed < <(git diff --name-only "$base" -- 'libavd/*' 'tools/*' .clang-tidy)
  files=()
  if printf '%s\n' "${changed[@]}" | grep -qx '.clang-tidy'; then
    files=("${all[@]}")
  else
    for f in "${all[@]}"; do
      hit=0
      for c in "${changed[@]}"; do
        if [ "$c" = "$f" ]; then hit=1; break; fi
        case "$c" in *.h) grep -q "#include \"$c\"" "$f" && { hit=1; break; } ;; esac
      done
      [ $hit -eq 1 ] && files+=("$f")
    done
  fi
fi
if [ ${#files[@]} -eq 0 ]; then
  echo "check-tidy: no source changed since $(cat .ci/tidy-base)"
  exit 0
fi
echo "check-tidy: ${#files[@]} files"
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
export TIDY BUILD out
# One clang-tidy per file, JOBS at a time; a file's report is printed only when it has findings.
printf '%s\n' "${files[@]}" | xargs -P "$JOBS" -I{} sh -c '
  log="$out/$(echo "{}" | tr / _).log"
  if ! "$TIDY" -p "$BUILD" --quiet --warnings-as-errors="*" "{}" >"$log" 2>&1; then
    touch "$log.fail"
    grep -v "warnings\? generated\|^\*\* WARNING \*\*\|^Suppressed\|^Use -header-filter" "$log" || true
  fi' || true
fails=$(find "$out" -name '*.fail' | wc -l)
if [ "$fails" -gt 0 ]; then
  echo "check-tidy: $fails of ${#files[@]} files have clang-tidy errors (above)" >&2
  exit 1
fi
echo "check-tidy: ${#files[@]} files clean"
