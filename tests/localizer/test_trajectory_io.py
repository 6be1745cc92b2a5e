"""TUM trajectory files: exact round trip, and evo reads them."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from evo.tools import file_interface

from localizer.errors import DatasetError
from localizer.evaluation.metrics import PlanarTrajectory
from localizer.io.trajectory import read_tum_planar, write_tum


def _traj() -> PlanarTrajectory:
    t = np.arange(0.0, 10.0, 0.01)
    return PlanarTrajectory(t, np.cos(t) * 100.0 + 1234.5, np.sin(t) * 50.0, np.sin(t) * 3.0)


def test_round_trip_is_exact(tmp_path: Path) -> None:
    traj = _traj()
    read = read_tum_planar(write_tum(tmp_path / "a.tum", traj))
    np.testing.assert_array_equal(read.x_m, traj.x_m)
    np.testing.assert_array_equal(read.y_m, traj.y_m)
    np.testing.assert_allclose(read.theta_rad, traj.theta_rad, atol=1e-12)
    np.testing.assert_allclose(read.t_s, traj.t_s, atol=1e-9)


def test_evo_reads_the_file(tmp_path: Path) -> None:
    traj = _traj()
    evo_traj = file_interface.read_tum_trajectory_file(str(write_tum(tmp_path / "a.tum", traj)))
    np.testing.assert_allclose(evo_traj.positions_xyz[:, 0], traj.x_m)
    assert evo_traj.num_poses == len(traj)


def test_bad_file_is_a_clear_error(tmp_path: Path) -> None:
    bad = tmp_path / "bad.tum"
    bad.write_text("0.0 1.0 2.0\n")
    with pytest.raises(DatasetError, match="8 columns"):
        read_tum_planar(bad)
    with pytest.raises(DatasetError, match="no such"):
        read_tum_planar(tmp_path / "missing.tum")
