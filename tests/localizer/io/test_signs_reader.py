"""The sign-image set reader: typed frames, lazy images, crops, and one DatasetError naming
the file and line for each kind of bad input.

The sets here are written by hand (the localizer reads the format from any source), so
these tests need nothing from the simulator.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest

from localizer.errors import DatasetError
from localizer.io.images import read_rgb
from localizer.io.signs import read_crop_samples, read_sign_set

K = [[500.0, 0.0, 31.5], [0.0, 500.0, 23.5], [0.0, 0.0, 1.0]]
T_WORLD_CAM = [[0.0, 0.0, 1.0, 40.0], [-1.0, 0.0, 0.0, 0.0], [0.0, -1.0, 0.0, 1.5],
               [0.0, 0.0, 0.0, 1.0]]


def _plate(**changes: Any) -> dict[str, Any]:
    plate = {
        "sign_id": 1, "text": "K0+050", "kind": "mileage", "label_index": 0,
        "readable": True, "crop": "crops/test/000000_0.png",
        "corners_px": [[10.0, 10.0], [40.0, 10.0], [40.0, 20.0], [10.0, 20.0]],
        "corners_world_m": [[50.5, 2.45, 1.95], [49.5, 2.45, 1.95], [49.5, 2.45, 1.65],
                            [50.5, 2.45, 1.65]],
        "range_m": 10.2, "bearing_deg": -3.0, "height_px": 10.0, "truncated": False,
        "occluded": False, "unoccluded_fraction": 1.0, "contrast_dn": 80.5,
        "dirt": {"strength": 0.3, "seed": 4},
    }
    plate.update(changes)
    return plate


def _frame(frame_id: str, plates: list[dict[str, Any]], **changes: Any) -> dict[str, Any]:
    frame = {
        "id": frame_id, "split": "test", "route": "r1", "image": f"images/test/{frame_id}.png",
        "kind": "target", "width_px": 64, "height_px": 48, "K": K, "T_world_cam": T_WORLD_CAM,
        "plates": plates, "augment": {"motion_blur_px": 2.5, "exposure_gain": 0.9},
        "lighting": {"headlamp_power": [1.1, 0.7]},
    }
    frame.update(changes)
    return frame


def _write_map(root: Path) -> None:
    lm = {"id": 1, "label": "K0+050", "kind": "mileage", "position_m": [50.0, 2.45, 1.8],
          "normal": [0.0, -1.0, 0.0], "mounting_height_m": 1.8, "width_m": 1.0,
          "height_m": 0.3}
    line = lambda y: {"type": "LineString", "coordinates": [[0.0, y], [100.0, y]]}  # noqa: E731
    boundary = {"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {"role": "left_wall"}, "geometry": line(2.5)},
        {"type": "Feature", "properties": {"role": "right_wall"}, "geometry": line(-2.5)}]}
    root.mkdir(parents=True)
    (root / "landmarks.json").write_text(json.dumps(
        {"format": "minesim.prior_map.landmarks", "format_version": 1, "landmarks": [lm]}))
    (root / "boundary.geojson").write_text(json.dumps(boundary))
    (root / "dictionary.txt").write_text("K0+050\nS1-05\n")


def _write_set(root: Path, frames: list[dict[str, Any]] | None = None,
               lines: list[str] | None = None) -> Path:
    """A set of two frames (the second with a plate behind the camera), one crop."""
    if frames is None:
        frames = [_frame("000000", [_plate()]),
                  _frame("000001", [_plate(sign_id=2, text="S1-05", corners_px=None,
                                           crop="crops/test/000001_0.png", dirt=None)],
                         kind="pair")]
    (root / "images" / "test").mkdir(parents=True)
    (root / "crops" / "test").mkdir(parents=True)
    bgr = np.zeros((48, 64, 3), np.uint8)
    bgr[..., 0] = 200  # blue in OpenCV's order
    for f in frames:
        cv2.imwrite(str(root / "images" / "test" / f"{f['id']}.png"), bgr)
    cv2.imwrite(str(root / "crops" / "test" / "000000_0.png"), bgr[:24])
    cv2.imwrite(str(root / "crops" / "test" / "000001_0.png"), bgr[:20])
    text = "\n".join(lines if lines is not None else [json.dumps(f) for f in frames]) + "\n"
    (root / "frames_test.jsonl").write_text(text)
    (root / "rec_test.txt").write_text(
        "crops/test/000000_0.png\tK0+050\n\ncrops/test/000001_0.png\tS1-05\n")
    _write_map(root / "maps" / "r1")
    return root


def test_frames_come_typed_with_their_route_dictionary_and_rgb_pixels(tmp_path: Path) -> None:
    sign_set = read_sign_set(_write_set(tmp_path))
    frames = list(sign_set.frames())
    assert [f.frame_id for f in frames] == ["000000", "000001"]
    first = frames[0]
    assert first.image.shape == (48, 64, 3) and first.image.dtype == np.uint8
    assert first.image[0, 0].tolist() == [0, 0, 200]  # RGB: the blue written
    assert first.camera.width_px == 64 and first.camera.K[0, 0] == 500.0
    np.testing.assert_array_equal(first.camera.T_body_cam, np.eye(4))
    assert first.T_world_cam[0, 3] == 40.0 and first.kind == "target"
    (plate,) = first.plates
    assert plate.sign_id == 1 and plate.text == "K0+050" and plate.labelled
    assert plate.corners_px.shape == (4, 2) and plate.corners_world_m.shape == (4, 3)
    assert plate.dirt_strength == 0.3 and plate.contrast_dn == 80.5
    assert not plate.corners_px.flags.writeable
    assert first.conditions.motion_blur_px == 2.5 and first.conditions.dust_density_1_m == 0.0
    assert first.conditions.headlamp_power == (1.1, 0.7)
    assert first.dictionary.correct("K0+O50").text == "K0+050"
    assert first.prior_map is frames[1].prior_map and first.dictionary is frames[1].dictionary


def test_a_plate_behind_the_camera_is_left_out_but_its_crop_keeps_its_route(
        tmp_path: Path) -> None:
    sign_set = read_sign_set(_write_set(tmp_path))
    assert sign_set.labels[1].plates == ()
    assert sign_set.crop_routes == {"crops/test/000000_0.png": "r1",
                                    "crops/test/000001_0.png": "r1"}


def test_a_limit_keeps_the_first_frames_and_their_crops(tmp_path: Path) -> None:
    sign_set = read_sign_set(_write_set(tmp_path), limit=1)
    assert len(sign_set.labels) == 1 and list(sign_set.crop_routes) == [
        "crops/test/000000_0.png"]


def test_crops_are_read_in_file_order_skipping_blank_lines(tmp_path: Path) -> None:
    crops = read_crop_samples(_write_set(tmp_path), "test")
    assert [(c.path, c.text, c.image.shape) for c in crops] == [
        ("crops/test/000000_0.png", "K0+050", (24, 64, 3)),
        ("crops/test/000001_0.png", "S1-05", (20, 64, 3))]


@pytest.mark.parametrize(
    ("line", "message"),
    [
        ("{not json", r"frames_test\.jsonl:2: not valid JSON"),
        ("[1, 2]", r"frames_test\.jsonl:2: not a JSON object"),
        (json.dumps({k: v for k, v in _frame("000001", []).items() if k != "K"}),
         r"frames_test\.jsonl:2: missing field 'K'"),
        (json.dumps(_frame("000001", [], T_world_cam=[[1.0, 0.0], [0.0, 1.0]])),
         r"frames_test\.jsonl:2: field 'T_world_cam': not a finite 4x4 array"),
        (json.dumps(_frame("000001", [{k: v for k, v in _plate().items() if k != "text"}])),
         r"frames_test\.jsonl:2: plate 0: missing field 'text'"),
        (json.dumps(_frame("000001", [_plate(range_m="far")])),
         r"frames_test\.jsonl:2: plate 0: field 'range_m': not a number"),
        (json.dumps(_frame("000001", [_plate(truncated="no")])),
         r"frames_test\.jsonl:2: plate 0: field 'truncated': not true/false"),
        (json.dumps(_frame("000001", [], width_px=64.5)),
         r"frames_test\.jsonl:2: image size"),
    ],
    ids=["bad-json", "not-an-object", "missing-K", "bad-pose-shape", "plate-missing-text",
         "plate-bad-number", "plate-bad-flag", "bad-image-size"],
)
def test_a_malformed_frames_file_names_the_file_line_and_problem(
        tmp_path: Path, line: str, message: str) -> None:
    root = _write_set(tmp_path, lines=[json.dumps(_frame("000000", [_plate()])), line])
    with pytest.raises(DatasetError, match=message):
        read_sign_set(root)


def test_a_missing_frames_file_names_it(tmp_path: Path) -> None:
    with pytest.raises(DatasetError, match=r"frames_train\.jsonl: not found"):
        read_sign_set(_write_set(tmp_path), "train")


def test_a_missing_image_is_named_when_its_frame_is_reached(tmp_path: Path) -> None:
    root = _write_set(tmp_path)
    (root / "images" / "test" / "000001.png").unlink()
    frames = read_sign_set(root).frames()
    assert next(frames).frame_id == "000000"
    with pytest.raises(DatasetError, match=r"000001\.png: cannot read the image"):
        next(frames)


def test_a_route_without_a_usable_map_is_named(tmp_path: Path) -> None:
    root = _write_set(tmp_path)
    (root / "maps" / "r1" / "dictionary.txt").unlink()
    with pytest.raises(DatasetError, match=r"maps/r1: no usable prior map for route 'r1'"):
        read_sign_set(root)


@pytest.mark.parametrize(("line", "message"), [
    ("crops/test/000000_0.png K0+050", r"rec_test\.txt:1: expected '<crop path>\\t<text>'"),
    ("crops/test/missing.png\tK0+050", r"rec_test\.txt:1: .*missing\.png: cannot read"),
])
def test_a_malformed_crops_file_names_the_file_and_line(
        tmp_path: Path, line: str, message: str) -> None:
    root = _write_set(tmp_path)
    (root / "rec_test.txt").write_text(line + "\n")
    with pytest.raises(DatasetError, match=message):
        read_crop_samples(root, "test")


def test_an_undecodable_image_raises_dataset_error(tmp_path: Path) -> None:
    path = tmp_path / "x.png"
    path.write_bytes(b"not a png")
    with pytest.raises(DatasetError, match=r"x\.png"):
        read_rgb(path)
