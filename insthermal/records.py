"""Record types: a thermal record (time, temperature, gyro) and a navigation record (IMU increments), their
validation, CSV reading and writing, and block averaging to the temperature rate.

A thermal record is time (s), temperature (°C) and a gyro triad. In the CSV the gyro is in
a user unit (deg/h by default); inside, :class:`ThermalRecord` holds rad/s. Columns
other than the five known ones are carried through untouched (as text), so that
``insthermal compensate`` writes back every input row and column.

Aiding measurements live in :mod:`insthermal.aiding`, file I/O in :mod:`insthermal.fileio`, screening in
:mod:`insthermal.screening`; their names are importable from here too.
"""

from __future__ import annotations

import csv
import warnings
from dataclasses import dataclass, field

import numpy as np

from insthermal.aiding import (  # noqa: F401  (re-exported)
    BodyVelocity,
    PositionFixes,
    VelocityFixes,
    Zupt,
    read_odometer_csv,
    read_position_csv,
    read_velocity_csv,
    read_zupt_csv,
)
from insthermal.fileio import (  # noqa: F401  (re-exported: the names lived here before the split)
    GYRO_COLUMNS,
    NAV_COLUMNS,
    POSITION_COLUMNS,
    REQUIRED_COLUMNS,
    TIME_FORMATS,
    VELOCITY_COLUMNS,
    ZUPT_COLUMNS,
    _header_of,
    _read_time_column,
    atomic_write,
    check_outputs,
    parse_column_map,
    read_table_csv,
    rewrite_record_csv,
    write_columns_csv,
    write_json,
)
from insthermal.fileunits import declared_units, resolve_unit
from insthermal.outdir import OUTPUT_MARKER, check_output_dir, staged_output_dir  # noqa: F401  (re-exported)
from insthermal.screening import (  # noqa: F401  (re-exported)
    GLITCH_POLICIES,
    LIMITS,
    RecordWarning,
    as_float,
    check_array,
    check_plausible_rate,
    check_time_range,
    check_times,
    find_gaps,
    find_glitches,
    is_positive_number,
    real_array,
    row_spans,
    screen_glitches,
)
from insthermal.temperature import lagged_temperature, temperature_rate  # noqa: F401  (re-exported)
from insthermal.units import TEMPERATURE_UNITS, canonical_gyro_unit, gyro_unit_factor, to_celsius  # noqa: F401  (re-exported)

__all__ = [
    "ThermalRecord",
    "NavRecord",
    "read_record_csv",
    "write_record_csv",
    "read_nav_csv",
    "validate_series",
    "block_average",
    "MAX_BRIDGED_SAMPLES",
]


def validate_series(t_s, temp_c, gyro, name="record", drop_nonfinite=False):
    """Check shapes, finiteness and time order of a record.

    Parameters
    ----------
    t_s : array_like, shape (N,)
        Time, s, strictly increasing.
    temp_c : array_like, shape (N,)
        Temperature, °C.
    gyro : array_like, shape (N, 3)
        Gyro rate (any unit; only checked).
    name : str
        Used in messages.
    drop_nonfinite : bool
        Drop rows with NaN/inf (with a :class:`RecordWarning` saying how many and
        where) instead of raising.

    Returns
    -------
    t_s, temp_c, gyro : ndarray
        Validated float arrays (rows dropped if asked).
    keep : ndarray of bool, shape (N,)
        Rows kept.
    """
    t, T, g = real_array(t_s, "t_s", name), real_array(temp_c, "temp_c", name), real_array(gyro, "gyro", name)
    if t.ndim != 1:
        raise ValueError(f"{name}: `t_s` must have shape (N,), got {t.shape}")
    if T.shape != t.shape:
        raise ValueError(f"{name}: `temp_c` must have shape {t.shape}, got {T.shape}")
    if g.shape != (t.size, 3):
        raise ValueError(f"{name}: `gyro` must have shape ({t.size}, 3), got {g.shape}")
    bad = ~(np.isfinite(t) & np.isfinite(T) & np.all(np.isfinite(g), axis=1))
    keep = ~bad
    if bad.any():
        idx = np.flatnonzero(bad)
        msg = f"{name}: {idx.size} row(s) with NaN/inf values at rows {row_spans(idx + 2)} (1-based, header = row 1)"
        if not drop_nonfinite:
            raise ValueError(msg + " (use drop_nonfinite / --drop-nan to drop them)")
        warnings.warn(msg + "; dropped", RecordWarning, stacklevel=2)
        t, T, g = t[keep], T[keep], g[keep]
    if t.size < 2:
        raise ValueError(f"{name}: needs at least 2 valid samples, got {t.size}")
    check_time_range(t, f"{name}: `time_s`")
    dt = np.diff(t)
    if np.any(dt <= 0):
        k = np.flatnonzero(dt <= 0)
        kind = "duplicate" if np.all(dt[k] == 0) else "non-monotonic"
        raise ValueError(
            f"{name}: `time_s` must be strictly increasing; {k.size} {kind} timestamp(s), "
            f"first at row {k[0] + 3} (1-based, header = row 1; t = {float(t[k[0] + 1])!r} s after "
            f"{float(t[k[0]])!r} s)"
        )
    return t, T, g, keep


