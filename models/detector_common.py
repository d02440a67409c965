"""Shared by train_detector.py and evaluate_detector.py: reading the dataset
folders `rover vision dataset` writes, and the detector's metrics.

A dataset folder holds

- `crops/NNNNNN.png`: 64 × 64 RGB crops, one per stage-one blob;
- `manifest.jsonl`: one line per crop (`crop`, `world`, `frame`, `label`,
  `kind`, `distance_m`, `box_px`, `split`);
- `frames.jsonl`: one line per frame, with every visible sensor and the
  manifest line (`crop_index`) of the blob stage one found for it, or null.

Only numpy, OpenCV and (for scoring) onnxruntime: no torch here, so the
evaluation runs without the training stack.
"""

from __future__ import annotations

import json
import math
import pathlib
from dataclasses import dataclass, field

import cv2
import numpy as np

#: The classifier's input side, pixels (rover's `vision::CROP_PX`).
CROP_PX = 64
#: The crop window: this many times the blob box's larger side, at least
#: CROP_MIN_SIDE_PX (rover's `CROP_CONTEXT`, `CROP_MIN_SIDE_PX`).
CROP_CONTEXT = 2.0
CROP_MIN_SIDE_PX = 24.0

#: Distance bands for precision and recall, metres, [lo, hi).
BANDS = [("0–1 m", 0.0, 1.0), ("1–2 m", 1.0, 2.0), ("2–4 m", 2.0, 4.0), ("≥ 4 m", 4.0, math.inf)]
UNKNOWN_BAND = "unknown distance"
ALL_BAND = "all"


@dataclass
class Dataset:
    """One or more dataset folders, pooled. Crop `i` of folder `d` is
    `records[offsets[d] + i]`; frames keep their folder's number."""

    dirs: list[pathlib.Path]
    records: list[dict] = field(default_factory=list)  # manifest lines, + "dataset"
    frames: list[dict] = field(default_factory=list)  # frames.jsonl lines, + "dataset"
    offsets: list[int] = field(default_factory=list)

    def indices(self, split: str) -> np.ndarray:
        """Crop indices of a split ("all" for every crop)."""
        return np.array(
            [i for i, r in enumerate(self.records) if split == "all" or r["split"] == split], dtype=np.int64
        )

    def labels(self) -> np.ndarray:
        return np.array([int(r["label"]) for r in self.records], dtype=np.int64)


def read_jsonl(path: pathlib.Path) -> list[dict]:
    with open(path, encoding="utf-8") as f:
        return [json.loads(line) for line in f if line.strip()]


def load_dataset(dirs) -> Dataset:
    """Read the manifests (and frames.jsonl, where present) of dataset folders."""
    ds = Dataset(dirs=[pathlib.Path(d) for d in dirs])
    for d_index, d in enumerate(ds.dirs):
        manifest = d / "manifest.jsonl"
        if not manifest.is_file():
            raise SystemExit(f"{d}: no manifest.jsonl (is it a `rover vision dataset` folder?)")
        ds.offsets.append(len(ds.records))
        for r in read_jsonl(manifest):
            r["dataset"] = d_index
            ds.records.append(r)
        frames = d / "frames.jsonl"
        for f in read_jsonl(frames) if frames.is_file() else []:
            f["dataset"] = d_index
            ds.frames.append(f)
    return ds


def load_crops(ds: Dataset, indices=None) -> np.ndarray:
    """The crops as uint8 RGB, N × 64 × 64 × 3 (all of them, or `indices`)."""
    indices = range(len(ds.records)) if indices is None else indices
    out = np.zeros((len(indices), CROP_PX, CROP_PX, 3), dtype=np.uint8)
    for k, i in enumerate(indices):
        r = ds.records[i]
        path = ds.dirs[r["dataset"]] / r["crop"]
        bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if bgr is None:
            raise SystemExit(f"{path}: cannot read the crop")
        if bgr.shape[:2] != (CROP_PX, CROP_PX):
            raise SystemExit(f"{path}: {bgr.shape[1]}×{bgr.shape[0]}, expected {CROP_PX}×{CROP_PX}")
        out[k] = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
    return out


