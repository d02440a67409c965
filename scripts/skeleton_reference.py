#!/usr/bin/env python3
"""Reference skeletons for tests/skeleton.rs, from scikit-image.

For every test image this writes, under tests/fixtures/skeleton/:

    NAME.input.png        the binary image (255 = foreground, 0 = background)
    NAME.zhang.png        skimage.morphology.skeletonize(image)            (255 = skeleton)
    NAME.lee.png          skimage.morphology.skeletonize(image, method="lee")
    NAME.medial_axis.png  skimage.morphology.medial_axis(image, rng=MEDIAL_AXIS_SEED)
    NAME.medial_d2.txt    (small hand-made images only) the squared distance
                          medial_axis(..., return_distance=True) returns, one
                          row per line; squared so that it is an exact integer

and numpy_rng.txt, permutations from numpy.random.default_rng(seed), which pin
rover's port of numpy's PCG64 (medial_axis breaks ties in that order).

Why a fixed seed: medial_axis orders pixels by distance, then cornerness, then
a random permutation from `np.random.default_rng(rng)`. Its default rng=None
seeds from OS entropy, so two calls on the same image can differ wherever
pixels tie. Rover takes the seed as an argument (`medial_axis(.., seed)`) and
reproduces numpy's generator; both sides use MEDIAL_AXIS_SEED = 0 here.

Re-run (deterministic: same files byte for byte):

    python3 -m venv /tmp/skvenv && /tmp/skvenv/bin/pip install scikit-image
    /tmp/skvenv/bin/python scripts/skeleton_reference.py

Made with scikit-image 0.26.0, scipy 1.17.1, numpy 2.4.6. The PNGs are written
by the tiny encoder below (stdlib zlib, level 9), so the only non-stdlib
dependencies are numpy, scipy and scikit-image.

The real maps: free space (grey 254) is the foreground. Fixtures are crops so
that the folder stays small (< 100 KB); plant.pgm (220 x 220) is used whole.
"""

import pathlib
import struct
import sys
import zlib

import numpy as np
import scipy
import skimage
from scipy import ndimage as ndi
from skimage.morphology import medial_axis, skeletonize

MEDIAL_AXIS_SEED = 0
FREE_PIXEL = 254
# Squared distances are written only for images at most this many pixels a side.
DISTANCE_MAX_SIDE_PX = 48

ROOT = pathlib.Path(__file__).resolve().parent.parent
OUT = ROOT / "tests" / "fixtures" / "skeleton"
ROS_MAPS = ROOT / "tests" / "data" / "ros_maps"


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
    if fields[0] != b"P5" or int(fields[3]) > 255:
        sys.exit(f"{path}: not an 8-bit P5 PGM")
    width, height = int(fields[1]), int(fields[2])
    i += 1  # the single whitespace byte after maxval
    return np.frombuffer(data[i : i + width * height], np.uint8).reshape(height, width)


def write_png(path, mask):
    """A boolean array as an 8-bit greyscale PNG, 255 where true."""
    rows, cols = mask.shape
    pixels = np.where(mask, 255, 0).astype(np.uint8)
    raw = b"".join(b"\x00" + pixels[r].tobytes() for r in range(rows))

    def chunk(kind, body):
        crc = zlib.crc32(kind + body) & 0xFFFFFFFF
        return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", crc)

    header = struct.pack(">IIBBBBB", cols, rows, 8, 0, 0, 0, 0)
    png = (
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", header)
        + chunk(b"IDAT", zlib.compress(raw, 9))
        + chunk(b"IEND", b"")
    )
    path.write_bytes(png)


