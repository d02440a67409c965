#!/usr/bin/env bash
# Vision, rover and OpenCV (+ onnxruntime) side by side in one run, one core
# each. PYTHON may name an interpreter with opencv and onnxruntime.
set -euo pipefail
cd "$(dirname "$0")/.."
taskset -c 0 "${PYTHON:-python3}" scripts/bench_vision_opencv.py
taskset -c 0 cargo bench --bench vision -- --warm-up-time 1 --measurement-time 3 2>&1 | grep -E "^vision/|time:"
