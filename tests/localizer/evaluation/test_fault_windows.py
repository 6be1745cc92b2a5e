"""Fault-window figures (localizer.evaluation.faults) on hand-made trajectories whose
numbers can be checked by hand, and the injected list's validation."""

from __future__ import annotations

import numpy as np
import pytest

from localizer.evaluation.faults import fault_figures, parse_injected
from localizer.evaluation.metrics import PlanarTrajectory


def _truth() -> PlanarTrajectory:
    t = np.arange(0.0, 100.01, 0.5)  # 0..100 s at 2 Hz, along x at 1 m/s, heading 0
    return PlanarTrajectory(t, t.copy(), np.zeros_like(t), np.zeros_like(t))


def _estimate(lateral: np.ndarray, heading: np.ndarray | None = None) -> PlanarTrajectory:
    """The truth offset sideways by ``lateral`` [m] (so the position error is |lateral|)."""
    t = _truth().t_s
    return PlanarTrajectory(t, t.copy(), lateral, np.zeros_like(t) if heading is None
                            else heading)


def _entry(kind: str, t0: float | None, t1: float | None, **kw: object) -> dict:
    return {"kind": kind, "t_start_s": t0, "t_end_s": t1, "s_start_m": t0, "s_end_m": t1,
            "sign_id": None, "detail": {}, **kw}


def test_a_ramp_inside_the_window_and_its_recovery_by_hand() -> None:
    t = _truth().t_s
    # error 0.2 m, rising linearly to 3.2 m over the window 20-30 s, then falling back at
    # 1 m/s to 0.2 m (at 33 s) and staying there; heading error 2 deg inside the window
    err = np.full_like(t, 0.2)
    ramp = (t >= 20) & (t <= 30)
    err[ramp] = 0.2 + 0.3 * (t[ramp] - 20)
    fall = (t > 30) & (t < 33)
    err[fall] = 3.2 - (t[fall] - 30)
    heading = np.where(ramp, np.radians(2.0), 0.0)
    faults = parse_injected([_entry("imu.dropout", 20.0, 30.0)])
    [per_method] = fault_figures({"m": _estimate(err, heading)}, _truth(), faults)
    f = per_method["m"]
    assert f.error_at_start_m == pytest.approx(0.2)
    assert f.error_at_end_m == pytest.approx(3.2)
    assert f.inside_max_m == pytest.approx(3.2)
    # samples 20.0, 20.5, ..., 30.0 (21 of them, mean 1.7) plus both ends again
    assert f.inside_mean_m == pytest.approx((21 * 1.7 + 0.2 + 3.2) / 23)
    assert f.inside_heading_max_deg == pytest.approx(2.0)
    assert f.after_max_m == pytest.approx(2.7)  # at 30.5 s, the first sample after
    assert f.jump_m == pytest.approx(3.0)
    # threshold max(1 m, 1.5 x 0.2) = 1 m: first below at 32.5 s (0.7 m), stays: 2.5 s
    assert f.recover_s == pytest.approx(2.5)


def test_never_recovering_and_a_window_past_the_end() -> None:
    t = _truth().t_s
    err = np.where(t >= 40, 5.0, 0.5)  # steps up to 5 m at 40 s and stays
    faults = parse_injected([
        _entry("odometry.locked_wheel", 38.0, 45.0),  # starts at 0.5 m: threshold 1 m
        _entry("camera.blackout", 98.0, None),  # never ended: runs to the end
        _entry("map.removed_sign", None, None, sign_id=7),  # never reached
    ])
    figs = fault_figures({"m": _estimate(err)}, _truth(), faults)
    skid, black, unreached = (f["m"] for f in figs)
    assert skid.error_at_start_m == pytest.approx(0.5)
    assert skid.jump_m == pytest.approx(4.5)
    assert skid.after_max_m == pytest.approx(5.0)
    assert skid.recover_s is None  # 5 m to the end, never below 1 m
    assert black.after_max_m is None and black.recover_s is None
    assert black.inside_max_m == pytest.approx(5.0)
    assert unreached.inside_max_m is None and unreached.jump_m is None


def test_recovery_needs_five_seconds_below_the_threshold() -> None:
    t = _truth().t_s
    err = np.full_like(t, 0.3)
    err[(t >= 50) & (t <= 60)] = 4.0
    err[(t > 60) & (t < 64)] = 0.5  # below for 3.5 s ...
    err[(t >= 64) & (t < 65)] = 1.5  # ... then above again
    faults = parse_injected([_entry("time.gap", 50.0, 60.0)])
    [per] = fault_figures({"m": _estimate(err)}, _truth(), faults)
    # a window starting at 4 m: threshold max(1, 1.5 x 4) = 6 m, below at once: 0 s
    assert per["m"].error_at_start_m == pytest.approx(4.0)
    assert per["m"].recover_s == pytest.approx(0.0)
    faults = parse_injected([_entry("time.gap", 49.0, 60.0)])  # starts at 0.3 m: thr 1 m
    [per] = fault_figures({"m": _estimate(err)}, _truth(), faults)
    # below 1 m at 60.5-63.5 s (3 s, too short), above at 64-64.5 s, below from 65 s on
    assert per["m"].recover_s == pytest.approx(65.0 - 60.0)


def test_a_map_fault_reports_the_largest_rise_over_the_stretch() -> None:
    t = _truth().t_s
    err = np.full_like(t, 1.0)
    err[(t >= 10) & (t < 14)] = 0.4  # down to 0.4 m, then a jump to 1.6 m at the sign
    err[(t >= 14) & (t <= 20)] = 1.6
    faults = parse_injected([_entry("map.moved_sign", 5.0, 20.0, sign_id=3,
                                    detail={"along_m": 6.0})])
    [per] = fault_figures({"m": _estimate(err)}, _truth(), faults)
    assert per["m"].jump_m == pytest.approx(1.2)  # 1.6 - 0.4, not end minus start (0.6)


def test_the_injected_list_is_checked_by_entry_and_field() -> None:
    with pytest.raises(ValueError, match=r"injected\[0\]: kind"):
        parse_injected([{"kind": "weather.rain", "t_start_s": 1.0, "t_end_s": 2.0}])
    with pytest.raises(ValueError, match=r"injected\[1\] \(imu.dropout\): missing 't_end_s'"):
        parse_injected([_entry("imu.spikes", 1.0, 2.0), {"kind": "imu.dropout",
                                                        "t_start_s": 1.0}])
    with pytest.raises(ValueError, match=r"t_end_s 1\.0 is before t_start_s 2\.0"):
        parse_injected([_entry("imu.dropout", 2.0, 1.0)])
    with pytest.raises(ValueError, match="sign_id must be an integer"):
        parse_injected([_entry("map.moved_sign", 2.0, 3.0, sign_id="7")])
    assert parse_injected(None) == ()
