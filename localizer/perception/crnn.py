"""Domain-trained CRNN sign-text recognizer, run with onnxruntime (no torch at run time).

Seed section 2.3.1 reads sign text with a CRNN: MobileNetV3 features, a bidirectional GRU
for context along the line, and a CTC head. The shipped model
(``localizer/assets/models/crnn_signs.onnx``, trained by ``tools/train_crnn.py`` on crops
rendered by ``minesim signs``; its card ``localizer/assets/models/crnn_signs.md`` says how,
on what, and how well) is small: a few hundred thousand weights, cheap on one CPU thread.

* :data:`ALPHABET` — the characters it can read (digits, Latin capitals, ``+``, ``-``,
  space: every character the sign texts use); CTC class 0 is the blank, class ``k + 1``
  is ``ALPHABET[k]``.
* :func:`preprocess_crops` — crops to the network input; training uses the same function,
  so the two can never disagree.
* :func:`ctc_greedy_decode` — best-path decoding with a per-read confidence.
* :class:`CrnnRecognizer` — the ``"crnn"`` backend of
  :mod:`localizer.perception.recognize`.
"""

from __future__ import annotations

import threading
from collections.abc import Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from localizer.errors import LocalizerError
from localizer.perception.types import TextRead

UInt8Image = NDArray[np.uint8]

# Characters of the sign texts (minesim sign templates: mileage "K12+350", codes "S1-05",
# "TR-742", names "ESCAPE EXIT 3"). Order fixes the class indices of the shipped model:
# changing it needs a retrained model.
ALPHABET = " +-0123456789ABCDEFGHIJKLMNOPQRSTUVWXYZ"
BLANK = 0  # CTC blank class
NUM_CLASSES = len(ALPHABET) + 1

# Network input: crops are scaled to INPUT_HEIGHT rows keeping their aspect, then padded
# (or squeezed, if wider) to INPUT_WIDTH columns. 32 rows resolve the 48-row rectified
# crops' characters; 160 columns hold plates up to aspect 5 unsqueezed (the widest, ~6.4,
# lose a fifth of their width) and give 40 CTC time steps (stride 4): almost three per
# character of a 14-character text.
INPUT_HEIGHT = 32
INPUT_WIDTH = 160

# The shipped weights: package data of localizer (localizer/assets/models/), found through
# importlib.resources; a wheel installs them as a file, which onnxruntime opens.
DEFAULT_MODEL_PATH = Path(
    str(resources.files("localizer") / "assets" / "models" / "crnn_signs.onnx")
)


class CrnnModelError(LocalizerError):
    """The CRNN weights file is missing, unreadable or not the expected model."""


def preprocess_crops(crops: Sequence[UInt8Image]) -> NDArray[np.float32]:
    """(N, 3, INPUT_HEIGHT, INPUT_WIDTH) float32 network input from (H, W, 3) uint8 crops.

    Each crop is resized to INPUT_HEIGHT rows keeping its aspect (squeezed to INPUT_WIDTH
    if wider), standardized per crop (zero mean, unit standard deviation over its pixels:
    removes exposure and plate colour, which vary with headlamps and dust) and padded on
    the right with zeros (the crop's mean).
    """
    batch = np.zeros((len(crops), 3, INPUT_HEIGHT, INPUT_WIDTH), dtype=np.float32)
    for i, crop in enumerate(crops):
        if crop.ndim != 3 or crop.shape[2] != 3 or crop.shape[0] < 1 or crop.shape[1] < 1:
            raise ValueError(f"crop {i} must be (H, W, 3), got shape {crop.shape}")
        h, w = crop.shape[:2]
        width = int(min(INPUT_WIDTH, max(1, round(w * INPUT_HEIGHT / h))))
        resized = cv2.resize(crop, (width, INPUT_HEIGHT), interpolation=cv2.INTER_AREA
                             if h > INPUT_HEIGHT else cv2.INTER_LINEAR).astype(np.float32)
        std = float(resized.std())
        resized = (resized - float(resized.mean())) / max(std, 1.0)
        batch[i, :, :, :width] = resized.transpose(2, 0, 1)
    return batch


@dataclass(frozen=True, slots=True)
class DecodedRead:
    """A best-path read: the text and the peak probability of each emitted character."""

    text: str
    char_probs: tuple[float, ...]

    @property
    def confidence(self) -> float:
        """The least certain character's peak probability (0 for an empty read): one
        doubtful character makes the whole code doubtful."""
        # Clamped: float32 softmax can overshoot 1 by an ulp.
        return min(1.0, max(0.0, min(self.char_probs))) if self.char_probs else 0.0


