"""Region shape filter: plate-shaped regions of a candidate mask, with rough quads.

Per region of a half-resolution mask (:func:`plate_regions`): size, elongation (plates
are at least ~2.7:1 on the wall; rock-bolt plates and lamp spots are square or ragged),
for white regions dark strokes in the bounding box and an outline segmented again by
Otsu's threshold, solidity, then a quadrilateral: rough corners from a polygon
simplification, each side a line fitted to the region's boundary. Two halves of a plate
cut by a thin occluder are joined (:func:`_bridged`); a pipe of the plate's colour down
the wall across or beside it, which makes the region a cross or an L, is cut off
(:func:`_without_crossing_bar`). Of regions that are one object (a plate in two hue
windows, a plate merged with bright wall) the biggest, weighed by how well it fills its
quad, goes on (:func:`distinct`).
"""

from __future__ import annotations

import math

import cv2
import numpy as np
from numpy.typing import NDArray

from localizer.perception.detect.frame import UInt8Image
from localizer.perception.detect.geometry import (
    NEXT_CORNER,
    box_quad,
    grow,
    meet,
    order_corners,
    plausible_quad,
    quad_iou,
)
from localizer.perception.detect.ink import ink_in_box
from localizer.perception.detect.masks import square
from localizer.perception.detect.numeric import median_rows
from localizer.perception.detect.params import DetectorParams
from localizer.perception.detect.proposal import PlateCandidate
from localizer.perception.detect.trace import DetectionStage, DetectionTrace
from localizer.types import FloatArray


def plate_regions(
    mask: UInt8Image,
    raw: UInt8Image,
    small: UInt8Image,
    low: UInt8Image,
    white: bool,
    p: DetectorParams,
    trace: DetectionTrace | None = None,
) -> list[tuple[PlateCandidate, float]]:
    """Plate-shaped regions of a half-resolution ``mask`` (``raw``: the mask before
    morphology, whose pixels give the plate's colour), as full-resolution candidates,
    each with its fill (region area / rough quad area, or the inverse); ``white``: the
    mask is of white plates. ``small`` is the half-resolution frame.

    ``low`` is min(R, G, B) of ``small``: white regions are segmented again around
    themselves with Otsu's threshold on it (a fixed contrast to the background frays at
    a plate's edge when the wall beside it is bright)."""
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    height, width = mask.shape
    out: list[tuple[PlateCandidate, float]] = []
    min_area_small = p.min_area_px / 4.0
    contours = list(contours) + _bridged(contours, min_area_small * p.bridge_min_area, p)
    for contour in contours:
        if len(contour) < p.min_contour_points:
            continue
        area = cv2.contourArea(contour)
        if area < min_area_small:
            continue
        x, y, w, h = cv2.boundingRect(contour)

        def drop(stage: DetectionStage, detail: str = "",
                 box: tuple[int, int, int, int] = (x, y, w, h)) -> None:
            if trace is not None:
                trace.add(stage, box_quad(box), detail)

        if w * 2 < p.min_width_px or h * 2 < p.min_height_px * p.box_height_slack:
            drop("size")
            continue
        if not _elongated_enough(contour, p):
            drop("elongation")
            continue
        if white:
            if not ink_in_box(low, (x, y, w, h), p):
                drop("ink_box")
                continue  # a bright patch of wall, a lamp, a bolt plate: no text in it
            contour = _resegment(low, contour, (x, y, w, h), p)
            area = cv2.contourArea(contour)
            x, y, w, h = cv2.boundingRect(contour)
        hull = cv2.convexHull(contour)
        hull_area = cv2.contourArea(hull)
        if hull_area > 0 and area / hull_area < p.min_solidity and not white:
            # A pipe or cable of the plate's colour across it or beside it: cut it off
            cut = _without_crossing_bar(contour, (x, y, w, h), p)
            if cut is not None:
                contour = cut
                area = cv2.contourArea(contour)
                x, y, w, h = cv2.boundingRect(contour)
                hull = cv2.convexHull(contour)
                hull_area = cv2.contourArea(hull)
        if hull_area <= 0 or area / hull_area < p.min_solidity:
            drop("solidity", f"{area / max(hull_area, 1e-9):.2f}")
            continue
        truncated = x <= 0 or y <= 0 or x + w >= width or y + h >= height
        quad = _rough_quad(hull, p)
        if quad is None:
            drop("rough_quad")
            continue
        quad_area = abs(cv2.contourArea(quad.astype(np.float32)))
        fill = min(area / quad_area, quad_area / area) if quad_area > 0 else 0.0
        if fill < (p.white_min_quad_fill if white else p.min_quad_fill) and not truncated:
            drop("quad_fill", f"{fill:.2f}")
            continue
        # Half-resolution pixel centre i sits at full-resolution 2i + 0.5; a contour runs
        # through boundary pixel centres, half a (small) pixel inside the region's edge.
        if not truncated and not plausible_quad(grow(quad * 2.0 + 0.5, 1.0), p, loose=True):
            drop("loose_shape")
            continue
        quad_full = grow(_fit_sides(quad, contour, p) * 2.0 + 0.5, 1.0)
        # The region's own colour (the plate background): a median, robust to the odd
        # text or border pixel the mask caught.
        pixels = small[y:y + h, x:x + w][raw[y:y + h, x:x + w] > 0]
        plate_rgb = median_rows(pixels) if len(pixels) >= p.min_colour_px else None
        out.append((PlateCandidate(quad_full, truncated, plate_rgb, white), fill))
    return out


