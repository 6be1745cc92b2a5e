"""Recognizer training crops as the reader makes them: detector corners, reader rectification.

    .venv/bin/python tools/make_detector_crops.py SIGNS_DIR OUT [--split train] [--force]

Runs :func:`localizer.training.detector_crops.iter_detector_crops` over SIGNS_DIR's frames
and writes the crops with their plates' true texts as ``OUT/rec_<split>.txt`` +
``OUT/crops/<split>/``: a folder ``tools/train_crnn.py train`` reads like a ``minesim
signs`` one. Train splits only: crops of the held-out set would leak into training.
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

import cv2
from tqdm import tqdm

from localizer.errors import DatasetError
from localizer.io.signs import read_sign_set
from localizer.training.detector_crops import iter_detector_crops


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("signs_dir", type=Path, help="a 'minesim signs' output folder")
    parser.add_argument("out", type=Path)
    parser.add_argument("--split", default="train")
    parser.add_argument("--force", action="store_true")
    args = parser.parse_args(argv)
    if args.split == "test":
        parser.error("refusing --split test: held-out crops must not be trained on")
    if args.out.exists() and not args.force:
        parser.error(f"{args.out} exists; pass --force to replace it")
    tmp = args.out.with_name(args.out.name + ".tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    (tmp / "crops" / args.split).mkdir(parents=True)
    lines = []
    try:
        frames = read_sign_set(args.signs_dir, args.split).frames()
        for crop in iter_detector_crops(tqdm(frames, unit=" frames")):
            rel = f"crops/{args.split}/{crop.name}.png"
            cv2.imwrite(str(tmp / rel), cv2.cvtColor(crop.image, cv2.COLOR_RGB2BGR))
            lines.append(f"{rel}\t{crop.text}")
    except DatasetError as err:
        shutil.rmtree(tmp, ignore_errors=True)
        print(f"error: {err}", file=sys.stderr)
        return 1
    (tmp / f"rec_{args.split}.txt").write_text("\n".join(lines) + "\n", encoding="utf-8")
    if args.out.exists():
        shutil.rmtree(args.out)
    tmp.rename(args.out)
    print(f"{len(lines)} crops -> {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
