"""Checks and refinement of one candidate: a plate detection, or the stage that dropped it.

:func:`verify_candidate` takes a proposer's
:class:`~localizer.perception.detect.proposal.PlateCandidate` through, in order:

1. a candidate cut by the image border (its quad within ``border_margin_px`` of it) is
   reported truncated with its rough corners if it is big enough and, white, holds ink;
2. the text test on the rough quad (white: :func:`~.ink.has_ink`; coloured:
   :func:`~.ink.has_marks`): cheap, and most wall, lamps, bolt plates and blank boxes
   end here;
3. edge refinement (:func:`~.refine.refine_quad`) twice: a first pass with the
   thresholds relaxed by ``first_pass_support`` and ``first_pass_rms``, then from its
   corners, searching ``refine_search_px`` either side; each result must be a plausible
   plate quad, and must not have moved a corner over ``max_corner_shift`` × its height
   (at least ``corner_shift_min_height_px``);
   a white region with clearly too little ink after the first pass is dropped there;
4. a refined quad touching the image border is reported truncated; otherwise the text
   test again on the refined quad, and the detection is scored by its edges' support,
   straightness and contrast (full at ``score_full_contrast`` × ``min_edge_contrast``).

A region that passed the shape and text checks but whose edges were not found (dirt, a
cable along an edge, a faint rim) is still a plate to read: it is reported with its rough
corners and ``precise=False`` (a white one only if it holds a row of character-sized
strokes, :func:`~.ink.has_characters`), scored ``rough_score``.
"""

from __future__ import annotations

import math
from dataclasses import replace

import cv2
import numpy as np

from localizer.perception.detect.frame import UInt8Image
from localizer.perception.detect.geometry import (
    clip_quad,
    plausible_quad,
    quad_height,
    touches_border,
)
from localizer.perception.detect.ink import has_characters, has_ink, has_marks, ink_stats
from localizer.perception.detect.params import DetectorParams
from localizer.perception.detect.proposal import PlateCandidate
from localizer.perception.detect.refine import refine_quad
from localizer.perception.detect.trace import DetectionStage, DetectionTrace
from localizer.perception.types import PlateDetection
from localizer.types import FloatArray


def first_pass_params(p: DetectorParams) -> DetectorParams:
    """``p`` with the edge thresholds of the first refinement pass, which only has to get
    close: ``first_pass_support`` × ``min_edge_support``, ``first_pass_rms`` ×
    ``max_edge_rms_px``."""
    return replace(p, min_edge_support=p.first_pass_support * p.min_edge_support,
                   max_edge_rms_px=p.first_pass_rms * p.max_edge_rms_px)


def verify_candidate(
    rgb: UInt8Image,
    candidate: PlateCandidate,
    p: DetectorParams,
    first_pass: DetectorParams,
    trace: DetectionTrace | None = None,
) -> PlateDetection | None:
    """The detection of ``candidate`` in the full-resolution frame ``rgb``, or None where
    it is no plate (see the module docstring); ``first_pass`` is
    :func:`first_pass_params` of ``p``. Records a ``"candidate"`` event, and the stage
    that dropped it or kept it rough, in ``trace``."""
    quad = candidate.quad_px

    def drop(stage: DetectionStage, at: FloatArray = quad, detail: str = "") -> None:
        if trace is not None:
            trace.add(stage, at, detail)

    drop("candidate", quad, "white" if candidate.white else "coloured")
    # A region touching the border of the half-resolution mask (blur, wall of the
    # plate's colour beside it) whose quad stays clear of the image border is a whole
    # plate near the edge: refine it (the refined corners are checked again below).
    if candidate.truncated and touches_border(quad, rgb.shape[1], rgb.shape[0],
                                              p.border_margin_px):
        # Only part of the plate is in view: no edges to refine, but it must still
        # look like a plate (big enough; a white one carries ink).
        clipped = clip_quad(quad, rgb.shape[1], rgb.shape[0])
        area = abs(cv2.contourArea(clipped.astype(np.float32)))
        if area < p.truncated_area_factor * p.min_area_px:
            return drop("truncated_small")
        if candidate.white and not has_ink(rgb, clipped, p):
            return drop("ink")
        return PlateDetection(quad, score=p.truncated_score, truncated=True)
    if candidate.white and not has_ink(rgb, quad, p):
        return drop("ink")  # cheap, and most bright wall and bolt plates end here
    if not candidate.white and not has_marks(rgb, quad, p):
        return drop("no_text")  # cheap too: coloured wall, boxes, a lit cable

    def rough(stage: DetectionStage, at: FloatArray = quad, detail: str = ""
              ) -> PlateDetection | None:
        # The region passed the shape and text checks, so it is a plate, but its edges
        # were not found: report it for reading, with its rough corners (no PnP).
        if candidate.white and not has_characters(rgb, quad, p):
            # white wall patches, lamp spots and pipes fail refinement as often as
            # white plates do: only a row of character-sized strokes tells them apart
            return drop(stage, at, detail)
        drop(stage, at, f"{detail} kept rough".lstrip())
        return PlateDetection(quad, score=p.rough_score, precise=False)

    fit = refine_quad(rgb, quad, candidate.plate_rgb, first_pass)
    if fit is None:
        return rough("refine1")
    if not plausible_quad(fit.corners_px, p):
        return rough("shape1", fit.corners_px)
    first = fit.corners_px
    # A white region whose refined quad is clearly not a text plate (next to no ink,
    # or ink in a narrow part of its width: dark clutter beside a bright patch of
    # wall that passed on the rough quad) is cheaper to drop here than after another
    # refinement. Only clearly: a first pass's corners can still cut a plate's text
    # (the full checks wait for the second pass's corners).
    if candidate.white:
        share, spread = ink_stats(rgb, first, p)
        if share < p.early_ink_share * p.white_min_ink or spread < p.early_ink_spread:
            return drop("ink_refined", first, "early")
    # Once more from the refined quad, searching close to it: now the profiles cross
    # each edge square on, which a rough quad (a small plate's short sides) does not
    # guarantee.
    fit = refine_quad(rgb, first, candidate.plate_rgb, p,
                      (p.refine_search_px, p.refine_search_px))
    if fit is None:
        return rough("refine2", first)
    if not plausible_quad(fit.corners_px, p):
        return rough("shape2", fit.corners_px)
    corners = fit.corners_px
    height = quad_height(corners)
    shift = float(np.max(np.linalg.norm(corners - quad, axis=1)))
    if shift > p.max_corner_shift * max(height, p.corner_shift_min_height_px):
        return rough("corner_shift", corners, f"{shift:.1f} px")
    if touches_border(corners, rgb.shape[1], rgb.shape[0], p.border_margin_px):
        return PlateDetection(quad, score=p.truncated_score, truncated=True)
    if candidate.white and not has_ink(rgb, corners, p):
        return drop("ink_refined", corners)
    if not candidate.white and not has_marks(rgb, corners, p):
        return drop("no_text", corners)  # a coloured box, a cabinet door: no text on it
    score = (
        fit.support
        * math.exp(-fit.rms_px / p.max_edge_rms_px)
        * min(1.0, fit.contrast / (p.score_full_contrast * p.min_edge_contrast))
    )
    return PlateDetection(corners, score=float(np.clip(score, 0.0, 1.0)))
