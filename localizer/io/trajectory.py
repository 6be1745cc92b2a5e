"""TUM trajectory files (``t x y z qx qy qz qw``), readable by evo."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from localizer.errors import DatasetError
from localizer.evaluation.metrics import PlanarTrajectory


def write_tum(path: str | Path, trajectory: PlanarTrajectory, z_m: float = 0.0) -> Path:
    """Write a planar trajectory as TUM (temp name, then rename). Yaw becomes a z-quaternion."""
    path = Path(path)
    lines = ["# timestamp[s] x y z qx qy qz qw"]
    # Plain floats: repr of a numpy scalar is "np.float64(...)", which no TUM reader takes.
    for t, x, y, th in zip(
        trajectory.t_s.tolist(),
        trajectory.x_m.tolist(),
        trajectory.y_m.tolist(),
        trajectory.theta_rad.tolist(),
        strict=True,
    ):
        h = 0.5 * th
        lines.append(
            f"{t:.9f} {x!r} {y!r} {float(z_m)!r} 0.0 0.0 {math.sin(h)!r} {math.cos(h)!r}"
        )
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text("\n".join(lines) + "\n", encoding="utf-8")
    tmp.replace(path)
    return path


def read_tum_planar(path: str | Path) -> PlanarTrajectory:
    """Read a TUM file into a planar trajectory (x, y and the yaw of the quaternion); the
    rules of :func:`read_tum_stamped` (exact stamps, strictly increasing)."""
    return read_tum_stamped(path)[1]


def parse_stamp_ns(text: str) -> int:
    """A TUM time ``"sec[.frac]"`` as integer ns, exactly (no float): at most 9 decimals."""
    sec, dot, frac = text.partition(".")
    if (not sec.lstrip("-").isdigit() or (dot and not frac.isdigit()) or len(frac) > 9
            or sec.startswith("-")):
        raise ValueError(f"{text!r} is not a time in seconds with at most 9 decimals")
    return int(sec) * 1_000_000_000 + int(frac.ljust(9, "0") if frac else "0")


def read_tum_stamped(path: str | Path) -> tuple[np.ndarray, PlanarTrajectory]:
    """A TUM file's stamps as exact integer ns (int64, strictly increasing) and its planar
    trajectory (times: those ns / 1e9). DatasetError naming the file and line."""
    path = Path(path)
    if not path.is_file():
        raise DatasetError(f"{path}: no such trajectory file")
    stamps: list[int] = []
    rows: list[list[float]] = []
    for lineno, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        parts = line.split()
        if len(parts) != 8:
            raise DatasetError(f"{path}:{lineno}: TUM rows need 8 columns, got {len(parts)}")
        try:
            stamps.append(parse_stamp_ns(parts[0]))
            rows.append([float(v) for v in parts[1:]])
        except ValueError as err:
            raise DatasetError(f"{path}:{lineno}: {err}") from None
        if len(stamps) > 1 and stamps[-1] <= stamps[-2]:
            raise DatasetError(f"{path}:{lineno}: time not after the previous row's")
    if not rows:
        raise DatasetError(f"{path}: no trajectory rows")
    t_ns = np.asarray(stamps, dtype=np.int64)
    data = np.asarray(rows)
    qx, qy, qz, qw = data[:, 3], data[:, 4], data[:, 5], data[:, 6]
    yaw = np.arctan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    return t_ns, PlanarTrajectory(t_ns / 1e9, data[:, 0], data[:, 1], yaw)
