#!/usr/bin/env bash
# Accuracy and speed of the FBDepth pipeline (issue 5's acceptance numbers), end to end:
#   avd-synth (default realism: H.264, AAC, noise, blur, distractors) -> avd-build (40% train,
#   60% test) -> avd-eval calibrate (train) -> avd-eval run (test: 30/60/120/240 fps x
#   flow/centroid/center/bbox/none) -> the targets, each with PASS/FAIL; then the speed of
#   `avd-eval run` at 240 fps against only decoding the test clips (ffmpeg -f null), same run.
#
#   scripts/bench-accuracy.sh [OUT_DIR]        (default build/bench/accuracy)
#   CLIPS=160 SEED=23 scripts/bench-accuracy.sh  (the session; about 10 min on 2 cores)
#   scripts/bench-accuracy.sh --impacts [OUT_DIR]  the same with recorded impact sounds
#     (avd-synth --impacts, IMPACTS=data/impacts by default; OUT_DIR build/bench/accuracy-impacts)
#     and the onset per material for each half of the bank (files at even and odd places in
#     name order), median target 0.3 ms and p90 1.0 ms; the modal targets are printed as info
#   SYNTH_ARGS="--soft-contacts" scripts/bench-accuracy.sh build/bench/accuracy-soft
#     more avd-synth flags for the session (word-split)
#
# The report lands in OUT_DIR/report (report.md, report.json, events.csv, predictions.jsonl);
# scripts/plot-report.py OUT_DIR/report/report.json draws its figures.
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=${BUILD:-build}
MODE=modal
if [ "${1:-}" = "--impacts" ]; then
  MODE=impacts
  shift
fi
IMPACTS=${IMPACTS:-data/impacts}
if [ "$MODE" = impacts ]; then
  OUT=${1:-$BUILD/bench/accuracy-impacts}
  SYNTH_EXTRA=(--impacts "$IMPACTS")
else
  OUT=${1:-$BUILD/bench/accuracy}
  SYNTH_EXTRA=()
fi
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
  # shellcheck disable=SC2086  # SYNTH_ARGS is a list of flags
  "$BUILD/bin/avd-synth" --out "$SESSION" --clips "$CLIPS" --seed "$SEED" --force "${SYNTH_EXTRA[@]}" ${SYNTH_ARGS:-}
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
/usr/bin/python3 - "$OUT" "$DATASET" "$SESSION" "$BUILD/bin/avd-eval" "$MODE" <<'PYEOF'
import csv, json, os, subprocess, sys, time
import numpy
out, dataset, session, tool, mode = sys.argv[1:6]
rep = json.load(open(os.path.join(out, "report", "report.json")))
def group(fps, interp):
    for g in rep["groups"]:
        if g["method"] == "fbdepth" and g["fps"] == fps and g["interp"] == interp:
            return g
    raise SystemExit(f"no group {fps} fps {interp} in the report")
rows = []
def check(what, value, target, better="lower", unit="", info=False):
    ok = value is not None and (value <= target if better == "lower" else value >= target)
    verdict = "PASS" if ok else ("info" if info else "FAIL")
    rows.append((what, "n/a" if value is None else f"{value:.3f}{unit}", f"{'<=' if better == 'lower' else '>='} {target}{unit}",
                 verdict))
if mode == "impacts":
    # Recorded sounds: the onset per material for each half of the bank (events.csv, 240 fps
    # flow, matched events with a heard sound), against each event's sound_file in truth.json.
    truth = json.load(open(os.path.join(session, "truth.json")))
    files = sorted(f["file"] for f in truth["impacts"]["files"])
    half_of = {f: ("even" if i % 2 == 0 else "odd") for i, f in enumerate(files)}
    sound = {(c["id"], e["index"]): e.get("sound_file") for c in truth["clips"] for e in c["events"]}
    # The hearing bound (truth's band_audible_lag_ms, sessions synthesized since 2026-12-22): how
    # long after the 2 % truth each sound first stands as loud as its background in the
    # detector's band; no detector listening there hears it sooner.
    lag = {(c["id"], e["index"]): e.get("band_audible_lag_ms") for c in truth["clips"] for e in c["events"]}
    bounds, past = {}, {}
    errs = {}
    for r in csv.DictReader(open(os.path.join(out, "report", "events.csv"))):
        if (r["method"], r["fps"], r["interp"]) != ("fbdepth", "240", "flow") or r["audio_err_ms"] in ("", "nan"):
            continue
        f = sound.get((r["sequence"].split(".")[-1], int(r["event"])))
        if f is None:
            continue
        errs.setdefault((half_of[f], r["material"]), []).append(abs(float(r["audio_err_ms"])))
        b = lag.get((r["sequence"].split(".")[-1], int(r["event"])))
        if b is not None:
            bounds.setdefault((half_of[f], r["material"]), []).append(b)
            past.setdefault((half_of[f], r["material"]), []).append(abs(float(r["audio_err_ms"]) - b))
        errs.setdefault(("file", f), []).append(abs(float(r["audio_err_ms"])))
    def q(v, p):  # numpy's percentile, as avd::Percentile and the report
        return float(numpy.percentile(v, 100 * p))
    for (half, key), v in sorted(errs.items()):
        if half == "file":
            rows.append((f"onset |err| {key} (n={len(v)})", f"{q(v, 0.5):.3f} / {q(v, 0.9):.3f} ms", "median / p90", "info"))
            continue
        check(f"onset median |err| {half} half, {key} (n={len(v)})", q(v, 0.5), 0.3, unit=" ms")
        check(f"onset p90 |err| {half} half, {key} (n={len(v)})", q(v, 0.9), 1.0, unit=" ms")
        if (half, key) in bounds:
            b, x = bounds[(half, key)], past[(half, key)]
            rows.append((f"  hearing bound / |err - bound|, {half} half, {key}", f"{q(b, 0.5):.2f}/{q(b, 0.9):.2f} | {q(x, 0.5):.2f}/{q(x, 0.9):.2f} ms", "median/p90", "info"))
