"""Evaluate sign perception on a held-out generated set (``minesim signs``): a table.

    .venv/bin/python tools/eval_perception.py DIR [--split test] [--limit N]
        [--max-range-m 12] [--no-ocr] [--recognizer crnn|rapidocr] [--full-frame-limit N]
        [--floor-noise-px 0.1,0.25] [--json OUT]

DIR is a ``minesim signs`` output folder: ``frames_<split>.jsonl`` (per frame: image,
K, T_world_cam, route, and every plate in view with its corners, text, sign id, range,
truncation/occlusion flags, readability), ``crops/<split>`` + ``rec_<split>.txt``, and
``maps/<route>/`` (each route's prior map: landmarks and dictionary).

Rows printed (issue 5 [perception], "Must show"):

* **Detection** precision / recall / F1 at IoU >= 0.5, overall within ``--max-range-m``
  and by range bin up to 25 m, plus corner error of the matches. Ground truth that
  counts ("care"): plates fully in frame, at least 80 % unoccluded, at least
  ``min_height_px`` tall, seen at most 65° off their normal, with a text contrast of at
  least 10 DN (the generator's measure; below it dust, dirt or darkness hide the
  plate). Detections matching any other plate in view (truncated,
  occluded, tiny, out of range) are neither right nor wrong. Truncated detections never
  count as detections (they never give a fix); separately: how many plates cut by the
  border got a non-truncated detection (must be 0).
* **Recognition**, on the plates the generator marks readable (within range): corpus
  CER and exact match, raw (normalized: upper case, no spaces) and after the dictionary
  (the route's map), for the plate path (detector → rectify → recognizer; a missed
  plate reads "") and for full-frame rapidocr (its boxes inside the plate, joined left
  to right), and the recognizer alone on the generator's ground-truth crops; the plate
  path also over the plates the detector found, which separates recognition from
  detection. After the dictionary: wrong accepts (a wrong valid text: the dangerous case)
  and rejections.
* **Latency** on this machine: detection + rectification per frame (mean, p95), frames
  with no plate (mean, p95, max), recognition per crop per backend, full-frame OCR per
  frame.
* **Association** (joint likelihood matching, seed Appendix B.1) of every non-truncated
  observation against the route's prior map, from a prior pose = the true pose plus
  N(0, ``--prior-sigma-m``) per axis and N(0, ``--prior-sigma-deg``): correct, wrong
  sign (also a false-positive detection that gets a landmark), rejected (with reasons).
* **PnP** (seed Appendix B.2): position and heading error of the fixes against the true
  planar pose, within ``--max-range-m``, all and those whose stated position σ is at most
  ``CONFIDENT_SIGMA_M`` (each fix's covariance comes from the detector's corner σ for
  that plate, :class:`~localizer.perception.detect.DetectorParams`), and the fixes'
  positions given the true heading (moved by their own covariance's Σ_xy,θ / Σ_θθ: what
  a fusion whose heading is right, a gyro's between fixes, takes from them); also of every
  solved pose of a correctly associated plate before the information gate, and of fixes
  from the generator's exact corners (the true landmark given), which separates PnP from
  corner error; and the fixes and exact-corner solutions again against an error-free map
  (each plate's true geometry from the generator in place of its surveyed landmark),
  which separates perception's error from the map's survey error; and PnP's
  precision floor, the true corners with N(0, σ²) px added to each coordinate
  (``--floor-noise-px``, default 0.1 and 0.25 px) against the error-free map, by range:
  what any detector with corners that good could give. Frames carry
  only the camera pose, so each frame's "body" is the camera's footprint: on the floor
  (z = 0) under the camera, level, heading the camera's; T_body_cam (its height, pitch,
  roll jitter) is given to PnP as a calibration would, the planar pose (x, y, θ) is what
  is estimated.

Hook for association and PnP rows: :func:`iter_frames` yields each frame with its
ground truth; :func:`iter_readings` runs the reader and yields (frame, reading, timings).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from rapidfuzz.distance import Levenshtein

from localizer.errors import MapError
from localizer.io.prior_map import load_prior_map
from localizer.map import PriorMap
from localizer.perception.detect import quad_iou
from localizer.perception.dictionary import SignDictionary, normalize_text
from localizer.perception.fix import SignFixer
from localizer.perception.matching import PlanarPose
from localizer.perception.pnp import PnPParams, solve_plate_pnp
from localizer.perception.reader import ReaderParams, SignReader
from localizer.perception.recognize import RapidOcrFullFrame, make_recognizer
from localizer.perception.rectify import rectify_plate
from localizer.perception.types import FrameReading, SignObservation, TextRead
from localizer.types import CameraInfo, PoseFix

RANGE_BINS_M = ((0.0, 5.0), (5.0, 8.0), (8.0, 12.0), (12.0, 16.0), (16.0, 20.0), (20.0, 25.0))
IOU_MATCH = 0.5
MIN_UNOCCLUDED = 0.8  # "care" plates: at least this share unoccluded ...
MAX_BEARING_DEG = 65.0  # ... seen at most this far off their normal (a sliver beyond) ...
MIN_CONTRAST_DN = 10.0  # ... with at least this text contrast (dust, dirt, darkness)
PLATE_HEIGHT_M = 0.3  # to bin false positives by the range their size implies
PARTIAL_OVERLAP = 0.7  # a detection this much inside a plate in view is a piece of it
# [m] a fix whose stated position σ (major axis) is at most this is "confident": the issue's
# PnP p95 target, so the row shows what the fixes that claim that precision deliver
CONFIDENT_SIGMA_M = 0.15


@dataclass(frozen=True)
class GroundTruthPlate:
    """One plate in view, as the generator labelled it."""

    sign_id: int
    text: str
    corners_px: np.ndarray  # (4, 2) TL, TR, BR, BL
    corners_world_m: np.ndarray  # (4, 3)
    range_m: float
    bearing_deg: float
    height_px: float
    truncated: bool
    occluded: bool
    unoccluded_fraction: float
    readable: bool
    labelled: bool
    contrast_dn: float

    def counts(self, min_height_px: float) -> bool:
        """Whether a detector must find this plate ("care")."""
        return (
            self.labelled
            and not self.truncated
            and self.unoccluded_fraction >= MIN_UNOCCLUDED
            and self.height_px >= min_height_px
            and abs(self.bearing_deg) <= MAX_BEARING_DEG
            and self.contrast_dn >= MIN_CONTRAST_DN
        )


@dataclass
class EvalFrame:
    """One frame of the set, with its ground truth and its route's dictionary."""

    frame_id: str
    image: np.ndarray  # (H, W, 3) uint8 RGB
    camera: CameraInfo
    T_world_cam: np.ndarray  # (4, 4), camera (OpenCV) → map
    route: str
    kind: str  # target, pair, negative
    plates: list[GroundTruthPlate]
    dictionary: SignDictionary
    record: dict[str, Any] = field(repr=False)


