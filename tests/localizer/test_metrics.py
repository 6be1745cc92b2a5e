"""Trajectory metrics: closed-form cases, and a cross-check of APE against evo."""

from __future__ import annotations

import numpy as np
import pytest
from evo.core import metrics as evo_metrics
from evo.core.trajectory import PoseTrajectory3D

from localizer.evaluation.metrics import (
    PlanarTrajectory,
    error_series,
    relative_drift_m,
    trajectory_metrics,
)


def _circle(n: int = 2001, radius: float = 50.0) -> PlanarTrajectory:
    t = np.linspace(0.0, 200.0, n)
    a = t / 200.0 * 2 * np.pi
    return PlanarTrajectory(t, radius * np.cos(a), radius * np.sin(a), a + np.pi / 2)


def test_constant_offset_gives_that_error_everywhere() -> None:
    truth = _circle()
    est = PlanarTrajectory(truth.t_s, truth.x_m + 0.3, truth.y_m - 0.4, truth.theta_rad + 0.01)
    m = trajectory_metrics(est, truth)
    for value in (m.min_ae_m, m.mean_ae_m, m.max_ae_m, m.rmse_m, m.p95_m):
        assert value == pytest.approx(0.5, abs=1e-9)
    assert m.angle_mean_ae_deg == pytest.approx(np.degrees(0.01), abs=1e-9)
    # A pure translation offset is not drift: the heading offset is, a little.
    assert m.rel_10m_mean_m == pytest.approx(10.0 * 0.01, rel=0.02)


def test_heading_error_wraps() -> None:
    truth = _circle()
    est = PlanarTrajectory(truth.t_s, truth.x_m, truth.y_m, truth.theta_rad + 2 * np.pi + 0.02)
    err = error_series(est, truth)
    assert np.allclose(err.heading_error_rad, 0.02)


def test_scale_drift_shows_in_relative_error() -> None:
    t = np.linspace(0.0, 100.0, 1001)
    truth = PlanarTrajectory(t, 5.0 * t, np.zeros_like(t), np.zeros_like(t))
    est = PlanarTrajectory(t, 5.0 * t * 1.01, np.zeros_like(t), np.zeros_like(t))
    r100 = relative_drift_m(est, truth, 100.0)
    assert np.allclose(r100, 1.0, atol=0.06)  # 1 % of 100 m (+ one sample of quantization)
    m = trajectory_metrics(est, truth)
    assert m.max_ae_m == pytest.approx(5.0, rel=1e-6)


def test_estimate_outside_truth_span_is_dropped() -> None:
    truth = _circle()
    t = np.linspace(-10.0, 210.0, 500)
    est = PlanarTrajectory(
        t, *(np.interp(t, truth.t_s, v) for v in (truth.x_m, truth.y_m, truth.theta_rad))
    )
    assert error_series(est, truth).t_s.min() >= 0.0


def test_ape_agrees_with_evo() -> None:

    rng = np.random.default_rng(4)
    truth = _circle()
    est = PlanarTrajectory(
        truth.t_s,
        truth.x_m + np.cumsum(rng.normal(0, 0.01, len(truth))),
        truth.y_m + np.cumsum(rng.normal(0, 0.01, len(truth))),
        truth.theta_rad + rng.normal(0, 0.01, len(truth)),
    )

    def to_evo(tr: PlanarTrajectory) -> PoseTrajectory3D:
        half = tr.theta_rad / 2
        quat_wxyz = np.column_stack([np.cos(half), 0 * half, 0 * half, np.sin(half)])
        xyz = np.column_stack([tr.x_m, tr.y_m, np.zeros(len(tr))])
        return PoseTrajectory3D(xyz, quat_wxyz, tr.t_s)

    ape = evo_metrics.APE(evo_metrics.PoseRelation.translation_part)
    ape.process_data((to_evo(truth), to_evo(est)))
    stats = ape.get_all_statistics()
    ours = trajectory_metrics(est, truth)
    assert ours.rmse_m == pytest.approx(stats["rmse"], rel=1e-9)
    assert ours.mean_ae_m == pytest.approx(stats["mean"], rel=1e-9)
    assert ours.max_ae_m == pytest.approx(stats["max"], rel=1e-9)
    assert ours.min_ae_m == pytest.approx(stats["min"], rel=1e-9)
