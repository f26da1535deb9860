"""Aiding measurements and their readers: position and velocity fixes, standstill (ZUPT) epochs, and a land
vehicle's body-frame velocity (non-holonomic constraints, odometer).

Each kind carries its own measurement model (:class:`Measurement`): from the navigation state at an epoch it
builds the innovation, the Jacobian against the error state and the noise, and the filter loops over whatever it
is given — a heading fix or a barometer is a new class, not a new branch in the navigator.

Inside, SI and radians; the files carry degrees and metres with the unit in every column name.
"""

from __future__ import annotations

import functools
import math
import warnings
from dataclasses import dataclass

import numpy as np

from insthermal.fileio import POSITION_COLUMNS, VELOCITY_COLUMNS, ZUPT_COLUMNS, read_table_csv
from insthermal.screening import check_array, check_range, check_times, is_positive_number, real_array, row_spans

__all__ = ["Measurement", "PositionFixes", "VelocityFixes", "Zupt", "BodyVelocity", "read_position_csv",
           "read_velocity_csv", "read_zupt_csv", "read_odometer_csv", "moving_times", "STILL_MPS"]


class Measurement:
    """What the navigator asks of an aiding source.

    Attributes a source has: ``kind`` (one source per kind in a run), ``name`` (for messages), ``t_s`` (K,) its
    measurement times, s, and ``dof`` (at most components per measurement, ≤ 3 here).

    :meth:`measurement` builds, for measurement ``i`` at the epoch ending at ``t_epoch_s``, the innovation
    z = h(x̂) − y, its Jacobian H against the error state (δr_NED, δv_NED, ψ, biases …: ``dim`` columns, the first
    nine navigation errors) and its noise R. The state ``s`` is the navigation state's array: latitude, longitude
    (rad), height (m), v_NED (m/s), q_nb (scalar first).
    """

    dof = 3

    def measurement(self, i, s, t_epoch_s, dim):
        """(z (m,), H (m, dim), R (m, m), label) of measurement ``i``; NaN in z skips it (counted, warned)."""
        raise NotImplementedError


@functools.lru_cache(maxsize=16)
def _H(dim, first):
    """The (3, dim) Jacobian that picks states first … first+2 (shared, read-only: built once per shape)."""
    H = np.zeros((3, dim))
    H[:, first:first + 3] = np.eye(3)
    H.flags.writeable = False
    return H


def _R(sigma):
    """diag(σ²) of a (3,) σ."""
    R = np.zeros((3, 3))
    R[0, 0], R[1, 1], R[2, 2] = sigma[0] ** 2, sigma[1] ** 2, sigma[2] ** 2
    return R


def ned_position_error(llh_est, llh_meas):
    """r̂ − r_meas in NED metres (radii at the estimate), shape (3,); ``llh`` are latitude, longitude (rad), height."""
    from insthermal import earth

    a, b = llh_est, llh_meas
    rn, re = earth.radii(a[0])
    return np.array([(a[0] - b[0]) * (rn + a[2]), (a[1] - b[1]) * (re + a[2]) * math.cos(a[0]), -(a[2] - b[2])])


def body_velocity_rows(v_n, C_bn, v_b, dim):
    """z = C_bn v̂_n − v_b and its Jacobian over the measured (finite) components of ``v_b``. With
    Ĉ_nb = (I + [ψ×]) C_nb: δv_b = C_bn δv_n + C_bn [v_n×] ψ (Groves §16.4.3).

    Returns
    -------
    z : ndarray (m,), H : ndarray (m, dim), use : ndarray of bool (3,)
    """
    from insthermal.rotation import skew_1

    use = np.isfinite(v_b)
    H = np.zeros((3, dim))
    H[:, 3:6] = C_bn
    H[:, 6:9] = C_bn @ skew_1(v_n)
    return (C_bn @ v_n - np.where(use, v_b, 0.0))[use], H[use], use


