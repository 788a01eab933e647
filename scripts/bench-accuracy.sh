#!/usr/bin/env bash
# Accuracy and speed of the FBDepth pipeline (issue 5's acceptance numbers), end to end:
#   avd-synth (default realism: H.264, AAC, noise, blur, distractors) -> avd-build (40% train,
#   60% test) -> avd-eval calibrate (train) -> avd-eval run (test: 30/60/120/240 fps x
#   flow/centroid/center/bbox/none) -> the targets, each with PASS/FAIL; then the speed of
#   `avd-eval run` at 240 fps against only decoding the test clips (ffmpeg -f null), same run.
#
#   scripts/bench-accuracy.sh [OUT_DIR]        (default build/bench/accuracy)
#   CLIPS=160 SEED=23 scripts/bench-accuracy.sh  (the session; about 10 min on 2 cores)
#
# The report lands in OUT_DIR/report (report.md, report.json, events.csv, predictions.jsonl);
# scripts/plot-report.py OUT_DIR/report/report.json draws its figures.
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=${BUILD:-build}
OUT=${1:-$BUILD/bench/accuracy}
CLIPS=${CLIPS:-160}
SEED=${SEED:-23}
if [ ! -x "$BUILD/bin/avd-eval" ] || [ ! -x "$BUILD/bin/avd-synth" ] || [ ! -x "$BUILD/bin/avd-build" ]; then
  cmake -S . -B "$BUILD" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo >/dev/null
  ninja -C "$BUILD" -j2 avd-synth avd-build avd-eval >/dev/null
fi
mkdir -p "$OUT"
SESSION="$OUT/session-$CLIPS-$SEED"
DATASET="$OUT/avd-$CLIPS-$SEED"
if [ ! -f "$SESSION/session.json" ]; then
  echo "== avd-synth: $CLIPS clips, seed $SEED"
  "$BUILD/bin/avd-synth" --out "$SESSION" --clips "$CLIPS" --seed "$SEED" --force
fi
echo '{"split": {"train": 0.4, "val": 0, "test": 0.6}}' > "$OUT/build.json.tmp" && mv "$OUT/build.json.tmp" "$OUT/build.json"
if [ ! -f "$DATASET/dataset.json" ]; then
  echo "== avd-build"
  # Exit 3: some clips rejected (listed in dataset.json); the rest is a dataset.
  "$BUILD/bin/avd-build" --session "$SESSION" --out "$DATASET" --config "$OUT/build.json" || [ $? -eq 3 ]
fi
echo "== avd-eval calibrate (train)"
"$BUILD/bin/avd-eval" calibrate --dataset "$DATASET" --split train --out "$OUT/calib.json"
echo "== avd-eval run (test)"
"$BUILD/bin/avd-eval" -q run --dataset "$DATASET" --split test --calibration "$OUT/calib.json" \
  --fps 30,60,120,240 --interp flow,centroid,center,bbox,none --report "$OUT/report" >/dev/null
/usr/bin/python3 - "$OUT" "$DATASET" "$SESSION" "$BUILD/bin/avd-eval" <<'PYEOF'
import json, os, subprocess, sys, time
out, dataset, session, tool = sys.argv[1:5]
rep = json.load(open(os.path.join(out, "report", "report.json")))
def group(fps, interp):
    for g in rep["groups"]:
        if g["method"] == "fbdepth" and g["fps"] == fps and g["interp"] == interp:
            return g
    raise SystemExit(f"no group {fps} fps {interp} in the report")
rows = []
def check(what, value, target, better="lower", unit=""):
    ok = value is not None and (value <= target if better == "lower" else value >= target)
    rows.append((what, "n/a" if value is None else f"{value:.3f}{unit}", f"{'<=' if better == 'lower' else '>='} {target}{unit}",
                 "PASS" if ok else "FAIL"))
for fps, target in ((240, 0.5), (60, 1.0), (30, 2.0)):
    check(f"contact time median |err| at {fps} fps (flow)", group(fps, "flow")["temporal"]["video_ms"]["median_abs_ms"], target, unit=" ms")
check("audio onset median |err| (240 fps run)", group(240, "flow")["temporal"]["audio_ms"]["median_abs_ms"], 0.1, unit=" ms")
g = group(240, "flow")
check("AbsRel all, 240 fps flow", 100 * g["depth"]["all"]["abs_rel"], 2.0, unit=" %")
check("AbsRel far, 240 fps flow", 100 * g["depth"]["far"]["abs_rel"], 1.5, unit=" %")
check("event recall, 240 fps flow", 100 * g["events"]["recall"], 95.0, "higher", " %")
check("event precision, 240 fps flow", 100 * g["events"]["precision"], 98.0, "higher", " %")
abl = {i: 100 * group(240, i)["depth"]["all"]["abs_rel"] for i in ("none", "center", "bbox", "flow")}
order = abl["none"] > abl["center"] > abl["bbox"] > abl["flow"]
rows.append(("ablation AbsRel none > center > bbox > flow", " > ".join(f"{abl[i]:.2f}" for i in ("none", "center", "bbox", "flow")),
             "paper's order", "PASS" if order else "FAIL"))
n_scored = g["events"]["scorable"]
bins = {b: g["depth"][b]["n"] for b in rep["bin_names"]}
mats = sorted(g["materials"])

# Speed: avd-eval run at 240 fps (flow) against decoding the same clips with ffmpeg, same run.
card = json.load(open(os.path.join(dataset, "dataset.json")))
test_ids = [s for s in card["sequences"] if s["split"] == "test"]
clips = [os.path.join(session, "clips", s["clip"] + ".mov") for s in test_ids]
t0 = time.monotonic()
for c in clips:
    subprocess.run(["ffmpeg", "-v", "error", "-nostdin", "-i", c, "-f", "null", "-"], check=True)
t_ff = time.monotonic() - t0
t0 = time.monotonic()
subprocess.run([tool, "-q", "run", "--dataset", dataset, "--split", "test", "--calibration", os.path.join(out, "calib.json"),
                "--fps", "240", "--interp", "flow", "--report", os.path.join(out, "speed")], check=True, stdout=subprocess.DEVNULL)
t_run = time.monotonic() - t0
# And one clip at a time from the MOV itself (decode + pipeline), as `avd-eval clip` does it.
calib = os.path.join(out, "calib.json")
t0 = time.monotonic()
for c in clips:
    subprocess.run([tool, "-q", "clip", c, "--calibration", calib, "--json"], check=True, stdout=subprocess.DEVNULL)
t_clip = time.monotonic() - t0
check("speed: avd-eval run 240 fps / ffmpeg decode", t_run / t_ff, 2.0, unit="x")
rows.append(("speed: avd-eval clip (decode + pipeline) / ffmpeg decode", f"{t_clip / t_ff:.2f}x", "(info)", ""))

print()
print(f"test split: {len(test_ids)} sequences, {n_scored} scored events (audible and visible); per bin {bins}; materials {', '.join(mats)}")
print(f"ffmpeg decode {t_ff:.1f} s, avd-eval run {t_run:.1f} s, avd-eval clip x{len(clips)} {t_clip:.1f} s")
w = max(len(r[0]) for r in rows)
print(f"{'measure':{w}}  {'value':>16}  {'target':>10}  result")
for r in rows:
    print(f"{r[0]:{w}}  {r[1]:>16}  {r[2]:>10}  {r[3]}")
print(f"\nfull report: {os.path.join(out, 'report', 'report.md')}")
sys.exit(0 if all(r[3] != "FAIL" for r in rows) else 1)
PYEOF
