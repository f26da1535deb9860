"""Figures of merit: normalised MSE, drift before/after, Allan deviation, error statistics."""

from __future__ import annotations

import numpy as np

from insthermal.screening import check_square_safe, is_positive_number, real_array

__all__ = [
    "normalised_mse",
    "window_average",
    "drift_stats",
    "drift_reduction",
    "allan_deviation",
    "error_stats",
]


def _series(x, name, rows=None, ndims=(1, 2)):
    """A finite real series with time on axis 0 (``rows`` of them, if given), or a refusal naming ``name``."""
    a = real_array(x, name)
    if a.ndim not in ndims or a.shape[0] < 1:
        want = " or ".join({1: "(N,)", 2: "(N, k)"}[d] for d in ndims)
        raise ValueError(f"`{name}` must have shape {want} with N ≥ 1, got {a.shape}")
    if rows is not None and a.shape[0] != rows:
        raise ValueError(f"`{name}` must have {rows} rows, got {a.shape[0]}")
    bad = ~np.isfinite(a.reshape(a.shape[0], -1)).all(axis=1)
    if bad.any():
        raise ValueError(f"`{name}` is not finite at row {int(np.flatnonzero(bad)[0])} (0-based) and "
                         f"{int(bad.sum()) - 1} more")
    check_square_safe(a, name)
    return a


def normalised_mse(y_true_n, y_pred_n):
    """Mean squared error of targets already in normalised units (paper's training criterion).

    Parameters
    ----------
    y_true_n, y_pred_n : ndarray, shape (N,) or (N, k)

    Returns
    -------
    float or ndarray, shape (k,)
    """
    a = _series(y_true_n, "y_true_n")
    b = _series(y_pred_n, "y_pred_n")
    if a.shape != b.shape:
        raise ValueError(f"`y_pred_n` must have shape {a.shape}, got {b.shape}")
    return np.mean((a - b) ** 2, axis=0)


def window_average(t_s, x, window_s):
    """Averages of ``x`` over consecutive windows of ``window_s`` (incomplete last window dropped).

    Parameters
    ----------
    t_s : ndarray, shape (N,)
    x : ndarray, shape (N,) or (N, k)
    window_s : float

    Returns
    -------
    ndarray, shape (K,) or (K, k)
    """
    t = _series(t_s, "t_s", ndims=(1,))
    x = _series(x, "x", rows=t.size)
    if np.any(np.diff(t) <= 0):
        raise ValueError(f"`t_s` must be strictly increasing (row {int(np.flatnonzero(np.diff(t) <= 0)[0]) + 1})")
    if not is_positive_number(window_s):
        raise ValueError(f"`window_s` must be a positive number of seconds, got {window_s!r}")
    if (t[-1] - t[0]) / window_s > 1e9:
        raise ValueError(f"`window_s` = {window_s!r} s cuts the record's {t[-1] - t[0]:.6g} s into more than 1e9 "
                         "windows; is it in seconds?")
    k = np.floor((t - t[0]) / window_s + 1e-9).astype(np.int64)
    n_full = int(np.floor((t[-1] - t[0]) / window_s + 1e-9))
    if n_full < 2:
        raise ValueError(
            f"record of {t[-1] - t[0]:.1f} s holds fewer than 2 full windows of {window_s} s"
        )
    keep = k < n_full
    cnt = np.bincount(k[keep], minlength=n_full).astype(float)
    x2 = x.reshape(x.shape[0], -1)[keep]
    out = np.column_stack(
        [np.bincount(k[keep], weights=x2[:, j], minlength=n_full) / cnt for j in range(x2.shape[1])]
    )
    out = out[cnt > 0]
    return out[:, 0] if x.ndim == 1 else out


def drift_stats(t_s, gyro, window_s=60.0):
    """Standard deviation and peak-to-peak of the window-averaged gyro, per axis.

    Parameters
    ----------
    t_s : ndarray, shape (N,)
    gyro : ndarray, shape (N, 3)
        rad/s (any consistent unit).
    window_s : float

    Returns
    -------
    dict with ``std`` and ``p2p``, each ndarray (3,), in the unit of ``gyro``.
    """
    w = window_average(t_s, gyro, window_s)
    return {"std": np.std(w, axis=0), "p2p": np.ptp(w, axis=0)}


def drift_reduction(t_s, before, after, window_s=60.0):
    """Ratio std(before)/std(after) of the window-averaged drift, per axis, shape (3,)."""
    b = drift_stats(t_s, before, window_s)["std"]
    a = drift_stats(t_s, after, window_s)["std"]
    with np.errstate(divide="ignore"):
        return np.where(a > 0, b / a, np.inf)


def allan_deviation(x, rate_hz, taus="octave"):
    """Overlapping Allan deviation of a rate signal (allantools ``oadev``).

    Parameters
    ----------
    x : ndarray, shape (N,)
        Rate samples (e.g. rad/s).
    rate_hz : float
        Sample rate.
    taus : str or ndarray
        allantools tau specification.

    Returns
    -------
    tau_s : ndarray, shape (K,)
    adev : ndarray, shape (K,)
        Same unit as ``x``.
    """
    import allantools

    x = _series(x, "x", ndims=(1,))
    if x.size < 3:
        raise ValueError(f"`x` needs at least 3 samples for an Allan deviation, got {x.size}")
    if not (is_positive_number(rate_hz) and 1e-6 <= rate_hz <= 1e7):
        raise ValueError(f"`rate_hz` must be a sample rate between 1e-6 and 1e7 Hz, got {rate_hz!r}")
    tau, adev, _, _ = allantools.oadev(x, rate=rate_hz, data_type="freq", taus=taus)
    return np.asarray(tau), np.asarray(adev)


def error_stats(err):
    """RMS, maximum magnitude and final value per column of an error series.

    Parameters
    ----------
    err : ndarray, shape (N,) or (N, k)

    Returns
    -------
    dict with ``rms``, ``max``, ``final`` (floats or (k,) arrays).
    """
    e = _series(err, "err")
    return {
        "rms": np.sqrt(np.mean(e**2, axis=0)),
        "max": np.max(np.abs(e), axis=0),
        "final": e[-1],
    }


def named_error_stats(err, names):
    """:func:`error_stats` as a JSON-ready dict: name → rms / max / final (the ``summary.json`` layout).

    Parameters
    ----------
    err : ndarray, shape (K, 3)
    names : sequence of 3 str
    """
    st = error_stats(err)
    return {n: {k: float(st[k][i]) for k in ("rms", "max", "final")} for i, n in enumerate(names)}