def _sigma_rows(sigma, n, default, name, where):
    if sigma is None:
        if default is None:
            raise ValueError(f"{where}: no `{name}` column and no default σ given")
        sigma = default
    s = real_array(sigma, name, where)
    if s.ndim == 0:
        s = np.full(n, float(s))
    if s.ndim == 1:
        if s.shape != (n,):
            raise ValueError(f"{where}: `{name}` must have shape ({n},) or ({n}, 3), got {s.shape}")
        s = np.repeat(s[:, None], 3, axis=1)
    if s.shape != (n, 3):
        raise ValueError(f"{where}: `{name}` must have shape ({n},) or ({n}, 3), got {s.shape}")
    bad = ~(np.isfinite(s) & (s > 0)).all(1)
    if bad.any():
        raise ValueError(f"{where}: `{name}` must be positive and finite; bad at rows "
                         f"{row_spans(np.flatnonzero(bad) + 2)}")
    # a σ beyond any physical uncertainty (the earth's radius, the speed limit of LIMITS) is not a measurement
    top = 1.0e7 if name == "sigma_m" else 1.0e4
    big = (s > top).any(1)
    if big.any():
        raise ValueError(f"{where}: `{name}` above {top:g} at rows {row_spans(np.flatnonzero(big) + 2)}: not a "
                         "measurement's σ")
    return np.ascontiguousarray(s)


@dataclass(frozen=True)
class PositionFixes(Measurement):
    """Position fixes (as from GNSS).

    Attributes
    ----------
    t_s : ndarray, shape (K,)
    llh : ndarray, shape (K, 3)
        Latitude, longitude (rad), height (m).
    sigma_m : ndarray, shape (K, 3)
        1σ north, east, down, m.
    """

    t_s: np.ndarray
    llh: np.ndarray
    sigma_m: np.ndarray = None
    name: str = "position fixes"
    kind = "position"

    def __post_init__(self):
        t = check_times(self.t_s, self.name)
        llh = check_array(self.llh, (t.size, 3), "llh", self.name)
        if not np.all(np.isfinite(llh)):
            raise ValueError(f"{self.name}: positions must be finite; NaN/inf at indices "
                             f"{row_spans(np.flatnonzero(~np.isfinite(llh).all(1)))}")
        if np.any(np.abs(llh[:, 0]) >= np.pi / 2):
            raise ValueError(f"{self.name}: latitude must be within ±90° (in radians inside)")
        check_range(llh[:, 0], "latitude_rad", self.name, rows=True, deg=True)
        check_range(llh[:, 1], "longitude_rad", self.name, rows=True, deg=True)
        check_range(llh[:, 2], "height_m", self.name, rows=True)
        object.__setattr__(self, "t_s", t)
        object.__setattr__(self, "llh", llh)
        object.__setattr__(self, "sigma_m", _sigma_rows(self.sigma_m, t.size, None, "sigma_m", self.name))

    def measurement(self, i, s, t_epoch_s, dim):
        """z = r̂ − r_fix in NED metres, the INS position moved to the fix's time by its velocity."""
        from insthermal import earth

        lat, h = s[0], s[2]
        rn, re = earth.radii(lat)
        lead = self.t_s[i] - t_epoch_s
        a = np.array([lat + s[3] * lead / (rn + h), s[1] + s[4] * lead / ((re + h) * math.cos(lat)), h - s[5] * lead])
        return ned_position_error(a, self.llh[i]), _H(dim, 0), _R(self.sigma_m[i]), "position fix"


@dataclass(frozen=True)
class VelocityFixes(Measurement):
    """Velocity fixes (as from GNSS Doppler), NED.

    Attributes
    ----------
    t_s : ndarray, shape (K,)
    v_n : ndarray, shape (K, 3)
        m/s.
    sigma_mps : ndarray, shape (K, 3)
    """

    t_s: np.ndarray
    v_n: np.ndarray
    sigma_mps: np.ndarray = None
    name: str = "velocity fixes"
    kind = "velocity"

    def __post_init__(self):
        t = check_times(self.t_s, self.name)
        v = check_array(self.v_n, (t.size, 3), "v_n", self.name)
        if not np.all(np.isfinite(v)):
            raise ValueError(f"{self.name}: velocities must be finite; NaN/inf at indices "
                             f"{row_spans(np.flatnonzero(~np.isfinite(v).all(1)))}")
        with np.errstate(over="ignore"):  # a speed past the float range is inf, which the range check refuses
            speed = np.linalg.norm(v, axis=1)
        check_range(speed, "speed_mps", self.name, rows=True)
        object.__setattr__(self, "t_s", t)
        object.__setattr__(self, "v_n", v)
        object.__setattr__(self, "sigma_mps", _sigma_rows(self.sigma_mps, t.size, None, "sigma_mps", self.name))

    def measurement(self, i, s, t_epoch_s, dim):
        """z = v̂ − v_fix, NED, m/s."""
        return s[3:6] - self.v_n[i], _H(dim, 3), _R(self.sigma_mps[i]), "velocity fix"


