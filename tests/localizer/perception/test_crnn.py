"""The CRNN recognizer: CTC decoding, preprocessing, weights errors, the shipped model.

Training and the ONNX export: tests/localizer/training/test_crnn_train.py."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from localizer.perception.crnn import (
    ALPHABET,
    BLANK,
    DEFAULT_MODEL_PATH,
    INPUT_HEIGHT,
    INPUT_WIDTH,
    NUM_CLASSES,
    CrnnModelError,
    CrnnRecognizer,
    ctc_greedy_decode,
    preprocess_crops,
)
from localizer.perception.recognize import make_recognizer, recognizer_names


def _probs(classes: list[int], peak: float = 0.9) -> np.ndarray:
    """(T, C) probabilities whose best class at step t is classes[t] with ``peak``."""
    probs = np.full((len(classes), NUM_CLASSES), (1.0 - peak) / (NUM_CLASSES - 1))
    probs[np.arange(len(classes)), classes] = peak
    return probs


def _cls(char: str) -> int:
    return ALPHABET.index(char) + 1


# --------------------------------------------------------------------------- decoding


def test_greedy_decoding_merges_repeats_and_drops_blanks() -> None:
    a, b = _cls("A"), _cls("B")
    # "A A _ A B B _" -> "AAB": a blank separates two real A's; repeats merge.
    decoded = ctc_greedy_decode(_probs([a, a, BLANK, a, b, b, BLANK]))
    assert decoded.text == "AAB"
    assert len(decoded.char_probs) == 3


def test_greedy_decoding_of_sign_text_with_doubled_digits() -> None:
    steps = [BLANK] + [c for ch in "K1+100" for c in (_cls(ch), _cls(ch), BLANK)]
    assert ctc_greedy_decode(_probs(steps)).text == "K1+100"


def test_confidence_is_the_least_certain_character() -> None:
    probs = _probs([_cls("S"), BLANK, _cls("1"), BLANK, _cls("-")], peak=0.95)
    probs[2] = 0.0
    probs[2, _cls("1")] = 0.6
    probs[2, BLANK] = 0.4
    decoded = ctc_greedy_decode(probs)
    assert decoded.text == "S1-"
    assert decoded.confidence == pytest.approx(0.6)


def test_all_blank_reads_empty_with_zero_confidence() -> None:
    decoded = ctc_greedy_decode(_probs([BLANK] * 10))
    assert decoded.text == ""
    assert decoded.confidence == 0.0


def test_decoding_rejects_a_matrix_of_the_wrong_width() -> None:
    with pytest.raises(ValueError, match="probs must be"):
        ctc_greedy_decode(np.zeros((5, NUM_CLASSES + 1)))


def test_preprocess_keeps_aspect_and_pads_with_zero() -> None:
    crop = np.random.default_rng(0).integers(0, 256, size=(48, 96, 3), dtype=np.uint8)
    batch = preprocess_crops([crop])
    assert batch.shape == (1, 3, INPUT_HEIGHT, INPUT_WIDTH)
    width = 96 * INPUT_HEIGHT // 48
    assert np.all(batch[0, :, :, width:] == 0.0)
    assert abs(float(batch[0, :, :, :width].mean())) < 1e-4


# --------------------------------------------------------------------------- weights errors


def test_missing_weights_file_names_the_file(tmp_path: Path) -> None:
    path = tmp_path / "nope.onnx"
    with pytest.raises(CrnnModelError, match=r"nope\.onnx"):
        CrnnRecognizer(path)


def test_corrupt_weights_file_names_the_file(tmp_path: Path) -> None:
    path = tmp_path / "broken.onnx"
    path.write_bytes(b"this is not an onnx model" * 10)
    with pytest.raises(CrnnModelError, match=r"broken\.onnx"):
        CrnnRecognizer(path)


# --------------------------------------------------------------------------- shipped model


def test_the_model_ships_with_the_package() -> None:
    assert DEFAULT_MODEL_PATH.is_file(), f"no shipped weights at {DEFAULT_MODEL_PATH}"


def test_crnn_is_a_registered_backend() -> None:
    assert "crnn" in recognizer_names()
    assert make_recognizer("crnn").name == "crnn"


def test_shipped_model_reads_clean_plates_and_survives_bad_crops() -> None:
    # the plates as the simulator prints them (the one test here that needs minesim)
    from minesim.signs.model import Sign
    from minesim.signs.texture import plate_width_for_text, render_sign_texture

    texts = ("K7+350", "S4-12", "ESCAPE EXIT 11", "TR-608")
    kinds = ("mileage", "location", "escape", "equipment")
    crops = []
    for kind, text in zip(kinds, texts, strict=True):
        sign = Sign(0, kind, text, 0.0, "left", (0.0, 0.0, 0.0), (1.0, 0.0, 0.0),
                    plate_width_for_text(text, 0.3, 0.6), 0.3, 1.8)
        crops.append(render_sign_texture(sign, px_per_m=160.0))  # 48 px tall
    bad = [np.zeros((0, 10, 3), np.uint8), np.zeros((48, 100), np.uint8)]
    reads = CrnnRecognizer().recognize([*crops, *bad])
    assert [r.text for r in reads[:4]] == list(texts)
    assert all(r.confidence > 0.5 for r in reads[:4])
    assert all(r.text == "" and r.confidence == 0.0 for r in reads[4:])