def _plates(record: dict[str, Any]) -> list[GroundTruthPlate]:
    out = []
    for p in record.get("plates", []):
        if p.get("corners_px") is None:
            # Part of the plate is behind the camera (the generator gives no image
            # corners): nothing to match a detection against; such a plate fills the
            # frame and touches its border, so a detection of it is truncated anyway.
            continue
        out.append(GroundTruthPlate(
            sign_id=int(p["sign_id"]), text=str(p["text"]),
            corners_px=np.asarray(p["corners_px"], dtype=float),
            corners_world_m=np.asarray(p["corners_world_m"], dtype=float),
            range_m=float(p["range_m"]), bearing_deg=float(p["bearing_deg"]),
            height_px=float(p["height_px"]), truncated=bool(p["truncated"]),
            occluded=bool(p["occluded"]),
            unoccluded_fraction=float(p.get("unoccluded_fraction", 1.0)),
            readable=bool(p["readable"]), labelled=p.get("label_index") is not None,
            contrast_dn=float(p.get("contrast_dn") or 0.0),
        ))
    return out


def _dictionaries(root: Path, routes: set[str]) -> dict[str, SignDictionary]:
    out = {}
    for route in sorted(routes):
        try:
            out[route] = SignDictionary.from_map(load_prior_map(root / "maps" / route))
        except MapError as err:
            raise SystemExit(f"{root}: no usable prior map for route {route!r}: {err}") from err
    return out


def _records(root: Path, split: str, limit: int | None) -> list[dict[str, Any]]:
    path = root / f"frames_{split}.jsonl"
    if not path.is_file():
        raise SystemExit(f"{path} not found: is {root} a 'minesim signs' output folder?")
    with path.open(encoding="utf-8") as fh:
        records = [json.loads(line) for line in fh if line.strip()]
    return records[:limit] if limit else records


def iter_frames(root: str | Path, split: str = "test", limit: int | None = None
                ) -> Iterator[EvalFrame]:
    """Every frame of ``root``'s ``split`` with its ground truth (hook for more rows)."""
    root = Path(root)
    records = _records(root, split, limit)
    dictionaries = _dictionaries(root, {r["route"] for r in records})
    for record in records:
        bgr = cv2.imread(str(root / record["image"]), cv2.IMREAD_COLOR)
        if bgr is None:
            raise SystemExit(f"{root / record['image']}: cannot read the image")
        K = np.asarray(record["K"], dtype=float)
        camera = CameraInfo(int(record["width_px"]), int(record["height_px"]), K, np.eye(4))
        yield EvalFrame(
            frame_id=str(record["id"]), image=cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB),
            camera=camera, T_world_cam=np.asarray(record["T_world_cam"], dtype=float),
            route=str(record["route"]), kind=str(record.get("kind", "")),
            plates=_plates(record), dictionary=dictionaries[record["route"]], record=record,
        )


@dataclass
class FrameTimings:
    detect_rectify_ms: float
    recognize_ms: float  # rectification again, recognition, dictionary: read_detections
    n_crops: int
    detect_ms: float = math.nan  # the detector alone

    @property
    def whole_frame_ms(self) -> float:
        """What ``SignReader.read`` costs: detection, then read_detections (which
        rectifies the crops itself)."""
        return self.detect_ms + self.recognize_ms


def iter_readings(
    frames: Iterator[EvalFrame], params: ReaderParams | None = None, read_text: bool = True
) -> Iterator[tuple[EvalFrame, FrameReading, FrameTimings]]:
    """Run the sign reader on each frame: (frame, reading, timings). With ``read_text``
    False the recognizer is skipped (detections come back unread)."""
    params = params or ReaderParams()
    recognizer = make_recognizer(params.recognizer) if read_text else _Unread()
    readers: dict[int, SignReader] = {}
    for frame in frames:
        reader = readers.get(id(frame.dictionary))
        if reader is None:
            reader = SignReader(frame.dictionary, frame.camera, params, recognizer)
            readers[id(frame.dictionary)] = reader
        t0 = time.perf_counter()
        result = reader.detector.detect(frame.image, (frame.camera.width_px,
                                                      frame.camera.height_px))
        t_detected = time.perf_counter()
        crops = [rectify_plate(frame.image, d.corners_px, frame.camera.K, params.rectify)
                 for d in result.detections
                 if not d.truncated and d.height_px >= params.min_read_height_px]
        t1 = time.perf_counter()
        reading = reader.read_detections(frame.image, result)  # rectifies again (cheap)
        t2 = time.perf_counter()
        yield frame, reading, FrameTimings((t1 - t0) * 1e3, (t2 - t1) * 1e3, len(crops),
                                           (t_detected - t0) * 1e3)


