"""The pose-cell CAN core: exact motion, no drift, sub-cell inputs, re-centring, boundary."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely

from localizer.core.hd_cells import preferred_directions
from localizer.core.params import PoseCellParams
from localizer.core.pose_cells import BoundaryRaster, PoseCellNetwork
from localizer.errors import MapError
from localizer.types import DrivableBoundary, wrap_angle


def _corridor(half_width: float = 2.5, x0: float = -100.0, x1: float = 100.0) -> DrivableBoundary:
    xs = np.linspace(x0, x1, 201)
    return DrivableBoundary(np.column_stack((xs, np.full_like(xs, half_width))),
                            np.column_stack((xs, np.full_like(xs, -half_width))))


def _hd_at(phi: float) -> np.ndarray:
    return np.cos(phi - preferred_directions(64))


def test_reset_decodes_exactly_the_requested_sub_cell_pose() -> None:
    net = PoseCellNetwork(PoseCellParams())
    for pose in [(0.0, 0.0, 0.0), (1234.567, -89.012, 3.1), (-0.124, 0.126, -3.14159)]:
        net.reset(*pose)
        x, y, theta = net.pose()
        assert (x, y) == pytest.approx(pose[:2], abs=1e-12)
        assert wrap_angle(theta - pose[2]) == pytest.approx(0.0, abs=1e-12)


def test_free_network_does_not_drift() -> None:
    """Odd, symmetric kernels and a packet re-centred every step: rest means rest."""
    net = PoseCellNetwork(PoseCellParams())
    net.reset(5.37, -2.11, 0.77)
    for _ in range(1000):
        net.step(_hd_at(0.77))
    x, y, theta = net.pose()
    assert math.hypot(x - 5.37, y + 2.11) < 1e-9
    assert abs(wrap_angle(theta - 0.77)) < 1e-9
    assert net.packet_strength == pytest.approx(1.0, abs=0.05)


def test_translate_is_exact_over_many_sub_cell_steps_and_window_carries() -> None:
    rng = np.random.default_rng(3)
    net = PoseCellNetwork(PoseCellParams())
    net.reset(0.0, 0.0, 0.0)
    steps = rng.uniform(-0.07, 0.11, size=(5000, 3))
    offsets = set()
    for k, (dx, dy, dth) in enumerate(steps):
        net.translate(dx, dy, dth)
        offsets.add(net.window_offset)
        if k % 10 == 0:
            net.step()  # the network runs in between, as in the localizer
    total = steps.sum(axis=0)
    x, y, theta = net.pose()
    assert (x, y) == pytest.approx(total[:2], abs=1e-9)
    assert wrap_angle(theta - total[2]) == pytest.approx(0.0, abs=1e-9)
    assert len(offsets) > 100


def test_settle_pulls_the_packet_onto_a_sub_cell_fix() -> None:
    net = PoseCellNetwork(PoseCellParams())
    for offset in [(0.37, -0.11), (-0.61, 0.93), (1.3, 0.4)]:
        net.reset(10.0, 20.0, 0.5)
        target = (10.0 + offset[0], 20.0 + offset[1], 0.5)
        net.settle(target, _hd_at(0.5))
        x, y, _ = net.pose()
        assert math.hypot(x - target[0], y - target[1]) < 0.03


def test_recentring_after_a_pull_moves_the_window_not_the_estimate() -> None:
    """A fix pulls the packet across cells; re-centring must never make the estimate jump."""
    net = PoseCellNetwork(PoseCellParams())
    net.reset(3.0, 4.0, 1.0)
    start_offset = net.window_offset
    net.settle((4.3, 4.4, 1.0), _hd_at(1.0))
    assert net.window_offset != start_offset  # the window followed the packet
    poses = []
    for _ in range(20):  # no input: each step re-centres whatever offset is left
        net.step(_hd_at(1.0))
        poses.append(net.pose())
    poses = np.asarray(poses)
    assert np.hypot(*(poses[:, :2] - poses[0, :2]).T).max() < 1e-3


def test_boundary_pushes_a_packet_back_inside_and_leaves_an_inside_one_alone() -> None:
    net = PoseCellNetwork(PoseCellParams(), _corridor())
    net.reset(0.0, 2.6, 0.0)  # 10 cm outside the left wall
    for _ in range(50):
        net.step(_hd_at(0.0))
    assert net.pose()[1] < 2.5
    net.reset(0.0, 0.3, 0.0)  # well inside: the wall is out of the packet's reach
    for _ in range(200):
        net.step(_hd_at(0.0))
    assert net.pose()[1] == pytest.approx(0.3, abs=1e-6)


def test_heading_input_pulls_the_packet_toward_the_hd_direction_gently() -> None:
    net = PoseCellNetwork(PoseCellParams())
    net.reset(0.0, 0.0, 0.0)
    thetas = []
    for _ in range(100):
        net.step(_hd_at(0.1))
        thetas.append(net.pose()[2])
    thetas = np.asarray(thetas)
    assert (np.diff(thetas) > 0.0).all()  # smoothly, by sub-cell amounts (a cell is 10 deg)
    assert thetas[-1] > 0.01  # it moved toward 0.1 rad
    assert thetas.max() < 0.1  # without overshooting
    assert thetas[-1] < 0.08  # gently: a complementary filter, not a snap


def test_boundary_raster_matches_shapely_and_resamples_the_edge_at_sub_cell_offsets() -> None:
    square = DrivableBoundary(np.array([[0.0, 1.0], [1.0, 1.0]]) * 10.0,
                              np.array([[0.0, 0.0], [1.0, 0.0]]) * 10.0)
    raster = BoundaryRaster(square, 0.25, 96)
    out = raster.outside_fraction(-4, 8, 16, 0.0, 0.0)  # cells x = -1.0 .. 2.75, y = 2 .. 5.75
    xs = (np.arange(16) - 4) * 0.25
    ys = (np.arange(16) + 8) * 0.25
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    polygon = shapely.Polygon(square.polygon_xy_m())
    assert np.array_equal(out, (~shapely.contains_xy(polygon, gx, gy)).astype(float))
    # shift the window by +0.1 m in x: the cell now centred 0.1 m inside the wall is 60 % out
    shifted = raster.outside_fraction(-4, 8, 16, 0.1, 0.0)
    assert shifted[4, 5] == pytest.approx(0.6)  # x = 0.1: between node 0 (edge: out), 0.25 (in)


def test_boundary_that_encloses_nothing_is_a_map_error() -> None:
    edge = np.array([[0.0, 0.0], [10.0, 0.0]])
    line = DrivableBoundary(edge, edge.copy())
    with pytest.raises(MapError, match="enclose no area"):
        PoseCellNetwork(PoseCellParams(), line)


@pytest.mark.parametrize(
    ("field", "value"),
    [("cell_size_m", 0.0), ("n_xy", 15), ("k_b", -1.0), ("sigma_s", math.nan),
     ("resting_potential", 0.5), ("boundary_tile_cells", 20)],
)
def test_nonsense_parameters_are_rejected_by_name(field: str, value: float) -> None:
    with pytest.raises(ValueError, match=field):
        PoseCellParams(**{field: value})


def test_parameters_that_cannot_hold_a_packet_are_rejected() -> None:
    with pytest.raises(ValueError, match="does not sustain"):
        PoseCellNetwork(PoseCellParams(excitation_weight=0.05))
