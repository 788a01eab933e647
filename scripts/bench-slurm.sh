#!/usr/bin/env bash
# The cost of Slurm scale-out on one machine (issue 15, acceptance 2): a 40-clip avd-build
# unsharded and local (--jobs = every core) against 4 Slurm shards (one core each, as many at
# once as there are cores) + the merge job, on a single-node Slurm started from nothing
# (tests/slurm/cluster.sh); runs interleaved REPEAT times, the bytes compared each time.
#   scripts/bench-slurm.sh [OUT_DIR]     (default build/bench/slurm; CLIPS=40 SEED=41 REPEAT=3)
# Prints each run's wall time and the ratio of the medians (target <= 1.25).
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
OUT=$(realpath -m "${1:-build/bench/slurm}")
CLIPS=${CLIPS:-40}
SEED=${SEED:-41}
REPEAT=${REPEAT:-3}
CORES=$(nproc)
export AVD_BIN=${AVD_BIN:-$ROOT/build/bin}
scripts/install-deps.sh --slurm >/dev/null
[ -x "$AVD_BIN/avd-build" ] || { echo "bench-slurm: build first (scripts/test.sh)" >&2; exit 1; }
mkdir -p "$OUT"
SESSION="$OUT/session-$CLIPS-$SEED"
if [ ! -f "$SESSION/session.json" ]; then
  echo "== avd-synth: $CLIPS clips, seed $SEED"
  "$AVD_BIN/avd-synth" -q --out "$SESSION" --clips "$CLIPS" --seed "$SEED" --force
fi
CLUSTER="$OUT/cluster"
trap '"$ROOT/tests/slurm/cluster.sh" stop "$CLUSTER" || true' EXIT
eval "$(tests/slurm/cluster.sh start "$CLUSTER")"
export SLURM_CONF
hashes() { (cd "$1" && find . -type f -print0 | sort -z | xargs -0 sha256sum); }
now() { date +%s.%N; }
local_s=() slurm_s=()
for ((r = 1; r <= REPEAT; ++r)); do
  rm -rf "$OUT/local" "$OUT/sharded" "$OUT/sharded.shards"
  t0=$(now)
  "$AVD_BIN/avd-build" -q --session "$SESSION" --out "$OUT/local" --jobs "$CORES" --no-cache || [ $? -eq 3 ]
  t1=$(now)
  scripts/slurm/submit.sh build -q --session "$SESSION" --out "$OUT/sharded" --shards 4 \
    --throttle "$CORES" --cpus-per-task 1 --no-cache --wait >/dev/null
  t2=$(now)
  diff <(hashes "$OUT/local") <(hashes "$OUT/sharded") >/dev/null ||
    { echo "bench-slurm: the sharded dataset differs from the local one" >&2; exit 1; }
  local_s+=("$(echo "$t1 - $t0" | awk '{print $1 - $3}')")
  slurm_s+=("$(echo "$t2 - $t1" | awk '{print $1 - $3}')")
  echo "run $r: local $(printf %.1f "${local_s[-1]}") s, 4 Slurm shards + merge $(printf %.1f "${slurm_s[-1]}") s (bytes identical)"
done
/usr/bin/python3 - "${local_s[*]}" "${slurm_s[*]}" "$CLIPS" "$CORES" <<'PY'
import statistics, sys
l = [float(x) for x in sys.argv[1].split()]; s = [float(x) for x in sys.argv[2].split()]
ml, ms = statistics.median(l), statistics.median(s)
print(f"{sys.argv[3]}-clip avd-build on {sys.argv[4]} cores: local {ml:.1f} s, Slurm 4 shards + merge {ms:.1f} s: "
      f"{ms / ml:.3f}x (target <= 1.25x) {'PASS' if ms / ml <= 1.25 else 'FAIL'}")
PY
