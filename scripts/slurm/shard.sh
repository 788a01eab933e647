#!/usr/bin/env bash
# One task of a job array submitted by scripts/slurm/submit.sh: shard K = SLURM_ARRAY_TASK_ID + 1
# of N into OUT.shards/shard-K (the tool writes a temporary folder and renames it whole), then
# its done-marker OUT.shards/done/shard-K.sha256 (the hash of every file of the shard, written
# to a temporary name and renamed: a marker exists only for a finished shard). A task whose
# marker still matches its files is done already and exits 0 at once, so the array can be
# resubmitted whole or in part after a failure or a pre-emption.
#   shard.sh CMD OUT N CPUS [tool options...]  (CMD as submit.sh's; K: SLURM_ARRAY_TASK_ID + 1,
#   or SHARD_K)
set -euo pipefail
# Slurm runs a copy of the batch script: commands.sh is found beside submit.sh's (SLURM_SUBMIT_DIR
# is not it), passed as AVD_SLURM_DIR, or beside this file when run by hand.
# shellcheck source=commands.sh
. "${AVD_SLURM_DIR:-$(dirname "$0")}/commands.sh"
[ $# -ge 4 ] || { echo "usage: shard.sh CMD OUT N CPUS [options]" >&2; exit 2; }
CMD=$1 OUT=$2 N=$3 CPUS=$4
shift 4
avd_command "$CMD" || { echo "shard.sh: unknown command '$CMD' ($AVD_COMMANDS)" >&2; exit 2; }
K=${SHARD_K:-$((${SLURM_ARRAY_TASK_ID:?not in a job array: set SHARD_K} + 1))}
DIR="$OUT.shards"
NAME=$(printf 'shard-%04d' "$K")
MARKER="$DIR/done/$NAME.sha256"
TOOL=("${AVD_BIN:?}/$TOOL" "${SUB[@]}")
JOBS=()
[ "$TAKES_JOBS" -eq 0 ] || JOBS=(--jobs "$CPUS")

if [ -f "$MARKER" ] && (cd "$DIR" && sha256sum --quiet --strict -c "done/$NAME.sha256") >/dev/null 2>&1; then
  echo "shard $K/$N: done already ($MARKER)"
  exit 0
fi
rm -f "$MARKER"
echo "shard $K/$N on $(hostname -s): ${TOOL[*]} $* $OUT_FLAG $DIR/$NAME --shard $K/$N ${JOBS[*]}"
SECONDS=0
rc=0
"${TOOL[@]}" "$@" "$OUT_FLAG" "$DIR/$NAME" --shard "$K/$N" "${JOBS[@]}" || rc=$?
# avd-build's exit 3: some clips rejected (listed in the shard's dataset.json); the rest is a
# shard like any other, and the merge lists the rejects.
if [ "$rc" -ne 0 ] && ! { [ "$CMD" = build ] && [ "$rc" -eq 3 ]; }; then
  echo "shard $K/$N: ${TOOL[*]} failed (exit $rc)" >&2
  exit "$rc"
fi
# The hash of every file of the shard, but the entries of an avd-build or avd-augment shard: its
# shard.json records each entry's SHA-256 and the tool's merge checks every one as it reads it,
# so hashing them here too would read the shard's bulk twice more for nothing (40 clips:
# 1.2 GB, ~3 s a side on this machine).
(cd "$DIR" && find "$NAME" -type f ! -path "$NAME/entries/*" -print0 | sort -z | xargs -0 sha256sum) >"$MARKER.tmp"
[ -s "$MARKER.tmp" ] || { echo "shard $K/$N: $DIR/$NAME holds no file" >&2; exit 1; }
mv "$MARKER.tmp" "$MARKER"
echo "shard $K/$N: done in ${SECONDS} s"
