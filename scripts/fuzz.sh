#!/usr/bin/env bash
# libFuzzer runs of the fuzz targets in tests/fuzz/ (docs/fuzzing.md).
#   scripts/fuzz.sh TARGET SECONDS   one target (lvx, manifest, masks, predictions, zed, dataset)
#   scripts/fuzz.sh --ci [SECONDS]   every target for SECONDS each (default 20), a line each
# Builds BUILD (default build-fuzz, clang-14, -DAVD_FUZZ=ON) first, only the fuzz targets. Each
# run starts from the committed seeds tests/fuzz/corpus/TARGET/ and adds what it finds to
# BUILD/corpus/TARGET/ (the committed corpus is never written). A crash, leak, timeout or
# out-of-memory exits 1 and leaves the input in BUILD/crashes/TARGET/; replay it with
#   BUILD/bin/fuzz_TARGET BUILD/crashes/TARGET/crash-...
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=$(realpath -m "${BUILD:-build-fuzz}")
JOBS=${JOBS:-2}
TARGETS=(lvx manifest masks predictions zed dataset)

usage() {
  echo "usage: scripts/fuzz.sh TARGET SECONDS | --ci [SECONDS]   (targets: ${TARGETS[*]})" >&2
  exit 2
}

build() {
  scripts/install-deps.sh >/dev/null
  mkdir -p "$BUILD/logs"
  if [ ! -f "$BUILD/build.ninja" ] &&
     ! CC=clang-14 CXX=clang++-14 cmake -S . -B "$BUILD" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
         -DAVD_FUZZ=ON -DAVD_WERROR=ON -DAVD_BUILD_TESTS=ON -DAVD_BUILD_BENCH=OFF >"$BUILD/logs/configure.log" 2>&1; then
    tail -n 40 "$BUILD/logs/configure.log" >&2
    exit 1
  fi
  if ! ninja -C "$BUILD" -j"$JOBS" "${TARGETS[@]/#/fuzz_}" >"$BUILD/logs/build.log" 2>&1; then
    tail -n 40 "$BUILD/logs/build.log" >&2
    exit 1
  fi
}

# A number from libFuzzer's final stats ("stat::NAME: N"), 0 when absent.
final_stat() { grep -o "stat::$1: *[0-9]*" "$2" | grep -o '[0-9]*$' | tail -n 1 || echo 0; }
# A field of libFuzzer's last status line ("#N: cov: C ft: F corp: K ..." in fork mode).
status_field() { grep -oE "^#[0-9]+:?[[:space:]].*" "$2" | tail -n 1 | grep -oE "$1[0-9]+" | grep -oE '[0-9]+$' || echo 0; }

# run TARGET SECONDS MODE: fuzzes and prints one line; returns 1 when the run found something.
# MODE "one" stops at the first crash (libFuzzer's default; the input to debug). MODE "ci" runs
# the whole time in libFuzzer's fork mode, going on past crashes, so one run lists every
# distinct crash it meets (an open bug then does not hide the next one).
run() {
  local t=$1 secs=$2 mode=$3
  local corpus=$BUILD/corpus/$t crashes=$BUILD/crashes/$t log=$BUILD/logs/$t.log
  mkdir -p "$corpus" "$crashes" "$BUILD/logs" "$BUILD/tmp"
  local args=(-max_total_time="$secs" -artifact_prefix="$crashes/" -timeout=20 -rss_limit_mb=2048
              -max_len=16384)
  if [ "$mode" = ci ]; then
    args+=(-fork=1 -ignore_crashes=1 -ignore_ooms=1 -ignore_timeouts=1)
  else
    args+=(-print_final_stats=1)
  fi
  if [ -f "tests/fuzz/dicts/$t.dict" ]; then args+=(-dict="tests/fuzz/dicts/$t.dict"); fi
  local rc=0 start=$BUILD/logs/$t.start
  touch "$start"
  # A crashing input ends its process before the target removes its scratch folder.
  rm -rf "$BUILD/tmp"/avd-fuzz-*
  # The targets' scratch files go under BUILD/tmp, not the shared /tmp.
  TMPDIR=$BUILD/tmp ASAN_SYMBOLIZER_PATH=/usr/lib/llvm-14/bin/llvm-symbolizer \
    ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1} UBSAN_OPTIONS=${UBSAN_OPTIONS:-halt_on_error=1:print_stacktrace=1} \
    "$BUILD/bin/fuzz_$t" "${args[@]}" "$corpus" "tests/fuzz/corpus/$t" >"$log" 2>&1 || rc=$?
  local execs found new
  found=$(find "$crashes" -type f -newer "$start" | wc -l)
  new=$(find "$corpus" -type f -newer "$start" | wc -l)
  if [ "$mode" = ci ]; then
    execs=$(status_field '^#' "$log")
  else
    execs=$(final_stat number_of_executed_units "$log")
  fi
  printf 'fuzz_%-12s %9s execs in %ss, coverage %s edges, %s new inputs, %s crash input(s)%s\n' \
    "$t" "$execs" "$secs" "$(status_field 'cov: ' "$log")" "$new" "$found" \
    "$([ "$found" -gt 0 ] || [ "$rc" -ne 0 ] && echo " -> $crashes/")"
  if [ "$found" -gt 0 ] || [ "$rc" -ne 0 ]; then
    # What the crash inputs do, one line per distinct reason (quoted input text masked), with
    # how many inputs gave it and one of them.
    local f
    for f in $(find "$crashes" -type f -newer "$start" | sort | head -n 50); do
      echo "$(why "$t" "$f" | sed -E "s/'[^']*'/'...'/g")|$f"
    done | sort | awk -F'|' '{n[$1]++; if (!($1 in e)) e[$1] = $2}
                              END {for (k in n) printf "  %dx %s\n     e.g. %s\n", n[k], k, e[k]}'
    return 1
  fi
}

# What goes wrong when TARGET replays one input, in one line: the target's own finding, UBSan's
# "file:line: runtime error", or the sanitizer's summary with the first frame in our code.
why() {
  local out first frame
  out=$(TMPDIR=$BUILD/tmp ASAN_SYMBOLIZER_PATH=/usr/lib/llvm-14/bin/llvm-symbolizer \
        UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1 timeout 60 \
        "$BUILD/bin/fuzz_$1" -runs=1 "$2" 2>&1) || true
  first=$(grep -m 1 -E 'avd-fuzz: FINDING|runtime error' <<<"$out" || true)
  if [ -z "$first" ]; then
    first=$(grep -m 1 -E '^SUMMARY|ERROR: libFuzzer' <<<"$out" |
            sed -E 's/^==[0-9]+== ?//; s/ \([^)]*(BuildId|\+0x)[^)]*\)//g' || true)
  fi
  # A report placed in a system header (a vector's operator[]) is named by its caller in ours.
  frame=$(grep -m 1 -oE '^ +#[0-9]+ .* /[^ ]*/libavd/[^ ]+' <<<"$out" | grep -oE 'libavd/[^ ]+$' || true)
  if [ -n "$first" ] && [ -n "$frame" ] && [[ $first != *libavd/* ]]; then first="$first (at $frame)"; fi
  echo "${first:-no longer fails}"
}

case "${1:-}" in
  --ci)
    secs=${2:-20}
    build
    failed=0
    for t in "${TARGETS[@]}"; do run "$t" "$secs" ci || failed=1; done
    exit "$failed"
    ;;
  "" | -*) usage ;;
  *)
    t=${1#fuzz_}
    [ $# -eq 2 ] || usage
    [[ " ${TARGETS[*]} " == *" $t "* ]] || usage
    build
    run "$t" "$2" one
    ;;
esac