@dataclass(frozen=True)
class ThermalRecord:
    """One thermal run, SI inside.

    Attributes
    ----------
    t_s : ndarray, shape (N,)
        Time, s, strictly increasing.
    temp_c : ndarray, shape (N,)
        Temperature sensor reading, °C (may be held between its own updates).
    gyro : ndarray, shape (N, 3)
        Gyro rate, rad/s.
    name : str
        Where it came from (file name) — used in messages and model provenance.
    gyro_unit : str
        Unit of the gyro columns in the source file (for writing back).
    columns : tuple of str
        All column names of the source, in order.
    extra : dict of str → ndarray of str, shape (N,)
        Columns carried through untouched.
    """

    t_s: np.ndarray
    temp_c: np.ndarray
    gyro: np.ndarray
    name: str = "record"
    gyro_unit: str = "rad/s"
    columns: tuple = REQUIRED_COLUMNS
    extra: dict = field(default_factory=dict)

    def __post_init__(self):
        t, T, g, _ = validate_series(self.t_s, self.temp_c, self.gyro, self.name)
        object.__setattr__(self, "t_s", t)
        object.__setattr__(self, "temp_c", T)
        object.__setattr__(self, "gyro", g)
        for k, v in self.extra.items():
            if len(v) != t.size:
                raise ValueError(f"{self.name}: extra column {k!r} has {len(v)} rows, expected {t.size}")

    def __len__(self):
        return self.t_s.size

    @classmethod
    def from_arrays(cls, t_s, temp_c, gyro, gyro_unit="rad/s", temperature_unit="C", name="record"):
        """A record from arrays in declared units (converted to SI; a wildly implausible value warns).

        Parameters
        ----------
        t_s : array_like, shape (N,)
        temp_c : array_like, shape (N,)
            Temperature in ``temperature_unit`` (C, K or F).
        gyro : array_like, shape (N, 3)
            Rate in ``gyro_unit`` (deg/h, deg/s, mdeg/s, rad/s, mrad/s).
        """
        g = np.asarray(gyro, dtype=float) * gyro_unit_factor(gyro_unit)
        T = to_celsius(np.asarray(temp_c, dtype=float), temperature_unit)
        check_plausible_rate(g, gyro_unit, name)
        return cls(np.asarray(t_s, dtype=float), T, g, name=name, gyro_unit=canonical_gyro_unit(gyro_unit))

    @classmethod
    def from_frame(cls, df, gyro_unit="rad/s", temperature_unit="C", name="DataFrame"):
        """A record from a pandas DataFrame with the contract columns (``time_s, temperature_c, gyro_x..z``)."""
        missing = [c for c in REQUIRED_COLUMNS if c not in df.columns]
        if missing:
            raise ValueError(f"{name}: missing column(s) {', '.join(missing)}; found {', '.join(map(str, df.columns))}")
        return cls.from_arrays(np.asarray(df["time_s"]), np.asarray(df["temperature_c"]),
                               np.column_stack([np.asarray(df[c]) for c in GYRO_COLUMNS]), gyro_unit,
                               temperature_unit, name)

    def to_frame(self, gyro_unit="deg/h"):
        """A pandas DataFrame (pandas is optional) with the contract columns, gyro in ``gyro_unit``."""
        try:
            import pandas as pd
        except ImportError:
            raise ImportError("to_frame() needs pandas: pip install pandas") from None
        k = gyro_unit_factor(gyro_unit)
        d = {"time_s": self.t_s, "temperature_c": self.temp_c}
        for i, c in enumerate(GYRO_COLUMNS):
            d[c] = self.gyro[:, i] / k
        return pd.DataFrame(d)

    def select(self, mask):
        """A new record with the rows where ``mask`` is true."""
        mask = np.asarray(mask, dtype=bool)
        return ThermalRecord(self.t_s[mask], self.temp_c[mask], self.gyro[mask], self.name,
                             self.gyro_unit, self.columns, {k: v[mask] for k, v in self.extra.items()})

    def trim(self, skip_s=None, until_s=None):
        """Keep ``skip_s ≤ t − t0 < until_s`` (times relative to the first sample, s)."""
        rel = self.t_s - self.t_s[0]
        m = np.ones(rel.size, dtype=bool)
        if skip_s is not None:
            if not np.isfinite(skip_s) or skip_s < 0:
                raise ValueError(f"`skip_s` must be a non-negative number, got {skip_s!r}")
            m &= rel >= skip_s
        if until_s is not None:
            if not np.isfinite(until_s) or until_s <= (skip_s or 0.0):
                raise ValueError(f"`until_s` must be larger than skip_s, got {until_s!r}")
            m &= rel < until_s
        if m.sum() < 2:
            raise ValueError(f"{self.name}: trimming (skip_s={skip_s}, until_s={until_s}) leaves no data")
        return self.select(m)