class _Unread:
    name = "none"

    def recognize(self, crops: list[np.ndarray]) -> list[TextRead]:
        return [TextRead("", 0.0) for _ in crops]


# --- metrics --------------------------------------------------------------------------


@dataclass
class DetectionCounts:
    tp: int = 0
    fp: int = 0
    fn: int = 0
    corner_errors_px: list[float] = field(default_factory=list)  # max corner error per TP

    def row(self) -> tuple[float, float, float]:
        p = self.tp / (self.tp + self.fp) if self.tp + self.fp else math.nan
        r = self.tp / (self.tp + self.fn) if self.tp + self.fn else math.nan
        f1 = 2 * p * r / (p + r) if p + r > 0 else math.nan
        return p, r, f1


def _bin_of(range_m: float) -> int | None:
    for i, (lo, hi) in enumerate(RANGE_BINS_M):
        if lo <= range_m < hi:
            return i
    return None


@dataclass
class Matching:
    """Detections of one frame matched to its ground truth."""

    plate_of_observation: list[int | None]  # index into frame.plates, or None (FP)
    observation_of_plate: dict[int, int]


def match_frame(frame: EvalFrame, observations: tuple[SignObservation, ...]) -> Matching:
    """Greedy one-to-one matching of non-truncated observations to plates by IoU."""
    pairs = []
    for i, obs in enumerate(observations):
        for j, plate in enumerate(frame.plates):
            iou = quad_iou(obs.corners_px, plate.corners_px)
            if iou >= IOU_MATCH:
                pairs.append((iou, i, j))
    pairs.sort(reverse=True)
    of_obs: list[int | None] = [None] * len(observations)
    of_plate: dict[int, int] = {}
    for _, i, j in pairs:
        if of_obs[i] is None and j not in of_plate:
            of_obs[i] = j
            of_plate[j] = i
    return Matching(of_obs, of_plate)


def _recognition_row(reads: list[tuple[str, str, str]]) -> dict[str, Any]:
    """A recognition row from (truth, raw read, read after the dictionary) triples: CER
    and exact match raw and corrected, wrong accepts (a wrong valid text) and rejections."""
    cer_raw, exact_raw = _cer_exact([(truth, raw) for truth, raw, _ in reads])
    cer_dict, exact_dict = _cer_exact([(truth, text) for truth, _, text in reads])
    return {"plates": len(reads), "cer_raw": cer_raw, "exact_raw": exact_raw,
            "cer_dict": cer_dict, "exact_dict": exact_dict,
            "wrong_accepts": sum(bool(text) and text != truth for truth, _, text in reads),
            "rejected": sum(not text for _, _, text in reads)}


def _cer_exact(pairs: list[tuple[str, str]]) -> tuple[float, float]:
    """Corpus CER (edits / reference characters) and exact-match rate of (truth, read)."""
    if not pairs:
        return math.nan, math.nan
    edits = sum(Levenshtein.distance(normalize_text(t), normalize_text(r)) for t, r in pairs)
    chars = sum(len(normalize_text(t)) for t, _ in pairs)
    exact = sum(normalize_text(t) == normalize_text(r) for t, r in pairs)
    return edits / max(chars, 1), exact / len(pairs)


def _full_frame_text(reads: list[Any], plate: GroundTruthPlate) -> str:
    """rapidocr's lines whose box centre lies in the plate, joined left to right."""
    quad = plate.corners_px.astype(np.float32).reshape(-1, 1, 2)
    inside = []
    for r in reads:
        centre = r.box_px.mean(axis=0)
        if cv2.pointPolygonTest(quad, (float(centre[0]), float(centre[1])), False) >= 0:
            inside.append((float(centre[0]), r.read.text))
    return " ".join(text for _, text in sorted(inside))


def _percentile(values: list[float], q: float) -> float:
    return float(np.percentile(values, q)) if values else math.nan


def _fmt(value: float, digits: int = 3) -> str:
    return "—" if value is None or (isinstance(value, float) and math.isnan(value)) else (
        f"{value:.{digits}f}")


