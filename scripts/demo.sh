#!/usr/bin/env bash
# The main job on the embedded default: installs, builds, and shows the suite at work.
# Today: the timing facts of the bundled real iPhone clip
# (the synthetic session generator arrives with avd-synth and extends this script).
#   scripts/demo.sh [OUT_DIR]          (default: out/demo)
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=${BUILD:-build}
OUT=${1:-out/demo}
scripts/install-deps.sh
cmake -S . -B "$BUILD" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo >/dev/null
ninja -C "$BUILD" -j"${JOBS:-2}" avd-probe
mkdir -p "$OUT"
echo "== avd-probe: a real iPhone clip"
"$BUILD/bin/avd-probe" tests/data/with-gps.mov
echo
echo "== avd-probe --json: the same facts for scripts ($OUT/with-gps.probe.json)"
"$BUILD/bin/avd-probe" --json --frames tests/data/with-gps.mov > "$OUT/with-gps.probe.json"
/usr/bin/python3 -c "import json,sys; j=json.load(open(sys.argv[1])); print('frames:', len(j['frames']), ' first PTS:', [f['pts_s'] for f in j['frames'][:4]], ' av_offset_s:', j['av_offset_s'])" "$OUT/with-gps.probe.json"
