"""Figures of a localization run, as PNG (matplotlib's Agg canvas; no pyplot state).

Like the seed's Figures 2-7: trajectories over the roadway against truth, zooms on named
maneuvers, heading error and position error against distance travelled.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from localizer.evaluation.metrics import ErrorSeries, PlanarTrajectory
from localizer.types import DrivableBoundary

_COLOURS = (
    "tab:red",
    "tab:blue",
    "tab:orange",
    "tab:purple",
    "tab:green",
    "tab:brown",
    "tab:pink",
    "tab:olive",
    "tab:cyan",
)


@dataclass(frozen=True, slots=True)
class Zoom:
    """A named stretch to zoom on (e.g. "Fig. 3 segmented left turn") in map coordinates."""

    title: str
    x_range_m: tuple[float, float]
    y_range_m: tuple[float, float]


def _save(fig: Figure, path: Path) -> Path:
    FigureCanvasAgg(fig)
    tmp = path.with_name(path.name + ".tmp.png")
    fig.savefig(tmp, dpi=fig.dpi)
    tmp.replace(path)
    return path


def _draw_roadway(ax: Axes, boundary: DrivableBoundary | None) -> None:
    if boundary is None:
        return
    poly = boundary.polygon_xy_m()
    ax.fill(poly[:, 0], poly[:, 1], color="0.85", lw=0, zorder=0, label="roadway")


def plot_trajectories(
    path: Path,
    truth: PlanarTrajectory,
    estimates: Mapping[str, PlanarTrajectory],
    boundary: DrivableBoundary | None,
    zooms: Sequence[Zoom] = (),
    title: str = "",
) -> Path:
    """Fig. 2 style overview plus one panel per zoom (Figs. 3-5)."""
    n_zoom = len(zooms)
    fig = Figure(figsize=(16 if n_zoom else 11, 9), dpi=110)
    grid = fig.add_gridspec(
        max(n_zoom, 1), 2 if n_zoom else 1, width_ratios=[2.2, 1] if n_zoom else [1]
    )
    ax = fig.add_subplot(grid[:, 0])
    axes = [ax] + [fig.add_subplot(grid[i, 1]) for i in range(n_zoom)]
    for a in axes:
        _draw_roadway(a, boundary)
        a.plot(truth.x_m, truth.y_m, color="k", lw=1.6, label="ground truth", zorder=2)
        for colour, (name, est) in zip(_COLOURS, estimates.items(), strict=False):
            a.plot(est.x_m, est.y_m, color=colour, lw=1.0, label=name, zorder=3)
        a.set_aspect("equal", adjustable="datalim")
        a.grid(alpha=0.3)
    for a, zoom in zip(axes[1:], zooms, strict=True):
        a.set_xlim(*zoom.x_range_m)
        a.set_ylim(*zoom.y_range_m)
        a.set_aspect("equal", adjustable="box")  # both limits fixed: the box gives way
        a.set_title(zoom.title, fontsize=9)
        ax.add_patch(
            Rectangle(
                (zoom.x_range_m[0], zoom.y_range_m[0]),
                zoom.x_range_m[1] - zoom.x_range_m[0],
                zoom.y_range_m[1] - zoom.y_range_m[0],
                fill=False,
                lw=0.8,
                ec="k",
            )
        )
    ax.set_xlabel("x east [m] (map frame)")
    ax.set_ylabel("y north [m]")
    ax.set_title(title or "estimated trajectories vs ground truth")
    ax.legend(loc="best", fontsize=8)
    return _save(fig, path)


ERROR_AXIS_FLOOR = 1e-3  # [m] or [deg]: the bottom of the error plots' log axis


def plot_errors_vs_distance(
    path: Path, errors: Mapping[str, ErrorSeries], *, heading: bool, title: str = ""
) -> Path:
    """Fig. 6 (heading error [deg]) or Fig. 7 (position error [m]) against distance, on a
    log axis from ``ERROR_AXIS_FLOOR`` (1 mm, or 0.001 deg) up: errors below it (the exact
    start) sit on the axis."""
    fig = Figure(figsize=(11, 4.5), dpi=110)
    ax = fig.add_subplot()
    top = ERROR_AXIS_FLOOR
    for colour, (name, err) in zip(_COLOURS, errors.items(), strict=False):
        y = np.degrees(np.abs(err.heading_error_rad)) if heading else err.position_error_m
        ax.plot(err.distance_m, np.maximum(y, ERROR_AXIS_FLOOR), color=colour, lw=0.9,
                label=name)
        finite = y[np.isfinite(y)]
        if finite.size:
            top = max(top, float(finite.max()))
    ax.set_xlabel("distance travelled [m]")
    ax.set_ylabel("|heading error| [deg]" if heading else "position error [m]")
    ax.set_yscale("log")
    ax.set_ylim(ERROR_AXIS_FLOOR, 2.0 * top)
    ax.grid(alpha=0.3, which="both")
    ax.legend(loc="best", fontsize=8)
    ax.set_title(title or ("heading error" if heading else "position error"))
    return _save(fig, path)