@dataclass(frozen=True)
class Zupt(Measurement):
    """Zero-velocity updates at given epochs.

    Attributes
    ----------
    t_s : ndarray, shape (K,)
        Update times, s.
    sigma_mps : ndarray, shape (K, 3)
        1σ of the residual motion (a parked vehicle rocks; a bench does not), m/s.
    v_n : ndarray, shape (K, 3) or None
        The velocity the vehicle is known to have (zero; a simulator may put its draw of the
        residual motion here).
    """

    t_s: np.ndarray
    sigma_mps: np.ndarray = None
    v_n: np.ndarray = None
    name: str = "ZUPT"
    kind = "zupt"

    def __post_init__(self):
        t = check_times(self.t_s, self.name)
        object.__setattr__(self, "t_s", t)
        object.__setattr__(self, "sigma_mps", _sigma_rows(self.sigma_mps, t.size, None, "sigma_mps", self.name))
        v = np.zeros((t.size, 3)) if self.v_n is None else check_array(self.v_n, (t.size, 3), "v_n", self.name)
        object.__setattr__(self, "v_n", v)

    def measurement(self, i, s, t_epoch_s, dim):
        """z = v̂ − v_known (zero, or the motion a simulator drew), NED, m/s."""
        return s[3:6] - self.v_n[i], _H(dim, 3), _R(self.sigma_mps[i]), "ZUPT"

    @classmethod
    def from_intervals(cls, intervals_s, rate_hz, sigma_mps, name="ZUPT"):
        """ZUPT epochs every 1/rate_hz inside each [start, end] interval (s).

        Parameters
        ----------
        intervals_s : array_like, shape (J, 2)
            Standstill intervals, s, sorted and not overlapping.
        rate_hz : float
            Update rate, Hz.
        sigma_mps : float
        """
        iv = np.asarray(intervals_s, dtype=float).reshape(-1, 2)
        if not is_positive_number(rate_hz):
            raise ValueError(f"{name}: `rate_hz` must be positive, got {rate_hz!r}")
        if not np.all(np.isfinite(iv)) or np.any(iv[:, 1] < iv[:, 0]):
            raise ValueError(f"{name}: every interval needs start_s ≤ end_s (finite)")
        if np.any(iv[1:, 0] < iv[:-1, 1]):
            k = int(np.flatnonzero(iv[1:, 0] < iv[:-1, 1])[0])
            raise ValueError(f"{name}: intervals must be sorted and not overlap; row {k + 3} starts at "
                             f"{float(iv[k + 1, 0])!r} s before the previous one ends ({float(iv[k, 1])!r} s)")
        step = 1.0 / rate_hz
        count = float(np.sum(np.floor((iv[:, 1] - iv[:, 0]) / step + 1e-9) + 1))
        if rate_hz > 1.0e4 or count > 1.0e8:
            raise ValueError(f"{name}: {count:.3g} ZUPT epochs at `rate_hz` = {rate_hz:g} Hz over the intervals "
                             f"(at most 1e8, and 10 kHz): lower the rate or shorten the intervals")
        ts = [a + step * np.arange(int(np.floor((b - a) / step + 1e-9)) + 1) for a, b in iv]
        t = np.concatenate(ts) if ts else np.zeros(0)
        if t.size == 0:
            raise ValueError(f"{name}: no ZUPT epochs in the intervals")
        return cls(t, sigma_mps, None, name)


