"""The hand-written proposer: candidate masks, region shape filter, one per object."""

from __future__ import annotations

import cv2
import numpy as np

from localizer.perception.detect.frame import FramePlanes
from localizer.perception.detect.masks import (
    coloured_pixels,
    hue_windows,
    square,
    white_pixels,
)
from localizer.perception.detect.params import DetectorParams
from localizer.perception.detect.proposal import PlateCandidate, Proposal
from localizer.perception.detect.regions import distinct, plate_regions
from localizer.perception.detect.trace import DetectionTrace


class MaskProposer:
    """A :class:`~localizer.perception.detect.proposal.PlateProposer` from colour masks
    on the half-resolution copy (:mod:`~localizer.perception.detect.masks`) and the
    region shape filter (:mod:`~localizer.perception.detect.regions`).

    Coloured regions come from one mask per hue window; white ones from the white mask
    less the inside of the coloured candidates (white inside a coloured plate is its
    text or border line, not a plate). A frame whose candidate pixels exceed
    ``max_candidate_fraction`` is unusable (noise or a colour cast); one with none
    proposes nothing, the cheap path of frames without a plate. Records the masks
    (``"coloured"``, ``"white"``) and the region stages in a trace. Stateless."""

    def propose(self, frame: FramePlanes, params: DetectorParams,
                trace: DetectionTrace | None = None) -> Proposal:
        """The candidates of ``frame``, one per object, biggest first."""
        p = params
        small = frame.small
        r, g, b = cv2.split(small)
        high = cv2.max(cv2.max(r, g), b)
        low = cv2.min(cv2.min(r, g), b)
        chroma = cv2.subtract(high, low)
        coloured_raw = coloured_pixels(chroma, high, p)
        white_raw = white_pixels(chroma, high, low, p)
        share = (cv2.countNonZero(coloured_raw) + cv2.countNonZero(white_raw)) / low.size
        if share > p.max_candidate_fraction:
            return Proposal(
                unusable=f"{100 * share:.0f}% of the frame looks like plate: noise or a "
                "colour cast")
        if trace is not None:
            trace.masks["coloured"] = coloured_raw
            trace.masks["white"] = white_raw
        regions = []
        if cv2.countNonZero(coloured_raw) >= p.min_mask_px:
            hue = cv2.cvtColor(small, cv2.COLOR_RGB2HSV)[..., 0]
            for raw in hue_windows(coloured_raw, hue, p):
                mask = cv2.morphologyEx(raw, cv2.MORPH_CLOSE, square(p.coloured_close_px))
                regions.extend(plate_regions(mask, raw, small, low, False, p, trace))
        if cv2.countNonZero(white_raw) >= p.min_mask_px:
            if regions:
                inside = np.zeros_like(white_raw)
                for c, _ in regions:
                    hull = ((c.quad_px - 0.5) / 2.0).round().astype(np.int32)
                    cv2.fillConvexPoly(inside, hull, 255)
                white_raw = cv2.bitwise_and(white_raw, cv2.bitwise_not(
                    cv2.dilate(inside, square(p.coloured_inside_margin_px))))
            # A white plate's text and border line cut its white into a frame and
            # slivers: close over them, then open to cut thin bridges to bright wall.
            closed = cv2.morphologyEx(white_raw, cv2.MORPH_CLOSE, square(p.white_close_px))
            white = cv2.morphologyEx(closed, cv2.MORPH_OPEN, square(p.white_open_px))
            regions.extend(plate_regions(white, white_raw, small, low, True, p, trace))
        candidates: list[PlateCandidate] = distinct(regions, p, trace)
        return Proposal(tuple(candidates))
