"""The record's temperature as the thermal model and the filter take it: its smoothed rate and its lag.

The sensor is quantised and updated at 1 Hz, so its rate is a local regression, not a difference; the coil a FOG's
bias follows lags the sensor on its housing by minutes, so a model may take the reading through a first-order lag.
Both names are importable from :mod:`insthermal.records` too.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from insthermal.screening import is_positive_number, real_array

__all__ = ["lagged_temperature", "temperature_rate"]


def lagged_temperature(t_s, temp_c, lag_s):
    """The temperature through a first-order lag of time constant ``lag_s``: the coil behind its sensor.

    A FOG's sensing coil is a mass of its own: it follows the housing, where the temperature sensor sits, with a
    time constant of minutes, so during and after a ramp the sensor leads the coil by about ``lag_s × dT/dt``. The
    lag is exact for a reading that is linear between its samples (any spacing), and starts at the first reading
    (a unit in equilibrium when the record begins; a start mid-ramp errs for a few ``lag_s``).

    Parameters
    ----------
    t_s : ndarray, shape (N,)
        Strictly increasing, s.
    temp_c : ndarray, shape (N,)
        °C.
    lag_s : float
        Time constant, s; 0 returns ``temp_c`` unchanged.

    Returns
    -------
    ndarray, shape (N,)
        °C.
    """
    T = real_array(temp_c, "temp_c")
    if not (isinstance(lag_s, int | float) and not isinstance(lag_s, bool) and math.isfinite(lag_s) and lag_s >= 0):
        raise ValueError(f"`temp_lag_s` must be a number of seconds ≥ 0, got {lag_s!r}")
    if lag_s == 0:
        return T
    t = real_array(t_s, "t_s")
    if t.ndim != 1 or T.shape != t.shape:
        raise ValueError(f"`t_s` and `temp_c` must have the same shape (N,), got {t.shape} and {T.shape}")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(T))):
        raise ValueError("`t_s` and `temp_c` must be finite for a lagged temperature")
    if np.any(np.diff(t) <= 0):
        raise ValueError("`t_s` must be strictly increasing for a lagged temperature")
    return _lag_kernel(t.astype(float), T.astype(float), float(lag_s))


@njit(cache=True)
def _lag_kernel(t, x, tau):
    y = np.empty_like(x)
    y[0] = x[0]
    for k in range(x.size - 1):
        dt = t[k + 1] - t[k]
        a = math.exp(-dt / tau)
        ts = tau * (x[k + 1] - x[k]) / dt  # τ × the slope over the interval: the lag's steady offset on a ramp
        y[k + 1] = x[k + 1] - ts + a * (y[k] - x[k] + ts)
    return y


def temperature_rate(t_s, temp_c, window_s=120.0):
    """Smoothed temperature rate dT/dt (°C/s) by a centred local linear fit.

    The sensor is quantised (0.01 °C typical) and updated at 1 Hz, so a plain
    difference is mostly quantisation noise; the slope of a least-squares line
    over a centred window of ``window_s`` is used instead (shorter at the ends).

    Parameters
    ----------
    t_s : ndarray, shape (N,)
    temp_c : ndarray, shape (N,)
    window_s : float
        Window length, s.

    Returns
    -------
    ndarray, shape (N,)
        °C/s.
    """
    t = real_array(t_s, "t_s")
    T = real_array(temp_c, "temp_c")
    if t.ndim != 1 or t.size < 2:
        raise ValueError(f"`t_s` must have shape (N,) with N ≥ 2 for a temperature rate, got {t.shape}")
    if T.shape != t.shape:
        raise ValueError(f"`temp_c` must have shape {t.shape} (one reading per time stamp), got {T.shape}")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(T))):
        raise ValueError("`t_s` and `temp_c` must be finite for a temperature rate")
    if np.any(np.diff(t) <= 0):
        raise ValueError("`t_s` must be strictly increasing for a temperature rate")
    if not is_positive_number(window_s):
        raise ValueError(f"`window_s` must be positive, got {window_s!r}")
    # prefix sums give every window's regression slope in O(N)
    tc = t - t[0]
    c1 = np.r_[0, np.cumsum(np.ones_like(t))]
    ct = np.r_[0, np.cumsum(tc)]
    ctt = np.r_[0, np.cumsum(tc * tc)]
    cT = np.r_[0, np.cumsum(T)]
    ctT = np.r_[0, np.cumsum(tc * T)]
    lo = np.searchsorted(t, t - window_s / 2, side="left")
    hi = np.searchsorted(t, t + window_s / 2, side="right")
    n = c1[hi] - c1[lo]
    st, stt = ct[hi] - ct[lo], ctt[hi] - ctt[lo]
    sT, stT = cT[hi] - cT[lo], ctT[hi] - ctT[lo]
    den = n * stt - st * st
    with np.errstate(invalid="ignore", divide="ignore"):
        slope = (n * stT - st * sT) / den
    bad = ~np.isfinite(slope) | (n < 2)
    if bad.any():
        slope[bad] = np.interp(t[bad], t[~bad], slope[~bad]) if (~bad).any() else 0.0
    return slope
