"""Sign layout, plate mounting and textures.

The wall oracle is independent of the placement code: the wall at height z is the
centerline offset by CrossSection.half_width_at(z) (the surface the world builder sweeps),
built as a shapely polyline; every plate corner and back-face edge point must lie inside
the roadway and clear that wall by the configured gap, but by no more than a few cm.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from shapely.geometry import LineString, Point, Polygon

from minesim.errors import ScenarioError
from minesim.roadway import Centerline, CrossSection, Route
from minesim.scenario import CameraConfig, Scenario, VehicleConfig, scenario_from_dict
from minesim.sensors.camera import camera_from_config
from minesim.signs import Sign, plate_back_corners_world, plate_corners_world
from minesim.signs.layout import mileage_text, place_signs
from minesim.signs.texture import SIGN_STYLES, plate_width_for_text, render_sign_texture

ARCH = CrossSection("arch", 5.0, 3.5, 1.5)
# The focal length [px] of the vehicle camera the scenario defaults configure.
FOCAL_PX = float(camera_from_config(CameraConfig(), VehicleConfig()).K[1, 1])
FEW_CM = 0.05


def _route(length_m: float, bends: list[tuple[float, float, float]]) -> Route:
    """A route from a heading profile: ``bends`` = (s_start, length, curvature) arcs."""
    s = np.arange(0.0, length_m + 1e-9, 0.25)
    curvature = np.zeros_like(s)
    for start, span, kappa in bends:
        curvature[(s >= start) & (s < start + span)] = kappa
    heading = np.concatenate([[0.0], np.cumsum(0.5 * (curvature[1:] + curvature[:-1]) * 0.25)])
    return Route(Centerline.from_heading_profile(s, heading, (10.0, -20.0)))


ROUTES = {
    "straight": _route(400.0, []),
    # A right-angle left turn of radius 12 m (s = 90 .. 108.8 m) with K0+100 on its inner
    # wall, then a 120 deg left arc of radius 40 m (s = 120 .. 203.8 m) with plates on both
    # walls (K0+150, K0+200, S1-0x at 125 m, the refuge on the outer wall at 150 m).
    "arc": _route(400.0, [(90.0, 12.0 * math.pi / 2, 1 / 12.0),
                          (120.0, 40.0 * 2 * math.pi / 3, 1 / 40.0)]),
    # An S-curve: 60 deg left then 60 deg right, radius 20 m (s = 135 .. 176.9 m).
    "s_curve": _route(400.0, [(135.0, 20.0 * math.pi / 3, 1 / 20.0),
                              (135.0 + 20.0 * math.pi / 3, 20.0 * math.pi / 3, -1 / 20.0)]),
    # Near the vehicle's tightest: a right U-turn of R = 5.2 m over s = 140 .. 156.3 m, the
    # inner (right) wall only 2.7 m from the centre of the turn.
    "tight": _route(300.0, [(140.0, 5.2 * math.pi, -1 / 5.2)]),
}


def _scenario(**signs: object) -> Scenario:
    return scenario_from_dict(
        {"name": "signs_test", "route": {"segments": [{"type": "straight", "length_m": 100}]},
         "signs": signs}
    )


def _wall_oracle(route: Route, cross: CrossSection, side: str, z: float):
    """(wall polyline, roadway polygon) at height z, from offset centerline samples."""
    cl = route.centerline
    half = cross.half_width_at(z)
    left = cl.offset_points(cl.s_m, half)
    right = cl.offset_points(cl.s_m, -half)
    wall = LineString(left if side == "left" else right)
    return wall, Polygon(np.vstack([right, left[::-1]]))


def _back_face_points(sign: Sign, n_along: int = 21) -> np.ndarray:
    """Back-face corners and points along its top and bottom edges, (k, 3)."""
    tl, tr, br, bl = plate_back_corners_world(sign)
    u = np.linspace(0.0, 1.0, n_along)[:, None]
    return np.vstack([tl + u * (tr - tl), bl + u * (br - bl)])


def _clearances(route: Route, cross: CrossSection, sign: Sign, points: np.ndarray):
    """Distance of each point to the wall on the sign's side; asserts it is inside."""
    out = []
    for p in points:
        wall, roadway = _wall_oracle(route, cross, sign.side, float(p[2]))
        assert roadway.contains(Point(p[0], p[1])), f"sign {sign.id} point {p} is in the wall"
        out.append(wall.distance(Point(p[0], p[1])))
    return np.array(out)


