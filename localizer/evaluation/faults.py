"""Fault-window figures: how a method's error behaves inside and after each injected fault.

Pure numpy. Input: an estimate, the truth, and the ``faults.injected`` list of a
dataset's meta.yaml (the simulator/localizer contract of docs/faults.md: one entry per
fault instance with ``kind``, ``t_start_s``, ``t_end_s``, ``s_start_m``, ``s_end_m``,
``sign_id``, ``detail``). Per instance, from the position error e(t) and the absolute
heading error h(t) of :func:`localizer.evaluation.metrics.error_series` (at the estimate's
stamps, 100 Hz; a value at a given time is linearly interpolated between them):

* **inside** the window [t_start, t_end]: max and mean of e and h over the estimate
  samples in the window together with e and h interpolated at both ends (so a window with
  no estimate inside, as an odometry dropout or a time gap gives, still has figures);
* **after**: max of e and h over (t_end, t_end + ``AFTER_S``] (30 s: about 150 m at the
  paper route's 5 m/s, several signs; a duration, because the faults are timed and a
  stopped vehicle travels no distance);
* **jump**: e(t_end) - e(t_start); for map and plate faults (``map.*``, ``plates.*``,
  whose window is the stretch where that sign can be read) the largest increase of the
  error over the stretch, max over t1 <= t2 of e(t2) - e(t1);
* **time to recover** [s after t_end]: the first time t >= t_end from which e stays below
  max(``RECOVER_FLOOR_M``, ``RECOVER_FACTOR`` x e(t_start)) (1 m, 1.5) for ``HOLD_S``
  (5 s) of estimate samples; 0 if it is already below at t_end and stays; ``None`` if it
  never does (including when less than 5 s of data follow).

A fault never reached (``t_start_s`` null) has no figures; one never ended (``t_end_s``
null) runs to the end of the data and has no "after" or recovery.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from localizer.evaluation.metrics import ErrorSeries, PlanarTrajectory, error_series

AFTER_S = 30.0  # [s] the span after a window whose max error is reported
RECOVER_FLOOR_M = 1.0  # [m] recovered: back below max(this, factor x error at the start)
RECOVER_FACTOR = 1.5
HOLD_S = 5.0  # [s] ... and staying below for this long
GROUPS = ("map", "plates", "camera", "imu", "odometry", "time")
_STRETCH_GROUPS = ("map", "plates")  # faults of a sign: window = the sign's readable stretch


@dataclass(frozen=True, slots=True)
class InjectedFault:
    """One entry of meta.yaml's ``faults.injected`` (the contract), checked."""

    kind: str
    t_start_s: float | None
    t_end_s: float | None
    s_start_m: float | None = None
    s_end_m: float | None = None
    sign_id: int | None = None
    detail: Mapping[str, Any] | None = None

    @property
    def group(self) -> str:
        return self.kind.split(".", 1)[0]

    def where(self) -> str:
        """A short human description of where the fault is."""
        parts = []
        if self.sign_id is not None:
            parts.append(f"sign {self.sign_id}")
        if self.s_start_m is not None:
            same = self.s_end_m is None or self.s_end_m == self.s_start_m
            parts.append(f"s = {self.s_start_m:.0f} m" if same
                         else f"s = {self.s_start_m:.0f}-{self.s_end_m:.0f} m")
        if self.t_start_s is None:
            parts.append("not reached")
        else:
            end = "end" if self.t_end_s is None else f"{self.t_end_s:.1f}"
            parts.append(f"t = {self.t_start_s:.1f}-{end} s")
        return ", ".join(parts)


@dataclass(frozen=True, slots=True)
class FaultWindowFigures:
    """One method's figures for one fault instance (metres, degrees, seconds); ``None``
    where the window was not reached or has no data."""

    error_at_start_m: float | None
    error_at_end_m: float | None
    inside_max_m: float | None
    inside_mean_m: float | None
    inside_heading_max_deg: float | None
    inside_heading_mean_deg: float | None
    after_max_m: float | None
    after_heading_max_deg: float | None
    jump_m: float | None
    recover_s: float | None

    def as_dict(self) -> dict[str, float | None]:
        return asdict(self)


_EMPTY = FaultWindowFigures(None, None, None, None, None, None, None, None, None, None)


def _number(entry: Mapping[str, Any], key: str, where: str, *, required: bool) -> float | None:
    if key not in entry:
        if required:
            raise ValueError(f"{where}: missing {key!r}")
        return None
    value = entry[key]
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ValueError(f"{where}: {key} must be a finite number or null, got {value!r}")
    return float(value)


