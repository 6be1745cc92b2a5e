"""Why the plate detector misses plates, and how far its corners are off (an edge: cv2).

:func:`analyze_detection` runs :class:`~localizer.perception.detect.PlateDetector` with a
:class:`~localizer.perception.detect.DetectionTrace` over a sign-image set and, with the
ground-truth rules of :mod:`localizer.evaluation.perception` (matching, care plates,
false positives), tallies within ``max_range_m``:

* for every care plate with no matching detection, the stage that dropped it
  (:func:`miss_reason`): under ``mask_empty`` of the plate's inside in the candidate
  masks ("mask": it never became a region); the last stage reached by a region
  overlapping the plate (IoU >= 0.3 with the true quad); "merged/<stage>": the plate lies
  inside a region more than twice its area (wall, cable, a neighbouring plate);
  "iou<0.5 (x)": a detection overlaps it (IoU >= 0.1) but is off; "truncated": the
  detector flagged the overlapping detection as touching the border; "frame <status>":
  the frame was rejected whole;
* found and missed care plates by attribute (:func:`plate_attributes`);
* the corner errors of the matches, signed along each corner's two edges' outward
  normals (:func:`signed_corner_errors`, > 0: the detection is outside the plate), and
  the largest corner error per plate and the false positives by how the corners were
  placed (:func:`corner_placement`).
"""

from __future__ import annotations

import itertools
import math
from collections import Counter, defaultdict
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import cv2
import numpy as np

from localizer.evaluation.perception import inside_some_plate, match_frame
from localizer.evaluation.perception_rows import (
    PerceptionEvalParams,
    implied_range_m,
    is_care_plate,
)
from localizer.io.signs import GroundTruthPlate, SignFrame, read_sign_set
from localizer.perception.detect import DetectionTrace, DetectorParams, PlateDetector, quad_iou
from localizer.perception.types import PlateDetection

# on_miss(frame, plate, reason family, trace, the frame's detections)
MissHook = Callable[[SignFrame, GroundTruthPlate, str, DetectionTrace,
                     Sequence[PlateDetection]], None]


def inside_share(mask: np.ndarray, corners_px: np.ndarray) -> float:
    """Share of the plate's inside (shrunk 15 % towards its centre) set in a
    half-resolution mask."""
    centre = corners_px.mean(axis=0)
    inner = centre + (corners_px - centre) * 0.85
    poly = np.zeros(mask.shape, np.uint8)
    cv2.fillConvexPoly(poly, ((inner - 0.5) / 2.0).round().astype(np.int32), 255)
    n = cv2.countNonZero(poly)
    if n == 0:
        return 0.0
    return cv2.countNonZero(cv2.bitwise_and(poly, mask)) / n


def _area(q: np.ndarray) -> float:
    return abs(cv2.contourArea(np.asarray(q, np.float32)))


def _covers(outer: np.ndarray, inner: np.ndarray) -> float:
    """Share of ``inner`` inside ``outer``."""
    a = cv2.convexHull(np.asarray(outer, np.float32).reshape(-1, 1, 2))
    b = cv2.convexHull(np.asarray(inner, np.float32).reshape(-1, 1, 2))
    inter, _ = cv2.intersectConvexConvex(a, b)
    return inter / max(cv2.contourArea(b), 1e-9)


def miss_reason(plate: GroundTruthPlate, trace: DetectionTrace,
                detections: Sequence[PlateDetection], stage_order: Sequence[str],
                mask_empty: float) -> str:
    """Why no detection matches ``plate`` (see the module docstring); ``stage_order``
    lists the detector's stages, earliest first."""
    truth = plate.corners_px
    best_iou, best_det = 0.0, None
    for det in detections:
        iou = quad_iou(det.corners_px, truth)
        if iou > best_iou:
            best_iou, best_det = iou, det
    if best_det is not None and best_iou >= 0.1:
        if best_det.truncated:
            return "truncated"
        return f"iou<0.5 ({0.1 * math.floor(best_iou * 10):.1f})"
    coverage = max(inside_share(m, truth) for m in trace.masks.values()) if trace.masks else 0
    reached, merged = -1, -1
    for stage, quad, _ in trace.events:
        rank = list(stage_order).index(stage)
        iou = quad_iou(quad, truth)
        if iou >= 0.3:
            reached = max(reached, rank)
        elif _covers(quad, truth) >= 0.7 and _area(quad) > 2.0 * _area(truth):
            merged = max(merged, rank)
    if reached >= 0:
        return stage_order[reached]
    if merged >= 0:
        return f"merged/{stage_order[merged]}"
    if coverage < mask_empty:
        return f"mask <{100 * mask_empty:.0f}%"
    return "region lost (small/fragmented)"