def to_input(crops_u8: np.ndarray) -> np.ndarray:
    """uint8 N×64×64×3 RGB → the model's input, float32 N×3×64×64 in 0..1
    (as rover's `vision::to_tensor`)."""
    return np.ascontiguousarray(crops_u8.transpose(0, 3, 1, 2), dtype=np.float32) / np.float32(255.0)


# ---------------------------------------------------------------- ONNX Runtime


def ort_session(model_path, threads: int = 1):
    """A CPU ONNX Runtime session with `threads` intra-op threads, sequential."""
    import onnxruntime as ort

    so = ort.SessionOptions()
    so.intra_op_num_threads = threads
    so.inter_op_num_threads = 1
    so.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    return ort.InferenceSession(str(model_path), sess_options=so, providers=["CPUExecutionProvider"])


def ort_scores(session, crops_u8: np.ndarray, batch: int = 64) -> np.ndarray:
    """Scores of uint8 crops through an ONNX session: `crops` → `score`."""
    out = []
    for s in range(0, len(crops_u8), batch):
        out.append(session.run(["score"], {"crops": to_input(crops_u8[s : s + batch])})[0])
    return np.concatenate(out) if out else np.zeros(0, np.float32)


# ---------------------------------------------------------------- metrics


def ratio(num, den):
    return None if den == 0 else num / den


def band_of(distance_m) -> str:
    if distance_m is None:
        return UNKNOWN_BAND
    for name, lo, hi in BANDS:
        if lo <= distance_m < hi:
            return name
    return BANDS[0][0] if distance_m < 0 else BANDS[-1][0]


def roc_auc(labels: np.ndarray, scores: np.ndarray):
    """Area under the ROC curve (Mann–Whitney, ties count half); None with one class."""
    pos, neg = scores[labels == 1], scores[labels == 0]
    if len(pos) == 0 or len(neg) == 0:
        return None
    order = np.argsort(np.concatenate([pos, neg]), kind="mergesort")
    allv = np.concatenate([pos, neg])[order]
    ranks = np.empty(len(allv))
    # Average ranks over ties.
    i = 0
    while i < len(allv):
        j = i
        while j + 1 < len(allv) and allv[j + 1] == allv[i]:
            j += 1
        ranks[i : j + 1] = (i + j) / 2 + 1
        i = j + 1
    r = np.empty(len(allv))
    r[order] = ranks
    return float((r[: len(pos)].sum() - len(pos) * (len(pos) + 1) / 2) / (len(pos) * len(neg)))


def average_precision(labels: np.ndarray, scores: np.ndarray):
    """Area under the precision–recall curve (step-wise, as sklearn's)."""
    n_pos = int(labels.sum())
    if n_pos == 0:
        return None
    order = np.argsort(-scores, kind="mergesort")
    y = labels[order]
    tp = np.cumsum(y)
    precision = tp / np.arange(1, len(y) + 1)
    return float((precision * y).sum() / n_pos)


def crop_metrics(labels: np.ndarray, scores: np.ndarray, threshold: float) -> dict:
    """Crop-level precision, recall, F1 at a threshold, AUC and AP."""
    pred = scores >= threshold
    tp = int((pred & (labels == 1)).sum())
    fp = int((pred & (labels == 0)).sum())
    fn = int((~pred & (labels == 1)).sum())
    p, r = ratio(tp, tp + fp), ratio(tp, tp + fn)
    f1 = None if not p or not r else 2 * p * r / (p + r)
    return {
        "crops": int(len(labels)),
        "sensor_crops": int(labels.sum()),
        "true_positives": tp,
        "false_positives": fp,
        "false_negatives": fn,
        "precision": p,
        "recall": r,
        "f1": f1,
        "auc": roc_auc(labels, scores),
        "average_precision": average_precision(labels, scores),
    }