def read_record_csv(path, gyro_unit=None, drop_nonfinite=False, skip_s=None, until_s=None, carry=True,
                    columns=None, temperature_unit="C", time_format="s"):
    """Read a record CSV.

    Parameters
    ----------
    path : str or path-like
        CSV with a header row and columns ``time_s``, ``temperature_c``, ``gyro_x``,
        ``gyro_y``, ``gyro_z``; other columns are carried through.
    gyro_unit : str, optional
        Unit of the gyro columns (see :func:`insthermal.units.gyro_unit_factor`). Default: the one the file's
        units line declares (a file insthermal wrote), else deg/h; given, it must agree with that line.
    drop_nonfinite : bool
        Drop rows with missing/NaN/inf numbers (with a warning) instead of raising.
    skip_s, until_s : float, optional
        Keep only ``skip_s ≤ t − t0 < until_s``.
    carry : bool
        Keep the other columns (as text) for writing back; ``False`` saves memory when they are
        not needed (fit, evaluate).
    columns : dict, optional
        Contract name → the file's column name (:func:`parse_column_map`), for lab files as they are.
    temperature_unit : {'C', 'K', 'F'}
    time_format : {'s', 'ms', 'iso'}
        ``time_s`` in seconds, milliseconds, or ISO-8601 stamps.

    Returns
    -------
    ThermalRecord
    """
    name = str(path)
    gyro_unit = resolve_unit(declared_units(path, name), "gyro", gyro_unit, "deg/h", "--gyro-unit", name)
    factor = gyro_unit_factor(gyro_unit)
    unit = canonical_gyro_unit(gyro_unit)
    req = REQUIRED_COLUMNS if time_format != "iso" else REQUIRED_COLUMNS[1:]
    header, d, extra = read_table_csv(path, req, carry=carry, name=name, columns=columns)
    if time_format == "iso":
        d["time_s"] = _read_time_column(path, _header_of(path, name), name, time_format, columns)
        extra.pop("time_s", None)
    elif time_format != "s":
        if time_format not in TIME_FORMATS:
            raise ValueError(f"--time-format: unknown {time_format!r}; expected one of {', '.join(TIME_FORMATS)}")
        d["time_s"] = d["time_s"] / 1e3
    d["temperature_c"] = to_celsius(d["temperature_c"], temperature_unit)
    g = np.column_stack([d[c] for c in GYRO_COLUMNS])
    g *= factor
    check_plausible_rate(g[np.isfinite(g).all(axis=1)], unit, name)
    t, T, g, keep = validate_series(d["time_s"], d["temperature_c"], g, name, drop_nonfinite=drop_nonfinite)
    rec = ThermalRecord(t, T, g, name=name, gyro_unit=unit,
                        columns=tuple(header) if carry else REQUIRED_COLUMNS,
                        extra={k: v[keep] for k, v in extra.items()})
    gaps = find_gaps(rec.t_s)
    if gaps.size:
        spans = ", ".join(f"{a:.3f}–{b:.3f} s" for a, b in gaps[:5]) + (" …" if len(gaps) > 5 else "")
        warnings.warn(f"{name}: {len(gaps)} gap(s) in time_s ({spans}); the fit uses the data on either side",
                      RecordWarning, stacklevel=2)
    if skip_s is not None or until_s is not None:
        rec = rec.trim(skip_s, until_s)
    return rec


