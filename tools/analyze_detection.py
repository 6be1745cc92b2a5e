"""Why the plate detector misses plates, and how far its corners are off: tables.

    .venv/bin/python tools/analyze_detection.py DIR [--split test] [--limit N]
        [--max-range-m 12] [--crops OUT_DIR] [--max-crops 40] [--list] [--no-border]

DIR is a ``minesim signs`` output folder (as for ``tools/eval_perception.py``, whose
frame iterator, matching and "care" rule this reuses, so the counts are the eval's).
For every plate that counts within ``--max-range-m`` and has no matching detection
(IoU >= 0.5) it finds the stage of the detector that dropped it, from the detector's
:class:`~localizer.perception.detect.DetectionTrace`:

* ``mask <x%``: under x % of the plate's inside is in the candidate masks (colour or
  white): the plate never became a region;
* a region overlapping the plate (IoU >= 0.3 with the true quad) and the last stage
  it reached (``size``, ``elongation``, ``solidity``, ``quad_fill``, ``refine1`` ...);
* ``merged``: the plate lies inside a region much bigger than it (wall, a cable, a
  neighbouring plate), with that region's stage;
* ``iou<0.5``: a detection overlaps it but is off (with the IoU);
* ``truncated``: the detector flagged it as touching the border.

Then the false negatives and the recall by attribute (kind, range, bearing, height,
contrast, occlusion, dirt, blur, fog, headlamps), and the corner errors of the matches
by corner, kind and bearing (signed, along the plate's outward normals), and the largest
corner error per plate and the false positives by how the corners were placed (border
line, silhouette, rough: what ``PlateDetection.corner_sigma_px`` is set from); ``--no-border``
gives the silhouette's corners (``DetectorParams.use_border`` off) to compare. ``--crops``
writes PNGs of missed plates (frame crop with the true quad in green, detections in red,
the masks beside it) for a look.
"""

from __future__ import annotations

import argparse
import itertools
import math
import sys
from collections import Counter, defaultdict
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from eval_perception import (
    GroundTruthPlate,
    implied_range_m,
    inside_some_plate,
    iter_frames,
    match_frame,
)

from localizer.perception.detect import (
    DETECTION_STAGES,
    DetectionTrace,
    DetectorParams,
    PlateDetector,
    quad_iou,
)
from localizer.perception.types import PlateDetection

# Order in which the detector's stages come: the later one a region reached, the nearer
# it came to being a detection.
STAGE_ORDER = DETECTION_STAGES
MASK_EMPTY = 0.3  # under this share of the plate's inside in the masks: "mask"


def _inside_share(mask: np.ndarray, corners_px: np.ndarray) -> float:
    """Share of the plate's inside (shrunk 15 % towards its centre), in a half-resolution
    mask."""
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


def miss_reason(plate: GroundTruthPlate, trace: DetectionTrace, detections) -> str:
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
    coverage = max(_inside_share(m, truth) for m in trace.masks.values()) if trace.masks else 0
    reached, merged = -1, -1
    for stage, quad, _ in trace.events:
        rank = STAGE_ORDER.index(stage)
        iou = quad_iou(quad, truth)
        if iou >= 0.3:
            reached = max(reached, rank)
        elif _covers(quad, truth) >= 0.7 and _area(quad) > 2.0 * _area(truth):
            merged = max(merged, rank)
    if reached >= 0:
        return STAGE_ORDER[reached]
    if merged >= 0:
        return f"merged/{STAGE_ORDER[merged]}"
    if coverage < MASK_EMPTY:
        return f"mask <{100 * MASK_EMPTY:.0f}%"
    return "region lost (small/fragmented)"


def _bins(value: float, edges: tuple[float, ...], unit: str = "") -> str:
    for lo, hi in itertools.pairwise(edges):
        if lo <= value < hi:
            return f"{lo:g}-{hi:g}{unit}"
    return f">={edges[-1]:g}{unit}" if value >= edges[-1] else f"<{edges[0]:g}{unit}"


