"""Recognizer training crops as the reader makes them: detector corners, reader rectification.

    .venv/bin/python tools/make_detector_crops.py SIGNS_DIR OUT [--split train] [--force]

The crops ``minesim signs`` writes are rectified from the plates' true corners. In a run
the recognizer sees crops rectified from the detector's corners (sub-pixel error, part of
an edge face, the reader's margin): a model trained only on the former reads the latter
worse. This runs the reader's detector and rectification over SIGNS_DIR's frames, keeps
the detections that match a readable plate (IoU >= 0.5, ``tools/eval_perception.py``'s
matching) and writes them with the plate's true text as ``OUT/rec_<split>.txt`` +
``OUT/crops/<split>/`` — a folder ``tools/train_crnn.py train`` reads like a ``minesim
signs`` one. Use train splits only: crops of the held-out set would leak into training.
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

import cv2
from tqdm import tqdm

sys.path.insert(0, str(Path(__file__).resolve().parent))
from eval_perception import iter_frames, match_frame

from localizer.perception.detect import PlateDetector
from localizer.perception.reader import ReaderParams
from localizer.perception.rectify import rectify_plate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("signs_dir", type=Path, help="a 'minesim signs' output folder")
    parser.add_argument("out", type=Path)
    parser.add_argument("--split", default="train")
    parser.add_argument("--force", action="store_true")
    args = parser.parse_args()
    if args.split == "test":
        raise SystemExit("refusing --split test: held-out crops must not be trained on")
    if args.out.exists() and not args.force:
        raise SystemExit(f"{args.out} exists; pass --force to replace it")
    params = ReaderParams()
    detector = PlateDetector(params.detector)
    tmp = args.out.with_name(args.out.name + ".tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    (tmp / "crops" / args.split).mkdir(parents=True)
    lines = []
    frames = iter_frames(args.signs_dir, args.split)
    for frame in tqdm(frames, unit=" frames"):
        result = detector.detect(frame.image, (frame.camera.width_px, frame.camera.height_px))
        whole = tuple(d for d in result.detections if not d.truncated)
        matching = match_frame(frame, whole)  # type: ignore[arg-type]  # corners_px only
        for j, i in matching.observation_of_plate.items():
            plate = frame.plates[j]
            if not plate.readable or whole[i].height_px < params.min_read_height_px:
                continue
            crop = rectify_plate(frame.image, whole[i].corners_px, frame.camera.K, params.rectify)
            rel = f"crops/{args.split}/{frame.frame_id}_{j}.png"
            cv2.imwrite(str(tmp / rel), cv2.cvtColor(crop, cv2.COLOR_RGB2BGR))
            lines.append(f"{rel}\t{plate.text}")
    (tmp / f"rec_{args.split}.txt").write_text("\n".join(lines) + "\n", encoding="utf-8")
    if args.out.exists():
        shutil.rmtree(args.out)
    tmp.rename(args.out)
    print(f"{len(lines)} crops -> {args.out}")


if __name__ == "__main__":
    main()
