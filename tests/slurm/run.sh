#!/usr/bin/env bash
# The Slurm test (issue 15; ctest -L slurm): a real single-node Slurm started from nothing
# (tests/slurm/cluster.sh), then through scripts/slurm/submit.sh
#   1. a 4-shard avd-build + merge of a small synthetic session, byte-identical to a local run;
#   2. the kill test: a shard killed while it runs (scancel), the merge cancelled with it, the
#      merge by hand refusing the partial set and naming the shard, the shard resubmitted alone
#      (--only) completing the set: the same bytes again; a whole resubmission runs nothing anew;
#   3. a 4-shard avd-augment + merge of that dataset, byte-identical to a local run;
#   4. a 4-shard avd-eval run + merge of its train split: the local run's predictions, notes,
#      events and report (all but the report's timing);
#   5. 3-shard avd-augment pairs --materialize + merge of the augmented dataset, and
#   6. a 3-shard avd-eval calibrate + merge of the train split: each the local run's bytes.
# The daemons it started are stopped by pid at the end, pass or fail.
#   tests/slurm/run.sh BIN_DIR SESSION WORK_DIR
set -euo pipefail
[ $# -eq 3 ] || { echo "usage: tests/slurm/run.sh BIN_DIR SESSION WORK_DIR" >&2; exit 2; }
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
export AVD_BIN=$(realpath "$1")
SESSION=$(realpath "$2")
WORK=$(realpath -m "$3")

"$ROOT/scripts/install-deps.sh" --slurm >/dev/null
rm -rf "$WORK"
mkdir -p "$WORK"
CLUSTER="$WORK/cluster"
cleanup() { "$ROOT/tests/slurm/cluster.sh" stop "$CLUSTER" || true; }
trap cleanup EXIT
eval "$("$ROOT/tests/slurm/cluster.sh" start "$CLUSTER")"
export SLURM_CONF
SUBMIT="$ROOT/scripts/slurm/submit.sh"

fail() {
  echo "FAIL: $*" >&2
  for f in "$WORK"/*.shards/log/*; do
    [ -f "$f" ] && { echo "--- $f" >&2; tail -5 "$f" >&2; }
  done
  exit 1
}
# Every file of a folder with its hash, by relative path.
hashes() { (cd "$1" && find . -type f -print0 | sort -z | xargs -0 sha256sum); }
same_bytes() {
  diff <(hashes "$1") <(hashes "$2") >/dev/null || fail "$2 differs from $1: $(diff <(hashes "$1") <(hashes "$2") | head -4)"
  echo "ok: $2 holds the bytes of $1 ($(hashes "$1" | wc -l) files)"
}

echo "== local avd-build (both cores)"
"$AVD_BIN/avd-build" -q --session "$SESSION" --out "$WORK/local" --jobs 2 || [ $? -eq 3 ]

echo "== 1. four Slurm shards + merge"
"$SUBMIT" build --session "$SESSION" --out "$WORK/ds" --shards 4 --throttle 2 --wait -q ||
  fail "the sharded build did not complete"
same_bytes "$WORK/local" "$WORK/ds"

echo "== 2. a shard killed while it runs"
ids=$("$SUBMIT" build --session "$SESSION" --out "$WORK/kill" --shards 4 --throttle 1 --parsable -q)
read -r array merge <<<"$ids"
# Shard 3 is array task 2; one task at a time, so it runs alone for seconds.
state=""
for _ in $(seq 600); do
  state=$(squeue --noheader -j "${array}_2" -o '%T' 2>/dev/null || true)
  [ "$state" = RUNNING ] && break
  sleep 0.1
done
[ "$state" = RUNNING ] || fail "shard 3 was never seen running (state '$state')"
scancel --signal=KILL "${array}_2"
for _ in $(seq 600); do
  [ -z "$(squeue --noheader -j "$array,$merge" 2>/dev/null)" ] && break
  sleep 0.2
done
[ -z "$(squeue --noheader -j "$array,$merge" 2>/dev/null)" ] || fail "jobs $array/$merge still queued"
merge_state=$(scontrol show job -o "$merge" | sed -n 's/.*JobState=\([A-Z_]*\).*/\1/p')
[ "$merge_state" = CANCELLED ] || fail "the merge after a killed shard ended '$merge_state', not CANCELLED"
[ ! -e "$WORK/kill" ] || fail "a dataset appeared without shard 3"
[ ! -e "$WORK/kill.shards/done/shard-0003.sha256" ] || fail "the killed shard left a done-marker"
for k in 1 2 4; do
  [ -f "$WORK/kill.shards/done/shard-000$k.sha256" ] || fail "shard $k of the killed run has no marker"
done
msg=$("$ROOT/scripts/slurm/merge.sh" build "$WORK/kill" 4 2>&1) && fail "the merge by hand took a partial set"
grep -q "missing shard(s) 3;" <<<"$msg" || fail "the merge did not name shard 3: $msg"
echo "ok: killed shard 3: merge cancelled, the merge by hand refuses ($msg)"
"$SUBMIT" build --session "$SESSION" --out "$WORK/kill" --shards 4 --only 3 --wait -q ||
  fail "the resubmitted shard did not complete the set"
same_bytes "$WORK/local" "$WORK/kill"
rm -rf "$WORK/kill"
ids=$("$SUBMIT" build --session "$SESSION" --out "$WORK/kill" --shards 4 --wait --parsable -q) ||
  fail "the whole resubmission did not complete"
again=${ids%% *}
ran=$(grep -L "done already" "$WORK"/kill.shards/log/shard-*."$again".out || true)
[ -z "$ran" ] || fail "a whole resubmission ran finished shards again: $ran"
same_bytes "$WORK/local" "$WORK/kill"
echo "ok: a whole resubmission found all four shards done and merged them again"
"$SUBMIT" build --session "$SESSION" --out "$WORK/kill" --shards 5 --parsable -q 2>/dev/null &&
  fail "a resubmission with another plan into the same shards was taken"

echo "== 3. avd-augment: four Slurm shards + merge"
"$AVD_BIN/avd-augment" -q --dataset "$WORK/local" --out "$WORK/aug-local" --count 12 --seed 3 --jobs 2
"$SUBMIT" augment --dataset "$WORK/local" --out "$WORK/aug" --count 12 --seed 3 --shards 4 \
  --throttle 2 --wait -q || fail "the sharded augment did not complete"
same_bytes "$WORK/aug-local" "$WORK/aug"
echo "== 4. avd-eval run: four Slurm shards + merge"
"$AVD_BIN/avd-eval" -q run --dataset "$WORK/local" --split train --fps 60,240 --jobs 2 \
  --report "$WORK/eval-local" >/dev/null
"$SUBMIT" eval --dataset "$WORK/local" --split train --fps 60,240 --report "$WORK/eval" \
  --shards 4 --throttle 2 --wait -q || fail "the sharded avd-eval run did not complete"
for f in predictions.jsonl notes.jsonl events.csv report.md; do
  cmp -s "$WORK/eval-local/$f" "$WORK/eval/$f" || fail "eval: $f differs from the local run's"
done
/usr/bin/python3 - "$WORK/eval-local/report.json" "$WORK/eval/report.json" <<'PY' || fail "eval: report.json differs beyond its timing"
import json, sys
a, b = (json.load(open(p)) for p in sys.argv[1:])
a.pop("timing"); b.pop("timing")
sys.exit(0 if a == b else 1)
PY
echo "ok: the sharded avd-eval run gives the local run's predictions and report"

echo "== 5. avd-augment pairs --materialize: three Slurm shards + merge"
# Siblings of one folder: pairs.json names the dataset relative to itself.
mkdir -p "$WORK/pairs"
"$AVD_BIN/avd-augment" -q pairs --dataset "$WORK/aug" --out "$WORK/pairs/local" --per-sequence 4 \
  --materialize >/dev/null
"$SUBMIT" pairs --dataset "$WORK/aug" --out "$WORK/pairs/slurm" --per-sequence 4 --materialize \
  --shards 3 --wait -q || fail "the sharded avd-augment pairs did not complete"
same_bytes "$WORK/pairs/local" "$WORK/pairs/slurm"

echo "== 6. avd-eval calibrate: three Slurm shards + merge"
"$AVD_BIN/avd-eval" -q calibrate --dataset "$WORK/local" --out "$WORK/calib-local.json" --jobs 2 \
  >/dev/null
"$SUBMIT" calibrate --dataset "$WORK/local" --out "$WORK/calib.json" --shards 3 --wait -q ||
  fail "the sharded avd-eval calibrate did not complete"
cmp -s "$WORK/calib-local.json" "$WORK/calib.json" || fail "calib.json differs from the local run's"
echo "ok: the sharded calibration is the local run's calib.json"
echo "PASS: Slurm build, kill and resubmit, augment, eval, pairs, calibrate"
