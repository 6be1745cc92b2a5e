"""Why the plate detector misses plates, and how far its corners are off (an edge: cv2).

:func:`analyze_detection` runs :class:`~localizer.perception.detect.PlateDetector` with a
:class:`~localizer.perception.detect.DetectionTrace` over a sign-image set and, with the
ground-truth rules of :mod:`localizer.evaluation.perception` (matching, care plates,
false positives), tallies within ``max_range_m``:

* for every care plate with no matching detection, the stage that dropped it
  (:func:`miss_reason`, thresholds :class:`DetectionAnalysisParams`): "iou<0.5 (x)": a
  detection overlaps it (IoU >= ``near_iou``, x its IoU rounded down to 0.1) but is off;
  "truncated": the detector flagged that detection as touching the border; the last
  detector stage reached by a region overlapping the plate (IoU >= ``region_iou`` with
  the true quad); "merged/<stage>": the plate lies inside a region (``merged_cover`` of
  it) more than ``merged_area_ratio`` times its area (wall, cable, a neighbouring plate);
  "mask <N%": under ``mask_empty`` (N %) of the plate's inside is set in the candidate
  masks, so it never became a region; "region lost (small/fragmented)": otherwise;
  "frame <status>": the frame was rejected whole;
* found and missed care plates by attribute (:func:`plate_attributes`);
* the corner errors of the matches, signed along each corner's two edges' outward
  normals (:func:`signed_corner_errors`, > 0: the detection is outside the plate), and
  the largest corner error per plate and the false positives by how the corners were
  placed (:func:`corner_placement`).

:func:`miss_panel` draws one miss for a person to look at.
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
from localizer.perception.detect import (
    DETECTION_STAGES,
    DetectionTrace,
    DetectorParams,
    PlateDetector,
    quad_iou,
)
from localizer.perception.types import PlateDetection

# on_miss(frame, plate, reason family, trace, the frame's detections)
MissHook = Callable[[SignFrame, GroundTruthPlate, str, DetectionTrace,
                     Sequence[PlateDetection]], None]


@dataclass(frozen=True, slots=True)
class DetectionAnalysisParams:
    """The thresholds of :func:`miss_reason` (shares and IoUs are fractions)."""

    near_iou: float = 0.1  # a detection this close to a missed plate is "off", not absent
    region_iou: float = 0.3  # a region this close to the plate "reached" its stage
    merged_cover: float = 0.7  # share of the plate inside a larger region: merged
    merged_area_ratio: float = 2.0  # that region's area over the plate's, at least
    mask_empty: float = 0.3  # under this share of the plate's inside in the masks: "mask"
    inside_shrink: float = 0.85  # the plate's inside: its quad scaled about its centre

    def __post_init__(self) -> None:
        for name in ("near_iou", "region_iou", "merged_cover", "mask_empty", "inside_shrink"):
            if not 0.0 < getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must be in (0, 1], got {getattr(self, name)}")
        if not self.merged_area_ratio >= 1.0:
            raise ValueError(f"merged_area_ratio must be >= 1, got {self.merged_area_ratio}")


def inside_share(mask: np.ndarray, corners_px: np.ndarray,
                 shrink: float = DetectionAnalysisParams().inside_shrink) -> float:
    """Share of the plate's inside (its quad scaled by ``shrink`` about its centre) set in
    a half-resolution mask."""
    centre = corners_px.mean(axis=0)
    inner = centre + (corners_px - centre) * shrink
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
                detections: Sequence[PlateDetection],
                params: DetectionAnalysisParams | None = None,
                stage_order: Sequence[str] = DETECTION_STAGES) -> str:
    """Why no detection matches ``plate`` (see the module docstring); ``stage_order``
    lists the detector's stages, earliest first (a later one: nearer to a detection)."""
    params = params or DetectionAnalysisParams()
    truth = plate.corners_px
    best_iou, best_det = 0.0, None
    for det in detections:
        iou = quad_iou(det.corners_px, truth)
        if iou > best_iou:
            best_iou, best_det = iou, det
    if best_det is not None and best_iou >= params.near_iou:
        if best_det.truncated:
            return "truncated"
        return f"iou<0.5 ({0.1 * math.floor(best_iou * 10):.1f})"
    coverage = max(inside_share(m, truth, params.inside_shrink)
                   for m in trace.masks.values()) if trace.masks else 0
    reached, merged = -1, -1
    for stage, quad, _ in trace.events:
        rank = list(stage_order).index(stage)
        iou = quad_iou(quad, truth)
        if iou >= params.region_iou:
            reached = max(reached, rank)
        elif (_covers(quad, truth) >= params.merged_cover
              and _area(quad) > params.merged_area_ratio * _area(truth)):
            merged = max(merged, rank)
    if reached >= 0:
        return stage_order[reached]
    if merged >= 0:
        return f"merged/{stage_order[merged]}"
    if coverage < params.mask_empty:
        return f"mask <{100 * params.mask_empty:.0f}%"
    return "region lost (small/fragmented)"


