#!/usr/bin/env python3
"""OpenCV's time for what benches/vision.rs times, on the same images, one
thread: cvtColor + inRange (segment), findContours + contourArea filter
(contours), and both. Median of 200 runs after 20 warm-up runs.

    pip install opencv-python-headless scikit-image
    scripts/bench_vision_opencv.py
"""

import pathlib
import statistics
import time

import cv2
import numpy as np

ROOT = pathlib.Path(__file__).resolve().parent.parent
LOW, HIGH = np.array([100, 120, 50]), np.array([130, 255, 255])


def segment(rgb):
    return cv2.inRange(cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV), LOW, HIGH)


def contours(mask):
    cs, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    return [c for c in cs if cv2.contourArea(c) >= 30.0]


def median_ms(f, arg, n=200):
    for _ in range(20):
        f(arg)
    times = []
    for _ in range(n):
        t = time.perf_counter()
        f(arg)
        times.append(time.perf_counter() - t)
    return 1000 * statistics.median(times)


def main():
    cv2.setNumThreads(1)
    for name in ["plant-pump-1", "astronaut"]:
        bgr = cv2.imread(str(ROOT / f"tests/fixtures/vision/{name}.png"))
        rgb = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
        mask = segment(rgb)
        for stage, f, arg in [
            ("segment", segment, rgb),
            ("contours", contours, mask),
            ("segment+contours", lambda x: contours(segment(x)), rgb),
        ]:
            print(f"opencv {cv2.__version__} {stage:<17} {name:<13} {median_ms(f, arg):8.3f} ms")


if __name__ == "__main__":
    main()
