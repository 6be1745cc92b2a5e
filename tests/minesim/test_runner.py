"""Scripted drives through the env, and the datasets they record."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from localizer.io.dataset import load_dataset
from localizer.io.prior_map import load_prior_map
from minesim.runner import dataset_meta, record_drive, run_drive
from minesim.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]
SHORT = load_scenario(ROOT / "scenarios" / "short.yaml")


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, object]:
    out = tmp_path_factory.mktemp("drive") / "short"
    summary = record_drive(SHORT, out, camera=False)
    return out, summary


def test_scripted_driver_completes_the_short_route_inside_the_roadway(recorded) -> None:
    _, summary = recorded
    assert summary.reached_end
    assert summary.distance_m == pytest.approx(summary.route_length_m, rel=0.02)
    assert summary.min_wall_clearance_m >= 0.3
    assert summary.steering_limit_violations == 0


def test_recorded_dataset_reads_back_time_ordered_with_its_map(recorded) -> None:
    out, summary = recorded
    ds = load_dataset(out)
    assert ds.meta.complete and ds.meta.seed == SHORT.seed
    n = round(summary.sim_time_s * 100)
    assert abs(ds.imu.shape[0] - n) <= 2 and abs(ds.odom.shape[0] - n) <= 2
    assert np.all(np.diff(ds.imu_t_ns) == 10_000_000)  # exact 100 Hz stamps
    assert ds.gt.shape[0] == ds.imu.shape[0]
    # At rest at the start the accelerometer reads +g on z.
    assert ds.imu[:20, 5].mean() == pytest.approx(9.81, abs=0.05)
    assert len(load_prior_map(ds.map_dir).landmarks) > 0
    assert ds.meta.raw["imu"]["gyro_noise_density_rad_s_rthz"] > 0


def test_two_recordings_with_the_same_seed_are_identical(recorded, tmp_path: Path) -> None:
    out, _ = recorded
    again = tmp_path / "again"
    record_drive(SHORT, again, camera=False)
    for rel in ("imu0/data.csv", "odom0/data.csv", "groundtruth.tum", "map/landmarks.json"):
        assert (again / rel).read_bytes() == (out / rel).read_bytes(), rel


def test_camera_frames_are_recorded_at_10_hz_with_calibration(tmp_path: Path) -> None:
    out = tmp_path / "cam"
    record_drive(SHORT, out, camera=True, max_sim_time_s=1.0)
    ds = load_dataset(out)
    assert len(ds.frame_files) in (10, 11)
    assert np.all(np.diff(ds.frame_t_ns) == 100_000_000)
    cam = ds.meta.camera
    assert cam is not None and (cam.width_px, cam.height_px) == (640, 480)
    assert cam.K[0, 2] == pytest.approx(320.0, abs=1.0)
    assert (out / "cam0" / "data" / ds.frame_files[0]).stat().st_size > 1000


class _Interrupt:
    def __init__(self, after: int) -> None:
        self.after = after

    def on_message(self, message: object) -> None:
        self.after -= 1
        if self.after <= 0:
            raise KeyboardInterrupt


def test_interrupted_drive_leaves_a_readable_incomplete_dataset(tmp_path: Path) -> None:
    out = tmp_path / "cut"
    with pytest.raises(KeyboardInterrupt):
        record_drive(SHORT, out, camera=False, consumers=[_Interrupt(900)])
    ds = load_dataset(out)
    assert not ds.meta.complete
    assert 250 <= ds.imu.shape[0] <= 301  # every row up to the interruption
    assert any("incomplete" in w for w in ds.warnings)


def test_run_drive_stops_at_the_time_limit() -> None:
    summary, _ = run_drive(SHORT, camera=False, max_sim_time_s=2.0)
    assert not summary.reached_end and summary.sim_time_s == pytest.approx(2.0, abs=0.011)


def test_meta_states_the_imu_mounting_the_model_has() -> None:
    _, sim = run_drive(SHORT, camera=False, max_sim_time_s=0.05)
    T = np.array(dataset_meta(SHORT, sim)["imu"]["T_body_imu"])
    imu, origin = sim.model.site("vehicle/imu"), sim.model.site("vehicle/origin")
    np.testing.assert_array_equal(T[:3, :3], np.eye(3))
    np.testing.assert_array_equal(T[3], [0.0, 0.0, 0.0, 1.0])
    np.testing.assert_array_equal(imu.quat, origin.quat)  # the IMU axes are the body's
    np.testing.assert_allclose(T[:3, 3], imu.pos - origin.pos, rtol=0, atol=1e-12)
    assert np.linalg.norm(T[:3, 3]) > 0.1  # the scenario mounts it off the origin
