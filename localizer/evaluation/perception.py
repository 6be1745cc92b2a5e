"""Sign perception evaluated on a held-out sign-image set (:mod:`localizer.io.signs`).

:func:`evaluate_perception` runs the sign reader (:class:`~localizer.perception.reader.
SignReader`) over every frame of a split and returns a :class:`~localizer.evaluation.
perception_rows.PerceptionReport`; :func:`~localizer.evaluation.perception_table.
format_table` prints it. The evaluation's own numbers are
:class:`~localizer.evaluation.perception_rows.PerceptionEvalParams`; the reader's and
PnP's are :class:`~localizer.perception.reader.ReaderParams` and
:class:`~localizer.perception.pnp.PnPParams`.

Ground-truth rules:

* **Matching**: the non-truncated detections of a frame are matched one to one to its
  plates (those with image corners) greedily by quad IoU, highest first, at IoU >=
  ``iou_match``. Truncated detections never count as detections (they never give a fix).
* **Care plates** (:func:`~localizer.evaluation.perception_rows.is_care_plate`): a plate
  counts when it is labelled, fully in frame, at least ``min_unoccluded`` unoccluded, at
  least the detector's ``min_height_px`` tall, seen at most ``max_bearing_deg`` off its
  normal, with a text contrast of at least ``min_contrast_dn`` (below it dust, dirt or
  darkness hide the plate). A care plate matched is a true positive, unmatched a false
  negative. A detection matched to a plate that does not count (truncated, occluded,
  tiny, out of range) is neither right nor wrong; an unmatched detection lying at least
  ``partial_overlap`` inside a plate is a piece of it (counted apart, not a false
  positive); any other unmatched detection is a false positive, binned by the range a
  plate ``plate_height_m`` tall of its size would be at.
* **Readable plates** (:func:`~localizer.evaluation.perception_rows.is_readable_plate`):
  the set's ``readable`` flag, labelled and within ``max_range_m``.
* **The true pose**: frames carry only the camera pose, so each frame's "body" is the
  camera's footprint: on the floor (z = 0) under the camera, level, heading the camera's;
  T_body_cam (its height, pitch, roll) is given to PnP as a calibration would, and the
  planar pose (x, y, θ) is what is estimated (seed Appendix B.2).

Rows (all within ``max_range_m`` unless binned):

* **Detection**: precision, recall and F1, overall and by range bin (``range_bins_m``),
  and the largest corner distance of each match (median, p95); plates cut by the border
  and how many of them got a non-truncated detection (a truncated plate must not);
  detections of part of a plate.
* **Recognition**, on the readable plates: corpus CER and exact match, raw (normalized:
  upper case, no spaces) and after the route's dictionary, with wrong accepts (a wrong
  valid text: the dangerous case) and rejections; for the plate path (detector →
  rectification → recognizer → dictionary; a missed plate reads ""), for the plates the
  detector found (separating recognition from detection), for the recognizer alone on
  the set's crops (rectified from the true corners), and for full-frame OCR (its text
  boxes whose centre lies in the plate, joined left to right), when run.
* **Latency** on the machine that runs it: detection + rectification per frame (mean,
  p95), frames with no labelled plate and no detection (mean, p95, max), the reader's
  recognition per crop, whole frames with a crop read (detection to dictionary), the
  recognizer per crop on the set's crops, full-frame OCR per frame.
* **Association** (joint likelihood matching, seed Appendix B.1) of every non-truncated
  observation against the route's prior map, from a prior pose = the true pose plus
  N(0, ``prior_sigma_m``²) per axis and N(0, ``prior_sigma_deg``²): correct, wrong (another
  landmark, or a landmark for a false detection), rejected, and the outcome reasons.
* **PnP** (seed Appendix B.2), of correctly associated plates: position and heading error
  of the fixes (all gates passed) against the true pose, overall and by range bin; of the
  fixes stating a position σ (major axis) of at most ``confident_sigma_m``; of the fixes'
  positions given the true heading (moved by their own covariance's Σ_xy,θ / Σ_θθ: what a
  fusion whose heading is right takes from them); of every solved pose before the
  information gate; of fixes from the set's true corners of every whole plate at least
  ``min_unoccluded`` unoccluded (the true landmark given: PnP without corner error); the
  fixes and true-corner fixes again against an error-free map (each plate's true
  geometry in place of its surveyed landmark: perception without the map's survey error);
  and PnP's precision floor: the true corners plus N(0, σ²) px per coordinate, for each σ
  of ``floor_noise_px``, against the error-free map, by range.

Random draws (prior poses, floor noise) come from generators seeded by ``seed``, in frame
order: a run is repeatable. Hooks for more rows: :meth:`~localizer.io.signs.SignSet.frames`
yields each frame with its ground truth, :func:`iter_readings` runs the reader on them.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from localizer.evaluation.perception_rows import (
    AssociationCounts,
    AssociationReport,
    CropRecognition,
    FrameDetections,
    FrameTimings,
    FullFrameRecognition,
    PerceptionEvalParams,
    PerceptionReport,
    PlateFinding,
    PlateRead,
    PnPReport,
    PoseError,
    PrecisionFloorRow,
    RecognitionReport,
    detection_report,
    exact_map,
    footprint,
    heading_conditioned_error,
    implied_range_m,
    is_care_plate,
    is_readable_plate,
    latency_report,
    mean,
    plate_path_rows,
    pose_error,
    pose_error_row,
    recognition_row,
    rows_by_range,
)
from localizer.io.signs import (
    GroundTruthPlate,
    SignFrame,
    SignSet,
    read_crop_samples,
    read_sign_set,
)
from localizer.map import PriorMap
from localizer.perception.detect import quad_iou
from localizer.perception.fix import SignFixer
from localizer.perception.matching import PlanarPose
from localizer.perception.pnp import PnPParams, solve_plate_pnp
from localizer.perception.reader import ReaderParams, SignReader
from localizer.perception.recognize import RapidOcrFullFrame, make_recognizer
from localizer.perception.rectify import rectify_plate
from localizer.perception.types import FrameReading, SignObservation, TextRead
from localizer.types import CameraInfo

# --------------------------------------------------------------------------- matching


@dataclass(frozen=True)
class Matching:
    """Detections of one frame matched to its plates (indices into both)."""

    plate_of_observation: tuple[int | None, ...]  # plate index, or None (unmatched)
    observation_of_plate: Mapping[int, int]  # plate index → observation index


def match_frame(plates: Sequence[GroundTruthPlate], observations: Sequence[Any],
                iou_match: float) -> Matching:
    """Greedy one-to-one matching of ``observations`` (anything with ``corners_px``) to
    ``plates`` by quad IoU, highest first, at IoU >= ``iou_match``."""
    pairs = []
    for i, obs in enumerate(observations):
        for j, plate in enumerate(plates):
            iou = quad_iou(obs.corners_px, plate.corners_px)
            if iou >= iou_match:
                pairs.append((iou, i, j))
    pairs.sort(reverse=True)
    of_obs: list[int | None] = [None] * len(observations)
    of_plate: dict[int, int] = {}
    for _, i, j in pairs:
        if of_obs[i] is None and j not in of_plate:
            of_obs[i] = j
            of_plate[j] = i
    return Matching(tuple(of_obs), of_plate)


def inside_some_plate(corners_px: np.ndarray, plates: Iterable[GroundTruthPlate],
                      partial_overlap: float) -> bool:
    """Whether at least ``partial_overlap`` of the quad lies on one plate (e.g. the
    visible part of an occluded plate): such a detection is not a false positive."""
    box = cv2.convexHull(corners_px.astype(np.float32).reshape(-1, 1, 2))
    area = cv2.contourArea(box)
    for plate in plates:
        quad = cv2.convexHull(plate.corners_px.astype(np.float32).reshape(-1, 1, 2))
        inter, _ = cv2.intersectConvexConvex(box, quad)
        if area > 0 and inter / area >= partial_overlap:
            return True
    return False


def frame_detections(frame: SignFrame, whole: Sequence[SignObservation], matching: Matching,
                     params: PerceptionEvalParams, min_height_px: float) -> FrameDetections:
    """What one frame's whole (non-truncated) detections add to the detection rows."""
    care, truncated, truncated_found = [], 0, 0
    for j, plate in enumerate(frame.plates):
        found = j in matching.observation_of_plate
        if plate.truncated and plate.labelled:
            truncated += 1
            truncated_found += found
        if not is_care_plate(plate, params, min_height_px):
            continue
        error = math.nan
        if found:
            obs = whole[matching.observation_of_plate[j]]
            error = float(np.max(np.linalg.norm(obs.corners_px - plate.corners_px, axis=1)))
        care.append(PlateFinding(plate.range_m, found, error))
    false_ranges, partial = [], 0
    for i, obs in enumerate(whole):
        if matching.plate_of_observation[i] is not None:
            continue  # a true positive, or a match to a plate that does not count
        if inside_some_plate(obs.corners_px, frame.plates, params.partial_overlap):
            partial += 1  # a piece of a plate (occluded, truncated): not a non-plate
            continue
        false_ranges.append(implied_range_m(float(frame.camera.K[1, 1]), obs.corners_px,
                                            params.plate_height_m))
    return FrameDetections(tuple(care), tuple(false_ranges), partial, truncated,
                           truncated_found)


