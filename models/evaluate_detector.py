#!/usr/bin/env python3
"""Evaluate rover's sensor detector (stage one + the ONNX stage two) on a
dataset folder from `rover vision dataset`.

On one split (default "test"):

- recall per distance band (0–1, 1–2, 2–4, ≥ 4 m, all) over every visible
  sensor of frames.jsonl — a sensor stage one missed counts as a miss —
  beside stage one's own recall;
- precision per band over the crops the model calls positive;
- false detections per image, over all frames and over the frames that hold
  no sensor (a folder of photographs with no sensor in them, run through
  `rover vision dataset --from`, is all such frames: use `--split all`);
- the false-positive rate of each distractor kind;
- the model's speed on ONNX Runtime, CPU, one thread, per batch of crops.

Prints Markdown; `--json OUT` writes the numbers. Needs only numpy,
opencv-python-headless and onnxruntime (no torch).

    /work/venv-train/bin/python models/evaluate_detector.py \\
        --model models/sensor-detector.onnx --data data/sim --json eval-sim.json
"""

from __future__ import annotations

import argparse
import json
import pathlib
import platform
import sys
import time

import numpy as np

import detector_common as dc


def time_batches(session, crops_u8: np.ndarray, sizes, seconds: float) -> list[dict]:
    """Median wall time of one `session.run` per batch size (one thread),
    over repeated runs of about `seconds` each, after a warm-up."""
    out = []
    rng = np.random.default_rng(0)
    for b in sizes:
        if len(crops_u8) == 0:
            break
        idx = rng.choice(len(crops_u8), size=b, replace=len(crops_u8) < b)
        x = dc.to_input(crops_u8[idx])
        for _ in range(3):
            session.run(["score"], {"crops": x})
        times = []
        t_end = time.perf_counter() + seconds
        while time.perf_counter() < t_end or len(times) < 5:
            t = time.perf_counter()
            session.run(["score"], {"crops": x})
            times.append(time.perf_counter() - t)
        med = float(np.median(times))
        out.append({"batch": b, "runs": len(times), "median_ms": 1e3 * med, "p90_ms": 1e3 * float(np.percentile(times, 90)),
                    "per_crop_ms": 1e3 * med / b})
    return out


def main():
    a = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    a.add_argument("--model", default="models/sensor-detector.onnx")
    a.add_argument("--data", nargs="+", required=True, metavar="DIR", help="dataset folder(s), pooled")
    a.add_argument("--split", default="test", choices=["train", "val", "test", "all"])
    a.add_argument("--threshold", type=float, default=None, help="default: the model card's (MODEL.json)")
    a.add_argument("--min-visible", type=float, default=0.0,
                   help="count only sensors at least this visible (visible_fraction) in recall")
    a.add_argument("--json", metavar="OUT", help="write the metrics here")
    a.add_argument("--batch", type=int, default=64, help="batch size for scoring")
    a.add_argument("--timing-batches", default="1,4,16,64", help="batch sizes to time, comma-separated ('' for none)")
    a.add_argument("--timing-seconds", type=float, default=2.0, help="time spent on each timed batch size")
    args = a.parse_args()

    model = pathlib.Path(args.model)
    threshold, card = args.threshold, {}
    card_path = model.with_suffix(".json")
    if card_path.is_file():
        card = json.loads(card_path.read_text(encoding="utf-8"))
    if threshold is None:
        if "threshold" not in card:
            raise SystemExit(f"no --threshold and no threshold in {card_path}")
        threshold = float(card["threshold"])

    ds = dc.load_dataset(args.data)
    idx = ds.indices(args.split)
    if len(idx) == 0 and not ds.frames:
        raise SystemExit(f"no crops and no frames in split {args.split!r}")
    crops = dc.load_crops(ds, idx)
    session = dc.ort_session(model, threads=1)

    t = time.perf_counter()
    scores = np.full(len(ds.records), np.nan, dtype=np.float32)
    scores[idx] = dc.ort_scores(session, crops, batch=args.batch)
    scoring_s = time.perf_counter() - t

    metrics = dc.detector_metrics(ds, scores, threshold, args.split, args.min_visible)
    sizes = [int(s) for s in args.timing_batches.split(",") if s.strip()]
    timing = time_batches(session, crops, sizes, args.timing_seconds)

    title = f"{model.name} on {', '.join(str(d) for d in ds.dirs)}"
    print(dc.markdown(metrics, title))
    if timing:
        print("| batch | median ms | p90 ms | ms per crop |")
        print("|---:|---:|---:|---:|")
        for r in timing:
            print(f"| {r['batch']} | {r['median_ms']:.2f} | {r['p90_ms']:.2f} | {r['per_crop_ms']:.3f} |")
        print(f"\nONNX Runtime, CPU, 1 thread ({platform.processor() or platform.machine()}); "
              f"{len(idx)} crops scored in {scoring_s:.2f} s at batch {args.batch}.")

    if args.json:
        import onnxruntime

        out = {
            "model": str(model),
            "model_sha256": card.get("sha256"),
            "datasets": [str(d) for d in ds.dirs],
            **metrics,
            "min_visible": args.min_visible,
            "timing": {"runtime": f"onnxruntime {onnxruntime.__version__} CPU", "threads": 1,
                       "machine": platform.machine(), "batches": timing},
        }
        pathlib.Path(args.json).write_text(json.dumps(out, indent=2, ensure_ascii=False) + "\n", encoding="utf-8")
        print(f"wrote {args.json}", file=sys.stderr)


if __name__ == "__main__":
    main()
