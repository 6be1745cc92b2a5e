"""Quad geometry: corner order, sizes, plausibility, lines, overlap and suppression.

A quad is a (4, 2) float array of image points [px], OpenCV's pixel convention (the
centre of the top-left pixel is (0, 0)); ordered quads run top-left, top-right,
bottom-right, bottom-left (clockwise on screen), edge k from corner k to corner k + 1
(top, right, bottom, left). Lines are (x0, y0, vx, vy): a point and a unit direction.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import shapely

from localizer.perception.detect.params import DetectorParams
from localizer.perception.types import PlateDetection
from localizer.types import FloatArray

NEXT_CORNER = np.array([1, 2, 3, 0])  # edge k runs from corner k to NEXT_CORNER[k]
EDGE_INDEX = np.arange(4)


def order_corners(points: FloatArray) -> FloatArray:
    """Order four image points top-left, top-right, bottom-right, bottom-left.

    Clockwise on screen (image y down) around the centroid, starting at the edge that
    runs most nearly left to right: that is the top edge of an upright plate.
    """
    pts = np.asarray(points, dtype=np.float64).reshape(4, 2)
    xy = pts.tolist()  # four points: plain floats are cheaper than numpy calls
    cx = (xy[0][0] + xy[1][0] + xy[2][0] + xy[3][0]) / 4.0
    cy = (xy[0][1] + xy[1][1] + xy[2][1] + xy[3][1]) / 4.0
    # increasing angle = clockwise on screen (y down)
    order = sorted(range(4), key=lambda i: math.atan2(xy[i][1] - cy, xy[i][0] - cx))
    rightness = []
    for k in range(4):
        (x0, y0), (x1, y1) = xy[order[k]], xy[order[(k + 1) % 4]]
        rightness.append((x1 - x0) / max(math.hypot(x1 - x0, y1 - y0), 1e-12))
    top = rightness.index(max(rightness))
    return pts[order[top:] + order[:top]]


def box_quad(box: tuple[int, int, int, int]) -> FloatArray:
    """A half-resolution bounding box (x, y, w, h) as a full-resolution quad (TL, TR,
    BR, BL)."""
    x, y, w, h = box
    return np.array([[x, y], [x + w, y], [x + w, y + h], [x, y + h]], float) * 2.0


def grow(quad: FloatArray, by_px: float) -> FloatArray:
    """``quad`` with each corner moved ``by_px`` away from the centroid."""
    xy = quad.tolist()  # four corners: plain floats are cheaper than numpy calls
    cx = (xy[0][0] + xy[1][0] + xy[2][0] + xy[3][0]) / 4.0
    cy = (xy[0][1] + xy[1][1] + xy[2][1] + xy[3][1]) / 4.0
    out = []
    for x, y in xy:
        norm = max(math.hypot(x - cx, y - cy), 1e-9)
        out.append((x + (x - cx) / norm * by_px, y + (y - cy) / norm * by_px))
    return np.array(out)


def shrink_towards_centre(c: FloatArray, fraction: float) -> FloatArray:
    """``c`` shrunk by ``fraction`` of each corner's distance towards the centroid."""
    centre = c.mean(axis=0)
    return centre + (c - centre) * (1.0 - fraction)


def quad_height(c: FloatArray) -> float:
    """Mean length of an ordered quad's left and right edges [px]."""
    (x0, y0), (x1, y1), (x2, y2), (x3, y3) = c.tolist()
    return 0.5 * (math.hypot(x3 - x0, y3 - y0) + math.hypot(x2 - x1, y2 - y1))


def quad_width(c: FloatArray) -> float:
    """Mean length of an ordered quad's top and bottom edges [px]."""
    (x0, y0), (x1, y1), (x2, y2), (x3, y3) = c.tolist()
    return 0.5 * (math.hypot(x1 - x0, y1 - y0) + math.hypot(x2 - x3, y2 - y3))


def plausible_quad(c: FloatArray, p: DetectorParams, loose: bool = False) -> bool:
    """Whether an ordered quad can be a plate: finite, convex, at least ``min_height_px``
    x ``min_width_px``, elongation (width / height) in [``min_elongation``,
    ``max_elongation``]; ``loose`` (a rough quad from the mask) relaxes the size by
    ``loose_size_slack`` and the least elongation by ``loose_elongation_slack``."""
    pts = c.tolist()
    if not all(math.isfinite(v) for xy in pts for v in xy):
        return False
    edges = [(pts[(k + 1) % 4][0] - pts[k][0], pts[(k + 1) % 4][1] - pts[k][1])
             for k in range(4)]
    cross = [edges[k][0] * edges[(k + 1) % 4][1] - edges[k][1] * edges[(k + 1) % 4][0]
             for k in range(4)]
    if not (all(v > 0 for v in cross) or all(v < 0 for v in cross)):
        return False
    height, width = quad_height(c), quad_width(c)
    slack = p.loose_size_slack if loose else 1.0
    if height < p.min_height_px * slack or width < p.min_width_px * slack:
        return False
    elongation = width / max(height, 1e-9)
    low = p.min_elongation * (p.loose_elongation_slack if loose else 1.0)
    return low <= elongation <= p.max_elongation


