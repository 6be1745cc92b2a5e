"""The pure parts of the perception evaluation: its parameters, rules, rows and results.

No I/O, no image processing: :mod:`localizer.evaluation.perception` runs the reader over a
set and feeds these functions; :mod:`localizer.evaluation.perception_table` prints their
results. What each row measures is stated in :mod:`localizer.evaluation.perception`.

Conventions: positions in metres, headings in radians inside and degrees in the rows,
latencies in milliseconds; a figure with nothing to measure is NaN (printed "—"); range
bins are half-open ``[lo, hi)``, "within range" is ``range_m <= max_range_m``.
"""

from __future__ import annotations

import itertools
import math
import statistics
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np
from rapidfuzz.distance import Levenshtein

from localizer.map import PriorMap
from localizer.perception.dictionary import normalize_text
from localizer.perception.matching import PlanarPose
from localizer.types import PoseFix

if TYPE_CHECKING:
    from localizer.io.signs import GroundTruthPlate

RangeBin = tuple[float, float]
PoseError = tuple[float, float]  # (position error [m], absolute heading error [rad] or NaN)


@dataclass(frozen=True)
class PerceptionEvalParams:
    """The evaluation's own numbers (the reader's and PnP's are theirs: ReaderParams,
    PnPParams)."""

    iou_match: float = 0.5  # a detection matches a plate at this quad IoU or more
    # "care" plates (a detector must find them): at least this share unoccluded ...
    min_unoccluded: float = 0.8
    max_bearing_deg: float = 65.0  # ... seen at most this far off their normal ...
    min_contrast_dn: float = 10.0  # ... with at least this text contrast [grey levels]
    plate_height_m: float = 0.3  # to bin a false positive by the range its size implies
    partial_overlap: float = 0.7  # a detection this much inside a plate is a piece of it
    # a fix whose stated position σ (major axis) is at most this is "confident" [m]
    confident_sigma_m: float = 0.15
    range_bins_m: tuple[RangeBin, ...] = (
        (0.0, 5.0), (5.0, 8.0), (8.0, 12.0), (12.0, 16.0), (16.0, 20.0), (20.0, 25.0))
    max_range_m: float = 12.0  # the overall detection, recognition and PnP rows
    prior_sigma_m: float = 0.5  # prior pose error for association and PnP, per axis
    prior_sigma_deg: float = 1.0  # prior heading error
    floor_noise_px: tuple[float, ...] = (0.1, 0.25)  # σ of PnP's precision floor rows
    full_frame_limit: int = 150  # frames (with readable plates) for full-frame OCR
    seed: int = 0  # prior-pose draws; the precision floor's draw from seed + 1
    max_wrong_cases: int = 20  # wrong associations listed in the report

    def __post_init__(self) -> None:
        for name in ("iou_match", "min_unoccluded", "partial_overlap"):
            value = getattr(self, name)
            if not 0.0 < value <= 1.0:
                raise ValueError(f"{name} must be in (0, 1], got {value}")
        for name in ("plate_height_m", "confident_sigma_m", "max_range_m", "prior_sigma_m",
                     "prior_sigma_deg"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be finite and > 0, got {value}")
        if not 0.0 < self.max_bearing_deg <= 90.0:
            raise ValueError(f"max_bearing_deg must be in (0, 90], got {self.max_bearing_deg}")
        if not self.min_contrast_dn >= 0.0:
            raise ValueError(f"min_contrast_dn must be >= 0, got {self.min_contrast_dn}")
        if not all(0.0 <= lo < hi for lo, hi in self.range_bins_m) or any(
                a[1] > b[0] for a, b in itertools.pairwise(self.range_bins_m)):
            raise ValueError(f"range_bins_m must be increasing, disjoint [lo, hi) bins, "
                             f"got {self.range_bins_m}")
        if not all(math.isfinite(v) and v > 0.0 for v in self.floor_noise_px):
            raise ValueError(f"floor_noise_px must be finite and > 0, got {self.floor_noise_px}")
        if self.full_frame_limit < 0 or self.max_wrong_cases < 0:
            raise ValueError("full_frame_limit and max_wrong_cases must be >= 0")

    @property
    def pnp_range_bins_m(self) -> tuple[RangeBin, ...]:
        """The range bins that start within ``max_range_m`` (the PnP rows' bins)."""
        return tuple(b for b in self.range_bins_m if b[0] < self.max_range_m)


# --------------------------------------------------------------------------- rules


def is_care_plate(plate: GroundTruthPlate, params: PerceptionEvalParams,
                  min_height_px: float) -> bool:
    """Whether a detector must find ``plate`` ("care"): labelled, fully in frame, at least
    ``min_unoccluded`` unoccluded, at least ``min_height_px`` tall (the detector's own
    floor), at most ``max_bearing_deg`` off its normal, text contrast at least
    ``min_contrast_dn``."""
    return (
        plate.labelled
        and not plate.truncated
        and plate.unoccluded_fraction >= params.min_unoccluded
        and plate.height_px >= min_height_px
        and abs(plate.bearing_deg) <= params.max_bearing_deg
        and plate.contrast_dn >= params.min_contrast_dn
    )


def is_readable_plate(plate: GroundTruthPlate, params: PerceptionEvalParams) -> bool:
    """Whether ``plate`` is in the recognition rows: the set marks it readable, it is
    labelled and within ``max_range_m``."""
    return plate.readable and plate.labelled and plate.range_m <= params.max_range_m


def range_bin(range_m: float, bins: Sequence[RangeBin]) -> int | None:
    """Index of the ``[lo, hi)`` bin holding ``range_m``, None when in none."""
    for i, (lo, hi) in enumerate(bins):
        if lo <= range_m < hi:
            return i
    return None


def quad_height_px(corners_px: np.ndarray) -> float:
    """Mean length of a quad's left and right edges (TL-BL, TR-BR) [px]."""
    c = corners_px
    return 0.5 * float(np.linalg.norm(c[3] - c[0]) + np.linalg.norm(c[2] - c[1]))


def implied_range_m(fy_px: float, corners_px: np.ndarray, plate_height_m: float) -> float:
    """The range at which a plate ``plate_height_m`` tall looks as tall as this quad
    (pinhole, focal length ``fy_px``): how a false positive is put in a range bin."""
    return fy_px * plate_height_m / max(quad_height_px(corners_px), 1e-6)


def percentile(values: Sequence[float], q: float) -> float:
    """numpy's (linear) percentile, NaN for no values."""
    return float(np.percentile(values, q)) if values else math.nan


def mean(values: Sequence[float]) -> float:
    """statistics.fmean, NaN for no values."""
    return statistics.fmean(values) if values else math.nan


# --------------------------------------------------------------------------- detection


@dataclass(frozen=True)
class PlateFinding:
    """A care plate of one frame: found (matched by a non-truncated detection) or not."""

    range_m: float
    found: bool
    corner_error_px: float  # largest corner distance to the match; NaN when not found


@dataclass(frozen=True)
class FrameDetections:
    """What one frame adds to the detection rows."""

    care: tuple[PlateFinding, ...]
    false_positive_ranges_m: tuple[float, ...]  # implied range of each false positive
    partial_plate_detections: int  # unmatched detections lying mostly on one plate
    truncated_plates: int  # labelled plates cut by the border
    truncated_with_untruncated_detection: int  # of them, matched by a whole detection


@dataclass(frozen=True)
class DetectionRow:
    """Detection counts of one range bin (``bin_m`` None: the within-range row)."""

    bin_m: RangeBin | None
    tp: int
    fp: int
    fn: int
    corner_err_px_median: float
    corner_err_px_p95: float

    @property
    def precision(self) -> float:
        return self.tp / (self.tp + self.fp) if self.tp + self.fp else math.nan

    @property
    def recall(self) -> float:
        return self.tp / (self.tp + self.fn) if self.tp + self.fn else math.nan

    @property
    def f1(self) -> float:
        p, r = self.precision, self.recall
        return 2 * p * r / (p + r) if p + r > 0 else math.nan


@dataclass(frozen=True)
class DetectionReport:
    max_range_m: float
    iou_match: float
    overall: DetectionRow  # care plates and false positives within max_range_m
    by_range: tuple[DetectionRow, ...]  # one per range bin
    partial_plate_detections: int
    truncated_plates: int
    truncated_with_untruncated_detection: int


def detection_report(frames: Iterable[FrameDetections], params: PerceptionEvalParams
                     ) -> DetectionReport:
    """Precision, recall, F1 and corner error, within range and by range bin: a care plate
    found is a TP, missed an FN; a false positive counts in the bin of its implied range."""
    n_bins = len(params.range_bins_m)
    tp, fn, fp = [0] * (n_bins + 1), [0] * (n_bins + 1), [0] * (n_bins + 1)
    errors: list[list[float]] = [[] for _ in range(n_bins + 1)]
    partial = truncated = truncated_found = 0
    overall = n_bins  # index of the within-range tally

    for frame in frames:
        partial += frame.partial_plate_detections
        truncated += frame.truncated_plates
        truncated_found += frame.truncated_with_untruncated_detection
        for plate in frame.care:
            slots = [b for b in (range_bin(plate.range_m, params.range_bins_m),
                                 overall if plate.range_m <= params.max_range_m else None)
                     if b is not None]
            for b in slots:
                tp[b] += plate.found
                fn[b] += not plate.found
                if plate.found:
                    errors[b].append(plate.corner_error_px)
        for range_m in frame.false_positive_ranges_m:
            b = range_bin(range_m, params.range_bins_m)
            if b is not None:
                fp[b] += 1
            if range_m <= params.max_range_m:
                fp[overall] += 1

    def row(b: int, bin_m: RangeBin | None) -> DetectionRow:
        return DetectionRow(bin_m, tp[b], fp[b], fn[b], percentile(errors[b], 50),
                            percentile(errors[b], 95))

    return DetectionReport(
        params.max_range_m, params.iou_match, row(overall, None),
        tuple(row(i, b) for i, b in enumerate(params.range_bins_m)),
        partial, truncated, truncated_found)


# --------------------------------------------------------------------------- recognition


@dataclass(frozen=True)
class PlateRead:
    """A readable plate within range and what the plate path read (a miss reads "")."""

    truth: str
    raw: str  # the recognizer's read
    text: str  # after the dictionary ("" rejected)
    detected: bool


@dataclass(frozen=True)
class RecognitionRow:
    """Corpus CER and exact match (normalized texts), raw and after the dictionary;
    wrong accepts (a valid text that is not the truth: the dangerous case), rejections."""

    plates: int
    cer_raw: float
    exact_raw: float
    cer_dict: float
    exact_dict: float
    wrong_accepts: int
    rejected: int


@dataclass(frozen=True)
class CropRecognition:
    """The recognizer alone on the set's crops (rectified from the true corners)."""

    crops: int
    row: RecognitionRow
    ms_per_crop: float  # one batch of all crops


@dataclass(frozen=True)
class FullFrameRecognition:
    """Full-frame OCR (detection and recognition) read back per plate."""

    frames: int
    row: RecognitionRow
    ms_per_frame_mean: float


@dataclass(frozen=True)
class RecognitionReport:
    recognizer: str
    plate_path: RecognitionRow  # every readable plate within range
    plate_path_detected: RecognitionRow  # those the detector found
    crops: CropRecognition | None  # None: the set has no crops file
    full_frame: FullFrameRecognition | None  # None: not run


def cer_exact(pairs: Sequence[tuple[str, str]]) -> tuple[float, float]:
    """Corpus CER (edits / reference characters) and exact-match rate of (truth, read)
    pairs, both in normalized form (upper case, no white space)."""
    if not pairs:
        return math.nan, math.nan
    edits = sum(Levenshtein.distance(normalize_text(t), normalize_text(r)) for t, r in pairs)
    chars = sum(len(normalize_text(t)) for t, _ in pairs)
    exact = sum(normalize_text(t) == normalize_text(r) for t, r in pairs)
    return edits / max(chars, 1), exact / len(pairs)


def recognition_row(reads: Sequence[tuple[str, str, str]]) -> RecognitionRow:
    """The row of (truth, raw read, read after the dictionary) triples."""
    cer_raw, exact_raw = cer_exact([(truth, raw) for truth, raw, _ in reads])
    cer_dict, exact_dict = cer_exact([(truth, text) for truth, _, text in reads])
    return RecognitionRow(
        len(reads), cer_raw, exact_raw, cer_dict, exact_dict,
        wrong_accepts=sum(bool(text) and text != truth for truth, _, text in reads),
        rejected=sum(not text for _, _, text in reads))


def plate_path_rows(reads: Iterable[PlateRead]) -> tuple[RecognitionRow, RecognitionRow]:
    """(all plates, the plates detected) rows of the plate path."""
    reads = list(reads)
    triples = [(r.truth, r.raw, r.text) for r in reads]
    detected = [t for t, r in zip(triples, reads, strict=True) if r.detected]
    return recognition_row(triples), recognition_row(detected)


# --------------------------------------------------------------------------- latency


@dataclass(frozen=True)
class FrameTimings:
    """One frame's reader timings [ms]."""

    detect_rectify_ms: float  # detection, then rectification of the crops to read
    recognize_ms: float  # SignReader.read_detections: rectification, recognition, dictionary
    n_crops: int  # crops rectified (whole detections tall enough to read)
    detect_ms: float = math.nan  # the detector alone

    @property
    def whole_frame_ms(self) -> float:
        """What ``SignReader.read`` costs: detection, then read_detections."""
        return self.detect_ms + self.recognize_ms


@dataclass(frozen=True)
class ReadLatency:
    recognizer_per_crop_mean: float  # read_detections per crop, frames with crops
    read_frames: int  # frames with a crop read
    read_frame_mean: float  # whole frame (detection to dictionary), those frames
    read_frame_p95: float


@dataclass(frozen=True)
class LatencyReport:
    detect_rectify_mean: float
    detect_rectify_p95: float
    no_plate_frames: int  # frames with no labelled plate and no detection
    no_plate_mean: float
    no_plate_p95: float
    no_plate_max: float
    reading: ReadLatency | None  # None: text not read


def latency_report(timings: Sequence[FrameTimings], no_plate: Sequence[bool],
                   read_text: bool) -> LatencyReport:
    """Latency rows of per-frame ``timings``; ``no_plate[i]``: frame i showed no labelled
    plate and got no detection."""
    detect = [t.detect_rectify_ms for t in timings]
    quiet = [t.detect_rectify_ms for t, q in zip(timings, no_plate, strict=True) if q]
    reading = None
    if read_text:
        with_crops = [t for t in timings if t.n_crops]
        whole = [t.whole_frame_ms for t in with_crops]
        reading = ReadLatency(mean([t.recognize_ms / t.n_crops for t in with_crops]),
                              len(whole), mean(whole), percentile(whole, 95))
    return LatencyReport(mean(detect), percentile(detect, 95), len(quiet), mean(quiet),
                         percentile(quiet, 95), max(quiet) if quiet else math.nan, reading)


# --------------------------------------------------------------------------- geometry


def footprint(T_world_cam: np.ndarray) -> tuple[PlanarPose, np.ndarray]:
    """The true planar "body" under a camera (on z = 0, level, heading the camera's
    optical axis projected on the floor) and T_body_cam, camera → that body."""
    forward = T_world_cam[:3, 2]
    body = PlanarPose(float(T_world_cam[0, 3]), float(T_world_cam[1, 3]),
                      math.atan2(float(forward[1]), float(forward[0])))
    return body, np.linalg.inv(body.T_world_body()) @ T_world_cam


def pose_error(x_m: float, y_m: float, theta_rad: float, body: PlanarPose) -> PoseError:
    """(position error [m], absolute heading error [rad]) of a planar pose."""
    return (math.hypot(x_m - body.x_m, y_m - body.y_m),
            abs(math.remainder(theta_rad - body.theta_rad, 2 * math.pi)))


def heading_conditioned_error(fix: PoseFix, body: PlanarPose) -> PoseError:
    """(position error [m], NaN: no heading of its own) of ``fix`` conditioned on the true
    heading: its position moved by Σ_xy,θ / Σ_θθ × (true − fixed heading), the Gaussian
    conditional mean."""
    cov = np.asarray(fix.covariance, dtype=float)
    heading_error = math.remainder(body.theta_rad - fix.theta_rad, 2 * math.pi)
    x_m, y_m = np.array([fix.x_m, fix.y_m]) + cov[:2, 2] / cov[2, 2] * heading_error
    return math.hypot(x_m - body.x_m, y_m - body.y_m), math.nan


def exact_map(surveyed: PriorMap, plates: Iterable[GroundTruthPlate]) -> PriorMap:
    """The surveyed map with the landmarks of ``plates`` at their true geometry (centre
    and normal from the set's world corners): PnP's error against it is perception's."""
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


@dataclass(frozen=True)
class PoseErrorRow:
    """Median and p95 of position and heading errors (``bin_m``: of that range bin)."""

    n: int
    position_median_m: float
    position_p95_m: float
    heading_median_deg: float  # NaN where the rows carry no heading
    heading_p95_deg: float
    bin_m: RangeBin | None = None


def pose_error_row(errors: Sequence[PoseError], bin_m: RangeBin | None = None) -> PoseErrorRow:
    pos = [e[0] for e in errors]
    head = [math.degrees(e[1]) for e in errors if not math.isnan(e[1])]
    return PoseErrorRow(len(errors), percentile(pos, 50), percentile(pos, 95),
                        percentile(head, 50), percentile(head, 95), bin_m)


def rows_by_range(errors: Sequence[PoseError], ranges_m: Sequence[float],
                  bins: Sequence[RangeBin]) -> tuple[PoseErrorRow, ...]:
    """One row per bin of the errors whose range ``ranges_m[i]`` falls in it."""
    return tuple(
        pose_error_row([e for e, r in zip(errors, ranges_m, strict=True) if lo <= r < hi],
                       (lo, hi))
        for lo, hi in bins)


@dataclass(frozen=True)
class AssociationCounts:
    correct: int
    wrong: int  # another landmark, or a landmark for a false detection
    rejected: int

    @property
    def observations(self) -> int:
        return self.correct + self.wrong + self.rejected

    def rate(self, count: int) -> float:
        n = self.observations
        return count / n if n else math.nan


@dataclass(frozen=True)
class AssociationReport:
    prior_sigma_m: float
    prior_sigma_deg: float
    all: AssociationCounts  # every non-truncated observation
    within_range: AssociationCounts  # of plates within max_range_m
    reasons: tuple[tuple[str, int], ...]  # outcome reasons ("fix" for a fix), most first
    wrong_cases: tuple[str, ...]


@dataclass(frozen=True)
class PrecisionFloorRow:
    noise_px: float
    all: PoseErrorRow
    by_range: tuple[PoseErrorRow, ...]


@dataclass(frozen=True)
class PnPReport:
    max_range_m: float
    corner_sigma_px: float  # PnP's corner σ where the detector states none
    fixes: PoseErrorRow  # every fix of a correctly associated plate within range
    fixes_by_range: tuple[PoseErrorRow, ...]
    confident_sigma_m: float
    confident_fixes: PoseErrorRow  # those stating position σ <= confident_sigma_m
    solved_before_information_gate: PoseErrorRow
    fixes_given_true_heading: PoseErrorRow
    fixes_from_true_corners: PoseErrorRow
    exact_map_fixes: PoseErrorRow
    exact_map_fixes_from_true_corners: PoseErrorRow
    precision_floor: tuple[PrecisionFloorRow, ...]


# --------------------------------------------------------------------------- report


@dataclass(frozen=True)
class PerceptionReport:
    """Everything the evaluation measured on one split of a set."""

    frames: int
    statuses: tuple[tuple[str, int], ...]  # reader status → frames, in order of first sight
    recognizer: str
    detection: DetectionReport
    latency: LatencyReport
    recognition: RecognitionReport | None  # None: text not read
    association: AssociationReport | None  # None: text not read
    pnp: PnPReport | None  # None: text not read
    load_average: tuple[float, float, float]  # of the machine, when the run ended
