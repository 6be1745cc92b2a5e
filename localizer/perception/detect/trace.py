"""What the detector did with each region of a frame: the stage names and the trace."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal, get_args

import numpy as np

from localizer.perception.detect.frame import UInt8Image
from localizer.types import FloatArray

# The stage a region's trace event names, in the order the pipeline reaches them (the
# later a region's last stage, the nearer it came to being a detection):
# the proposer's shape filter (size, elongation, ink_box, solidity, rough_quad,
# quad_fill, loose_shape) and merging (same_object); a candidate handed on; the checks
# and refinement of a candidate (truncated_small, ink, refine1, shape1, refine2, shape2,
# corner_shift, ink_refined, no_text); the end of a found plate (suppressed by an
# overlapping better one, kept as truncated, or detected).
DetectionStage = Literal[
    "size", "elongation", "ink_box", "solidity", "rough_quad", "quad_fill", "loose_shape",
    "same_object", "candidate", "truncated_small", "ink", "refine1", "shape1", "refine2",
    "shape2", "corner_shift", "ink_refined", "no_text", "suppressed", "truncated", "detected",
]
DETECTION_STAGES: tuple[DetectionStage, ...] = get_args(DetectionStage)


@dataclass(slots=True)
class DetectionTrace:
    """What the detector did with each region of one frame: a debugging aid (pass one
    to :meth:`~localizer.perception.detect.PlateDetector.detect`; none is kept otherwise,
    and it changes nothing in the result).

    ``events`` are (stage, quad, detail) in the order they happened: ``quad`` (4, 2)
    full-resolution pixels (a region's bounding box before it has corners), ``stage``
    (:data:`DetectionStage`) the step that dropped it, or ``"candidate"`` when it was
    handed on to the checks, and ``"suppressed"`` / ``"truncated"`` / ``"detected"`` for
    each plate found. A region kept with rough corners says ``"kept rough"`` in its
    detail. ``masks`` holds the proposer's half-resolution candidate masks (the
    hand-written proposer's: ``"coloured"``, ``"white"``)."""

    events: list[tuple[DetectionStage, FloatArray, str]] = field(default_factory=list)
    masks: dict[str, UInt8Image] = field(default_factory=dict)

    def add(self, stage: DetectionStage, quad: FloatArray, detail: str = "") -> None:
        self.events.append((stage, np.asarray(quad, dtype=np.float64).reshape(4, 2), detail))
