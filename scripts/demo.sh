#!/usr/bin/env bash
# The main job on the embedded default: installs, builds, and shows the suite at work.
# Today: a small synthetic session (avd-synth), the AVD dataset built from it (avd-build), the
# timing facts of one of its clips and of the bundled real iPhone clip (later stages extend this).
#   scripts/demo.sh [OUT_DIR]          (default: out/demo)
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=${BUILD:-build}
OUT=${1:-out/demo}
scripts/install-deps.sh
cmake -S . -B "$BUILD" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo >/dev/null
ninja -C "$BUILD" -j"${JOBS:-2}" avd-probe avd-synth avd-build
mkdir -p "$OUT"
echo "== avd-synth: a synthetic session with exact truth ($OUT/session)"
"$BUILD/bin/avd-synth" --out "$OUT/session" --clips 6 --seed 1 --force
/usr/bin/python3 - "$OUT/session/truth.json" <<'PY'
import json, sys
t = json.load(open(sys.argv[1]))
print(f"{'clip':9} {'material':8} {'object':15} {'range_m':>8} {'t_contact_s':>12} {'t_sound_s':>10} frames")
for c in t["clips"]:
    for e in c["events"]:
        print(f"{c['id']:9} {c['material']:8} {c['object']:15} {e['range_m']:8.2f} {e['t_contact_s']:12.6f} "
              f"{e['t_sound_s']:10.6f} {e['frame_e']}/{e['frame_s']}")
PY
echo
echo "== avd-build: the AVD dataset ($OUT/avd)"
"$BUILD/bin/avd-build" --session "$OUT/session" --out "$OUT/avd"
/usr/bin/python3 - "$OUT/avd" <<'PY'
import h5py, sys
for split in ("train", "val", "test"):
    with h5py.File(f"{sys.argv[1]}/{split}.h5", "r") as f:
        for sid, g in f["sequences"].items():
            print(f"{split:5} {sid:22} video {g['video'].shape} audio {g['audio'].shape[0]} samples "
                  f"range {g.attrs['range_m']:.3f} m (lidar) zed {g.attrs['zed_range_m']:.2f} m")
PY
echo
echo "== avd-probe: one of its clips"
"$BUILD/bin/avd-probe" "$OUT/session/clips/clip_000.mov"
echo
echo "== avd-probe: a real iPhone clip"
"$BUILD/bin/avd-probe" tests/data/with-gps.mov
