"""Domain dictionary: corrections accepted, near-misses and ties rejected, ids carried."""

from __future__ import annotations

import numpy as np
import pytest

from localizer.map import Landmark, PriorMap
from localizer.perception.dictionary import DictionaryParams, SignDictionary, normalize_text
from localizer.types import DrivableBoundary

TEXTS = ("K1+050", "K1+100", "S1-05", "S1-06", "S1-08", "REFUGE R2", "PUMP P-08")
IDS = {"K1+050": [1], "K1+100": [2], "S1-05": [3], "S1-06": [4, 9], "S1-08": [5],
       "REFUGE R2": [7], "PUMP P-08": [8]}
DICTIONARY = SignDictionary(TEXTS, IDS)


@pytest.mark.parametrize(
    ("read", "text"),
    [
        ("S1-05", "S1-05"),
        ("s1-06", "S1-06"),  # case
        ("REFUGE  R2", "REFUGE R2"),  # spaces, as OCR adds or drops them
        ("REFUGER2", "REFUGE R2"),
        ("K1＋050", "K1+050"),  # full-width plus (NFKC)
        ("S1-O5", "S1-05"),  # one wrong character in five
        ("K1+O50", "K1+050"),
        ("PUMPP-O8", "PUMP P-08"),
    ],
)
def test_reads_are_corrected_to_the_nearest_valid_text(read: str, text: str) -> None:
    match = DICTIONARY.correct(read)
    assert match.accepted and match.text == text
    assert match.landmark_ids == tuple(IDS[text])
    assert match.reason == ""


@pytest.mark.parametrize(
    ("read", "why"),
    [
        ("S1-0", "ambiguous"),  # as near S1-05 as S1-06: never guessed
        ("K1+150", "ambiguous"),  # one edit from K1+050 and from K1+100
        ("XYZ", "away"),
        ("K2+750", "away"),  # two wrong of six: beyond the threshold
        ("", "empty"),
        ("   ", "empty"),
    ],
)
def test_far_and_ambiguous_reads_are_rejected(read: str, why: str) -> None:
    match = DICTIONARY.correct(read)
    assert not match.accepted
    assert match.text == "" and match.landmark_ids == ()
    assert why in match.reason


def test_threshold_is_on_normalized_edit_distance() -> None:
    strict = SignDictionary(TEXTS, IDS, DictionaryParams(max_distance=0.1))
    assert not strict.correct("S1-O5").accepted  # 1/5 = 0.2 > 0.1
    assert strict.correct("S1-05").accepted
    loose = SignDictionary(TEXTS, IDS, DictionaryParams(max_distance=0.2))
    assert loose.correct("S1-O5").text == "S1-05"  # 0.2 is within 0.2
    assert DICTIONARY.correct("S1-O5").distance == pytest.approx(0.2)


def test_margin_rejects_near_ties() -> None:
    # "S1-5" is 1 edit from S1-05 (0.2) and 2 from S1-06 (0.4).
    assert SignDictionary(TEXTS, IDS).correct("S1-5").text == "S1-05"
    wary = SignDictionary(TEXTS, IDS, DictionaryParams(min_margin=0.25))
    assert "ambiguous" in wary.correct("S1-5").reason


def _landmark(i: int, label: str, x: float) -> Landmark:
    return Landmark(i, label, [x, -2.4, 1.8], [0.0, 1.0, 0.0], 1.8, 0.9, 0.3)


def test_from_map_carries_every_landmark_with_a_repeated_label() -> None:
    landmarks = (_landmark(1, "S1-05", 10.0), _landmark(2, "K0+050", 50.0),
                 _landmark(3, "S1-05", 180.0))
    boundary = DrivableBoundary(np.array([[0.0, 2.5], [200.0, 2.5]]),
                                np.array([[0.0, -2.5], [200.0, -2.5]]))
    prior = PriorMap(landmarks, boundary, ("K0+050", "S1-05", "S1-06"))
    dictionary = SignDictionary.from_map(prior)
    assert dictionary.correct("S1-O5").landmark_ids == (1, 3)
    assert dictionary.plate_size_m(3) == (0.9, 0.3)
    # A valid text that no landmark carries gives no candidate sign: rejected.
    match = dictionary.correct("S1-06")
    assert not match.accepted and "no landmark" in match.reason


def test_without_ids_corrections_are_accepted_bare() -> None:
    match = SignDictionary(TEXTS).correct("s1-08")
    assert match.text == "S1-08" and match.landmark_ids == ()


def test_normalize_text() -> None:
    assert normalize_text(" k1＋0 50\t") == "K1+050"


def test_bad_dictionaries_and_params_are_refused() -> None:
    with pytest.raises(ValueError, match="same once normalized"):
        SignDictionary(["REFUGE R2", "REFUGER2"])
    with pytest.raises(ValueError, match="empty"):
        SignDictionary(["S1-05", "  "])
    with pytest.raises(ValueError, match="not in the dictionary"):
        SignDictionary(["S1-05"], {"S1-06": [1]})
    for bad in ({"max_distance": 1.0}, {"max_distance": -0.1}, {"min_margin": float("nan")}):
        with pytest.raises(ValueError):
            DictionaryParams(**bad)