def attributes(plate: GroundTruthPlate, record: dict) -> dict[str, str]:
    raw = next(p for p in record["plates"] if p["sign_id"] == plate.sign_id)
    aug = record.get("augment", {})
    lamps = record.get("lighting", {}).get("headlamp_power", [1.0, 1.0])
    dirt = raw.get("dirt")
    return {
        "kind": str(raw.get("kind")),
        "range": _bins(plate.range_m, (0, 5, 8, 12), " m"),
        "|bearing|": _bins(abs(plate.bearing_deg), (0, 20, 35, 50, 65), "°"),
        "height": _bins(plate.height_px, (0, 12, 20, 35, 60), " px"),
        "contrast": _bins(plate.contrast_dn, (10, 25, 50, 100), " DN"),
        "unoccluded": "1.0" if plate.unoccluded_fraction >= 0.999 else "0.8-1",
        "dirt": "none" if not dirt else _bins(float(dirt.get("strength", 0)), (0, 0.4, 0.55),
                                              " str"),
        "motion blur": _bins(float(aug.get("motion_blur_px", 0.0)), (0, 0.01, 3, 5), " px"),
        "fog": _bins(float(aug.get("dust_density_1_m", 0.0)), (0, 0.01, 0.03, 0.06), "/m"),
        "headlamps": _bins(float(sum(lamps)), (0, 0.8, 1.6, 2.4)),
        "exposure": _bins(float(aug.get("exposure_gain", 1.0)), (0, 1.0, 1.25)),
    }


def _signed_corner_errors(det_corners: np.ndarray, truth: np.ndarray) -> np.ndarray:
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


def _placement(det: PlateDetection, params: DetectorParams) -> str:
    """How a detection's corners were placed: on the border line, from the silhouette
    (``PlateDetection.corner_sigma_px`` tells), or the region's rough corners."""
    if not det.precise:
        return "rough"
    if det.corner_sigma_px == params.border_corner_sigma_px:
        return "border line"
    return "silhouette"


