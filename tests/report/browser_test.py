#!/usr/bin/python3
"""The report page in a real browser (issue 16; CTest `report_browser`, label `browser`).

    tests/report/browser_test.py AVD_EVAL DATASET WORK_DIR SCREENSHOT.png
    tests/report/browser_test.py --report REPORT_DIR WORK_DIR SCREENSHOT.png   (any report, e.g.
        scripts/demo.sh's build/demo/report: the same checks on a copy of it)

Runs `avd-eval run` on the dataset's train split, copies the report folder elsewhere (the page
must work wherever OUT/ goes), opens the copy's index.html in headless Chromium (Debian's
`chromium`, from scripts/install-deps.sh) and checks, from the DOM after its script ran:
  - the page printed no console message at all (errors, uncaught exceptions: Chromium logs each
    as CONSOLE on stderr), and its self-check ran;
  - every section (tables, figures, events) and the four figures are there;
  - every strip the events table refers to loaded (none failed), and their number is that of
    the distinct strips events.csv's rows name (SEQUENCE_EVENT, SEQUENCE_fpK), and of the PNGs
    in events/.
Then it takes a screenshot of the page, kept at SCREENSHOT.png (a CI artifact under build/).
"""
import csv
import os
import re
import shutil
import subprocess
import sys
import tempfile


def chromium(args, timeout=120):
    # A private profile per run; no sandbox (CI runs as root), no GPU (none there).
    profile = tempfile.mkdtemp(prefix="avd-chromium-")
    try:
        cmd = ["chromium", "--headless=new", "--no-sandbox", "--disable-gpu",
               "--enable-logging=stderr", "--v=0", f"--user-data-dir={profile}",
               "--no-first-run", "--disable-extensions"] + args
        return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    finally:
        shutil.rmtree(profile, ignore_errors=True)


def fail(msg):
    print("FAIL:", msg, file=sys.stderr)
    sys.exit(1)


def main():
    if len(sys.argv) != 5:
        print(__doc__, file=sys.stderr)
        sys.exit(2)
    tool, dataset, work, shot = sys.argv[1:]
    if shutil.which("chromium") is None:
        fail("no chromium on PATH (scripts/install-deps.sh installs it)")
    shutil.rmtree(work, ignore_errors=True)
    os.makedirs(work)
    copied = os.path.join(work, "elsewhere", "copied-report")
    if tool == "--report":
        shutil.copytree(dataset, copied)
    else:
        report = os.path.join(work, "report")
        subprocess.run([tool, "-q", "run", "--dataset", dataset, "--split", "train", "--fps",
                        "60,240", "--interp", "flow,none", "--report", report], check=True,
                       stdout=subprocess.DEVNULL)
        shutil.copytree(report, copied)
        shutil.rmtree(report)  # nothing of the page may point back at where it was written
    page = "file://" + os.path.abspath(os.path.join(copied, "index.html"))

    with open(os.path.join(copied, "events.csv")) as f:
        rows = list(csv.DictReader(f))
    names, fp = set(), {}
    for r in rows:
        if r["event"]:
            names.add(f"{r['sequence']}_{r['event']}")
        else:
            fp[r["sequence"]] = fp.get(r["sequence"], 0) + 1
            names.add(f"{r['sequence']}_fp{fp[r['sequence']]}")
    pngs = [n for n in os.listdir(os.path.join(copied, "events")) if n.endswith(".png")]
    if len(pngs) != len(names):
        fail(f"{len(pngs)} strip PNGs for {len(names)} strips named by events.csv")

    run = chromium(["--virtual-time-budget=15000", "--dump-dom", page + "?check"])
    if run.returncode != 0:
        fail(f"chromium --dump-dom exited {run.returncode}: {run.stderr[-2000:]}")
    console = [l for l in run.stderr.splitlines() if ":CONSOLE" in l]
    if console:
        fail("the page printed to the console:\n" + "\n".join(console[:10]))
    dom = run.stdout
    m = re.search(r'<div id="selfcheck"([^>]*)>', dom)
    if not m:
        fail("no self-check element in the DOM")
    attrs = dict(re.findall(r'data-([a-z-]+)="([^"]*)"', m.group(1)))
    if attrs.get("ready") != "1":
        fail(f"the page's script did not finish its self-check: {attrs}")
    sections = attrs.get("sections", "").split(",")
    for s in ("tables", "figures", "events"):
        if s not in sections:
            fail(f"section {s} missing (sections: {sections})")
    if attrs.get("figures") != "4":
        fail(f"{attrs.get('figures')} figures, not 4")
    for fig in ("fig-error-range", "fig-materials", "fig-temporal", "fig-recall"):
        if f'id="{fig}"' not in dom:
            fail(f"figure {fig} missing")
    total, loaded, failed = (int(attrs.get(k, -1)) for k in
                             ("strips-total", "strips-loaded", "strips-failed"))
    if failed != 0 or loaded != total or total != len(names):
        fail(f"strips: {loaded} loaded, {failed} failed of {total} in the table; "
             f"events.csv names {len(names)}")
    if dom.count("<tr data-group=") != len(rows):
        fail(f"{dom.count('<tr data-group=')} table rows for {len(rows)} rows of events.csv")

    os.makedirs(os.path.dirname(os.path.abspath(shot)), exist_ok=True)
    run = chromium(["--virtual-time-budget=5000", "--window-size=1400,3200",
                    f"--screenshot={os.path.abspath(shot)}", page])
    if run.returncode != 0 or not os.path.getsize(shot):
        fail(f"no screenshot: {run.stderr[-2000:]}")
    print(f"ok: {page}: no console message, 3 sections, 4 figures, {loaded}/{total} strips "
          f"loaded ({len(rows)} events.csv rows); screenshot {shot}")


if __name__ == "__main__":
    main()
