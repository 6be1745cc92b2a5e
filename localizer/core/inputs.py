"""Input screening shared by every streaming localizer (the paper's and the baselines)."""

from __future__ import annotations

import math
from collections import Counter


def finite(*values: float) -> bool:
    """True if every value is finite (one sum: NaN and inf propagate, 1e308s overflow)."""
    return math.isfinite(sum(values))


def accept_sample(
    rejected: Counter[str],
    initialised: bool,
    last_t_s: float,
    stream: str,
    t_s: float,
    values: tuple[float, ...],
) -> bool:
    """Whether a sample may be used; a rejection is counted in ``rejected`` by reason."""
    if not initialised:
        rejected["not initialised"] += 1
        return False
    if not finite(t_s, *values):
        rejected[f"{stream} non-finite"] += 1
        return False
    if t_s < last_t_s:
        rejected[f"{stream} out of order"] += 1
        return False
    return True
