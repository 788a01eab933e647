#!/usr/bin/env bash
# A long recording into the dataset (issue 17): avd-build cuts each take of a synthetic recording
# into a sequence of its own (docs/dataset.md, "Long recordings"), then the drift is fitted and
# scored on those sequences. Two recordings from the same options: 60 s and DURATION s (default
# 600) at 640x360, 240 fps, 20 throws a minute at 4 anchors 8-20 m away, a 2000 px lens, PPM=30
# ppm drift. Measured:
#   1. avd-build on each (peak memory and wall, GNU time), and on the long recording's last takes
#      alone, as many as the short one has: the memory a take costs at the end of 10 minutes
#      against the memory at the end of one;
#   2. avd-eval calibrate --fit-drift on the long dataset's train takes: t_hw and the drift;
#   3. avd-eval run on its test takes with that calibration: depth with the drift term and
#      without it (report.md "Audio clock drift"; index.html's error-along-the-recording figure).
#   scripts/bench-takes.sh [OUT_DIR]   (default build/bench/takes; DURATION=600 SEED=21)
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=$(realpath -m "${1:-build/bench/takes}")
BIN=${AVD_BIN:-$PWD/build/bin}
DURATION=${DURATION:-600}
SEED=${SEED:-21}
PPM=${PPM:-30}
PY=/usr/bin/python3
[ -x "$BIN/avd-build" ] || { echo "bench-takes: build first (scripts/test.sh)" >&2; exit 1; }
command -v /usr/bin/time >/dev/null || { echo "bench-takes: needs GNU time (apt install time)" >&2; exit 1; }
mkdir -p "$OUT"
echo '{"camera": {"focal_px": 2000}}' > "$OUT/lens.json"
echo '{"split": {"train": 0.5, "val": 0, "test": 0.5}}' > "$OUT/build.json"
synth() {  # DIR SECONDS
  if [ ! -f "$1/truth.json" ]; then
    echo "== avd-synth: $2 s at 640x360, $PPM ppm -> $1"
    "$BIN/avd-synth" -q --out "$1" --force --clips 1 --duration-s "$2" --events-per-minute 20 \
      --size 640x360 --range-m 8:20 --audio-drift-ppm "$PPM" --seed "$SEED" --config "$OUT/lens.json"
  fi
}
build() {  # NAME SESSION: wall s and peak KB into $OUT/NAME.time
  rm -rf "$OUT/$1" "$OUT/$1.cache"
  echo "== avd-build $2 -> $OUT/$1"
  /usr/bin/time -f "%e %M" -o "$OUT/$1.time" "$BIN/avd-build" -q --session "$2" --out "$OUT/$1" \
    --config "$OUT/build.json"
}
SHORT="$OUT/s60"
LONG="$OUT/s$DURATION"
synth "$SHORT" 60
synth "$LONG" "$DURATION"
# The long recording's last takes, as many as the short one has (hard links: a session's files
# must lie inside its folder).
N=$($PY -c "import json;print(len(json.load(open('$SHORT/session.json'))['clips'][0]['takes']))")
rm -rf "$OUT/s-last"
cp -al "$LONG" "$OUT/s-last"
rm "$OUT/s-last/session.json"
$PY - "$LONG/session.json" "$OUT/s-last/session.json" "$N" <<'EOF'
import json, sys
m = json.load(open(sys.argv[1]))
m["clips"][0]["takes"] = m["clips"][0]["takes"][-int(sys.argv[3]):]
json.dump(m, open(sys.argv[2], "w"), indent=1)
EOF
build ds-short "$SHORT"
build ds-last "$OUT/s-last"
build ds-long "$LONG"
echo "== avd-eval calibrate --fit-drift (train takes)"
"$BIN/avd-eval" -q calibrate --dataset "$OUT/ds-long" --split train --fit-drift --out "$OUT/calib.json"
echo "== avd-eval run (test takes)"
rm -rf "$OUT/report"
"$BIN/avd-eval" -q run --dataset "$OUT/ds-long" --split test --calibration "$OUT/calib.json" \
  --report "$OUT/report" --no-strips > /dev/null
$PY - "$OUT" "$PPM" <<'EOF'
import json, sys
out, ppm = sys.argv[1], float(sys.argv[2])
def t(name):
    wall, kb = open(f"{out}/{name}.time").read().split()
    card = json.load(open(f"{out}/{name}/dataset.json"))
    return {"wall_s": float(wall), "peak_mb": round(int(kb) / 1024, 1),
            "sequences": sum(v["sequences"] for v in card["splits"].values())}
cal = json.load(open(f"{out}/calib.json"))
dev = next(iter(cal["drift"].values()))
rep = json.load(open(f"{out}/report/report.json"))
g = next(g for g in rep["groups"] if "drift" in g)
s = {"build": {k: t(k) for k in ("ds-short", "ds-last", "ds-long")},
     "calibration": {"t_hw_ms": cal["t_hw_s"] * 1e3, "drift_ppm": dev["drift_ppm"],
                     "stderr_ppm": dev["stderr_ppm"], "events": dev["events"],
                     "outliers": dev["outliers"], "truth_ppm": ppm},
     "test": {"events": g["drift"]["events"], "recall": g["events"]["recall"],
              "abs_err_m": g["drift"]["depth"]["abs_err_m"],
              "median_abs_err_m": g["drift"]["depth"]["median_abs_err_m"],
              "abs_err_no_drift_m": g["drift"]["depth_no_drift"]["abs_err_m"],
              "median_abs_err_no_drift_m": g["drift"]["depth_no_drift"]["median_abs_err_m"]}}
b = s["build"]
s["memory_ratio_last_takes"] = round(b["ds-last"]["peak_mb"] / b["ds-short"]["peak_mb"], 3)
json.dump(s, open(f"{out}/summary.json", "w"), indent=2)
print(json.dumps(s, indent=2))
EOF
