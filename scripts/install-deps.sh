#!/usr/bin/env bash
# Installs every Debian 12 package the FBDepth suite needs to build, test and run.
# Idempotent: when everything is present it only runs dpkg-query and exits.
#   scripts/install-deps.sh            the suite
#   scripts/install-deps.sh --slurm    and a single-node Slurm with munge (tests/slurm/run.sh)
set -euo pipefail

PACKAGES=(
  # toolchain
  build-essential cmake ninja-build pkg-config git ca-certificates
  # media: FFmpeg 5.1 libraries + CLI (ffprobe/ffmpeg are used by tests and benchmarks)
  ffmpeg libavcodec-dev libavformat-dev libavutil-dev libswscale-dev libswresample-dev
  libsndfile1-dev
  # vision (OpenCV 4.6 incl. contrib: optflow, dnn)
  libopencv-dev
  # point clouds, linear algebra, HDF5
  libpcl-dev libeigen3-dev libhdf5-dev libdeflate-dev libssl-dev
  # JSON, schema validation, CLI parsing, tests
  nlohmann-json3-dev libvalijson-dev libcli11-dev libgtest-dev libgmock-dev
  # fuzzing (scripts/fuzz.sh): clang with libFuzzer and its sanitizer runtimes, llvm-symbolizer
  clang-14 libclang-rt-14-dev llvm-14
  # code habits (scripts/check-format.sh, scripts/check-tidy.sh)
  clang-format-14 clang-tidy-14
  # python helpers (h5py checks, plots)
  python3 python3-numpy python3-h5py python3-matplotlib
  # benchmarks: GNU time for peak memory (scripts/bench-drift.sh)
  time
  # training export (scripts/avd, train-*.py): PyTorch 1.13 and ONNX 1.12 from Debian
  python3-torch python3-onnx python3-opencv
  # the report page's browser test (tests/report/browser_test.py): headless Chromium
  chromium
)
if [ "${1:-}" = "--slurm" ]; then
  # Slurm 22.05 (controller, node daemon, client) and munge, its authentication
  PACKAGES+=(slurm-wlm slurm-client munge)
elif [ -n "${1:-}" ]; then
  echo "install-deps: unknown option '$1' (known: --slurm)" >&2
  exit 2
fi

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#PACKAGES[@]} packages present"
  exit 0
fi

echo "install-deps: installing ${#missing[@]} packages: ${missing[*]}"
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