def evaluate(args: argparse.Namespace) -> dict[str, Any]:
    params = ReaderParams(recognizer=args.recognizer) if args.recognizer else ReaderParams()
    min_h = params.detector.min_height_px
    max_range = args.max_range_m
    overall = DetectionCounts()
    by_bin = [DetectionCounts() for _ in RANGE_BINS_M]
    truncated_plates = 0
    truncated_fixable = 0  # plates cut by the border with a non-truncated detection
    detect_ms: list[float] = []
    no_plate_ms: list[float] = []
    rec_ms_per_crop: list[float] = []
    read_frame_ms: list[float] = []  # whole frames with a plate read: detect to dictionary
    plate_reads: list[tuple[str, str, str]] = []  # (truth, raw, corrected); a miss reads ""
    detected_reads: list[tuple[str, str, str]] = []  # the same, of the plates detected
    full_frame_jobs: list[tuple[EvalFrame, list[GroundTruthPlate]]] = []
    n_frames = 0
    partial = 0
    statuses: dict[str, int] = {}

    geometry = GeometryRows(Path(args.dir), args.prior_sigma_m, args.prior_sigma_deg, max_range,
                            PnPParams(corner_sigma_px=args.corner_sigma_px),
                            floor_noise_px=args.floor_noise_px)
    frames = iter_frames(args.dir, args.split, args.limit)
    for frame, reading, timing in iter_readings(frames, params, read_text=not args.no_ocr):
        n_frames += 1
        statuses[reading.status] = statuses.get(reading.status, 0) + 1
        detect_ms.append(timing.detect_rectify_ms)
        if timing.n_crops:
            rec_ms_per_crop.append(timing.recognize_ms / timing.n_crops)
            read_frame_ms.append(timing.whole_frame_ms)
        if not any(p.labelled for p in frame.plates) and not reading.observations:
            no_plate_ms.append(timing.detect_rectify_ms)
        whole = tuple(o for o in reading.observations if not o.truncated)
        matching = match_frame(frame, whole)
        if not args.no_ocr:
            geometry.add(frame, reading, whole, matching)
        for j, plate in enumerate(frame.plates):
            if plate.truncated and plate.labelled:
                truncated_plates += 1
                truncated_fixable += j in matching.observation_of_plate
            care = plate.counts(min_h)
            found = j in matching.observation_of_plate
            b = _bin_of(plate.range_m)
            if care and b is not None:
                counts = by_bin[b]
                counts.tp += found
                counts.fn += not found
            if care and plate.range_m <= max_range:
                overall.tp += found
                overall.fn += not found
            if care and found:
                obs = whole[matching.observation_of_plate[j]]
                err = float(np.max(np.linalg.norm(obs.corners_px - plate.corners_px, axis=1)))
                if b is not None:
                    by_bin[b].corner_errors_px.append(err)
                if plate.range_m <= max_range:
                    overall.corner_errors_px.append(err)
            if plate.readable and plate.labelled and plate.range_m <= max_range:
                obs = whole[matching.observation_of_plate[j]] if found else None
                read = (plate.text, "", "") if obs is None else (plate.text, obs.text_raw,
                                                                 obs.text)
                plate_reads.append(read)
                if obs is not None:
                    detected_reads.append(read)
        for i, obs in enumerate(whole):
            if matching.plate_of_observation[i] is not None:
                continue  # a true positive, or a match to a plate that does not count
            if inside_some_plate(obs, frame.plates):
                partial += 1  # a piece of a plate (occluded, truncated): not a non-plate
                continue
            est_range = implied_range_m(frame, obs.corners_px)
            b = _bin_of(est_range)
            if b is not None:
                by_bin[b].fp += 1
            if est_range <= max_range:
                overall.fp += 1
        readable = [p for p in frame.plates
                    if p.readable and p.labelled and p.range_m <= max_range]
        if readable and len(full_frame_jobs) < args.full_frame_limit:
            full_frame_jobs.append((frame, readable))

    results: dict[str, Any] = {
        "frames": n_frames, "statuses": statuses, "recognizer": params.recognizer,
    }
    p, r, f1 = overall.row()
    results["detection"] = {
        "max_range_m": max_range, "precision": p, "recall": r, "f1": f1,
        "tp": overall.tp, "fp": overall.fp, "fn": overall.fn,
        "corner_err_px_median": _percentile(overall.corner_errors_px, 50),
        "corner_err_px_p95": _percentile(overall.corner_errors_px, 95),
        "by_range": [
            {"bin_m": list(RANGE_BINS_M[i]), "precision": c.row()[0], "recall": c.row()[1],
             "f1": c.row()[2], "tp": c.tp, "fp": c.fp, "fn": c.fn,
             "corner_err_px_median": _percentile(c.corner_errors_px, 50),
             "corner_err_px_p95": _percentile(c.corner_errors_px, 95)}
            for i, c in enumerate(by_bin)
        ],
        "partial_plate_detections": partial,
        "truncated_plates": truncated_plates,
        "truncated_with_untruncated_detection": truncated_fixable,
    }
    results["latency_ms"] = {
        "detect_rectify_mean": statistics.fmean(detect_ms) if detect_ms else math.nan,
        "detect_rectify_p95": _percentile(detect_ms, 95),
        "no_plate_frames": len(no_plate_ms),
        "no_plate_mean": statistics.fmean(no_plate_ms) if no_plate_ms else math.nan,
        "no_plate_p95": _percentile(no_plate_ms, 95),
        "no_plate_max": max(no_plate_ms) if no_plate_ms else math.nan,
    }
    if not args.no_ocr:
        results["recognition_plate_path"] = _recognition_row(plate_reads)
        results["recognition_plate_path_detected"] = _recognition_row(detected_reads)
        results["latency_ms"]["recognizer_per_crop_mean"] = (
            statistics.fmean(rec_ms_per_crop) if rec_ms_per_crop else math.nan)
        results["latency_ms"]["read_frames"] = len(read_frame_ms)
        results["latency_ms"]["read_frame_mean"] = (
            statistics.fmean(read_frame_ms) if read_frame_ms else math.nan)
        results["latency_ms"]["read_frame_p95"] = _percentile(read_frame_ms, 95)
        results["recognition_gt_crops"] = _gt_crops(Path(args.dir), args.split, params,
                                                    args.limit)
        if args.full_frame_limit > 0:
            results["recognition_full_frame"] = _full_frame(full_frame_jobs)
        results.update(geometry.results())
    return results


def inside_some_plate(obs: SignObservation, plates: list[GroundTruthPlate]) -> bool:
    """Whether most of ``obs`` lies on one plate in view (e.g. the visible part of an
    occluded plate): such a detection is not counted as a false positive."""
    box = cv2.convexHull(obs.corners_px.astype(np.float32).reshape(-1, 1, 2))
    area = cv2.contourArea(box)
    for plate in plates:
        quad = cv2.convexHull(plate.corners_px.astype(np.float32).reshape(-1, 1, 2))
        inter, _ = cv2.intersectConvexConvex(box, quad)
        if area > 0 and inter / area >= PARTIAL_OVERLAP:
            return True
    return False


def implied_range_m(frame: EvalFrame, corners_px: np.ndarray) -> float:
    """The range a detection implies if it is a plate of the usual height (how a false
    positive is put in a range bin)."""
    return float(frame.camera.K[1, 1]) * PLATE_HEIGHT_M / max(_height(corners_px), 1e-6)


def _height(c: np.ndarray) -> float:
    return 0.5 * float(np.linalg.norm(c[3] - c[0]) + np.linalg.norm(c[2] - c[1]))


