"""Bad input, end to end: frame → SignReader → SignFixer → pose fix, or none.

Black, saturated and all-noise frames, a plate cut by the image border, two plates in
view, text that is in no dictionary, frames of the wrong size or dtype: no crash, and no
false fix. Frames are drawn with :mod:`localizer.testing.scenes` (its wall and plate
faces, each plate warped to where the vehicle camera sees it from the true body pose),
so every fix has a known truth. The recognizer is the scenes' scripted one (it says what
a real one would have read), so the tests pin the chain's behaviour, not an OCR model's;
one test reads with rapidocr.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace

import numpy as np
import pytest

from localizer.map import Landmark
from localizer.perception.detect import DetectorParams, quad_iou
from localizer.perception.dictionary import SignDictionary
from localizer.perception.fix import FixGateParams, FixOutcome, SignFixer
from localizer.perception.matching import PlanarPose
from localizer.perception.reader import ReaderParams, SignReader
from localizer.perception.recognize import Recognizer, make_recognizer
from localizer.perception.types import FrameReading, TextRead
from localizer.testing.scenes import (
    BLACK,
    BLUE,
    VEHICLE_CAMERA,
    WHITE,
    YELLOW,
    ScriptedRecognizer,
    frame_with,
    straight_roadway_map,
    wall_plate,
)
from localizer.testing.scenes import project as project_corners

CAMERA = VEHICLE_CAMERA
LANDMARKS = (
    wall_plate(1, "K0+050", 50.0, "right", 1.14),
    wall_plate(2, "S1-05", 48.0, "right", 0.9),
    wall_plate(3, "S1-06", 172.0, "left", 0.9),
    wall_plate(4, "K0+100", 100.0, "left", 1.14),
)
FACE = {1: (YELLOW, BLACK), 2: (BLUE, WHITE), 3: (BLUE, WHITE), 4: (YELLOW, BLACK)}
MAP = straight_roadway_map(LANDMARKS, length_m=300.0)
# Turned 20° toward the right wall: K0+050 and S1-05 (both on it) 4-5 m from the camera.
BODY = PlanarPose(41.5, 0.6, math.radians(-20.0))
BODY_TWO = BODY


def project(landmark: Landmark, body: PlanarPose) -> np.ndarray:
    uv = project_corners(landmark, body)
    assert np.isfinite(uv).all(), "the plate must be in front of the camera"
    return uv


def render(body: PlanarPose, plates: Sequence[Landmark], seed: int,
           texts: dict[int, str] | None = None, shift_px: tuple[float, float] = (0.0, 0.0),
           ) -> np.ndarray:
    """The vehicle camera's frame at ``body``: the scenes' wall (``seed``) with each of
    ``plates`` drawn where it projects, shifted by ``shift_px``, carrying its label or
    the text ``texts`` gives for its id."""
    return frame_with([((texts or {}).get(lm.id, lm.label), *FACE[lm.id], lm.width_m,
                        project(lm, body) + shift_px) for lm in plates], seed=seed)


def scripted(yellow: str = "K0+050", blue: str = "S1-05") -> ScriptedRecognizer:
    """Reads a yellow plate as ``yellow`` and a blue one as ``blue``, confidence 0.95."""
    return ScriptedRecognizer(yellow=TextRead(yellow, 0.95), blue=TextRead(blue, 0.95))


def chain(recognizer: Recognizer | None = None) -> tuple[SignReader, SignFixer]:
    reader = SignReader(SignDictionary.from_map(MAP), CAMERA,
                        recognizer=recognizer or scripted())
    return reader, SignFixer(MAP, CAMERA)


def fixes(
    image: object, prior: PlanarPose, recognizer: Recognizer | None = None
) -> tuple[FrameReading, tuple[FixOutcome, ...]]:
    reader, fixer = chain(recognizer)
    reading = reader.read(image, t_s=12.5)  # type: ignore[arg-type]
    return reading, fixer.fix_frame(reading, prior)


def assert_true_fixes_only(
    outcomes: Sequence[FixOutcome], body: PlanarPose, ids: set[int]
) -> None:
    """Every fix is of a plate really in view, and close to the truth."""
    for outcome in outcomes:
        fix = outcome.fix
        if fix is None:
            continue
        assert int(fix.source_id) in ids
        assert math.hypot(fix.x_m - body.x_m, fix.y_m - body.y_m) < 0.3
        assert abs(math.remainder(fix.theta_rad - body.theta_rad, 2 * math.pi)) < math.radians(2)


# ---------------------------------------------------------------------------------------


def test_a_clean_frame_gives_a_true_fix() -> None:
    """The control: the same chain does produce a fix when the input is good."""
    reading, outcomes = fixes(render(BODY, [MAP.landmark(1)], seed=0), BODY)
    assert reading.status == "ok"
    good = [o for o in outcomes if o.fix is not None]
    assert len(good) == 1, [o.reason for o in outcomes]
    assert good[0].fix.source_id == "1" and good[0].fix.t_s == 12.5
    assert_true_fixes_only(outcomes, BODY, {1})


@pytest.mark.parametrize("kind", ["black", "saturated", "noise"])
def test_unusable_frames_give_no_fix(kind: str) -> None:
    rng = np.random.default_rng(1)
    image = {
        "black": np.zeros((480, 640, 3), np.uint8),
        "saturated": np.full((480, 640, 3), 255, np.uint8),
        "noise": rng.integers(0, 256, (480, 640, 3), dtype=np.uint8),
    }[kind]
    reading, outcomes = fixes(image, BODY)
    assert reading.status != "ok" or not reading.usable
    assert all(o.fix is None for o in outcomes)


@pytest.mark.parametrize(
    "image",
    [np.zeros((240, 320, 3), np.uint8), np.zeros((480, 640, 3), np.float32),
     np.zeros((480, 640, 3), np.uint16), np.zeros((480, 640), np.uint8),
     np.zeros((480, 640, 4), np.uint8), [[0, 0, 0]], None],
    ids=["wrong size", "float32", "uint16", "grey", "rgba", "list", "none"],
)
def test_frames_of_the_wrong_size_or_dtype_give_no_fix(image: object) -> None:
    reading, outcomes = fixes(image, BODY)
    assert reading.status == "bad_input" and reading.detail
    assert outcomes == ()


def test_a_plate_cut_by_the_image_border_gives_no_fix() -> None:
    # Shift the plate so its right end leaves the image.
    uv = project(MAP.landmark(1), BODY)
    image = render(BODY, [MAP.landmark(1)], seed=2, shift_px=(640.0 - uv[:, 0].mean(), 0.0))
    recognizer = scripted()
    reading, outcomes = fixes(image, BODY, recognizer)
    assert all(o.fix is None for o in outcomes)
    assert any(o.truncated for o in reading.observations)
    assert recognizer.crops == 0  # a cut plate is not even read


def test_two_plates_in_view_each_fix_their_own_landmark() -> None:
    in_view = [MAP.landmark(1), MAP.landmark(2)]
    reading, outcomes = fixes(render(BODY_TWO, in_view, seed=3), BODY_TWO)
    assert len(reading.observations) == 2
    assert_true_fixes_only(outcomes, BODY_TWO, {1, 2})
    sources = [o.fix.source_id for o in outcomes if o.fix is not None]
    assert len(sources) == len(set(sources)) >= 1


def test_two_plates_read_as_one_text_give_no_false_fix() -> None:
    """The recognizer reads both plates as K0+050. The blue one is S1-05's 0.9 m plate,
    not of the mapped K0+050 plate's shape (1.14 m): the reader says so and it gives no
    fix; the yellow one is K0+050 and may."""
    image = render(BODY_TWO, [MAP.landmark(1), MAP.landmark(2)], seed=4,
                   texts={2: "K0+050"})
    reading, outcomes = fixes(image, BODY_TWO, scripted(blue="K0+050"))
    assert len(reading.observations) == 2
    assert sorted(o.reason for o in outcomes if o.fix is None) == ["read:shape"]
    assert_true_fixes_only(outcomes, BODY_TWO, {1})


def test_two_plates_claiming_one_landmark_are_both_rejected() -> None:
    """Two plates of one frame matched to the same landmark: at most one is; neither
    gives a fix (it is not known which is wrong)."""
    reader, fixer = chain()
    reading = reader.read(render(BODY, [MAP.landmark(1)], seed=4), t_s=2.0)
    (observation,) = reading.observations
    twice = FrameReading(reading.status, (observation, observation), t_s=reading.t_s)
    outcomes = fixer.fix_frame(twice, BODY)
    assert [o.reason for o in outcomes] == ["duplicate_landmark"] * 2


def test_text_in_no_dictionary_gives_no_fix() -> None:
    image = render(BODY, [MAP.landmark(1)], seed=5, texts={1: "ZX-91"})
    reading, outcomes = fixes(image, BODY, scripted(yellow="ZX-91"))
    assert reading.status == "ok" and len(reading.observations) == 1
    assert reading.observations[0].text == ""  # the dictionary rejected the read
    assert [o.reason for o in outcomes] == ["match:no_dictionary_text"]


@pytest.mark.parametrize("misread", ["K0+100", "S1-06"])
def test_a_misread_valid_text_gives_no_false_fix(misread: str) -> None:
    """K0+050's plate read as another sign's text (50 m on, or 120 m on and a location
    code): joint likelihood either finds the plate in view or rejects; it never fixes on
    the sign the text names."""
    image = render(BODY, [MAP.landmark(1)], seed=6, texts={1: misread})
    _, outcomes = fixes(image, BODY, scripted(yellow=misread))
    assert len(outcomes) == 1
    assert_true_fixes_only(outcomes, BODY, {1})


def test_a_bad_prior_gives_no_fix() -> None:
    image = render(BODY, [MAP.landmark(1)], seed=7)
    far_off = PlanarPose(BODY.x_m - 9.0, BODY.y_m, BODY.theta_rad)
    _, outcomes = fixes(image, far_off)
    assert len(outcomes) == 1 and outcomes[0].fix is None


def test_rapidocr_reading_gives_only_true_fixes() -> None:
    """The real recognizer on a drawn plate: whatever it reads, no false fix."""
    image = render(BODY, [MAP.landmark(1)], seed=8)
    reading, outcomes = fixes(image, BODY, make_recognizer("rapidocr"))
    assert reading.status == "ok"
    assert_true_fixes_only(outcomes, BODY, {1})


def test_a_fix_beyond_the_jump_gate_is_dropped() -> None:
    image = render(BODY, [MAP.landmark(1)], seed=9)
    reader, _ = chain()
    strict = SignFixer(MAP, CAMERA, gates=FixGateParams(max_jump_m=0.05))
    prior = PlanarPose(BODY.x_m + 0.4, BODY.y_m, BODY.theta_rad)
    outcomes = strict.fix_frame(reader.read(image), prior)
    assert [o.reason for o in outcomes] == ["jump"]
    assert outcomes[0].pnp is not None and outcomes[0].pnp.ok  # PnP itself was fine


def test_a_plate_whose_edges_are_not_found_is_read_but_gives_no_fix() -> None:
    # Edge thresholds no fit can meet: the plate is still found (for reading, and for
    # the detector's recall) with the region's rough corners, which must never feed PnP.
    image = render(BODY, [MAP.landmark(1)], seed=12)
    params = ReaderParams(detector=DetectorParams(max_edge_rms_px=1e-3))
    reader = SignReader(SignDictionary.from_map(MAP), CAMERA, params, scripted())
    reading = reader.read(image, t_s=3.0)
    (observation,) = reading.observations
    assert observation.text == "K0+050" and observation.landmark_ids == (1,)
    assert "rough corners" in observation.rejection and not observation.usable
    truth = project(MAP.landmark(1), BODY)
    assert quad_iou(observation.corners_px, truth) > 0.5
    assert all(o.fix is None for o in SignFixer(MAP, CAMERA).fix_frame(reading, BODY))


def test_the_detectors_corner_sigma_sets_the_fix_covariance() -> None:
    image = render(BODY, [MAP.landmark(1)], seed=13)
    reader, fixer = chain()
    (observation,) = reader.read(image, t_s=3.0).observations
    # the reader carries the corner σ its detector states for the (precise) plate
    (detection,) = reader.detector.detect(image).detections
    assert math.isfinite(detection.corner_sigma_px)
    assert observation.corner_sigma_px == detection.corner_sigma_px
    sigmas = []
    for corner_sigma_px in (0.5, 1.5):
        outcome = fixer.fix(replace(observation, corner_sigma_px=corner_sigma_px), BODY)
        assert outcome.fix is not None, outcome.reason
        sigmas.append(math.sqrt(np.linalg.eigvalsh(outcome.fix.covariance[:2, :2])[-1]))
    # corner noise 3x bigger: a less certain fix (the survey error is the same in both)
    assert sigmas[1] > 1.5 * sigmas[0], sigmas