@dataclass(frozen=True)
class BodyVelocity(Measurement):
    """Body-frame velocity aiding of a land vehicle: non-holonomic constraints and an odometer.

    Attributes
    ----------
    t_s : ndarray, shape (K,)
    v_b : ndarray, shape (K, 3)
        Forward (odometer speed), right and down velocity, m/s; NaN where not measured. The
        constraints are lateral = down = 0 (a wheel does not slip sideways or leave the road).
    sigma_mps : ndarray, shape (K, 3)
        1σ: the odometer's, and the constraint's (side slip, suspension), m/s.
    """

    t_s: np.ndarray
    v_b: np.ndarray
    sigma_mps: np.ndarray = None
    name: str = "NHC/odometer"
    kind = "nhc"

    def __post_init__(self):
        t = check_times(self.t_s, self.name)
        v = check_array(self.v_b, (t.size, 3), "v_b", self.name)
        if not np.isfinite(v).any(axis=1).all():
            raise ValueError(f"{self.name}: every epoch needs at least one measured component")
        fwd = v[:, 0]
        check_range(np.where(np.isfinite(fwd), fwd, 0.0), "odometer_speed_mps", self.name, rows=True)
        s = np.asarray(self.sigma_mps, dtype=float)
        s = np.broadcast_to(s, (t.size, 3)).copy() if s.ndim <= 1 else s
        if s.shape != (t.size, 3) or np.any(~(s[np.isfinite(v)] > 0)):
            raise ValueError(f"{self.name}: `sigma_mps` must be positive, shape (3,) or ({t.size}, 3)")
        object.__setattr__(self, "t_s", t)
        object.__setattr__(self, "v_b", v)
        object.__setattr__(self, "sigma_mps", s)

    def measurement(self, i, s, t_epoch_s, dim):
        """z = Ĉ_bn v̂_n − v_b over the measured components (:func:`body_velocity_rows`)."""
        from insthermal.rotation import quat_to_dcm

        z, H, use = body_velocity_rows(np.asarray(s[3:6], dtype=float), quat_to_dcm(s[6:10]).T, self.v_b[i], dim)
        return z, H, np.diag(self.sigma_mps[i][use] ** 2), "body velocity"

    @classmethod
    def constraints(cls, t_s, sigma_mps=0.05, speed_mps=None, odometer_sigma_mps=None, name="NHC/odometer"):
        """Lateral and vertical zero velocity at ``t_s``, with the odometer speed where given."""
        t = np.asarray(t_s, dtype=float)
        fwd = np.full(t.size, np.nan) if speed_mps is None else np.asarray(speed_mps, dtype=float)
        v = np.column_stack([fwd, np.zeros(t.size), np.zeros(t.size)])
        so = np.nan if odometer_sigma_mps is None else odometer_sigma_mps
        return cls(t, v, np.array([so, sigma_mps, sigma_mps]), name)


def read_odometer_csv(path, sigma_mps, nhc_sigma_mps=None):
    """Odometer speeds ``time_s, speed_mps[, sigma_mps][, v_right_mps, v_down_mps]`` → :class:`BodyVelocity`
    (+ the lateral and vertical constraints if their σ is given: zero, or the file's ``v_right_mps`` and
    ``v_down_mps`` where it has them — a modelled side slip or suspension motion, or a simulation's draw)."""
    name = str(path)
    _, d, _ = read_table_csv(path, ("time_s", "speed_mps"), optional=("sigma_mps", "v_right_mps", "v_down_mps"),
                             name=name)
    t = d["time_s"]
    so = d.get("sigma_mps", np.full(t.size, float(sigma_mps)))
    given = [k for k in ("v_right_mps", "v_down_mps") if k in d]
    if given and nhc_sigma_mps is None:
        raise ValueError(f"{name}: has {' and '.join(given)}, the lateral and vertical constraints' values: give "
                         "--nhc (nhc_sigma_mps) to use them")
    lat = np.zeros(t.size) if nhc_sigma_mps is not None else np.full(t.size, np.nan)
    v = np.column_stack([d["speed_mps"], d.get("v_right_mps", lat), d.get("v_down_mps", lat)])
    sn = np.nan if nhc_sigma_mps is None else float(nhc_sigma_mps)
    return BodyVelocity(t, v, np.column_stack([so, np.full(t.size, sn), np.full(t.size, sn)]), name)