def _gt_crops(root: Path, split: str, params: ReaderParams, limit: int | None
              ) -> dict[str, Any]:
    """The recognizer alone, on the generator's crops (rectified from true corners)."""
    path = root / f"rec_{split}.txt"
    if not path.is_file():
        return {"crops": 0}
    records = _records(root, split, limit)
    route_of = {str(r["id"]): str(r["route"]) for r in records}
    dictionaries = _dictionaries(root, set(route_of.values()))
    items = []
    for line in path.read_text(encoding="utf-8").splitlines():
        if "\t" not in line:
            continue
        rel, text = line.split("\t", 1)
        route = route_of.get(Path(rel).name.split("_")[0])
        if route is None:  # a frame past --limit
            continue
        bgr = cv2.imread(str(root / rel), cv2.IMREAD_COLOR)
        if bgr is not None:
            items.append((text, route, cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)))
    recognizer = make_recognizer(params.recognizer)
    t0 = time.perf_counter()
    reads = recognizer.recognize([crop for _, _, crop in items])
    elapsed = time.perf_counter() - t0
    row = _recognition_row([
        (text, read.text, dictionaries[route].correct(read.text).text
         if read.confidence >= params.min_confidence else "")
        for (text, route, _), read in zip(items, reads, strict=True)])
    return {"crops": len(items), **row, "ms_per_crop": elapsed * 1e3 / max(len(items), 1)}


def _full_frame(jobs: list[tuple[EvalFrame, list[GroundTruthPlate]]]) -> dict[str, Any]:
    """rapidocr det + rec on whole frames, read back per plate, then the dictionary."""
    ocr = RapidOcrFullFrame()
    plate_reads, times = [], []
    for frame, plates in jobs:
        t0 = time.perf_counter()
        reads = ocr.read(frame.image)
        times.append((time.perf_counter() - t0) * 1e3)
        for plate in plates:
            text = _full_frame_text(reads, plate)
            plate_reads.append((plate.text, text, frame.dictionary.correct(text).text))
    return {"frames": len(jobs), **_recognition_row(plate_reads),
            "ms_per_frame_mean": statistics.fmean(times) if times else math.nan}


# --- association and PnP rows (seed Appendix B) ---------------------------------------


def _footprint(T_world_cam: np.ndarray) -> tuple[PlanarPose, np.ndarray]:
    """The true planar "body" under a camera (level, on z = 0, the camera's heading) and
    T_body_cam, camera → that body."""
    forward = T_world_cam[:3, 2]
    body = PlanarPose(float(T_world_cam[0, 3]), float(T_world_cam[1, 3]),
                      math.atan2(float(forward[1]), float(forward[0])))
    return body, np.linalg.inv(body.T_world_body()) @ T_world_cam


def _pose_error(x_m: float, y_m: float, theta_rad: float,
                body: PlanarPose) -> tuple[float, float]:
    """(position error [m], absolute heading error [rad]) of a planar pose."""
    return (math.hypot(x_m - body.x_m, y_m - body.y_m),
            abs(math.remainder(theta_rad - body.theta_rad, 2 * math.pi)))


def _heading_conditioned_error(fix: PoseFix, body: PlanarPose) -> tuple[float, float]:
    """(position error [m], NaN: no heading of its own) of ``fix`` conditioned on the true
    heading: its position moved by Σ_xy,θ / Σ_θθ × (true − fixed heading), the Gaussian
    conditional mean."""
    cov = np.asarray(fix.covariance, dtype=float)
    heading_error = math.remainder(body.theta_rad - fix.theta_rad, 2 * math.pi)
    x_m, y_m = np.array([fix.x_m, fix.y_m]) + cov[:2, 2] / cov[2, 2] * heading_error
    return math.hypot(x_m - body.x_m, y_m - body.y_m), math.nan


def _exact_map(surveyed: PriorMap, plates: list[GroundTruthPlate]) -> PriorMap:
    """The surveyed map with the landmarks of these plates at their true geometry (the
    generator's world corners): PnP's error against it is perception's alone."""
    true_by_id = {}
    for plate in plates:
        top_left, top_right, _, bottom_left = plate.corners_world_m
        right = (top_right - top_left) / np.linalg.norm(top_right - top_left)
        up = (top_left - bottom_left) / np.linalg.norm(top_left - bottom_left)
        normal = np.cross(right, up)  # Landmark.plate_frame: right = up x normal
        centre = plate.corners_world_m.mean(axis=0)
        true_by_id[plate.sign_id] = (centre, normal / np.linalg.norm(normal))
    landmarks = []
    for lm in surveyed.landmarks:
        if lm.id in true_by_id:
            centre, normal = true_by_id[lm.id]
            lm = replace(lm, position_m=centre, normal=normal,
                         mounting_height_m=float(centre[2]))
        landmarks.append(lm)
    return replace(surveyed, landmarks=tuple(landmarks))


