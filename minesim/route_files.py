"""Read the planar path (map x, y) of a recorded trajectory file: TUM, KITTI poses or CSV.

* TUM: ``t x y z qx qy qz qw`` per line, ``#`` comments; the path is (x, y).
* KITTI odometry poses: 12 numbers per line, the 3×4 matrix [R | t] row-major, of the
  left camera (x right, y down, z forward) in the first camera's frame. The ground plane
  is the camera's x–z plane: map x = t_x, map y = t_z. Seen from above (up = −y_cam),
  (x_cam, z_cam) is a right-handed pair (x × z = −y = up), so a left turn stays a left
  turn: driving along +z and turning towards −x (the camera's left) is, in the map,
  driving north and turning west.
* CSV: ``x,y`` per line (further columns ignored), an optional header line; with a
  header naming ``x`` and ``y`` columns, those columns are used.

The I/O edge of route building: :mod:`minesim.roadway.fit` does the geometry.
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from minesim.errors import MinesimError

FloatArray = NDArray[np.float64]
TrajectoryFormat = Literal["tum", "kitti", "csv"]


class RouteFileError(MinesimError, ValueError):
    """A trajectory file cannot be read; the message names the file and the line."""


def _numbers(path: Path, line_no: int, fields: list[str], expected: int, what: str) -> list[float]:
    if len(fields) < expected:
        raise RouteFileError(
            f"{path}: line {line_no}: expected {expected} numbers ({what}), got {len(fields)}"
        )
    try:
        values = [float(f) for f in fields[:expected]]
    except ValueError:
        raise RouteFileError(f"{path}: line {line_no}: not a number in {fields!r}") from None
    if not all(np.isfinite(values)):
        raise RouteFileError(f"{path}: line {line_no}: NaN or infinite value")
    return values


def _read_whitespace(path: Path, expected: int, what: str, columns: tuple[int, int]) -> FloatArray:
    rows = []
    for line_no, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
        text = line.strip()
        if not text or text.startswith("#"):
            continue
        values = _numbers(path, line_no, text.split(), expected, what)
        rows.append((values[columns[0]], values[columns[1]]))
    return np.array(rows, dtype=float).reshape(-1, 2)


def _read_csv(path: Path) -> FloatArray:
    with path.open(encoding="utf-8", newline="") as fh:
        lines = [row for row in csv.reader(fh) if row and any(c.strip() for c in row)]
    cols = (0, 1)
    first_data = 0
    if lines:
        head = [c.strip().lower() for c in lines[0]]
        try:
            [float(c) for c in head[:2]]
        except ValueError:  # a header line
            first_data = 1
            if "x" in head and "y" in head:
                cols = (head.index("x"), head.index("y"))
    rows = []
    for line_no, row in enumerate(lines[first_data:], start=first_data + 1):
        fields = [c.strip() for c in row]
        need = max(cols) + 1
        values = _numbers(path, line_no, fields, need, "x,y")
        rows.append((values[cols[0]], values[cols[1]]))
    return np.array(rows, dtype=float).reshape(-1, 2)


def read_trajectory_xy(path: str | Path, fmt: TrajectoryFormat) -> FloatArray:
    """The (n, 2) map-frame path of a trajectory file, in file order."""
    p = Path(path)
    try:
        if fmt == "tum":
            xy = _read_whitespace(p, 8, "TUM: t x y z qx qy qz qw", (1, 2))
        elif fmt == "kitti":
            # Row-major [R|t]: t_x is element 3, t_z element 11.
            xy = _read_whitespace(p, 12, "KITTI: 3x4 pose matrix, row-major", (3, 11))
        elif fmt == "csv":
            xy = _read_csv(p)
        else:
            raise RouteFileError(f"{p}: unknown trajectory format {fmt!r}")
    except OSError as err:
        raise RouteFileError(f"{p}: cannot read: {err.strerror or err}") from None
    except UnicodeDecodeError:
        raise RouteFileError(f"{p}: not a text file") from None
    if len(xy) < 2:
        raise RouteFileError(f"{p}: needs at least 2 poses, found {len(xy)}")
    return xy
