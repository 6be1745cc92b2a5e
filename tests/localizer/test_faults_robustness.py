"""Every method survives every fault's effect on its input streams (docs/faults.md).

A 250 m synthetic drive (fixes every 25 m, as signs give them) with each effect of the
simulator/localizer contract applied to the streams (localizer.testing.fault_effects), fed
to every method of localizer.pipeline.methods (the five and the five ablations) one
message at a time, as the online path does. For every method and effect:

* no exception, every estimate finite, confidence in [0, 1];
* where the screen has something to reject (duplicated, out-of-order, jittered stamps),
  the method counts it under the stream's reason and its status says "rejected";
* bounds where the method should cope:
  - effects that lose nothing the method needs (duplicates, out-of-order, jitter, an
    encoder dropout with the IMU still there, a 110 m stretch without fixes): every
    method's MaxAE within 0.5 m of its own clean run;
  - the paper's method and its fix-taking ablations recover: at the end of the drive
    (several good fixes after the fault) within 0.5 m of truth, 2 m for the persistent
    faults (gyro bias step, tyre swap), whose residual the scale/bias learning works off
    fix by fix;
  - the EKF and the particle filter are not moved by one wrong fix (a sign moved 6 m, a
    swapped identity 50 m away): MaxAE <= 1 m (the EKF's chi-square gate, the PF's
    likelihood of a far fix is flat over the cloud).
  What is NOT asserted because it does not hold (measured, docs/faults.md): once a fault
  has pushed the EKF or the particle filter off by more than their covariance allows, the
  chi-square gate (EKF) rejects every later fix and the PF's cloud no longer covers the
  truth: they stay off (an IMU dropout: ekf_fixes 2.5 m to the end; a 20 m locked-wheel
  skid: ~19 m). Ours follows a single wrong fix more than 2 m off (relocalization, by
  design: a kidnapped robot); in the pipeline the front end's 4 m jump gate stops it.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

from localizer.map import PriorMap
from localizer.pipeline.methods import ABLATIONS, METHODS, MethodSpec
from localizer.testing import fault_effects as fx
from localizer.testing.synthetic import SyntheticDriveParams, generate_corridor_drive
from localizer.types import ImuSample, OdometrySample

DRIVE = generate_corridor_drive(SyntheticDriveParams(length_m=250.0, fix_spacing_m=25.0),
                                np.random.default_rng(7))
PRIOR = PriorMap((), DRIVE.boundary, (), DRIVE.roadway)
SPECS: dict[str, MethodSpec] = {s.name: s for s in (*METHODS, *ABLATIONS)}
T0 = 20.0  # [s] most windows start here (at cruise speed, 5 m/s)


def _t_at(distance_m: float) -> float:
    return float(DRIVE.t_s[np.searchsorted(DRIVE.distance_m, distance_m)])


Effect = Callable[[list, np.random.Generator], list]
EFFECTS: dict[str, Effect] = {
    "clean": lambda ev, r: ev,
    "imu.dropout": lambda ev, r: fx.imu_dropout(ev, (T0, T0 + 5.0)),
    "imu.spikes": lambda ev, r: fx.imu_spikes(ev, (T0, T0 + 10.0), r, 0.05, 3.0, 30.0),
    "imu.spikes_beyond_full_scale": lambda ev, r: fx.imu_spikes(ev, (T0, T0 + 10.0), r, 0.05,
                                                                 50.0, 30.0),
    "imu.saturation": lambda ev, r: fx.imu_saturation(ev, (T0, T0 + 40.0), 0.02, 0.3),
    "imu.stuck_axis": lambda ev, r: fx.imu_stuck_axis(ev, (T0, T0 + 10.0)),
    "imu.bias_step": lambda ev, r: fx.imu_bias_step(ev, T0, 0.01, 0.1),
    "odometry.locked_wheel": lambda ev, r: fx.odometry_locked_wheel(ev, (_t_at(100.0),
                                                                         _t_at(120.0))),
    "odometry.encoder_dropout": lambda ev, r: fx.odometry_dropout(ev, (T0, T0 + 5.0)),
    "odometry.stuck": lambda ev, r: fx.odometry_stuck(ev, (T0, T0 + 10.0)),
    "odometry.wheel_radius": lambda ev, r: fx.odometry_wheel_radius(ev, T0, 1.05),
    "odometry.steering_offset": lambda ev, r: fx.odometry_steering_offset(ev, T0, 0.02),
    "time.jitter": lambda ev, r: fx.time_jitter(ev, r, 0.002),
    "time.duplicates": lambda ev, r: fx.time_duplicates(ev, r, 0.02),
    "time.out_of_order": lambda ev, r: fx.time_out_of_order(ev, r, 0.02),
    "time.gap": lambda ev, r: fx.time_gap(ev, (T0, T0 + 4.0)),
    "camera.blackout": lambda ev, r: fx.no_fixes(ev, (_t_at(60.0), _t_at(170.0))),
    "map.moved_sign": lambda ev, r: fx.moved_fix(ev, 4, 6.0),
    "map.swapped_texts": lambda ev, r: fx.swapped_fix(ev, 4, 6),
}
# reasons the screen must count for an effect (any method)
REJECTS = {
    "time.duplicates": {"imu duplicated stamp", "odometry duplicated stamp"},
    "time.out_of_order": {"imu out of order", "odometry out of order"},
    "time.jitter": {"odometry out of order"},
    "imu.spikes_beyond_full_scale": {"imu implausible yaw rate"},
}
HARMLESS = ("time.duplicates", "time.out_of_order", "time.jitter", "odometry.encoder_dropout",
            "camera.blackout")
PERSISTENT = ("imu.bias_step", "odometry.wheel_radius")
OURS_WITH_FIXES = ("ours", "ours_no_boundary", "ours_no_hd")


class _Result:
    def __init__(self, errors: np.ndarray, poses: np.ndarray, confidence: np.ndarray,
                 loc: object) -> None:
        self.errors, self.poses, self.confidence, self.loc = errors, poses, confidence, loc


_CACHE: dict[tuple[str, str], _Result] = {}
_EVENTS: dict[str, list] = {}


def _run(effect: str, method: str) -> _Result:
    key = (effect, method)
    if key not in _CACHE:
        if effect not in _EVENTS:
            _EVENTS[effect] = EFFECTS[effect](list(DRIVE.events(True)), np.random.default_rng(1))
        spec = SPECS[method]
        loc = spec.build(PRIOR)
        loc.reset(DRIVE.initial_fix())
        t, poses, conf = [], [], []
        for e in _EVENTS[effect]:
            if isinstance(e, ImuSample):
                loc.on_imu(e)
            elif isinstance(e, OdometrySample):
                loc.on_odometry(e)
                est = loc.estimate()
                t.append(e.t_s)
                poses.append((est.x_m, est.y_m, est.theta_rad))
                conf.append(est.confidence)
            elif spec.uses_fixes:
                loc.on_fix(e)
        ts, xy = np.asarray(t), np.asarray(poses)
        truth = np.column_stack([np.interp(ts, DRIVE.t_s, DRIVE.xy_m[:, k]) for k in (0, 1)])
        err = np.hypot(*(xy[:, :2] - truth).T)
        _CACHE[key] = _Result(err, xy, np.asarray(conf), loc)
    return _CACHE[key]


# The five methods meet every effect; the ablations (the paper's method with one part off,
# the same code path) meet the effects that reach each part, so the file stays affordable
# (each CAN run steps the network 5000 times).
ABLATION_EFFECTS = ("clean", "imu.dropout", "odometry.locked_wheel", "time.gap",
                    "time.out_of_order", "camera.blackout")
CASES = [(e, m.name) for e in EFFECTS for m in METHODS] + [
    (e, m.name) for e in ABLATION_EFFECTS for m in ABLATIONS]


@pytest.mark.parametrize(("effect", "method"), CASES)
def test_every_method_survives_every_fault_effect(effect: str, method: str) -> None:
    r = _run(effect, method)
    assert r.poses.size and np.isfinite(r.poses).all(), f"{method} NaN/inf under {effect}"
    assert np.isfinite(r.confidence).all()
    assert ((r.confidence >= 0.0) & (r.confidence <= 1.0)).all()
    est = r.loc.estimate()
    assert all(math.isfinite(v) for v in (est.x_m, est.y_m, est.theta_rad, est.confidence))
    want = REJECTS.get(effect, set())
    assert want <= set(r.loc.rejected), f"{method} {effect}: {dict(r.loc.rejected)}"
    if want:
        assert "rejected" in est.status
    if effect in HARMLESS:
        clean = _run("clean", method).errors.max()
        assert r.errors.max() <= clean + 0.5, (method, effect, r.errors.max(), clean)
    if method in OURS_WITH_FIXES:
        bound = 2.0 if effect in PERSISTENT else 0.5
        assert r.errors[-1] <= bound, (method, effect, r.errors[-1])
    if effect == "time.gap" and (method.startswith("ours") or method == "plain_can"):
        # the CAN bridges a gap at the last velocity: no worse than its clean run
        clean = _run("clean", method).errors.max()
        assert r.errors.max() <= clean + 0.5, (method, r.errors.max(), clean)
    if method in ("ekf_fixes", "particle_filter") and effect.startswith("map."):
        assert r.errors.max() <= 1.0, (method, effect, r.errors.max())