class GeometryRows:
    """Association and PnP figures, accumulated frame by frame through the eval hook."""

    def __init__(self, root: Path, prior_sigma_m: float, prior_sigma_deg: float,
                 max_range_m: float, pnp: PnPParams, seed: int = 0,
                 floor_noise_px: tuple[float, ...] = ()) -> None:
        self.root = root
        self.pnp = pnp
        self.prior_sigma_m = prior_sigma_m
        self.prior_sigma_rad = math.radians(prior_sigma_deg)
        self.max_range_m = max_range_m
        self.rng = np.random.default_rng(seed)  # prior-pose errors
        self.maps: dict[str, PriorMap] = {}
        self.outcomes = {"correct": 0, "wrong": 0, "rejected": 0}
        self.outcomes_in_range = {"correct": 0, "wrong": 0, "rejected": 0}
        self.reasons: dict[str, int] = {}
        self.wrong_cases: list[str] = []
        self.fix_errors: list[tuple[float, float]] = []  # (position [m], heading [rad])
        self.fix_ranges_m: list[float] = []  # the plate's true range, per fix
        self.confident_fix_errors: list[tuple[float, float]] = []  # stated σ <= CONFIDENT_SIGMA_M
        self.solved_errors: list[tuple[float, float]] = []  # before the information gate
        # The fixes' positions given the true heading, by their own covariance: what a
        # fusion whose heading is right (a gyro's, between fixes) takes from them.
        self.heading_conditioned_errors: list[tuple[float, float]] = []
        self.true_corner_errors: list[tuple[float, float]] = []  # generator's corners
        # The same two rows against the plates' true geometry: what perception and PnP
        # give with the map's survey error (position and normal) taken out.
        self.exact_map_fix_errors: list[tuple[float, float]] = []
        self.exact_map_true_corner_errors: list[tuple[float, float]] = []
        # PnP's precision floor: the true corners with N(0, σ²) px added to each
        # coordinate, against the error-free map, per σ: (range [m], position, heading).
        self.floor_noise_px = floor_noise_px
        self.floor_rng = np.random.default_rng(seed + 1)  # apart from the prior's draws
        self.floor_errors: dict[float, list[tuple[float, float, float]]] = {
            s: [] for s in floor_noise_px}

    def _map(self, route: str) -> PriorMap:
        if route not in self.maps:
            self.maps[route] = load_prior_map(self.root / "maps" / route)
        return self.maps[route]

    def add(self, frame: EvalFrame, reading: FrameReading,
            whole: tuple[SignObservation, ...], matching: Matching) -> None:
        body, T_body_cam = _footprint(frame.T_world_cam)
        camera = CameraInfo(frame.camera.width_px, frame.camera.height_px, frame.camera.K,
                            T_body_cam)
        surveyed = self._map(frame.route)
        exact = _exact_map(surveyed, frame.plates)
        noise = self.rng.normal(0.0, 1.0, 3)
        prior = PlanarPose(body.x_m + self.prior_sigma_m * noise[0],
                           body.y_m + self.prior_sigma_m * noise[1],
                           body.theta_rad + self.prior_sigma_rad * noise[2])
        # PnP alone: the generator's exact corners of every whole, unoccluded plate in
        # range, with its landmark: what PnP gives when the corners are right.
        for plate in frame.plates:
            if (plate.labelled and not plate.truncated and plate.range_m <= self.max_range_m
                    and plate.unoccluded_fraction >= MIN_UNOCCLUDED):
                for prior_map, rows in ((surveyed, self.true_corner_errors),
                                        (exact, self.exact_map_true_corner_errors)):
                    solved = solve_plate_pnp(plate.corners_px, prior_map.landmark(plate.sign_id),
                                             camera, prior, self.pnp)
                    if solved.fix is not None:
                        rows.append(_pose_error(solved.fix.x_m, solved.fix.y_m,
                                                solved.fix.theta_rad, body))
                for sigma_px, floor_rows in self.floor_errors.items():
                    noisy = plate.corners_px + self.floor_rng.normal(0.0, sigma_px, (4, 2))
                    solved = solve_plate_pnp(noisy, exact.landmark(plate.sign_id), camera,
                                             prior, replace(self.pnp, corner_sigma_px=sigma_px))
                    if solved.fix is not None:
                        floor_rows.append((plate.range_m, *_pose_error(
                            solved.fix.x_m, solved.fix.y_m, solved.fix.theta_rad, body)))
        if not whole:
            return
        reading = FrameReading(reading.status, whole, t_s=reading.t_s)
        self._fixes(frame, reading, matching, camera, surveyed, prior, body)
        outcomes = SignFixer(exact, camera, pnp=self.pnp).fix_frame(reading, prior)
        for i, outcome in enumerate(outcomes):
            j = matching.plate_of_observation[i]
            plate = frame.plates[j] if j is not None else None
            if (outcome.fix is not None and plate is not None
                    and outcome.landmark_id == plate.sign_id
                    and plate.range_m <= self.max_range_m):
                self.exact_map_fix_errors.append(
                    _pose_error(outcome.fix.x_m, outcome.fix.y_m, outcome.fix.theta_rad, body))

    def _fixes(self, frame: EvalFrame, reading: FrameReading, matching: Matching,
               camera: CameraInfo, prior_map: PriorMap, prior: PlanarPose,
               body: PlanarPose) -> None:
        """Association and fix rows of one frame's readings against the surveyed map."""
        outcomes = SignFixer(prior_map, camera, pnp=self.pnp).fix_frame(reading, prior)
        for i, outcome in enumerate(outcomes):
            j = matching.plate_of_observation[i]
            plate = frame.plates[j] if j is not None else None
            in_range = plate is not None and plate.range_m <= self.max_range_m
            if outcome.landmark_id is None:
                verdict = "rejected"
            elif plate is not None and outcome.landmark_id == plate.sign_id:
                verdict = "correct"
            else:
                verdict = "wrong"
                self.wrong_cases.append(
                    f"frame {frame.frame_id}: read {outcome.observation.text!r}, matched "
                    f"{outcome.landmark_id}, truth "
                    f"{'none (false detection)' if plate is None else plate.sign_id}")
            self.outcomes[verdict] += 1
            if in_range:
                self.outcomes_in_range[verdict] += 1
            self.reasons[outcome.reason or "fix"] = self.reasons.get(outcome.reason or "fix",
                                                                     0) + 1
            pnp = outcome.pnp
            if verdict != "correct" or not in_range or pnp is None or pnp.body_pose is None:
                continue
            error = _pose_error(pnp.body_pose.x_m, pnp.body_pose.y_m, pnp.body_pose.theta_rad,
                                body)
            self.solved_errors.append(error)
            if outcome.fix is not None:
                self.fix_errors.append(error)
                self.fix_ranges_m.append(plate.range_m)
                self.heading_conditioned_errors.append(
                    _heading_conditioned_error(outcome.fix, body))
                sigma = math.sqrt(float(np.linalg.eigvalsh(outcome.fix.covariance[:2, :2])[-1]))
                if sigma <= CONFIDENT_SIGMA_M:
                    self.confident_fix_errors.append(error)

    def results(self) -> dict[str, Any]:
        def rates(counts: dict[str, int]) -> dict[str, Any]:
            n = sum(counts.values())
            return {"observations": n, **counts,
                    **{f"{k}_rate": (v / n if n else math.nan) for k, v in counts.items()}}

        def errors(rows: list[tuple[float, float]]) -> dict[str, Any]:
            pos = [r[0] for r in rows]
            head = [math.degrees(r[1]) for r in rows if not math.isnan(r[1])]
            return {"n": len(rows), "position_median_m": _percentile(pos, 50),
                    "position_p95_m": _percentile(pos, 95),
                    "heading_median_deg": _percentile(head, 50),
                    "heading_p95_deg": _percentile(head, 95)}

        return {
            "association": {
                "prior_sigma_m": self.prior_sigma_m,
                "prior_sigma_deg": math.degrees(self.prior_sigma_rad),
                "all": rates(self.outcomes), "within_range": rates(self.outcomes_in_range),
                "reasons": dict(sorted(self.reasons.items(), key=lambda kv: -kv[1])),
                "wrong_cases": self.wrong_cases[:20],
            },
            "pnp": {"max_range_m": self.max_range_m,
                    "corner_sigma_px": self.pnp.corner_sigma_px,
                    "fixes": errors(self.fix_errors),
                    "fixes_by_range": [
                        {"bin_m": [lo, hi], **errors([e for e, r in zip(
                            self.fix_errors, self.fix_ranges_m, strict=True) if lo <= r < hi])}
                        for lo, hi in RANGE_BINS_M if lo < self.max_range_m],
                    "confident_sigma_m": CONFIDENT_SIGMA_M,
                    "confident_fixes": errors(self.confident_fix_errors),
                    "solved_before_information_gate": errors(self.solved_errors),
                    "fixes_given_true_heading": errors(self.heading_conditioned_errors),
                    "fixes_from_true_corners": errors(self.true_corner_errors),
                    "exact_map_fixes": errors(self.exact_map_fix_errors),
                    "exact_map_fixes_from_true_corners":
                        errors(self.exact_map_true_corner_errors),
                    "precision_floor": [
                        {"noise_px": sigma_px, "all": errors([r[1:] for r in rows]),
                         "by_range": [{"bin_m": [lo, hi], **errors(
                             [r[1:] for r in rows if lo <= r[0] < hi])}
                             for lo, hi in RANGE_BINS_M if lo < self.max_range_m]}
                        for sigma_px, rows in self.floor_errors.items()]},
        }