def frame_plate_reads(frame: SignFrame, whole: Sequence[SignObservation], matching: Matching,
                      params: PerceptionEvalParams) -> list[PlateRead]:
    """The plate path's read of each readable plate of the frame ("" when missed)."""
    reads = []
    for j, plate in enumerate(frame.plates):
        if not is_readable_plate(plate, params):
            continue
        i = matching.observation_of_plate.get(j)
        if i is None:
            reads.append(PlateRead(plate.text, "", "", detected=False))
        else:
            reads.append(PlateRead(plate.text, whole[i].text_raw, whole[i].text, detected=True))
    return reads


# --------------------------------------------------------------------------- the reader


class _Unread:
    """A recognizer that reads nothing (detection-only runs)."""

    name = "none"

    def recognize(self, crops: list[np.ndarray]) -> list[TextRead]:
        return [TextRead("", 0.0) for _ in crops]


def iter_readings(frames: Iterable[SignFrame], params: ReaderParams | None = None,
                  read_text: bool = True
                  ) -> Iterator[tuple[SignFrame, FrameReading, FrameTimings]]:
    """Run the sign reader on each frame: (frame, reading, timings). One recognizer for
    all frames, one reader per route. With ``read_text`` False the recognizer is skipped
    (detections come back unread)."""
    params = params or ReaderParams()
    recognizer = make_recognizer(params.recognizer) if read_text else _Unread()
    readers: dict[str, SignReader] = {}
    for frame in frames:
        reader = readers.get(frame.route)
        if reader is None:
            reader = SignReader(frame.dictionary, frame.camera, params, recognizer)
            readers[frame.route] = reader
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


