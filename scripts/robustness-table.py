#!/usr/bin/python3
"""Renders the bad-input corpus (tests/data/bad/cases.json) as the table of docs/robustness.md.

    scripts/robustness-table.py           rewrite the table between the markers in the doc
    scripts/robustness-table.py --check   exit 1 if the doc's table is not the corpus's (CTest)

The corpus is the one source: each row is a CLI test (tests/cli/bad_inputs_test.cc) and a row of
the table, so the table cannot claim what no test checks.
"""
import json
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CASES = os.path.join(ROOT, "tests", "data", "bad", "cases.json")
DOC = os.path.join(ROOT, "docs", "robustness.md")
BEGIN, END = "<!-- corpus:begin -->", "<!-- corpus:end -->"


def cell(text):
    return str(text).replace("|", "\\|").replace("\n", " ")


def expected(row):
    if "kill_at" in row:
        at = row["kill_at"]
        return "killed at %s %% of a whole run's time: %s hash as before every time" % (
            ", ".join("%g" % (100 * f) for f in at), ", ".join("`%s`" % p for p in row.get("intact", [])))
    parts = []
    for key in ("stderr", "stdout"):
        want = row.get(key, [])
        for w in want if isinstance(want, list) else [want]:
            parts.append("%s: “%s”" % (key, w))
    for f, pointer, text in row.get("json", []):
        parts.append("`%s` %s ∋ “%s”" % (os.path.basename(f), pointer, text))
    if row.get("intact"):
        parts.append("untouched: " + ", ".join("`%s`" % p for p in row["intact"]))
    if row.get("absent"):
        parts.append("not created: " + ", ".join("`%s`" % p for p in row["absent"]))
    return "; ".join(parts)


def table(cases):
    lines = ["| # | tool | bad input or fault | exit | what the test checks | row id |", "|---|---|---|---|---|---|"]
    for i, row in enumerate(cases, 1):
        code = "killed" if "kill_at" in row else str(row["exit"])
        lines.append("| %d | `%s` | %s | %s | %s | `%s` |" % (
            i, cell(row["tool"]), cell(row["what"]), code, cell(expected(row)), row["id"]))
    return "\n".join(lines)


def main():
    cases = json.load(open(CASES))["cases"]
    ids = [c["id"] for c in cases]
    dup = sorted({i for i in ids if ids.count(i) > 1})
    if dup:
        sys.exit("robustness-table: duplicate row ids: " + ", ".join(dup))
    doc = open(DOC).read()
    if BEGIN not in doc or END not in doc:
        sys.exit("robustness-table: %s lacks the %s ... %s markers" % (DOC, BEGIN, END))
    head, rest = doc.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    new = head + BEGIN + "\n" + table(cases) + "\n" + END + tail
    if "--check" in sys.argv[1:]:
        if new != doc:
            sys.exit("robustness-table: docs/robustness.md is not the corpus's table: run scripts/robustness-table.py")
        print("robustness-table: %d rows, docs/robustness.md up to date" % len(cases))
        return
    tmp = DOC + ".tmp-%d" % os.getpid()
    with open(tmp, "w") as f:
        f.write(new)
    os.replace(tmp, DOC)
    print("robustness-table: %d rows -> %s" % (len(cases), DOC))


if __name__ == "__main__":
    main()