def write_record_csv(path, record, gyro=None, added=None, fmt="%.12g", units=False):
    """Write a record back in its own column order and gyro unit.

    Parameters
    ----------
    path : str or path-like
    record : ThermalRecord
    gyro : ndarray, shape (N, 3), optional
        Gyro to write instead of ``record.gyro`` (rad/s).
    added : dict of str → ndarray, optional
        Columns appended after the original ones; float arrays are written in the
        record's gyro unit if their name starts with ``bias_``, else as given.
    units : bool
        Also write its units sidecar (:func:`insthermal.fileunits.write_units`: the gyro unit), which every reader
        checks.
    """
    factor = gyro_unit_factor(record.gyro_unit)
    g = (record.gyro if gyro is None else np.asarray(gyro)) / factor
    added = added or {}
    num = {"time_s": record.t_s, "temperature_c": record.temp_c}
    for i, c in enumerate(GYRO_COLUMNS):
        num[c] = g[:, i]
    header = list(record.columns) + [k for k in added if k not in record.columns]
    columns = []
    for h in header:
        if h in added:
            v = np.asarray(added[h])
            if h.startswith("bias_"):
                v = v / factor
            columns.append([fmt % x for x in v] if v.dtype.kind == "f" else [str(x) for x in v])
        elif h in num:
            columns.append([fmt % x for x in num[h]])
        else:
            columns.append(record.extra[h])
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        w.writerows(zip(*columns, strict=True))
    if units:
        from insthermal.fileunits import write_units

        write_units(path, gyro=record.gyro_unit)


def block_average(t_s, temp_c, gyro, period_s=1.0, min_fill=0.5):
    """Average a record over consecutive blocks of ``period_s`` (paper: 100 Hz → 1 s).

    Blocks are aligned on timestamps: block k holds ``t0 + k·P ≤ t < t0 + (k+1)·P``.
    Blocks holding fewer than ``min_fill`` of the typical sample count (gaps, the
    last partial block) are dropped rather than averaged over a different span.

    Parameters
    ----------
    t_s : ndarray, shape (N,)
    temp_c : ndarray, shape (N,)
    gyro : ndarray, shape (N, 3)
    period_s : float
        Block length, s. If it is shorter than the sample interval the data are
        returned unchanged.
    min_fill : float
        Minimum fraction of the median block count.

    Returns
    -------
    t_s : ndarray, shape (K,)
        Block centre times (mean of the sample times in the block).
    temp_c : ndarray, shape (K,)
    gyro : ndarray, shape (K, 3)
    """
    if not is_positive_number(period_s):
        raise ValueError(f"`period_s` must be a positive number of seconds, got {period_s!r}")
    t, T, g, _ = validate_series(t_s, temp_c, gyro, name="block_average")
    if period_s <= np.median(np.diff(t)) * (1 + 1e-9):
        return t.copy(), T.copy(), g.copy()
    k = np.floor((t - t[0]) / period_s + 1e-9).astype(np.int64)
    cnt = np.bincount(k)
    keep = cnt >= max(1.0, min_fill * np.median(cnt[cnt > 0]))
    def avg(v):
        return np.bincount(k, weights=v, minlength=cnt.size)[keep] / cnt[keep]
    return avg(t), avg(T), np.column_stack([avg(g[:, i]) for i in range(3)])


MAX_BRIDGED_SAMPLES = 5
"""A record of rates bridges gaps of up to this many dropped samples (a record of increments none)."""


