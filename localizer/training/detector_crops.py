"""Recognizer training crops as the reader makes them: detector corners, reader rectification.

A sign-image set's own crops are rectified from the plates' true corners; in a run the
recognizer sees crops rectified from the detector's corners (sub-pixel error, part of an
edge face, the reader's margin). :func:`iter_detector_crops` runs the reader's detector
and rectification (:class:`~localizer.perception.reader.ReaderParams`) over a set's
frames and yields, per frame, each whole detection that matches a readable plate (the
evaluation's matching, :func:`localizer.evaluation.perception.match_frame`) and is tall
enough to read, with that plate's true text. :func:`write_detector_crops` writes them as
a crops folder that :func:`~localizer.training.crnn_train.read_training_crops` reads like
a sign-image set's: ``OUT/rec_<split>.txt`` (``crops/<split>/<name>.png<TAB>text`` per
line) and ``OUT/crops/<split>/<name>.png``. No torch.
"""

from __future__ import annotations

import shutil
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from localizer.errors import DatasetError
from localizer.evaluation.perception import match_frame
from localizer.evaluation.perception_rows import PerceptionEvalParams
from localizer.io.signs import SignFrame, read_sign_set
from localizer.perception.detect import PlateDetector
from localizer.perception.reader import ReaderParams
from localizer.perception.rectify import rectify_plate


@dataclass(frozen=True, eq=False)
class DetectorCrop:
    name: str  # "<frame id>_<plate index in the frame>"
    text: str  # the plate's true text
    image: np.ndarray  # (H, W, 3) uint8 RGB, the reader's rectification


def iter_detector_crops(frames: Iterable[SignFrame], reader: ReaderParams | None = None,
                        iou_match: float = PerceptionEvalParams().iou_match
                        ) -> Iterator[DetectorCrop]:
    """The crops of each frame in turn, in the order the matching paired them."""
    reader = reader or ReaderParams()
    detector = PlateDetector(reader.detector)
    for frame in frames:
        result = detector.detect(frame.image, (frame.camera.width_px, frame.camera.height_px))
        whole = tuple(d for d in result.detections if not d.truncated)
        matching = match_frame(frame.plates, whole, iou_match)
        for j, i in matching.observation_of_plate.items():
            plate = frame.plates[j]
            if not plate.readable or whole[i].height_px < reader.min_read_height_px:
                continue
            crop = rectify_plate(frame.image, whole[i].corners_px, frame.camera.K,
                                 reader.rectify)
            yield DetectorCrop(f"{frame.frame_id}_{j}", plate.text, crop)


def _write_png(path: Path, rgb: np.ndarray) -> None:
    try:
        ok = cv2.imwrite(str(path), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    except cv2.error as err:
        raise DatasetError(f"{path}: cannot write the crop ({err})") from err
    if not ok:
        raise DatasetError(f"{path}: cannot write the crop")


def write_crop_folder(crops: Iterable[DetectorCrop], out: str | Path, split: str,
                      force: bool = False) -> int:
    """Write ``crops`` as the crops folder ``out`` (the module docstring's layout; crops
    in the order given) and return how many. The folder is written under a temporary
    sibling name, then renamed into place, so ``out`` is either whole or as it was: any
    error (DatasetError naming the file that could not be written, or one raised while
    ``crops`` is iterated) removes the temporary folder. An existing ``out`` is replaced
    with ``force``, else FileExistsError."""
    out = Path(out)
    if out.exists() and not force:
        raise FileExistsError(f"{out} exists (force replaces it)")
    tmp = out.with_name(out.name + ".tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    (tmp / "crops" / split).mkdir(parents=True)
    lines = []
    try:
        for crop in crops:
            rel = f"crops/{split}/{crop.name}.png"
            _write_png(tmp / rel, crop.image)
            lines.append(f"{rel}\t{crop.text}")
        (tmp / f"rec_{split}.txt").write_text("\n".join(lines) + "\n", encoding="utf-8")
        if out.exists():
            shutil.rmtree(out)
        tmp.rename(out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return len(lines)


def write_detector_crops(signs_dir: str | Path, out: str | Path, split: str = "train", *,
                         force: bool = False, reader: ReaderParams | None = None,
                         on_frame: Callable[[], None] | None = None) -> int:
    """:func:`iter_detector_crops` over ``signs_dir``'s ``split`` frames, written by
    :func:`write_crop_folder` to ``out``; returns the number of crops. ``on_frame`` is
    called after each frame. Refuses (ValueError) the ``test`` split: held-out crops must
    not be trained on. DatasetError from the set's reader or a failed write."""
    if split == "test":
        raise ValueError("refusing the test split: held-out crops must not be trained on")
    frames = read_sign_set(signs_dir, split).frames()

    def counted() -> Iterator[SignFrame]:
        for frame in frames:
            yield frame
            if on_frame is not None:
                on_frame()

    return write_crop_folder(iter_detector_crops(counted(), reader), out, split, force)
