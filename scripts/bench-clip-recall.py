#!/usr/bin/python3
"""How much of a synthetic session `avd-eval clip` finds on whole clips (no crops, no focal length).

  /usr/bin/python3 scripts/bench-clip-recall.py SESSION CALIB [--clips N] [--tool PATH]

SESSION is an avd-synth output (truth.json, clips/), CALIB a calib.json (avd-eval calibrate on
the same session's dataset). For every audible event of the first N clips: is there a reported
event within 10 ms of its contact; for every reported event: is there a contact that near. Prints
the found share (overall and by the object's width at the clip's size), the reported events with
no contact near, the found events' contact-time and range errors, and the seconds per clip.
"""
import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np

NEAR_S = 0.01


def width_bin(px):
    return "< 40 px" if px < 40 else "40-60 px" if px < 60 else ">= 60 px"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("session")
    ap.add_argument("calib")
    ap.add_argument("--clips", type=int, default=0, help="first N clips (default: all)")
    ap.add_argument("--tool", default=os.path.join(os.path.dirname(__file__), "..", "build", "bin", "avd-eval"))
    a = ap.parse_args()
    truth_path = os.path.join(a.session, "truth.json")
    if not os.path.isfile(truth_path):
        sys.exit(f"bench-clip-recall: {truth_path}: no such file (SESSION is an avd-synth output)")
    truth = json.load(open(truth_path))
    clips = truth["clips"][: a.clips] if a.clips > 0 else truth["clips"]
    audible = found = unmatched = 0
    by_width = {}
    t_err_ms, rel_err = [], []
    seconds = 0.0
    for i, c in enumerate(clips):
        t0 = time.monotonic()
        out = subprocess.run([a.tool, "-q", "clip", os.path.join(a.session, c["file"]), "--calibration", a.calib, "--json"],
                             capture_output=True, text=True)
        seconds += time.monotonic() - t0
        if out.returncode != 0:
            sys.exit(f"bench-clip-recall: {c['file']}: avd-eval clip failed: {out.stderr.strip()}")
        events = json.loads(out.stdout)["events"]
        unmatched += sum(1 for x in events if not any(abs(x["t_video_s"] - e["t_contact_s"]) < NEAR_S for e in c["events"]))
        for e in c["events"]:
            if not e["audible"]:
                continue
            audible += 1
            near = [x for x in events if abs(x["t_video_s"] - e["t_contact_s"]) < NEAR_S]
            w = by_width.setdefault(width_bin(e["bbox_e"][2]), [0, 0])
            w[1] += 1
            if near:
                found += 1
                w[0] += 1
                x = min(near, key=lambda x: abs(x["t_video_s"] - e["t_contact_s"]))
                t_err_ms.append(abs(x["t_video_s"] - e["t_contact_s"]) * 1e3)
                rel_err.append(abs(x["range_m"] - e["range_m"]) / e["range_m"])
        if sys.stderr.isatty():
            print(f"\r{i + 1}/{len(clips)} clips", end="", file=sys.stderr, flush=True)
    if sys.stderr.isatty():
        print(file=sys.stderr)
    if audible == 0:
        sys.exit("bench-clip-recall: no audible events in those clips")
    print(f"{len(clips)} clips: {found} of {audible} audible events found ({100 * found / audible:.1f} %), "
          f"{unmatched} reported with no contact within {NEAR_S * 1e3:.0f} ms, {seconds / len(clips):.3f} s a clip")
    for k in ("< 40 px", "40-60 px", ">= 60 px"):
        if k in by_width:
            h, n = by_width[k]
            print(f"  object {k} wide: {h} of {n} ({100 * h / n:.0f} %)")
    if t_err_ms:
        print(f"  found: contact |error| median {np.median(t_err_ms):.3f} ms, p90 {np.percentile(t_err_ms, 90):.3f} ms; "
              f"AbsRel median {100 * np.median(rel_err):.2f} %")


if __name__ == "__main__":
    main()
