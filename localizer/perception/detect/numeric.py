"""Small numeric helpers of the detector's stages: numpy's results (medians, percentiles,
norms over 3 colour channels) computed with fewer calls, for the few values at hand."""

from __future__ import annotations

import math

import cv2
import numpy as np
from numpy.typing import NDArray

from localizer.types import FloatArray


def clamp(value: float, low: float, high: float) -> float:
    """``value`` limited to [low, high] (low <= high), as float(np.clip(...))."""
    return float(min(max(value, low), high))


def squared_norm(v: FloatArray) -> FloatArray:
    """Sum of squares over the last axis (3 colour channels), the channels added one by
    one (as :func:`colour_distance`)."""
    return v[..., 0] * v[..., 0] + v[..., 1] * v[..., 1] + v[..., 2] * v[..., 2]


def colour_distance(a: FloatArray, b: FloatArray) -> FloatArray:
    """Euclidean distance over the last axis (3 colour channels) of ``a`` − ``b``: the
    channels added one by one (numpy's reduce over a 3-long axis costs more)."""
    d = a - b
    d *= d
    return np.sqrt(d[..., 0] + d[..., 1] + d[..., 2])


def median(values: FloatArray) -> float:
    """The median of a 1-D array (as np.median, without its overhead)."""
    n = len(values)
    if n % 2:
        return float(np.partition(values, n // 2)[n // 2])
    pair = np.partition(values, (n // 2 - 1, n // 2))
    return 0.5 * (float(pair[n // 2 - 1]) + float(pair[n // 2]))


def median_rows(values: NDArray[np.uint8]) -> FloatArray:
    """np.median(values, axis=0) of an (n, channels) array, from one partition."""
    n = len(values)
    mid = n // 2
    if n % 2:
        return np.partition(values, mid, axis=0)[mid].astype(np.float64)
    pair = np.partition(values, (mid - 1, mid), axis=0)
    return (pair[mid - 1].astype(np.float64) + pair[mid]) / 2.0


def percentiles(values: FloatArray, qs: tuple[float, ...]) -> list[float]:
    """np.percentile's (linear) percentiles of a 1-D array, from one partition."""
    n = len(values)
    at = [q / 100.0 * (n - 1) for q in qs]
    below = [math.floor(a) for a in at]
    kth = sorted({k for b in below for k in (b, min(b + 1, n - 1))})
    part = np.partition(values, kth)
    out = []
    for a, b in zip(at, below, strict=True):
        lo, hi = float(part[b]), float(part[min(b + 1, n - 1)])
        t = a - b
        # numpy's lerp: from the nearer end
        out.append(hi - (hi - lo) * (1.0 - t) if t >= 0.5 else lo + (hi - lo) * t)
    return out


def level_quantile(values: NDArray[np.uint8], q: float) -> float:
    """The ``q`` quantile (0 < q <= 1) of uint8 values: the least level at or below
    which a share ``q`` of them lie (a histogram: faster than a sort)."""
    hist = cv2.calcHist([np.ascontiguousarray(values)], [0], None, [256], [0, 256]).ravel()
    return float(np.searchsorted(np.cumsum(hist), q * values.size))