def print_geometry(results: dict[str, Any]) -> None:
    a, p = results["association"], results["pnp"]
    print(f"Association (joint likelihood), prior error {a['prior_sigma_m']:.2f} m per axis, "
          f"{a['prior_sigma_deg']:.1f} deg")
    print("  observations                 n   correct     wrong  rejected")
    for name, key in (("all non-truncated", "all"),
                      (f"of plates <= {p['max_range_m']:g} m", "within_range")):
        row = a[key]
        print(f"  {name:24s} {row['observations']:6d}  {_fmt(row['correct_rate']):>8} "
              f"{_fmt(row['wrong_rate'], 4):>9} {_fmt(row['rejected_rate']):>9}")
    print("  outcomes: " + ", ".join(f"{k} {v}" for k, v in a["reasons"].items()))
    for case in a["wrong_cases"]:
        print(f"  wrong: {case}")
    print(f"PnP against ground truth, plates <= {p['max_range_m']:g} m, correct association, "
          f"corner sigma the detector's (else {p['corner_sigma_px']:g} px)")
    print("                                  n   pos median   pos p95  heading median   p95")
    for name, key in (("fixes (all gates)", "fixes"),
                      (f"  of them stated σ <= {p['confident_sigma_m']:g} m", "confident_fixes"),
                      ("  all fixes, given true heading", "fixes_given_true_heading"),
                      ("solved, before the info gate", "solved_before_information_gate"),
                      ("fixes from the true corners", "fixes_from_true_corners"),
                      ("error-free map: fixes", "exact_map_fixes"),
                      ("  from the true corners", "exact_map_fixes_from_true_corners")):
        _print_pnp_row(name, p[key])
        if key == "fixes":
            for row in p["fixes_by_range"]:
                lo, hi = row["bin_m"]
                _print_pnp_row(f"  range {lo:g}-{hi:g} m", row)
    if p["precision_floor"]:
        print("  precision floor: error-free map, the true corners + N(0, σ²) px per "
              "coordinate")
    for floor in p["precision_floor"]:
        _print_pnp_row(f"σ = {floor['noise_px']:g} px", floor["all"])
        for row in floor["by_range"]:
            lo, hi = row["bin_m"]
            _print_pnp_row(f"  range {lo:g}-{hi:g} m", row)


def _print_pnp_row(name: str, row: dict[str, Any]) -> None:
    def degrees(value: float) -> str:
        return "—" if math.isnan(value) else f"{value:.2f}°"

    print(f"  {name:29s} {row['n']:5d}  {_fmt(row['position_median_m']):>9} m "
          f"{_fmt(row['position_p95_m']):>7} m  {degrees(row['heading_median_deg']):>10}"
          f"  {degrees(row['heading_p95_deg']):>6}")


