"""Text recognizers behind one small interface, and the full-frame OCR reference.

* :class:`Recognizer` — the protocol every backend implements: rectified plate crops in,
  one :class:`~localizer.perception.types.TextRead` per crop out.
* :class:`RapidOcrRecognizer` — the pretrained PP-OCR recognizer that ``rapidocr`` ships
  (a CTC text-line recognizer, offline), run on each rectified crop with detection and
  orientation classification off.
* :class:`RapidOcrFullFrame` — rapidocr's own DBNet detection + recognition on the whole
  frame: the reference the plate path is compared with (seed section 2.3.1 uses a DBNet
  detector and a CRNN recognizer).
* :func:`make_recognizer` — a backend by its configured name (``recognizer: "rapidocr"``).

rapidocr keeps the ``use_det`` / ``use_cls`` / ``use_rec`` flags of a call for the calls
after it, so every call here passes all three. It takes BGR arrays (OpenCV's order); the
localizer's frames and crops are RGB and are converted here.
"""

from __future__ import annotations

import logging
import math
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import cv2
import numpy as np
from numpy.typing import NDArray

from localizer.errors import LocalizerError
from localizer.perception.types import TextRead
from localizer.types import FloatArray

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())

UInt8Image = NDArray[np.uint8]


class RecognizerError(LocalizerError):
    """A recognizer backend cannot be built or run (unknown name, missing runtime)."""


@runtime_checkable
class Recognizer(Protocol):
    """Reads the text on rectified plate crops ((H, W, 3) uint8 RGB)."""

    name: str

    def recognize(self, crops: Sequence[UInt8Image]) -> list[TextRead]:
        """One read per crop, in order; an unreadable crop gives ``TextRead("", 0.0)``."""
        ...


def _new_rapidocr(log_level: str = "error") -> Any:
    try:
        from rapidocr import RapidOCR
    except ImportError as err:  # the package is a dependency; say so if it is missing
        raise RecognizerError("the 'rapidocr' backend needs the rapidocr package") from err
    # rapidocr logs every call at INFO; keep it quiet unless asked.
    return RapidOCR(params={"Global.log_level": log_level})


def _to_bgr(image: UInt8Image) -> UInt8Image:
    return cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_RGB2BGR)


def _clean_score(score: object) -> float:
    value = float(score)  # type: ignore[arg-type]
    return min(1.0, max(0.0, value)) if math.isfinite(value) else 0.0


class _LazyRapidOcr:
    """Holds a rapidocr engine, built on first use (a second or so), not on import."""

    def __init__(self, engine: Any | None = None) -> None:
        self._engine = engine
        self._lock = threading.Lock()

    @property
    def engine(self) -> Any:
        with self._lock:
            if self._engine is None:
                self._engine = _new_rapidocr()
            return self._engine


class RapidOcrRecognizer(_LazyRapidOcr):
    """rapidocr's PP-OCR text-line recognizer on rectified crops (no detection, no
    orientation classifier: a rectified plate is one upright line of text)."""

    name = "rapidocr"

    def recognize(self, crops: Sequence[UInt8Image]) -> list[TextRead]:
        reads: list[TextRead] = []
        for crop in crops:
            if crop.ndim != 3 or crop.shape[2] != 3 or crop.dtype != np.uint8 or crop.size == 0:
                reads.append(TextRead("", 0.0))
                continue
            result = self.engine(_to_bgr(crop), use_det=False, use_cls=False, use_rec=True)
            texts = getattr(result, "txts", None) or ()
            scores = getattr(result, "scores", None) or ()
            if texts:
                reads.append(TextRead(str(texts[0]), _clean_score(scores[0])))
            else:
                reads.append(TextRead("", 0.0))
        return reads


@dataclass(frozen=True, slots=True, eq=False)
class FullFrameRead:
    """A text line found and read by full-frame OCR: its box (4, 2) [px] and the read."""

    box_px: FloatArray  # corners as rapidocr gives them (clockwise from top-left)
    read: TextRead


class RapidOcrFullFrame(_LazyRapidOcr):
    """rapidocr's full pipeline on the whole frame (DBNet detection + recognition): the
    reference path. Orientation classification is off (plates are upright)."""

    name = "rapidocr-full-frame"

    def __init__(self, engine: Any | None = None, min_score: float = 0.5) -> None:
        if not 0.0 <= min_score <= 1.0:
            raise ValueError(f"min_score must be in [0, 1], got {min_score}")
        super().__init__(engine)
        self.min_score = min_score

    def read(self, image: UInt8Image) -> list[FullFrameRead]:
        """Every text line rapidocr finds in ``image`` ((H, W, 3) uint8 RGB)."""
        result = self.engine(_to_bgr(image), use_det=True, use_cls=False, use_rec=True,
                             text_score=self.min_score)
        boxes = getattr(result, "boxes", None)
        texts = getattr(result, "txts", None) or ()
        scores = getattr(result, "scores", None) or ()
        if boxes is None or len(texts) == 0:
            return []
        return [
            FullFrameRead(np.asarray(box, dtype=float).reshape(4, 2),
                          TextRead(str(text), _clean_score(score)))
            for box, text, score in zip(boxes, texts, scores, strict=False)
        ]


def _crnn() -> Recognizer:
    # The domain-trained CRNN (localizer.perception.crnn): shipped ONNX weights, onnxruntime.
    from localizer.perception.crnn import CrnnRecognizer

    return CrnnRecognizer()


_BACKENDS: dict[str, Callable[[], Recognizer]] = {
    "rapidocr": RapidOcrRecognizer,
    "crnn": _crnn,
}


def recognizer_names() -> tuple[str, ...]:
    """Names :func:`make_recognizer` accepts."""
    return tuple(sorted(_BACKENDS))


def make_recognizer(name: str) -> Recognizer:
    """The recognizer backend called ``name`` in a configuration (e.g. ``"rapidocr"``)."""
    try:
        factory = _BACKENDS[name]
    except KeyError:
        raise RecognizerError(
            f"unknown recognizer {name!r}; known: {', '.join(recognizer_names())}"
        ) from None
    return factory()
