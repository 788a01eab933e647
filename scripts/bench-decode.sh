#!/usr/bin/env bash
# Decoding speed of libavd/media against `ffmpeg -i CLIP -f null -` on the same clip, same run.
#   scripts/bench-decode.sh [CLIP ...]        (REPEAT=3 runs each, the best counts)
# Without a clip it makes a phone-like one: 4 s, 1280x720 at 240 fps, H.264 (CRF 18), AAC 48 kHz.
# Prints one line per clip and output mode with the ratio avd / ffmpeg (target <= 1.2).
# Mode `analysis` is avd-eval clip's decode: 480 px BGR, every frame kept in memory.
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
# bgr / gray: every frame at the clip's size (avd-build's read). analysis: what avd-eval clip
# reads (pipeline::LoadClip): scaled to 480 px through the planes, every frame kept; one run per
# process (fresh memory, as the tool has it), the best of `repeat` processes.
modes = {"bgr": ["--mode", "bgr", "--repeat", str(repeat)],
         "gray": ["--mode", "gray", "--repeat", str(repeat)],
         "analysis": ["--mode", "bgr", "--max-size-px", "480", "--keep", "--scale-in-yuv", "--repeat", "1"]}
for mode, args in modes.items():
    runs = [json.loads(subprocess.run([tool] + args + [clip], check=True, capture_output=True,
                                      text=True).stdout)
            for _ in range(1 if mode != "analysis" else repeat)]
    best = min(r["best_s"] for r in runs)
    print(f"{os.path.basename(clip)}  {mode}  {runs[0]['frames']}  {best:.3f}  {ff:.3f}  {best / ff:.2f}")
PYEOF
done
