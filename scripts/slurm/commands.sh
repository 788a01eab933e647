# Sourced by submit.sh, shard.sh and merge.sh: what each command of submit.sh runs.
#   avd_command CMD  sets TOOL (avd-build, ...), SUB (the tool's subcommand words, for a shard
#   and for its merge), OUT_FLAG (--out or --report) and TAKES_JOBS (1: the shard gets --jobs C);
#   returns 1 for an unknown command.
avd_command() {
  TAKES_JOBS=1 OUT_FLAG=--out SUB=() MERGE_SUB=(merge)
  case "$1" in
    build) TOOL=avd-build ;;
    augment) TOOL=avd-augment ;;
    # avd-augment pairs: a sequence's pairs cost no work worth threads (materialized arrays are
    # copied in one stream), so no --jobs.
    pairs) TOOL=avd-augment SUB=(pairs) MERGE_SUB=(pairs merge) TAKES_JOBS=0 ;;
    eval) TOOL=avd-eval SUB=(run) OUT_FLAG=--report ;;
    calibrate) TOOL=avd-eval SUB=(calibrate) MERGE_SUB=(calibrate merge) ;;
    *) return 1 ;;
  esac
}
AVD_COMMANDS="build, augment, pairs, eval, calibrate"