def read_position_csv(path, sigma_m=None):
    """Position fixes: ``time_s, latitude_deg, longitude_deg, height_m[, sigma_m]`` → :class:`PositionFixes`.

    A per-row ``sigma_m`` overrides ``sigma_m``.
    """
    name = str(path)
    _, d, _ = read_table_csv(path, POSITION_COLUMNS, optional=("sigma_m",), name=name)
    llh = np.column_stack([np.radians(d["latitude_deg"]), np.radians(d["longitude_deg"]), d["height_m"]])
    keep = _rows_with_a_fix(llh, d["time_s"], name, "position")
    sig = d.get("sigma_m", sigma_m)
    sig = sig[keep] if isinstance(sig, np.ndarray) and sig.ndim else sig
    return PositionFixes(d["time_s"][keep], llh[keep], sig, name)


def _rows_with_a_fix(x, t, name, what):
    """Rows of an aiding file with a fix: a receiver writes NaN (or an empty field) where it had none; those
    rows are skipped with a warning that names them. A time stamp that is not a number is an error."""
    bad_t = ~np.isfinite(t)
    if bad_t.any():
        raise ValueError(f"{name}: time_s is not a number at rows {row_spans(np.flatnonzero(bad_t) + 2)} "
                         "(1-based, header = row 1)")
    none = ~np.isfinite(x).all(axis=1)
    if none.all():
        raise ValueError(f"{name}: no row has a {what} fix (every row has NaN/empty values)")
    if none.any():
        warnings.warn(f"{name}: {int(none.sum())} row(s) without a {what} fix (NaN/empty) at rows "
                      f"{row_spans(np.flatnonzero(none) + 2)} (1-based, header = row 1): skipped", stacklevel=3)
    return ~none


def read_velocity_csv(path, sigma_mps=None):
    """Velocity fixes: ``time_s, v_north_mps, v_east_mps, v_down_mps[, sigma_mps]`` → :class:`VelocityFixes`."""
    name = str(path)
    _, d, _ = read_table_csv(path, VELOCITY_COLUMNS, optional=("sigma_mps",), name=name)
    v = np.column_stack([d[c] for c in VELOCITY_COLUMNS[1:]])
    keep = _rows_with_a_fix(v, d["time_s"], name, "velocity")
    sig = d.get("sigma_mps", sigma_mps)
    sig = sig[keep] if isinstance(sig, np.ndarray) and sig.ndim else sig
    return VelocityFixes(d["time_s"][keep], v[keep], sig, name)


def read_zupt_csv(path, rate_hz, sigma_mps):
    """Standstill intervals ``start_s, end_s`` → :class:`Zupt` epochs at ``rate_hz``."""
    name = str(path)
    _, d, _ = read_table_csv(path, ZUPT_COLUMNS, name=name)
    return Zupt.from_intervals(np.column_stack([d["start_s"], d["end_s"]]), rate_hz, sigma_mps, name)


STILL_MPS = 0.2
"""A speed above this (and the fixes' own 3σ) is motion, m/s."""


def moving_times(aids):
    """The times at which velocity fixes, or successive position fixes, show the unit moving (a vehicle cruising
    straight at a constant speed looks still to its IMU).

    Parameters
    ----------
    aids : sequence of Measurement

    Returns
    -------
    ndarray, shape (M,) or None
        Time stamps, s (None without position or velocity fixes).
    """
    out = []
    for a in aids:
        if isinstance(a, VelocityFixes):
            speed = np.linalg.norm(a.v_n, axis=1)
            out.append(a.t_s[speed > STILL_MPS + 3.0 * np.linalg.norm(a.sigma_mps, axis=1)])
        elif isinstance(a, PositionFixes) and a.t_s.size > 1:
            step = np.array([np.linalg.norm(ned_position_error(a.llh[i + 1], a.llh[i])) for i in range(a.t_s.size - 1)])
            noise = 3.0 * np.sqrt(2.0) * np.linalg.norm(a.sigma_m[1:], axis=1)
            out.append(a.t_s[1:][step > STILL_MPS * np.diff(a.t_s) + noise])
    return np.concatenate(out) if out else None