@dataclass(frozen=True)
class NavRecord:
    """An IMU log for navigation, SI inside, as increments.

    Each row is the integral over the interval that *ends* at its time stamp; the navigation
    starts one nominal interval before the first stamp.

    Attributes
    ----------
    t_s : ndarray, shape (N,)
        End of each sample's interval, s, strictly increasing and gap-free.
    dtheta : ndarray, shape (N, 3)
        Angle increments, rad (body frame).
    dv : ndarray, shape (N, 3)
        Velocity increments (specific force × interval), m/s.
    temp_c : ndarray, shape (N,) or None
        Temperature sensor, °C (held between its own updates), or None.
    dt : float
        Nominal interval, s.
    name : str
    max_gap : float
        Largest accepted relative deviation of an interval from the nominal one (0.5: none bridged; a record
        built from rates bridges a few dropped samples, :data:`MAX_BRIDGED_SAMPLES`).
    """

    t_s: np.ndarray
    dtheta: np.ndarray
    dv: np.ndarray
    temp_c: np.ndarray = None
    dt: float = None
    name: str = "record"
    max_gap: float = 0.5

    def __post_init__(self):
        from insthermal.strapdown import nominal_interval

        t = check_times(self.t_s, self.name)
        if t.size < 2:
            raise ValueError(f"{self.name}: needs at least 2 IMU samples, got {t.size}")
        n = t.size
        dth = check_array(self.dtheta, (n, 3), "dtheta", self.name)
        dv = check_array(self.dv, (n, 3), "dv", self.name)
        bad = ~(np.isfinite(dth).all(1) & np.isfinite(dv).all(1))
        T = None
        if self.temp_c is not None:
            T = check_array(self.temp_c, (n,), "temp_c", self.name)
            bad |= ~np.isfinite(T)
        if bad.any():
            idx = np.flatnonzero(bad)
            raise ValueError(f"{self.name}: {idx.size} row(s) with NaN/inf IMU or temperature values, at file rows "
                             f"{row_spans(idx + 2)} (1-based, header = row 1)")
        # the stamps are checked whether or not a nominal interval is given: a dropped row bridged with the
        # nominal interval loses its angle (1 % of the rows of a land run dropped turned the heading by 1.3°)
        dt_med = nominal_interval(t, self.name, tolerance=self.max_gap)
        dt = dt_med if self.dt is None else as_float(self.dt)
        if not (np.isfinite(dt) and dt > 0):
            raise ValueError(f"{self.name}: `dt` must be a positive number of seconds, got {self.dt!r}")
        if abs(dt - dt_med) > 0.5 * dt_med:
            raise ValueError(f"{self.name}: `dt` = {dt:.6g} s, but the time stamps are {dt_med:.6g} s apart")
        lo, hi, _ = LIMITS["imu_rate_hz"]
        if not lo * 0.99 <= 1.0 / dt <= hi * 1.01:
            hint = (" (time stamps in ms read as s? --time-format ms)" if 1.0 / dt < lo else
                    " (time stamps in s read as ms, or µs?)")
            raise ValueError(f"{self.name}: the IMU rate is {1.0 / dt:.6g} Hz, outside {lo:g} … {hi:g} Hz{hint}")
        for k, v in (("t_s", t), ("dtheta", dth), ("dv", dv), ("temp_c", T), ("dt", dt)):
            object.__setattr__(self, k, v)

    def __len__(self):
        return self.t_s.size

    @property
    def rate_hz(self):
        return 1.0 / self.dt

    @property
    def t0_s(self):
        """Time of the initial state (one interval before the first stamp), s."""
        return float(self.t_s[0] - self.dt)

    @property
    def omega_ib_b(self):
        """Mean body rate over each sample interval, (N, 3) rad/s."""
        return self.dtheta / self.intervals()[:, None]

    @property
    def f_ib_b(self):
        """Mean specific force over each sample interval, (N, 3) m/s²."""
        return self.dv / self.intervals()[:, None]

    def intervals(self):
        """The interval each row integrates over, (N,) s (:func:`insthermal.strapdown.sample_intervals`)."""
        from insthermal.strapdown import sample_intervals

        return sample_intervals(self.t_s, self.dt)

    @classmethod
    def from_rates(cls, t_s, omega_ib_b, f_ib_b, temp_c=None, name="record", dt=None, overwrite=False):
        """Record from rate samples (rad/s, m/s²), see :func:`insthermal.strapdown.rates_to_increments`
        (``overwrite``: the rate arrays, float64 (N, 3), may be overwritten with the increments)."""
        from insthermal.strapdown import nominal_interval, rates_to_increments

        t = check_times(t_s, name)
        # a logger that drops a sample now and then: a rate holds over the gap (the increment is the rate × the
        # interval), so a few dropped samples are bridged — with a warning — where an increment would be lost
        tol = MAX_BRIDGED_SAMPLES + 0.5
        dt = nominal_interval(t, name, tolerance=tol) if dt is None else dt
        d = np.diff(t)
        gaps = np.flatnonzero(d > 1.5 * dt)
        if gaps.size:
            k = int(gaps[0])
            warnings.warn(f"{name}: {gaps.size} gap(s) of up to {int(round(float(d[gaps].max()) / dt)) - 1} dropped "
                          f"sample(s) (first {t[k]:.6f}–{t[k + 1]:.6f} s, rows {k + 2}–{k + 3}) bridged by holding "
                          "the rate over the interval", RecordWarning, stacklevel=3)
        w = check_array(omega_ib_b, (t.size, 3), "omega_ib_b", name)
        f = check_array(f_ib_b, (t.size, 3), "f_ib_b", name)
        dth, dv = rates_to_increments(t, w, f, dt, overwrite=overwrite)
        return cls(t, dth, dv, temp_c, dt, name, tol)


