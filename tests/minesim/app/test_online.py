"""End to end: a simulated drive localized online by every method, the same data offline,
and the regression thresholds the project holds the methods to (scenarios/short.yaml)."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from localizer.io.trajectory import read_tum_planar
from localizer.perception.frontend import build_front_end
from localizer.pipeline.methods import select_methods
from localizer.pipeline.offline import localize_dataset
from minesim.app.online import drive_and_localize
from minesim.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[3]
SHORT = load_scenario(ROOT / "scenarios" / "short.yaml")


@pytest.fixture(scope="module")
def online(tmp_path_factory: pytest.TempPathFactory):
    base = tmp_path_factory.mktemp("pipeline")
    summary, result = drive_and_localize(
        SHORT, base / "online", select_methods(), build_front_end, record_dir=base / "dataset"
    )
    return base, summary, result


def test_every_output_is_written(online) -> None:
    base, summary, _ = online
    out = base / "online"
    assert summary.reached_end
    for name in ("ours", "dead_reckoning", "plain_can", "ekf_fixes", "particle_filter"):
        assert (out / "estimates" / f"{name}.tum").is_file()
    for name in ("metrics.json", "report.md", "trajectories.png", "heading_error.png",
                 "position_error.png", "estimates/groundtruth.tum", "map/landmarks.json"):
        assert (out / name).is_file(), name
    report = (out / "report.md").read_text()
    assert "MaxAE" in report and "Ours" in report


def test_regression_against_ground_truth(online) -> None:
    """Fixed thresholds on the short route (seed 7); a change that loses accuracy fails here."""
    _, _, result = online
    m = result.metrics
    assert m["ours"].max_ae_m <= 1.0 and m["ours"].mean_ae_m <= 0.5
    assert m["ours"].angle_mean_ae_deg <= 1.0
    assert m["ekf_fixes"].max_ae_m <= 1.0
    assert m["particle_filter"].max_ae_m <= 1.0
    for name, metrics in m.items():
        assert np.isfinite(metrics.max_ae_m), name


def test_offline_localization_of_the_recording_gives_the_same_estimates(online) -> None:
    base, _, _ = online
    localize_dataset(base / "dataset", base / "offline", select_methods(), build_front_end)
    for name in ("ours", "dead_reckoning", "ekf_fixes", "particle_filter"):
        a = read_tum_planar(base / "online" / "estimates" / f"{name}.tum")
        b = read_tum_planar(base / "offline" / "estimates" / f"{name}.tum")
        np.testing.assert_array_equal(a.t_s, b.t_s)
        np.testing.assert_array_equal(a.x_m, b.x_m)
        np.testing.assert_array_equal(a.theta_rad, b.theta_rad)


@pytest.fixture(scope="module")
def again(online):
    """A second drive of the same scenario, in one process, cut after 40 s, recorded for
    rerun: its estimates must be the first run's up to there (causal and deterministic)."""
    base = online[0]
    drive_and_localize(
        SHORT,
        base / "again",
        select_methods(),
        build_front_end,
        rerun_path=base / "again.rrd",
        max_sim_time_s=40.0,
        parallel=False,
    )
    return base


def test_two_runs_give_identical_estimates(again) -> None:
    for name in ("ours", "dead_reckoning", "plain_can", "ekf_fixes", "particle_filter"):
        full = read_tum_planar(again / "online" / "estimates" / f"{name}.tum")
        cut = read_tum_planar(again / "again" / "estimates" / f"{name}.tum")
        n = len(cut.t_s)
        assert 3000 < n < len(full.t_s), name  # 40 s of 100 Hz odometry, less than the drive
        np.testing.assert_array_equal(cut.t_s, full.t_s[:n])
        np.testing.assert_array_equal(cut.x_m, full.x_m[:n])
        np.testing.assert_array_equal(cut.y_m, full.y_m[:n])
        np.testing.assert_array_equal(cut.theta_rad, full.theta_rad[:n])


def test_rerun_recording_holds_map_truth_estimates_frames_and_can_activity(
    again, tmp_path: Path
) -> None:
    rrd = again / "again.rrd"
    assert rrd.is_file() and rrd.stat().st_size > 10_000
    rerun_cli = Path(sys.executable).with_name("rerun")  # ships with rerun-sdk
    env = {**os.environ, "XDG_CONFIG_HOME": str(tmp_path), "HOME": str(tmp_path)}
    printed = subprocess.run(
        [str(rerun_cli), "rrd", "print", str(rrd)],
        capture_output=True, text=True, timeout=120, env=env, check=True,
    ).stdout
    entities = set(re.findall(r" - (/\S+) - data columns", printed))
    for entity in ("/map/walls", "/map/signs", "/trajectories/truth", "/trajectories/ours",
                   "/trajectories/particle_filter", "/camera/image", "/camera/image/plates",
                   "/estimates/ours/now", "/can/activity_xy"):
        assert entity in entities, (entity, sorted(entities))
