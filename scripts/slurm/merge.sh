#!/usr/bin/env bash
# The merge job of scripts/slurm/submit.sh: every shard's done-marker present and matching its
# files (a partial or tampered set is refused, the missing or changed shards named), then
# the tool's merge (`avd-build merge`, `avd-augment pairs merge`, `avd-eval merge`, ...) of the
# shards in order into OUT: the bytes of the unsharded run (a report: its numbers). Also by hand
# after resubmitting shards:
#   scripts/slurm/merge.sh CMD OUT N      (CMD as submit.sh's)
set -euo pipefail
# shellcheck source=commands.sh
. "${AVD_SLURM_DIR:-$(dirname "$0")}/commands.sh"
[ $# -eq 3 ] || { echo "usage: merge.sh CMD OUT N" >&2; exit 2; }
CMD=$1 OUT=$2 N=$3
avd_command "$CMD" || { echo "merge.sh: unknown command '$CMD' ($AVD_COMMANDS)" >&2; exit 2; }
DIR="$OUT.shards"
TOOL="${AVD_BIN:-$(cd "$(dirname "$0")/../.." && pwd)/build/bin}/$TOOL"
missing=() changed=() shards=()
for ((k = 1; k <= N; ++k)); do
  name=$(printf 'shard-%04d' "$k")
  shards+=("$DIR/$name")
  if [ ! -f "$DIR/done/$name.sha256" ]; then
    missing+=("$k")
  elif ! (cd "$DIR" && sha256sum --quiet --strict -c "done/$name.sha256") >/dev/null 2>&1; then
    changed+=("$k")
  fi
done
if [ ${#missing[@]} -gt 0 ] || [ ${#changed[@]} -gt 0 ]; then
  msg="merge of $N shards into $OUT refused:"
  [ ${#missing[@]} -eq 0 ] || msg+=" missing shard(s) ${missing[*]};"
  [ ${#changed[@]} -eq 0 ] || msg+=" shard(s) ${changed[*]} changed since their marker;"
  only=$(IFS=,; echo "${missing[*]}${missing[*]:+${changed[*]:+,}}${changed[*]}")
  echo "slurm-merge: $msg resubmit them with scripts/slurm/submit.sh $CMD ... --only $only" >&2
  exit 1
fi
echo "merge: $N shards -> $OUT"
rc=0
"$TOOL" "${MERGE_SUB[@]}" "${shards[@]}" "$OUT_FLAG" "$OUT" || rc=$?
if [ "$rc" -ne 0 ]; then
  # The tool names a damaged entry's shard; its marker (which hashes the shard's shard.json, not
  # the entries the tool checks) must go for the resubmitted task to run again.
  echo "slurm-merge: the merge failed (exit $rc); for a shard it names as damaged, remove" \
    "$DIR/done/shard-K.sha256 and resubmit it with --only K" >&2
  exit "$rc"
fi
