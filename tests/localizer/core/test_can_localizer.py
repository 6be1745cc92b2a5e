"""Behaviour of the streaming CAN localizer: the traps the anchor implementations fall into.

Each test drives ``CanLocalizer`` through its public protocol with synthetic, seeded inputs.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from localizer.core.can_localizer import CanLocalizer
from localizer.errors import InputError
from localizer.protocol import Localizer
from localizer.testing.scenes import drive_constant, feed, pose_fix
from localizer.testing.synthetic import SyntheticDriveParams, generate_corridor_drive
from localizer.types import (
    DrivableBoundary,
    ImuSample,
    OdometrySample,
    PoseFix,
    wrap_angle,
)

RATE_HZ = 100.0
DT = 1.0 / RATE_HZ


def test_follows_the_shared_localizer_protocol() -> None:
    assert isinstance(CanLocalizer(), Localizer)


@pytest.mark.parametrize("with_boundary", [False, True])
def test_zero_velocity_for_10000_steps_does_not_move_the_estimate(with_boundary: bool) -> None:
    start = (12.34, -56.78, 2.5)
    boundary = None
    if with_boundary:
        xs = np.linspace(-50.0, 50.0, 101)
        boundary = DrivableBoundary(np.column_stack((xs, np.full_like(xs, -54.0))),
                                    np.column_stack((xs, np.full_like(xs, -59.0))))
    loc = CanLocalizer(boundary=boundary)
    loc.reset(pose_fix(*start))
    last = drive_constant(loc, 0.0, 10_000, speed=0.0)[-1]
    assert math.hypot(last.x_m - start[0], last.y_m - start[1]) < 1e-3
    assert abs(math.degrees(wrap_angle(last.theta_rad - start[2]))) < 0.01


@pytest.mark.parametrize("speed", [0.1, 1.0, 5.0])
def test_straight_gain_is_one_at_any_speed(speed: float) -> None:
    heading = 0.4
    loc = CanLocalizer()
    loc.reset(pose_fix(10.3, -4.7, heading))
    last = drive_constant(loc, 0.0, 1000, speed)[-1]
    commanded = speed * 1000 * DT
    decoded = (last.x_m - 10.3) * math.cos(heading) + (last.y_m + 4.7) * math.sin(heading)
    assert decoded / commanded == pytest.approx(1.0, abs=0.01)
    # and nothing sideways or in heading
    lateral = -(last.x_m - 10.3) * math.sin(heading) + (last.y_m + 4.7) * math.cos(heading)
    assert abs(lateral) < 1e-3 * commanded
    assert abs(wrap_angle(last.theta_rad - heading)) < 1e-6


def test_constant_turn_rate_gain_is_one() -> None:
    speed, yaw_rate, heading = 2.0, 0.2, -1.0
    loc = CanLocalizer()
    loc.reset(pose_fix(0.0, 0.0, heading))
    last = drive_constant(loc, 0.0, 1000, speed, yaw_rate)[-1]
    turned = yaw_rate * 1000 * DT
    assert wrap_angle(last.theta_rad - heading) / wrap_angle(turned) == pytest.approx(1.0, abs=0.01)
    radius = speed / yaw_rate
    centre = (-radius * math.sin(heading), radius * math.cos(heading))
    expected = (centre[0] + radius * math.sin(heading + turned),
                centre[1] - radius * math.cos(heading + turned))
    chord = math.hypot(*expected)
    assert math.hypot(last.x_m, last.y_m) / chord == pytest.approx(1.0, abs=0.01)
    assert math.hypot(last.x_m - expected[0], last.y_m - expected[1]) < 0.01 * chord


def test_heading_wraps_through_pi_without_a_jump() -> None:
    speed, yaw_rate, heading = 1.0, 0.5, 3.0
    loc = CanLocalizer()
    loc.reset(pose_fix(0.0, 0.0, heading))
    estimates = drive_constant(loc, 0.0, 400, speed, yaw_rate)
    thetas = np.array([e.theta_rad for e in estimates])
    steps = wrap_angle(np.diff(thetas))
    assert (thetas < -3.0).any() and (thetas > 3.0).any()  # it did cross +-pi
    assert np.abs(steps).max() < 1.5 * yaw_rate * DT
    assert abs(wrap_angle(thetas[-1] - (heading + yaw_rate * 400 * DT))) < 1e-3


def test_estimate_is_unchanged_across_window_recentring() -> None:
    """At 1 m/s the window re-centres every 0.25 s; the estimate must stay on the line."""
    xs = np.linspace(-20.0, 80.0, 201)
    boundary = DrivableBoundary(np.column_stack((xs, np.full_like(xs, 2.5))),
                                np.column_stack((xs, np.full_like(xs, -2.5))))
    loc = CanLocalizer(boundary=boundary)
    loc.reset(pose_fix(0.1, 0.05, 0.0))
    # the speed is known from the first reading on
    first = drive_constant(loc, 0.0, 1, speed=1.0)[0]
    offsets = set()
    worst = 0.0
    for k in range(2, 2001):
        est = drive_constant(loc, (k - 1) * DT, 1, speed=1.0)[0]
        offsets.add(loc.network.window_offset)
        worst = max(worst, math.hypot(est.x_m - (first.x_m + (k - 1) * DT), est.y_m - 0.05))
    assert len(offsets) > 50  # many re-centrings happened
    assert worst < 1e-3


def _ideal_integration(times: np.ndarray, u: np.ndarray, start: tuple[float, float, float]):
    """Midpoint integration of u = (v_x, v_y, omega), each held over the interval it ends."""
    x, y, theta = start
    out = np.empty((times.shape[0], 2))
    out[0] = x, y
    for k in range(1, times.shape[0]):
        dt = times[k] - times[k - 1]
        v_x, v_y, omega = u[k]
        mid = theta + 0.5 * omega * dt
        x += (v_x * math.cos(mid) - v_y * math.sin(mid)) * dt
        y += (v_x * math.sin(mid) + v_y * math.cos(mid)) * dt
        theta += omega * dt
        out[k] = x, y
    return out


def test_network_adds_no_drift_over_2_km_of_noisy_input() -> None:
    params = SyntheticDriveParams(cruise_speed_m_s=8.0, lateral_accel_m_s2=1.5, fix_spacing_m=0.0,
                                  standstill_s=1.0)
    drive = generate_corridor_drive(params, np.random.default_rng(11))
    loc = CanLocalizer()  # no map: boundary and roadway terms off
    start = drive.initial_fix()
    loc.reset(start)
    times, u, est = [start.t_s], [(0.0, 0.0, 0.0)], [(start.x_m, start.y_m)]
    for sample in drive.events(with_fixes=False):
        if isinstance(sample, ImuSample):
            loc.on_imu(sample)
        else:
            loc.on_odometry(sample)
        v = loc.velocity
        times.append(sample.t_s)
        u.append((v.v_x_m_s, v.v_y_m_s, v.omega_rad_s))
        e = loc.estimate()
        est.append((e.x_m, e.y_m))
    ideal = _ideal_integration(np.asarray(times), np.asarray(u), (start.x_m, start.y_m,
                                                                  start.theta_rad))
    gap = np.hypot(*(np.asarray(est) - ideal).T)
    travelled = np.repeat(drive.distance_m, 2)
    travelled = np.concatenate(([0.0], travelled))
    assert drive.distance_m[-1] > 1990.0
    assert (gap <= 0.005 * travelled + 1e-3).all()
    # the dead reckoning itself does drift (noisy inputs): the comparison is not vacuous
    truth_gap = math.hypot(est[-1][0] - drive.xy_m[-1, 0], est[-1][1] - drive.xy_m[-1, 1])
    assert truth_gap > 1.0


def _corridor_run(heading_error_deg: float, with_boundary: bool) -> np.ndarray:
    xs = np.linspace(-50.0, 400.0, 451)
    boundary = DrivableBoundary(np.column_stack((xs, np.full_like(xs, 2.5))),
                                np.column_stack((xs, np.full_like(xs, -2.5))))
    loc = CanLocalizer(boundary=boundary if with_boundary else None)
    loc.reset(pose_fix(0.0, 0.0, math.radians(heading_error_deg)))  # the odometry heads sideways
    return np.array([(e.x_m, e.y_m) for e in drive_constant(loc, 0.0, 3000, speed=5.0)])


def test_boundary_keeps_the_packet_inside_a_5_m_corridor() -> None:
    free = _corridor_run(3.0, with_boundary=False)
    assert free[:, 1].max() > 5.0  # without the term the estimate leaves the roadway
    kept = _corridor_run(3.0, with_boundary=True)
    assert kept[:, 1].max() <= 2.5
    assert kept[-1, 0] > 140.0  # still moving along the roadway


def test_a_single_fix_pulls_the_estimate_to_within_two_sigma_s() -> None:
    loc = CanLocalizer()
    loc.reset(pose_fix(0.0, 0.0, 0.0, sigma_xy=1.0, sigma_theta=0.05))  # an uncertain start
    drive_constant(loc, 0.0, 100, speed=0.0)
    fix = pose_fix(1.2, 0.9, 0.0, t=1.0)
    assert loc.on_fix(fix)
    est = loc.estimate()
    sigma_s = loc.params.pose_cells.sigma_s
    distance = math.hypot(est.x_m - fix.x_m, est.y_m - fix.y_m)
    assert distance < 2.0 * sigma_s
    assert distance < 0.05  # the fix is far more certain than the start: it wins outright
    assert "relocalized" not in est.status


def test_a_fix_30_m_away_relocalizes_instead_of_being_ignored() -> None:
    loc = CanLocalizer()
    loc.reset(pose_fix(0.0, 0.0, 0.0))
    drive_constant(loc, 0.0, 100, speed=1.0)
    assert loc.on_fix(pose_fix(30.0, -2.0, 0.3, t=1.0, source="S1-05"))
    est = loc.estimate()
    assert math.hypot(est.x_m - 30.0, est.y_m + 2.0) < 0.01
    assert abs(wrap_angle(est.theta_rad - 0.3)) < 1e-6
    assert "relocalized" in est.status and "S1-05" in est.status
    # and it carries on from there
    last = drive_constant(loc, 1.0, 100, speed=1.0)[-1]
    assert last.x_m == pytest.approx(30.0 + math.cos(0.3), abs=0.01)
    assert last.y_m == pytest.approx(-2.0 + math.sin(0.3), abs=0.01)


@pytest.fixture(scope="module")
def corridor_run() -> dict[str, object]:
    """The 2 km corridor: gyro bias, 1 % wheel scale error, slip bursts, 5 cm fixes / 50 m."""
    drive = generate_corridor_drive(SyntheticDriveParams(), np.random.default_rng(1))
    loc = CanLocalizer(boundary=drive.boundary, roadway=drive.roadway)
    loc.reset(drive.initial_fix())
    est = [(e.x_m, e.y_m, e.theta_rad, e.confidence) for e in feed(loc, drive.events())]
    return {"drive": drive, "loc": loc, "est": np.asarray(est)}


def test_corridor_with_fixes_every_50_m_meets_the_accuracy_targets(corridor_run) -> None:
    drive, est = corridor_run["drive"], corridor_run["est"]
    assert drive.distance_m[-1] > 1990.0 and drive.slipping.any()
    position_error = np.hypot(*(est[:, :2] - drive.xy_m).T)
    heading_error = np.abs(wrap_angle(est[:, 2] - drive.heading_rad))
    assert position_error.max() <= 0.6
    assert math.degrees(heading_error.mean()) <= 0.3
    assert np.isfinite(est).all() and ((est[:, 3] >= 0.0) & (est[:, 3] <= 1.0)).all()


def test_corridor_run_learns_the_wheel_scale(corridor_run) -> None:
    true_scale = 1.0 / (1.0 + SyntheticDriveParams().wheel_scale_error)
    assert corridor_run["loc"].odometry_scale == pytest.approx(true_scale, rel=0.002)


def test_runs_are_deterministic() -> None:
    params = SyntheticDriveParams(length_m=150.0, fix_spacing_m=30.0)
    runs = []
    for _ in range(2):
        drive = generate_corridor_drive(params, np.random.default_rng(5))
        loc = CanLocalizer(boundary=drive.boundary, roadway=drive.roadway)
        loc.reset(drive.initial_fix())
        out = [(e.x_m, e.y_m, e.theta_rad, e.confidence) for e in feed(loc, drive.events())]
        runs.append(np.asarray(out))
    assert np.array_equal(runs[0], runs[1])


def test_bad_inputs_are_rejected_counted_and_reported_never_raised() -> None:
    loc = CanLocalizer()
    assert not loc.on_imu(ImuSample(0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 9.81)))  # before reset
    loc.reset(pose_fix(1.0, 2.0, 0.5))
    drive_constant(loc, 0.0, 300, speed=1.0)
    before = loc.estimate()
    nan = float("nan")
    assert not loc.on_imu(ImuSample(2.9, (0.0, 0.0, 0.0), (0.0, 0.0, 9.81)))  # out of order
    assert not loc.on_odometry(OdometrySample(3.1, nan, 0.0))
    assert not loc.on_odometry(OdometrySample(3.1, 1.0, math.inf))
    assert not loc.on_odometry(OdometrySample(3.1, 1.0, 1.56))  # tan() explodes
    assert not loc.on_odometry(OdometrySample(3.1, 3e5, 0.0))  # no vehicle drives that fast
    assert not loc.on_imu(ImuSample(3.1, (0.0, nan, 0.0), (0.0, 0.0, 9.81)))
    assert not loc.on_fix(pose_fix(nan, 0.0, 0.0, t=2.9))
    assert not loc.on_fix(PoseFix(2.9, 1.0, 2.0, 0.5, covariance=np.zeros((3, 3))))
    assert not loc.on_fix(pose_fix(1.0, 2.0, 0.5, t=0.5))  # older than the 2 s history
    assert not loc.on_fix(None)  # "no fix" is not a rejection
    after = loc.estimate()
    assert (after.x_m, after.y_m, after.theta_rad) == (before.x_m, before.y_m, before.theta_rad)
    assert sum(loc.rejected.values()) == 9
    assert "rejected 9 inputs" in after.status and "imu out of order x1" in after.status
    assert loc.rejected["fix stale"] == 1 and loc.rejected["odometry non-finite"] == 2
    assert all(math.isfinite(v) for v in (after.x_m, after.y_m, after.theta_rad, after.confidence))
    # a fix older than the previous one is out of order
    assert loc.on_fix(pose_fix(after.x_m, after.y_m, after.theta_rad, t=2.95))
    assert not loc.on_fix(pose_fix(after.x_m, after.y_m, after.theta_rad, t=2.90))
    assert loc.rejected["fix out of order"] == 1


def test_an_outlier_fix_is_gated_and_a_far_one_relocalizes() -> None:
    loc = CanLocalizer()
    loc.reset(pose_fix(0.0, 0.0, 0.0))
    drive_constant(loc, 0.0, 300, speed=1.0)
    est = loc.estimate()
    # 1 m off with a 5 cm sigma after 3 m of odometry: a bad read, not used.
    assert not loc.on_fix(pose_fix(est.x_m + 1.0, est.y_m, est.theta_rad, t=2.95))
    assert loc.rejected["fix gated (chi-square)"] == 1
    assert loc.estimate().x_m == pytest.approx(est.x_m, abs=1e-9)
    # Beyond the relocalization distance the fix is believed (the vehicle was moved).
    assert loc.on_fix(pose_fix(est.x_m + 30.0, est.y_m, est.theta_rad, t=2.96))
    assert loc.estimate().x_m == pytest.approx(est.x_m + 30.0, abs=0.05)


def test_reset_rejects_a_non_finite_start() -> None:
    with pytest.raises(ValueError, match="not a finite 3-DoF pose"):
        CanLocalizer().reset(pose_fix(float("nan"), 0.0, 0.0))


def test_estimate_before_reset_is_finite_and_says_why() -> None:
    est = CanLocalizer().estimate()
    assert est.confidence == 0.0 and "not initialised" in est.status
    assert all(math.isfinite(v) for v in (est.x_m, est.y_m, est.theta_rad))


def test_a_fix_across_the_track_corrects_the_heading_it_implies() -> None:
    # A gyro bias the fusion does not know (0.05 deg/s) turns the estimate while it drives
    # 50 m straight (tenths of a degree, decimetres across the track). A fix with a precise
    # position and an uninformative heading (20 deg) must still correct the heading: the
    # cross-track error is what the growing heading error did, and the dead-reckoning
    # covariance correlates the two.
    heading, bias, speed = 0.3, math.radians(0.05), 5.0
    loc = CanLocalizer()
    loc.reset(pose_fix(0.0, 0.0, heading, sigma_theta=math.radians(0.1)))
    steps = 1000
    drive_constant(loc, 0.0, steps, speed, gyro_bias=bias)
    x, y = speed * steps * DT * math.cos(heading), speed * steps * DT * math.sin(heading)
    before = abs(wrap_angle(loc.estimate().theta_rad - heading))
    assert before > math.radians(0.3)
    assert loc.on_fix(pose_fix(x, y, heading, t=steps * DT, sigma_theta=math.radians(20.0)))
    after = loc.estimate()
    assert math.hypot(after.x_m - x, after.y_m - y) < 0.02
    remaining = abs(wrap_angle(after.theta_rad - heading))
    assert remaining < 0.1 * before, math.degrees(remaining)


def test_fixes_teach_the_gyro_bias_while_driving() -> None:
    # The vehicle never stands still, so the fusion cannot learn the gyro bias (0.02 deg/s)
    # itself; fixes every 10 m (position 5 cm, heading 1 deg) must teach it, so that the
    # heading between fixes stops drifting.
    heading, bias, speed = -0.7, math.radians(0.02), 5.0
    loc = CanLocalizer()
    loc.reset(pose_fix(0.0, 0.0, heading, sigma_theta=math.radians(0.1)))
    drift_before_last_fix = math.nan
    for k in range(1, 120 * int(RATE_HZ) + 1):
        t = k * DT
        assert loc.on_imu(ImuSample(t, (0.0, 0.0, bias), (0.0, 0.0, 9.81)))
        assert loc.on_odometry(OdometrySample(t, speed, 0.0))
        if k % 200 == 0:
            drift_before_last_fix = wrap_angle(loc.estimate().theta_rad - heading)
            d = speed * t
            assert loc.on_fix(pose_fix(d * math.cos(heading), d * math.sin(heading), heading, t=t,
                                   sigma_theta=math.radians(1.0)))
    assert loc.gyro_bias_rad_s == pytest.approx(bias, rel=0.05)
    # 2 s of driving since the fix before: 0.04 deg (2 s x 0.02 deg/s) with the bias unknown
    assert abs(math.degrees(drift_before_last_fix)) < 0.002


def test_a_precise_fix_heading_lands_although_the_hd_cells_point_elsewhere() -> None:
    # 20 s with a gyro bias the fusion does not know turn the estimate (and the HD
    # population, which follows it) about half a degree off; a fix whose heading is known
    # to 0.01 deg must put the heading there, not part way.
    heading, bias, speed = 0.2, math.radians(0.03), 5.0
    loc = CanLocalizer()
    loc.reset(pose_fix(0.0, 0.0, heading, sigma_theta=math.radians(0.01)))
    steps = 2000
    drive_constant(loc, 0.0, steps, speed, gyro_bias=bias)
    before = wrap_angle(loc.estimate().theta_rad - heading)
    assert math.degrees(before) > 0.4
    d = speed * steps * DT
    assert loc.on_fix(pose_fix(d * math.cos(heading), d * math.sin(heading), heading,
                           t=steps * DT, sigma_xy=0.02, sigma_theta=math.radians(0.01)))
    after = wrap_angle(loc.estimate().theta_rad - heading)
    assert abs(math.degrees(after)) < 0.003


def test_standing_still_after_a_fix_keeps_the_confidence() -> None:
    # A bias error turns the heading only while driving, so standing still 100 s after
    # 14 m of driving must not make the estimate less certain.
    loc = CanLocalizer()
    loc.reset(pose_fix(0.0, 0.0, 0.0))
    for k in range(1, 401):  # 5 m/s, braking at 2 m/s² after 1.5 s: 10 m
        t = k * DT
        speed = max(0.0, 5.0 - 2.0 * max(0.0, t - 1.5))
        braking = -2.0 if 0.0 < speed < 5.0 else 0.0
        assert loc.on_imu(ImuSample(t, (0.0, 0.0, 0.0), (braking, 0.0, 9.81)))
        assert loc.on_odometry(OdometrySample(t, speed, 0.0))
    stopped = loc.estimate()
    assert stopped.x_m == pytest.approx(13.75, abs=0.1)
    later = drive_constant(loc, 4.0, 10_000, speed=0.0)[-1]
    assert later.x_m == pytest.approx(stopped.x_m, abs=0.01)
    assert later.confidence >= 0.95 * stopped.confidence


def test_fixes_do_not_unlearn_a_bias_learned_at_standstill() -> None:
    # Standing 60 s lets the fusion learn the gyro bias well (the bicycle model pins the
    # yaw rate to 0); fixes with ordinary heading noise must not move it far from there.
    bias = math.radians(0.05)
    loc = CanLocalizer()
    loc.reset(pose_fix(0.0, 0.0, 0.0))
    drive_constant(loc, 0.0, 6000, 0.0, gyro_bias=bias)
    learned = loc.gyro_bias_rad_s
    assert learned == pytest.approx(bias, rel=0.05)
    rng = np.random.default_rng(2)
    distance = 0.0
    for k in range(6001, 6001 + 2000):  # off at 2 m/s² to 5 m/s, a fix every second
        t = k * DT
        speed = min(5.0, 2.0 * (t - 60.0))
        distance += speed * DT
        accel = 2.0 if speed < 5.0 else 0.0
        assert loc.on_imu(ImuSample(t, (0.0, 0.0, bias), (accel, 0.0, 9.81)))
        assert loc.on_odometry(OdometrySample(t, speed, 0.0))
        if k % 100 == 0:
            assert loc.on_fix(pose_fix(distance + rng.normal(0.0, 0.1), rng.normal(0.0, 0.1),
                                   rng.normal(0.0, math.radians(1.0)), t=t, sigma_xy=0.1,
                                   sigma_theta=math.radians(1.0)))
    assert "relocalized" not in loc.estimate().status
    assert abs(loc.gyro_bias_rad_s - bias) < 0.1 * bias


def test_a_fix_whose_covariance_is_not_positive_definite_is_rejected() -> None:
    # Positive variances but a correlation above 1: no covariance at all. Used in the
    # Kalman gain it would make the posterior indefinite (confidence above 1, a chi-square
    # below 0 that passes any fix); it is rejected and counted instead.
    loc = CanLocalizer()
    loc.reset(pose_fix(0.0, 0.0, 0.0))
    drive_constant(loc, 0.0, 100, speed=5.0)
    cov = np.array([[0.04, 0.06, 0.0], [0.06, 0.04, 0.0], [0.0, 0.0, 1e-4]])
    before = loc.estimate()
    assert not loc.on_fix(PoseFix(1.0, 5.3, 0.2, 0.0, covariance=cov))
    after = loc.estimate()
    assert loc.rejected["fix bad covariance"] == 1 and "fix bad covariance" in after.status
    assert (after.x_m, after.y_m) == (before.x_m, before.y_m)
    assert 0.0 <= after.confidence <= 1.0
    with pytest.raises(InputError):
        loc.reset(PoseFix(0.0, 0.0, 0.0, 0.0, covariance=cov))


def test_the_scale_is_learned_past_a_pnp_range_bias() -> None:
    # Signs every 20 m, each giving a fix per frame (10 Hz) from 12 m out to 3 m; PnP
    # reads ranges 1 % long, so every fix lies 1 % of its range short of the truth. Fixes
    # 10 m apart are then mostly a sign's last (close) and the next one's first (far):
    # chords between them would come out short and teach a scale that is too low.
    wheels_read = 0.99  # the wheels read 1 % short: the true scale is 1 / 0.99
    speed, plate_spacing, range_bias = 5.0, 20.0, 0.01
    loc = CanLocalizer()
    loc.reset(pose_fix(0.0, 0.0, 0.0))
    for k in range(1, 60 * int(RATE_HZ) + 1):
        t = k * DT
        loc.on_imu(ImuSample(t, (0.0, 0.0, 0.0), (0.0, 0.0, 9.81)))
        loc.on_odometry(OdometrySample(t, speed * wheels_read, 0.0))
        x = speed * t
        to_plate = plate_spacing - x % plate_spacing
        if k % 10 == 0 and 3.0 <= to_plate <= 12.0:
            loc.on_fix(pose_fix(x - range_bias * to_plate, 0.0, 0.0, t=t, sigma_xy=0.1))
    assert loc.odometry_scale == pytest.approx(1.0 / wheels_read, abs=5e-4)