# --------------------------------------------------------------------------- recognition


def crop_recognition(sign_set: SignSet, params: ReaderParams) -> CropRecognition | None:
    """The recognizer alone on the set's crops of ``sign_set``'s frames, in one batch,
    then the route's dictionary (reads under ``params.min_confidence`` rejected). None
    when the set has no crops file."""
    if not sign_set.rec_file.is_file():
        return None
    items = [(s, sign_set.crop_routes[s.path])
             for s in read_crop_samples(sign_set.root, sign_set.split)
             if s.path in sign_set.crop_routes]  # crops of frames past a limit: skipped
    recognizer = make_recognizer(params.recognizer)
    t0 = time.perf_counter()
    reads = recognizer.recognize([s.image for s, _ in items])
    elapsed = time.perf_counter() - t0
    row = recognition_row([
        (s.text, read.text, sign_set.dictionaries[route].correct(read.text).text
         if read.confidence >= params.min_confidence else "")
        for (s, route), read in zip(items, reads, strict=True)])
    return CropRecognition(len(items), row, elapsed * 1e3 / max(len(items), 1))


def full_frame_text(reads: Sequence[Any], plate: GroundTruthPlate) -> str:
    """Full-frame OCR lines (``box_px``, ``read``) whose box centre lies in the plate,
    joined left to right."""
    quad = plate.corners_px.astype(np.float32).reshape(-1, 1, 2)
    inside = []
    for r in reads:
        centre = r.box_px.mean(axis=0)
        if cv2.pointPolygonTest(quad, (float(centre[0]), float(centre[1])), False) >= 0:
            inside.append((float(centre[0]), r.read.text))
    return " ".join(text for _, text in sorted(inside))


def full_frame_recognition(jobs: Sequence[tuple[SignFrame, Sequence[GroundTruthPlate]]]
                           ) -> FullFrameRecognition:
    """rapidocr detection + recognition on whole frames, read back per plate, then the
    route's dictionary."""
    ocr = RapidOcrFullFrame()
    plate_reads, times = [], []
    for frame, plates in jobs:
        t0 = time.perf_counter()
        reads = ocr.read(frame.image)
        times.append((time.perf_counter() - t0) * 1e3)
        for plate in plates:
            text = full_frame_text(reads, plate)
            plate_reads.append((plate.text, text, frame.dictionary.correct(text).text))
    return FullFrameRecognition(len(jobs), recognition_row(plate_reads), mean(times))


# --------------------------------------------------------------------------- association, PnP