def _write_crop(out_dir: Path, name: str, image: np.ndarray, plate: GroundTruthPlate,
                trace: DetectionTrace, detections) -> None:
    c = plate.corners_px
    pad = max(10.0, 0.6 * plate.height_px)
    x0, y0 = (np.floor(c.min(axis=0) - pad)).astype(int)
    x1, y1 = (np.ceil(c.max(axis=0) + pad)).astype(int)
    h, w = image.shape[:2]
    x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, w), min(y1, h)
    scale = min(max(1, round(240 / max(y1 - y0, 1))), 8)
    crop = cv2.cvtColor(image[y0:y1, x0:x1], cv2.COLOR_RGB2BGR)
    big = cv2.resize(crop, None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST)
    raw = big.copy()

    def draw(q: np.ndarray, colour: tuple[int, int, int]) -> None:
        pts = ((q - [x0, y0] + 0.5) * scale - 0.5).round().astype(np.int32)
        cv2.polylines(big, [pts.reshape(-1, 1, 2)], True, colour, 1, cv2.LINE_AA)

    draw(c, (0, 255, 0))
    for det in detections:
        draw(det.corners_px, (0, 0, 255))
    masks = []
    for key in ("coloured", "white"):
        m = trace.masks.get(key)
        if m is None:
            continue
        full = cv2.resize(m, (w, h), interpolation=cv2.INTER_NEAREST)[y0:y1, x0:x1]
        masks.append(cv2.cvtColor(cv2.resize(full, None, fx=scale, fy=scale,
                                             interpolation=cv2.INTER_NEAREST),
                                  cv2.COLOR_GRAY2BGR))
    panel = np.vstack([np.hstack([raw, big]), np.hstack(masks) if len(masks) == 2 else
                       np.hstack([raw * 0, raw * 0])])
    cv2.imwrite(str(out_dir / f"{name}.png"), panel)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dir", type=Path)
    parser.add_argument("--split", default="test")
    parser.add_argument("--limit", type=int, default=None)
    parser.add_argument("--max-range-m", type=float, default=12.0)
    parser.add_argument("--crops", type=Path, default=None, help="write missed-plate PNGs")
    parser.add_argument("--max-crops", type=int, default=40)
    parser.add_argument("--list", action="store_true", help="print every false negative")
    parser.add_argument("--no-border", action="store_true",
                        help="silhouette corners only (DetectorParams.use_border off)")
    args = parser.parse_args(argv)

    params = DetectorParams(use_border=not args.no_border)
    detector = PlateDetector(params)
    reasons: Counter[str] = Counter()
    by_attr: dict[str, dict[str, list[int]]] = defaultdict(lambda: defaultdict(lambda: [0, 0]))
    reason_by_attr: dict[tuple[str, str], Counter[str]] = defaultdict(Counter)
    corner_rows: list[tuple[str, float, np.ndarray, float]] = []
    worst_by_placement: dict[str, list[float]] = defaultdict(list)
    false_by_placement: Counter[str] = Counter()
    written = 0
    if args.crops is not None:
        args.crops.mkdir(parents=True, exist_ok=True)
    for frame in iter_frames(args.dir, args.split, args.limit):
        trace = DetectionTrace()
        result = detector.detect(frame.image, (frame.camera.width_px, frame.camera.height_px),
                                 trace)
        whole = tuple(d for d in result.detections if not d.truncated)
        matching = match_frame(frame, whole)  # type: ignore[arg-type]
        for i, det in enumerate(whole):  # false positives, by tools/eval_perception.py's rule
            if (matching.plate_of_observation[i] is None
                    and implied_range_m(frame, det.corners_px) <= args.max_range_m
                    and not inside_some_plate(det, frame.plates)):  # type: ignore[arg-type]
                false_by_placement[_placement(det, params)] += 1
        for j, plate in enumerate(frame.plates):
            if not plate.counts(params.min_height_px) or plate.range_m > args.max_range_m:
                continue
            attrs = attributes(plate, frame.record)
            found = j in matching.observation_of_plate
            for key, value in attrs.items():
                by_attr[key][value][0 if found else 1] += 1
            if found:
                det = whole[matching.observation_of_plate[j]]
                corner_rows.append((attrs["kind"], plate.bearing_deg,
                                    _signed_corner_errors(det.corners_px, plate.corners_px),
                                    plate.range_m))
                worst_by_placement[_placement(det, params)].append(
                    float(np.max(np.linalg.norm(det.corners_px - plate.corners_px, axis=1))))
                continue
            reason = miss_reason(plate, trace, result.detections)
            if result.status != "ok" and result.status != "no_plate":
                reason = f"frame {result.status}"
            family = reason.split(" (")[0]
            reasons[family] += 1
            for key, value in attrs.items():
                reason_by_attr[(key, value)][family] += 1
            if args.list:
                print(f"FN {frame.frame_id} sign {plate.sign_id} {reason:28s} "
                      + " ".join(f"{k}={v}" for k, v in attrs.items())
                      + f" bearing={plate.bearing_deg:.0f}")
            if args.crops is not None and written < args.max_crops:
                name = f"{frame.frame_id}_{plate.sign_id}_{family.replace('/', '-')}"
                name = "".join(ch if ch.isalnum() or ch in "_-" else "_" for ch in name)
                _write_crop(args.crops, name, frame.image, plate, trace, result.detections)
                written += 1

    total_fn = sum(reasons.values())
    print(f"False negatives within {args.max_range_m:g} m: {total_fn}")
    print("  by reason (the last detector stage a region on the plate reached)")
    for reason, n in reasons.most_common():
        print(f"    {reason:34s} {n:5d}")
    families = [r for r, _ in reasons.most_common()]
    print()
    print("Recall by attribute (TP / TP+FN) and the FN by reason")
    header = "".join(f"{r[:11]:>12s}" for r in families)
    print(f"  {'attribute':26s} {'TP':>5s} {'FN':>5s} {'recall':>7s}{header}")
    for key, values in by_attr.items():
        for value in sorted(values):
            tp, fn = values[value]
            row = "".join(f"{reason_by_attr[(key, value)][r]:12d}" for r in families)
            print(f"  {key + ' ' + value:26s} {tp:5d} {fn:5d} {tp / max(tp + fn, 1):7.3f}{row}")
    if corner_rows:
        print()
        print("Corner errors of the matches, signed along the outward normal [px] "
              "(> 0: outside the plate); median (p90 of |e|)")
        names = ("TL", "TR", "BR", "BL")
        groups: dict[str, list[np.ndarray]] = defaultdict(list)
        for kind, bearing, err, _ in corner_rows:
            groups["all"].append(err)
            groups[f"kind {kind}"].append(err)
            groups[f"bearing {'+' if bearing >= 0 else '-'}"
                   f"{_bins(abs(bearing), (0, 20, 35, 50, 65), '°')}"].append(err)
        print(f"  {'group':24s} {'n':>4s}  " + "  ".join(
            f"{n}-vert      {n}-horiz    " for n in names))
        for name in sorted(groups, key=lambda g: (g != "all", g)):
            e = np.array(groups[name])
            cells = []
            for k in range(4):
                for j in range(2):
                    v = e[:, k, j]
                    cells.append(f"{np.median(v):+5.2f} ({np.percentile(np.abs(v), 90):4.1f})")
            print(f"  {name:24s} {len(e):4d}  " + " ".join(cells))
        print("Largest corner error per matched plate [px] (tools/eval_perception.py's), "
              "median (p90), by how the corners were placed")
        for name, worst in sorted(worst_by_placement.items()):
            print(f"  {name:24s} {len(worst):4d}  {np.median(worst):5.2f} "
                  f"({np.percentile(worst, 90):5.2f})  false positives "
                  f"{false_by_placement[name]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
