#!/usr/bin/env bash
# The numbers of avd-augment (docs/augment.md, README) on a synthetic dataset with exact truth:
#   1. pasted events keep their light-to-sound delay (truth, the onset detector, cross-correlation)
#      and their masks (IoU), whole-sample and sub-sample (--rerange) placements;
#   2. avd-eval run on an augmented test split against the same pipeline on the source test split;
#   3. speed and size: --count COUNT --store delta (sequences/s, peak RSS against --count 1000),
#      bytes against the same sequences whole, --store full against an h5py copy, reading a delta
#      against reading a full sequence, pairs per second;
#   4. a sample of positives and hard negatives checked against truth and the onset detector;
#      determinism (the same seed twice, the same bytes);
#   5. real recordings: the session built again without its truth (the pipeline's masks and
#      events, docs/dataset.md), its labels against the truth build's, augmented and scored.
#   scripts/bench-augment.sh [OUT]   (CLIPS=200 SEED=41 COUNT=10000; OUT default build/bench/augment)
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=${BUILD:-build}
OUT=${1:-$BUILD/bench/augment}
CLIPS=${CLIPS:-200}
SEED=${SEED:-41}
COUNT=${COUNT:-10000}
B="$BUILD/bin"
cmake -S . -B "$BUILD" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo >/dev/null
ninja -C "$BUILD" -j2 avd-synth avd-build avd-augment avd-eval avd-bench-augment >/dev/null
mkdir -p "$OUT"
SESSION="$OUT/session-$CLIPS-$SEED"
DATASET="$OUT/avd-$CLIPS-$SEED"
if [ ! -f "$SESSION/session.json" ]; then
  echo "== avd-synth: $CLIPS clips, seed $SEED"
  "$B/avd-synth" -q --out "$SESSION" --clips "$CLIPS" --seed "$SEED" --force
fi
# Half train (calibration), half test (the augmented test split is scored).
echo '{"split": {"train": 0.5, "val": 0, "test": 0.5}}' > "$OUT/build.json.tmp" && mv "$OUT/build.json.tmp" "$OUT/build.json"
if [ ! -f "$DATASET/dataset.json" ]; then
  echo "== avd-build"
  "$B/avd-build" -q --session "$SESSION" --out "$DATASET" --config "$OUT/build.json" || [ $? -eq 3 ]
