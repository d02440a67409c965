#!/usr/bin/env python3
"""Cut, paste and learn: paste rendered sensor cutouts onto real photographs.

The simulator's worlds are all rover has to train on; pasting its RGBA
sensor cutouts onto real photographs (Dwibedi et al., "Cut, Paste and
Learn", ICCV 2017) gives the detector real backgrounds, real clutter and
real blues around a sensor, without anyone photographing one.

The photographs are those that ship inside Python packages and load
offline: scikit-image's sample data (astronaut, coffee, chelsea, rocket,
coins, the motorcycle stereo pair, …) and scikit-learn's sample images
(china, flower). Nothing is downloaded. Each is cropped at random to 4:3
and resized to 640 × 480.

Each composite gets 1..--max-sensors cutouts, each 8–120 px wide
(log-uniform), slightly rotated, its brightness pulled towards the
background's, its alpha edge feathered; then the whole image is blurred a
little, gets sensor noise and is JPEG re-encoded (saved as PNG). Writes

- OUT/NAME.png and OUT/NAME.txt (YOLO: `0 cx cy w h`, normalised; class 0 = sensor);
- NEG/NAME.png and an empty NEG/NAME.txt: the same background, degraded the
  same way, with no sensor (false detections per image);
- OUT/composites.jsonl: what went into each image.

Then `rover vision dataset --from OUT --out data/composites` (and
`--from NEG --out data/composites-empty`) turns them into crops.

    /work/venv-train/bin/python models/make_composites.py \\
        --cutouts data/sim/cutouts --out data/photos-composite --count 2000 --seed 1
"""

from __future__ import annotations

import argparse
import json
import math
import os
import pathlib

import cv2
import numpy as np

W, H = 640, 480
#: Photographs in scikit-image's package data folder (file names), in the
#: order they are cycled through. Missing ones are skipped.
SKIMAGE_PHOTOS = [
    "astronaut.png", "coffee.png", "chelsea.png", "rocket.jpg", "coins.png", "camera.png",
    "motorcycle_left.png", "motorcycle_right.png", "hubble_deep_field.jpg", "ihc.png",
    "moon.png", "brick.png", "grass.png", "gravel.png", "clock_motion.png", "page.png",
    "text.png", "retina.jpg",
]


def load_photos() -> list[tuple[str, np.ndarray]]:
    """The offline photographs, RGB uint8. Read straight from the packages'
    own data files: no pooch, no network."""
    photos = []
    try:
        import skimage.data

        data_dir = pathlib.Path(os.path.dirname(skimage.data.__file__))
        for name in SKIMAGE_PHOTOS:
            path = data_dir / name
            img = cv2.imread(str(path), cv2.IMREAD_COLOR) if path.is_file() else None
            if img is not None and min(img.shape[:2]) >= 200:
                photos.append((f"skimage:{path.stem}", cv2.cvtColor(img, cv2.COLOR_BGR2RGB)))
    except ImportError:
        pass
    try:
        from sklearn.datasets import load_sample_images

        s = load_sample_images()
        for fname, img in zip(s.filenames, s.images):
            photos.append((f"sklearn:{pathlib.Path(fname).stem}", np.ascontiguousarray(img[..., :3])))
    except ImportError:
        pass
    if not photos:
        raise SystemExit("no photographs: install scikit-image and/or scikit-learn")
    return photos


def load_cutouts(path: pathlib.Path) -> list[tuple[str, np.ndarray]]:
    """RGBA cutouts (a folder of PNGs, or a dataset folder with cutouts/),
    each cropped to its alpha's bounding box."""
    if (path / "cutouts").is_dir():
        path = path / "cutouts"
    out = []
    for p in sorted(path.glob("*.png")):
        img = cv2.imread(str(p), cv2.IMREAD_UNCHANGED)
        if img is None or img.ndim != 3 or img.shape[2] != 4:
            print(f"skipping {p}: not RGBA")
            continue
        rgba = cv2.cvtColor(img, cv2.COLOR_BGRA2RGBA)
        ys, xs = np.nonzero(rgba[..., 3] > 127)
        if len(xs) == 0:
            continue
        out.append((p.name, rgba[ys.min() : ys.max() + 1, xs.min() : xs.max() + 1]))
    if not out:
        raise SystemExit(f"no RGBA cutouts in {path}")
    return out