def parse_injected(entries: Sequence[Mapping[str, Any]] | None) -> tuple[InjectedFault, ...]:
    """The contract's ``faults.injected`` list as :class:`InjectedFault` s. ValueError
    naming the entry and the field on anything malformed."""
    if entries is None:
        return ()
    if not isinstance(entries, Sequence) or isinstance(entries, str | bytes):
        raise ValueError(f"faults.injected must be a list, got {type(entries).__name__}")
    out = []
    for i, entry in enumerate(entries):
        where = f"faults.injected[{i}]"
        if not isinstance(entry, Mapping):
            raise ValueError(f"{where}: expected a mapping, got {type(entry).__name__}")
        kind = entry.get("kind")
        if not isinstance(kind, str) or "." not in kind or kind.split(".", 1)[0] not in GROUPS:
            raise ValueError(f"{where}: kind must be '<group>.<name>' with group in"
                             f" {'|'.join(GROUPS)}, got {kind!r}")
        where = f"{where} ({kind})"
        t0 = _number(entry, "t_start_s", where, required=True)
        t1 = _number(entry, "t_end_s", where, required=True)
        if t0 is not None and t1 is not None and t1 < t0:
            raise ValueError(f"{where}: t_end_s {t1} is before t_start_s {t0}")
        sign = entry.get("sign_id")
        if sign is not None and (isinstance(sign, bool) or not isinstance(sign, int)):
            raise ValueError(f"{where}: sign_id must be an integer or null, got {sign!r}")
        detail = entry.get("detail")
        if detail is not None and not isinstance(detail, Mapping):
            raise ValueError(f"{where}: detail must be a mapping, got {detail!r}")
        out.append(InjectedFault(
            kind, t0, t1, _number(entry, "s_start_m", where, required=False),
            _number(entry, "s_end_m", where, required=False), sign,
            dict(detail) if detail is not None else None,
        ))
    return tuple(out)


def _largest_rise(e: np.ndarray) -> float:
    """max over i <= j of e[j] - e[i] (0 for a non-increasing series)."""
    return float(np.max(e - np.minimum.accumulate(e))) if e.size else 0.0


def _recovery(t: np.ndarray, e: np.ndarray, t_end: float, threshold: float) -> float | None:
    """Seconds after ``t_end`` from which e stays below ``threshold`` for HOLD_S."""
    sel = t >= t_end
    ts, es = t[sel], e[sel]
    if ts.size == 0:
        return None
    below = es < threshold
    # start of the run of "below" each sample belongs to (a run ends at a sample above)
    start = None
    for k in range(ts.size):
        if not below[k]:
            start = None
            continue
        if start is None:
            start = k
        if ts[k] - ts[start] >= HOLD_S:
            return float(ts[start] - t_end)
    return None


def window_figures(errors: ErrorSeries, fault: InjectedFault) -> FaultWindowFigures:
    """The figures of the module docstring for one fault instance and one method."""
    t, e = errors.t_s, errors.position_error_m
    h = np.degrees(np.abs(errors.heading_error_rad))
    if fault.t_start_s is None or t.size == 0:
        return _EMPTY
    t0 = fault.t_start_s
    t1 = fault.t_end_s if fault.t_end_s is not None else float(t[-1])
    if t0 > t[-1] or t1 < t[0]:
        return _EMPTY
    t0c, t1c = max(t0, float(t[0])), min(t1, float(t[-1]))
    e0, e1 = float(np.interp(t0c, t, e)), float(np.interp(t1c, t, e))
    h0, h1 = float(np.interp(t0c, t, h)), float(np.interp(t1c, t, h))
    inside = (t >= t0c) & (t <= t1c)
    e_in = np.concatenate(([e0], e[inside], [e1]))
    h_in = np.concatenate(([h0], h[inside], [h1]))
    jump = _largest_rise(e_in) if fault.group in _STRETCH_GROUPS else e1 - e0
    after_max = after_h = recover = None
    if fault.t_end_s is not None:
        after = (t > t1) & (t <= t1 + AFTER_S)
        if after.any():
            after_max, after_h = float(e[after].max()), float(h[after].max())
        recover = _recovery(t, e, t1, max(RECOVER_FLOOR_M, RECOVER_FACTOR * e0))
    return FaultWindowFigures(
        error_at_start_m=e0, error_at_end_m=e1,
        inside_max_m=float(e_in.max()), inside_mean_m=float(e_in.mean()),
        inside_heading_max_deg=float(h_in.max()), inside_heading_mean_deg=float(h_in.mean()),
        after_max_m=after_max, after_heading_max_deg=after_h, jump_m=float(jump),
        recover_s=recover,
    )


def fault_figures(
    estimates: Mapping[str, PlanarTrajectory],
    truth: PlanarTrajectory,
    faults: Sequence[InjectedFault],
) -> list[dict[str, FaultWindowFigures]]:
    """Per fault instance (in the given order), each method's figures."""
    errors = {name: error_series(traj, truth) for name, traj in estimates.items()}
    return [{name: window_figures(err, fault) for name, err in errors.items()}
            for fault in faults]
