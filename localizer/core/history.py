"""A short, time-ordered history of a few floats (odometry integrals, a pose), read back
at any time inside it by linear interpolation: what latency compensation needs to compare
a fix with the estimate at the fix's own time stamp.
"""

from __future__ import annotations

import math
from collections import deque

from localizer.types import wrap_angle


class OdometryHistory:
    """Samples ``(t, values)`` kept for ``horizon_s`` behind the newest.

    One sample older than the horizon is kept, so that a time exactly ``horizon_s`` behind
    the newest still interpolates. :meth:`at` is exact at a sample's time (that sample's
    values) and at or after the newest (the newest's), linear in between; components
    listed in ``angle_components`` are interpolated along the shorter way round (the
    difference wrapped to [-pi, pi)), the others as they are (unwrapped angles included).
    """

    def __init__(self, horizon_s: float, angle_components: tuple[int, ...] = ()) -> None:
        if not horizon_s > 0.0:
            raise ValueError(f"OdometryHistory.horizon_s = {horizon_s!r}: must be > 0")
        self.horizon_s = horizon_s
        self._angles = angle_components
        self._samples: deque[tuple[float, tuple[float, ...]]] = deque()
        self.reset(-math.inf, ())  # nothing known yet: at() of any time is ()

    def reset(self, t_s: float, values: tuple[float, ...]) -> None:
        """Forget everything; the history starts with one sample."""
        self._samples.clear()
        self._samples.append((t_s, values))

    def append(self, t_s: float, values: tuple[float, ...]) -> None:
        """Add the newest sample (``t_s`` not before the last one) and drop what is older
        than the horizon."""
        samples = self._samples
        if t_s < samples[-1][0]:
            raise ValueError(f"OdometryHistory.append: t = {t_s!r} s is before the newest"
                             f" sample's {samples[-1][0]!r} s")
        samples.append((t_s, values))
        horizon = t_s - self.horizon_s
        while len(samples) > 2 and samples[1][0] < horizon:
            samples.popleft()

    @property
    def oldest_t_s(self) -> float:
        return self._samples[0][0]

    @property
    def newest_t_s(self) -> float:
        return self._samples[-1][0]

    def at(self, t_s: float) -> tuple[float, ...] | None:
        """The values at ``t_s``; ``None`` if it is before the oldest sample."""
        samples = self._samples
        if t_s >= samples[-1][0]:
            return samples[-1][1]
        if t_s < samples[0][0]:
            return None
        for i in range(len(samples) - 1, 0, -1):
            t0, a = samples[i - 1]
            if t0 <= t_s:
                t1, b = samples[i]
                w = (t_s - t0) / (t1 - t0) if t1 > t0 else 1.0
                return tuple(
                    a[k] + w * (wrap_angle(b[k] - a[k]) if k in self._angles else b[k] - a[k])
                    for k in range(len(a))
                )
        return samples[0][1]