def read_nav_csv(path, gyro_unit=None, accel_unit=None, increments=False, columns=None, temperature_unit="C",
                 time_format="s"):
    """Read a navigation record CSV.

    Parameters
    ----------
    path : str or path-like
        Columns ``time_s, gyro_x, gyro_y, gyro_z, accel_x, accel_y, accel_z[, temperature_c]``;
        other columns are ignored.
    gyro_unit : str, optional
        Unit of the gyro rate columns (:func:`insthermal.units.gyro_unit_factor`); ignored with
        ``increments``. Default: the file's units line, else deg/h; given, it must agree with that line.
    accel_unit : str, optional
        ``m/s2``, ``g`` or ``mg``; ignored with ``increments``. Default: the file's units line, else m/s2.
    increments : bool
        The columns are angle (rad) and velocity (m/s) increments over the interval ending at
        each time stamp, not rates.
    columns, temperature_unit, time_format
        As :func:`read_record_csv`.

    Returns
    -------
    NavRecord
    """
    from insthermal.units import accel_unit_factor

    name = str(path)
    declared = declared_units(path, name)
    if increments and ({"gyro", "accel"} & set(declared)):
        raise ValueError(f"{name}: its units line declares rates ({', '.join(f'{k}={v}' for k, v in declared.items())})"
                         ", but --increments reads the columns as increments")
    gyro_unit = resolve_unit(declared, "gyro", gyro_unit, "deg/h", "--gyro-unit", name)
    accel_unit = resolve_unit(declared, "accel", accel_unit, "m/s2", "--accel-unit", name)
    gf = gyro_unit_factor(gyro_unit)
    af = accel_unit_factor(accel_unit)
    req = NAV_COLUMNS if time_format != "iso" else NAV_COLUMNS[1:]
    _, d, _ = read_table_csv(path, req, optional=("temperature_c",), name=name, columns=columns)
    if time_format == "iso":
        d["time_s"] = _read_time_column(path, _header_of(path, name), name, time_format, columns)
    elif time_format == "ms":
        d["time_s"] = d["time_s"] / 1e3
    elif time_format != "s":
        raise ValueError(f"--time-format: unknown {time_format!r}; expected one of {', '.join(TIME_FORMATS)}")
    if "temperature_c" in d:
        d["temperature_c"] = to_celsius(d["temperature_c"], temperature_unit)
    # each column let go once stacked, and the rates overwritten by their increments: a day at 100 Hz (8.6 M rows)
    # peaked at three times the record
    t = d.pop("time_s")
    T = d.pop("temperature_c", None)
    g = np.column_stack([d.pop(c) for c in GYRO_COLUMNS])
    a = np.column_stack([d.pop(c) for c in ("accel_x", "accel_y", "accel_z")])
    bad = ~(np.isfinite(t) & np.isfinite(g).all(1) & np.isfinite(a).all(1) & (True if T is None else np.isfinite(T)))
    if bad.any():
        idx = np.flatnonzero(bad)
        raise ValueError(f"{name}: {idx.size} row(s) with missing/NaN/inf values at rows {row_spans(idx + 2)} "
                         "(1-based, header = row 1); an INS cannot bridge missing IMU samples")
    if increments:
        return NavRecord(t, g, a, T, None, name)
    g *= gf
    a *= af
    return NavRecord.from_rates(t, g, a, T, name, overwrite=True)
