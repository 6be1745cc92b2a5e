"""Joint likelihood matching (seed Appendix B.1): text term, spatial term, decisions.

A synthetic straight roadway along +x (walls at y = ±2.6 m, plates facing into it) and
the vehicle camera's numbers, written out: the localizer's tests never import minesim.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from localizer.map import Landmark, PriorMap
from localizer.perception.matching import (
    LandmarkMatcher,
    MatchingParams,
    PlanarPose,
    camera_pose_in_map,
    ngram_counts,
    observed_plate_in_map,
    text_similarity,
)
from localizer.perception.types import SignObservation
from localizer.testing.scenes import (
    ROADWAY_HALF_WIDTH_M,
    VEHICLE_CAMERA,
    K,
    in_image,
    straight_roadway_map,
    wall_plate,
)
from localizer.testing.scenes import project as project_corners

CAMERA = VEHICLE_CAMERA
HALF_WIDTH_M = ROADWAY_HALF_WIDTH_M
plate = wall_plate


def roadway_map(landmarks: list[Landmark], length_m: float = 400.0) -> PriorMap:
    return straight_roadway_map(landmarks, length_m, extra_labels=("K9+999",))


MAP = roadway_map([
    plate(1, "K0+050", 50.0, "right"),
    plate(2, "S1-05", 40.0, "left", 0.9),
    plate(3, "S1-06", 125.0, "left", 0.9),
    plate(4, "K0+100", 100.0, "left"),
    plate(5, "PUMP P-08", 60.0, "right", 1.4),
    plate(6, "PUMP P-08", 260.0, "right", 1.4),  # the same text in another zone
    plate(7, "S1-05", 40.0, "right", 0.9),  # and on the opposite wall
])


def project(landmark: Landmark, body: PlanarPose) -> np.ndarray:
    uv = project_corners(landmark, body)
    assert in_image(uv, margin_px=0.0), "the plate must be in front of the camera, in the image"
    return uv


def observe(landmark: Landmark, body: PlanarPose, text: str | None = None,
            prior_map: PriorMap = MAP) -> SignObservation:
    """What the reader hands over: corners of ``landmark``, read (and accepted) as ``text``."""
    text = landmark.label if text is None else text
    ids = tuple(lm.id for lm in prior_map.with_label(text))
    return SignObservation(project(landmark, body), text, text if ids else "", 0.9, ids)


@pytest.fixture(scope="module")
def matcher() -> LandmarkMatcher:
    return LandmarkMatcher(MAP, CAMERA)


# --- text term ----------------------------------------------------------------------------


def test_text_similarity_ranks_look_alikes_between_equal_and_unrelated() -> None:
    assert text_similarity("S1-05", "S1-05") == pytest.approx(1.0)
    assert text_similarity(" s1-05 ", "S1-05") == pytest.approx(1.0)  # case, blanks
    look_alike = text_similarity("S1-05", "S1-06")
    assert 0.55 < look_alike < 0.85
    assert text_similarity("K1+050", "K1+100") < look_alike  # two characters differ
    assert text_similarity("S1-05", "K0+050") < 0.35
    assert text_similarity("", "S1-05") == 0.0
    assert text_similarity("S1-05", "S1-06") == text_similarity("S1-06", "S1-05")


def test_ngrams_carry_boundary_markers() -> None:
    grams = ngram_counts("AB")
    assert grams == {"A": 1, "B": 1, "^A": 1, "AB": 1, "B$": 1, "^AB": 1, "AB$": 1}


def test_vectorized_text_term_equals_the_pairwise_cosine(matcher: LandmarkMatcher) -> None:
    for text in ("S1-05", "PUMP P-O8", "XQ-77", "K0+05O"):  # O for 0: grams no label has
        expected = [text_similarity(text, lm.label) for lm in MAP.landmarks]
        np.testing.assert_allclose(matcher.text_similarities(text), expected, atol=1e-12)


# --- spatial term -------------------------------------------------------------------------


def test_observed_plate_is_located_from_the_prior_pose() -> None:
    body = PlanarPose(27.0, 0.4, 0.05)
    target = MAP.landmark(2)
    observed = observed_plate_in_map(project(target, body), K,
                                     camera_pose_in_map(body, CAMERA), target.height_m)
    assert observed is not None
    np.testing.assert_allclose(observed.center_m, target.position_m, atol=1e-9)
    assert observed.facing_yaw_rad == pytest.approx(target.normal_yaw_rad, abs=1e-9)
    cam = camera_pose_in_map(body, CAMERA)[:3, 3]
    assert observed.range_m == pytest.approx(np.linalg.norm(target.position_m - cam))


def test_plausible_landmarks_are_ahead_in_view_and_facing_the_camera(
    matcher: LandmarkMatcher,
) -> None:
    visible = dict(zip(MAP.ids, matcher.plausible(PlanarPose(30.0, 0.0, 0.0)), strict=True))
    assert visible[2] and visible[7] and visible[1]  # 10-20 m ahead
    assert not visible[4] and not visible[6]  # beyond 30 m
    behind = dict(zip(MAP.ids, matcher.plausible(PlanarPose(45.0, 0.0, 0.0)), strict=True))
    assert not behind[2]  # behind the camera
    turned = dict(zip(MAP.ids, matcher.plausible(PlanarPose(30.0, 0.0, math.pi)), strict=True))
    assert not any(turned.values())  # driving the other way: every plate is behind


# --- decisions ----------------------------------------------------------------------------


def test_picks_the_right_plate_among_look_alikes_with_a_good_prior(
    matcher: LandmarkMatcher,
) -> None:
    body = PlanarPose(25.0, 0.3, 0.02)
    prior = PlanarPose(25.4, 0.1, 0.02 + math.radians(1.0))
    for landmark_id in (2, 7, 1):  # S1-05 left, S1-05 right (same text), K0+050
        result = matcher.match(observe(MAP.landmark(landmark_id), body), prior)
        assert result.landmark_id == landmark_id, result
        assert result.margin >= MatchingParams().min_margin
    repeated = matcher.match(observe(MAP.landmark(5), PlanarPose(50.0, 0.0, 0.0)),
                             PlanarPose(50.5, -0.2, 0.01))
    assert repeated.landmark_id == 5  # not the PUMP P-08 200 m on


def test_a_one_character_misread_is_matched_to_the_plate_in_view(
    matcher: LandmarkMatcher,
) -> None:
    """Read S1-06 (a valid text, 85 m on) off the S1-05 plate in view: joint likelihood."""
    body = PlanarPose(30.0, 0.0, 0.0)
    result = matcher.match(observe(MAP.landmark(2), body, "S1-06"), body)
    assert result.landmark_id == 2
    assert result.candidates[0].text_similarity < 0.85


def test_the_spatial_term_alone_never_names_a_sign(matcher: LandmarkMatcher) -> None:
    """The S1-05 plate read as K0+100: the right place, an unrelated text: rejected."""
    body = PlanarPose(30.0, 0.0, 0.0)
    result = matcher.match(observe(MAP.landmark(2), body, "K0+100"), body)
    assert result.landmark_id is None
    assert result.reason in ("weak", "text_mismatch")


@pytest.mark.parametrize(
    "prior",
    [PlanarPose(22.0, 0.0, 0.0), PlanarPose(30.0, 2.5, 0.0), PlanarPose(30.0, 0.0, 0.25),
     PlanarPose(130.0, 0.0, 0.0)],
    ids=["8 m behind", "2.5 m aside", "14 deg off", "100 m on"],
)
def test_a_bad_prior_is_rejected_not_guessed(matcher: LandmarkMatcher, prior: PlanarPose) -> None:
    body = PlanarPose(30.0, 0.0, 0.0)
    result = matcher.match(observe(MAP.landmark(2), body), prior)
    assert result.landmark_id is None
    assert result.reason in ("weak", "no_plausible_landmark")


def test_text_in_no_dictionary_is_rejected(matcher: LandmarkMatcher) -> None:
    body = PlanarPose(30.0, 0.0, 0.0)
    unknown = observe(MAP.landmark(2), body, "ZX-91")
    assert unknown.text == "" and not unknown.landmark_ids  # the dictionary said no
    assert matcher.match(unknown, body).reason == "no_dictionary_text"
    raw = LandmarkMatcher(MAP, CAMERA, MatchingParams(require_dictionary_text=False))
    result = raw.match(unknown, body)  # even read raw, it looks like no sign in view
    assert result.landmark_id is None and result.reason in ("weak", "text_mismatch")


def test_ties_are_rejected() -> None:
    """One plate surveyed twice (two ids, same place, same text): no way to choose."""
    twice = roadway_map([plate(1, "S1-05", 40.0, "left", 0.9),
                         plate(2, "S1-05", 40.0, "left", 0.9)])
    body = PlanarPose(30.0, 0.0, 0.0)
    result = LandmarkMatcher(twice, CAMERA).match(observe(twice.landmark(1), body,
                                                          prior_map=twice), body)
    assert result.landmark_id is None and result.reason == "ambiguous"
    assert result.margin == pytest.approx(0.0, abs=1e-12)


def test_near_ties_below_the_margin_are_rejected() -> None:
    """Same text 1.5 m apart on one wall, prior 0.75 m off toward the other: ambiguous."""
    close = roadway_map([plate(1, "S1-05", 40.0, "left", 0.9),
                         plate(2, "S1-05", 41.5, "left", 0.9)])
    body = PlanarPose(30.0, 0.0, 0.0)
    observation = observe(close.landmark(1), body, prior_map=close)
    matcher = LandmarkMatcher(close, CAMERA)
    assert matcher.match(observation, body).landmark_id == 1
    result = matcher.match(observation, PlanarPose(30.75, 0.0, 0.0))
    assert result.landmark_id is None and result.reason == "ambiguous"


def test_truncated_plates_are_not_matched(matcher: LandmarkMatcher) -> None:
    body = PlanarPose(30.0, 0.0, 0.0)
    obs = observe(MAP.landmark(2), body)
    cut = SignObservation(obs.corners_px, obs.text_raw, obs.text, 0.9, obs.landmark_ids,
                          truncated=True)
    assert matcher.match(cut, body).reason == "truncated"


def test_wrong_sign_rate_on_a_long_roadway_stays_below_half_a_percent() -> None:
    """1000 sightings: prior errors (1 m, 2°; 5 % off by 20-60 m), 5 % look-alike reads,
    0.5 px corner noise. The issue's target: ≤ 0.5 % wrong, the rest right or rejected."""
    rng = np.random.default_rng(12)
    landmarks, next_id = [], 1
    for k in range(1, 21):  # mileage every 50 m, alternating walls
        landmarks.append(plate(next_id, f"K0+{50 * k:03d}" if k < 20 else "K1+000",
                               50.0 * k, "right" if k % 2 else "left"))
        next_id += 1
    for k in range(1, 9):  # location codes every 125 m, look-alike numbers
        landmarks.append(plate(next_id, f"S1-{k:02d}", 125.0 * k - 12.0,
                               "left" if k % 2 else "right", 0.9))
        next_id += 1
    for x in (180.0, 620.0):  # one equipment code in two zones
        landmarks.append(plate(next_id, "PUMP P-08", x, "right", 1.4))
        next_id += 1
    long_map = roadway_map(landmarks, 1100.0)
    labels = [lm.label for lm in landmarks]
    matcher = LandmarkMatcher(long_map, CAMERA)
    outcomes = {"correct": 0, "wrong": 0, "rejected": 0}
    sightings = 0
    while sightings < 1000:
        target = landmarks[rng.integers(len(landmarks))]
        body = PlanarPose(target.position_m[0] - rng.uniform(6.0, 16.0), rng.uniform(-1.2, 1.2),
                          rng.normal(0.0, math.radians(3.0)))
        try:
            corners = project(target, body) + rng.normal(0.0, 0.5, (4, 2))
        except AssertionError:
            continue  # not in view from there
        sightings += 1
        text = target.label
        if rng.random() < 0.05:  # the dictionary turned a misread into the nearest other text
            text = max((lb for lb in labels if lb != target.label),
                       key=lambda lb: text_similarity(lb, target.label))
        ids = tuple(lm.id for lm in long_map.with_label(text))
        if rng.random() < 0.05:
            shift = rng.uniform(20.0, 60.0) * rng.choice([-1.0, 1.0])
            prior = PlanarPose(body.x_m + shift, body.y_m, body.theta_rad)
        else:
            prior = PlanarPose(body.x_m + rng.normal(0, 1.0), body.y_m + rng.normal(0, 0.5),
                               body.theta_rad + rng.normal(0, math.radians(2.0)))
        result = matcher.match(SignObservation(corners, text, text, 0.9, ids), prior)
        if result.landmark_id is None:
            outcomes["rejected"] += 1
        else:
            outcomes["correct" if result.landmark_id == target.id else "wrong"] += 1
    assert outcomes["wrong"] <= 5, outcomes
    assert outcomes["correct"] >= 600, outcomes


@pytest.mark.parametrize(
    ("field", "value"),
    [("alpha", 1.5), ("sigma_d_m", 0.0), ("kappa_m_per_rad", -0.8), ("ngram_max", 0),
     ("min_score", 1.2), ("max_range_m", 0.1)],
)
def test_params_reject_nonsense(field: str, value: float) -> None:
    with pytest.raises(ValueError, match=field):
        MatchingParams(**{field: value})


def test_defaults_are_the_papers() -> None:
    params = MatchingParams()
    assert (params.alpha, params.sigma_d_m, params.kappa_m_per_rad) == (0.6, 1.5, 0.8)