def distinct(regions: list[tuple[PlateCandidate, float]], p: DetectorParams,
             trace: DetectionTrace | None = None) -> list[PlateCandidate]:
    """One candidate per object: of candidates (with their fill) that overlap by
    ``same_object_iou`` or more (the same plate in two hue windows; a plate and the plate
    merged with bright wall beside it), the biggest, weighed by how well it fills its
    quad (quad area × fill ** ``same_object_fill_power``); biggest first."""
    ranked = sorted(regions,
                    key=lambda r: abs(cv2.contourArea(r[0].quad_px.astype(np.float32)))
                    * r[1]**p.same_object_fill_power,
                    reverse=True)
    kept: list[PlateCandidate] = []
    for c, _ in ranked:
        if all(quad_iou(c.quad_px, k.quad_px) < p.same_object_iou for k in kept):
            kept.append(c)
        elif trace is not None:
            trace.add("same_object", c.quad_px)
    return kept


def _bridged(contours: list[NDArray[np.int32]] | tuple, min_area: float, p: DetectorParams
             ) -> list[NDArray[np.int32]]:
    """Regions that are the two halves of one plate cut by a thin occluder (a cable, a
    pipe): pairs side by side sharing ``bridge_overlap`` of their rows, alike in height
    (``bridge_height_ratio``), a gap narrower
    than their height; each pair as one convex outline."""
    pieces = []
    for contour in contours:
        if cv2.contourArea(contour) >= min_area:
            pieces.append((cv2.boundingRect(contour), contour))
    pieces.sort(key=lambda item: item[0][0])
    out = []
    for i, ((xa, ya, wa, ha), ca) in enumerate(pieces):
        for (xb, yb, _, hb), cb in pieces[i + 1:]:
            gap = xb - (xa + wa)
            if gap > max(ha, hb):
                break  # sorted by x: the rest are farther still
            overlap = min(ya + ha, yb + hb) - max(ya, yb)
            if (gap < 0 or overlap < p.bridge_overlap * min(ha, hb)
                    or abs(ha - hb) > p.bridge_height_ratio * max(ha, hb)):
                continue
            out.append(cv2.convexHull(np.concatenate([ca, cb])))
    return out