def hand_made():
    """Small shapes, each picked for a case the algorithms treat specially."""
    shapes = {}

    rect = np.zeros((16, 28), bool)
    rect[2:14, 3:25] = True
    shapes["rectangle"] = rect

    # Foreground touching the image edge: skimage pads Zhang and Lee with
    # background, and the distance transform sees only in-image background.
    edge = np.zeros((12, 20), bool)
    edge[0:9, 0:20] = True
    shapes["rectangle_at_edge"] = edge

    ell = np.zeros((30, 24), bool)
    ell[2:28, 3:10] = True
    ell[21:28, 3:22] = True
    shapes["l_shape"] = ell

    r, c = np.mgrid[0:41, 0:41]
    d2 = (r - 20) ** 2 + (c - 20) ** 2
    shapes["ring"] = (d2 <= 18**2) & (d2 >= 9**2)

    noise = np.random.default_rng(7).random((48, 48))
    shapes["noise_blobs"] = ndi.gaussian_filter(noise, 2.0) > 0.5
    shapes["noise_pixels"] = np.random.default_rng(11).random((40, 40)) > 0.45

    diag = np.zeros((24, 24), bool)
    for k in range(2, 22):
        diag[k, k - 1 : k + 1] = True
    shapes["thin_diagonal"] = diag

    line = np.zeros((9, 30), bool)
    line[4, 2:28] = True
    shapes["line_1px"] = line
    shapes["column_1px"] = np.ones((17, 1), bool)
    shapes["row_1px"] = np.ones((1, 13), bool)

    shapes["empty"] = np.zeros((16, 16), bool)
    # No background at all: scipy's distance transform then measures to the
    # point one row above the top-left pixel (see medial_axis.rs).
    shapes["full"] = np.ones((16, 20), bool)
    shapes["full_2x2"] = np.ones((2, 2), bool)
    shapes["single_pixel"] = np.ones((1, 1), bool)

    blocks = np.zeros((20, 20), bool)
    blocks[2:6, 2:6] = True
    blocks[8:18, 8:10] = True
    blocks[3, 12:18] = True
    blocks[12:14, 13:19] = True
    shapes["blocks"] = blocks
    return shapes


def real_maps():
    """Free space of the real maps, cropped to keep the fixtures small."""
    depot = read_pgm(ROS_MAPS / "nav2_depot" / "depot.pgm") == FREE_PIXEL
    world = read_pgm(ROS_MAPS / "turtlebot3_world" / "map.pgm") == FREE_PIXEL
    plant = read_pgm(ROOT / "maps" / "plant.pgm") == FREE_PIXEL
    return {
        "depot_west": depot[0:160, 0:200],
        "depot_east": depot[140:300, 400:600],
        "turtlebot3_world": world[128:238, 138:256],
        "plant": plant,
    }


def write_rng_fixture(path):
    """`seed n: permutation` lines from numpy's default_rng(seed).permutation(n)."""
    lines = []
    for seed, n in [(0, 10), (0, 1), (1, 2), (12345, 100), (2**40 + 7, 50), (2**64 - 1, 40)]:
        perm = np.random.default_rng(seed).permutation(np.arange(n))
        lines.append(f"{seed} {n}: " + " ".join(str(v) for v in perm))
    path.write_text("\n".join(lines) + "\n")


def main():
    OUT.mkdir(parents=True, exist_ok=True)
    for old in OUT.iterdir():
        old.unlink()
    images = {**hand_made(), **real_maps()}
    for name, image in images.items():
        write_png(OUT / f"{name}.input.png", image)
        write_png(OUT / f"{name}.zhang.png", skeletonize(image))
        write_png(OUT / f"{name}.lee.png", skeletonize(image, method="lee"))
        skel, dist = medial_axis(image, return_distance=True, rng=MEDIAL_AXIS_SEED)
        write_png(OUT / f"{name}.medial_axis.png", skel)
        if max(image.shape) <= DISTANCE_MAX_SIDE_PX:
            d2 = np.rint(dist * dist).astype(np.int64)
            assert np.array_equal(np.sqrt(d2.astype(np.float64)), dist), name
            rows = "\n".join(" ".join(str(v) for v in row) for row in d2)
            (OUT / f"{name}.medial_d2.txt").write_text(rows + "\n")
        print(f"{name:20} {image.shape[1]:4} x {image.shape[0]:<4} {int(image.sum()):6} foreground")
    write_rng_fixture(OUT / "numpy_rng.txt")
    total = sum(p.stat().st_size for p in OUT.iterdir())
    print(f"skimage {skimage.__version__}, scipy {scipy.__version__}, numpy {np.__version__}")
    print(f"{len(images)} images, {total} bytes in {OUT.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
