#!/usr/bin/env bash
# Learned models against the physics pipeline (issue 13; docs/models.md): a 200-clip synthetic
# session -> avd-build (80/10/10) -> avd-augment (600 sequences) -> pairs -> MAVNet and the
# depth regressor (with and without RGB-F) trained with --small on the CPU -> ONNX -> avd-eval
# run on the augmented test split and on the raw test split, each model's rows beside the
# pipeline's; then the loaders' speed against plain h5py reads. Stages whose output exists are
# reused (delete WORK or a stage's folder to redo it).
#   scripts/bench-models.sh [WORK]        (default build/bench/models; ~9 GB, ~1 h on 2 cores)
#   SESSION=path/to/session CACHE=path/to/avd.cache scripts/bench-models.sh   (reuse a session)
set -euo pipefail
cd "$(dirname "$0")/.."
W=${1:-build/bench/models}
B=${BUILD:-build}/bin
PY=/usr/bin/python3
export PYTHONPATH=$PWD/scripts
CLIPS=${CLIPS:-200}
SEED=${SEED:-41}
mkdir -p "$W"
ninja -C "${BUILD:-build}" -j2 avd-synth avd-build avd-augment avd-eval >/dev/null

SESSION=${SESSION:-$W/session}
if [ ! -f "$SESSION/session.json" ]; then
  echo "== avd-synth --clips $CLIPS --seed $SEED"
  "$B/avd-synth" --out "$SESSION" --clips "$CLIPS" --seed "$SEED" --force
fi
if [ ! -f "$W/avd/dataset.json" ]; then
  echo "== avd-build (80/10/10)"
  "$B/avd-build" --session "$SESSION" --out "$W/avd" ${CACHE:+--cache "$CACHE"}
fi
[ -f "$W/calib.json" ] || "$B/avd-eval" calibrate --dataset "$W/avd" --split train --out "$W/calib.json"
if [ ! -f "$W/aug/dataset.json" ]; then
  echo "== avd-augment --count 600"
  "$B/avd-augment" --dataset "$W/avd" --out "$W/aug" --count 600 --seed 13
fi
[ -f "$W/pairs/pairs.json" ] || "$B/avd-augment" pairs --dataset "$W/aug" --out "$W/pairs" --per-sequence 40
[ -f "$W/pairs-raw/pairs.json" ] || "$B/avd-augment" pairs --dataset "$W/avd" --out "$W/pairs-raw" --per-sequence 40

train() {  # name, command...
  local name=$1; shift
  if [ ! -f "$W/models/$name.onnx" ]; then
    echo "== $name"
    /usr/bin/time -f "%e s, %M KB" -o "$W/models/$name.time" "$@" | tee "$W/models/$name.log"
  fi
}
mkdir -p "$W/models"
train mavnet $PY scripts/train-mavnet.py --pairs "$W/pairs" --dataset "$W/aug" --out "$W/models/mavnet.onnx" --small
train depth $PY scripts/train-depth.py --dataset "$W/aug" --out "$W/models/depth.onnx" --small
train depth-no-rgbf $PY scripts/train-depth.py --dataset "$W/aug" --out "$W/models/depth-no-rgbf.onnx" --small --no-rgbf
$PY scripts/check-onnx.py "$W"/models/*.onnx

M=(--event-model "$W/models/mavnet.onnx" --depth-model "$W/models/depth.onnx"
   --depth-model "$W/models/depth-no-rgbf.onnx")
echo "== avd-eval run: augmented test split, 240 fps"
"$B/avd-eval" -q run --dataset "$W/aug" --split test --calibration "$W/calib.json" --fps 240 \
  --interp flow "${M[@]}" --report "$W/report-aug" >/dev/null
echo "== avd-eval run: raw test split, 30/60/120/240 fps"
"$B/avd-eval" -q run --dataset "$W/avd" --split test --calibration "$W/calib.json" --fps 30,60,120,240 \
  --interp flow,none "${M[@]}" --report "$W/report-raw" >/dev/null

echo "== loaders"
$PY scripts/bench-loaders.py --pairs "$W/pairs-raw" --dataset "$W/avd" --n 2000 --json "$W/loaders.json"

$PY - "$W" <<'PY'
import json, sys, os
w = sys.argv[1]
for rep in ("report-aug", "report-raw"):
    r = json.load(open(f"{w}/{rep}/report.json"))
    print(f"\n{rep}: {r['sequences']} sequences")
    print(f"{'method':58} {'fps':>4} {'interp':6} {'recall':>7} {'prec':>7} {'AbsRel%':>8} {'AbsErr m':>8} {'n':>4}")
    for g in r["groups"]:
        if g["method"] == "zed":
            continue
        e, d = g.get("events", {}), g["depth"]["all"]
        f = lambda v, s=100: f"{v * s:.1f}" if isinstance(v, (int, float)) else "-"
        print(f"{g['method']:58} {g['fps']:4.0f} {g['interp']:6} {f(e.get('recall')):>7} {f(e.get('precision')):>7} "
              f"{f(d.get('abs_rel'), 100):>8} {f(d.get('abs_err_m'), 1):>8} {d.get('n', 0):>4}")
    for m in r["timing"].get("models", []):
        print(f"  {m['method']}: {m['ms_per_run']:.2f} ms per run ({m['runs']} runs), "
              f"{m['ms_per_event']:.1f} ms per event ({m['events']} events)")
    print(f"  run time {r['timing']['seconds']:.1f} s")
for name in ("mavnet", "depth", "depth-no-rgbf"):
    c = json.load(open(f"{w}/models/{name}.card.json"))
    t = open(f"{w}/models/{name}.time").read().strip() if os.path.exists(f"{w}/models/{name}.time") else "?"
    print(f"{name}: best epoch {c['train']['best_epoch']} of {c['train']['epochs_run']}, trained in {t}; val "
          + ", ".join(f"{k} {v:.4g}" for k, v in c["val"].items() if isinstance(v, float)))
PY
