"""Fault injection (minesim.faults): every kind shows in the data as specified, the
meta.yaml record, determinism, faults off changes nothing, bad input is one clear error."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import pytest
import yaml

from minesim.build import build_layout, export_scenario_map
from minesim.errors import ScenarioError
from minesim.faults import image as fimg
from minesim.faults.inject import FaultInjector
from minesim.runner import record_drive
from minesim.scenario import Scenario, load_scenario, scenario_from_dict
from minesim.sensors.messages import ImuMessage, OdometryMessage
from minesim.signs.texture import render_sign_texture
from minesim.sim import CameraFrameMessage

ROOT = Path(__file__).resolve().parents[2]
BASE: dict[str, Any] = yaml.safe_load((ROOT / "scenarios" / "short.yaml").read_text())
SOURCE = str(ROOT / "scenarios" / "short.yaml")


def faulty(faults: dict[str, Any], **top: Any) -> Scenario:
    return scenario_from_dict({**BASE, **top, "faults": faults}, SOURCE)


# --------------------------------------------------------------------------- bad input


@pytest.mark.parametrize(
    ("faults", "field", "words"),
    [
        (
            {"camera": {"blackout": [{"from_m": 1, "to_m": 5, "from_s": 3, "to_s": 4}]}},
            "faults.camera.blackout[0]",
            "not both",
        ),
        ({"imu": {"dropout": [{}]}}, "faults.imu.dropout[0]", "give a window"),
        ({"odometry": {"stuck": [{"from_s": 3}]}}, "faults.odometry.stuck[0]", "go together"),
        (
            {"plates": {"mud": [{"rate": 1.5, "cover_fraction": 0.3}]}},
            "faults.plates.mud[0].rate",
            "less than or equal to 1",
        ),
        (
            {"plates": {"tilt": [{"rate": -0.1, "tilt_deg": 5}]}},
            "faults.plates.tilt[0].rate",
            "greater than or equal to 0",
        ),
        ({"time": {"duplicates": {"rate": 2.0}}}, "faults.time.duplicates.rate", "1"),
        ({"camera": {"blackuot": []}}, "faults.camera.blackuot", "allowed keys: blackout"),
        (
            {"imu": {"bias_step": [{"sensor": "gyro", "axis": "z", "step": 0.1}]}},
            "faults.imu.bias_step[0]",
            "exactly one of at_m",
        ),
    ],
)
def test_a_bad_entry_names_its_field_and_what_is_allowed(
    faults: dict[str, Any], field: str, words: str
) -> None:
    with pytest.raises(ScenarioError) as info:
        faulty(faults)
    assert info.value.field == field
    assert words in info.value.problem


@pytest.mark.parametrize(
    ("faults", "field", "words"),
    [
        (
            {"map": {"moved_signs": [{"sign": 99, "along_m": 6.0}]}},
            "faults.map.moved_signs[0].sign",
            "no sign with id 99",
        ),
        (
            {"map": {"removed_signs": [{"sign": "K7+777"}]}},
            "faults.map.removed_signs[0].sign",
            "no sign with text 'K7+777'",
        ),
        (
            {"plates": {"mud": [{"sign": 42, "cover_fraction": 0.5}]}},
            "faults.plates.mud[0].sign",
            "no sign with id 42",
        ),
        (
            {"camera": {"blackout": [{"from_m": 250.0, "to_m": 400.0}]}},
            "faults.camera.blackout[0].to_m",
            "beyond the route's end",
        ),
        (
            {"imu": {"dropout": [{"from_s": 500.0, "to_s": 505.0}]}},
            "faults.imu.dropout[0].from_s",
            "after the drive's end",
        ),
        (
            {"imu": {"dropout": [{"from_s": 20.0, "to_s": 25.0}, {"from_s": 24.0, "to_s": 26.0}]}},
            "faults.imu.dropout[1].from_s",
            "overlaps imu.dropout[0]",
        ),
        # Mixed units, compared on the driver's nominal schedule (50 m is at about 24 s).
        (
            {
                "odometry": {
                    "locked_wheel": [{"from_s": 20.0, "to_s": 30.0}, {"from_m": 50.0, "to_m": 60.0}]
                }
            },
            "faults.odometry.locked_wheel[1].from_m",
            "nominal schedule",
        ),
        (
            {"imu": {"bias_step": [{"at_m": 900.0, "sensor": "gyro", "axis": "z", "step": 0.1}]}},
            "faults.imu.bias_step[0].at_m",
            "beyond the route's end",
        ),
    ],
)
def test_a_fault_that_does_not_fit_the_route_is_one_scenario_error_and_nothing_is_written(
    faults: dict[str, Any], field: str, words: str, tmp_path: Path
) -> None:
    scenario = faulty(faults)  # valid on its own: the route decides
    out = tmp_path / "rec"
    with pytest.raises(ScenarioError) as info:
        record_drive(scenario, out, camera=False, max_sim_time_s=1.0)
    assert info.value.field == field
    assert words in info.value.problem
    assert not out.exists()


# --------------------------------------------------------------------------- map, plates

MAP_FAULTS = {
    "map": {
        "moved_signs": [{"sign": "K0+100", "along_m": 6.0, "across_m": 0.2}],
        "removed_signs": [{"sign": "S1-01"}],
        "unmapped_signs": [{"at_m": 175.0, "side": "left", "text": "K9+999"}],
        "swapped_texts": [{"a": "K0+200", "b": "K0+250"}],
        "duplicated_texts": [{"sign": "K0+050", "onto": 6}],
    },
    "plates": {
        "mud": [{"sign": "K0+300", "cover_fraction": 0.6}],
        "occlusion": [{"at_m": 151.0, "cover_fraction": 0.3}],
        "tilt": [{"sign": 1, "tilt_deg": 20.0}],
    },
}


@pytest.fixture(scope="module")
def world(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    from minesim.world.spec import build_spec

    clean = build_layout(load_scenario(SOURCE))
    layout = build_layout(faulty(MAP_FAULTS))
    spec = build_spec(layout)
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    out = tmp_path_factory.mktemp("map")
    export_scenario_map(layout.scenario, layout, out)
    landmarks = {
        lm["id"]: lm for lm in json.loads((out / "landmarks.json").read_text())["landmarks"]
    }
    clean_out = tmp_path_factory.mktemp("clean_map")
    export_scenario_map(clean.scenario, clean, clean_out)
    return {
        "clean": clean,
        "layout": layout,
        "spec": spec,
        "model": model,
        "data": data,
        "landmarks": landmarks,
        "map_dir": out,
        "clean_map_dir": clean_out,
    }


def _geom(world: dict[str, Any], sign_id: int) -> int:
    return mujoco.mj_name2id(world["model"], mujoco.mjtObj.mjOBJ_GEOM, f"sign_{sign_id}")


def _texture(world: dict[str, Any], sign_id: int) -> np.ndarray:
    m = world["model"]
    t = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_TEXTURE, f"sign_{sign_id}")
    h, w, c = m.tex_height[t], m.tex_width[t], m.tex_nchannel[t]
    return m.tex_data[m.tex_adr[t] : m.tex_adr[t] + h * w * c].reshape(h, w, c)


def _sign(layout, text: str):
    return next(s for s in layout.signs if s.text == text)


def test_a_moved_signs_plate_is_where_the_fault_says_and_the_map_is_not(world) -> None:
    clean = _sign(world["clean"], "K0+100")
    moved = next(s for s in world["layout"].signs if s.id == clean.id)
    assert moved.s_m == pytest.approx(clean.s_m + 6.0)
    assert moved.mounting_height_m == pytest.approx(clean.mounting_height_m + 0.2)
    pose = world["layout"].route.centerline.at(moved.s_m)
    body = world["data"].geom_xpos[_geom(world, clean.id)]
    # The plate's body: 6 m along the route from the surveyed place, 0.2 m higher.
    assert body[2] == pytest.approx(clean.center_m[2] + 0.2 - 0.01, abs=0.02)
    assert math.hypot(body[0] - pose.x_m, body[1] - pose.y_m) < 3.0
    cl = world["layout"].route.centerline
    s_body, s_clean = cl.project(*body[:2])[0], cl.project(*clean.center_m[:2])[0]
    assert s_body - s_clean == pytest.approx(6.0, abs=0.05)  # along the route
    lm = world["landmarks"][clean.id]  # the map keeps the survey (1 cm survey noise)
    assert math.dist(lm["position_m"], clean.center_m) < 0.06
    assert math.dist(lm["position_m"], moved.center_m) > 5.0  # chord of a 6 m arc


def test_a_removed_sign_is_in_the_map_and_not_in_the_world(world) -> None:
    gone = _sign(world["clean"], "S1-01")
    assert _geom(world, gone.id) == -1
    assert world["landmarks"][gone.id]["label"] == "S1-01"


def test_an_unmapped_sign_is_in_the_world_and_not_in_the_map(world) -> None:
    new = _sign(world["layout"], "K9+999")
    assert _geom(world, new.id) >= 0
    assert new.id not in world["landmarks"]
    assert "K9+999" not in (world["map_dir"] / "dictionary.txt").read_text().split()
    body = world["data"].geom_xpos[_geom(world, new.id)]
    assert math.dist(body, new.center_m) < 0.02


def test_swapped_and_duplicated_texts_are_painted_in_the_world_not_the_map(world) -> None:
    clean, layout = world["clean"], world["layout"]
    by_id = {s.id: s for s in layout.signs}
    a, b = _sign(clean, "K0+200"), _sign(clean, "K0+250")
    assert by_id[a.id].text == "K0+250" and by_id[b.id].text == "K0+200"
    assert world["landmarks"][a.id]["label"] == "K0+200"
    assert world["landmarks"][b.id]["label"] == "K0+250"
    assert by_id[6].text == "K0+050" and world["landmarks"][6]["label"] != "K0+050"
    # The rendered plate carries the world's text.
    assert np.array_equal(_texture(world, a.id), render_sign_texture(by_id[a.id], 400.0))
    assert not np.array_equal(_texture(world, a.id), render_sign_texture(a, 400.0))


def test_faults_leave_the_map_files_as_the_survey(world) -> None:
    for name in ("landmarks.json", "boundary.geojson", "dictionary.txt"):
        assert (world["map_dir"] / name).read_bytes() == (
            world["clean_map_dir"] / name
        ).read_bytes()


def test_mud_covers_its_fraction_of_the_plate_from_the_bottom(world) -> None:
    sign = _sign(world["layout"], "K0+300")
    clean, soiled = render_sign_texture(sign, 400.0), _texture(world, sign.id)
    changed = np.any(clean != soiled, axis=2)
    assert changed.mean() == pytest.approx(0.6, abs=0.03)
    assert changed[-1].all() and not changed[0].any()  # bottom edge covered, top clear
    mud = soiled[changed].astype(float).mean(axis=0)
    assert np.abs(mud - np.asarray(fimg.MUD_RGB)).max() < 40


def test_a_cable_occludes_its_fraction_of_the_plate(world) -> None:
    sign = _sign(world["layout"], "K0+150")  # at_m 151: the nearest sign
    clean, soiled = render_sign_texture(sign, 400.0), _texture(world, sign.id)
    dark = np.all(soiled == np.asarray(fimg.CABLE_RGB, np.uint8), axis=2)
    assert dark.mean() == pytest.approx(0.3, abs=0.01)
    assert np.any(clean != soiled)


def test_a_tilted_plate_is_rotated_about_its_normal(world) -> None:
    # The plate as specified (the compiled geom's frame is the mesh's inertia frame).
    def frame(name: str) -> np.ndarray:
        mat = np.zeros(9)
        mujoco.mju_quat2Mat(mat, np.asarray(world["spec"].geom(name).quat, dtype=float))
        return mat.reshape(3, 3)  # columns: right, up, normal

    sign = next(s for s in world["layout"].signs if s.id == 1)
    rot = frame("sign_1")
    assert np.allclose(rot[:, 2], sign.normal, atol=1e-9)  # still facing the same way
    assert math.degrees(math.asin(rot[2, 0])) == pytest.approx(20.0, abs=1e-6)
    assert abs(frame("sign_2")[2, 0]) < 1e-9  # the others stay level


def test_random_plate_faults_follow_the_rate_from_the_faults_stream() -> None:
    none = build_layout(faulty({"plates": {"mud": [{"rate": 0.0, "cover_fraction": 0.5}]}}))
    every = build_layout(faulty({"plates": {"mud": [{"rate": 1.0, "cover_fraction": 0.5}]}}))
    assert not none.faults.plate_effects
    assert set(every.faults.plate_effects) == {s.id for s in every.signs}
    # Faults draw from their own stream: the world's other draws are untouched.
    clean = build_layout(load_scenario(SOURCE))
    assert every.texture_seed == clean.texture_seed and every.signs == clean.signs


# --------------------------------------------------------------------------- sensors (unit)


def _drive(faults: dict[str, Any], seconds: float = 40.0, speed: float = 3.0):
    """Synthetic 100 Hz IMU and odometry through an injector; the vehicle at s = speed * t."""
    layout = build_layout(faulty(faults))
    inj = FaultInjector(layout.faults, layout.scenario.sensors)
    imu, odo = [], []
    for k in range(int(seconds * 100)):
        t_ns = k * 10_000_000
        inj.observe_truth(t_ns, speed * t_ns * 1e-9)
        g = (0.01 * math.sin(k / 50), 0.02, 0.1 + 1e-5 * k)
        imu += inj.imu(ImuMessage(t_ns, g, (0.1, 0.2, 9.81)))
        odo += inj.odometry(OdometryMessage(t_ns, 3.0, 0.05))
    return inj, imu, odo


def _t(msgs) -> np.ndarray:
    return np.array([m.t_ns for m in msgs]) * 1e-9


def test_imu_dropout_leaves_no_rows_in_the_window() -> None:
    _, imu, odo = _drive({"imu": {"dropout": [{"from_s": 12.0, "to_s": 17.0}]}})
    t = _t(imu)
    assert not np.any((t >= 12.0) & (t < 17.0)) and len(odo) == 4000
    assert len(imu) == 4000 - 500


def test_imu_spikes_are_isolated_large_values_at_the_rate() -> None:
    inj, imu, _ = _drive(
        {"imu": {"spikes": {"rate_hz": 2.0, "gyro_rad_s": 5.0, "accel_m_s2": 30.0}}}
    )
    spiky = [m for m in imu if max(abs(v) for v in m.gyro_rad_s) > 4.0]
    assert 40 <= len(spiky) <= 130  # 2 Hz over 40 s
    assert all(
        abs(m.accel_m_s2[0] - 0.1) > 29
        or abs(m.accel_m_s2[1] - 0.2) > 29
        or abs(m.accel_m_s2[2] - 9.81) > 29
        for m in spiky
    )
    assert len([e for e in inj.record()["injected"] if e["kind"] == "imu.spikes"]) == len(spiky)


def test_imu_saturation_clips_the_readings() -> None:
    _, imu, _ = _drive({"imu": {"saturation": {"gyro_rad_s": 0.12, "accel_m_s2": 9.0}}})
    z = [m.gyro_rad_s[2] for m in imu]
    assert max(z) == 0.12 and min(z) < 0.12
    assert all(m.accel_m_s2[2] == 9.0 for m in imu)


def test_imu_stuck_axis_repeats_its_last_value_in_the_window() -> None:
    _, imu, _ = _drive(
        {"imu": {"stuck_axis": [{"from_s": 10.0, "to_s": 12.0, "sensor": "gyro", "axis": "z"}]}}
    )
    t = _t(imu)
    z = np.array([m.gyro_rad_s[2] for m in imu])
    inside = (t >= 10.0) & (t < 12.0)
    assert np.all(z[inside] == z[np.flatnonzero(inside)[0] - 1])
    assert z[np.flatnonzero(inside)[-1] + 1] != z[inside][0]  # moves again after


def test_imu_bias_step_adds_a_constant_from_its_instant() -> None:
    _, imu, _ = _drive(
        {"imu": {"bias_step": [{"at_s": 20.0, "sensor": "accel", "axis": "x", "step": 0.5}]}}
    )
    t = _t(imu)
    ax = np.array([m.accel_m_s2[0] for m in imu])
    assert np.allclose(ax[t < 20.0], 0.1) and np.allclose(ax[t >= 20.0], 0.6)


def test_a_locked_wheel_reads_zero_over_its_stretch_while_the_vehicle_moves() -> None:
    inj, _, odo = _drive({"odometry": {"locked_wheel": [{"from_m": 60.0, "to_m": 80.0}]}})
    t, v = _t(odo), np.array([m.speed_m_s for m in odo])
    inside = (t >= 20.0) & (t < 80.0 / 3.0)  # s = 3 t
    assert np.all(v[inside] == 0.0) and np.all(v[~inside] == 3.0)
    (entry,) = [e for e in inj.record()["injected"] if e["kind"] == "odometry.locked_wheel"]
    assert entry["s_start_m"] == pytest.approx(60.0, abs=0.05)
    assert entry["s_end_m"] == pytest.approx(80.0, abs=0.05)
    assert entry["t_start_s"] == pytest.approx(20.0, abs=0.011)


def test_encoder_dropout_and_stuck_reading() -> None:
    faults = {
        "odometry": {
            "encoder_dropout": [{"from_s": 5.0, "to_s": 7.0}],
            "stuck": [{"from_s": 10.0, "to_s": 11.0}],
            "wheel_radius": [{"at_s": 9.0, "scale": 0.97}],
        }
    }
    _, _, odo = _drive(faults)
    t, v = _t(odo), np.array([m.speed_m_s for m in odo])
    assert not np.any((t >= 5.0) & (t < 7.0))
    assert np.allclose(v[(t >= 9.0)], 3.0 * 0.97)  # stuck repeats the scaled value
    assert np.allclose(v[t < 5.0], 3.0)


def test_wheel_radius_and_steering_offset_steps() -> None:
    faults = {
        "odometry": {
            "wheel_radius": [{"at_m": 30.0, "scale": 0.97}],
            "steering_offset": [{"at_s": 15.0, "offset_deg": 1.0}],
        }
    }
    _, _, odo = _drive(faults)
    t = _t(odo)
    v, d = np.array([m.speed_m_s for m in odo]), np.array([m.steering_rad for m in odo])
    assert np.allclose(v[t < 10.0], 3.0) and np.allclose(v[t >= 10.0], 2.91)
    assert np.allclose(d[t < 15.0], 0.05) and np.allclose(d[t >= 15.0], 0.05 + math.radians(1.0))


def test_time_faults_jitter_duplicate_and_reorder_the_stamps() -> None:
    faults = {
        "time": {
            "jitter": {"sigma_ms": 2.0, "streams": ["imu"]},
            "duplicates": {"rate": 0.01, "streams": ["odometry"]},
            "out_of_order": {"rate": 0.01, "streams": ["odometry"]},
            "gap": [{"from_s": 30.0, "to_s": 33.0}],
        }
    }
    inj, imu, odo = _drive(faults)
    ti, to = np.array([m.t_ns for m in imu]), np.array([m.t_ns for m in odo])
    assert np.std(ti % 10_000_000 - np.where(ti % 10_000_000 > 5e6, 1e7, 0)) == pytest.approx(
        2e6, rel=0.1
    )
    assert np.any(np.diff(to) == 0)  # duplicated rows
    assert np.any(np.diff(to) < 0)  # out of order
    assert np.all(to % 10_000_000 == 0)  # odometry not jittered
    for t in (ti, to):
        s = t * 1e-9
        assert not np.any((s >= 30.0 + 0.02) & (s < 33.0 - 0.02))
    kinds = [e["kind"] for e in inj.record()["injected"]]
    assert kinds.count("time.duplicates") == int(np.sum(np.diff(to) == 0))
    assert kinds.count("time.out_of_order") == int(np.sum(np.diff(to) < 0))


# --------------------------------------------------------------------------- camera (unit)


def test_camera_faults_on_the_frames() -> None:
    faults = {
        "camera": {
            "blackout": [{"from_s": 1.0, "to_s": 2.0}],
            "glare": [{"from_s": 3.0, "to_s": 4.0, "intensity": 1.0}],
            "lens_dirt": {"coverage": 0.2, "opacity": 0.6, "from_s": 5.0},
            "dust": [{"from_s": 7.0, "to_s": 8.0, "density": 0.1}],
        }
    }
    layout = build_layout(faulty(faults))
    inj = FaultInjector(layout.faults, layout.scenario.sensors)
    grey = np.full((480, 640, 3), 80, np.uint8)
    depth = np.full((480, 640), 10.0, np.float32)
    frames = {}
    for k in range(0, 90):
        t_ns = k * 100_000_000
        inj.observe_truth(t_ns, 0.0)
        for f in inj.camera(
            t_ns, lambda: grey.copy(), lambda: (grey.copy(), depth), CameraFrameMessage
        ):
            frames[round(f.t_ns * 1e-9, 1)] = f.image
    assert not frames[1.0].any() and not frames[1.9].any() and frames[2.0].mean() == 80
    glare = frames[3.5]
    assert glare.max() == 255 and np.mean(glare > 200) > 0.005 and glare.min() == 80
    dirt = frames[6.0]
    assert np.mean(np.any(dirt != 80, axis=2)) == pytest.approx(0.2, abs=0.01)
    assert np.array_equal(frames[6.0], frames[8.5])  # fixed pattern, every frame on
    assert frames[4.9].mean() == 80
    dusty = frames[7.5].astype(float)  # exp(-0.1 * 10) of the scene, the rest dust
    expect = 80 * math.exp(-1.0) + 255 * 0.42 * (1 - math.exp(-1.0))
    assert np.median(dusty[..., 0]) == pytest.approx(expect, abs=1.5)


# --------------------------------------------------------------------------- drives

DRIVE_FAULTS = {
    "imu": {"dropout": [{"from_s": 12.0, "to_s": 13.0}]},
    "odometry": {"locked_wheel": [{"from_m": 2.0, "to_m": 6.0}]},
    "camera": {"blackout": [{"from_s": 11.0, "to_s": 12.0}]},
    "time": {
        "duplicates": {"rate": 0.02, "streams": ["imu"]},
        "out_of_order": {"rate": 0.02, "streams": ["odometry"]},
        "gap": [{"from_s": 14.0, "to_s": 14.5}],
    },
    "map": {"removed_signs": [{"sign": 1}]},
}


def _rows(path: Path) -> list[list[str]]:
    return [ln.split(",") for ln in path.read_text().splitlines()[1:]]


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("faulty") / "rec"
    record_drive(faulty(DRIVE_FAULTS), out, camera=True, max_sim_time_s=16.0)
    return out


def test_a_recording_carries_the_faults_and_says_what_was_injected(recorded: Path) -> None:
    meta = yaml.safe_load((recorded / "meta.yaml").read_text())
    rec = meta["faults"]
    assert rec["spec"]["imu"]["dropout"] == [
        {"from_m": None, "to_m": None, "from_s": 12.0, "to_s": 13.0}
    ]
    entries = rec["injected"]
    starts = [e["t_start_s"] for e in entries if e["t_start_s"] is not None]
    assert starts == sorted(starts)
    by_kind = {e["kind"]: e for e in entries}
    assert set(by_kind) >= {
        "imu.dropout",
        "odometry.locked_wheel",
        "camera.blackout",
        "time.gap",
        "map.removed_sign",
        "time.duplicates",
        "time.out_of_order",
    }
    for e in entries:
        assert set(e) == {
            "kind",
            "t_start_s",
            "t_end_s",
            "s_start_m",
            "s_end_m",
            "sign_id",
            "detail",
        }
    assert by_kind["imu.dropout"]["t_start_s"] == 12.0 and by_kind["imu.dropout"]["t_end_s"] == 13.0
    removed = by_kind["map.removed_sign"]
    assert removed["sign_id"] == 1 and removed["s_start_m"] == removed["s_end_m"] == 50.0
    assert removed["t_start_s"] is None and removed["t_end_s"] is None  # s = 25 m not reached

    # The locked wheel: the odometry reads 0 while the ground truth moves 4 m.
    lw = by_kind["odometry.locked_wheel"]
    assert lw["t_end_s"] < 16.0 and lw["s_end_m"] - lw["s_start_m"] == pytest.approx(4.0, abs=0.05)
    odo = np.array([[float(v) for v in r] for r in _rows(recorded / "odom0" / "data.csv")])
    t = odo[:, 0] * 1e-9
    inside = (t >= lw["t_start_s"]) & (t < lw["t_end_s"])
    assert inside.sum() > 100 and np.all(odo[inside, 1] == 0.0)
    gt = np.loadtxt(recorded / "groundtruth.tum")
    sel = (gt[:, 0] >= lw["t_start_s"]) & (gt[:, 0] <= lw["t_end_s"])
    assert np.sum(np.hypot(*np.diff(gt[sel, 1:3], axis=0).T)) == pytest.approx(4.0, abs=0.1)

    imu_t = np.array([int(r[0]) for r in _rows(recorded / "imu0" / "data.csv")]) * 1e-9
    assert not np.any((imu_t >= 12.0) & (imu_t < 13.0))  # dropout
    assert np.any(np.diff(imu_t) == 0)  # duplicates
    assert np.any(np.diff(t) < 0)  # out of order
    cam_t = np.array([int(r[0]) for r in _rows(recorded / "cam0" / "data.csv")]) * 1e-9
    for stamps in (imu_t, t, cam_t):  # the gap: no rows of any stream
        assert not np.any((stamps >= 14.0) & (stamps < 14.5))
    assert np.any((gt[:, 0] >= 14.0) & (gt[:, 0] < 14.5))  # the truth goes on


def test_a_blackouts_frames_are_black(recorded: Path) -> None:
    from minesim.imaging import decode_jpeg

    rows = _rows(recorded / "cam0" / "data.csv")
    for t_ns, name in rows:
        t = int(t_ns) * 1e-9
        image = decode_jpeg((recorded / "cam0" / "data" / name).read_bytes())
        if 11.0 <= t < 12.0:
            assert not image.any()
        elif t >= 10.5:
            assert image.mean() > 10


def test_the_same_faulty_scenario_records_the_same_files(recorded: Path, tmp_path: Path) -> None:
    again = tmp_path / "again"
    record_drive(faulty(DRIVE_FAULTS), again, camera=True, max_sim_time_s=16.0)
    _same_files(recorded, again)


def test_an_empty_faults_section_changes_nothing(tmp_path: Path) -> None:
    a, b = tmp_path / "none", tmp_path / "empty"
    record_drive(scenario_from_dict(BASE, SOURCE), a, camera=False, max_sim_time_s=14.0)
    record_drive(faulty({"map": {}, "imu": {}}), b, camera=False, max_sim_time_s=14.0)
    assert build_layout(faulty({})).faults is None
    _same_files(a, b)
    assert "faults" not in yaml.safe_load((b / "meta.yaml").read_text())


def _same_files(a: Path, b: Path) -> None:
    files = sorted(p.relative_to(a) for p in a.rglob("*") if p.is_file())
    assert files == sorted(p.relative_to(b) for p in b.rglob("*") if p.is_file())
    for rel in files:
        if rel.name == "meta.yaml":
            ma, mb = (yaml.safe_load((x / rel).read_text()) for x in (a, b))
            for m in (ma, mb):
                m["drive"].pop("wall_time_s"), m["drive"].pop("real_time_factor")
            assert ma == mb
        else:
            assert (a / rel).read_bytes() == (b / rel).read_bytes(), rel


# --------------------------------------------------------------------------- scenarios


@pytest.mark.parametrize(
    "name",
    [
        "faults/short_everything",
        "faults/paper_route_stale_map",
        "faults/paper_route_blackout",
        "faults/paper_route_imu_wheel",
        "faults/paper_route_time",
    ],
)
def test_the_fault_scenarios_load_by_name_and_resolve_on_their_route(name: str) -> None:
    scenario = load_scenario(name)
    assert scenario.faults.enabled
    assert build_layout(scenario).faults is not None
