"""Recognizer training crops as the reader makes them: detector corners, reader rectification.

    .venv/bin/python tools/make_detector_crops.py SIGNS_DIR OUT [--split train] [--force]

:func:`localizer.training.detector_crops.write_detector_crops` over SIGNS_DIR's frames:
writes OUT (whole or not at all) as ``OUT/rec_<split>.txt`` + ``OUT/crops/<split>/``, a
folder ``tools/train_crnn.py train`` reads like a ``minesim signs`` one, and prints the
number of crops. Train splits only: crops of the held-out set would leak into training.
A progress bar goes to stderr.

Exit status 0; 2 for refused arguments (``--split test``, an existing OUT without
``--force``); 1 with one ``error:`` line for a malformed or missing set or a failed write.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from tqdm import tqdm

from localizer.errors import DatasetError
from localizer.training.detector_crops import write_detector_crops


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
    try:
        with tqdm(unit=" frames", delay=1.0) as bar:  # no bar for an immediate error
            n = write_detector_crops(args.signs_dir, args.out, args.split, force=args.force,
                                     on_frame=lambda: bar.update(1))
    except DatasetError as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    print(f"{n} crops -> {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
