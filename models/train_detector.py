#!/usr/bin/env python3
"""Train rover's sensor detector, stage two: crop → "is it a sensor?".

Reads one or more dataset folders written by `rover vision dataset`, trains
torchvision's MobileNetV2 (width 0.5, one output, no pretrained weights) on
the crops of split "train" with crop-level domain randomisation, picks the
epoch and the threshold on split "val", reports on split "test" only, and
exports an ONNX model

    crops [N, 3, 64, 64] float32, RGB / 255, NCHW  →  score [N] float32, probability

with the normalisation and the sigmoid inside the graph, so rover feeds it
exactly `vision::to_tensor` of its crops. Writes the model's card
(threshold, input, set sizes, validation and test metrics) beside it as JSON.

    /work/venv-train/bin/python models/train_detector.py \\
        --data data/sim data/mine --out models/sensor-detector.onnx \\
        --epochs 20 --batch 128 --threshold-from val

Training needs torch, torchvision, onnx, onnxruntime and opencv-python-headless
(`pip install torch torchvision onnx onnxruntime opencv-python-headless`);
rover itself needs none of them at run time.
"""

from __future__ import annotations

import argparse
import copy
import datetime
import hashlib
import inspect
import json
import math
import os
import pathlib
import random
import sys
import time
import warnings
from collections import Counter

# OpenMP threads that sleep when idle instead of spinning: on a small
# machine shared with other work (a cargo build), spinning torch threads
# made training several times slower. Set before torch is imported.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import cv2
import numpy as np
import onnx
import onnxruntime
import torch
import torchvision
from torch import nn

import detector_common as dc


# ---------------------------------------------------------------- augmentation


