#!/usr/bin/env bash
# Submits a sharded avd-build, avd-augment or avd-eval run to Slurm (issue 15; docs/scale.md): the
# N shards as one job array, the merge as a job that runs only when every shard succeeded.
#
#   scripts/slurm/submit.sh build   --session S [--session S2 ...] --out DATASET --shards 32 \
#       [--throttle 8] [--partition P] [--cpus-per-task C] [--time T] [--wait] [--only 3,7] \
#       [any other avd-build option]
#   scripts/slurm/submit.sh augment --dataset D --out AUG --count 10000 --shards 32 [...]
#   scripts/slurm/submit.sh pairs --dataset AUG --out PAIRS --shards 32 [--materialize ...]
#                                    (avd-augment pairs --shard, then avd-augment pairs merge)
#   scripts/slurm/submit.sh calibrate --dataset D --split train --out calib.json --shards 32
#                                    (avd-eval calibrate --shard, then avd-eval calibrate merge)
#   scripts/slurm/submit.sh eval --dataset D --split test --calibration C --report OUT \
#       --shards 32 [...]                       (avd-eval run --shard, then avd-eval merge)
#
# Prints the array's and the merge's job ids ("array 123" / "merge 124"; --parsable: "123 124").
# Shard K (1-based, K = SLURM_ARRAY_TASK_ID + 1) goes to OUT.shards/shard-K, its done-marker to
# OUT.shards/done/shard-K.sha256 (the sha256 of every file it wrote, its entries through its
# shard.json, which records theirs and whose merge checks them); a task whose marker holds
# is not run again, so a failed or pre-empted shard is resubmitted alone (--only K) with a new
# merge. The merge (scripts/slurm/merge.sh) checks every marker and refuses a partial set, naming
# the missing shards. OUT.shards/plan.txt pins the run (command, N, options): resubmitting with
# another plan into the same OUT is refused.
# --wait: block until the merge has ended; exit 0 only if it completed.
# The tools are found as AVD_BIN/avd-* (default: build/bin of this checkout); every path must be
# visible to the compute nodes (a shared file system).
set -euo pipefail
HERE=$(cd "$(dirname "$0")" && pwd)
ROOT=$(cd "$HERE/../.." && pwd)

usage() {
  sed -n '2,/^set -euo/p' "$0" | grep '^#' | sed 's/^# \{0,1\}//' >&2
  exit 2
}
die() { echo "slurm-submit: $*" >&2; exit "${2:-1}"; }

# shellcheck source=commands.sh
. "$HERE/commands.sh"
[ $# -ge 1 ] || usage
CMD=$1
shift
case "$CMD" in -h | --help) usage ;; esac
avd_command "$CMD" || die "unknown command '$CMD' ($AVD_COMMANDS)" 2

OUT="" SHARDS="" THROTTLE="" PARTITION="" CPUS=1 TIME="" WAIT=0 ONLY="" PARSABLE=0
TOOL_ARGS=()
while [ $# -gt 0 ]; do
  case "$1" in
    --out | --report) OUT=$2; shift 2 ;;
    --shards) SHARDS=$2; shift 2 ;;
    --throttle) THROTTLE=$2; shift 2 ;;
    --partition) PARTITION=$2; shift 2 ;;
    --cpus-per-task) CPUS=$2; shift 2 ;;
    --time) TIME=$2; shift 2 ;;
    --only) ONLY=$2; shift 2 ;;
    --wait) WAIT=1; shift ;;
    --parsable) PARSABLE=1; shift ;;
    --shard | --jobs) die "$1 is set per task by submit.sh (--shards N, --cpus-per-task C)" 2 ;;
    -h | --help) usage ;;
    # Paths the tools read: made absolute, so the tasks find them from any working folder.
    --session | --dataset | --config | --cache | --calibration | --event-model | --depth-model)
      TOOL_ARGS+=("$1" "$(realpath -m "$2")"); shift 2 ;;
    *) TOOL_ARGS+=("$1"); shift ;;
  esac
done
[ -n "$OUT" ] || die "--out (or --report) is required" 2
[[ "$SHARDS" =~ ^[1-9][0-9]*$ ]] || die "--shards N: a count >= 1 (got '${SHARDS}')" 2
[ -z "$THROTTLE" ] || [[ "$THROTTLE" =~ ^[1-9][0-9]*$ ]] || die "--throttle T: a count >= 1" 2
[[ "$CPUS" =~ ^[1-9][0-9]*$ ]] || die "--cpus-per-task C: a count >= 1" 2
command -v sbatch >/dev/null || die "no sbatch on PATH (a Slurm client: scripts/install-deps.sh --slurm)"
OUT=$(realpath -m "$OUT")
SHARD_DIR="$OUT.shards"
AVD_BIN=$(realpath -m "${AVD_BIN:-$ROOT/build/bin}")
[ -x "$AVD_BIN/$TOOL" ] || die "$AVD_BIN/$TOOL: not built (AVD_BIN names the folder)"