class _GeometryTally:
    """Association and PnP errors, accumulated frame by frame (seed Appendix B)."""

    def __init__(self, params: PerceptionEvalParams, pnp: PnPParams) -> None:
        self.params = params
        self.pnp = pnp
        self.prior_sigma_rad = math.radians(params.prior_sigma_deg)
        self.rng = np.random.default_rng(params.seed)  # prior-pose errors
        self.floor_rng = np.random.default_rng(params.seed + 1)  # apart from the prior's
        self.outcomes = {"correct": 0, "wrong": 0, "rejected": 0}
        self.outcomes_in_range = {"correct": 0, "wrong": 0, "rejected": 0}
        self.reasons: dict[str, int] = {}
        self.wrong_cases: list[str] = []
        self.fix_errors: list[PoseError] = []
        self.fix_ranges_m: list[float] = []  # the plate's true range, per fix
        self.confident_fix_errors: list[PoseError] = []
        self.solved_errors: list[PoseError] = []  # before the information gate
        self.heading_conditioned_errors: list[PoseError] = []
        self.true_corner_errors: list[PoseError] = []
        self.exact_map_fix_errors: list[PoseError] = []
        self.exact_map_true_corner_errors: list[PoseError] = []
        # per σ: (range [m], position error, heading error)
        self.floor_errors: dict[float, list[tuple[float, float, float]]] = {
            s: [] for s in params.floor_noise_px}

    def add(self, frame: SignFrame, reading: FrameReading,
            whole: tuple[SignObservation, ...], matching: Matching) -> None:
        max_range = self.params.max_range_m
        body, T_body_cam = footprint(frame.T_world_cam)
        camera = CameraInfo(frame.camera.width_px, frame.camera.height_px, frame.camera.K,
                            T_body_cam)
        surveyed = frame.prior_map
        exact = exact_map(surveyed, frame.plates)
        noise = self.rng.normal(0.0, 1.0, 3)
        prior = PlanarPose(body.x_m + self.params.prior_sigma_m * noise[0],
                           body.y_m + self.params.prior_sigma_m * noise[1],
                           body.theta_rad + self.prior_sigma_rad * noise[2])
        # PnP alone: the set's true corners of every whole, unoccluded plate in range,
        # with its landmark.
        for plate in frame.plates:
            if (plate.labelled and not plate.truncated and plate.range_m <= max_range
                    and plate.unoccluded_fraction >= self.params.min_unoccluded):
                for prior_map, rows in ((surveyed, self.true_corner_errors),
                                        (exact, self.exact_map_true_corner_errors)):
                    solved = solve_plate_pnp(plate.corners_px, prior_map.landmark(plate.sign_id),
                                             camera, prior, self.pnp)
                    if solved.fix is not None:
                        rows.append(pose_error(solved.fix.x_m, solved.fix.y_m,
                                               solved.fix.theta_rad, body))
                for sigma_px, floor_rows in self.floor_errors.items():
                    noisy = plate.corners_px + self.floor_rng.normal(0.0, sigma_px, (4, 2))
                    solved = solve_plate_pnp(noisy, exact.landmark(plate.sign_id), camera,
                                             prior, replace(self.pnp, corner_sigma_px=sigma_px))
                    if solved.fix is not None:
                        floor_rows.append((plate.range_m, *pose_error(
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
                    and outcome.landmark_id == plate.sign_id and plate.range_m <= max_range):
                self.exact_map_fix_errors.append(
                    pose_error(outcome.fix.x_m, outcome.fix.y_m, outcome.fix.theta_rad, body))

    def _fixes(self, frame: SignFrame, reading: FrameReading, matching: Matching,
               camera: CameraInfo, prior_map: PriorMap, prior: PlanarPose,
               body: PlanarPose) -> None:
        """Association and fix rows of one frame's readings against the surveyed map."""
        outcomes = SignFixer(prior_map, camera, pnp=self.pnp).fix_frame(reading, prior)
        for i, outcome in enumerate(outcomes):
            j = matching.plate_of_observation[i]
            plate = frame.plates[j] if j is not None else None
            in_range = plate is not None and plate.range_m <= self.params.max_range_m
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
            reason = outcome.reason or "fix"
            self.reasons[reason] = self.reasons.get(reason, 0) + 1
            pnp = outcome.pnp
            if verdict != "correct" or not in_range or pnp is None or pnp.body_pose is None:
                continue
            assert plate is not None
            error = pose_error(pnp.body_pose.x_m, pnp.body_pose.y_m, pnp.body_pose.theta_rad,
                               body)
            self.solved_errors.append(error)
            if outcome.fix is not None:
                self.fix_errors.append(error)
                self.fix_ranges_m.append(plate.range_m)
                self.heading_conditioned_errors.append(
                    heading_conditioned_error(outcome.fix, body))
                sigma = math.sqrt(float(np.linalg.eigvalsh(outcome.fix.covariance[:2, :2])[-1]))
                if sigma <= self.params.confident_sigma_m:
                    self.confident_fix_errors.append(error)

    def association(self) -> AssociationReport:
        def counts(c: dict[str, int]) -> AssociationCounts:
            return AssociationCounts(c["correct"], c["wrong"], c["rejected"])

        return AssociationReport(
            self.params.prior_sigma_m, math.degrees(self.prior_sigma_rad),
            counts(self.outcomes), counts(self.outcomes_in_range),
            tuple(sorted(self.reasons.items(), key=lambda kv: -kv[1])),
            tuple(self.wrong_cases[:self.params.max_wrong_cases]))

    def pnp_report(self) -> PnPReport:
        bins = self.params.pnp_range_bins_m
        return PnPReport(
            max_range_m=self.params.max_range_m, corner_sigma_px=self.pnp.corner_sigma_px,
            fixes=pose_error_row(self.fix_errors),
            fixes_by_range=rows_by_range(self.fix_errors, self.fix_ranges_m, bins),
            confident_sigma_m=self.params.confident_sigma_m,
            confident_fixes=pose_error_row(self.confident_fix_errors),
            solved_before_information_gate=pose_error_row(self.solved_errors),
            fixes_given_true_heading=pose_error_row(self.heading_conditioned_errors),
            fixes_from_true_corners=pose_error_row(self.true_corner_errors),
            exact_map_fixes=pose_error_row(self.exact_map_fix_errors),
            exact_map_fixes_from_true_corners=pose_error_row(self.exact_map_true_corner_errors),
            precision_floor=tuple(
                PrecisionFloorRow(sigma_px, pose_error_row([r[1:] for r in rows]),
                                  rows_by_range([r[1:] for r in rows], [r[0] for r in rows],
                                                bins))
                for sigma_px, rows in self.floor_errors.items()),
        )


# --------------------------------------------------------------------------- the evaluation


def evaluate_perception(
    root: str | Path,
    split: str = "test",
    *,
    limit: int | None = None,
    params: PerceptionEvalParams | None = None,
    reader: ReaderParams | None = None,
    pnp: PnPParams | None = None,
    read_text: bool = True,
) -> PerceptionReport:
    """Every row of the module docstring on ``root``'s ``split`` (the first ``limit``
    frames when given). With ``read_text`` False: detection and detection latency only
    (no recognizer, no association, no PnP). Raises DatasetError for a malformed set."""
    params = params or PerceptionEvalParams()
    reader = reader or ReaderParams()
    pnp = pnp or PnPParams()
    sign_set = read_sign_set(root, split, limit)
    min_height = reader.detector.min_height_px
    detections: list[FrameDetections] = []
    plate_reads: list[PlateRead] = []
    timings: list[FrameTimings] = []
    no_plate: list[bool] = []
    statuses: dict[str, int] = {}
    full_frame_jobs: list[tuple[SignFrame, list[GroundTruthPlate]]] = []
    geometry = _GeometryTally(params, pnp)
    for frame, reading, timing in iter_readings(sign_set.frames(), reader, read_text):
        statuses[reading.status] = statuses.get(reading.status, 0) + 1
        timings.append(timing)
        no_plate.append(not any(p.labelled for p in frame.plates) and not reading.observations)
        whole = tuple(o for o in reading.observations if not o.truncated)
        matching = match_frame(frame.plates, whole, params.iou_match)
        if read_text:
            geometry.add(frame, reading, whole, matching)
        detections.append(frame_detections(frame, whole, matching, params, min_height))
        plate_reads += frame_plate_reads(frame, whole, matching, params)
        readable = [p for p in frame.plates if is_readable_plate(p, params)]
        if readable and len(full_frame_jobs) < params.full_frame_limit:
            full_frame_jobs.append((frame, readable))

    recognition = association = pnp_report = None
    if read_text:
        path_row, detected_row = plate_path_rows(plate_reads)
        recognition = RecognitionReport(
            reader.recognizer, path_row, detected_row, crop_recognition(sign_set, reader),
            full_frame_recognition(full_frame_jobs) if params.full_frame_limit > 0 else None)
        association, pnp_report = geometry.association(), geometry.pnp_report()
    return PerceptionReport(
        frames=len(timings), statuses=tuple(statuses.items()), recognizer=reader.recognizer,
        detection=detection_report(detections, params),
        latency=latency_report(timings, no_plate, read_text),
        recognition=recognition, association=association, pnp=pnp_report,
        load_average=os.getloadavg())