def augment(crop: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Domain randomisation of one uint8 RGB 64×64 crop, on the ways a real
    camera's crop differs from a rendered one. Every draw comes from `rng`,
    so an (epoch, crop) pair always gets the same augmentation.

    Hue moves by at most ±4 OpenCV units (±8°): stage one only passes
    H 100..130, so a sensor shifted out of the blue would be a crop rover
    never sees."""
    img = crop
    px = dc.CROP_PX

    # Small shift and scale: stage one's box is not always tight or centred.
    if rng.random() < 0.7:
        s = rng.uniform(0.9, 1.1)
        a = np.deg2rad(rng.uniform(-5, 5))
        tx, ty = rng.uniform(-3, 3, size=2)
        c = px / 2
        m = np.array(
            [[s * np.cos(a), -s * np.sin(a), 0], [s * np.sin(a), s * np.cos(a), 0]], dtype=np.float64
        )
        m[:, 2] = [c + tx, c + ty] - m[:, :2] @ [c, c]
        img = cv2.warpAffine(img, m, (px, px), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    if rng.random() < 0.5:
        img = img[:, ::-1]

    # Hue (small), then saturation.
    if rng.random() < 0.8:
        hsv = cv2.cvtColor(np.ascontiguousarray(img), cv2.COLOR_RGB2HSV).astype(np.int16)
        hsv[..., 0] = (hsv[..., 0] + int(rng.integers(-4, 5))) % 180
        hsv[..., 1] = np.clip(hsv[..., 1] * rng.uniform(0.8, 1.15), 0, 255)
        img = cv2.cvtColor(hsv.astype(np.uint8), cv2.COLOR_HSV2RGB)

    # Brightness, contrast, white balance.
    f = img.astype(np.float32)
    if rng.random() < 0.9:
        mean = f.mean()
        f = (f - mean) * rng.uniform(0.7, 1.3) + mean  # contrast
        f *= rng.uniform(0.65, 1.35)  # brightness (exposure)
        f *= rng.uniform(0.9, 1.1, size=3).astype(np.float32)  # white balance, per channel
    # Defocus / motion-free blur.
    if rng.random() < 0.3:
        f = cv2.GaussianBlur(f, (0, 0), rng.uniform(0.3, 1.2))
    # Sensor noise.
    if rng.random() < 0.5:
        f += rng.normal(0.0, rng.uniform(1.0, 6.0), size=f.shape).astype(np.float32)
    img = np.clip(f + 0.5, 0, 255).astype(np.uint8)
    # JPEG re-encode: real frames come through a compressed stream.
    if rng.random() < 0.4:
        ok, enc = cv2.imencode(".jpg", img[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, int(rng.integers(40, 96))])
        if ok:
            img = cv2.imdecode(enc, cv2.IMREAD_COLOR)[..., ::-1]
    return np.ascontiguousarray(img)


# ---------------------------------------------------------------- model


def build_model():
    """torchvision's MobileNetV2, width 0.5, one logit, random init; wrapped
    so the exported graph takes RGB/255 and returns a probability."""

    class SensorDetector(nn.Module):
        # ImageNet statistics: the usual MobileNetV2 input normalisation.
        # (No pretrained weights are used; any fixed affine map would do.)
        MEAN = (0.485, 0.456, 0.406)
        STD = (0.229, 0.224, 0.225)

        def __init__(self):
            super().__init__()
            self.net = torchvision.models.mobilenet_v2(weights=None, width_mult=0.5, num_classes=1)
            self.register_buffer("mean", torch.tensor(self.MEAN).view(1, 3, 1, 1))
            self.register_buffer("std", torch.tensor(self.STD).view(1, 3, 1, 1))

        def logits(self, crops):
            """crops: N×3×64×64 in 0..1 → N logits."""
            return self.net((crops - self.mean) / self.std).squeeze(1)

        def forward(self, crops):
            return torch.sigmoid(self.logits(crops))

    return SensorDetector()


class CropSet:
    """Training crops, augmented per (epoch, index) from a seeded generator."""

    def __init__(self, crops: np.ndarray, labels: np.ndarray, seed: int, augmenting: bool):
        self.crops, self.labels, self.seed, self.augmenting = crops, labels, seed, augmenting
        self.epoch = 0

    def __len__(self):
        return len(self.crops)

    def __getitem__(self, i):
        c = self.crops[i]
        if self.augmenting:
            c = augment(c, np.random.default_rng([self.seed, self.epoch, int(i)]))
        x = torch.from_numpy(c.transpose(2, 0, 1).astype(np.float32) / 255.0)
        return x, torch.tensor(float(self.labels[i]))


def torch_scores(model, crops_u8: np.ndarray, batch: int = 256) -> np.ndarray:
    model.eval()
    out = []
    with torch.no_grad():
        for s in range(0, len(crops_u8), batch):
            out.append(model(torch.from_numpy(dc.to_input(crops_u8[s : s + batch]))).numpy())
    return np.concatenate(out) if out else np.zeros(0, np.float32)


def bce_sum(scores: np.ndarray, labels: np.ndarray, w_pos: float, w_neg: float) -> float:
    """The class-weighted loss on scored crops, per crop (for logging)."""
    p = np.clip(scores.astype(np.float64), 1e-7, 1 - 1e-7)
    w = np.where(labels == 1, w_pos, w_neg)
    return float(-(w * (labels * np.log(p) + (1 - labels) * np.log(1 - p))).mean())


# ---------------------------------------------------------------- export


def export_onnx(model, path: pathlib.Path, opset: int, exporter: str = "torchscript"):
    """torch.onnx.export with a dynamic batch axis: crops [N,3,64,64] → score [N].

    Default: the TorchScript exporter (dynamo=False). In torch 2.15 the
    dynamo exporter also works for this model, but it writes the weights to a
    separate PATH.data file by default and takes ~30 s; the TorchScript one
    gives a single self-contained file. `--exporter dynamo` (or a torch that
    has dropped the TorchScript exporter) uses dynamo, weights inline."""
    model.eval()
    dummy = torch.zeros(2, 3, dc.CROP_PX, dc.CROP_PX)
    common = dict(input_names=["crops"], output_names=["score"], opset_version=opset)
    params = inspect.signature(torch.onnx.export).parameters
    if exporter == "torchscript":
        kwargs = dict(common, dynamic_axes={"crops": {0: "N"}, "score": {0: "N"}}, do_constant_folding=True)
        if "dynamo" in params:
            kwargs["dynamo"] = False
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # the TorchScript exporter's deprecation notice
                torch.onnx.export(model, (dummy,), str(path), **kwargs)
        except Exception as e:  # noqa: BLE001 — a torch without it: fall back
            if "dynamo" not in params:
                raise
            print(f"TorchScript ONNX export failed ({type(e).__name__}: {e}); using the dynamo exporter")
            exporter = "dynamo"
    if exporter == "dynamo":
        kwargs = dict(common, dynamo=True, dynamic_shapes={"crops": {0: torch.export.Dim("N", min=1, max=65536)}})
        if "external_data" in params:
            kwargs["external_data"] = False
        torch.onnx.export(model, (dummy,), str(path), **kwargs)
    onnx.checker.check_model(onnx.load(str(path)))
    return exporter


def verify_onnx(model, path: pathlib.Path, crops_u8: np.ndarray, tol: float = 1e-4) -> dict:
    """ONNX Runtime (CPU) against torch on the same crops, in batches of 1,
    7 and all of them (the batch axis is dynamic)."""
    sess = dc.ort_session(path, threads=1)
    inp, out = sess.get_inputs()[0], sess.get_outputs()[0]
    if inp.name != "crops" or out.name != "score":
        raise SystemExit(f"{path}: graph is {inp.name} → {out.name}, expected crops → score")
    ref = torch_scores(model, crops_u8)
    worst = 0.0
    for batch in (1, 7, max(1, len(crops_u8))):
        got = dc.ort_scores(sess, crops_u8, batch=batch)
        if got.shape != ref.shape:
            raise SystemExit(f"ONNX output shape {got.shape} != torch {ref.shape}")
        worst = max(worst, float(np.abs(got - ref).max()))
    if worst > tol:
        raise SystemExit(f"ONNX and torch differ by {worst:.2e} > {tol:.0e} on {len(crops_u8)} crops")
    return {"crops": int(len(crops_u8)), "max_abs_diff": worst, "tolerance": tol,
            "input": [inp.name, [str(d) for d in inp.shape], inp.type],
            "output": [out.name, [str(d) for d in out.shape], out.type]}


# ---------------------------------------------------------------- main


def parse_args():
    a = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    a.add_argument("--data", nargs="+", required=True, metavar="DIR", help="dataset folders from `rover vision dataset`")
    a.add_argument("--out", default="models/sensor-detector.onnx", help="the ONNX model; its card goes beside it as .json")
    a.add_argument("--epochs", type=int, default=20)
    a.add_argument("--batch", type=int, default=128)
    a.add_argument("--lr", type=float, default=2e-3, help="peak AdamW learning rate (cosine schedule, warm-up)")
    a.add_argument("--weight-decay", type=float, default=1e-4)
    a.add_argument("--threshold-from", default="val", metavar="val|NUMBER",
                   help="'val': the threshold with the best F1 on the val crops (or see --min-precision); or a fixed number")
    a.add_argument("--min-precision", type=float, default=None,
                   help="with --threshold-from val: the threshold with the most val recall at this val precision")
    a.add_argument("--seed", type=int, default=0)
    a.add_argument("--threads", type=int, default=2, help="torch CPU threads")
    a.add_argument("--workers", type=int, default=0, help="DataLoader worker processes for augmentation")
    a.add_argument("--no-augment", action="store_true", help="train on the crops as they are (for comparison)")
    a.add_argument("--opset", type=int, default=17, help="ONNX opset (≥ 13; dynamo needs ≥ 18)")
    a.add_argument("--exporter", choices=["torchscript", "dynamo"], default="torchscript", help="torch.onnx exporter")
    a.add_argument("--max-crops", type=int, default=None, help="use at most this many training crops (quick runs)")
    return a.parse_args()


def class_weights(labels: np.ndarray):
    """Per-crop loss weights giving both classes equal total weight."""
    n, n_pos = len(labels), int(labels.sum())
    n_neg = n - n_pos
    if n_pos == 0 or n_neg == 0:
        raise SystemExit(f"the training split needs both classes: {n_pos} sensor crops, {n_neg} others")
    return n / (2 * n_pos), n / (2 * n_neg)


def sizes(ds: dc.Dataset) -> dict:
    """Crop counts per split and kind, per dataset folder."""
    out = {}
    for split in ("train", "val", "test"):
        rs = [r for r in ds.records if r["split"] == split]
        out[split] = {
            "crops": len(rs),
            "sensor": sum(int(r["label"]) for r in rs),
            "not_sensor": sum(1 - int(r["label"]) for r in rs),
            "kinds": dict(sorted(Counter(r.get("kind", "?") for r in rs).items())),
            "frames": sum(1 for f in ds.frames if f.get("split") == split),
            "per_dataset": {str(ds.dirs[d]): sum(1 for r in rs if r["dataset"] == d) for d in range(len(ds.dirs))},
        }
    return out


def main():
    args = parse_args()
    torch.set_num_threads(args.threads)
    cv2.setNumThreads(1)
    random.seed(args.seed)
    np.random.seed(args.seed)
    torch.manual_seed(args.seed)
    torch.use_deterministic_algorithms(True, warn_only=True)

    out = pathlib.Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    card_path = out.with_suffix(".json")

    # ---- data
    t0 = time.time()
    ds = dc.load_dataset(args.data)
    labels = ds.labels()
    tr, va, te = (ds.indices(s) for s in ("train", "val", "test"))
    if args.max_crops and len(tr) > args.max_crops:
        tr = np.sort(np.random.default_rng(args.seed).choice(tr, args.max_crops, replace=False))
    for name, idx in (("train", tr), ("val", va), ("test", te)):
        if len(idx) == 0:
            raise SystemExit(f"no crops in split {name!r} of {', '.join(args.data)}")
    crops = {name: dc.load_crops(ds, idx) for name, idx in (("train", tr), ("val", va), ("test", te))}
    y = {"train": labels[tr], "val": labels[va], "test": labels[te]}
    print(f"data: {len(tr)} train ({int(y['train'].sum())} sensor), {len(va)} val ({int(y['val'].sum())}), "
          f"{len(te)} test ({int(y['test'].sum())}) crops from {len(args.data)} folder(s), read in {time.time() - t0:.1f} s")
    w_pos, w_neg = class_weights(y["train"])

    # ---- model, optimiser, schedule
    model = build_model()
    train_set = CropSet(crops["train"], y["train"], args.seed, augmenting=not args.no_augment)
    gen = torch.Generator().manual_seed(args.seed)
    # Workers are started afresh each epoch (not persistent) so they see
    # train_set.epoch; augmentation is seeded per (epoch, crop), so the
    # result does not depend on --workers.
    loader = torch.utils.data.DataLoader(
        train_set, batch_size=args.batch, shuffle=True, generator=gen, drop_last=len(tr) > args.batch,
        num_workers=args.workers,
    )
    steps = max(1, args.epochs * len(loader))
    warmup = max(1, min(steps // 20, 500))
    opt = torch.optim.AdamW(model.parameters(), lr=args.lr, weight_decay=args.weight_decay)
    sched = torch.optim.lr_scheduler.LambdaLR(
        opt, lambda s: (s + 1) / warmup if s < warmup else 0.5 * (1 + math.cos(math.pi * (s - warmup) / max(1, steps - warmup)))
    )
    loss_fn = nn.BCEWithLogitsLoss(reduction="none")

    # ---- train; keep the epoch with the best val average precision
    best = None
    history = []
    for epoch in range(1, args.epochs + 1):
        train_set.epoch = epoch
        model.train()
        t_epoch = time.time()
        total, n = 0.0, 0
        for xb, yb in loader:
            logits = model.logits(xb)
            w = torch.where(yb > 0.5, torch.tensor(w_pos), torch.tensor(w_neg))
            loss = (loss_fn(logits, yb) * w).mean()
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            sched.step()
            total += float(loss.detach()) * len(yb)
            n += len(yb)
        train_s = time.time() - t_epoch
        s_val = torch_scores(model, crops["val"])
        m_val = dc.crop_metrics(y["val"], s_val, 0.5)
        rec = {
            "epoch": epoch,
            "train_loss": total / max(1, n),
            "val_loss": bce_sum(s_val, y["val"], w_pos, w_neg),
            "val_ap": m_val["average_precision"],
            "val_auc": m_val["auc"],
            "train_s": train_s,
            "epoch_s": time.time() - t_epoch,
        }
        history.append(rec)
        per_30k = train_s / max(1, n) * 30000
        print(f"epoch {epoch}/{args.epochs}: loss {rec['train_loss']:.4f}, val loss {rec['val_loss']:.4f}, "
              f"val AP {dc.fmt(rec['val_ap'], False)}, AUC {dc.fmt(rec['val_auc'], False)}; "
              f"{train_s:.1f} s train ({n / train_s:.0f} crops/s, ≈ {per_30k / 60:.1f} min per 30k crops) "
              f"+ {rec['epoch_s'] - train_s:.1f} s val", flush=True)
        key = (rec["val_ap"] or 0.0, -rec["val_loss"])
        if best is None or key > best[0]:
            best = (key, epoch, copy.deepcopy(model.state_dict()))
    model.load_state_dict(best[2])
    model.eval()
    best_epoch = best[1]
    print(f"kept epoch {best_epoch} (best val AP)")

    # ---- threshold from val
    s_val = torch_scores(model, crops["val"])
    if args.threshold_from == "val":
        threshold = dc.pick_threshold(y["val"], s_val, args.min_precision)
        how = "val F1" if args.min_precision is None else f"val recall at precision ≥ {args.min_precision}"
    else:
        threshold, how = float(args.threshold_from), "fixed"
    print(f"threshold {threshold:.4f} ({how})")

    # ---- export, verify, and report on test with the exported model
    exporter = export_onnx(model, out, args.opset, args.exporter)
    verify = verify_onnx(model, out, crops["test"][:512])
    print(f"ONNX: {out} ({out.stat().st_size / 1e6:.1f} MB), onnxruntime vs torch max |Δ| = {verify['max_abs_diff']:.2e} "
          f"on {verify['crops']} test crops")
    sess = dc.ort_session(out, threads=args.threads)
    scores = np.full(len(ds.records), np.nan, dtype=np.float32)
    scores[va] = dc.ort_scores(sess, crops["val"])
    scores[te] = dc.ort_scores(sess, crops["test"])
    val_metrics = dc.detector_metrics(ds, scores, threshold, "val")
    test_metrics = dc.detector_metrics(ds, scores, threshold, "test")
    per_dataset = {}
    if len(ds.dirs) > 1:
        for d in range(len(ds.dirs)):
            sub = dc.load_dataset([ds.dirs[d]])
            o = ds.offsets[d]
            per_dataset[str(ds.dirs[d])] = dc.detector_metrics(sub, scores[o : o + len(sub.records)], threshold, "test")
    print()
    print(dc.markdown(test_metrics, "Test (all folders)"))
    for name, m in per_dataset.items():
        print(dc.markdown(m, f"Test: {name}"))

    # ---- the model's card
    card = {
        "model": out.name,
        "sha256": hashlib.sha256(out.read_bytes()).hexdigest(),
        "architecture": "torchvision mobilenet_v2(weights=None, width_mult=0.5, num_classes=1) + ImageNet normalisation + sigmoid",
        "threshold": threshold,
        "threshold_from": how,
        "input": {
            "name": "crops", "shape": ["N", 3, dc.CROP_PX, dc.CROP_PX], "dtype": "float32",
            "values": "RGB / 255 in 0..1, NCHW (rover's vision::to_tensor)",
            "crop": {"px": dc.CROP_PX, "context": dc.CROP_CONTEXT, "min_side_px": dc.CROP_MIN_SIDE_PX},
        },
        "output": {"name": "score", "shape": ["N"], "dtype": "float32", "values": "probability that the crop is a sensor"},
        "opset": args.opset,
        "exporter": exporter,
        "datasets": [str(d) for d in ds.dirs],
        "sizes": sizes(ds),
        "training": {
            "epochs": args.epochs, "kept_epoch": best_epoch, "batch": args.batch, "lr": args.lr,
            "weight_decay": args.weight_decay, "seed": args.seed, "augment": not args.no_augment,
            "class_weights": {"sensor": w_pos, "not_sensor": w_neg}, "max_crops": args.max_crops,
            "threads": args.threads, "history": history,
        },
        "val": val_metrics,
        "test": test_metrics,
        "test_per_dataset": per_dataset,
        "onnx_check": verify,
        "versions": {"python": sys.version.split()[0], "torch": torch.__version__, "torchvision": torchvision.__version__,
                     "onnxruntime": onnxruntime.__version__, "opencv": cv2.__version__, "numpy": np.__version__},
        "created": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
    }
    card_path.write_text(json.dumps(card, indent=2, ensure_ascii=False) + "\n", encoding="utf-8")
    print(f"wrote {out} and {card_path}")


if __name__ == "__main__":
    main()
