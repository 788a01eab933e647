#!/usr/bin/python3
"""bench-drift.sh's summary: the range error against time with and without the drift term
(error-vs-time.png, from uncorrected.csv and corrected.csv), the fitted drifts, memory and
time against the issue's targets; writes summary.json and prints it.

usage: report.py OUT_DIR TRUE_PPM DURATION_S
"""
import csv, json, os, statistics, sys

out, ppm, dur = sys.argv[1], float(sys.argv[2]), float(sys.argv[3])
def rows(name):
    with open(os.path.join(out, name)) as f:
        return [r for r in csv.DictReader(f) if r["found"] == "1"]
def tm(name):
    wall, kb = open(os.path.join(out, name + ".time")).read().split()[-2:]
    return float(wall), int(kb)
unc, cor = rows("uncorrected.csv"), rows("corrected.csv")
last = lambda rs: [abs(float(r["error_m"])) for r in rs if float(r["t_contact_s"]) >= dur - 60]
signed_last = [float(r["error_m"]) for r in unc if float(r["t_contact_s"]) >= dur - 60]
calib = json.load(open(os.path.join(out, "calib.json")))
selfc = json.load(open(os.path.join(out, "self.json")))
ff, _ = tm("ffmpeg"); wl, kl = tm("uncorrected"); ws, ks = tm("short")
summ = {
    "true_drift_ppm": ppm,
    "truth_events": json.load(open(os.path.join(out, "uncorrected.summary.json")))["truth_events"],
    "uncorrected_found": len(unc),
    "uncorrected_last_minute_median_error_m": statistics.median(signed_last) if signed_last else None,
    "known_fit_drift_ppm": calib["drift_ppm"], "known_fit_t_hw_s": calib["t_hw_s"],
    "known_fit": calib["drift"]["recording"],
    "corrected_found": len(cor),
    "corrected_last_minute_median_abs_error_m": statistics.median(last(cor)) if last(cor) else None,
    "corrected_last_minute_events": len(last(cor)),
    "self_drift_ppm": selfc["drift_ppm"], "self_fit": selfc["drift"]["recording"],
    "peak_kb_long": kl, "peak_kb_10s": ks, "memory_ratio": kl / ks,
    "wall_s_long": wl, "wall_s_ffmpeg_decode": ff, "time_ratio": wl / ff,
}
summ["targets"] = {
    "uncorrected_error_at_end_ge_5m": (summ["uncorrected_last_minute_median_error_m"] or 0) >= 5,
    "corrected_last_minute_le_0.3m": (summ["corrected_last_minute_median_abs_error_m"] or 9) <= 0.3,
    "known_drift_within_1ppm": abs(calib["drift_ppm"] - ppm) <= 1,
    "self_drift_within_3ppm": abs(selfc["drift_ppm"] - ppm) <= 3,
    "memory_ratio_le_1.5": summ["memory_ratio"] <= 1.5,
    "time_ratio_le_1.5": summ["time_ratio"] <= 1.5,
}
json.dump(summ, open(os.path.join(out, "summary.json"), "w"), indent=1)
print(json.dumps(summ, indent=1))
try:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(9, 4))
    for rs, label, c in ((unc, "t_hw only (no drift term)", "tab:red"),
                         (cor, "t_hw + drift (calibrated on 5 known events)", "tab:blue")):
        ax.plot([float(r["t_contact_s"]) / 60 for r in rs], [float(r["error_m"]) for r in rs],
                ".", color=c, label=label, ms=4)
    ax.axhline(0, color="k", lw=0.5)
    ax.set_xlabel("time in the recording (min)"); ax.set_ylabel("range error (m)")
    ax.set_title("Range error against time, %g ppm audio clock drift" % ppm)
    ax.set_ylim(-2, max(8, max([float(r["error_m"]) for r in unc] + [0]) + 1))
    ax.legend(loc="upper left"); fig.tight_layout()
    fig.savefig(os.path.join(out, "error-vs-time.png"), dpi=110)
except ImportError:
    pass
