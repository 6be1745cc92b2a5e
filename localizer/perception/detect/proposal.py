"""The contract between candidate proposal and refinement: :class:`PlateProposer`."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

from localizer.perception.detect.frame import FramePlanes
from localizer.perception.detect.params import DetectorParams
from localizer.perception.detect.trace import DetectionTrace
from localizer.types import FloatArray


@dataclass(frozen=True, slots=True)
class PlateCandidate:
    """A region that may be a plate, as the checks and edge refinement take it.

    ``quad_px``: (4, 2) float64 rough corners [px, full resolution, OpenCV's pixel
    convention], top-left, top-right, bottom-right, bottom-left as read, convex; each
    edge within refinement's reach of the plate's (``DetectorParams.outward_search`` /
    ``inward_search`` × the quad's height, within their pixel bounds), and the quad's
    inside covering the plate's text (the text tests read it).
    ``truncated``: the region is cut by the image border, so ``quad_px`` may be part of a
    plate; where the quad also comes within ``border_margin_px`` of the image border the
    plate is reported truncated, unrefined (never fed to PnP).
    ``plate_rgb``: (3,) float64 the plate's background colour, RGB 0-255 (the colour
    crossings of edge refinement seek it); None: the edges cannot be refined and the
    plate, if it passes the text tests, is reported with its rough corners.
    ``white``: a white plate (dark text on low chroma: the ink tests), else a coloured
    one (text of any colour: the marks test)."""

    quad_px: FloatArray
    truncated: bool
    plate_rgb: FloatArray | None
    white: bool


@dataclass(frozen=True, slots=True)
class Proposal:
    """What a proposer found in a frame: ``candidates`` in the order they are to be
    checked, at most one per object; or ``unusable`` (non-empty: why the frame holds no
    scene to look at, e.g. most of it looks like plate) and no candidates."""

    candidates: tuple[PlateCandidate, ...] = ()
    unusable: str = ""


class PlateProposer(Protocol):
    """Proposes the regions of a frame that may be plates, for
    :class:`~localizer.perception.detect.PlateDetector` to check, refine and report.

    ``propose(frame, params, trace)`` takes a frame that passed the input checks
    (:class:`~localizer.perception.detect.frame.FramePlanes`: the full-resolution RGB
    frame and its half-resolution copy, to read either), the detector's
    :class:`~localizer.perception.detect.params.DetectorParams` (a proposer may ignore
    them) and an optional :class:`~localizer.perception.detect.trace.DetectionTrace`.
    It returns a :class:`Proposal`: :class:`PlateCandidate` s, each with its rough quad
    (TL, TR, BR, BL, full-resolution px), whether it is cut by the image border, the
    plate's background colour (or None) and whether it is white: everything edge
    refinement and the text tests need. Merging duplicates (one candidate per object) is
    the proposer's job; the detector then drops non-plates (text tests), refines each
    remaining quad's edges to sub-pixel corners (or keeps it rough), suppresses overlaps
    and places corners on the border line. A proposer must not modify the frame; it may
    record, when ``trace`` is given, a ``trace.add(stage, quad, detail)`` event for each
    region it drops (the proposal stages of
    :data:`~localizer.perception.detect.trace.DetectionStage`) and its masks in
    ``trace.masks``, and must propose the same with or without a trace.
    """

    def propose(self, frame: FramePlanes, params: DetectorParams,
                trace: DetectionTrace | None = None) -> Proposal:
        """The candidates of ``frame`` (see the class docstring)."""
        ...
