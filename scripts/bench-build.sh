#!/usr/bin/env bash
# Build speed: `avd-build` (no cache, default config) over the summed `ffmpeg -i CLIP -f null -`
# time of the same clips, in the same run (target <= 1.5 on 2 cores).
#   scripts/bench-build.sh [SESSION_DIR]      (REPEAT=2: best of each)
# Without a session it makes a default one: avd-synth --clips 10 --seed 1 (2 s 720p 240 fps clips).
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=${BUILD:-build}
REPEAT=${REPEAT:-2}
if [ ! -x "$BUILD/bin/avd-build" ] || [ ! -x "$BUILD/bin/avd-synth" ]; then
  cmake -S . -B "$BUILD" -G Ninja >/dev/null
  ninja -C "$BUILD" -j2 avd-build avd-synth >/dev/null
fi
SESSION=${1:-$BUILD/bench/session10}
if [ ! -f "$SESSION/session.json" ]; then
  "$BUILD/bin/avd-synth" --out "$SESSION" --clips 10 --seed 1 --force >/dev/null
fi
/usr/bin/python3 - "$SESSION" "$BUILD/bin/avd-build" "$REPEAT" <<'PYEOF'
import glob, json, os, shutil, subprocess, sys, tempfile, time
session, tool, repeat = sys.argv[1], sys.argv[2], int(sys.argv[3])
clips = [os.path.join(session, c["path"]) for c in json.load(open(os.path.join(session, "session.json")))["clips"]]
def best(fn):
    b = float("inf")
    for _ in range(repeat):
        t0 = time.monotonic(); fn(); b = min(b, time.monotonic() - t0)
    return b
def ffmpeg_all():
    for c in clips:
        subprocess.run(["ffmpeg", "-v", "error", "-nostdin", "-i", c, "-f", "null", "-"], check=True)
tmp = tempfile.mkdtemp(prefix="avd-bench-build-")
def build():
    out = os.path.join(tmp, "avd")
    subprocess.run([tool, "--session", session, "--out", out, "--no-cache", "-q"], check=True,
                   stdout=subprocess.DEVNULL)
ff = best(ffmpeg_all)
av = best(build)
size = sum(os.path.getsize(p) for p in glob.glob(os.path.join(tmp, "avd", "*.h5")))
shutil.rmtree(tmp)
print(f"clips {len(clips)}  ffmpeg {ff:.2f} s  avd-build {av:.2f} s  ratio {av / ff:.2f}  dataset {size / 1e6:.0f} MB")
PYEOF
