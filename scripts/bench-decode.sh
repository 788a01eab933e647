#!/usr/bin/env bash
# Decoding speed of libavd/media against `ffmpeg -i CLIP -f null -` on the same clip, same run.
#   scripts/bench-decode.sh [CLIP ...]        (REPEAT=3 runs each, the best counts)
# Without a clip it makes a phone-like one: 4 s, 1280x720 at 240 fps, H.264 (CRF 18), AAC 48 kHz.
# Prints one line per clip and output mode with the ratio avd / ffmpeg (target <= 1.2).
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=${BUILD:-build}
REPEAT=${REPEAT:-3}
PY=/usr/bin/python3
if [ ! -x "$BUILD/bin/avd-bench-decode" ]; then
  cmake -S . -B "$BUILD" -G Ninja >/dev/null
  ninja -C "$BUILD" -j2 avd-bench-decode >/dev/null
fi
clips=("$@")
if [ ${#clips[@]} -eq 0 ]; then
  mkdir -p "$BUILD/bench"
  clip="$BUILD/bench/phone720p240.mov"
  if [ ! -f "$clip" ]; then
    ffmpeg -v error -y -f lavfi -i "testsrc2=size=1280x720:rate=240:duration=4" \
      -f lavfi -i "sine=frequency=1000:sample_rate=48000:duration=4" \
      -c:v libx264 -preset veryfast -crf 18 -pix_fmt yuv420p -c:a aac -ac 1 -b:a 192k "$clip"
  fi
  clips=("$clip")
fi

echo "clip  mode  frames  avd_s  ffmpeg_s  ratio"
for clip in "${clips[@]}"; do
  "$PY" - "$clip" "$REPEAT" "$BUILD/bin/avd-bench-decode" <<'PYEOF'
import json, os, subprocess, sys, time
clip, repeat, tool = sys.argv[1], int(sys.argv[2]), sys.argv[3]
def best_ffmpeg():
    best = float("inf")
    for _ in range(repeat):
        t0 = time.monotonic()
        subprocess.run(["ffmpeg", "-v", "error", "-nostdin", "-i", clip, "-f", "null", "-"], check=True)
        best = min(best, time.monotonic() - t0)
    return best
ff = best_ffmpeg()
for mode in ("bgr", "gray"):
    out = json.loads(subprocess.run([tool, "--mode", mode, "--repeat", str(repeat), clip],
                                    check=True, capture_output=True, text=True).stdout)
    print(f"{os.path.basename(clip)}  {mode}  {out['frames']}  {out['best_s']:.3f}  {ff:.3f}  "
          f"{out['best_s'] / ff:.2f}")
PYEOF
done
