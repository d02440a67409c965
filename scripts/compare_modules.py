#!/usr/bin/env python3
"""Run example missions with each implementation of a module slot, side by
side, on the same seeds, and print one table.

    scripts/compare_modules.py [--rover target/release/rover] [--seeds 1,2,3,4,7]

It copies missions/, maps/ and robots/ into a temporary workspace, appends a
`modules:` section to robots/nexus-2wd.yaml for each choice, and reads each
run's report.json. Nothing in the repository is changed.
"""

import argparse
import json
import pathlib
import shutil
import statistics
import subprocess
import tempfile

ROOT = pathlib.Path(__file__).resolve().parent.parent

# (mission, slot, implementations)
COMPARISONS = [
    ("missions/test-course.mis", "follower", ["lqr", "pure-pursuit"]),
    ("missions/route.mis", "planner", ["roadmap", "grid"]),
]


def run(rover, ws, mission, seed):
    out = ws / "runs"
    if out.exists():
        shutil.rmtree(out)
    subprocess.run(
        [rover, "exec", mission, "--seed", str(seed), "--out", str(out)],
        cwd=ws,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        check=False,
    )
    (report,) = out.glob("*/report.json")
    return json.loads(report.read_text())


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--rover", default=str(ROOT / "target/release/rover"))
    ap.add_argument("--seeds", default="1,2,3,4,7")
    args = ap.parse_args()
    seeds = [int(s) for s in args.seeds.split(",")]
    rover = str(pathlib.Path(args.rover).resolve())
    profile = (ROOT / "robots/nexus-2wd.yaml").read_text()
    with tempfile.TemporaryDirectory() as tmp:
        ws = pathlib.Path(tmp)
        for d in ["missions", "maps", "robots"]:
            shutil.copytree(ROOT / d, ws / d)
        print(
            f"{'mission':<26} {'module':<22} {'ok':>5} {'distance m':>11} {'time s':>8}"
            f" {'max xte m (mean / worst)':>25} {'max pose err m':>15} {'collisions':>10}"
        )
        for mission, slot, kinds in COMPARISONS:
            for kind in kinds:
                (ws / "robots/nexus-2wd.yaml").write_text(
                    f"{profile}modules:\n  {slot}: {kind}\n"
                )
                reps = [run(rover, ws, mission, s) for s in seeds]
                ok = sum(r["outcome"] == "succeeded" for r in reps)
                xte = [r["max_cross_track_error_m"] for r in reps]
                pose = [r["max_position_error_m"] or 0.0 for r in reps]
                print(
                    f"{pathlib.Path(mission).name:<26} {slot + ' ' + kind:<22} {ok:>2}/{len(reps):<2}"
                    f" {statistics.mean(r['distance_m'] for r in reps):>11.1f}"
                    f" {statistics.mean(r['sim_time_s'] for r in reps):>8.1f}"
                    f" {statistics.mean(xte):>12.3f} / {max(xte):<10.3f}"
                    f" {max(pose):>15.3f}"
                    f" {sum(r['collisions'] for r in reps):>10}"
                )
        print(f"seeds {seeds}; means over seeds except 'worst' and the pose error (max)")


if __name__ == "__main__":
    main()
