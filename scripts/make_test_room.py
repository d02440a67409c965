#!/usr/bin/env python3
"""Writes maps/test-room.pgm + .yaml: the seed's empty 10 m x 10 m room
(DESIGN.md §3, issue 5), with 0.2 m walls, for the LQR test course.

Same conventions as make_plant_map.py: 0.05 m/px, origin [-0.5, -0.5, 0],
free 254, occupied 0, unknown 205, map_saver layout.
"""

import os

RESOLUTION_M = 0.05
ORIGIN_M = -0.5
SIZE_PX = 220
FREE, OCCUPIED, UNKNOWN = 254, 0, 205


def write_bundle(name, creator, cell):
    """maps/NAME.pgm + NAME.yaml from `cell(x_m, y_m)` (a grey value) at each
    pixel centre; `creator` goes into the PGM comment."""
    out = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "maps")
    rows = []
    for row in range(SIZE_PX):
        y = ORIGIN_M + (SIZE_PX - 1 - row + 0.5) * RESOLUTION_M
        rows.append(bytes(cell(ORIGIN_M + (col + 0.5) * RESOLUTION_M, y) for col in range(SIZE_PX)))
    header = b"P5\n# CREATOR: %s 0.050 m/pix\n%d %d\n255\n" % (creator.encode(), SIZE_PX, SIZE_PX)
    with open(os.path.join(out, name + ".pgm"), "wb") as f:
        f.write(header + b"".join(rows))
    with open(os.path.join(out, name + ".yaml"), "w") as f:
        f.write(
            "image: %s.pgm\nmode: trinary\nresolution: 0.05\norigin: [-0.5, -0.5, 0]\n"
            "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n" % name
        )


def cell(x, y):
    outer = -0.2 <= x <= 10.2 and -0.2 <= y <= 10.2
    inner = 0.0 <= x <= 10.0 and 0.0 <= y <= 10.0
    return FREE if inner else OCCUPIED if outer else UNKNOWN


def main():
    write_bundle("test-room", "scripts/make_test_room.py", cell)


if __name__ == "__main__":
    main()
