#!/usr/bin/python3
"""Says what ONNX files hold and what OpenCV 4.6's importer would trip on (docs/models.md):
opset (must be 11), inputs and outputs with their shapes (must be fixed), op counts, Identity
nodes (must be none), parameters. Exit 1 when any file has a problem.

  /usr/bin/python3 scripts/check-onnx.py models/*.onnx [--json]
"""
import argparse
import json
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from avd.onnx_export import check  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("files", nargs="+")
    ap.add_argument("--json", action="store_true", help="one JSON object per file")
    a = ap.parse_args()
    bad = 0
    for path in a.files:
        try:
            r = check(path)
        except Exception as e:  # onnx raises several types for a broken file
            r = {"path": path, "problems": [f"not a valid ONNX model: {e}"]}
        bad += bool(r["problems"])
        if a.json:
            print(json.dumps(r))
            continue
        if "opset" not in r:
            print(f"{path}: {r['problems'][0]}")
            continue
        ins = ", ".join(f"{n} {s}" for n, s in r["inputs"])
        outs = ", ".join(f"{n} {s}" for n, s in r["outputs"])
        ops = ", ".join(f"{k} {v}" for k, v in r["ops"].items())
        print(f"{path}: opset {r['opset']}; inputs {ins}; outputs {outs}; {r['nodes']} nodes "
              f"({ops}); {r['parameters']} parameters; "
              + ("problems: " + "; ".join(r["problems"]) if r["problems"] else "no problems"))
    sys.exit(1 if bad else 0)


if __name__ == "__main__":
    main()
