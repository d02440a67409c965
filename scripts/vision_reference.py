#!/usr/bin/env python3
"""OpenCV references for rover's vision stage one (tests/vision.rs).

For every image in tests/fixtures/vision/ (simulator frames from
`rover vision frame`, and real photographs from scikit-image's sample data),
write what OpenCV gives with the seed robot's thresholds:

- NAME.mask-opencv.png: cv2.inRange(cv2.cvtColor(rgb, COLOR_RGB2HSV), low, high);
- NAME.contours-opencv.json: cv2.findContours(mask, RETR_EXTERNAL,
  CHAIN_APPROX_NONE) — each contour's bounding rect, area and points.

    pip install opencv-python-headless==4.* scikit-image
    scripts/vision_reference.py

The thresholds must match robots/nexus-2wd.yaml (camera.sensor_hsv).
"""

import json
import pathlib

import cv2
import numpy as np

ROOT = pathlib.Path(__file__).resolve().parent.parent
FIXTURES = ROOT / "tests/fixtures/vision"
LOW = np.array([100, 120, 50])
HIGH = np.array([130, 255, 255])


def main():
    for path in sorted(FIXTURES.glob("*.png")):
        if "-opencv" in path.name:  # this script's and free_floor_reference.py's outputs
            continue
        bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
        rgb = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
        hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)
        mask = cv2.inRange(hsv, LOW, HIGH)
        stem = path.stem
        cv2.imwrite(str(FIXTURES / f"{stem}.mask-opencv.png"), mask)
        contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
        out = [
            {
                "box_px": list(cv2.boundingRect(c)),
                "area_px": float(cv2.contourArea(c)),
                "points": c.reshape(-1, 2).tolist(),
            }
            for c in contours
        ]
        (FIXTURES / f"{stem}.contours-opencv.json").write_text(json.dumps(out) + "\n")
        print(f"{path.name}: {int((mask > 0).sum())} mask pixels, {len(out)} contours")
    print(f"OpenCV {cv2.__version__}")


if __name__ == "__main__":
    main()
