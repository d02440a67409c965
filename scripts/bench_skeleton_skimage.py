#!/usr/bin/env python3
"""scikit-image's skeleton speed on the maps benches/skeleton.rs times.

    python3 -m venv /tmp/skvenv && /tmp/skvenv/bin/pip install scikit-image
    /tmp/skvenv/bin/python scripts/bench_skeleton_skimage.py
    cargo bench --bench skeleton          # rover, same images

For each map, its free space (grey 254) as a C-contiguous bool array, read
once; timeit then times only the call, in process, best of REPEATS runs of
enough calls to take about 0.2 s (criterion reports a mean; the best run is
the closer match to criterion's estimate on a quiet machine, and the script
prints the median too). medial_axis gets rng=0, as rover's default.

With --check it also compares each result with rover's output, written by
`rover map skeleton` into a folder given as --check DIR (files
NAME.METHOD.png), and prints the number of differing pixels.
"""

import argparse
import pathlib
import statistics
import timeit

import numpy as np
import scipy
import skimage
from skimage.morphology import medial_axis, skeletonize

FREE_PIXEL = 254
REPEATS = 7
TARGET_S = 0.2

ROOT = pathlib.Path(__file__).resolve().parent.parent
MAPS = {
    "depot": ROOT / "tests/data/ros_maps/nav2_depot/depot.pgm",
    "turtlebot3_world": ROOT / "tests/data/ros_maps/turtlebot3_world/map.pgm",
    "plant": ROOT / "maps/plant.pgm",
}
METHODS = {
    "zhang": lambda image: skeletonize(image),
    "lee": lambda image: skeletonize(image, method="lee"),
    "medial-axis": lambda image: medial_axis(image, rng=0),
}


def read_pgm(path):
    """An 8-bit P5 PGM as a (rows, cols) uint8 array."""
    data = path.read_bytes()
    fields, i = [], 0
    while len(fields) < 4:
        while data[i : i + 1].isspace():
            i += 1
        if data[i : i + 1] == b"#":
            while data[i : i + 1] != b"\n":
                i += 1
            continue
        j = i
        while not data[j : j + 1].isspace():
            j += 1
        fields.append(data[i:j])
        i = j
    width, height = int(fields[1]), int(fields[2])
    i += 1
    return np.frombuffer(data[i : i + width * height], np.uint8).reshape(height, width)


def read_png_mask(path):
    """A PNG rover wrote (255 = skeleton) as a bool array."""
    from skimage.io import imread

    return imread(path) != 0


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--check", type=pathlib.Path, help="folder of rover outputs")
    args = parser.parse_args()
    print(f"scikit-image {skimage.__version__}, scipy {scipy.__version__}, numpy {np.__version__}")
    print(f"{'map':18} {'size':>9} {'method':12} {'best ms':>9} {'median ms':>10}")
    for name, path in MAPS.items():
        image = np.ascontiguousarray(read_pgm(path) == FREE_PIXEL)
        for method, run in METHODS.items():
            timer = timeit.Timer(lambda: run(image))
            number, _ = timer.autorange()
            number = max(1, int(number * TARGET_S / 0.2))
            runs = [t / number * 1e3 for t in timer.repeat(REPEATS, number)]
            size = f"{image.shape[1]}x{image.shape[0]}"
            line = f"{name:18} {size:>9} {method:12} {min(runs):9.3f} {statistics.median(runs):10.3f}"
            if args.check:
                ours = read_png_mask(args.check / f"{name}.{method}.png")
                line += f"   differing pixels vs rover: {int((ours != run(image)).sum())}"
            print(line, flush=True)


if __name__ == "__main__":
    main()
