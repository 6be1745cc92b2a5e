"""Recognizer training crops as the reader makes them: detector corners, reader rectification.

A sign-image set's own crops are rectified from the plates' true corners; in a run the
recognizer sees crops rectified from the detector's corners (sub-pixel error, part of an
edge face, the reader's margin). :func:`iter_detector_crops` runs the reader's detector
and rectification (:class:`~localizer.perception.reader.ReaderParams`) over a set's
frames and yields, per frame, each whole detection that matches a readable plate (the
evaluation's matching, :func:`localizer.evaluation.perception.match_frame`) and is tall
enough to read, with that plate's true text. No torch.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass

import numpy as np

from localizer.evaluation.perception import match_frame
from localizer.evaluation.perception_rows import PerceptionEvalParams
from localizer.io.signs import SignFrame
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
