"""Plate detection: sub-pixel corners, non-plates rejected, truncation, bad input.

Frames are drawn here, not rendered (the localizer's tests never import minesim): a grey
wall with mortar lines, rock-bolt plates and a lamp; plates with a border line and text,
warped into place through a camera K and pose at 4x supersampling with an exact,
anti-aliased outline, so the true corners are known to a small fraction of a pixel
(:mod:`localizer.testing.scenes`).
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from shapely.geometry import MultiPoint, Polygon

from localizer.perception.detect import (
    DetectionTrace,
    DetectorParams,
    PlateDetector,
    check_frame,
    order_corners,
    quad_iou,
    refine_quad,
)
from localizer.testing.scenes import (
    BLACK,
    BLUE,
    GREEN,
    PLATE_HEIGHT_M,
    WHITE,
    YELLOW,
    K,
    frame_with,
    paste,
    plate_corners,
    plate_texture,
    wall,
)


def whole(result) -> list:
    return [d for d in result.detections if not d.truncated]


DETECTOR = PlateDetector()


def _best_match(colours: tuple, distance_m: float, yaw_deg: float) -> tuple[float, np.ndarray]:
    """(IoU, per-corner error [px]) of the detection best matching one drawn plate."""
    truth = plate_corners(distance_m, yaw_deg, 1.14, lateral_m=0.2)
    frame = frame_with([("K1+050", *colours, 1.14, truth)], seed=int(distance_m))
    result = DETECTOR.detect(frame)
    found = whole(result)
    assert found, f"no plate found ({result.status}: {result.detail})"
    best = max(found, key=lambda d: quad_iou(d.corners_px, truth))
    return quad_iou(best.corners_px, truth), np.linalg.norm(best.corners_px - truth, axis=1)


POSES = [(d, yaw) for d in (4.0, 8.0, 12.0) for yaw in (0.0, 30.0, -25.0)]


@pytest.mark.parametrize("colours", [(BLUE, WHITE), (GREEN, WHITE)], ids=["blue", "green"])
def test_plates_with_a_light_border_get_sub_pixel_corners(colours: tuple) -> None:
    # PnP's accuracy rests on these corners: sub-pixel on average, within 2 px always.
    errors = []
    for distance_m, yaw_deg in POSES:
        iou, error = _best_match(colours, distance_m, yaw_deg)
        # At 12 m (a 14 px plate, a 0.6 px rim outside the border line) a vertical edge
        # can still land on the line's inner side (the detect module's known limit (b)).
        limit = 2.0 if distance_m < 12.0 else 3.0
        assert iou > 0.9 and error.max() < limit, (distance_m, yaw_deg, error)
        errors.append(error.mean())
    assert np.median(errors) < 0.4, errors


def test_yellow_plates_get_sub_pixel_corners_up_close_and_are_found_far() -> None:
    for yaw_deg in (0.0, 30.0, -25.0):
        iou, error = _best_match((YELLOW, BLACK), 4.0, yaw_deg)
        assert error.mean() < 0.75 and error.max() < 1.5, (yaw_deg, error)
    for yaw_deg in (0.0, 30.0, -25.0):
        iou, error = _best_match((YELLOW, BLACK), 12.0, yaw_deg)
        assert iou > 0.8 and error.max() < 2.0, (yaw_deg, error)


def test_white_plates_are_found() -> None:
    # Their thin white rim outside the black border line may be lost: corners can lie
    # up to the rim's width inside the plate (see the detect module's known limits).
    for distance_m, yaw_deg in ((8.0, 0.0), (8.0, 30.0), (12.0, -25.0)):
        iou, error = _best_match((WHITE, BLACK), distance_m, yaw_deg)
        assert iou > 0.75 and error.max() < 3.0, (distance_m, yaw_deg, error)


def test_corners_come_in_reading_order_under_roll() -> None:
    for roll in (-15.0, 0.0, 15.0):
        truth = plate_corners(6.0, 20.0, 0.9, roll_deg=roll)
        frame = frame_with([("S1-05", BLUE, WHITE, 0.9, truth)], seed=3)
        (found,) = whole(DETECTOR.detect(frame))
        # Each corner is nearest its own true corner: TL, TR, BR, BL as read.
        distances = np.linalg.norm(found.corners_px[:, None] - truth[None], axis=2)
        assert list(np.argmin(distances, axis=1)) == [0, 1, 2, 3]


def test_two_plates_in_view_are_both_found() -> None:
    left = plate_corners(6.0, -35.0, 1.14, lateral_m=-1.3)
    right = plate_corners(7.0, 30.0, 0.9, lateral_m=1.2)
    frame = frame_with([("K0+050", YELLOW, BLACK, 1.14, left),
                        ("S1-05", BLUE, WHITE, 0.9, right)], seed=5)
    found = whole(DETECTOR.detect(frame))
    assert len(found) == 2
    for truth in (left, right):
        assert max(quad_iou(d.corners_px, truth) for d in found) > 0.9


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_walls_bolts_and_lamps_are_not_plates(seed: int) -> None:
    rng = np.random.default_rng(100 + seed)
    frame = wall(rng, level=float(rng.uniform(60, 130)))
    # A lamp fixture (warm white, emissive) and a headlamp hot spot on the wall.
    cv2.rectangle(frame, (400, 40), (470, 58), (255, 245, 215), -1)
    cv2.ellipse(frame, (200, 300), (60, 35), 10, 0, 360, (200, 196, 188), -1)
    frame = cv2.GaussianBlur(frame, (0, 0), 0.7)
    result = DETECTOR.detect(frame)
    assert result.detections == ()
    assert result.status == "no_plate"


def dusty(frame: np.ndarray, transmission: float, seed: int = 0) -> np.ndarray:
    """``frame`` seen through dust: blended towards a dark airlight (contrast falls to
    ``transmission``), with sensor noise."""
    air = np.array([30.0, 30.0, 28.0], np.float32)
    hazy = frame.astype(np.float32) * transmission + air * (1.0 - transmission)
    hazy += np.random.default_rng(seed).normal(0.0, 1.5, hazy.shape).astype(np.float32)
    return np.clip(hazy, 0, 255).astype(np.uint8)


@pytest.mark.parametrize("colours", [(BLUE, WHITE), (GREEN, WHITE)], ids=["blue", "green"])
def test_dark_dusty_plates_are_found_with_sub_pixel_corners(colours: tuple) -> None:
    # Dust leaves a fifth of the contrast: plate and wall differ by ~15-25 levels at the
    # plate's edge, as in the dark, dusty frames of the generated set.
    truth = plate_corners(7.0, 35.0, 1.14, lateral_m=0.3)
    frame = dusty(frame_with([("K1+050", *colours, 1.14, truth)], seed=11, level=70.0), 0.2)
    found = whole(DETECTOR.detect(frame))
    assert found, "no plate found"
    best = max(found, key=lambda d: quad_iou(d.corners_px, truth))
    assert np.linalg.norm(best.corners_px - truth, axis=1).max() < 1.0


def test_blank_coloured_boxes_are_not_plates() -> None:
    # A cabinet or door of a plate's colour and shape, but with no text on it.
    frame = wall(np.random.default_rng(21), 90.0)
    for colour, corners in ((BLUE, plate_corners(6.0, 20.0, 1.0, lateral_m=-0.8)),
                            (GREEN, plate_corners(8.0, -30.0, 0.9, lateral_m=0.9))):
        blank = np.full((120, 400, 3), colour, np.uint8)
        paste(frame, blank, corners)
    result = DETECTOR.detect(frame)
    assert whole(result) == []


def test_trace_says_which_stage_dropped_a_region() -> None:
    truth = plate_corners(6.0, 20.0, 1.14, lateral_m=0.8)
    box = plate_corners(7.0, -25.0, 0.9, lateral_m=-1.0)
    frame = frame_with([("K0+050", YELLOW, BLACK, 1.14, truth)], seed=4)
    paste(frame, np.full((120, 360, 3), BLUE, np.uint8), box)
    trace = DetectionTrace()
    traced = DETECTOR.detect(frame, trace=trace)
    plain = DETECTOR.detect(frame)
    # Tracing changes nothing ...
    assert [d.corners_px.tolist() for d in traced.detections] == [
        d.corners_px.tolist() for d in plain.detections]
    # ... and tells what became of each region.
    stages = {stage for stage, quad, _ in trace.events if quad_iou(quad, truth) > 0.8}
    assert "detected" in stages
    stages = {stage for stage, quad, _ in trace.events if quad_iou(quad, box) > 0.8}
    assert "no_text" in stages and "detected" not in stages
    assert set(trace.masks) == {"coloured", "white"}


def test_plate_cut_by_the_image_border_is_flagged_truncated() -> None:
    truth = plate_corners(4.0, 15.0, 1.14, lateral_m=-2.0)  # its left end is off-frame
    assert truth[:, 0].min() < 0 < truth[:, 0].max()
    frame = frame_with([("K0+100", YELLOW, BLACK, 1.14, truth)], seed=7)
    result = DETECTOR.detect(frame)
    # Never a whole-plate detection (it would give a fix from wrong corners) ...
    assert all(quad_iou(d.corners_px, truth) < 0.1 for d in whole(result))
    # ... but the plate is reported, as truncated.
    assert any(d.truncated for d in result.detections)


def plate_with_edge_faces(frame: np.ndarray, texture: np.ndarray, distance_m: float,
                          yaw_deg: float, width_m: float, thickness_m: float = 0.02,
                          shade: float = 0.75, lateral_m: float = 0.0) -> np.ndarray:
    """(4, 2) front-face corners of a plate ``thickness_m`` thick drawn into ``frame``: its
    four edge faces first (the plate's colour, shaded), then the front face over them, so
    that the edge face turned towards the camera shows beside it, as in a render."""
    rot = Rotation.from_euler("zyx", [0.0, yaw_deg, 4.0], degrees=True).as_matrix()
    half = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], float) * [
        width_m / 2, PLATE_HEIGHT_M / 2, 0.0]
    front = half @ rot.T + [lateral_m, -0.05, distance_m]
    back = front + thickness_m * rot[:, 2]  # away from the camera, towards the wall

    def image(points: np.ndarray) -> np.ndarray:
        uv = points @ K.T
        return uv[:, :2] / uv[:, 2:]

    colour = np.clip(texture[texture.shape[0] // 2, 2].astype(float) * shade, 0, 255)
    side = np.full((8, 8, 3), colour, np.uint8)
    for k in range(4):
        a, b = k, (k + 1) % 4
        face = image(np.stack([front[a], front[b], back[b], back[a]]))
        paste(frame, side, order_corners(face))
    corners = image(front)
    paste(frame, texture, corners)
    return corners


@pytest.mark.parametrize("yaw_deg", [45.0, -50.0])
def test_an_edge_face_beside_the_plate_does_not_move_its_corners(yaw_deg: float) -> None:
    # Plates turned 45° and more towards the vehicle show an edge face (their 2 cm
    # thickness, in their own colour) beside the front face: the corners are the front
    # face's, placed from the printed border line, not the silhouette's.
    frame = wall(np.random.default_rng(31), 90.0)
    texture = plate_texture("K1+050", YELLOW, BLACK, 1.14)
    truth = plate_with_edge_faces(frame, texture, 4.0, yaw_deg, 1.14, lateral_m=0.3)
    frame = cv2.GaussianBlur(frame, (0, 0), 0.6)
    errors = {}
    for use_border in (False, True):
        detector = PlateDetector(DetectorParams(use_border=use_border))
        found = whole(detector.detect(frame))
        assert found
        best = max(found, key=lambda d: quad_iou(d.corners_px, truth))
        errors[use_border] = np.linalg.norm(best.corners_px - truth, axis=1)
    # the silhouette's near edge is the edge face's far side (>= 1 px out here) ...
    assert errors[False].max() > 1.0, errors
    # ... the border line puts it back on the front face
    assert errors[True].max() < 0.5, errors


def test_refinement_recovers_corners_from_a_rough_quad() -> None:
    truth = plate_corners(7.0, 25.0, 0.9)
    frame = frame_with([("S1-05", BLUE, WHITE, 0.9, truth)], seed=9)
    rough = truth + np.random.default_rng(4).uniform(-1.5, 1.5, truth.shape)
    fit = refine_quad(frame, rough, np.array(BLUE, float))
    assert fit is not None
    assert np.linalg.norm(fit.corners_px - truth, axis=1).max() < 0.6
    assert fit.support > 0.8


@pytest.mark.parametrize(
    ("image", "status", "words"),
    [
        (np.zeros((480, 640, 3), np.uint8), "unusable", "black"),
        (np.full((480, 640, 3), 255, np.uint8), "unusable", "saturated"),
        (np.random.default_rng(0).integers(0, 256, (480, 640, 3), dtype=np.uint8),
         "unusable", "noise"),
        (np.zeros((480, 640, 3), np.float32), "bad_input", "uint8"),
        (np.zeros((480, 640), np.uint8), "bad_input", "shape"),
        (np.zeros((480, 640, 4), np.uint8), "bad_input", "shape"),
        (np.zeros((8, 8, 3), np.uint8), "bad_input", "small"),
        ([[0, 0, 0]], "bad_input", "numpy"),
    ],
    ids=["black", "saturated", "noise", "float", "grey", "rgba", "tiny", "list"],
)
def test_bad_frames_give_a_status_and_no_detection(image: object, status: str,
                                                   words: str) -> None:
    result = DETECTOR.detect(image)  # type: ignore[arg-type]
    assert result.status == status
    assert result.detections == ()
    assert words in result.detail


def test_a_frame_of_another_size_than_the_camera_is_bad_input() -> None:
    frame = frame_with([("K0+050", YELLOW, BLACK, 1.14, plate_corners(5.0, 0.0, 1.14))])
    result = DETECTOR.detect(frame[:, :600], expected_size=(640, 480))
    assert result.status == "bad_input" and "600x480" in result.detail
    assert check_frame(frame, (640, 480)) == ""


def test_order_corners_is_independent_of_input_order() -> None:
    quad = plate_corners(5.0, 30.0, 1.14, roll_deg=10.0)
    rng = np.random.default_rng(1)
    for _ in range(5):
        assert np.allclose(order_corners(quad[rng.permutation(4)]), quad)


def test_quad_iou() -> None:
    square = np.array([[0, 0], [2, 0], [2, 2], [0, 2]], float)
    assert quad_iou(square, square) == pytest.approx(1.0)
    shift = np.array([1.0, 0.0])
    assert quad_iou(square, square + shift) == pytest.approx(2.0 / 6.0)
    assert quad_iou(square, square + 5 * shift) == 0.0


@pytest.mark.parametrize(
    "field",
    [{"min_saturation": 0.0}, {"min_edge_support": 1.5}, {"white_min_ink": 0.7},
     {"min_elongation": 0.5}, {"white_window_px": 30}, {"profile_step_px": 2.0},
     {"max_detections": 0}, {"min_edge_contrast": -1.0}, {"border_inset": 0.0},
     {"border_width": 0.6}],
)
def test_detector_params_reject_nonsense(field: dict) -> None:
    with pytest.raises(ValueError):
        DetectorParams(**field)


def test_each_detection_states_its_corner_sigma() -> None:
    # PnP weighs a fix by it: corners on the printed border line are the precise ones.
    truth = plate_corners(5.0, 20.0, 1.14, lateral_m=0.3)
    frame = frame_with([("K1+050", YELLOW, BLACK, 1.14, truth)], seed=12)
    p = DetectorParams()
    for use_border, sigma in ((True, p.border_corner_sigma_px),
                              (False, p.silhouette_corner_sigma_px)):
        found = whole(PlateDetector(DetectorParams(use_border=use_border)).detect(frame))
        best = max(found, key=lambda d: quad_iou(d.corners_px, truth))
        assert best.precise and best.corner_sigma_px == sigma, use_border


def test_a_plate_whose_edges_are_not_found_is_reported_with_rough_corners() -> None:
    # Edge thresholds no fit can meet: the plate is still found, flagged not precise.
    unrefinable = PlateDetector(DetectorParams(max_edge_rms_px=1e-3))
    for colours, seed in (((YELLOW, BLACK), 13), ((WHITE, BLACK), 14)):
        truth = plate_corners(6.0, 20.0, 1.14, lateral_m=0.3)
        frame = frame_with([("K1+050", *colours, 1.14, truth)], seed=seed)
        (found,) = whole(unrefinable.detect(frame))
        assert not found.precise and math.isnan(found.corner_sigma_px)
        assert quad_iou(found.corners_px, truth) > 0.5
    # A white box with a dark bar passes the ink check but holds no characters: a white
    # region is kept rough only when it looks like text.
    frame = wall(np.random.default_rng(15), 90.0)
    box = np.full((120, 400, 3), WHITE, np.uint8)
    box[50:70, 40:360] = BLACK
    paste(frame, box, plate_corners(6.0, 20.0, 1.14, lateral_m=0.3))
    assert whole(unrefinable.detect(frame)) == []


@pytest.mark.parametrize("pipe_at", [0.45, 1.0], ids=["across", "at_its_end"])
def test_a_pipe_of_the_plates_colour_does_not_hide_the_plate(pipe_at: float) -> None:
    # A yellow pipe down the wall, in front of a yellow plate (across it) or along its
    # end: one mask region shaped like a cross or an L, which no plate is. The plate
    # must still be found, with its own corners, not the pipe's.
    truth = plate_corners(5.0, 15.0, 1.14, lateral_m=0.2)
    frame = frame_with([("K1+150", YELLOW, BLACK, 1.14, truth)], seed=16)
    x = round(float(truth[0, 0] + pipe_at * (truth[1, 0] - truth[0, 0])))
    cv2.rectangle(frame, (x - 7, 0), (x + 7, 479), (205, 165, 30), -1)
    found = whole(DETECTOR.detect(frame))
    assert found, "the plate merged with the pipe was lost"
    best = max(found, key=lambda d: quad_iou(d.corners_px, truth))
    assert quad_iou(best.corners_px, truth) > 0.8


def test_quad_iou_is_exact_for_nearly_alike_quads() -> None:
    # A small plate's silhouette corners and its border-line corners: their edges are
    # nearly collinear, the case where cv2.intersectConvexConvex misplaces the overlap.
    # The IoU must be the exact one of the two polygons (shapely's), as on random quads:
    # the detector compares these two quads to accept the border line's corners.
    silhouette = np.array([[60.80373723, 175.00994917], [108.52073194, 176.83041663],
                           [107.81484512, 189.93618931], [61.62578422, 189.34586283]])
    border = np.array([[60.85193933067079, 175.8505594536615],
                       [108.59249308003373, 175.4980710444293],
                       [107.789426105927, 190.40812873534628],
                       [61.65538305998333, 189.86204550519852]])
    a, b = Polygon(silhouette), Polygon(border)
    assert quad_iou(silhouette, border) == pytest.approx(a.intersection(b).area
                                                         / a.union(b).area, abs=1e-9)
    rng = np.random.default_rng(3)
    for _ in range(200):
        p, q = rng.normal(0.0, 10.0, (2, 4, 2))
        hp, hq = MultiPoint(p).convex_hull, MultiPoint(q).convex_hull
        union = hp.union(hq).area
        assert quad_iou(p, q) == pytest.approx(hp.intersection(hq).area / union, abs=1e-9)
