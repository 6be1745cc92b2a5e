"""The sign reader: detect → rectify → recognize → dictionary, on one frame.

:class:`SignReader` turns a camera frame into :class:`~localizer.perception.types.SignObservation`
objects, the input of joint likelihood matching and PnP (seed section 2.3.1 and
Appendix B). It never raises on a bad frame: a frame of the wrong type, dtype or size, a
black, saturated or noise frame, give a :class:`~localizer.perception.types.FrameReading`
with no observations and a status that says why.

Truncated plates (touching the image border) are reported with no text and never read:
their corners are not the plate's, so they must not produce a fix, and reading them
would cost a recognizer call. Plates smaller than ``min_read_height_px`` are reported
unread too: nothing legible is that small. A read the dictionary accepts is checked
against the mapped plate's shape: the quad's metric aspect ratio (from K) must be the
plate's W/H within ``max_aspect_error``, else part of the plate is hidden (a cable
across it) or a corner is wrong, and the observation says so in ``rejection``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from localizer.perception.detect import DetectionResult, DetectorParams, PlateDetector
from localizer.perception.dictionary import SignDictionary
from localizer.perception.recognize import Recognizer, make_recognizer, recognizer_names
from localizer.perception.rectify import RectifyParams, plate_aspect, rectify_plate
from localizer.perception.types import (
    FrameReading,
    PlateDetection,
    SignObservation,
    TextRead,
)
from localizer.types import CameraInfo

UInt8Image = NDArray[np.uint8]


@dataclass(frozen=True, slots=True)
class ReaderParams:
    """Configuration of the sign reader; ``recognizer`` names the backend."""

    # A name of localizer.perception.recognize.make_recognizer. The domain-trained CRNN
    # reads the held-out sign crops better than rapidocr's PP-OCR recognizer (CER, exact
    # match after the dictionary) at ~40x the speed; through the detector's corners
    # rapidocr reads a few more plates (localizer/assets/models/crnn_signs.md has both
    # figures).
    recognizer: str = "crnn"
    # reads the recognizer is less sure of are rejected: 0.3 reads 2 % more plates than 0.5
    # on the held-out set, with no wrong association (tools/eval_perception.py)
    min_confidence: float = 0.3
    min_read_height_px: float = 7.0  # smaller plates are not read (about 25 m at f = 579)
    # The quad's metric aspect ratio (from K, rectify.plate_aspect) may differ from the
    # mapped plate's W/H by this share; more, and part of the plate is hidden (a cable
    # across it) or a corner is wrong: no fix from it.
    max_aspect_error: float = 0.15
    detector: DetectorParams = field(default_factory=DetectorParams)
    rectify: RectifyParams = field(default_factory=RectifyParams)

    def __post_init__(self) -> None:
        if self.recognizer not in recognizer_names():
            raise ValueError(
                f"unknown recognizer {self.recognizer!r}; known: {', '.join(recognizer_names())}"
            )
        if not (math.isfinite(self.min_confidence) and 0.0 <= self.min_confidence <= 1.0):
            raise ValueError(f"min_confidence must be in [0, 1], got {self.min_confidence}")
        if not (math.isfinite(self.min_read_height_px) and self.min_read_height_px > 0):
            raise ValueError(f"min_read_height_px must be positive, got {self.min_read_height_px}")
        if not (math.isfinite(self.max_aspect_error) and 0.0 < self.max_aspect_error < 1.0):
            raise ValueError(f"max_aspect_error must be in (0, 1), got {self.max_aspect_error}")


class SignReader:
    """Reads the signs in camera frames against a dictionary of valid texts.

    ``camera`` (when given) fixes the frame size the reader accepts and lets rectification
    use K for the plate's true aspect ratio. ``recognizer`` overrides the configured
    backend (tests, or a backend built elsewhere).
    """

    def __init__(
        self,
        dictionary: SignDictionary,
        camera: CameraInfo | None = None,
        params: ReaderParams | None = None,
        recognizer: Recognizer | None = None,
    ) -> None:
        self.params = params or ReaderParams()
        self.dictionary = dictionary
        self.camera = camera
        self.detector = PlateDetector(self.params.detector)
        self._recognizer = recognizer

    @property
    def recognizer(self) -> Recognizer:
        if self._recognizer is None:
            self._recognizer = make_recognizer(self.params.recognizer)
        return self._recognizer

    def read(self, image: UInt8Image, t_s: float = math.nan) -> FrameReading:
        """Every sign in ``image`` ((H, W, 3) uint8 RGB) at time ``t_s`` [s]."""
        expected = None
        if self.camera is not None:
            expected = (self.camera.width_px, self.camera.height_px)
        return self.read_detections(image, self.detector.detect(image, expected), t_s)

    def read_detections(
        self, image: UInt8Image, result: DetectionResult, t_s: float = math.nan
    ) -> FrameReading:
        """Rectify, recognize and correct the plates ``result`` found in ``image``."""
        if result.status != "ok":
            return FrameReading(result.status, detail=result.detail, t_s=t_s)
        K = None if self.camera is None else np.asarray(self.camera.K, dtype=float)
        to_read = [
            d for d in result.detections
            if not d.truncated and d.height_px >= self.params.min_read_height_px
        ]
        crops = [rectify_plate(image, d.corners_px, K, self.params.rectify) for d in to_read]
        reads = self.recognizer.recognize(crops) if crops else []
        read_of = {id(d): r for d, r in zip(to_read, reads, strict=True)}
        observations = tuple(
            self._observation(d, read_of.get(id(d)), t_s) for d in result.detections
        )
        return FrameReading("ok", observations, t_s=t_s)

    def _observation(
        self, det: PlateDetection, read: TextRead | None, t_s: float
    ) -> SignObservation:
        if read is None:  # truncated or too small: reported, not read
            reason = "truncated" if det.truncated else "too small to read"
            return SignObservation(det.corners_px, "", "", 0.0, (), det.truncated, det.score,
                                   1.0, t_s, reason)
        if read.confidence < self.params.min_confidence:
            return SignObservation(det.corners_px, read.text, "", read.confidence, (),
                                   det.truncated, det.score, 1.0, t_s,
                                   f"low confidence {read.confidence:.2f}")
        match = self.dictionary.correct(read.text)
        ids = match.landmark_ids
        if not ids:
            reason = match.reason
        elif not det.precise:
            reason = "rough corners (edges not refined): read, but no fix"
        else:
            reason = self._shape_problem(det, ids)
        return SignObservation(
            corners_px=det.corners_px,
            text_raw=read.text,
            text=match.text if ids else "",
            confidence=read.confidence,
            landmark_ids=ids,
            truncated=det.truncated,
            detection_score=det.score,
            text_distance=match.distance,
            t_s=t_s,
            rejection=reason,
            corner_sigma_px=det.corner_sigma_px,
        )

    def _shape_problem(self, det: PlateDetection, ids: tuple[int, ...]) -> str:
        """"" when the quad's aspect ratio is the mapped plate's (any candidate's)."""
        if self.camera is None:
            return ""
        sizes = [s for s in (self.dictionary.plate_size_m(i) for i in ids) if s is not None]
        if not sizes:
            return ""
        seen = plate_aspect(det.corners_px, np.asarray(self.camera.K, dtype=float))
        mapped = [w / h for w, h in sizes]
        error = min(abs(seen / m - 1.0) for m in mapped)
        if error <= self.params.max_aspect_error:
            return ""
        return f"shape: aspect {seen:.2f}, the mapped plate's {mapped[0]:.2f}"
