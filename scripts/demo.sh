#!/usr/bin/env bash
# The main job on the embedded default: installs, builds, and shows the suite at work on a small
# synthetic session with exact truth: avd-synth -> avd-build -> avd-augment -> avd-eval calibrate
# (train) -> avd-eval run (test) -> report.md; then one clip measured on its own, the timing
# facts of the bundled real iPhone clip, and last the learned models (MAVNet and the depth
# regressor, docs/models.md) trained briefly on the augmented train split and scored beside the
# physics rows.
#   scripts/demo.sh [OUT_DIR]          (default: out/demo)
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=${BUILD:-build}
OUT=${1:-out/demo}
scripts/install-deps.sh
cmake -S . -B "$BUILD" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo >/dev/null
ninja -C "$BUILD" -j"${JOBS:-2}" avd-probe avd-synth avd-build avd-augment avd-eval
mkdir -p "$OUT"
echo "== avd-synth: a synthetic session with exact truth ($OUT/session)"
"$BUILD/bin/avd-synth" --out "$OUT/session" --clips 12 --seed 1 --force
/usr/bin/python3 - "$OUT/session/truth.json" <<'PY'
import json, sys
t = json.load(open(sys.argv[1]))
print(f"{'clip':9} {'material':8} {'object':15} {'range_m':>8} {'t_contact_s':>12} {'t_sound_s':>10} frames")
for c in t["clips"]:
    for e in c["events"]:
        print(f"{c['id']:9} {c['material']:8} {c['object']:15} {e['range_m']:8.2f} {e['t_contact_s']:12.6f} "
              f"{e['t_sound_s']:10.6f} {e['frame_e']}/{e['frame_s']}")
PY
echo
echo "== avd-build: the AVD dataset ($OUT/avd)"
echo '{"split": {"train": 0.5, "val": 0.17, "test": 0.33}}' > "$OUT/build.json.tmp" && mv "$OUT/build.json.tmp" "$OUT/build.json"
"$BUILD/bin/avd-build" --session "$OUT/session" --out "$OUT/avd" --config "$OUT/build.json"
/usr/bin/python3 - "$OUT/avd" <<'PY'
import h5py, sys
for split in ("train", "test"):
    with h5py.File(f"{sys.argv[1]}/{split}.h5", "r") as f:
        for sid, g in f["sequences"].items():
            print(f"{split:5} {sid:22} video {g['video'].shape} audio {g['audio'].shape[0]} samples "
                  f"range {g.attrs['range_m']:.3f} m (lidar) zed {g.attrs['zed_range_m']:.2f} m")
PY
echo
echo "== avd-augment: multi-collision sequences cut and pasted within each split ($OUT/avd-aug)"
"$BUILD/bin/avd-augment" --dataset "$OUT/avd" --out "$OUT/avd-aug" --count 12 --seed 1
/usr/bin/python3 - "$OUT/avd-aug" <<'PY'
import h5py, json, sys
for split in ("train", "test"):
    with h5py.File(f"{sys.argv[1]}/{split}.h5", "r") as f:
        ev = f["events"][:]
        for sid, g in list(f["sequences"].items())[:3]:
            mine = ev[ev["sequence"] == sid.encode()]
            delays = ", ".join(f"{(e['t_audio_s'] - e['t_video_s']) * 1e3:.2f} ms ({e['material'].decode()}, "
                               f"{e['range_m']:.1f} m)" for e in mine)
            print(f"{split:5} {sid:20} base {g.attrs['base_sequence']:22} + "
                  f"{len(json.loads(g.attrs['paste_sources']))} pasted: {delays}")
PY
echo
echo "== avd-eval calibrate: the device offset t_hw on the train split"
"$BUILD/bin/avd-eval" calibrate --dataset "$OUT/avd" --split train --out "$OUT/calib.json"
echo
echo "== avd-eval run: the pipeline on the test split ($OUT/report)"
"$BUILD/bin/avd-eval" -q run --dataset "$OUT/avd" --split test --calibration "$OUT/calib.json" \
  --fps 60,240 --interp flow,center,bbox,none --report "$OUT/report" >/dev/null
cat "$OUT/report/report.md"
echo
echo "== avd-eval run: the same pipeline on the augmented test split, 2-4 collisions a sequence ($OUT/report-aug)"
"$BUILD/bin/avd-eval" -q run --dataset "$OUT/avd-aug" --split test --calibration "$OUT/calib.json" \
  --fps 240 --interp flow --report "$OUT/report-aug" >/dev/null
sed -n '/^## Events/,/^Missed/p' "$OUT/report-aug/report.md" | grep '^|'
sed -n '/^## Depth by distance/,/^## Ablation/p' "$OUT/report-aug/report.md" | grep '^|' | head -3
echo
echo "== avd-eval clip: one clip on its own (how far away was that bang?)"
"$BUILD/bin/avd-eval" clip "$OUT/session/clips/clip_000.mov" --calibration "$OUT/calib.json"
echo
echo "== avd-probe: one of its clips"
"$BUILD/bin/avd-probe" "$OUT/session/clips/clip_000.mov"
echo
echo "== avd-probe: a real iPhone clip"
"$BUILD/bin/avd-probe" tests/data/with-gps.mov
echo
echo "== learned models: MAVNet on the event pairs, the depth regressor on the events, a few epochs each"
echo "   on the augmented train split (--small, CPU), exported to ONNX ($OUT/models); docs/models.md"
"$BUILD/bin/avd-augment" -q pairs --dataset "$OUT/avd-aug" --out "$OUT/pairs" --per-sequence 40
export PYTHONPATH=$PWD/scripts
/usr/bin/python3 scripts/train-mavnet.py --pairs "$OUT/pairs" --dataset "$OUT/avd-aug" \
  --out "$OUT/models/mavnet.onnx" --small --epochs 15 --batch 16 --no-early-stop | tail -1
/usr/bin/python3 scripts/train-depth.py --dataset "$OUT/avd-aug" --out "$OUT/models/depth.onnx" \
  --small --epochs 40 --batch 8 --no-early-stop | tail -1
/usr/bin/python3 scripts/check-onnx.py "$OUT/models/mavnet.onnx" "$OUT/models/depth.onnx"
echo
echo "== avd-eval run --event-model --depth-model: the learned rows beside the physics pipeline's ($OUT/report-models)"
"$BUILD/bin/avd-eval" -q run --dataset "$OUT/avd-aug" --split test --calibration "$OUT/calib.json" \
  --fps 240 --interp flow --event-model "$OUT/models/mavnet.onnx" --depth-model "$OUT/models/depth.onnx" \
  --report "$OUT/report-models" >/dev/null
sed -n '/^## Depth by distance/,/^## Ablation/p' "$OUT/report-models/report.md" | grep '^|'
sed -n '/^## Events/,/^Missed/p' "$OUT/report-models/report.md" | grep '^|'
echo "(trained for seconds on a dozen clips: scripts/bench-models.sh trains on 200; README, \"Measured\")"
echo
echo "== the report page: tables, figures and a strip for every event (open it in a browser)"
echo "file://$(realpath "$OUT/report/index.html")"
