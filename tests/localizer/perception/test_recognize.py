"""Rectification, the recognizer interface and its rapidocr backends, and the reader.

Plates are drawn with :mod:`localizer.testing.scenes`, as in ``test_detect.py``. The
reader's tests use the scenes' scripted recognizer (it returns what it is told and counts
the crops it is given), so they pin the chain's behaviour; the rapidocr tests read real
crops and frames (the models ship with the package, offline; loaded once per module).
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from localizer.perception.dictionary import SignDictionary
from localizer.perception.reader import ReaderParams, SignReader
from localizer.perception.recognize import (
    RapidOcrFullFrame,
    RapidOcrRecognizer,
    Recognizer,
    RecognizerError,
    make_recognizer,
    recognizer_names,
)
from localizer.perception.rectify import RectifyParams, plate_aspect, rectify_plate
from localizer.perception.types import TextRead
from localizer.testing.scenes import (
    BLACK,
    BLUE,
    WHITE,
    YELLOW,
    K,
    ScriptedRecognizer,
    frame_with,
    plate_corners,
    plate_texture,
    straight_roadway_map,
    wall_plate,
)
from localizer.types import CameraInfo

CAMERA = CameraInfo(640, 480, K, np.eye(4))


# --- rectification --------------------------------------------------------------------


@pytest.mark.parametrize("yaw_deg", [0.0, 35.0, -55.0])
@pytest.mark.parametrize("distance_m", [4.0, 10.0])
def test_plate_aspect_is_metric_with_k(yaw_deg: float, distance_m: float) -> None:
    corners = plate_corners(distance_m, yaw_deg, 1.14, lateral_m=0.5, roll_deg=5.0)
    assert plate_aspect(corners, K) == pytest.approx(1.14 / 0.3, rel=1e-9)
    # Without K, the quad's own edge ratio: foreshortened when seen obliquely.
    seen = plate_aspect(corners)
    assert seen == pytest.approx(1.14 / 0.3, rel=0.05) if yaw_deg == 0 else seen < 3.6


def test_rectified_crop_is_upright_fixed_height_and_shows_the_plate() -> None:
    corners = plate_corners(5.0, 40.0, 1.14, lateral_m=0.3)
    frame = frame_with([("K1+050", YELLOW, BLACK, 1.14, corners)], seed=2)
    params = RectifyParams()
    crop = rectify_plate(frame, corners, K, params)
    inner_aspect = (1.14 / 0.3 - 2 * params.inset) / (1 - 2 * params.inset)
    assert crop.shape == (params.height_px, round(params.height_px * inner_aspect), 3)
    assert crop.dtype == np.uint8
    # The same region of the flat texture, scaled to the crop: the warp undid perspective.
    texture = plate_texture("K1+050", YELLOW, BLACK, 1.14)
    h, w = texture.shape[:2]
    m_h, m_w = round(params.inset * h), round(params.inset * h)
    expected = cv2.resize(texture[m_h:h - m_h, m_w:w - m_w], crop.shape[1::-1],
                          interpolation=cv2.INTER_AREA)
    assert np.abs(crop.astype(int) - expected.astype(int)).mean() < 25


def test_rectify_params_reject_nonsense() -> None:
    for bad in ({"height_px": 4}, {"inset": 0.5}, {"min_aspect": 3.0, "max_aspect": 2.0}):
        with pytest.raises(ValueError):
            RectifyParams(**bad)


# --- recognizers ----------------------------------------------------------------------


def test_backends_are_chosen_by_name() -> None:
    assert "rapidocr" in recognizer_names()
    backend = make_recognizer("rapidocr")
    assert isinstance(backend, Recognizer) and backend.name == "rapidocr"
    with pytest.raises(RecognizerError, match=r"known: .*rapidocr"):
        make_recognizer("tesseract")
    with pytest.raises(ValueError, match="unknown recognizer"):
        ReaderParams(recognizer="tesseract")


@pytest.fixture(scope="module")
def rapidocr() -> RapidOcrRecognizer:
    recognizer = RapidOcrRecognizer()
    recognizer.engine  # load the models once for the module  # noqa: B018
    return recognizer


@pytest.mark.parametrize(
    ("text", "colours", "distance_m", "yaw_deg"),
    [("K1+050", (YELLOW, BLACK), 5.0, 30.0), ("S1-05", (BLUE, WHITE), 8.0, -35.0),
     ("K0+350", (YELLOW, BLACK), 10.0, 0.0)],
)
def test_rapidocr_reads_rectified_plates(rapidocr: RapidOcrRecognizer, text: str,
                                         colours: tuple, distance_m: float,
                                         yaw_deg: float) -> None:
    width = 1.14 if text.startswith("K") else 0.9
    corners = plate_corners(distance_m, yaw_deg, width)
    frame = frame_with([(text, *colours, width, corners)], seed=11)
    (read,) = rapidocr.recognize([rectify_plate(frame, corners, K)])
    assert read.text.replace(" ", "").upper() == text
    assert 0.5 < read.confidence <= 1.0


def test_rapidocr_gives_an_empty_read_for_what_is_no_crop(rapidocr: RapidOcrRecognizer
                                                          ) -> None:
    reads = rapidocr.recognize([np.zeros((48, 0, 3), np.uint8),
                                np.zeros((48, 100), np.uint8)])
    assert [(r.text, r.confidence) for r in reads] == [("", 0.0), ("", 0.0)]


def test_full_frame_reference_finds_and_reads_the_plate(rapidocr: RapidOcrRecognizer
                                                        ) -> None:
    corners = plate_corners(4.0, 20.0, 1.14)
    frame = frame_with([("K1+050", YELLOW, BLACK, 1.14, corners)], seed=12)
    reads = RapidOcrFullFrame(engine=rapidocr.engine).read(frame)
    texts = [r.read.text.replace(" ", "") for r in reads]
    assert "K1+050" in texts
    box = reads[texts.index("K1+050")].box_px
    centre = box.mean(axis=0)
    assert corners[:, 0].min() < centre[0] < corners[:, 0].max()
    assert corners[:, 1].min() < centre[1] < corners[:, 1].max()


# --- the reader -----------------------------------------------------------------------


# The reader uses only the map's dictionary: its texts, the landmark ids of each, the
# plates' sizes. S1-05 repeats along the route; S1-06 is a valid text on no plate.
DICTIONARY_MAP = straight_roadway_map(
    (wall_plate(1, "K0+050", 50.0, "right", 1.14), wall_plate(2, "S1-05", 60.0, "right", 0.9),
     wall_plate(3, "S1-05", 260.0, "right", 0.9), wall_plate(4, "K0+100", 100.0, "right", 1.14)),
    extra_labels=("S1-06",))


def _reader(**reads: TextRead) -> tuple[SignReader, ScriptedRecognizer]:
    recognizer = ScriptedRecognizer(**reads)
    return (SignReader(SignDictionary.from_map(DICTIONARY_MAP), CAMERA, None, recognizer),
            recognizer)


TWO_PLATES = [
    ("K0+050", YELLOW, BLACK, 1.14, plate_corners(6.0, -35.0, 1.14, lateral_m=-1.3)),
    ("S1-05", BLUE, WHITE, 0.9, plate_corners(7.0, 30.0, 0.9, lateral_m=1.2)),
]


def test_reader_reads_two_plates_and_carries_all_candidate_ids() -> None:
    frame = frame_with(TWO_PLATES, seed=5)
    reader, _ = _reader(yellow=TextRead("K0+O50", 0.9), blue=TextRead("S1-05", 0.95))
    reading = reader.read(frame, t_s=12.5)
    assert reading.status == "ok" and reading.t_s == 12.5
    by_text = {o.text: o for o in reading.observations}
    assert set(by_text) == {"K0+050", "S1-05"}
    assert by_text["K0+050"].text_raw == "K0+O50" and by_text["K0+050"].landmark_ids == (1,)
    assert by_text["S1-05"].landmark_ids == (2, 3)  # the code repeats along the route
    assert all(o.usable and o.t_s == 12.5 for o in reading.observations)
    assert len(reading.usable) == 2


def test_text_in_no_dictionary_gives_no_usable_observation() -> None:
    frame = frame_with(TWO_PLATES[:1], seed=5)
    reader, _ = _reader(yellow=TextRead("EXIT 9", 0.99))
    (obs,) = reader.read(frame).observations
    assert obs.text == "" and obs.landmark_ids == () and not obs.usable
    assert "away" in obs.rejection


def test_low_confidence_reads_are_not_trusted() -> None:
    frame = frame_with(TWO_PLATES[:1], seed=5)
    reader, _ = _reader(yellow=TextRead("K0+050", 0.2))
    (obs,) = reader.read(frame).observations
    assert not obs.usable and "low confidence" in obs.rejection


def test_a_truncated_plate_is_reported_but_never_read() -> None:
    cut = plate_corners(4.0, 15.0, 1.14, lateral_m=-2.0)
    frame = frame_with([("K0+100", YELLOW, BLACK, 1.14, cut)], seed=7)
    reader, recognizer = _reader(yellow=TextRead("K0+100", 0.99))
    reading = reader.read(frame)
    assert recognizer.crops == 0
    assert reading.observations and all(o.truncated and not o.usable
                                         for o in reading.observations)


def test_a_quad_of_the_wrong_shape_gives_no_fix() -> None:
    # The S1-05 plates are 0.9 m wide in the map; this one is drawn 1.4 m wide (as a
    # partly hidden plate or a wrong corner would look): read, matched, not usable.
    corners = plate_corners(6.0, 20.0, 1.4)
    frame = frame_with([("S1-05", BLUE, WHITE, 1.4, corners)], seed=6)
    reader, _ = _reader(blue=TextRead("S1-05", 0.99))
    (obs,) = reader.read(frame).observations
    assert obs.landmark_ids == (2, 3) and not obs.usable
    assert obs.rejection.startswith("shape")


@pytest.mark.parametrize(
    ("image", "status"),
    [(np.zeros((480, 640, 3), np.uint8), "unusable"),
     (np.full((480, 640, 3), 255, np.uint8), "unusable"),
     (np.random.default_rng(0).integers(0, 256, (480, 640, 3), dtype=np.uint8), "unusable"),
     (np.zeros((480, 640, 3), np.float64), "bad_input"),
     (np.zeros((240, 320, 3), np.uint8), "bad_input")],
    ids=["black", "saturated", "noise", "float", "wrong-size"],
)
def test_bad_frames_read_as_a_status_without_calling_the_recognizer(image: np.ndarray,
                                                                    status: str) -> None:
    reader, recognizer = _reader(yellow=TextRead("K0+050", 0.99))
    reading = reader.read(image)
    assert reading.status == status and reading.detail
    assert reading.observations == () and recognizer.crops == 0


def test_reader_with_rapidocr_end_to_end(rapidocr: RapidOcrRecognizer) -> None:
    frame = frame_with(TWO_PLATES, seed=5)
    reader = SignReader(SignDictionary.from_map(DICTIONARY_MAP), CAMERA, None, rapidocr)
    reading = reader.read(frame)
    assert {o.text for o in reading.usable} == {"K0+050", "S1-05"}

