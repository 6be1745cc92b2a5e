"""The Kalman measurement update with a chi-square gate, for a state whose leading
components are measured directly (a pose fix measuring (x, y, theta) of a longer state).

With the measurement matrix H = [I_m 0] (the first m of n state components), innovation
nu = z - H x and measurement covariance R (m x m)::

    S = H P H' + R = P[:m, :m] + R               innovation covariance
    d2 = nu' S^-1 nu                             normalized innovation squared (NIS)
    gate: the measurement is not used if d2 > gate_chi2 (chi-square, m degrees of freedom)
    K = P H' S^-1 = P[:, :m] S^-1                Kalman gain, n x m
    x+ = x + K nu
    P+ = (I - K H) P (I - K H)' + K R K'         Joseph form, or
    P+ = sym((I - K H) P)                        the standard form, symmetrized

Both forms are the same posterior for the optimal gain; the Joseph form stays symmetric
positive semi-definite under rounding, the standard form is cheaper. Pure numpy; used by
the CAN's fix fusion (:mod:`localizer.core.fix_fusion`) and the EKF baselines.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from localizer.types import FloatArray

PosteriorForm = Literal["joseph", "standard"]
# The chi-square distribution's 99.9 % point for 3 degrees of freedom: a gate at it drops
# one consistent (x, y, theta) fix in a thousand.
CHI2_3DOF_999 = 16.27


@dataclass(frozen=True, slots=True)
class KalmanUpdate:
    """The outcome of an accepted measurement."""

    correction: FloatArray  # K nu: the step to add to the state, (n,)
    covariance: FloatArray  # the posterior covariance P+, (n, n)
    gain: FloatArray  # K, (n, m)
    nis: float  # nu' S^-1 nu, the statistic the gate tested


def gated_update(
    covariance: FloatArray,
    innovation: FloatArray,
    measurement_covariance: FloatArray,
    gate_chi2: float,
    *,
    form: PosteriorForm = "joseph",
) -> KalmanUpdate | None:
    """One gated Kalman update (module docstring); ``None`` if the gate rejects it.

    ``covariance`` is the prior P (n x n), ``innovation`` nu (m,) with m <= n,
    ``measurement_covariance`` R (m x m). Raises ``numpy.linalg.LinAlgError`` if S is
    singular (a caller that cannot rule that out counts it as a rejected measurement).
    """
    if form not in ("joseph", "standard"):
        raise ValueError(f"gated_update: form = {form!r}: must be 'joseph' or 'standard'")
    P = covariance
    R = measurement_covariance
    m = innovation.shape[0]
    s_inv = np.linalg.inv(P[:m, :m] + R)  # S^-1, S = H P H' + R
    nis = float(innovation @ s_inv @ innovation)
    if nis > gate_chi2:
        return None
    gain = P[:, :m] @ s_inv  # K = P H' S^-1
    if form == "joseph":
        i_kh = np.eye(P.shape[0])
        i_kh[:, :m] -= gain  # I - K H
        posterior = i_kh @ P @ i_kh.T + gain @ R @ gain.T
    else:
        posterior = P - gain @ P[:m, :]  # (I - K H) P
        posterior = 0.5 * (posterior + posterior.T)
    return KalmanUpdate(gain @ innovation, posterior, gain, nis)
