#!/usr/bin/env bash
# Long recordings and audio clock drift (issue 17): a DURATION-second synthetic recording
# (default 600 s at 240 fps, WIDTHxHEIGHT 1280x720, PPM=30 ppm drift, 20 throws a minute at 4
# anchors 10-24 m away, a 2000 px lens at 640 wide, scaled with the width), and a 10 s one
# from the same options for the memory comparison. Then:
#   1. avd-eval clip with the true t_hw but no drift term (what a short-clip calibration gives):
#      the range error grows with time (error-vs-time.csv/.png);
#   2. avd-eval calibrate --clip-events ... --known: 5 events at known ranges (truth ranges of
#      the first contacts found nearest 1, 3, 5, 7 and 9 tenths of the recording) -> t_hw, drift;
#   3. avd-eval clip --calibration: the median |range error| over the last minute;
#   4. avd-eval calibrate --self: the drift from the anchors' repeated throws alone;
#   5. peak memory (GNU time) of avd-eval clip on the long and the 10 s clip, and its wall time
#      against `ffmpeg -i CLIP -f null -` (the same file, the same script).
#   scripts/bench-drift.sh [OUT_DIR]   (default build/bench/drift; DURATION=600 SEED=17)
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=$(realpath -m "${1:-build/bench/drift}")
BIN=${AVD_BIN:-$PWD/build/bin}
DURATION=${DURATION:-600}
SEED=${SEED:-17}
PPM=${PPM:-30}
WIDTH=${WIDTH:-1280}
HEIGHT=${HEIGHT:-720}
PY=/usr/bin/python3
[ -x "$BIN/avd-eval" ] || { echo "bench-drift: build first (scripts/test.sh)" >&2; exit 1; }
command -v /usr/bin/time >/dev/null || { echo "bench-drift: needs GNU time (apt install time)" >&2; exit 1; }
mkdir -p "$OUT"
FOCAL=$($PY -c "print(2000 * $WIDTH / 640)")
echo "{\"camera\": {\"focal_px\": $FOCAL}}" > "$OUT/lens.json"
synth() {  # DIR SECONDS
  if [ ! -f "$1/truth.json" ]; then
    echo "== avd-synth: $2 s at ${WIDTH}x$HEIGHT, $PPM ppm -> $1"
    "$BIN/avd-synth" -q --out "$1" --force --clips 1 --duration-s "$2" --events-per-minute 20 \
      --size "${WIDTH}x$HEIGHT" --range-m 10:24 --audio-drift-ppm "$PPM" --seed "$SEED" \
      --config "$OUT/lens.json"
  fi
}
LONG="$OUT/long-$DURATION"
SHORT="$OUT/short-10"
synth "$LONG" "$DURATION"
synth "$SHORT" 10
clipinfo() { $PY -c "import json;c=json.load(open('$1/truth.json'))['clips'][0];print(c['temperature_c'], c['t_hw_s'])"; }
read -r TEMP THW < <(clipinfo "$LONG")
read -r TEMP_S THW_S < <(clipinfo "$SHORT")
MOV="$LONG/clips/clip_000.mov"
measure() {  # NAME CMD...: wall s and peak KB into $OUT/NAME.time
  /usr/bin/time -f "%e %M" -o "$OUT/$1.time" "${@:2}"
}
echo "== decode baseline: ffmpeg -i $MOV -f null -"
measure ffmpeg ffmpeg -loglevel error -nostdin -i "$MOV" -f null -
echo "== 1. avd-eval clip, true t_hw, no drift term"
measure uncorrected "$BIN/avd-eval" -q clip "$MOV" --temperature-c "$TEMP" --t-hw-s "$THW" \
  --json > "$OUT/uncorrected.json"
measure short "$BIN/avd-eval" -q clip "$SHORT/clips/clip_000.mov" --temperature-c "$TEMP_S" \
  --t-hw-s "$THW_S" --json > "$OUT/short.json"
scripts/drift/match.py "$LONG/truth.json" "$OUT/uncorrected.json" --csv "$OUT/uncorrected.csv" \
  --known-out "$OUT/known.json" --known 5 > "$OUT/uncorrected.summary.json"
echo "== 2. avd-eval calibrate --known (5 events)"
"$BIN/avd-eval" calibrate --clip-events "$OUT/uncorrected.json" --known "$OUT/known.json" \
  --out "$OUT/calib.json"
echo "== 3. avd-eval clip --calibration"
"$BIN/avd-eval" -q clip "$MOV" --temperature-c "$TEMP" --calibration "$OUT/calib.json" --json \
  > "$OUT/corrected.json"
scripts/drift/match.py "$LONG/truth.json" "$OUT/corrected.json" --csv "$OUT/corrected.csv" \
  > "$OUT/corrected.summary.json"
echo "== 4. avd-eval calibrate --self"
"$BIN/avd-eval" calibrate --clip-events "$OUT/uncorrected.json" --self --t-hw-s "$THW" \
  --out "$OUT/self.json"
$PY scripts/drift/report.py "$OUT" "$PPM" "$DURATION"
