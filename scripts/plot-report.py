#!/usr/bin/python3
"""Figures of an avd-eval report (paper Fig. 4 and 5 style).

    scripts/plot-report.py OUT/report.json [--out DIR] [--fps 240] [--interp flow]

Reads report.json and the events.csv beside it and writes, into DIR (default: the report's
folder):
  materials.png      depth error per material, box plots (Fig. 5)
  error_vs_range.png |error| against the true range, one colour per material
  temporal_cdf.png   CDFs of the contact-time and onset errors per fps (Fig. 4), where the truth
                     has exact times
Needs python3-matplotlib (Debian); run with /usr/bin/python3.
"""
import argparse
import csv
import json
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def save(fig, path):
    """Written beside and renamed: an interrupted run leaves the previous figure whole."""
    tmp = f"{path}.tmp-{os.getpid()}.png"
    try:
        fig.savefig(tmp, dpi=120)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("report", help="report.json written by avd-eval run / score")
    ap.add_argument("--out", help="folder for the PNGs (default: the report's folder)")
    ap.add_argument("--fps", type=float, help="fps of the per-material and range plots (default: the highest)")
    ap.add_argument("--interp", default="flow", help="interpolation of those plots (default flow)")
    a = ap.parse_args()
    try:
        rep = json.load(open(a.report))
    except (OSError, ValueError) as e:
        sys.exit(f"plot-report: {a.report}: {e}")
    if rep.get("format") != "avd-report":
        sys.exit(f"plot-report: {a.report}: not an avd-eval report (format {rep.get('format')!r})")
    folder = os.path.dirname(os.path.abspath(a.report))
    out = a.out or folder
    os.makedirs(out, exist_ok=True)
    csv_path = os.path.join(folder, "events.csv")
    if not os.path.exists(csv_path):
        sys.exit(f"plot-report: {csv_path}: missing (avd-eval writes it beside report.json)")
    rows = list(csv.DictReader(open(csv_path)))
    groups = [g for g in rep["groups"] if g["method"] != "zed"]
    if not groups:
        sys.exit(f"plot-report: {a.report}: no predicted groups")
    fps = a.fps or max(g["fps"] for g in groups)

    def num(s):
        return float(s) if s not in ("", None) else None

    sel = [r for r in rows if r["matched"] == "1" and r["interp"] == a.interp and abs(float(r["fps"] or 0) - fps) < 1e-6
           and r["audible"] == "1" and r.get("visible", "1") == "1" and num(r["range_pred_m"]) is not None]
    if not sel:
        sys.exit(f"plot-report: no matched audible, visible events at {fps:g} fps / {a.interp} in {csv_path}")
    mats = sorted({r["material"] for r in sel})

    # Per-material box plots of the signed error (m) and relative error (%).
    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    err = [[num(r["range_pred_m"]) - num(r["range_true_m"]) for r in sel if r["material"] == m] for m in mats]
    rel = [[100 * (num(r["range_pred_m"]) - num(r["range_true_m"])) / num(r["range_true_m"]) for r in sel if r["material"] == m]
           for m in mats]
    ax[0].boxplot(err, labels=mats, showfliers=True)
    ax[0].axhline(0, color="grey", lw=0.5)
    ax[0].set_ylabel("depth error (m)")
    ax[0].set_yscale("symlog", linthresh=0.1)
    ax[1].boxplot(rel, labels=mats, showfliers=True)
    ax[1].axhline(0, color="grey", lw=0.5)
    ax[1].set_ylabel("relative error (%)")
    ax[1].set_yscale("symlog", linthresh=1.0)
    fig.suptitle(f"{rep['dataset']} ({rep['split']}): depth error per material, {fps:g} fps, {a.interp}")
    fig.tight_layout()
    save(fig, os.path.join(out, "materials.png"))
    plt.close(fig)

    # |error| against range.
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for m in mats:
        pts = [(num(r["range_true_m"]), abs(num(r["range_pred_m"]) - num(r["range_true_m"]))) for r in sel if r["material"] == m]
        ax.scatter([p[0] for p in pts], [p[1] for p in pts], s=12, label=m)
    for edge in rep.get("bins_m", []):
        ax.axvline(edge, color="grey", lw=0.5, ls="--")
    ax.set_xlabel("true range (m)")
    ax.set_ylabel("|depth error| (m)")
    ax.set_yscale("symlog", linthresh=0.05)
    ax.legend(fontsize=8)
    ax.set_title(f"error against range, {fps:g} fps, {a.interp}")
    fig.tight_layout()
    save(fig, os.path.join(out, "error_vs_range.png"))
    plt.close(fig)

    # Temporal-error CDFs per fps (the interp chosen), video and audio.
    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    drawn = 0
    for g in sorted(groups, key=lambda g: g["fps"]):
        if g["interp"] != a.interp:
            continue
        for k, key in enumerate(("video_ms", "audio_ms")):
            e = sorted(abs(x) for x in g["temporal"][key]["errors_ms"])
            if not e:
                continue
            ax[k].plot(e, [(i + 1) / len(e) for i in range(len(e))], label=f"{g['fps']:g} fps")
            drawn += 1
    for k, what in enumerate(("contact time (video)", "onset (audio)")):
        ax[k].set_xscale("log")
        ax[k].set_xlabel(f"|{what} error| (ms)")
        ax[k].set_ylabel("share of events")
        ax[k].grid(True, which="both", lw=0.3)
        ax[k].legend(fontsize=8)
    fig.suptitle(f"temporal errors against exact truth ({a.interp})")
    fig.tight_layout()
    save(fig, os.path.join(out, "temporal_cdf.png"))
    plt.close(fig)
    if not drawn:
        print("plot-report: no exact times in this report (real data): temporal_cdf.png is empty", file=sys.stderr)
    for f in ("materials.png", "error_vs_range.png", "temporal_cdf.png"):
        print(os.path.join(out, f))


if __name__ == "__main__":
    main()
