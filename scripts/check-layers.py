#!/usr/bin/python3
"""Checks the layer rule of design §2: libavd/<module> includes only itself and lower modules.

Usage: check-layers.py REPO_ROOT. Exit 1 listing every offending include.
"""
import pathlib
import re
import sys

# Lowest first; a module may include the modules before it. Keep in step with
# libavd/CMakeLists.txt and docs/architecture.md.
LAYERS = [
    ["core"],
    ["media"],
    ["lidar", "stereo"],
    ["synth"],
    ["pipeline"],
    ["dataset"],
    ["augment"],
    ["eval"],
    ["cli"],
]
RANK = {m: i for i, group in enumerate(LAYERS) for m in group}
INCLUDE = re.compile(r'#\s*include\s+"libavd/([a-z_]+)/')


def main() -> int:
    root = pathlib.Path(sys.argv[1])
    bad = []
    for path in sorted((root / "libavd").rglob("*")):
        if path.suffix not in (".h", ".cc", ".in"):
            continue
        module = path.relative_to(root / "libavd").parts[0]
        if module not in RANK:
            bad.append(f"{path}: module '{module}' is not in the layer table")
            continue
        for lineno, line in enumerate(path.read_text().splitlines(), 1):
            m = INCLUDE.search(line)
            if not m:
                continue
            dep = m.group(1)
            if dep not in RANK:
                bad.append(f"{path}:{lineno}: includes unknown module '{dep}'")
            elif dep != module and RANK[dep] >= RANK[module]:
                bad.append(f"{path}:{lineno}: {module} may not include {dep} (same or higher layer)")
            if path.parts[-2] != "media" and line.strip().endswith('ffmpeg_util.h"'):
                bad.append(f"{path}:{lineno}: ffmpeg_util.h is internal to media")
    for b in bad:
        print(b)
    print(f"layers: {'FAIL' if bad else 'ok'}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