info = mode == "impacts"  # the modal targets, printed for the recorded sounds as information
for fps, target in ((240, 0.5), (60, 1.0), (30, 2.0)):
    check(f"contact time median |err| at {fps} fps (flow)", group(fps, "flow")["temporal"]["video_ms"]["median_abs_ms"], target, unit=" ms", info=info)
check("audio onset median |err| (240 fps run)", group(240, "flow")["temporal"]["audio_ms"]["median_abs_ms"], 0.1, unit=" ms", info=info)
g = group(240, "flow")
check("AbsRel all, 240 fps flow", 100 * g["depth"]["all"]["abs_rel"], 2.0, unit=" %", info=info)
check("AbsRel far, 240 fps flow", 100 * g["depth"]["far"]["abs_rel"], 1.5, unit=" %", info=info)
check("event recall, 240 fps flow", 100 * g["events"]["recall"], 95.0, "higher", " %", info=info)
check("event precision, 240 fps flow", 100 * g["events"]["precision"], 98.0, "higher", " %", info=info)
abl = {i: 100 * group(240, i)["depth"]["all"]["abs_rel"] for i in ("none", "center", "bbox", "flow")}
order = abl["none"] > abl["center"] > abl["bbox"] > abl["flow"]
rows.append(("ablation AbsRel none > center > bbox > flow", " > ".join(f"{abl[i]:.2f}" for i in ("none", "center", "bbox", "flow")),
             "paper's order", "PASS" if order else ("info" if info else "FAIL")))
# Bounces of one object (consecutive matched events of a sequence) at 2-10 m: how far apart
# their ranges come out, per fps (issue 14, deliverable 5: within 1 m at 30 fps).
per_seq = {}
for r in csv.DictReader(open(os.path.join(out, "report", "events.csv"))):
    if r["method"] == "fbdepth" and r["interp"] == "flow" and r["matched"] == "1" and r["range_pred_m"] not in ("", "nan"):
        per_seq.setdefault((r["fps"], r["sequence"]), {})[int(r["event"])] = r
for fps in ("30", "60", "240"):
    spread = []
    for (f, _), evs in per_seq.items():
        ks = sorted(evs)
        for a, b in zip(ks, ks[1:]) if f == fps else ():
            if 2 <= float(evs[a]["range_true_m"]) <= 10:
                spread.append(abs(float(evs[a]["range_pred_m"]) - float(evs[b]["range_pred_m"])))
    if spread:
        rows.append((f"bounce range spread at {fps} fps, 2-10 m ({sum(x <= 1 for x in spread)}/{len(spread)} pairs within 1 m)",
                     f"{numpy.percentile(spread, 50):.2f} / {numpy.percentile(spread, 90):.2f} m", "median / p90", "info"))
# The ZED stereo baseline by distance bin next to Table III's ZED SDK row (paper §VI-A): the
# stereo error grows with range (depth error ~ Z^2 / (f B)); printed as information.
PAPER_ZED = {"close": (0.083, 1.78, 0.108), "mid": (0.96, 6.05, 1.07), "far": (5.10, 12.7, 6.30)}
zed = next((z for z in rep["groups"] if z["method"] == "zed"), None)
for b in rep["bin_names"]:
    if zed is None or b not in zed["depth"] or b not in PAPER_ZED:
        continue
    d = zed["depth"][b]
    pe, pr, pm = PAPER_ZED[b]
    rows.append((f"ZED {b} (n={d['n']}): AbsErr / AbsRel / RMSE (Table III {pe} m / {pr} % / {pm} m)",
                 f"{d['abs_err_m']:.3f} / {100 * d['abs_rel']:.2f} / {d['rmse_m']:.3f}", "(info)", ""))
n_scored = g["events"]["scorable"]
bins = {b: g["depth"][b]["n"] for b in rep["bin_names"]}
mats = sorted(g["materials"])

# Speed: avd-eval run at 240 fps (flow) against decoding the same clips with ffmpeg, same run.
card = json.load(open(os.path.join(dataset, "dataset.json")))
test_ids = [s for s in card["sequences"] if s["split"] == "test"]
clips = [os.path.join(session, "clips", s["clip"] + ".mov") for s in test_ids]
# One clip at a time from the MOV itself (decode + pipeline), as `avd-eval clip` does it, each
# right after ffmpeg's decode of the same clip: this VM's speed drifts over minutes, and
# alternating the two keeps the drift out of their ratio (in turns, one after the other, the
# same seed gave 1.27x to 2.41x in earlier runs).
calib = os.path.join(out, "calib.json")
t_ff = t_clip = 0.0
for c in clips:
    t0 = time.monotonic()
    subprocess.run(["ffmpeg", "-v", "error", "-nostdin", "-i", c, "-f", "null", "-"], check=True)
    t1 = time.monotonic()
    subprocess.run([tool, "-q", "clip", c, "--calibration", calib, "--json"], check=True, stdout=subprocess.DEVNULL)
    t_ff += t1 - t0
    t_clip += time.monotonic() - t1
t0 = time.monotonic()
subprocess.run([tool, "-q", "run", "--dataset", dataset, "--split", "test", "--calibration", os.path.join(out, "calib.json"),
                "--fps", "240", "--interp", "flow", "--report", os.path.join(out, "speed")], check=True, stdout=subprocess.DEVNULL)
t_run = time.monotonic() - t0
check("speed: avd-eval run 240 fps / ffmpeg decode", t_run / t_ff, 2.0, unit="x", info=info)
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
