"""Value types of sign perception: what the reader hands to matching and PnP.

Pure value objects (no I/O). Pixel convention: OpenCV's, (u, v) with (0, 0) the centre of
the top-left pixel, u to the right, v down. Corner order everywhere: top-left, top-right,
bottom-right, bottom-left **as read** (the order of :meth:`localizer.map.Landmark.corners_m`,
so ``corners_px[k]`` pairs with ``landmark.corners_m()[k]`` for PnP).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from localizer.types import FloatArray

# Why a frame produced what it did (FrameReading.status):
#   "ok"        at least one plate was detected (each may still be truncated or rejected);
#   "no_plate"  the frame is valid and holds no plate candidate;
#   "unusable"  a valid image that shows no scene: black, saturated, noise;
#   "bad_input" not an image the reader can take: wrong type, dtype, shape or size.
# ``FrameReading.detail`` / ``DetectionResult.detail`` say what exactly.
FrameStatus = Literal["ok", "no_plate", "unusable", "bad_input"]


def _frozen_corners(values: object) -> FloatArray:
    corners = np.array(values, dtype=np.float64)
    if corners.shape != (4, 2):
        raise ValueError(f"corners_px must have shape (4, 2), got {corners.shape}")
    if not np.all(np.isfinite(corners)):
        raise ValueError(f"corners_px must be finite, got {corners.tolist()}")
    corners.setflags(write=False)
    return corners


@dataclass(frozen=True, slots=True, eq=False)
class PlateDetection:
    """One plate found in a frame: its four corners, before it is read.

    ``truncated`` plates touch the image border: their corners are not the plate's, so
    they must never produce a pose fix (they are still reported so a caller can count
    them). ``score`` in [0, 1] is the detector's own quality measure (quadrilateral fit
    and border contrast), not a probability.
    """

    corners_px: FloatArray  # (4, 2) TL, TR, BR, BL as read [px], sub-pixel
    score: float  # detector quality in [0, 1]
    truncated: bool = False  # touches the image border: corners unreliable
    # edges refined to sub-pixel corners; False: the candidate region's rough corners
    # (a few px off), good enough to read the plate but never to feed PnP
    precise: bool = True
    # [px] 1-σ error of each corner, the detector's own estimate (it depends on how the
    # corners were placed); NaN: unknown, PnP assumes its default
    corner_sigma_px: float = math.nan

    def __post_init__(self) -> None:
        object.__setattr__(self, "corners_px", _frozen_corners(self.corners_px))
        if not (math.isfinite(self.score) and 0.0 <= self.score <= 1.0):
            raise ValueError(f"score must be in [0, 1], got {self.score}")
        if not (math.isnan(self.corner_sigma_px) or self.corner_sigma_px > 0.0):
            raise ValueError(f"corner_sigma_px must be > 0 or NaN, got {self.corner_sigma_px}")

    @property
    def width_px(self) -> float:
        """Mean length of the top and bottom edges [px]."""
        c = self.corners_px
        return 0.5 * float(np.linalg.norm(c[1] - c[0]) + np.linalg.norm(c[2] - c[3]))

    @property
    def height_px(self) -> float:
        """Mean length of the left and right edges [px]."""
        c = self.corners_px
        return 0.5 * float(np.linalg.norm(c[3] - c[0]) + np.linalg.norm(c[2] - c[1]))


@dataclass(frozen=True, slots=True, eq=False)
class TextRead:
    """What a recognizer read on one crop: the text and its confidence in [0, 1]."""

    text: str
    confidence: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.confidence) and 0.0 <= self.confidence <= 1.0):
            raise ValueError(f"confidence must be in [0, 1], got {self.confidence}")


@dataclass(frozen=True, slots=True, eq=False)
class DictionaryMatch:
    """A read checked against the dictionary of valid sign texts.

    ``text`` is the corrected text, or "" when the read was rejected (too far from every
    valid text, or equally near two different ones); ``distance`` is the normalized edit
    distance in [0, 1] to the nearest valid text (0: exact); ``landmark_ids`` are every map
    landmark carrying ``text`` (texts repeat along a route; empty when rejected).
    """

    text: str
    distance: float
    landmark_ids: tuple[int, ...] = ()
    reason: str = ""  # why it was rejected ("" when accepted)

    @property
    def accepted(self) -> bool:
        return bool(self.text)


@dataclass(frozen=True, slots=True, eq=False)
class SignObservation:
    """One sign in one frame, read and checked against the dictionary.

    The input of joint likelihood matching (seed Appendix B.1) and PnP (Appendix B.2).
    ``text`` is "" and ``landmark_ids`` empty when the dictionary rejected the read;
    ``confidence`` is the recognizer's. Use :attr:`usable` to decide whether the
    observation may produce a pose fix at all.
    """

    corners_px: FloatArray  # (4, 2) TL, TR, BR, BL as read [px], sub-pixel
    text_raw: str  # what the recognizer read
    text: str  # dictionary-corrected text, "" when rejected
    confidence: float  # recognizer confidence in [0, 1]
    landmark_ids: tuple[int, ...] = ()  # every map landmark labelled ``text``
    truncated: bool = False  # plate touches the image border: never a fix
    detection_score: float = 1.0  # detector quality in [0, 1]
    text_distance: float = 1.0  # normalized edit distance raw → corrected, in [0, 1]
    t_s: float = math.nan  # frame time [s], when known
    # Why this observation may not give a fix ("" when it may): "truncated", "too small
    # to read", "low confidence ...", the dictionary's reason, "shape ..." (the quad's
    # aspect ratio is not the mapped plate's: part of it hidden, or a wrong corner),
    # "rough corners ..." (the detector could not refine the plate's edges).
    rejection: str = ""
    corner_sigma_px: float = math.nan  # [px] the detector's corner precision; NaN: unknown

    def __post_init__(self) -> None:
        object.__setattr__(self, "corners_px", _frozen_corners(self.corners_px))
        object.__setattr__(self, "landmark_ids", tuple(int(i) for i in self.landmark_ids))
        if not (math.isfinite(self.confidence) and 0.0 <= self.confidence <= 1.0):
            raise ValueError(f"confidence must be in [0, 1], got {self.confidence}")
        if not (math.isnan(self.corner_sigma_px) or self.corner_sigma_px > 0.0):
            raise ValueError(f"corner_sigma_px must be > 0 or NaN, got {self.corner_sigma_px}")
        if bool(self.text) != bool(self.landmark_ids):
            raise ValueError(
                f"an accepted text needs landmark ids and a rejected one none; got text "
                f"{self.text!r} with ids {self.landmark_ids}"
            )

    @property
    def usable(self) -> bool:
        """Whether this observation may produce a pose fix: read, matched, not truncated,
        its shape the mapped plate's."""
        return bool(self.landmark_ids) and not self.truncated and not self.rejection


@dataclass(frozen=True, slots=True, eq=False)
class FrameReading:
    """Everything the reader found in one frame, with a status saying why."""

    status: FrameStatus
    observations: tuple[SignObservation, ...] = ()
    detail: str = ""  # human-readable reason, e.g. what is wrong with a bad frame
    t_s: float = math.nan

    @property
    def usable(self) -> tuple[SignObservation, ...]:
        """The observations that may produce a pose fix."""
        return tuple(o for o in self.observations if o.usable)