fi
timed() {  # timed NAME CMD...: wall seconds and peak RSS (KiB) into $OUT/NAME.time
  /usr/bin/time -f "%e %M" -o "$OUT/$1.time" "${@:2}"
}
# A run of the script again reuses the long steps it finished (FRESH=1 redoes them).
done_() { [ -z "${FRESH:-}" ] && [ -s "$OUT/$1.time" ] && [ -s "$OUT/$1.json" ]; }
echo "== avd-augment --count $COUNT --store delta"
done_ delta || timed delta "$B/avd-augment" -q --dataset "$DATASET" --out "$OUT/aug-$COUNT" --count "$COUNT" --seed 1 --json > "$OUT/delta.json"
echo "== avd-augment --count 1000 --store delta (peak RSS against N)"
done_ delta1000 || timed delta1000 "$B/avd-augment" -q --dataset "$DATASET" --out "$OUT/aug-1000" --count 1000 --seed 1 --json > "$OUT/delta1000.json"
echo "== avd-augment --count 200, delta and full (and delta again: determinism)"
"$B/avd-augment" -q --dataset "$DATASET" --out "$OUT/aug-200" --count 200 --seed 1 --json > "$OUT/delta200.json"
sha256sum "$OUT"/aug-200/*.h5 > "$OUT/aug-200.sha"
"$B/avd-augment" -q --dataset "$DATASET" --out "$OUT/aug-200" --count 200 --seed 1 --json > /dev/null
sha256sum "$OUT"/aug-200/*.h5 | diff -q - "$OUT/aug-200.sha" >/dev/null && echo same > "$OUT/determinism" || echo differ > "$OUT/determinism"
timed full "$B/avd-augment" -q --dataset "$DATASET" --out "$OUT/aug-200-full" --count 200 --seed 1 --store full --json > "$OUT/full.json"
echo "== h5py: the same 200 base sequences copied unchanged (read, written deflated like avd-build)"
timed h5copy /usr/bin/python3 - "$OUT/aug-200-full" "$DATASET" "$OUT/h5copy.h5" <<'PY'
import h5py, sys
aug, src, dst = sys.argv[1:4]
with h5py.File(dst, "w") as out:
    for split in ("train", "val", "test"):
        with h5py.File(f"{aug}/{split}.h5", "r") as a, h5py.File(f"{src}/{split}.h5", "r") as s:
            for sid, g in a["sequences"].items():
                b = s["sequences"][g.attrs["base_sequence"]]
                o = out.create_group(f"{split}/{sid}")
                for name in ("video", "video_pts", "audio", "masks"):
                    d = b[name]
                    o.create_dataset(name, data=d[...], chunks=d.chunks, compression="gzip" if d.chunks else None,
                                     compression_opts=1 if d.chunks else None)
PY
rm -f "$OUT/h5copy.h5"
echo "== avd-augment --count 200 --rerange (sub-sample placements)"
"$B/avd-augment" -q --dataset "$DATASET" --out "$OUT/aug-200-rerange" --count 200 --seed 2 --rerange
echo "== checks: delays, masks"
"$B/avd-bench-augment" check "$DATASET" "$OUT/aug-200" > "$OUT/check.json"
"$B/avd-bench-augment" check "$DATASET" "$OUT/aug-200-rerange" > "$OUT/check-rerange.json"
echo "== reading 50 sequences: delta against full"
"$B/avd-bench-augment" read "$OUT/aug-200" "$OUT/aug-200-full" --n 50 > "$OUT/read.json"
echo "== avd-augment pairs over the $COUNT sequences"
timed pairs "$B/avd-augment" -q pairs --dataset "$OUT/aug-$COUNT" --out "$OUT/pairs-$COUNT" --json > "$OUT/pairs.json"
"$B/avd-bench-augment" pairs "$OUT/pairs-$COUNT" "$OUT/aug-$COUNT" --n 1000 > "$OUT/pairs-check.json"
echo "== avd-eval: the augmented test split and the source test split (240 fps, flow)"
"$B/avd-eval" -q calibrate --dataset "$DATASET" --split train --out "$OUT/calib.json"
"$B/avd-eval" -q run --dataset "$OUT/aug-200" --split test --calibration "$OUT/calib.json" --fps 240 --interp flow --report "$OUT/report-aug" >/dev/null
"$B/avd-eval" -q run --dataset "$DATASET" --split test --calibration "$OUT/calib.json" --fps 240 --interp flow --report "$OUT/report-src" >/dev/null
echo "== the same through the base's air (--base-air): one speed of sound per sequence"
"$B/avd-augment" -q --dataset "$DATASET" --out "$OUT/aug-200-air" --count 200 --seed 1 --base-air
"$B/avd-eval" -q run --dataset "$OUT/aug-200-air" --split test --calibration "$OUT/calib.json" --fps 240 --interp flow --report "$OUT/report-aug-air" >/dev/null
echo "== real recordings: the same session without its truth, built with the pipeline's masks"
REAL="$OUT/session-real"
if [ ! -f "$REAL/session.json" ]; then
  rm -rf "$REAL.tmp" && mkdir -p "$REAL.tmp"
  cp -r "$SESSION/clips" "$SESSION/lidar" "$SESSION/zed" "$REAL.tmp/"
  /usr/bin/python3 -c 'import json, sys; m = json.load(open(sys.argv[1])); m.pop("truth", None); json.dump(m, open(sys.argv[2], "w"))' \
    "$SESSION/session.json" "$REAL.tmp/session.json"
  rm -rf "$REAL" && mv "$REAL.tmp" "$REAL"
fi
done_ realbuild || timed realbuild "$B/avd-build" -q --session "$REAL" --out "$OUT/avd-real" --config "$OUT/build.json" --no-cache --json > "$OUT/realbuild.json"
# ... against the same clips built with their truth, timed the same way (then deleted).
if ! done_ truthbuild; then
  timed truthbuild "$B/avd-build" -q --session "$SESSION" --out "$OUT/avd-truth-timed" --config "$OUT/build.json" --no-cache --json > "$OUT/truthbuild.json"
  rm -rf "$OUT/avd-truth-timed" "$OUT/avd-truth-timed.cache"
fi
"$B/avd-augment" -q --dataset "$OUT/avd-real" --out "$OUT/aug-real" --count 200 --seed 1 --json > "$OUT/aug-real.json"
"$B/avd-eval" -q calibrate --dataset "$OUT/avd-real" --split train --out "$OUT/calib-real.json"
"$B/avd-eval" -q run --dataset "$OUT/aug-real" --split test --calibration "$OUT/calib-real.json" --fps 240 --interp flow --report "$OUT/report-aug-real" >/dev/null
/usr/bin/python3 - "$OUT" "$COUNT" "$DATASET" <<'PY'
import json, os, sys
out, count, dataset = sys.argv[1], int(sys.argv[2]), sys.argv[3]
J = lambda n: json.load(open(os.path.join(out, n)))
T = lambda n: [float(x) for x in open(os.path.join(out, n + ".time")).read().split()]
rows = []
def row(what, value, target, ok):
    rows.append((what, value, target, "PASS" if ok else "FAIL"))
ck, cr = J("check.json"), J("check-rerange.json")
w, s = ck["whole_sample"], cr["sub_sample"]
row("delay by truth, whole-sample (max |err|, samples)", f"{w['truth_delay_err_samples']['max_abs']:.2e}", "<= 1", w["truth_delay_err_samples"]["max_abs"] <= 1)
row("delay by cross-correlation, whole-sample (max |err|)", f"{w['xcorr_err_samples']['max_abs']:.3f} (n {w['xcorr_err_samples']['n']})", "<= 1", w["xcorr_err_samples"]["max_abs"] <= 1)
row("delay by cross-correlation, sub-sample (max |err|)", f"{s['xcorr_err_samples']['max_abs']:.3f} (n {s['xcorr_err_samples']['n']})", "<= 2", s["xcorr_err_samples"]["max_abs"] <= 2)
# The onset detector on the mix against it on the mix the bench rebuilds from the source's sound
# moved by truth (the documented cut and fractional delay; the same noise on both sides).
for name, part, lim in (("whole", w, 1), ("sub", s, 2)):
    o = part["onset_detector_vs_expected_mix_err_samples"]
    row(f"delay by the onset detector vs the expected mix, {name}-sample (max |err|)", f"{o.get('max_abs', float('nan')):.1f} (n {o['n']})", f"<= {lim}", o["n"] > 0 and o["max_abs"] <= lim)
# Context: the detector on the mix against it on the source (different noise under the sound).
for name, part in (("whole", w), ("sub", s)):
    o = part["onset_detector_err_samples"]
    row(f"onset detector, mix vs source, {name}-sample (median / p90 / max)", f"{o['median_abs']:.1f} / {o['p90_abs']:.1f} / {o['max_abs']:.1f} (n {o['n']}, {part['onset_detector_outside_window']} picked outside ±4 ms)", "(context)", True)
row("mask IoU, no scale (min)", f"{ck['mask_iou_unscaled'].get('min', 1):.3f} (n {ck['mask_iou_unscaled']['n']})", ">= 0.99", ck["mask_iou_unscaled"].get("min", 1) >= 0.99)
row("mask IoU, rerange scale (min)", f"{cr['mask_iou_scaled'].get('min', 1):.3f} (n {cr['mask_iou_scaled']['n']})", ">= 0.95", cr["mask_iou_scaled"].get("min", 1) >= 0.95)
def fb(rep):
    r = json.load(open(os.path.join(out, rep, "report.json")))
    for g in r["groups"]:
        if g["method"] == "fbdepth" and g["fps"] == 240 and g["interp"] == "flow":
            return g
ga, gs = fb("report-aug"), fb("report-src")
rec, prec = ga["events"]["recall"] * 100, ga["events"]["precision"] * 100
row("augmented test split: recall at 240 fps (%)", f"{rec:.1f}", ">= 93", rec >= 93)
row("augmented test split: precision at 240 fps (%)", f"{prec:.1f}", ">= 97", prec >= 97)
ra, rs = ga["depth"]["all"]["abs_rel"] * 100, gs["depth"]["all"]["abs_rel"] * 100
row("AbsRel, augmented vs source test split (all events; %)", f"{ra:.2f} vs {rs:.2f}", "(context)", True)
# The acceptance's comparison: the same events, scored in the augmented sequences and in the
# source sequences they came from (an event pasted twice counts twice on both sides). Each
# augmented event is its source's event of the same range and material (base: label 1; paste
# k: label k + 2 in paste_draws).
import csv, h5py
def scored(rep):
    with open(os.path.join(out, rep, "events.csv")) as f:
        return {(r["sequence"], int(r["event"])): r for r in csv.DictReader(f)
                if r["method"] == "fbdepth" and r["fps"] in ("240", "240.0") and r["interp"] == "flow"
                and r["event"] != "" and r["matched"] == "1" and r["audible"] == "1" and r["visible"] == "1"}
src_events = {}
with h5py.File(os.path.join(dataset, "test.h5"), "r") as f:
    for e in f["events"][...]:
        src_events.setdefault(e["sequence"].decode(), []).append(e)
def same_events(aug, rep):
    """AbsRel (%) of the same events scored in `aug`'s test split (report `rep`) and in their
    sources, over all of them and over those both sides gave the right sound (within 5 ms)."""
    sa, ss = scored(rep), scored("report-src")
    rel_a, rel_s, wrong_a, wrong_s, both_a, both_s = [], [], 0, 0, [], []
    with h5py.File(os.path.join(out, aug, "test.h5"), "r") as f:
        for e in f["events"][...]:
            sid = e["sequence"].decode()
            d = json.loads(f["sequences"][sid].attrs["paste_draws"])
            label = int(e["mask_label"])
            src = d["base"] if label == 1 else d["pastes"][label - 2]["source"]
            m = [x for x in src_events.get(src, []) if abs(x["range_m"] - e["range_m"]) < 1e-6 and x["material"] == e["material"]]
            if len(m) != 1:
                continue
            ka, ks = (sid, int(e["event"])), (src, int(m[0]["event"]))
            if ka in sa and ks in ss:
                rel_a.append(float(sa[ka]["rel_err"]))
                rel_s.append(float(ss[ks]["rel_err"]))
                wa, ws = abs(float(sa[ka]["audio_err_ms"])) > 5, abs(float(ss[ks]["audio_err_ms"])) > 5
                wrong_a += wa
                wrong_s += ws
                if not wa and not ws:
                    both_a.append(rel_a[-1])
                    both_s.append(rel_s[-1])
    mean = lambda v: 100 * sum(v) / max(1, len(v))
    return mean(rel_a), mean(rel_s), len(rel_a), wrong_a, wrong_s, mean(both_a), mean(both_s), len(both_a)
# "Stays within 0.5 points": augmented not worse than the sources by more than 0.5. Better is
# possible: a source's own distractor knocks are in its audio but not in its pasted sound.
# By default a pasted sound keeps its source's delay (heard through the source's air) while the
# pipeline times the sequence with the base's temperature: context. --base-air gives a sequence
# one air: the check.
ga_air = fb("report-aug-air")
row("--base-air: recall / precision at 240 fps (%)", f"{100 * ga_air['events']['recall']:.1f} / {100 * ga_air['events']['precision']:.1f}", ">= 93 / 97", ga_air["events"]["recall"] >= 0.93 and ga_air["events"]["precision"] >= 0.97)
for aug, rep, what, check in (("aug-200", "report-aug", " (source's air)", False), ("aug-200-air", "report-aug-air", ", --base-air", True)):
    ma, ms, n, wrong_a, wrong_s, ba, bs, nb = same_events(aug, rep)
    row(f"AbsRel, the same events: augmented vs in their sources{what} (%)",
        f"{ma:.2f} vs {ms:.2f} (n {n}; a wrong sound, > 5 ms: {wrong_a} vs {wrong_s})", "not > +0.5" if check else "(context)", ma - ms <= 0.5 or not check)
    # ... and where both sides gave it the right sound: the timing of the pasted events alone.
    row(f"AbsRel, the same events, right sound on both sides{what} (%)", f"{ba:.2f} vs {bs:.2f} (n {nb})", "within 0.5" if check else "(context)", abs(ba - bs) <= 0.5 or not check)
d, tdelta = J("delta.json"), T("delta")
n = sum(d["sequences"].values())
row(f"--count {count} --store delta: sequences/s", f"{n / tdelta[0]:.1f} ({tdelta[0]:.0f} s)", "finishes", n == count)
full = J("full.json")
per_full = full["bytes"] / sum(full["sequences"].values())
share = d["bytes"] / (per_full * n) * 100
row("delta bytes vs the same sequences whole (%)", f"{share:.2f} ({d['bytes']/1e9:.2f} GB vs {per_full*n/1e9:.1f} GB)", "<= 5", share <= 5)
tf, th = T("full"), T("h5copy")
row("--store full --count 200 vs h5py copy (x)", f"{tf[0]/th[0]:.2f} ({tf[0]:.0f} s vs {th[0]:.0f} s)", "<= 2", tf[0] / th[0] <= 2)
rd = J("read.json")
row("reading a delta vs a full sequence (x)", f"{rd['ratio']:.2f} ({rd['sequences']} sequences)", "<= 1.5", rd["ratio"] <= 1.5)
p, tp = J("pairs.json"), T("pairs")
row("pairs: index pairs and seconds", f"{p['pairs']} in {tp[0]:.1f} s", "400K <= 60 s", tp[0] <= 60 * p["pairs"] / 400000)
t1000 = T("delta1000")
row(f"peak RSS: --count 1000 vs --count {count} (MiB)", f"{t1000[1]/1024:.0f} vs {tdelta[1]/1024:.0f}", "independent of N", tdelta[1] <= 1.25 * t1000[1])
pc = J("pairs-check.json")
for kind in ("positive", "hard"):
    k = pc[kind]
    row(f"pairs sample, {kind}: truth / detector agree", f"{k['truth_agrees']} / {k['detector_agrees']} of {k['sampled']}", "truth: all", k["truth_agrees"] == k["sampled"])
det = open(os.path.join(out, "determinism")).read().strip()
row("same seed twice: the same bytes", det, "same", det == "same")
# Real recordings (the truth withheld): the pipeline's labels against the truth build's.
import numpy as np
iou, covered, shown, dv, da, labelled, nev = [], 0, 0, [], [], 0, 0
for split in ("train", "val", "test"):
    with h5py.File(os.path.join(out, "avd-real", split + ".h5"), "r") as fr, h5py.File(os.path.join(dataset, split + ".h5"), "r") as ft:
        er, et = fr["events"][...], ft["events"][...]
        nev += len(er)
        for sid, gt in ft["sequences"].items():
            gl = fr["sequences"][sid]
            labelled += "masks" in gl
            mt = gt["masks"][...] > 0
            ml = gl["masks"][...] > 0 if "masks" in gl else np.zeros_like(mt)
            ht, hl = mt.any((1, 2)), ml.any((1, 2))
            shown += int(ht.sum())
            covered += int((ht & hl).sum())
            for i in np.nonzero(ht & hl)[0]:
                iou.append((mt[i] & ml[i]).sum() / (mt[i] | ml[i]).sum())
            t = et[et["sequence"] == sid.encode()]
            for e in er[er["sequence"] == sid.encode()]:
                k = int(np.argmin(np.abs(t["t_video_s"] - e["t_video_s"])))
                dv.append(abs(e["t_video_s"] - t["t_video_s"][k]) * 1e3)
                da.append(abs(e["t_audio_s"] - t["t_audio_s"][k]) * 1e3)
iou, dv, da = np.array(iou), np.array(dv), np.array(da)
rb, trb, ttb = J("realbuild.json"), T("realbuild"), T("truthbuild")
row("real recordings: sequences labelled by the pipeline; events", f"{labelled} of {rb['sequences']}; {nev}", "(context)", True)
row("  their masks vs truth: IoU median / p10; frames covered", f"{np.median(iou):.3f} / {np.percentile(iou, 10):.3f}; {100 * covered / shown:.0f} %", "(context)", True)
row("  their times vs truth: |video|, |audio| median / p90 (ms)", f"{np.median(dv):.3f} / {np.percentile(dv, 90):.3f}, {np.median(da):.3f} / {np.percentile(da, 90):.3f}", "(context)", True)
row("  wrong sounds (> 5 ms) among them", f"{int((da > 5).sum())}", "(context)", True)
row("  build without vs with truth: s, peak RSS MiB", f"{trb[0]:.0f} vs {ttb[0]:.0f} s, {trb[1] / 1024:.0f} vs {ttb[1] / 1024:.0f}", "(context)", True)
gr = fb("report-aug-real")
row("  augmented test split vs its labels: recall / precision (%), AbsRel (%)", f"{100 * gr['events']['recall']:.1f} / {100 * gr['events']['precision']:.1f}, {100 * gr['depth']['all']['abs_rel']:.2f}", "(context)", True)
wd = max(len(r[0]) for r in rows)
for r in rows:
    print(f"{r[0]:<{wd}}  {r[1]:>40}  {r[2]:>16}  {r[3]}")
PY
