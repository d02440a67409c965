#!/usr/bin/env python3
"""Pascal VOC labels → the YOLO labels `rover vision dataset --from` reads.

For every `NAME.xml` (Pascal VOC, as LabelImg, CVAT or Label Studio export
it) in a folder, write `NAME.txt` beside its image: one line
`0 cx cy w h` (normalised) per object whose name is the sensor's class; other
objects are left out (they stay in the image and become negatives if stage
one finds them). Standard library only.

    python3 models/voc_to_yolo.py photos/ --class sensor
"""

import argparse
import pathlib
import sys
import xml.etree.ElementTree as ET


def main():
    a = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    a.add_argument("folder", help="folder with the images and their VOC .xml files")
    a.add_argument("--class", dest="names", action="append", default=None,
                   help="VOC object name of the sensor (repeatable; default: sensor)")
    a.add_argument("--force", action="store_true", help="overwrite existing .txt files")
    args = a.parse_args()
    names = {n.lower() for n in (args.names or ["sensor"])}

    folder = pathlib.Path(args.folder)
    written = objects = 0
    for xml_path in sorted(folder.glob("*.xml")):
        root = ET.parse(xml_path).getroot()
        size = root.find("size")
        w, h = float(size.findtext("width")), float(size.findtext("height"))
        if w <= 0 or h <= 0:
            sys.exit(f"{xml_path}: no image size")
        lines = []
        for obj in root.iter("object"):
            if (obj.findtext("name") or "").strip().lower() not in names:
                continue
            bb = obj.find("bndbox")
            x0, y0, x1, y1 = (float(bb.findtext(k)) for k in ("xmin", "ymin", "xmax", "ymax"))
            # VOC corners are 1-based, inclusive pixels.
            x0, y0 = x0 - 1, y0 - 1
            lines.append(f"0 {(x0 + x1) / 2 / w:.6f} {(y0 + y1) / 2 / h:.6f} {(x1 - x0) / w:.6f} {(y1 - y0) / h:.6f}")
        out = xml_path.with_suffix(".txt")
        if out.exists() and not args.force:
            sys.exit(f"{out} exists (use --force to overwrite)")
        out.write_text("".join(line + "\n" for line in lines))
        written += 1
        objects += len(lines)
    print(f"{folder}: {written} label files, {objects} sensors")


if __name__ == "__main__":
    main()