# The array's indices: all shards, or the ones asked for again (1-based K -> K-1).
if [ -n "$ONLY" ]; then
  INDICES=""
  IFS=',' read -r -a only_list <<<"$ONLY"
  for k in "${only_list[@]}"; do
    [[ "$k" =~ ^[1-9][0-9]*$ ]] && [ "$k" -le "$SHARDS" ] || die "--only: '$k' is not a shard of 1..$SHARDS" 2
    INDICES+="${INDICES:+,}$((k - 1))"
  done
else
  INDICES="0-$((SHARDS - 1))"
fi

# The plan: a resubmission must be the same run, or its markers would join unlike shards.
mkdir -p "$SHARD_DIR/done" "$SHARD_DIR/log"
PLAN=$(printf '%s\n' "$TOOL ${SUB[*]}" "shards $SHARDS" "${TOOL_ARGS[@]}")
if [ -f "$SHARD_DIR/plan.txt" ]; then
  [ "$(cat "$SHARD_DIR/plan.txt")" = "$PLAN" ] ||
    die "$SHARD_DIR holds shards of another run (plan.txt: $(tr '\n' ' ' <"$SHARD_DIR/plan.txt")); remove it or use another --out"
else
  printf '%s\n' "$PLAN" >"$SHARD_DIR/plan.txt.tmp" && mv "$SHARD_DIR/plan.txt.tmp" "$SHARD_DIR/plan.txt"
fi

# The tasks see AVD_BIN and AVD_SLURM_DIR through --export=ALL (exported here): an export list
# ("ALL,AVD_BIN=...") makes slurmd build the user's login environment first (`su - user -c env`,
# "_get_user_env" in slurmd.log), 0.5-1.4 s a task here.
export AVD_BIN AVD_SLURM_DIR=$HERE
SBATCH=(sbatch --parsable --export=ALL)
[ -z "$PARTITION" ] || SBATCH+=(--partition="$PARTITION")
[ -z "$TIME" ] || SBATCH+=(--time="$TIME")
ARRAY_SPEC="$INDICES${THROTTLE:+%$THROTTLE}"
array_id=$("${SBATCH[@]}" --job-name="avd-$CMD-shards" --array="$ARRAY_SPEC" \
  --cpus-per-task="$CPUS" --output="$SHARD_DIR/log/shard-%a.%A.out" \
  "$HERE/shard.sh" "$CMD" "$OUT" "$SHARDS" "$CPUS" "${TOOL_ARGS[@]}")
array_id=${array_id%%;*}
merge_id=$("${SBATCH[@]}" --job-name="avd-$CMD-merge" --cpus-per-task=1 \
  --dependency="afterok:$array_id" --kill-on-invalid-dep=yes \
  --output="$SHARD_DIR/log/merge.%j.out" "$HERE/merge.sh" "$CMD" "$OUT" "$SHARDS")
merge_id=${merge_id%%;*}
if [ "$PARSABLE" -eq 1 ]; then
  echo "$array_id $merge_id"
else
  echo "array $array_id ($ARRAY_SPEC) -> $SHARD_DIR"
  echo "merge $merge_id -> $OUT"
fi
[ "$WAIT" -eq 1 ] || exit 0

# Until the merge leaves the queue: its end state from scontrol (kept MinJobAge after it ends).
state=""
while :; do
  state=$(scontrol show job -o "$merge_id" 2>/dev/null | sed -n 's/.*JobState=\([A-Z_]*\).*/\1/p')
  case "$state" in
    PENDING | RUNNING | CONFIGURING | COMPLETING | SUSPENDED | REQUEUED | "") ;;
    *) break ;;
  esac
  [ -n "$state" ] || break
  sleep 0.2
done
if [ "$state" = COMPLETED ]; then
  [ "$PARSABLE" -eq 1 ] || echo "merge $merge_id completed -> $OUT"
  exit 0
fi
die "merge $merge_id ended ${state:-out of sight}: see $SHARD_DIR/log/ (a shard that failed or was cancelled: resubmit it with --only K)"
