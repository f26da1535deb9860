"""The Kalman filter's predict and update equations, compiled: the twin of filterpy's ``ExtendedKalmanFilter``.

filterpy stays the engine of record (``engine="filterpy"``); these are the same equations in one numba call each,
which :class:`insthermal.ekf.ResidualBiasEKF` and the compiled epoch loop (:mod:`insthermal.fastloop`) use.
``tests/test_ekf.py`` checks the two engines agree on the same records.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["ENGINES"]

ENGINES = ("compiled", "filterpy")
"""The filter's engines: filterpy's ``ExtendedKalmanFilter`` (the engine of record) and its compiled twin, the same
predict and update equations in one numba call each (``tests/test_ekf.py`` checks the two agree)."""


@njit(cache=True)
def _kf_predict(F, P, Q, x):
    """filterpy's predict (x = F·x, P = F·P·Fᵀ + Q), then P symmetrised: one call."""
    P1 = (F @ P) @ F.T + Q
    return F @ x, 0.5 * (P1 + P1.T)


@njit(cache=True)
def _kf_update(x, P, z, H, R):
    """filterpy's EKF update with a linear H (Joseph form), then P symmetrised and the NIS: one call."""
    PHT = P @ H.T
    S = H @ PHT + R
    SI = np.linalg.inv(S)
    K = PHT @ SI
    y = z - H @ x
    x1 = x + K @ y
    # the Joseph form (I − KH)P(I − KH)ᵀ + KRKᵀ, with (I − KH)P = P − K(HP) and A(I − KH)ᵀ = A − (AHᵀ)Kᵀ: m·n²
    # operations instead of n³ (the same numbers to rounding)
    A = P - K @ PHT.T
    P1 = A - (A @ H.T) @ K.T + (K @ R) @ K.T
    return x1, 0.5 * (P1 + P1.T), y, S, y @ (SI @ y)