def ctc_greedy_decode(probs: NDArray[np.floating], alphabet: str = ALPHABET) -> DecodedRead:
    """Best-path CTC decoding of one (T, C) matrix of per-step class probabilities.

    Takes the most likely class at each step, merges runs of the same class, drops
    blanks (class 0): ``a a - a b`` reads ``aab``. A character's probability is the
    highest step probability within its run.
    """
    probs = np.asarray(probs)
    if probs.ndim != 2 or probs.shape[1] != len(alphabet) + 1:
        raise ValueError(
            f"probs must be (T, {len(alphabet) + 1}) for a {len(alphabet)}-character"
            f" alphabet, got {probs.shape}"
        )
    best = probs.argmax(axis=1)
    peak = probs.max(axis=1)
    chars: list[str] = []
    char_probs: list[float] = []
    previous = BLANK
    for step, cls in enumerate(best):
        cls = int(cls)
        if cls != BLANK:
            if cls != previous:
                chars.append(alphabet[cls - 1])
                char_probs.append(float(peak[step]))
            else:
                char_probs[-1] = max(char_probs[-1], float(peak[step]))
        previous = cls
    return DecodedRead("".join(chars), tuple(char_probs))


def load_session(model_path: Path, num_threads: int = 1) -> Any:
    """An onnxruntime session for the CRNN at ``model_path``; CrnnModelError naming the
    file if it is missing, corrupt or not a (N, 3, H, W) -> (N, T, C) model."""
    try:
        import onnxruntime as ort
    except ImportError as err:
        raise CrnnModelError("the 'crnn' recognizer needs the onnxruntime package") from err
    path = Path(model_path)
    if not path.is_file():
        raise CrnnModelError(f"CRNN weights file not found: {path}")
    options = ort.SessionOptions()
    options.intra_op_num_threads = num_threads
    options.inter_op_num_threads = 1
    options.log_severity_level = 3  # onnxruntime's own warnings are not ours to show
    try:
        session = ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
    except Exception as err:  # onnxruntime raises its own types for bad files
        raise CrnnModelError(f"CRNN weights file {path} cannot be loaded: {err}") from err
    inputs, outputs = session.get_inputs(), session.get_outputs()
    if len(inputs) != 1 or len(inputs[0].shape) != 4 or len(outputs) != 1:
        raise CrnnModelError(f"CRNN weights file {path} is not a one-input image model")
    classes = outputs[0].shape[-1]
    if classes != NUM_CLASSES:
        raise CrnnModelError(
            f"CRNN weights file {path} has {classes} output classes; this alphabet needs"
            f" {NUM_CLASSES}"
        )
    return session


class CrnnRecognizer:
    """The domain CRNN on rectified crops: one read per crop, confidence per read.

    ``num_threads`` is onnxruntime's intra-op thread count (1: the latency target is for
    one thread, and the reader runs beside other work).
    """

    name = "crnn"

    def __init__(self, model_path: Path | str = DEFAULT_MODEL_PATH, num_threads: int = 1) -> None:
        if num_threads < 1:
            raise ValueError(f"num_threads must be at least 1, got {num_threads}")
        self.model_path = Path(model_path)
        self._session = load_session(self.model_path, num_threads)
        self._input_name = self._session.get_inputs()[0].name
        self._lock = threading.Lock()  # one run at a time per session keeps latency flat

    def probabilities(self, crops: Sequence[UInt8Image]) -> NDArray[np.float32]:
        """(N, T, C) per-step class probabilities of ``crops`` (all valid (H, W, 3) uint8)."""
        batch = preprocess_crops(crops)
        with self._lock:
            (probs,) = self._session.run(None, {self._input_name: batch})
        return np.asarray(probs, dtype=np.float32)

    def recognize(self, crops: Sequence[UInt8Image]) -> list[TextRead]:
        valid = [
            i for i, c in enumerate(crops)
            if isinstance(c, np.ndarray) and c.ndim == 3 and c.shape[2] == 3
            and c.dtype == np.uint8 and c.shape[0] > 0 and c.shape[1] > 0
        ]
        reads = [TextRead("", 0.0)] * len(crops)
        if valid:
            probs = self.probabilities([crops[i] for i in valid])
            for i, p in zip(valid, probs, strict=True):
                decoded = ctc_greedy_decode(p)
                reads[i] = TextRead(decoded.text, decoded.confidence)
        return reads