# the panel's colours (RGB): the true quad, the frame's detections
_TRUTH_RGB = (0, 255, 0)
_DETECTION_RGB = (255, 0, 0)


def miss_panel(image: np.ndarray, plate: GroundTruthPlate, trace: DetectionTrace,
               detections: Sequence[PlateDetection]) -> np.ndarray:
    """A picture of one missed plate, (H, W, 3) uint8 RGB: the frame cut around the plate
    (a margin of 0.6 plate heights, at least 10 px), enlarged by a whole factor (about 240
    rows, 1x to 8x, nearest neighbour); top row: the cut as it is and with the true quad
    (green) and ``detections`` (red) drawn; bottom row: the trace's "coloured" and "white"
    candidate masks on the same cut (black when the trace lacks either)."""
    c = plate.corners_px
    pad = max(10.0, 0.6 * plate.height_px)
    x0, y0 = (np.floor(c.min(axis=0) - pad)).astype(int)
    x1, y1 = (np.ceil(c.max(axis=0) + pad)).astype(int)
    h, w = image.shape[:2]
    x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, w), min(y1, h)
    scale = min(max(1, round(240 / max(y1 - y0, 1))), 8)
    crop = np.ascontiguousarray(image[y0:y1, x0:x1])
    big = cv2.resize(crop, None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST)
    raw = big.copy()

    def draw(q: np.ndarray, colour: tuple[int, int, int]) -> None:
        pts = ((q - [x0, y0] + 0.5) * scale - 0.5).round().astype(np.int32)
        cv2.polylines(big, [pts.reshape(-1, 1, 2)], True, colour, 1, cv2.LINE_AA)

    draw(c, _TRUTH_RGB)
    for det in detections:
        draw(det.corners_px, _DETECTION_RGB)
    masks = []
    for key in ("coloured", "white"):
        m = trace.masks.get(key)
        if m is None:
            continue
        full = cv2.resize(m, (w, h), interpolation=cv2.INTER_NEAREST)[y0:y1, x0:x1]
        masks.append(cv2.cvtColor(cv2.resize(full, None, fx=scale, fy=scale,
                                             interpolation=cv2.INTER_NEAREST),
                                  cv2.COLOR_GRAY2RGB))
    bottom = np.hstack(masks) if len(masks) == 2 else np.zeros_like(np.hstack([raw, raw]))
    return np.vstack([np.hstack([raw, big]), bottom])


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
                      params: DetectionAnalysisParams | None = None,
                      stage_order: Sequence[str] = DETECTION_STAGES,
                      on_miss: MissHook | None = None) -> DetectionAnalysis:
    """The tallies of the module docstring over ``root``'s ``split`` (the first ``limit``
    frames); ``on_miss`` is called for every miss as it is found (with the frame's image
    and trace). DatasetError from the set's reader."""
    analysis = params or DetectionAnalysisParams()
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
            reason = miss_reason(plate, trace, result.detections, analysis, stage_order)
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
