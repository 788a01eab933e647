#!/usr/bin/python3
"""Matches avd-eval clip --json events to a synthetic recording's truth (truth.json) by the
contact time: prints one row per truth event (t, range, error) and a summary as JSON.

usage: match.py TRUTH.json EVENTS.json [--clip clip_000] [--tol-s 0.006] [--csv OUT.csv]
                [--known N --known-out KNOWN.json]
--known N: also writes the N first contacts found nearest (2k + 1) / 2N of the recording as
{"events": [{"t_video_s", "range_m"}]} (their truth), for avd-eval calibrate --known.
"""
import argparse, json, math, statistics, sys

def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("truth"); ap.add_argument("events")
    ap.add_argument("--clip", default=None)
    ap.add_argument("--tol-s", type=float, default=0.006)
    ap.add_argument("--csv")
    ap.add_argument("--known", type=int, default=0)
    ap.add_argument("--known-out")
    a = ap.parse_args()
    truth = json.load(open(a.truth))
    clip = next(c for c in truth["clips"] if a.clip in (None, c["id"]))
    ev = json.load(open(a.events))["events"]
    used = set(); rows = []
    for t in clip["events"]:
        best = None
        for i, e in enumerate(ev):
            if i in used: continue
            d = abs(e["t_video_s"] - t["t_contact_s"])
            if d <= a.tol_s and (best is None or d < best[0]): best = (d, i)
        row = {"t_contact_s": t["t_contact_s"], "range_m": t["range_m"], "take": t.get("take", -1),
               "anchor": t.get("anchor", clip["anchor"]), "audible": t.get("audible", True)}
        if best is not None:
            used.add(best[1]); e = ev[best[1]]
            row.update(found=True, range_pred_m=e["range_m"], error_m=e["range_m"] - t["range_m"],
                       t_video_s=e["t_video_s"], t_audio_s=e["t_audio_s"])
        else:
            row["found"] = False
        rows.append(row)
    found = [r for r in rows if r["found"]]
    dur = truth["generator"]["config"]["duration_s"]  # the recording's length as asked for
    last = [abs(r["error_m"]) for r in found if r["t_contact_s"] >= dur - 60]
    first = [abs(r["error_m"]) for r in found if r["t_contact_s"] < 60]
    summary = {"truth_events": len(rows), "audible": sum(r["audible"] for r in rows),
               "found": len(found), "unmatched_predictions": len(ev) - len(used),
               "median_abs_error_m": statistics.median([abs(r["error_m"]) for r in found]) if found else None,
               "first_minute_median_abs_error_m": statistics.median(first) if first else None,
               "last_minute_median_abs_error_m": statistics.median(last) if last else None,
               "last_minute_found": len(last)}
    if a.known and a.known_out:
        firsts, prev = [], None
        for r in rows:
            if r["take"] != prev and r["found"]: firsts.append(r)
            prev = r["take"]
        known = []
        for k in range(a.known):
            at = (2 * k + 1) / (2 * a.known) * dur
            r = min((x for x in firsts if x not in known), key=lambda x: abs(x["t_contact_s"] - at))
            known.append(r)
        json.dump({"events": [{"t_video_s": r["t_contact_s"], "range_m": r["range_m"]} for r in known]},
                  open(a.known_out, "w"), indent=1)
    if a.csv:
        with open(a.csv, "w") as f:
            f.write("t_contact_s,range_m,anchor,found,range_pred_m,error_m\n")
            for r in rows:
                f.write("%.6f,%.4f,%s,%d,%s,%s\n" % (r["t_contact_s"], r["range_m"], r["anchor"], r["found"],
                        "%.4f" % r["range_pred_m"] if r["found"] else "", "%.4f" % r["error_m"] if r["found"] else ""))
    print(json.dumps(summary))

main()