def clip_quad(c: FloatArray, width: int, height: int) -> FloatArray:
    """``c`` with every corner clipped into a ``width`` x ``height`` image."""
    return np.column_stack([np.clip(c[:, 0], 0, width - 1), np.clip(c[:, 1], 0, height - 1)])


def touches_border(c: FloatArray, width: int, height: int, margin: float) -> bool:
    """Whether a corner of ``c`` lies within ``margin`` [px] of (or beyond) the border
    of a ``width`` x ``height`` image."""
    return bool(
        np.any(c[:, 0] < margin)
        or np.any(c[:, 1] < margin)
        or np.any(c[:, 0] > width - 1 - margin)
        or np.any(c[:, 1] > height - 1 - margin)
    )


def meet(l1: tuple[float, ...], l2: tuple[float, ...]) -> tuple[float, float] | None:
    """Where two lines (x0, y0, vx, vy, ...) meet; None when they are (nearly) parallel."""
    ax, ay, bx, by = l1[2], l1[3], l2[2], l2[3]
    det = -ax * by + ay * bx
    if abs(det) < 1e-6:
        return None
    rx, ry = l2[0] - l1[0], l2[1] - l1[1]
    t = (-rx * by + ry * bx) / det
    return l1[0] + t * ax, l1[1] + t * ay


def line_through(a: list[float] | tuple[float, float], b: list[float] | tuple[float, float]
                 ) -> tuple[float, float, float, float]:
    """The line from point ``a`` through ``b``: (x0, y0, unit direction vx, vy)."""
    dx, dy = b[0] - a[0], b[1] - a[1]
    norm = max(math.hypot(dx, dy), 1e-12)
    return a[0], a[1], dx / norm, dy / norm


def quad_iou(a: FloatArray, b: FloatArray) -> float:
    """Intersection over union of two convex quadrilaterals (any vertex order)."""
    inter, area_a, area_b = convex_overlap(a, b)
    union = area_a + area_b - inter
    return inter / union if union > 0 else 0.0


def convex_overlap(a: FloatArray, b: FloatArray) -> tuple[float, float, float]:
    """(intersection area, area of a, area of b) of the convex hulls of two point sets.

    OpenCV finds the hulls and tells disjoint pairs apart cheaply, but its
    ``intersectConvexConvex`` can be far off when two edges are nearly collinear, as a
    plate's silhouette and border-line quads are: overlapping pairs are measured again
    with shapely, exactly."""
    ha = cv2.convexHull(np.asarray(a, np.float32).reshape(-1, 1, 2))
    hb = cv2.convexHull(np.asarray(b, np.float32).reshape(-1, 1, 2))
    inter, _ = cv2.intersectConvexConvex(ha, hb)
    if inter <= 0.0:
        return 0.0, float(cv2.contourArea(ha)), float(cv2.contourArea(hb))
    pa = shapely.convex_hull(shapely.multipoints(np.asarray(a, dtype=np.float64).reshape(-1, 2)))
    pb = shapely.convex_hull(shapely.multipoints(np.asarray(b, dtype=np.float64).reshape(-1, 2)))
    return (float(shapely.area(shapely.intersection(pa, pb))), float(shapely.area(pa)),
            float(shapely.area(pb)))


def inside_share(inner: FloatArray, outer: FloatArray) -> float:
    """Share of the quad ``inner``'s area inside the quad ``outer``."""
    inter, area, _ = convex_overlap(inner, outer)
    return inter / area if area > 0 else 0.0


def suppress_overlaps(found: list[PlateDetection], p: DetectorParams) -> list[PlateDetection]:
    """Of detections that overlap (IoU >= ``suppress_iou``), the best: whole before
    truncated, refined before rough, then by score; but a whole plate wins over a part of
    it (a white plate's text block, a coloured plate's inside: ``part_inside`` of it
    within the bigger one, which scores at least ``part_score_ratio`` × as well), which
    can fit better. Best first."""
    ranked = sorted(found, key=lambda d: (not d.truncated, d.precise, d.score), reverse=True)
    kept: list[PlateDetection] = []
    for det in ranked:
        clash = [i for i, k in enumerate(kept)
                 if quad_iou(det.corners_px, k.corners_px) >= p.suppress_iou]
        if not clash:
            kept.append(det)
            continue
        if len(clash) == 1 and not det.truncated:
            other = kept[clash[0]]
            if (det.precise >= other.precise
                    and inside_share(other.corners_px, det.corners_px) >= p.part_inside
                    and det.score >= p.part_score_ratio * other.score):
                kept[clash[0]] = det
    return kept
