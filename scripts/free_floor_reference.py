#!/usr/bin/env python3
"""OpenCV references for rover's free-floor pipeline (src/vision/free_floor.rs,
checked by tests/vision.rs).

For every colour image in tests/fixtures/vision/ (not the *-opencv.png
references), write what OpenCV gives with FreeFloorParams::default():

- NAME.grey-opencv.png: cv2.cvtColor(rgb, COLOR_RGB2GRAY);
- NAME.edges-opencv.png: cv2.Canny(cv2.medianBlur(grey, 5), 50, 150)
  (aperture 3, L1 gradient);
- NAME.free-floor-opencv.png: the whole pipeline: the edges, the sidefill
  (each column 255 from the bottom row up to, not including, its first
  edge pixel) in numpy, cv2.erode then cv2.dilate with np.ones((1, 7)),
  then cv2.erode with np.ones((3, 3)), OpenCV's default borders.

    pip install opencv-python-headless scikit-image
    scripts/free_floor_reference.py

The settings must match FreeFloorParams::default().
"""

import pathlib

import cv2
import numpy as np

ROOT = pathlib.Path(__file__).resolve().parent.parent
FIXTURES = ROOT / "tests/fixtures/vision"
MEDIAN, LOW, HIGH, OPEN_WIDTH, ERODE = 5, 50, 150, 7, 3


def sidefill(edges):
    """Each column 255 from the bottom up to (not including) its first edge."""
    h = edges.shape[0]
    hit = edges[::-1] != 0  # row 0 here is the image's bottom row
    first = np.where(hit.any(axis=0), hit.argmax(axis=0), h)  # rows filled per column
    rows_from_bottom = np.arange(h)[:, None]
    return np.where(rows_from_bottom < first[None, :], 255, 0).astype(np.uint8)[::-1].copy()


def pipeline(rgb):
    grey = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
    edges = cv2.Canny(cv2.medianBlur(grey, MEDIAN), LOW, HIGH)
    filled = sidefill(edges)
    h_kernel = np.ones((1, OPEN_WIDTH), np.uint8)
    opened = cv2.dilate(cv2.erode(filled, h_kernel), h_kernel)
    mask = cv2.erode(opened, np.ones((ERODE, ERODE), np.uint8))
    return grey, edges, mask


def main():
    for path in sorted(FIXTURES.glob("*.png")):
        if "-opencv" in path.name:
            continue
        bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
        rgb = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
        grey, edges, mask = pipeline(rgb)
        stem = path.stem
        cv2.imwrite(str(FIXTURES / f"{stem}.grey-opencv.png"), grey)
        cv2.imwrite(str(FIXTURES / f"{stem}.edges-opencv.png"), edges)
        cv2.imwrite(str(FIXTURES / f"{stem}.free-floor-opencv.png"), mask)
        print(
            f"{path.name}: {int((edges > 0).sum())} edge pixels, "
            f"{100 * (mask > 0).mean():.1f} % free floor"
        )
    print(f"OpenCV {cv2.__version__}")


if __name__ == "__main__":
    main()