@pytest.fixture(scope="module")
def placed() -> dict[str, tuple[Sign, ...]]:
    """Plates flat on the wall (facing 0): the oracle tests below check that geometry."""
    scenario = _scenario(
        facing_angle_deg=0.0,
        extra=[
            {"kind": "refuge", "s_m": 150.0, "text": "REFUGE 2", "side": "right"},
            {"kind": "equipment", "s_m": 210.0, "text": "JB-03", "side": "left"},
        ]
    )
    return {
        name: place_signs(scenario, route, ARCH, np.random.default_rng(7))
        for name, route in ROUTES.items()
    }


# --------------------------------------------------------------------------- mounting


@pytest.mark.parametrize("name", list(ROUTES))
def test_every_plate_clears_the_wall_by_the_gap_and_no_more_than_a_few_cm(
    placed: dict[str, tuple[Sign, ...]], name: str
) -> None:
    gap = 0.03  # SignConfig default
    route = ROUTES[name]
    assert placed[name], "no signs placed"
    for sign in placed[name]:
        back = _clearances(route, ARCH, sign, _back_face_points(sign))
        front = _clearances(route, ARCH, sign, plate_corners_world(sign))
        assert back.min() >= gap - 1e-3, f"{name}: sign {sign.text} at {sign.s_m} m too close"
        assert back.max() <= gap + FEW_CM, f"{name}: sign {sign.text} stands off {back.max()}"
        assert front.min() >= gap + sign.thickness_m - 1e-3


@pytest.mark.parametrize("name", ["straight", "arc", "s_curve"])
def test_angled_plates_face_oncoming_traffic_and_still_clear_the_wall(name: str) -> None:
    facing = 45.0  # the SignConfig default
    route = ROUTES[name]
    signs = place_signs(_scenario(), route, ARCH, np.random.default_rng(7))
    assert signs
    for sign in signs:
        pose = route.centerline.at(sign.s_m)
        heading = np.array([math.cos(pose.heading_rad), math.sin(pose.heading_rad), 0.0])
        n = np.array(sign.normal)
        # Turned towards a vehicle driving along the route: n . heading = -sin(facing).
        assert n @ heading == pytest.approx(-math.sin(math.radians(facing)), abs=1e-9)
        back = _clearances(route, ARCH, sign, _back_face_points(sign))
        assert back.min() >= 0.03 - 1e-3, f"{name}: {sign.text} into the wall"
        stand = 0.03 + sign.width_m * math.sin(math.radians(facing)) + FEW_CM
        assert back.max() <= stand, f"{name}: {sign.text} stands off {back.max():.3f} m"


def test_plate_reaching_into_the_arch_clears_it_at_the_top_edge() -> None:
    # Springline at 2.0 m: a plate centred at 2.2 m has its top edge up in the arch, where
    # the wall is closer to the centerline than at the bottom edge.
    scenario = _scenario(mounting_height_m=2.2, facing_angle_deg=0.0)
    route = ROUTES["arc"]
    signs = place_signs(scenario, route, ARCH, np.random.default_rng(0))
    for sign in signs:
        points = _back_face_points(sign)
        clear = _clearances(route, ARCH, sign, points)
        top = points[:, 2] > 2.2
        assert clear.min() >= 0.03 - 1e-3
        assert clear[top].min() <= 0.03 + FEW_CM
        assert clear[~top].min() > clear[top].min()  # the arch, not the vertical wall, binds