def _resegment(
    level: UInt8Image, contour: NDArray[np.int32], box: tuple[int, int, int, int],
    p: DetectorParams,
) -> NDArray[np.int32]:
    """The outline of the bright region around ``contour``, thresholded by Otsu's method
    in a window around its bounding ``box`` (its height beyond the box, at least
    ``resegment_margin_min_px``) and opened by a square of ``resegment_open_px``;
    ``contour`` itself when that fails (the outline keeps under ``resegment_min_share``
    or over ``resegment_max_growth`` × the region's area)."""
    x, y, w, h = box
    margin = max(p.resegment_margin_min_px, h)
    x0, y0 = max(0, x - margin), max(0, y - margin)
    x1, y1 = min(level.shape[1], x + w + margin), min(level.shape[0], y + h + margin)
    window = level[y0:y1, x0:x1]
    _, bright = cv2.threshold(window, 0, 255, cv2.THRESH_BINARY | cv2.THRESH_OTSU)
    bright = cv2.morphologyEx(bright, cv2.MORPH_OPEN, square(p.resegment_open_px))
    outlines, _ = cv2.findContours(bright, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE,
                                   offset=(x0, y0))
    centre = contour.reshape(-1, 2).mean(axis=0)
    best, best_area = None, 0.0
    for outline in outlines:
        if cv2.pointPolygonTest(outline, (float(centre[0]), float(centre[1])), False) < 0:
            continue
        area = cv2.contourArea(outline)
        if area > best_area:
            best, best_area = outline, area
    # The region must stay the same object: not swallow its surroundings, nor shrink to
    # a piece of it (text strokes cut a white plate's inside into pieces once the thin
    # margins above and below the text are opened away).
    area = max(cv2.contourArea(contour), 1.0)
    if (best is None
            or not p.resegment_min_share * area <= best_area <= p.resegment_max_growth * area):
        return contour
    return best


def _without_crossing_bar(
    contour: NDArray[np.int32], box: tuple[int, int, int, int], p: DetectorParams
) -> NDArray[np.int32] | None:
    """The region less an upright bar of its colour that runs across or beside it (a
    pipe, a cable down the wall): the columns over ``bar_height_ratio`` × the region's
    typical column height keep only the rows between the plate's top and bottom lines,
    fitted on the other columns (a bar past the plate's end goes whole). None when there
    is no such bar, the region is short (its typical column under ``bar_min_plate_px``)
    or too little plate is left to fit (under ``bar_min_plate_share`` of its columns)."""
    x, y, w, h = box
    if h <= p.bar_height_ratio * p.bar_min_plate_px:
        return None  # no column can be a bar over a plate tall enough
    region = np.zeros((h, w), np.uint8)
    cv2.drawContours(region, [contour], -1, 1, cv2.FILLED, offset=(-x, -y))
    heights = region.sum(axis=0, dtype=np.int32)
    occupied = heights > 0
    typical = float(np.median(heights[occupied]))
    if typical < p.bar_min_plate_px:
        return None  # a pipe as wide as the plate is tall: the cut leaves wedges of pipe
    bar = heights > p.bar_height_ratio * typical
    plate = occupied & ~bar
    columns = np.flatnonzero(plate)
    if not bar.any() or len(columns) < p.bar_min_plate_share * np.count_nonzero(occupied):
        return None
    top = region[:, columns].argmax(axis=0)
    bottom = h - 1 - region[::-1, columns].argmax(axis=0)
    top_line = np.polyfit(columns, top, 1)
    bottom_line = np.polyfit(columns, bottom, 1)
    for c in np.flatnonzero(bar):
        if columns[0] < c < columns[-1]:  # across the plate: keep the plate's rows
            lo = max(0, math.floor(np.polyval(top_line, c)))
            hi = math.ceil(np.polyval(bottom_line, c))
            region[:lo, c] = 0
            region[hi + 1:, c] = 0
        else:  # beside it
            region[:, c] = 0
    outlines, _ = cv2.findContours(region, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE,
                                   offset=(x, y))
    if not outlines:
        return None
    return max(outlines, key=cv2.contourArea)