def print_table(results: dict[str, Any]) -> None:
    d = results["detection"]
    print(f"frames: {results['frames']}  statuses: {results['statuses']}")
    print(f"load average (1/5/15 min): {os.getloadavg()}")
    print()
    print(f"Detection (IoU >= {IOU_MATCH}), range <= {d['max_range_m']} m")
    print(f"  precision {_fmt(d['precision'])}  recall {_fmt(d['recall'])}  "
          f"F1 {_fmt(d['f1'])}  (TP {d['tp']}, FP {d['fp']}, FN {d['fn']})")
    print(f"  max corner error of matches [px]: median {_fmt(d['corner_err_px_median'], 2)}"
          f"  p95 {_fmt(d['corner_err_px_p95'], 2)}")
    print("  by range   precision  recall     F1   TP   FP   FN  corner err median/p95 [px]")
    for row in d["by_range"]:
        lo, hi = row["bin_m"]
        print(f"  {lo:4.0f}-{hi:<4.0f}  {_fmt(row['precision']):>8}  {_fmt(row['recall']):>6} "
              f"{_fmt(row['f1']):>6} {row['tp']:4d} {row['fp']:4d} {row['fn']:4d}  "
              f"{_fmt(row['corner_err_px_median'], 2)}/{_fmt(row['corner_err_px_p95'], 2)}")
    print(f"  plates cut by the border: {d['truncated_plates']}, given a non-truncated "
          f"detection: {d['truncated_with_untruncated_detection']}; detections of part of a "
          f"plate (not counted): {d['partial_plate_detections']}")
    print()
    if "recognition_plate_path" in results:
        print("Recognition on readable plates            plates   CER raw  exact raw  "
              "CER dict  exact dict  wrong accepts  rejected")
        rec = results["recognizer"]
        for name, key in ((f"plate path (detect+rectify+{rec})", "recognition_plate_path"),
                          ("  of them detected", "recognition_plate_path_detected"),
                          (f"{rec} on the generator's crops", "recognition_gt_crops"),
                          ("full-frame rapidocr det+rec", "recognition_full_frame")):
            row = results.get(key)
            if not row or not row.get("plates"):
                continue
            print(f"  {name:40s} {row['plates']:6d}  {_fmt(row['cer_raw']):>7}  "
                  f"{_fmt(row['exact_raw']):>9}  {_fmt(row['cer_dict']):>8}  "
                  f"{_fmt(row['exact_dict']):>10}  {row['wrong_accepts']:13d}  "
                  f"{row['rejected']:8d}")
        print()
    if "association" in results:
        print_geometry(results)
        print()
    lat = results["latency_ms"]
    print("Latency [ms] (this machine)")
    print(f"  detection + rectification per frame: mean {_fmt(lat['detect_rectify_mean'], 2)}"
          f"  p95 {_fmt(lat['detect_rectify_p95'], 2)}")
    print(f"  frames with no plate ({lat['no_plate_frames']}): mean "
          f"{_fmt(lat['no_plate_mean'], 2)}  p95 {_fmt(lat['no_plate_p95'], 2)}  max "
          f"{_fmt(lat['no_plate_max'], 2)}")
    if "recognizer_per_crop_mean" in lat:
        print(f"  {results['recognizer']} recognizer per crop (plate path): "
              f"{_fmt(lat['recognizer_per_crop_mean'], 1)}")
        print(f"  whole frame with a plate read ({lat['read_frames']} frames; detection, "
              f"rectification, recognition, dictionary): mean "
              f"{_fmt(lat['read_frame_mean'], 2)}  p95 {_fmt(lat['read_frame_p95'], 2)}")
        gt = results.get("recognition_gt_crops", {})
        if gt.get("crops"):
            print(f"  {results['recognizer']} recognizer per crop (ground-truth crops): "
                  f"{_fmt(gt['ms_per_crop'], 1)}")
    ff = results.get("recognition_full_frame")
    if ff:
        print(f"  full-frame rapidocr det+rec per frame ({ff['frames']} frames): "
              f"{_fmt(ff['ms_per_frame_mean'], 1)}")


def _noise_levels(text: str) -> tuple[float, ...]:
    try:
        levels = tuple(float(v) for v in text.split(",") if v.strip())
    except ValueError as err:
        raise argparse.ArgumentTypeError(
            f"not a comma-separated list of numbers: {text!r}") from err
    if not all(math.isfinite(v) and v > 0 for v in levels):
        raise argparse.ArgumentTypeError(f"noise levels must be finite and > 0: {text!r}")
    return levels


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dir", type=Path, help="a 'minesim signs' output folder")
    parser.add_argument("--split", default="test")
    parser.add_argument("--limit", type=int, default=None, help="first N frames only")
    parser.add_argument("--max-range-m", type=float, default=12.0)
    parser.add_argument("--no-ocr", action="store_true", help="detection and latency only")
    parser.add_argument("--recognizer", default=None,
                        help="recognizer backend (default: ReaderParams', the CRNN)")
    parser.add_argument("--full-frame-limit", type=int, default=150,
                        help="frames (with readable plates) for full-frame OCR; 0: none")
    parser.add_argument("--prior-sigma-m", type=float, default=0.5,
                        help="prior pose error for matching and PnP, per axis [m]")
    parser.add_argument("--prior-sigma-deg", type=float, default=1.0,
                        help="prior heading error [deg]")
    parser.add_argument("--corner-sigma-px", type=float, default=PnPParams().corner_sigma_px,
                        help="corner noise PnP assumes (covariance and gates) where the "
                        "detector states none, and for the true corners [px]")
    parser.add_argument("--floor-noise-px", type=_noise_levels, default=(0.1, 0.25),
                        help="comma-separated corner noise levels [px] of PnP's precision "
                        "floor rows; '' for none")
    parser.add_argument("--json", type=Path, default=None, help="also write the figures")
    args = parser.parse_args(argv)
    if not args.dir.is_dir():
        parser.error(f"{args.dir} is not a folder")
    results = evaluate(args)
    print_table(results)
    if args.json is not None:
        tmp = args.json.with_name(args.json.name + ".tmp")
        tmp.write_text(json.dumps(results, indent=1, default=float), encoding="utf-8")
        tmp.replace(args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