@pytest.mark.parametrize("name", list(ROUTES))
def test_plates_face_the_roadway_perpendicular_to_the_heading(
    placed: dict[str, tuple[Sign, ...]], name: str
) -> None:
    cl = ROUTES[name].centerline
    for sign in placed[name]:
        n = np.array(sign.normal)
        pose = cl.at(sign.s_m)
        heading = np.array([math.cos(pose.heading_rad), math.sin(pose.heading_rad), 0.0])
        to_road = np.array([pose.x_m, pose.y_m, sign.center_m[2]]) - np.array(sign.center_m)
        assert np.linalg.norm(n) == pytest.approx(1.0, abs=1e-12)
        assert n[2] == 0.0
        assert abs(n @ heading) < 1e-9
        assert n @ to_road > 0
        # The plate sits on its side's wall: the centre is on that side of the centerline.
        lateral = cl.project(sign.center_m[0], sign.center_m[1])[1]
        assert (lateral > 0) == (sign.side == "left")


def test_plate_centre_at_mounting_height_and_plate_vertical(
    placed: dict[str, tuple[Sign, ...]],
) -> None:
    for sign in placed["s_curve"]:
        corners = plate_corners_world(sign)
        assert sign.center_m[2] == pytest.approx(1.8)
        assert sign.mounting_height_m == pytest.approx(1.8)
        np.testing.assert_allclose(corners[:, 2], 1.8 + np.array([0.15, 0.15, -0.15, -0.15]))
        np.testing.assert_allclose(corners.mean(axis=0), sign.center_m, atol=1e-12)
        assert np.linalg.norm(corners[1] - corners[0]) == pytest.approx(sign.width_m)


def test_corner_order_reads_left_to_right_from_the_roadway(
    placed: dict[str, tuple[Sign, ...]],
) -> None:
    cl = ROUTES["arc"].centerline
    for sign in placed["arc"]:
        tl, tr, br, bl = plate_corners_world(sign)
        pose = cl.at(sign.s_m)
        eye = np.array([pose.x_m, pose.y_m, sign.center_m[2]])
        look = np.array(sign.center_m) - eye
        viewer_right = np.cross(look, [0.0, 0.0, 1.0])  # looking at the plate, z up
        assert (tr - tl) @ viewer_right > 0 and (br - bl) @ viewer_right > 0
        assert tl[2] > bl[2] and tr[2] > br[2]


# --------------------------------------------------------------------------- layout