def _elongated_enough(contour: NDArray[np.int32], p: DetectorParams) -> bool:
    """A cheap shape check before any fitting: the rotated bounding box's elongation
    (lower than a trapezoid's own, hence ``rect_elongation_slack``). Regions cut by the image border
    pass: their visible part can be any shape."""
    (_, _), (side_a, side_b), _ = cv2.minAreaRect(contour)
    long_side, short_side = max(side_a, side_b), max(min(side_a, side_b), 1e-6)
    return long_side / short_side >= p.rect_elongation_slack * p.min_elongation


def _rough_quad(hull: NDArray[np.int32], p: DetectorParams) -> FloatArray | None:
    """Four rough corners (TL, TR, BR, BL) of a convex hull: a polygon simplification
    (the first of ``quad_simplify_eps`` × the perimeter to leave four vertices), or,
    failing that, the hull's extreme points along the diagonals."""
    points = hull.reshape(-1, 2).astype(np.float64)
    if len(points) < 4:
        return None
    rough = None
    perimeter = cv2.arcLength(hull, True)
    for eps in p.quad_simplify_eps:
        approx = cv2.approxPolyDP(hull, eps * perimeter, True).reshape(-1, 2)
        if len(approx) == 4:
            rough = order_corners(approx.astype(np.float64))
            break
        if len(approx) < 4:
            break
    if rough is None:
        s = points.sum(axis=1)
        d = points[:, 0] - points[:, 1]
        rough = np.stack([points[np.argmin(s)], points[np.argmax(d)], points[np.argmax(s)],
                          points[np.argmin(d)]])
        if len({tuple(q) for q in rough}) < 4:
            return None
        rough = order_corners(rough)
    return rough


def _fit_sides(rough: FloatArray, contour: NDArray[np.int32], p: DetectorParams
               ) -> FloatArray:
    """Corners where lines fitted to the boundary along each side of ``rough`` meet (the
    vertices of a simplified polygon cut corners and sit on single boundary pixels): the
    boundary points within ``side_fit_band_px`` of a side, inside ``side_fit_span`` of
    its length. A side with under 3 such points keeps its rough line, a corner that
    would move over ``side_fit_max_move_px`` its rough place. Half-resolution pixels."""
    boundary = contour.reshape(-1, 2).astype(np.float64)
    edges = rough[NEXT_CORNER] - rough  # (4, 2)
    lengths = np.sqrt((edges * edges).sum(axis=1))
    if lengths.min() < 1.0:
        return rough
    directions = edges / lengths[:, None]
    rel_x = boundary[None, :, 0] - rough[:, :1]  # (4, N)
    rel_y = boundary[None, :, 1] - rough[:, 1:]
    along = (rel_x * directions[:, :1] + rel_y * directions[:, 1:]) / lengths[:, None]
    across = rel_x * directions[:, 1:] - rel_y * directions[:, :1]
    span_start, span_end = p.side_fit_span
    near = ((np.abs(across) <= p.side_fit_band_px) & (along > span_start)
            & (along < span_end))
    counts = np.count_nonzero(near, axis=1).tolist()
    rough_xy = rough.tolist()
    direction_xy = directions.tolist()
    points = boundary.astype(np.float32)
    lines = []
    for k in range(4):
        if counts[k] < 3:
            lines.append((*rough_xy[k], *direction_xy[k]))
            continue
        vx, vy, x0, y0 = cv2.fitLine(points[near[k]], cv2.DIST_HUBER, 0, 0.01,
                                     0.01).ravel().tolist()
        lines.append((x0, y0, vx, vy))
    corners = []
    for k in range(4):
        corner = meet(lines[k - 1], lines[k])
        if corner is None or math.hypot(corner[0] - rough_xy[k][0],
                                        corner[1] - rough_xy[k][1]) > p.side_fit_max_move_px:
            corner = rough_xy[k]  # a fit gone astray (a short, ragged side): keep the rough
        corners.append(corner)
    return np.array(corners)