def pick_threshold(labels: np.ndarray, scores: np.ndarray, min_precision=None) -> float:
    """The threshold to ship, from validation crops: the one with the best F1,
    or (with `min_precision`) the one with the most recall among those whose
    precision reaches it. Candidates are midpoints between neighbouring
    distinct scores, so no validation score lies exactly on the threshold."""
    scores = np.asarray(scores, dtype=np.float64)
    s = np.unique(scores)
    if len(s) < 2 or labels.sum() == 0:
        return 0.5
    candidates = np.concatenate([[s[0] - 1e-6], (s[1:] + s[:-1]) / 2])
    pos, neg = np.sort(scores[labels == 1]), np.sort(scores[labels == 0])
    tp = len(pos) - np.searchsorted(pos, candidates, side="left")  # scores >= t
    fp = len(neg) - np.searchsorted(neg, candidates, side="left")
    precision = np.where(tp + fp > 0, tp / np.maximum(tp + fp, 1), 0.0)
    recall = tp / len(pos)
    if min_precision is None:
        f1 = np.where(precision + recall > 0, 2 * precision * recall / np.maximum(precision + recall, 1e-12), 0.0)
        return float(candidates[int(np.argmax(f1))])  # first maximum: the lowest such threshold
    ok = precision >= min_precision
    if not ok.any():  # no threshold reaches it: the strictest one
        return float(candidates[-1])
    # Most recall at the required precision; among equals, the highest threshold.
    best = np.flatnonzero(ok & (recall == recall[ok].max()))
    return float(candidates[best[-1]])


def detector_metrics(ds: Dataset, scores: np.ndarray, threshold: float, split: str = "test", min_visible: float = 0.0) -> dict:
    """The detector's metrics on a split, with stage one included.

    - Recall per distance band: every visible sensor of frames.jsonl in the
      split (visible_fraction ≥ min_visible); one is found when stage one
      cut a crop for it (`crop_index`) and that crop scores ≥ threshold. A
      sensor stage one missed is a miss.
    - Precision per band: of the crops scoring ≥ threshold, the share that
      are sensors; a crop's band is its `distance_m` (crops without one
      count in "unknown distance" and "all" only).
    - False detections per image: positive non-sensor crops per frame, over
      all frames of the split and over its frames with no sensor at all.
    - Per-kind false-positive rate: of each distractor kind's crops, the
      share that score ≥ threshold.

    `scores` holds one score per crop of `ds` (NaN where not scored)."""
    idx = ds.indices(split)
    labels = ds.labels()
    positive = scores >= threshold

    names = [b[0] for b in BANDS] + [UNKNOWN_BAND, ALL_BAND]
    bands = {n: {"band": n, "sensors": 0, "stage_one_found": 0, "found": 0, "positives": 0, "true_positives": 0} for n in names}

    frames = [f for f in ds.frames if split == "all" or f.get("split") == split]
    for f in frames:
        for s in f.get("sensors", []):
            if (s.get("visible_fraction") if s.get("visible_fraction") is not None else 1.0) < min_visible:
                continue
            ci = s.get("crop_index")
            found_1 = ci is not None
            found = found_1 and bool(positive[ds.offsets[f["dataset"]] + ci])
            for n in (band_of(s.get("distance_m")), ALL_BAND):
                bands[n]["sensors"] += 1
                bands[n]["stage_one_found"] += int(found_1)
                bands[n]["found"] += int(found)
    for i in idx:
        if not positive[i]:
            continue
        r = ds.records[i]
        for n in (band_of(r.get("distance_m")), ALL_BAND):
            bands[n]["positives"] += 1
            bands[n]["true_positives"] += int(labels[i] == 1)
    for b in bands.values():
        b["recall"] = ratio(b["found"], b["sensors"])
        b["stage_one_recall"] = ratio(b["stage_one_found"], b["sensors"])
        b["precision"] = ratio(b["true_positives"], b["positives"])
    band_list = [bands[n] for n in names if n != UNKNOWN_BAND or bands[n]["sensors"] or bands[n]["positives"]]

    # False detections per image.
    fp_per_frame = {}
    for i in idx:
        if positive[i] and labels[i] == 0:
            r = ds.records[i]
            key = (r["dataset"], r["world"], r["frame"])
            fp_per_frame[key] = fp_per_frame.get(key, 0) + 1
    free = [f for f in frames if not f.get("sensors")]
    fd_all = sum(fp_per_frame.get((f["dataset"], f["world"], f["frame"]), 0) for f in frames)
    fd_free = sum(fp_per_frame.get((f["dataset"], f["world"], f["frame"]), 0) for f in free)
    images = {
        "frames": len(frames),
        "false_detections": fd_all,
        "false_detections_per_image": ratio(fd_all, len(frames)),
        "sensor_free_frames": len(free),
        "false_detections_on_sensor_free": fd_free,
        "false_detections_per_sensor_free_image": ratio(fd_free, len(free)),
        "sensor_free_frames_with_a_false_detection": sum(
            1 for f in free if fp_per_frame.get((f["dataset"], f["world"], f["frame"]), 0)
        ),
    }

    kinds = {}
    for i in idx:
        if labels[i] == 1:
            continue
        k = kinds.setdefault(ds.records[i].get("kind", "other"), {"crops": 0, "false_positives": 0})
        k["crops"] += 1
        k["false_positives"] += int(positive[i])
    for k in kinds.values():
        k["false_positive_rate"] = ratio(k["false_positives"], k["crops"])

    return {
        "split": split,
        "threshold": float(threshold),
        "crops": crop_metrics(labels[idx], scores[idx], threshold) if len(idx) else None,
        "bands": band_list,
        "images": images,
        "distractor_kinds": dict(sorted(kinds.items())),
    }


