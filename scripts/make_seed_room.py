#!/usr/bin/env python3
"""Writes maps/seed-room.pgm + .yaml: a 10 m x 10 m room like the one the
seed mapped (DESIGN.md §3 row 4, issue 5): the thesis's requirement is a
room up to 10 m x 10 m, and its test ran "in rooms, and round a pillar".
The thesis publishes no floor plan (its ground truth was measured by hand
and never given in numbers), so this layout is ours: a pillar, a closed
door in a recess, a workbench, shelving, a machine and a cupboard corner,
the things a workshop room holds. Unlike `test-room`, it is not
symmetric, so global localization has a right answer.

    y=10 +--------[shelving]-----------+
         |                  [machine]  |
   bench |                             |
         |             []  pillar      |
         |                             | radiator
         |                       [cupb]|
    y=0  +-door---------------------+--+
        x=0                           x=10

Same grid and writer as make_test_room.py (0.05 m/px, origin
[-0.5, -0.5, 0], map_saver layout).
"""

from make_test_room import FREE, OCCUPIED, UNKNOWN, write_bundle

OUTER = (-0.2, 10.2, -0.2, 10.2)
INNER = (0.0, 10.0, 0.0, 10.0)
# Free space cut into the walls: the door, closed, 0.1 m into the wall.
RECESSES = [("door", (1.0, 1.9, -0.1, 0.0))]
# Solid to the lidar's 12.5 cm scan plane (x0, x1, y0, y1).
BLOCKS = [
    ("pillar", (5.75, 6.25, 4.25, 4.75)),
    ("workbench", (0.0, 0.8, 5.5, 8.0)),
    ("shelving", (3.0, 6.0, 9.6, 10.0)),
    ("machine", (7.5, 9.0, 7.0, 8.0)),
    ("cupboard", (8.8, 10.0, 0.0, 1.2)),
    ("radiator", (9.85, 10.0, 3.0, 5.0)),
]


def inside(box, x, y):
    x0, x1, y0, y1 = box
    return x0 <= x <= x1 and y0 <= y <= y1


def cell(x, y):
    if any(inside(b, x, y) for _, b in RECESSES):
        return FREE
    if inside(INNER, x, y):
        return OCCUPIED if any(inside(b, x, y) for _, b in BLOCKS) else FREE
    return OCCUPIED if inside(OUTER, x, y) else UNKNOWN


def main():
    write_bundle("seed-room", "scripts/make_seed_room.py", cell)


if __name__ == "__main__":
    main()