def test_mileage_markers_every_spacing_with_chainage_labels() -> None:
    for spacing in (50.0, 100.0):
        signs = place_signs(
            _scenario(mileage_spacing_m=spacing), ROUTES["straight"], ARCH,
            np.random.default_rng(0),
        )
        mileage = [s for s in signs if s.kind == "mileage"]
        s_values = np.array([s.s_m for s in mileage])
        np.testing.assert_allclose(np.diff(s_values), spacing)
        assert s_values[0] == spacing
        assert len(mileage) == int(399.0 // spacing)  # last one fits before the end margin
        for sign in mileage:
            assert sign.text == mileage_text(sign.s_m)
    assert mileage_text(50.0) == "K0+050"
    assert mileage_text(1250.0) == "K1+250"
    assert mileage_text(2000.0, "DK") == "DK2+000"


def test_mileage_markers_alternate_sides_on_a_straight(
    placed: dict[str, tuple[Sign, ...]],
) -> None:
    sides = [s.side for s in placed["straight"] if s.kind == "mileage"]
    assert sides[:4] == ["right", "left", "right", "left"]
    assert all(a != b for a, b in itertools.pairwise(sides))


def test_hard_curves_push_plates_to_the_outer_wall_or_out_of_the_curve(
    placed: dict[str, tuple[Sign, ...]],
) -> None:
    signs = {s.text: s for s in placed["tight"]}
    # K0+150 would be on the right by alternation: the inner wall of the tight right turn,
    # where a flat 1.14 m plate would stand 6 cm off the wall at its ends.
    assert signs["K0+150"].side == "left"
    # The refuge sign asked for the right wall at 150 m: it keeps its side and moves along
    # the wall until it is off the hard bend.
    refuge = signs["REFUGE 2"]
    assert refuge.side == "right"
    assert not 140.0 < refuge.s_m < 140.0 + 5.2 * math.pi  # its centre is off the bend


def test_location_codes_increase_and_some_look_alike(placed: dict[str, tuple[Sign, ...]]) -> None:
    codes = [s.text for s in placed["straight"] if s.kind == "location"]
    numbers = [int(c.split("-")[1]) for c in codes]
    assert all(c.startswith("S1-") for c in codes)
    assert numbers == sorted(numbers) and len(set(numbers)) == len(numbers)
    assert len(codes) == 3  # every 125 m on a 400 m route
    steps = np.diff(numbers)
    assert set(steps) <= {1, 2}


def test_location_numbers_come_from_the_generator() -> None:
    route = _route(3000.0, [])
    texts = {
        seed: tuple(
            s.text for s in place_signs(_scenario(), route, ARCH, np.random.default_rng(seed))
            if s.kind == "location"
        )
        for seed in (1, 2, 3)
    }
    again = tuple(
        s.text for s in place_signs(_scenario(), route, ARCH, np.random.default_rng(1))
        if s.kind == "location"
    )
    assert again == texts[1]
    assert len(set(texts.values())) > 1


def test_ids_unique_in_arc_length_order_and_plates_do_not_overlap(
    placed: dict[str, tuple[Sign, ...]],
) -> None:
    for signs in placed.values():
        assert [s.id for s in signs] == list(range(1, len(signs) + 1))
        assert [s.s_m for s in signs] == sorted(s.s_m for s in signs)
        for side in ("left", "right"):
            spans = sorted(
                (s.s_m - s.width_m / 2, s.s_m + s.width_m / 2) for s in signs if s.side == side
            )
            for (_, end), (start, _) in itertools.pairwise(spans):
                assert start - end >= 0.5 - 1e-9


def test_extra_signs_keep_their_kind_text_and_side(placed: dict[str, tuple[Sign, ...]]) -> None:
    refuge = [s for s in placed["straight"] if s.kind == "refuge"]
    assert [(s.text, s.side) for s in refuge] == [("REFUGE 2", "right")]
    # K0+150 is on the right at s = 150: the refuge plate moves along the wall, just enough.
    assert 150.0 < refuge[0].s_m <= 150.0 + 0.5 * (1.14 + 1.37) + 0.5 + 0.5
    junction_box = next(s for s in placed["straight"] if s.kind == "equipment")
    assert (junction_box.text, junction_box.side, junction_box.s_m) == ("JB-03", "left", 210.0)


def test_a_text_may_repeat_but_ids_stay_unique() -> None:
    scenario = _scenario(extra=[{"kind": "location", "s_m": 300.0, "text": "S1-01"}])
    signs = place_signs(scenario, ROUTES["straight"], ARCH, np.random.default_rng(0))
    assert [s.text for s in signs].count("S1-01") == 2
    assert len({s.id for s in signs}) == len(signs)


def test_extra_sign_beyond_the_route_end_is_a_scenario_error() -> None:
    scenario = _scenario(extra=[{"kind": "escape", "s_m": 399.8, "text": "ESCAPE WAY"}])
    with pytest.raises(ScenarioError) as err:
        place_signs(scenario, ROUTES["straight"], ARCH, np.random.default_rng(0))
    assert err.value.field == "signs.extra[0].s_m"
    assert "route length 400.0 m" in err.value.problem


def test_plate_up_in_the_roof_is_a_scenario_error() -> None:
    with pytest.raises(ScenarioError) as err:
        place_signs(_scenario(mounting_height_m=3.2), ROUTES["straight"], ARCH,
                    np.random.default_rng(0))
    assert err.value.field == "signs.mounting_height_m"
    assert "roof" in err.value.problem


def test_same_generator_state_gives_identical_signs() -> None:
    scenario = _scenario()
    a = place_signs(scenario, ROUTES["s_curve"], ARCH, np.random.default_rng(3))
    b = place_signs(scenario, ROUTES["s_curve"], ARCH, np.random.default_rng(3))
    assert a == b


# --------------------------------------------------------------------------- textures


def _sign(kind: str, text: str) -> Sign:
    width = plate_width_for_text(text, 0.3, 0.8)
    return Sign(1, kind, text, 0.0, "left", (0.0, 0.0, 1.8), (0.0, 1.0, 0.0), width, 0.3, 1.8)


def _luminance(rgb: np.ndarray) -> np.ndarray:
    return rgb @ np.array([0.2126, 0.7152, 0.0722])


def test_texture_size_follows_the_plate_and_resolution() -> None:
    sign = _sign("mileage", "K1+050")
    image = render_sign_texture(sign, px_per_m=400.0)
    assert image.dtype == np.uint8
    assert image.shape == (120, round(sign.width_m * 400), 3)
    assert render_sign_texture(sign, px_per_m=200.0).shape == (60, round(sign.width_m * 200), 3)


@pytest.mark.parametrize("kind", list(SIGN_STYLES))
def test_texture_has_strong_contrast_and_a_border(kind: str) -> None:
    image = render_sign_texture(_sign(kind, "S1-05"))
    style = SIGN_STYLES[kind]
    lum = _luminance(image.astype(float))
    contrast = abs(_luminance(np.array(style.background_rgb, float))
                   - _luminance(np.array(style.text_rgb, float)))
    assert contrast > 120
    ink = np.all(image == style.text_rgb, axis=-1)
    assert 0.05 < ink.mean() < 0.5  # the text and border cover a sensible share
    assert lum.max() - lum.min() > 120
    # The border line: a ring of text colour inset from the edge, around the whole plate.
    h, w = ink.shape
    row = round(0.04 * h) + 1
    assert ink[row, w // 4 : 3 * w // 4].all() and ink[h - 1 - row, w // 4 : 3 * w // 4].all()
    assert ink[h // 3 : 2 * h // 3, row].all() and ink[h // 3 : 2 * h // 3, w - 1 - row].all()
    assert np.all(image[0, :] == style.background_rgb)  # the plate's edge itself


def test_text_is_large_enough_to_read_at_10_m() -> None:
    px_per_m = 400.0
    image = render_sign_texture(_sign("mileage", "K1+050"), px_per_m)
    ink = np.all(image == SIGN_STYLES["mileage"].text_rgb, axis=-1)
    h = ink.shape[0]
    inner = ink[round(0.1 * h) : h - round(0.1 * h), round(0.1 * h) : -round(0.1 * h)]
    rows = np.flatnonzero(inner.any(axis=1))
    cap_height_m = (rows[-1] - rows[0] + 1) / px_per_m
    assert cap_height_m >= 0.15
    assert cap_height_m * FOCAL_PX / 10.0 >= 8.5  # pixels tall at 10 m


def test_texture_is_deterministic_and_text_dependent() -> None:
    a = render_sign_texture(_sign("location", "S1-05"))
    assert np.array_equal(a, render_sign_texture(_sign("location", "S1-05")))
    assert not np.array_equal(a, render_sign_texture(_sign("location", "S1-06")))


def test_pretrained_ocr_reads_alike_textures_at_the_10_m_scale() -> None:
    """The shipped PP-OCR models read the plate at the pixel size the default vehicle
    camera sees it from 10 m (fronto-parallel, no lighting): texture orientation and
    legibility."""
    import rapidocr
    from PIL import Image

    engine = rapidocr.RapidOCR()
    for kind, text in (("mileage", "K1+050"), ("location", "S1-08")):
        sign = _sign(kind, text)
        face = Image.fromarray(render_sign_texture(sign))
        size = (round(sign.width_m * FOCAL_PX / 10.0), round(sign.height_m * FOCAL_PX / 10.0))
        canvas = Image.new("RGB", (size[0] + 40, size[1] + 40), (30, 30, 30))
        canvas.paste(face.resize(size, Image.BOX), (20, 20))
        result = engine(np.asarray(canvas))
        assert tuple(result.txts or ()) == (text,), f"read {result.txts} for {text}"
