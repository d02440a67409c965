#!/usr/bin/env python3
"""GTSAM reference for rover's pose-graph optimiser (dev/benchmark tool only;
never needed by CI or the tests).

    pip install gtsam numpy            # gtsam 4.3.0 on Python 3.11 here
    python3 scripts/gtsam_reference.py tests/fixtures/g2o/w100.g2o.gz
    python3 scripts/gtsam_reference.py GRAPH.g2o --evaluate ROVER_OUT.g2o
    python3 scripts/gtsam_reference.py --convert-toro IN.graph OUT.g2o

Reads a 2D g2o file with gtsam.readG2o, holds the first vertex with a tight
prior (rover holds it fixed), optimises with Levenberg-Marquardt and prints:

* GTSAM's error (0.5 * sum of squared whitened errors) before and after,
* the g2o chi2 (sum e' Omega e, e = t2v(Z^-1 (Xi^-1 Xj))) of the same poses,
  computed here from the file's own edges, so it compares with rover's figure,
* iterations and the wall time of optimize() alone (not the file read).

GTSAM's Pose2 chart is t2v by default, so its error is chi2 / 2; both are
printed so that the same quantity is compared.
"""

import argparse
import gzip
import importlib.metadata
import math
import os
import sys
import tempfile
import time

import gtsam
import numpy as np


def read_text(path):
    opener = gzip.open if path.endswith(".gz") else open
    with opener(path, "rt") as f:
        return f.read()


def plain_copy(path):
    """gtsam.readG2o needs a plain file: unzip a .gz into a temp file."""
    if not path.endswith(".gz"):
        return path, None
    fd, tmp = tempfile.mkstemp(suffix=".g2o")
    with os.fdopen(fd, "w") as f:
        f.write(read_text(path))
    return tmp, tmp


def g2o_edges(text):
    edges = []
    for line in text.splitlines():
        f = line.split()
        if f and f[0] == "EDGE_SE2":
            i, j = int(f[1]), int(f[2])
            dx, dy, dth, i11, i12, i13, i22, i23, i33 = map(float, f[3:12])
            omega = np.array([[i11, i12, i13], [i12, i22, i23], [i13, i23, i33]])
            edges.append((i, j, gtsam.Pose2(dx, dy, dth), omega))
    return edges


def g2o_chi2(edges, values):
    total = 0.0
    for i, j, z, omega in edges:
        d = z.between(values.atPose2(i).between(values.atPose2(j)))
        e = np.array([d.x(), d.y(), d.theta()])
        total += float(e @ omega @ e)
    return total


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("graph", nargs="?", help="2D g2o file (.g2o or .g2o.gz)")
    ap.add_argument("--evaluate", metavar="G2O", help="only score these poses (e.g. rover's output)")
    ap.add_argument("--convert-toro", nargs=2, metavar=("IN", "OUT"),
                    help="convert a TORO .graph (VERTEX2/EDGE2) to g2o with gtsam.load2D/writeG2o")
    ap.add_argument("--max-iterations", type=int, default=100)
    ap.add_argument("--relative-tol", type=float, default=1e-9)
    ap.add_argument("--absolute-tol", type=float, default=1e-12)
    ap.add_argument("--repeat", type=int, default=3, help="time the best of N runs")
    args = ap.parse_args()

    if args.convert_toro:
        src, dst = args.convert_toro
        graph, initial = gtsam.load2D(src)
        gtsam.writeG2o(graph, initial, dst)
        print(f"wrote {dst}: {initial.size()} vertices, {graph.size()} edges")
        return 0
    if not args.graph:
        ap.error("a g2o file is needed")

    text = read_text(args.graph)
    edges = g2o_edges(text)
    plain, tmp = plain_copy(args.graph)
    try:
        graph, initial = gtsam.readG2o(plain, False)
    finally:
        if tmp:
            os.unlink(tmp)

    if args.evaluate:
        eplain, etmp = plain_copy(args.evaluate)
        try:
            _, values = gtsam.readG2o(eplain, False)
        finally:
            if etmp:
                os.unlink(etmp)
        print(f"evaluate {args.evaluate}: gtsam error {graph.error(values):.9g}, "
              f"g2o chi2 {g2o_chi2(edges, values):.9g}")
        return 0

    first = min(initial.keys())
    prior = gtsam.noiseModel.Diagonal.Sigmas(np.array([1e-6, 1e-6, 1e-8]))
    graph.add(gtsam.PriorFactorPose2(first, initial.atPose2(first), prior))

    params = gtsam.LevenbergMarquardtParams()
    params.setMaxIterations(args.max_iterations)
    params.setRelativeErrorTol(args.relative_tol)
    params.setAbsoluteErrorTol(args.absolute_tol)

    best_s = math.inf
    for _ in range(max(1, args.repeat)):
        optimizer = gtsam.LevenbergMarquardtOptimizer(graph, initial, params)
        t0 = time.perf_counter()
        result = optimizer.optimize()
        best_s = min(best_s, time.perf_counter() - t0)
        iterations = optimizer.iterations()

    print(f"graph: {args.graph}: {initial.size()} vertices, {len(edges)} edges")
    print(f"gtsam {importlib.metadata.version('gtsam')} LM: iterations {iterations}, "
          f"time {best_s * 1e3:.2f} ms (best of {args.repeat})")
    print(f"gtsam error   initial {graph.error(initial):.9g}  final {graph.error(result):.9g}")
    print(f"g2o chi2      initial {g2o_chi2(edges, initial):.9g}  final {g2o_chi2(edges, result):.9g}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