def value_bin(value: float, edges: tuple[float, ...], unit: str = "") -> str:
    """The ``[lo, hi)`` bin of ``edges`` holding ``value``, as a label ("5-8 m")."""
    for lo, hi in itertools.pairwise(edges):
        if lo <= value < hi:
            return f"{lo:g}-{hi:g}{unit}"
    return f">={edges[-1]:g}{unit}" if value >= edges[-1] else f"<{edges[0]:g}{unit}"


def plate_attributes(plate: GroundTruthPlate, frame: SignFrame) -> dict[str, str]:
    """The plate's and its frame's conditions, binned: kind, range, |bearing|, height,
    contrast, occlusion, dirt, motion blur, dust, headlamps, exposure."""
    c = frame.conditions
    return {
        "kind": plate.kind or "None",
        "range": value_bin(plate.range_m, (0, 5, 8, 12), " m"),
        "|bearing|": value_bin(abs(plate.bearing_deg), (0, 20, 35, 50, 65), "°"),
        "height": value_bin(plate.height_px, (0, 12, 20, 35, 60), " px"),
        "contrast": value_bin(plate.contrast_dn, (10, 25, 50, 100), " DN"),
        "unoccluded": "1.0" if plate.unoccluded_fraction >= 0.999 else "0.8-1",
        "dirt": "none" if plate.dirt_strength is None else value_bin(
            plate.dirt_strength, (0, 0.4, 0.55), " str"),
        "motion blur": value_bin(c.motion_blur_px, (0, 0.01, 3, 5), " px"),
        "fog": value_bin(c.dust_density_1_m, (0, 0.01, 0.03, 0.06), "/m"),
        "headlamps": value_bin(float(sum(c.headlamp_power)), (0, 0.8, 1.6, 2.4)),
        "exposure": value_bin(c.exposure_gain, (0, 1.0, 1.25)),
    }


