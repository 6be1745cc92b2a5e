"""The synthetic drive generator: seeded, kinematically consistent, map consistent."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely

from localizer.testing.synthetic import SyntheticDriveParams, generate_corridor_drive
from localizer.types import ImuSample, OdometrySample, PoseFix, wrap_angle


@pytest.fixture(scope="module")
def drive():
    return generate_corridor_drive(SyntheticDriveParams(length_m=400.0), np.random.default_rng(4))


def test_same_seed_same_drive_bit_for_bit(drive) -> None:
    again = generate_corridor_drive(SyntheticDriveParams(length_m=400.0), np.random.default_rng(4))
    assert np.array_equal(again.xy_m, drive.xy_m)
    assert again.imu == drive.imu and again.odometry == drive.odometry
    assert [f.x_m for f in again.fixes] == [f.x_m for f in drive.fixes]
    other = generate_corridor_drive(SyntheticDriveParams(length_m=400.0), np.random.default_rng(5))
    assert not np.array_equal(other.xy_m, drive.xy_m)


def test_truth_follows_bicycle_kinematics(drive) -> None:
    dt = np.diff(drive.t_s)
    step = np.diff(drive.xy_m, axis=0)
    mid = drive.heading_rad[:-1] + 0.5 * wrap_angle(np.diff(drive.heading_rad))
    along = step[:, 0] * np.cos(mid) + step[:, 1] * np.sin(mid)
    across = -step[:, 0] * np.sin(mid) + step[:, 1] * np.cos(mid)
    moving = along > 1e-3
    assert np.abs(across[moving]).max() < 1e-3 * along[moving].max()  # no side slip
    rate = wrap_angle(np.diff(drive.heading_rad)) / dt
    assert np.abs(rate - drive.yaw_rate_rad_s[1:]).max() < 0.01
    assert drive.distance_m[-1] == pytest.approx(400.0, abs=0.5)
    assert drive.speed_m_s[0] == 0.0 and drive.speed_m_s[-1] == 0.0


def test_roadway_map_contains_the_drive_and_fixes_are_spaced(drive) -> None:
    polygon = shapely.Polygon(drive.boundary.polygon_xy_m())
    assert polygon.is_valid
    assert shapely.contains_xy(polygon, drive.xy_m[:, 0], drive.xy_m[:, 1]).all()
    ref = drive.roadway
    centre_gap = shapely.distance(shapely.LineString(ref.xy_m),
                                  shapely.points(drive.xy_m[::100])).max()
    assert centre_gap < 0.5  # the vehicle wanders about the mapped centreline
    marks = [drive.distance_m[np.searchsorted(drive.t_s, f.t_s)] for f in drive.fixes]
    assert np.diff(marks) == pytest.approx(50.0, abs=0.2)
    assert (drive.fix_delivery_s - np.array([f.t_s for f in drive.fixes])) == pytest.approx(0.1)


def test_events_interleave_streams_in_delivery_order(drive) -> None:
    kinds, last_t = [], -math.inf
    for event in drive.events():
        kinds.append(type(event))
        if not isinstance(event, PoseFix):
            assert event.t_s >= last_t
            last_t = event.t_s
    assert kinds.count(ImuSample) == kinds.count(OdometrySample) == drive.t_s.shape[0]
    assert kinds.count(PoseFix) == len(drive.fixes)


def test_sensor_errors_are_present(drive) -> None:
    speed = np.array([o.speed_m_s for o in drive.odometry])
    moving = (drive.speed_m_s > 1.0) & ~drive.slipping
    assert np.median(speed[moving] / drive.speed_m_s[moving]) == pytest.approx(1.01, abs=2e-3)
    gyro = np.array([s.gyro_rad_s[2] for s in drive.imu])
    assert abs(np.mean(gyro[: 400] - drive.yaw_rate_rad_s[:400])) > 1e-5  # a turn-on bias


def test_nonsense_parameters_are_rejected_by_name() -> None:
    with pytest.raises(ValueError, match="turn_radius_m"):
        SyntheticDriveParams(turn_radius_m=(30.0, 10.0))
    with pytest.raises(ValueError, match="length_m"):
        SyntheticDriveParams(length_m=-1.0)
