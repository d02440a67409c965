#!/usr/bin/env python3
"""OpenCV's time for what benches/vision.rs times, on the same images, one
thread: cvtColor + inRange (segment), findContours + contourArea filter
(contours), and both; then the whole two-stage detector as Python would run
it (OpenCV stage one, a numpy port of rover's crop, onnxruntime on the
same model, one thread); and the seed's free-floor pipeline stage by stage
as scripts/free_floor_reference.py runs it (grey, medianBlur 5, Canny
50/150, numpy sidefill + erode/dilate 1x7 + erode 3x3, all) on the
cable-tray frame. Median of 200 runs after 20 warm-up runs.

    pip install opencv-python-headless scikit-image onnxruntime==1.31.1
    scripts/bench_vision_opencv.py
"""

import pathlib
import statistics
import time

import math

import cv2
import numpy as np
import onnxruntime as ort

import free_floor_reference as ff

ROOT = pathlib.Path(__file__).resolve().parent.parent
LOW, HIGH = np.array([100, 120, 50]), np.array([130, 255, 255])


def segment(rgb):
    return cv2.inRange(cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV), LOW, HIGH)


def contours(mask):
    cs, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    return [c for c in cs if cv2.contourArea(c) >= 30.0]


def crop_rgb(rgb, box):
    """numpy port of src/vision/crop.rs::crop_rgb (64x64, window 2x the larger side, >= 24 px)."""
    h, w = rgb.shape[:2]
    x, y, bw, bh = map(float, box)
    side = max(max(bw, bh) * 2.0, 24.0)
    left, top = x + bw / 2 - side / 2, y + bh / 2 - side / 2
    step = side / 64
    n = max(1, math.ceil(step))
    sub = step / n
    k = np.arange(64 * n)
    cx = np.floor(left + (k + 0.5) * sub).astype(int)
    cy = np.floor(top + (k + 0.5) * sub).astype(int)
    vx, vy = (cx >= 0) & (cx < w), (cy >= 0) & (cy < h)
    g = rgb[np.clip(cy, 0, h - 1)][:, np.clip(cx, 0, w - 1)].astype(np.uint32)
    g *= (vy[:, None] & vx[None, :])[..., None]
    s = g.reshape(64, n, 64, n, 3).sum(axis=(1, 3))
    c = n * n
    return ((s + c // 2) // c).astype(np.uint8)


def detector(session):
    def run(rgb):
        boxes = [cv2.boundingRect(c) for c in contours(segment(rgb))]
        if not boxes:
            return []
        crops = np.stack([crop_rgb(rgb, b) for b in boxes]).astype(np.float32) / 255.0
        return session.run(None, {"crops": crops.transpose(0, 3, 1, 2).copy()})[0]
    return run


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
    rgb = cv2.cvtColor(
        cv2.imread(str(ROOT / "tests/fixtures/vision/plant-cable-tray.png")), cv2.COLOR_BGR2RGB
    )
    grey = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
    blurred = cv2.medianBlur(grey, ff.MEDIAN)
    edges = cv2.Canny(blurred, ff.LOW, ff.HIGH)
    h_kernel = np.ones((1, ff.OPEN_WIDTH), np.uint8)
    square = np.ones((ff.ERODE, ff.ERODE), np.uint8)

    def morph(e):
        return cv2.erode(cv2.dilate(cv2.erode(ff.sidefill(e), h_kernel), h_kernel), square)

    for stage, f, arg in [
        ("grey", lambda x: cv2.cvtColor(x, cv2.COLOR_RGB2GRAY), rgb),
        ("median", lambda x: cv2.medianBlur(x, ff.MEDIAN), grey),
        ("canny", lambda x: cv2.Canny(x, ff.LOW, ff.HIGH), blurred),
        ("sidefill+morph", morph, edges),
        ("all", ff.pipeline, rgb),
    ]:
        print(f"opencv {cv2.__version__} free_floor/{stage:<15} plant-cable-tray {median_ms(f, arg):8.3f} ms")
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = opts.inter_op_num_threads = 1
    session = ort.InferenceSession(str(ROOT / "models/sensor-detector.onnx"), opts)
    for name in ["plant-pump-1-textured", "astronaut"]:
        rgb = cv2.cvtColor(cv2.imread(str(ROOT / f"tests/fixtures/vision/{name}.png")), cv2.COLOR_BGR2RGB)
        ms = median_ms(detector(session), rgb)
        print(f"opencv+onnxruntime {ort.__version__} mobilenet-detector {name:<22} {ms:8.3f} ms")


if __name__ == "__main__":
    main()