def signed_corner_errors(det_corners: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """(4, 2): per corner, the error along the outward normals of the corner's two edges
    (its vertical edge's and its horizontal edge's; > 0: the detection is outside)."""
    out = np.zeros((4, 2))
    centre = truth.mean(axis=0)
    for k in range(4):
        err = det_corners[k] - truth[k]
        # vertical edge: TL-BL (left) for 0 and 3, TR-BR (right) for 1 and 2
        vert = (truth[3] - truth[0]) if k in (0, 3) else (truth[2] - truth[1])
        horiz = (truth[1] - truth[0]) if k in (0, 1) else (truth[2] - truth[3])
        for j, edge in enumerate((vert, horiz)):
            n = np.array([edge[1], -edge[0]]) / max(np.linalg.norm(edge), 1e-9)
            if n @ (truth[k] - centre) < 0:
                n = -n
            out[k, j] = err @ n
    return out


def corner_placement(det: PlateDetection, params: DetectorParams) -> str:
    """How a detection's corners were placed: on the border line, from the silhouette
    (``PlateDetection.corner_sigma_px`` tells), or the region's rough corners."""
    if not det.precise:
        return "rough"
    if det.corner_sigma_px == params.border_corner_sigma_px:
        return "border line"
    return "silhouette"


@dataclass(frozen=True)
class Miss:
    frame_id: str
    sign_id: int
    reason: str  # in full ("iou<0.5 (0.3)")
    family: str  # the reason without its detail ("iou<0.5")
    attributes: dict[str, str]
    bearing_deg: float


@dataclass(frozen=True)
class MatchedCorners:
    kind: str
    bearing_deg: float
    signed_errors_px: np.ndarray  # (4, 2), signed_corner_errors
    range_m: float


@dataclass(frozen=True)
class DetectionAnalysis:
    max_range_m: float
    misses: tuple[Miss, ...]  # in frame order
    # attribute → value → [found, missed]
    by_attribute: dict[str, dict[str, list[int]]]
    # (attribute, value) → reason family → misses
    reasons_by_attribute: dict[tuple[str, str], Counter[str]]
    matched: tuple[MatchedCorners, ...]
    worst_corner_error_by_placement: dict[str, list[float]]  # [px] per matched plate
    false_positives_by_placement: Counter[str]

    @property
    def reasons(self) -> Counter[str]:
        return Counter(m.family for m in self.misses)


def analyze_detection(root: str | Path, split: str = "test", *, limit: int | None = None,
                      max_range_m: float = PerceptionEvalParams().max_range_m,
                      detector: DetectorParams | None = None,
                      stage_order: Sequence[str], mask_empty: float,
                      on_miss: MissHook | None = None) -> DetectionAnalysis:
    """The tallies of the module docstring over ``root``'s ``split``; ``on_miss`` is called
    for every miss as it is found (with the frame's image and trace)."""
    params = detector or DetectorParams()
    eval_params = replace(PerceptionEvalParams(), max_range_m=max_range_m)
    plate_detector = PlateDetector(params)
    misses: list[Miss] = []
    by_attr: dict[str, dict[str, list[int]]] = defaultdict(lambda: defaultdict(lambda: [0, 0]))
    reason_by_attr: dict[tuple[str, str], Counter[str]] = defaultdict(Counter)
    matched: list[MatchedCorners] = []
    worst_by_placement: dict[str, list[float]] = defaultdict(list)
    false_by_placement: Counter[str] = Counter()
    for frame in read_sign_set(root, split, limit).frames():
        trace = DetectionTrace()
        result = plate_detector.detect(
            frame.image, (frame.camera.width_px, frame.camera.height_px), trace)
        whole = tuple(d for d in result.detections if not d.truncated)
        matching = match_frame(frame.plates, whole, eval_params.iou_match)
        fy = float(frame.camera.K[1, 1])
        for i, det in enumerate(whole):  # false positives, by the eval's rule
            if (matching.plate_of_observation[i] is None
                    and implied_range_m(fy, det.corners_px, eval_params.plate_height_m)
                    <= max_range_m
                    and not inside_some_plate(det.corners_px, frame.plates,
                                              eval_params.partial_overlap)):
                false_by_placement[corner_placement(det, params)] += 1
        for j, plate in enumerate(frame.plates):
            if (not is_care_plate(plate, eval_params, params.min_height_px)
                    or plate.range_m > max_range_m):
                continue
            attrs = plate_attributes(plate, frame)
            found = j in matching.observation_of_plate
            for key, value in attrs.items():
                by_attr[key][value][0 if found else 1] += 1
            if found:
                det = whole[matching.observation_of_plate[j]]
                matched.append(MatchedCorners(
                    attrs["kind"], plate.bearing_deg,
                    signed_corner_errors(det.corners_px, plate.corners_px), plate.range_m))
                worst_by_placement[corner_placement(det, params)].append(
                    float(np.max(np.linalg.norm(det.corners_px - plate.corners_px, axis=1))))
                continue
            reason = miss_reason(plate, trace, result.detections, stage_order, mask_empty)
            if result.status != "ok" and result.status != "no_plate":
                reason = f"frame {result.status}"
            family = reason.split(" (")[0]
            for key, value in attrs.items():
                reason_by_attr[(key, value)][family] += 1
            misses.append(Miss(frame.frame_id, plate.sign_id, reason, family, attrs,
                               plate.bearing_deg))
            if on_miss is not None:
                on_miss(frame, plate, family, trace, result.detections)
    return DetectionAnalysis(max_range_m, tuple(misses), by_attr, reason_by_attr,
                             tuple(matched), worst_by_placement, false_by_placement)