def background(photo: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A random 4:3 window of the photo (60–100 % of the largest), 640×480, maybe mirrored."""
    h, w = photo.shape[:2]
    ch = min(h, w * 3 / 4) * rng.uniform(0.6, 1.0)
    cw = ch * 4 / 3
    x0, y0 = rng.uniform(0, w - cw), rng.uniform(0, h - ch)
    win = photo[int(y0) : int(y0 + ch), int(x0) : int(x0 + cw)]
    interp = cv2.INTER_AREA if win.shape[1] > W else cv2.INTER_LINEAR
    img = cv2.resize(win, (W, H), interpolation=interp)
    return img[:, ::-1].copy() if rng.random() < 0.5 else img


def luminance(rgb: np.ndarray) -> np.ndarray:
    return rgb[..., 0] * 0.299 + rgb[..., 1] * 0.587 + rgb[..., 2] * 0.114


def prepare_cutout(rgba: np.ndarray, width_px: float, rng: np.random.Generator):
    """Scale a cutout to `width_px`, rotate it a little, feather its alpha.
    Returns float RGB and alpha in 0..1."""
    s = width_px / rgba.shape[1]
    size = (max(1, round(rgba.shape[1] * s)), max(1, round(rgba.shape[0] * s)))
    small = cv2.resize(rgba, size, interpolation=cv2.INTER_AREA if s < 1 else cv2.INTER_LINEAR).astype(np.float32)
    angle = rng.uniform(-15, 15)
    h, w = small.shape[:2]
    m = cv2.getRotationMatrix2D((w / 2, h / 2), angle, 1.0)
    cos, sin = abs(m[0, 0]), abs(m[0, 1])
    nw, nh = int(math.ceil(w * cos + h * sin)) + 2, int(math.ceil(w * sin + h * cos)) + 2
    m[:, 2] += [nw / 2 - w / 2, nh / 2 - h / 2]
    # Premultiplied alpha so the rotated edge does not bleed black.
    pre = np.dstack([small[..., :3] * small[..., 3:4] / 255.0, small[..., 3]])
    rot = cv2.warpAffine(pre, m, (nw, nh), flags=cv2.INTER_LINEAR, borderValue=0)
    alpha = rot[..., 3] / 255.0
    rgb = np.where(alpha[..., None] > 1e-3, rot[..., :3] / np.maximum(alpha[..., None], 1e-3), 0)
    feather = rng.uniform(0.3, 0.9) * max(1.0, width_px / 60)
    alpha = cv2.GaussianBlur(alpha, (0, 0), feather)
    return np.clip(rgb, 0, 255), np.clip(alpha, 0, 1)


def paste(img: np.ndarray, rgb: np.ndarray, alpha: np.ndarray, x: int, y: int, rng: np.random.Generator):
    """Blend a prepared cutout into float image `img` at (x, y), its
    brightness (and a little of its colour cast) pulled towards the
    background around it."""
    h, w = alpha.shape
    region = img[y : y + h, x : x + w]
    # The background around the paste: a window three times its size.
    y0, y1 = max(0, y - h), min(img.shape[0], y + 2 * h)
    x0, x1 = max(0, x - w), min(img.shape[1], x + 2 * w)
    around = img[y0:y1, x0:x1].reshape(-1, 3)
    weight = alpha.reshape(-1)
    l_bg = float(luminance(around).mean())
    l_cut = float((luminance(rgb).reshape(-1) * weight).sum() / max(weight.sum(), 1e-6))
    gain = np.clip((max(l_bg, 1.0) / max(l_cut, 1.0)) ** rng.uniform(0.3, 0.7), 0.55, 1.6)
    cast = np.clip((around.mean(0) + 1) / (around.mean() + 1), 0.8, 1.25) ** rng.uniform(0.0, 0.3)
    fg = np.clip(rgb * gain * cast, 0, 255)
    img[y : y + h, x : x + w] = region * (1 - alpha[..., None]) + fg * alpha[..., None]
    return float(gain)


def degrade(img: np.ndarray, params: dict) -> np.ndarray:
    """Camera-like degradations, from precomputed parameters (so a composite
    and its sensor-free twin get exactly the same)."""
    if params["blur"] > 0:
        img = cv2.GaussianBlur(img, (0, 0), params["blur"])
    noise = np.random.default_rng(params["noise_seed"]).normal(0, params["noise"], img.shape).astype(np.float32)
    u8 = np.clip(img + noise + 0.5, 0, 255).astype(np.uint8)
    ok, enc = cv2.imencode(".jpg", cv2.cvtColor(u8, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, params["jpeg"]])
    return cv2.cvtColor(cv2.imdecode(enc, cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)


#: rover's sensor blue (robots/*.yaml camera.sensor_hsv), OpenCV HSV.
SENSOR_HSV = (np.array([100, 120, 50]), np.array([130, 255, 255]))


def label_mask(rgb: np.ndarray, alpha: np.ndarray, mode: str) -> np.ndarray:
    """The pixels the YOLO box is drawn round: the opaque pixels (`alpha`),
    or only those in the sensor blue (`blue`, the default: the box of the
    housing, without a cable or stud that the cutout may include, as a person
    labelling a photograph would draw it). Falls back to the alpha mask if
    no pixel is blue."""
    opaque = alpha > 0.5
    if mode == "alpha":
        return opaque
    hsv = cv2.cvtColor(rgb.astype(np.uint8), cv2.COLOR_RGB2HSV)
    blue = opaque & (cv2.inRange(hsv, *SENSOR_HSV) > 0)
    return blue if blue.any() else opaque


def overlaps(box, boxes, margin=4):
    x, y, w, h = box
    return any(x < bx + bw + margin and bx < x + w + margin and y < by + bh + margin and by < y + h + margin
               for bx, by, bw, bh in boxes)


def write(path: pathlib.Path, rgb: np.ndarray, labels: list[str]):
    cv2.imwrite(str(path.with_suffix(".png")), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    path.with_suffix(".txt").write_text("".join(line + "\n" for line in labels))


def main():
    a = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    a.add_argument("--cutouts", required=True, help="folder of RGBA sensor PNGs (or a dataset folder with cutouts/)")
    a.add_argument("--out", required=True, help="composites with YOLO labels")
    a.add_argument("--negatives", default=None, help="the same backgrounds with no sensor (default: OUT-empty)")
    a.add_argument("--no-negatives", action="store_true")
    a.add_argument("--count", type=int, default=1000)
    a.add_argument("--seed", type=int, default=0)
    a.add_argument("--max-sensors", type=int, default=3)
    a.add_argument("--min-width", type=float, default=8.0, help="smallest sensor width, px")
    a.add_argument("--max-width", type=float, default=120.0, help="largest sensor width, px")
    a.add_argument("--box", choices=["blue", "alpha"], default="blue",
                   help="YOLO box round the cutout's blue housing (default) or its whole alpha mask")
    args = a.parse_args()
    cv2.setNumThreads(1)

    photos = load_photos()
    cutouts = load_cutouts(pathlib.Path(args.cutouts))
    out = pathlib.Path(args.out)
    neg = None if args.no_negatives else pathlib.Path(args.negatives or f"{str(out).rstrip('/')}-empty")
    out.mkdir(parents=True, exist_ok=True)
    if neg:
        neg.mkdir(parents=True, exist_ok=True)
    print(f"{len(photos)} photographs: {', '.join(n for n, _ in photos)}")
    print(f"{len(cutouts)} cutouts from {args.cutouts}")

    log = []
    for i in range(args.count):
        # One generator per image: image i is the same whatever --count is.
        rng = np.random.default_rng([args.seed, i])
        name = f"{i:06d}"
        photo_name, photo = photos[i % len(photos)]
        bg = background(photo, rng).astype(np.float32)
        params = {"blur": float(rng.uniform(0.3, 1.0)) if rng.random() < 0.5 else 0.0,
                  "noise": float(rng.uniform(0.0, 4.0)), "noise_seed": int(rng.integers(2**31)),
                  "jpeg": int(rng.integers(55, 96))}
        img = bg.copy()
        boxes, labels, pasted = [], [], []
        for _ in range(int(rng.integers(1, args.max_sensors + 1))):
            cut_name, rgba = cutouts[int(rng.integers(len(cutouts)))]
            width = math.exp(rng.uniform(math.log(args.min_width), math.log(args.max_width)))
            rgb, alpha = prepare_cutout(rgba, width, rng)
            h, w = alpha.shape
            if w >= W or h >= H:
                continue
            body = label_mask(rgb, alpha, args.box)
            for _try in range(20):
                x, y = int(rng.integers(0, W - w)), int(rng.integers(0, H - h))
                ys, xs = np.nonzero(body)
                if len(xs) == 0:
                    break
                box = [x + int(xs.min()), y + int(ys.min()), int(xs.max() - xs.min() + 1), int(ys.max() - ys.min() + 1)]
                if not overlaps(box, boxes):
                    gain = paste(img, rgb, alpha, x, y, rng)
                    boxes.append(box)
                    bx, by, bw, bh = box
                    labels.append(f"0 {(bx + bw / 2) / W:.6f} {(by + bh / 2) / H:.6f} {bw / W:.6f} {bh / H:.6f}")
                    pasted.append({"cutout": cut_name, "box_px": box, "width_px": round(width, 1), "gain": round(gain, 3)})
                    break
        write(out / name, degrade(img, params), labels)
        if neg:
            write(neg / name, degrade(bg, params), [])
        log.append({"image": f"{name}.png", "photo": photo_name, "sensors": pasted, **params})
    (out / "composites.jsonl").write_text("".join(json.dumps(r) + "\n" for r in log))
    n = sum(len(r["sensors"]) for r in log)
    print(f"wrote {args.count} composites ({n} sensors) to {out}" + (f", {args.count} sensor-free twins to {neg}" if neg else ""))


if __name__ == "__main__":
    main()