def fmt(v, pct=True):
    if v is None:
        return "–"
    if isinstance(v, float):
        return f"{100 * v:.1f} %" if pct else f"{v:.3f}"
    return str(v)


def markdown(m: dict, title: str = "") -> str:
    """The metrics of detector_metrics() as Markdown tables."""
    out = [f"### {title}" if title else "", f"Split `{m['split']}`, threshold {m['threshold']:.4f}.", ""]
    out += [
        "| distance | visible sensors | stage one found | recall | positive crops | precision |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for b in m["bands"]:
        out.append(
            f"| {b['band']} | {b['sensors']} | {fmt(b['stage_one_recall'])} | {fmt(b['recall'])} "
            f"| {b['positives']} | {fmt(b['precision'])} |"
        )
    c = m["crops"]
    if c:
        out += [
            "",
            f"Crops: {c['crops']} ({c['sensor_crops']} sensor); crop-level precision {fmt(c['precision'])}, "
            f"recall {fmt(c['recall'])}, F1 {fmt(c['f1'], False)}, ROC AUC {fmt(c['auc'], False)}, "
            f"AP {fmt(c['average_precision'], False)}.",
        ]
    im = m["images"]
    out += [
        "",
        "| images | count | false detections | per image |",
        "|---|---:|---:|---:|",
        f"| all frames | {im['frames']} | {im['false_detections']} | {fmt(im['false_detections_per_image'], False)} |",
        f"| sensor-free frames | {im['sensor_free_frames']} | {im['false_detections_on_sensor_free']} "
        f"| {fmt(im['false_detections_per_sensor_free_image'], False)} |",
    ]
    if m["distractor_kinds"]:
        out += ["", "| distractor kind | crops | false positives | FP rate |", "|---|---:|---:|---:|"]
        for k, v in m["distractor_kinds"].items():
            out.append(f"| {k} | {v['crops']} | {v['false_positives']} | {fmt(v['false_positive_rate'])} |")
    return "\n".join(out).lstrip("\n") + "\n"
