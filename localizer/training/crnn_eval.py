"""The CRNN (or any recognizer) on a held-out set's crops: CER, exact match, latency.

No torch: this scores the exported model (:class:`~localizer.perception.crnn.
CrnnRecognizer`) or any :class:`~localizer.perception.recognize.TextRecognizer`. Texts are
compared in the dictionary's normalized form (upper case, no white space; rapidocr drops
spaces that the plates carry). Each crop is read alone (one crop per call: the latency a
frame with one plate sees), after a warm-up call on the first two crops.
:func:`evaluate_recognizers` scores the CRNN and (optionally) rapidocr's recognizer on a
set's crops.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np
from rapidfuzz.distance import Levenshtein

from localizer.errors import DatasetError
from localizer.io.signs import CropSample, read_crop_samples, read_sign_set
from localizer.perception.crnn import DEFAULT_MODEL_PATH, CrnnRecognizer
from localizer.perception.dictionary import SignDictionary, normalize_text
from localizer.perception.recognize import RapidOcrRecognizer
from localizer.perception.types import TextRead


class Recognizer(Protocol):
    def recognize(self, crops: list[np.ndarray]) -> list[TextRead]: ...


@dataclass(frozen=True, slots=True)
class RecognizerEvalParams:
    """How :func:`evaluate_recognizers` scores."""

    # reads under this confidence count as unsure (a report threshold; the sign reader's
    # own is ReaderParams.min_confidence)
    unsure_below: float = 0.5


def corpus_cer(reads: Sequence[str], truths: Sequence[str]) -> float:
    """Edits from each read to its truth over the truths' characters (as given: normalize
    first to compare normalized texts)."""
    edits = sum(Levenshtein.distance(r, t) for r, t in zip(reads, truths, strict=True))
    return edits / max(1, sum(len(t) for t in truths))


@dataclass(frozen=True, eq=False)
class HeldOutCrops:
    """A set's crops, each with its route's dictionary (texts only, no landmark ids)."""

    root: Path
    samples: tuple[CropSample, ...]
    dictionaries: tuple[SignDictionary, ...]  # per sample
    n_routes: int


def read_held_out_crops(root: str | Path, split: str = "test") -> HeldOutCrops:
    """Every crop of ``root``'s ``split`` with the dictionary of the route it was cut on."""
    sign_set = read_sign_set(root, split)
    samples = read_crop_samples(root, split)
    by_route: dict[str, SignDictionary] = {}
    dictionaries = []
    for sample in samples:
        route = sign_set.crop_routes.get(sample.path)
        if route is None:
            raise DatasetError(f"{sign_set.rec_file}: crop {sample.path} belongs to no frame "
                               f"of frames_{split}.jsonl")
        if route not in by_route:
            by_route[route] = SignDictionary(sign_set.prior_maps[route].dictionary)
        dictionaries.append(by_route[route])
    return HeldOutCrops(Path(root), samples, tuple(dictionaries), len(by_route))


@dataclass(frozen=True)
class CropRead:
    path: str
    truth: str  # as the crops file gives it
    read: str  # as the recognizer gives it
    confidence: float
    corrected: str  # the dictionary's text for the read, normalized; "" rejected
    seconds: float

    @property
    def correct_raw(self) -> bool:
        return normalize_text(self.read) == normalize_text(self.truth)


@dataclass(frozen=True)
class RecognizerScore:
    cer_raw: float
    exact_raw: float
    cer_dict: float
    exact_dict: float
    rejected: int  # the dictionary found no valid text
    wrong: int  # a valid text that is not the truth
    unsure: int  # reads with a confidence under the scoring's unsure_below
    reads: tuple[CropRead, ...]

    @property
    def ms_per_crop(self) -> float:
        return 1000 * float(np.mean([r.seconds for r in self.reads]))

    def ms_per_crop_percentile(self, q: float) -> float:
        return 1000 * float(np.percentile([r.seconds for r in self.reads], q))


def score_recognizer(backend: Recognizer, crops: HeldOutCrops,
                     unsure_below: float) -> RecognizerScore:
    """Read every crop with ``backend``, raw and through its route's dictionary; reads
    with a confidence under ``unsure_below`` are counted as unsure (and still scored)."""
    images = [s.image for s in crops.samples]
    truths = [normalize_text(s.text) for s in crops.samples]
    backend.recognize(images[:2])  # warm-up: session build, first-call allocation
    reads = []
    for sample, dictionary in zip(crops.samples, crops.dictionaries, strict=True):
        t = time.perf_counter()
        read = backend.recognize([sample.image])[0]
        seconds = time.perf_counter() - t
        corrected = normalize_text(dictionary.correct(read.text).text)
        reads.append(CropRead(sample.path, sample.text, read.text, read.confidence,
                              corrected, seconds))
    raw = [normalize_text(r.read) for r in reads]
    corrected = [r.corrected for r in reads]
    return RecognizerScore(
        cer_raw=corpus_cer(raw, truths),
        exact_raw=float(np.mean([r == t for r, t in zip(raw, truths, strict=True)])),
        cer_dict=corpus_cer(corrected, truths),
        exact_dict=float(np.mean([r == t for r, t in zip(corrected, truths, strict=True)])),
        rejected=sum(not r.corrected for r in reads),
        wrong=sum(bool(r) and r != t for r, t in zip(corrected, truths, strict=True)),
        unsure=sum(r.confidence < unsure_below for r in reads),
        reads=tuple(reads))


@dataclass(frozen=True, eq=False)
class RecognizerEvaluation:
    crops: HeldOutCrops
    params: RecognizerEvalParams
    scores: dict[str, RecognizerScore]  # backend name -> its score, in the order scored


def evaluate_recognizers(root: str | Path, split: str = "test",
                         model: str | Path = DEFAULT_MODEL_PATH, rapidocr: bool = True,
                         params: RecognizerEvalParams | None = None) -> RecognizerEvaluation:
    """:func:`score_recognizer` of the CRNN at ``model`` (one thread) and, with
    ``rapidocr``, of rapidocr's recognizer (the ``ocr`` extra), in that order, on
    ``root``'s ``split`` crops (:func:`read_held_out_crops`)."""
    params = params or RecognizerEvalParams()
    crops = read_held_out_crops(root, split)
    backends: list[tuple[str, Recognizer]] = [("crnn", CrnnRecognizer(model, num_threads=1))]
    if rapidocr:
        backends.append(("rapidocr", RapidOcrRecognizer()))
    scores = {name: score_recognizer(backend, crops, params.unsure_below)
              for name, backend in backends}
    return RecognizerEvaluation(crops, params, scores)
