"""Text tests: does a region hold a plate's printed text?

Plates carry a code and a border line; wall patches, lamps, rock-bolt plates, cabinets
and doors of a plate's colour do not. Each test reads the inside of a quad, rectified to
a small patch (shrunk towards its centre, off the border line):

* :func:`ink_in_box`: dark strokes spread across a white region's bounding box (half
  resolution), before any fitting;
* :func:`has_ink` / :func:`ink_stats`: a white plate's share of dark pixels and their
  spread along its width;
* :func:`has_marks`: a coloured plate's text, of any colour;
* :func:`has_characters`: a row of character-sized strokes (stricter than
  :func:`has_ink`: one dark blob spread wide, a shadow or a cable, passes that).

A pixel is ink where it is darker than ``DetectorParams.ink_dark_ratio`` × the patch's
paper level (the ``ink_paper_quantile`` of its levels).
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from localizer.perception.detect.frame import UInt8Image
from localizer.perception.detect.geometry import quad_height, quad_width, shrink_towards_centre
from localizer.perception.detect.numeric import colour_distance, level_quantile, percentiles
from localizer.perception.detect.params import DetectorParams
from localizer.types import FloatArray


def ink_in_box(level: UInt8Image, box: tuple[int, int, int, int], p: DetectorParams) -> bool:
    """Whether a bounding box (x, y, w, h, half resolution) of the min(R, G, B) plane
    ``level`` holds dark strokes spread across it: a quick test of a white candidate
    before any fitting (see :func:`has_ink`), looser than it (``ink_box_min_px``,
    ``ink_box_share``, ``ink_box_spread``: the box holds wall around the plate)."""
    x, y, w, h = box
    patch = level[y:y + h, x:x + w]
    if patch.size < p.ink_box_min_px:
        return False
    paper = level_quantile(patch, p.ink_paper_quantile)
    ink = patch < p.ink_dark_ratio * paper
    share = float(np.count_nonzero(ink)) / ink.size
    if share < p.ink_box_share * p.white_min_ink:
        return False
    columns = np.flatnonzero(ink.any(axis=0))
    return len(columns) > 0 and (
        (columns[-1] - columns[0] + 1) >= p.ink_min_spread * w * p.ink_box_spread)


def inside_patch(rgb: UInt8Image, corners: FloatArray, shrink: float, width: int,
                 height: int) -> UInt8Image:
    """The inside of the quad ``corners`` (shrunk by ``shrink`` towards its centre, off
    the border line), rectified to ``width`` x ``height``: what the text tests read."""
    inner = shrink_towards_centre(np.asarray(corners, dtype=np.float64), shrink)
    target = np.array([[0, 0], [width - 1, 0], [width - 1, height - 1], [0, height - 1]],
                      np.float32)
    warp = cv2.getPerspectiveTransform(inner.astype(np.float32), target)
    return cv2.warpPerspective(rgb, warp, (width, height), flags=cv2.INTER_AREA,
                               borderMode=cv2.BORDER_REPLICATE)


def has_ink(rgb: UInt8Image, corners: FloatArray, p: DetectorParams) -> bool:
    """A white plate carries dark text: a share of clearly dark pixels inside it (within
    [``white_min_ink``, ``white_max_ink``]), spread along ``ink_min_spread`` of its width
    or more (a rock-bolt plate's nut is one blob in the middle)."""
    share, spread = ink_stats(rgb, corners, p)
    return p.white_min_ink <= share <= p.white_max_ink and spread >= p.ink_min_spread


def ink_stats(rgb: UInt8Image, corners: FloatArray, p: DetectorParams) -> tuple[float, float]:
    """Inside the quad ``corners`` (shrunk by ``ink_shrink``): the share of clearly dark
    (ink) pixels, and the share of its width between the first and the last column
    holding ink."""
    patch = inside_patch(rgb, corners, p.ink_shrink, p.ink_patch_w, p.ink_patch_h)
    grey = cv2.cvtColor(patch, cv2.COLOR_RGB2GRAY)
    paper = level_quantile(grey, p.ink_paper_quantile)
    ink = grey < p.ink_dark_ratio * paper
    share = float(np.count_nonzero(ink)) / ink.size
    if share == 0.0:
        return share, 0.0
    columns = np.flatnonzero(ink.any(axis=0))
    return share, (columns[-1] - columns[0] + 1) / p.ink_patch_w


def has_marks(rgb: UInt8Image, corners: FloatArray, p: DetectorParams) -> bool:
    """A coloured plate carries text: across the middle rows of its inside (shrunk by
    ``mark_shrink``; ``mark_middle_rows`` of them), the marked percentile of the pixels'
    colour differences from the plate's colour (their median) exceeds the plain one
    (``mark_percentiles``) by ``mark_min_dn``. A blank coloured box (a cabinet, a door) is
    plain but for noise and shading."""
    h, w = p.mark_patch_h, p.mark_patch_w
    patch = inside_patch(rgb, corners, p.mark_shrink, w, h).astype(np.float32)
    cut = math.floor(h * (1.0 - p.mark_middle_rows) / 2.0)  # rows off the top and bottom
    middle = patch[cut: h - cut].reshape(-1, 3)
    n = len(middle)  # even (w is): the median is the mean of the two middle values
    pair = np.partition(middle, (n // 2 - 1, n // 2), axis=0)
    background = 0.5 * (pair[n // 2 - 1] + pair[n // 2])
    distance = colour_distance(middle, background)
    plain, marked = percentiles(distance, p.mark_percentiles)
    return bool(marked - plain >= p.mark_min_dn)


def has_characters(rgb: UInt8Image, corners: FloatArray, p: DetectorParams) -> bool:
    """Whether a white region holds a row of dark characters: at least
    ``min_characters`` separate strokes of a character's height (``stroke_min_height``
    to ``stroke_max_height`` of the inside, shrunk by ``char_shrink`` and read
    ``char_patch_h`` px tall, at most ``char_patch_max_aspect`` × that wide) and at most
    ``stroke_max_aspect`` × their height wide, their centres on one line (within
    ``char_line_tol``). Stricter than :func:`has_ink`, which one dark blob spread wide (a
    shadow, a cable) passes."""
    c = np.asarray(corners, dtype=np.float64)
    patch_h = p.char_patch_h
    aspect = quad_width(c) / max(quad_height(c), 1e-6)
    width = int(np.clip(round(patch_h * aspect), patch_h, p.char_patch_max_aspect * patch_h))
    grey = cv2.cvtColor(inside_patch(rgb, c, p.char_shrink, width, patch_h),
                        cv2.COLOR_RGB2GRAY)
    ink = (grey < p.ink_dark_ratio * level_quantile(grey, p.ink_paper_quantile)
           ).astype(np.uint8)
    _, _, stats, centroids = cv2.connectedComponentsWithStats(ink, connectivity=8)
    heights, widths = stats[1:, cv2.CC_STAT_HEIGHT], stats[1:, cv2.CC_STAT_WIDTH]
    strokes = ((heights >= p.stroke_min_height * patch_h)
               & (heights <= p.stroke_max_height * patch_h)
               & (widths <= p.stroke_max_aspect * heights))
    if np.count_nonzero(strokes) < p.min_characters:
        return False
    rows = centroids[1:, 1][strokes]
    on_line = np.abs(rows - np.median(rows)) <= p.char_line_tol * patch_h
    return bool(np.count_nonzero(on_line) >= p.min_characters)
