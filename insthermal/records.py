"""Thermal records: CSV I/O, validation, block averaging to the temperature rate.

A record is time (s), temperature (°C) and a gyro triad. In the CSV the gyro is in
a user unit (deg/h by default); inside, :class:`ThermalRecord` holds rad/s. Columns
other than the five known ones are carried through untouched (as text), so that
``insthermal compensate`` writes back every input row and column.
"""

from __future__ import annotations

import csv
import io
import os
import warnings
from dataclasses import dataclass, field

import numpy as np

from insthermal.units import canonical_gyro_unit, gyro_unit_factor

__all__ = [
    "REQUIRED_COLUMNS",
    "GYRO_COLUMNS",
    "ThermalRecord",
    "RecordWarning",
    "read_record_csv",
    "write_record_csv",
    "validate_series",
    "read_table_csv",
    "block_average",
    "temperature_rate",
    "find_gaps",
]

GYRO_COLUMNS = ("gyro_x", "gyro_y", "gyro_z")
REQUIRED_COLUMNS = ("time_s", "temperature_c") + GYRO_COLUMNS


class RecordWarning(UserWarning):
    """Something in a record was repaired or dropped (rows with NaN, trimmed spans)."""


def _runs(idx):
    """Compress sorted indices to 'a–b' ranges for messages."""
    if idx.size == 0:
        return ""
    breaks = np.flatnonzero(np.diff(idx) != 1)
    starts = np.r_[idx[0], idx[breaks + 1]]
    ends = np.r_[idx[breaks], idx[-1]]
    parts = [f"{a}" if a == b else f"{a}–{b}" for a, b in zip(starts, ends, strict=True)]
    more = "" if len(parts) <= 5 else f" and {len(parts) - 5} more spans"
    return ", ".join(parts[:5]) + more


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
    t = np.asarray(t_s, dtype=float)
    T = np.asarray(temp_c, dtype=float)
    g = np.asarray(gyro, dtype=float)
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
        msg = f"{name}: {idx.size} row(s) with NaN/inf values at rows {_runs(idx + 2)} (1-based, header = row 1)"
        if not drop_nonfinite:
            raise ValueError(msg + " (use drop_nonfinite / --drop-nan to drop them)")
        warnings.warn(msg + "; dropped", RecordWarning, stacklevel=2)
        t, T, g = t[keep], T[keep], g[keep]
    if t.size < 2:
        raise ValueError(f"{name}: needs at least 2 valid samples, got {t.size}")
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


def _open_text(path, name):
    """Open a CSV as UTF-8 text (a UTF-8 byte-order mark is accepted); other encodings are named."""
    try:
        fh = open(path, newline="", encoding="utf-8-sig")
        head = fh.read(1 << 16)
        fh.seek(0)
    except UnicodeDecodeError as e:
        raise ValueError(f"{name}: not UTF-8 text (byte 0x{e.object[e.start]:02x} at offset {e.start}); "
                         "save it as UTF-8") from None
    if "\x00" in head:
        raise ValueError(f"{name}: not a text CSV (NUL bytes; UTF-16 or binary?); save it as UTF-8")
    return fh


def _parse_header(line, name):
    header = [h.strip().strip('"').strip() for h in line.rstrip("\r\n").split(",")]
    if not line.strip():
        raise ValueError(f"{name}: empty file, expected a header row")
    dup = sorted({h for h in header if header.count(h) > 1})
    if dup:
        raise ValueError(f"{name}: duplicate column name(s) {', '.join(dup)}")
    return header


def _locate_bad_field(path, header, cols, name):
    """Slow scan (error path only): the first row, column and text that is not a number."""
    with _open_text(path, name) as fh:
        reader = csv.reader(fh)
        next(reader)
        for i, row in enumerate(reader, start=2):
            if not row or not any(x.strip() for x in row):
                continue
            if len(row) != len(header):
                return f"{name}: row {i}: {len(row)} fields, the header has {len(header)}"
            for c in cols:
                v = row[header.index(c)].strip()
                if not v:
                    continue
                try:
                    float(v)
                except ValueError:
                    return f"{name}: row {i}, column {c}: not a number: {v!r}; expected a decimal number"
    return None


def read_table_csv(path, required, optional=(), carry=False, name=None, columns=None):
    """Read the numeric columns of a CSV with numpy's C parser.

    Parameters
    ----------
    path : str or path-like
    required : sequence of str
        Columns that must be present (read as float64).
    optional : sequence of str
        Numeric columns read when present.
    carry : bool
        Also return every other column as text (for writing back).
    name : str, optional
        Name used in messages (default: the path).

    Returns
    -------
    header : list of str
        Column names in file order.
    data : dict of str → ndarray, shape (N,)
        float64; empty fields are NaN.
    extra : dict of str → ndarray of str, shape (N,)
        Carried columns (empty unless ``carry``).

    Raises
    ------
    ValueError
        Missing or duplicate columns, a field that is not a number (file, 1-based row counting the
        header as row 1, column), rows with the wrong number of fields, no data rows.
    """
    name = str(path) if name is None else name
    inv = {v: k for k, v in (columns or {}).items()}
    with _open_text(path, name) as fh:
        try:
            header = _parse_header(fh.readline(), name)
            if inv:
                absent = [v for v in inv if v not in header]
                if absent:
                    raise ValueError(f"{name}: --columns names {', '.join(absent)}, not in the header "
                                     f"({', '.join(header)})")
                header = [inv.get(h, h) for h in header]
        except UnicodeDecodeError as e:
            raise ValueError(f"{name}: not UTF-8 text (byte 0x{e.object[e.start]:02x}); save it as UTF-8") from None
        missing = [c for c in required if c not in header]
        if missing:
            raise ValueError(f"{name}: missing column(s) {', '.join(missing)}; found {', '.join(header)}")
        cols = list(required) + [c for c in optional if c in header]
        use = [header.index(c) for c in cols]
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)  # "input contained no data" is raised below
                a = np.loadtxt(fh, delimiter=",", usecols=use, ndmin=2, comments=None, dtype=float)
        except UnicodeDecodeError as e:
            raise ValueError(f"{name}: not UTF-8 text (byte 0x{e.object[e.start]:02x}); save it as UTF-8") from None
        except ValueError as e:
            if "''" in str(e):
                a = None  # empty fields: read again, empty → NaN (slow path; the caller decides about NaN)
            else:
                raise ValueError(_locate_bad_field(path, header, cols, name) or f"{name}: {e}") from None
    if a is None:
        with _open_text(path, name) as fh:
            fh.readline()
            conv = {j: (lambda x: float(x) if x.strip() else np.nan) for j in use}
            try:
                a = np.loadtxt(fh, delimiter=",", usecols=use, ndmin=2, comments=None, dtype=float, converters=conv)
            except ValueError as e:
                raise ValueError(_locate_bad_field(path, header, cols, name) or f"{name}: {e}") from None
    if a.shape[0] == 0:
        raise ValueError(f"{name}: no data rows")
    data = {c: np.ascontiguousarray(a[:, i]) for i, c in enumerate(cols)}
    extra = {}
    if carry:
        other = [i for i, h in enumerate(header) if h not in cols]
        if other:
            with _open_text(path, name) as fh:
                rows = [r for r in csv.reader(fh) if r and any(x.strip() for x in r)][1:]
            for i in other:
                extra[header[i]] = np.asarray([r[i] for r in rows], dtype=object)
    return header, data, extra


def read_record_csv(path, gyro_unit="deg/h", drop_nonfinite=False, skip_s=None, until_s=None, carry=True,
                    columns=None, temperature_unit="C", time_format="s"):
    """Read a record CSV.

    Parameters
    ----------
    path : str or path-like
        CSV with a header row and columns ``time_s``, ``temperature_c``, ``gyro_x``,
        ``gyro_y``, ``gyro_z``; other columns are carried through.
    gyro_unit : str
        Unit of the gyro columns (see :func:`insthermal.units.gyro_unit_factor`).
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
    factor = gyro_unit_factor(gyro_unit)
    unit = canonical_gyro_unit(gyro_unit)
    name = str(path)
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


def write_record_csv(path, record, gyro=None, added=None, fmt="%.12g"):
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


def find_gaps(t_s, factor=5.0):
    """Spans where the sampling stops: intervals longer than ``factor`` × the median interval.

    Returns
    -------
    ndarray, shape (G, 2)
        Start and end time (s) of each gap.
    """
    t = np.asarray(t_s, dtype=float)
    if t.size < 3:
        return np.zeros((0, 2))
    dt = np.diff(t)
    k = np.flatnonzero(dt > factor * np.median(dt))
    return np.column_stack([t[k], t[k + 1]])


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
    if not (np.isfinite(period_s) and period_s > 0):
        raise ValueError(f"`period_s` must be positive, got {period_s!r}")
    t = np.asarray(t_s, dtype=float)
    if t.size > 1 and period_s <= np.median(np.diff(t)) * (1 + 1e-9):
        return t.copy(), np.asarray(temp_c, dtype=float).copy(), np.asarray(gyro, dtype=float).copy()
    k = np.floor((t - t[0]) / period_s + 1e-9).astype(np.int64)
    cnt = np.bincount(k)
    keep = cnt >= max(1.0, min_fill * np.median(cnt[cnt > 0]))
    def avg(v):
        return np.bincount(k, weights=v, minlength=cnt.size)[keep] / cnt[keep]
    g = np.asarray(gyro, dtype=float)
    return avg(t), avg(np.asarray(temp_c, dtype=float)), np.column_stack([avg(g[:, i]) for i in range(3)])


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
    t = np.asarray(t_s, dtype=float)
    T = np.asarray(temp_c, dtype=float)
    if t.size < 2:
        raise ValueError("`t_s` needs at least 2 samples for a temperature rate")
    if not (np.isfinite(window_s) and window_s > 0):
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


# ---------------------------------------------------------------------------------- navigation records
NAV_COLUMNS = ("time_s",) + GYRO_COLUMNS + ("accel_x", "accel_y", "accel_z")
"""Required columns of a navigation record CSV (``temperature_c`` is optional)."""
POSITION_COLUMNS = ("time_s", "latitude_deg", "longitude_deg", "height_m")
VELOCITY_COLUMNS = ("time_s", "v_north_mps", "v_east_mps", "v_down_mps")
ZUPT_COLUMNS = ("start_s", "end_s")


def _check_array(a, shape, name, where):
    a = np.ascontiguousarray(a, dtype=float)
    if a.shape != shape:
        raise ValueError(f"{where}: `{name}` must have shape {shape}, got {a.shape}")
    return a


def _check_times(t, where, what="time_s"):
    t = np.ascontiguousarray(t, dtype=float)
    if t.ndim != 1 or t.size < 1:
        raise ValueError(f"{where}: `{what}` must have shape (N,) with N ≥ 1, got {t.shape}")
    if not np.all(np.isfinite(t)):
        k = int(np.flatnonzero(~np.isfinite(t))[0])
        raise ValueError(f"{where}: `{what}` is not finite at row {k + 2} (1-based, header = row 1)")
    d = np.diff(t)
    if np.any(d <= 0):
        k = int(np.flatnonzero(d <= 0)[0])
        kind = "duplicate" if d[k] == 0 else "unsorted"
        raise ValueError(f"{where}: `{what}` must be strictly increasing; {kind} time at row {k + 3} "
                         f"(1-based, header = row 1): {float(t[k + 1])!r} s after {float(t[k])!r} s")
    return t


def _as_float(x):
    try:
        return float(x) if not isinstance(x, bool | str) else float("nan")
    except (TypeError, ValueError):
        return float("nan")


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
    """

    t_s: np.ndarray
    dtheta: np.ndarray
    dv: np.ndarray
    temp_c: np.ndarray = None
    dt: float = None
    name: str = "record"

    def __post_init__(self):
        from insthermal.strapdown import nominal_interval

        t = _check_times(self.t_s, self.name)
        if t.size < 2:
            raise ValueError(f"{self.name}: needs at least 2 IMU samples, got {t.size}")
        n = t.size
        dth = _check_array(self.dtheta, (n, 3), "dtheta", self.name)
        dv = _check_array(self.dv, (n, 3), "dv", self.name)
        bad = ~(np.isfinite(dth).all(1) & np.isfinite(dv).all(1))
        T = None
        if self.temp_c is not None:
            T = _check_array(self.temp_c, (n,), "temp_c", self.name)
            bad |= ~np.isfinite(T)
        if bad.any():
            idx = np.flatnonzero(bad)
            raise ValueError(f"{self.name}: {idx.size} row(s) with NaN/inf IMU or temperature values, at file rows "
                             f"{_runs(idx + 2)} (1-based, header = row 1)")
        # the stamps are checked whether or not a nominal interval is given: a dropped row bridged with the
        # nominal interval loses its angle (1 % of the rows of a land run dropped turned the heading by 1.3°)
        dt_med = nominal_interval(t, self.name)
        dt = dt_med if self.dt is None else _as_float(self.dt)
        if not (np.isfinite(dt) and dt > 0):
            raise ValueError(f"{self.name}: `dt` must be a positive number of seconds, got {self.dt!r}")
        if abs(dt - dt_med) > 0.5 * dt_med:
            raise ValueError(f"{self.name}: `dt` = {dt:.6g} s, but the time stamps are {dt_med:.6g} s apart")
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
    def from_rates(cls, t_s, omega_ib_b, f_ib_b, temp_c=None, name="record", dt=None):
        """Record from rate samples (rad/s, m/s²), see :func:`insthermal.strapdown.rates_to_increments`."""
        from insthermal.strapdown import nominal_interval, rates_to_increments

        t = _check_times(t_s, name)
        dt = nominal_interval(t, name) if dt is None else dt
        w = _check_array(omega_ib_b, (t.size, 3), "omega_ib_b", name)
        f = _check_array(f_ib_b, (t.size, 3), "f_ib_b", name)
        dth, dv = rates_to_increments(t, w, f, dt)
        return cls(t, dth, dv, temp_c, dt, name)


def read_nav_csv(path, gyro_unit="deg/h", accel_unit="m/s2", increments=False, columns=None, temperature_unit="C",
                 time_format="s"):
    """Read a navigation record CSV.

    Parameters
    ----------
    path : str or path-like
        Columns ``time_s, gyro_x, gyro_y, gyro_z, accel_x, accel_y, accel_z[, temperature_c]``;
        other columns are ignored.
    gyro_unit : str
        Unit of the gyro rate columns (:func:`insthermal.units.gyro_unit_factor`); ignored with
        ``increments``.
    accel_unit : str
        ``m/s2``, ``g`` or ``mg``; ignored with ``increments``.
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

    gf = gyro_unit_factor(gyro_unit)
    af = accel_unit_factor(accel_unit)
    name = str(path)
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
    t = d["time_s"]
    g = np.column_stack([d[c] for c in GYRO_COLUMNS])
    a = np.column_stack([d[c] for c in ("accel_x", "accel_y", "accel_z")])
    T = d.get("temperature_c")
    bad = ~(np.isfinite(t) & np.isfinite(g).all(1) & np.isfinite(a).all(1) & (True if T is None else np.isfinite(T)))
    if bad.any():
        idx = np.flatnonzero(bad)
        raise ValueError(f"{name}: {idx.size} row(s) with missing/NaN/inf values at rows {_runs(idx + 2)} "
                         "(1-based, header = row 1); an INS cannot bridge missing IMU samples")
    if increments:
        return NavRecord(t, g, a, T, None, name)
    g *= gf
    a *= af
    return NavRecord.from_rates(t, g, a, T, name)


def _sigma_rows(sigma, n, default, name, where):
    if sigma is None:
        if default is None:
            raise ValueError(f"{where}: no `{name}` column and no default σ given")
        sigma = default
    s = np.asarray(sigma, dtype=float)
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
        raise ValueError(f"{where}: `{name}` must be positive and finite; bad at rows {_runs(np.flatnonzero(bad) + 2)}")
    return np.ascontiguousarray(s)


@dataclass(frozen=True)
class PositionFixes:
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
        t = _check_times(self.t_s, self.name)
        llh = _check_array(self.llh, (t.size, 3), "llh", self.name)
        if not np.all(np.isfinite(llh)):
            raise ValueError(f"{self.name}: positions must be finite; NaN/inf at indices "
                             f"{_runs(np.flatnonzero(~np.isfinite(llh).all(1)))}")
        if np.any(np.abs(llh[:, 0]) >= np.pi / 2):
            raise ValueError(f"{self.name}: latitude must be within ±90° (in radians inside)")
        object.__setattr__(self, "t_s", t)
        object.__setattr__(self, "llh", llh)
        object.__setattr__(self, "sigma_m", _sigma_rows(self.sigma_m, t.size, None, "sigma_m", self.name))


@dataclass(frozen=True)
class VelocityFixes:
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
        t = _check_times(self.t_s, self.name)
        v = _check_array(self.v_n, (t.size, 3), "v_n", self.name)
        if not np.all(np.isfinite(v)):
            raise ValueError(f"{self.name}: velocities must be finite; NaN/inf at indices "
                             f"{_runs(np.flatnonzero(~np.isfinite(v).all(1)))}")
        object.__setattr__(self, "t_s", t)
        object.__setattr__(self, "v_n", v)
        object.__setattr__(self, "sigma_mps", _sigma_rows(self.sigma_mps, t.size, None, "sigma_mps", self.name))


@dataclass(frozen=True)
class Zupt:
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
        t = _check_times(self.t_s, self.name)
        object.__setattr__(self, "t_s", t)
        object.__setattr__(self, "sigma_mps", _sigma_rows(self.sigma_mps, t.size, None, "sigma_mps", self.name))
        v = np.zeros((t.size, 3)) if self.v_n is None else _check_array(self.v_n, (t.size, 3), "v_n", self.name)
        object.__setattr__(self, "v_n", v)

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
        if not (np.isfinite(rate_hz) and rate_hz > 0):
            raise ValueError(f"{name}: `rate_hz` must be positive, got {rate_hz!r}")
        if not np.all(np.isfinite(iv)) or np.any(iv[:, 1] < iv[:, 0]):
            raise ValueError(f"{name}: every interval needs start_s ≤ end_s (finite)")
        if np.any(iv[1:, 0] < iv[:-1, 1]):
            k = int(np.flatnonzero(iv[1:, 0] < iv[:-1, 1])[0])
            raise ValueError(f"{name}: intervals must be sorted and not overlap; row {k + 3} starts at "
                             f"{float(iv[k + 1, 0])!r} s before the previous one ends ({float(iv[k, 1])!r} s)")
        step = 1.0 / rate_hz
        ts = [a + step * np.arange(int(np.floor((b - a) / step + 1e-9)) + 1) for a, b in iv]
        t = np.concatenate(ts) if ts else np.zeros(0)
        if t.size == 0:
            raise ValueError(f"{name}: no ZUPT epochs in the intervals")
        return cls(t, sigma_mps, None, name)


@dataclass(frozen=True)
class BodyVelocity:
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
        t = _check_times(self.t_s, self.name)
        v = _check_array(self.v_b, (t.size, 3), "v_b", self.name)
        if not np.isfinite(v).any(axis=1).all():
            raise ValueError(f"{self.name}: every epoch needs at least one measured component")
        s = np.asarray(self.sigma_mps, dtype=float)
        s = np.broadcast_to(s, (t.size, 3)).copy() if s.ndim <= 1 else s
        if s.shape != (t.size, 3) or np.any(~(s[np.isfinite(v)] > 0)):
            raise ValueError(f"{self.name}: `sigma_mps` must be positive, shape (3,) or ({t.size}, 3)")
        object.__setattr__(self, "t_s", t)
        object.__setattr__(self, "v_b", v)
        object.__setattr__(self, "sigma_mps", s)

    @classmethod
    def constraints(cls, t_s, sigma_mps=0.05, speed_mps=None, odometer_sigma_mps=None, name="NHC/odometer"):
        """Lateral and vertical zero velocity at ``t_s``, with the odometer speed where given."""
        t = np.asarray(t_s, dtype=float)
        fwd = np.full(t.size, np.nan) if speed_mps is None else np.asarray(speed_mps, dtype=float)
        v = np.column_stack([fwd, np.zeros(t.size), np.zeros(t.size)])
        so = np.nan if odometer_sigma_mps is None else odometer_sigma_mps
        return cls(t, v, np.array([so, sigma_mps, sigma_mps]), name)


def read_odometer_csv(path, sigma_mps, nhc_sigma_mps=None):
    """Odometer speeds ``time_s, speed_mps[, sigma_mps]`` → :class:`BodyVelocity` (+ NHC if its σ is given)."""
    name = str(path)
    _, d, _ = read_table_csv(path, ("time_s", "speed_mps"), optional=("sigma_mps",), name=name)
    t = d["time_s"]
    so = d.get("sigma_mps", np.full(t.size, float(sigma_mps)))
    lat = np.zeros(t.size) if nhc_sigma_mps is not None else np.full(t.size, np.nan)
    v = np.column_stack([d["speed_mps"], lat, lat])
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
        raise ValueError(f"{name}: time_s is not a number at rows {_runs(np.flatnonzero(bad_t) + 2)} "
                         "(1-based, header = row 1)")
    none = ~np.isfinite(x).all(axis=1)
    if none.all():
        raise ValueError(f"{name}: no row has a {what} fix (every row has NaN/empty values)")
    if none.any():
        warnings.warn(f"{name}: {int(none.sum())} row(s) without a {what} fix (NaN/empty) at rows "
                      f"{_runs(np.flatnonzero(none) + 2)} (1-based, header = row 1): skipped", stacklevel=3)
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


# ---------------------------------------------------------------------------------- writing
def check_outputs(outputs, inputs, files=()):
    """Refuse, before any work, an output path that is one of the inputs (same file once resolved), and a file
    output that cannot be written where it is asked for.

    Parameters
    ----------
    outputs, inputs : sequence of str or path-like
    files : sequence of (str or path-like, str)
        File outputs with the option that names them (e.g. ``("field.json", "--recalibrate")``): each must not be
        an existing directory, and its directory must exist and be writable (found out after an hour's run, the
        run was lost).
    """
    import os
    from pathlib import Path

    for f, flag in files:
        q = Path(f)
        d = q.parent if str(q.parent) else Path(".")
        if q.is_dir():
            raise ValueError(f"{flag} {f}: is a directory; give a file name")
        if not d.is_dir():
            raise ValueError(f"{flag} {f}: the directory {d} does not exist")
        if not os.access(d, os.W_OK):
            raise ValueError(f"{flag} {f}: the directory {d} is not writable")

    ins = {}
    for p in inputs:
        q = Path(p)
        if q.exists():
            ins[os.path.realpath(q)] = str(p)
    for o in outputs:
        r = os.path.realpath(Path(o))
        if r in ins:
            raise ValueError(f"{o}: the output would overwrite the input {ins[r]}; choose another output path")


def atomic_write(path, write):
    """Write a file through a temporary file beside it, fsync, then rename (all or nothing).

    Parameters
    ----------
    path : str or path-like
    write : callable
        ``write(fh)`` writes the content to a text file handle.
    """
    import os
    import tempfile
    from pathlib import Path

    p = Path(path)
    d = p.parent if str(p.parent) else Path(".")
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".part", dir=d)
    try:
        with os.fdopen(fd, "w", newline="", encoding="utf-8") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, p)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def write_columns_csv(path, cols, fmt="%.17g"):
    """Write a dict of equal-length (K,) arrays as a CSV (atomically), every value finite or NaN.

    Parameters
    ----------
    path : str or path-like
    cols : dict of str → ndarray, shape (K,)
    fmt : str
        printf format of the numbers (default: round-trip exact).
    """
    names = list(cols)
    arr = np.column_stack([np.asarray(cols[n], dtype=float) for n in names])
    if np.isinf(arr).any():
        bad = names[int(np.flatnonzero(np.isinf(arr).any(axis=0))[0])]
        raise ValueError(f"{path}: column {bad} holds infinite values; nothing written")

    def w(fh):
        fh.write(",".join(names) + "\n")
        np.savetxt(fh, arr, fmt=fmt, delimiter=",")

    atomic_write(path, w)


def write_json(path, obj):
    """Write JSON atomically; non-finite numbers are refused (JSON has none)."""
    import json

    def clean(v, where):
        if isinstance(v, dict):
            return {k: clean(x, f"{where}.{k}") for k, x in v.items()}
        if isinstance(v, list | tuple):
            return [clean(x, where) for x in v]
        if isinstance(v, float | np.floating):
            if np.isinf(v):
                raise ValueError(f"{path}: {where.lstrip('.')} is infinite; nothing written")
            return None if np.isnan(v) else float(v)
        if isinstance(v, np.integer):
            return int(v)
        return v

    text = json.dumps(clean(obj, ""), indent=1, allow_nan=False)
    atomic_write(path, lambda fh: fh.write(text + "\n"))


OUTPUT_MARKER = ".insthermal-output"


def check_output_dir(path):
    """Check before any work that ``path`` can take a command's output set.

    It must be a new directory, an empty one, or one that insthermal wrote before (it holds the
    marker file); a directory holding other files is refused rather than replaced.
    """
    from pathlib import Path

    p = Path(path)
    if p.exists() and not p.is_dir():
        raise ValueError(f"{p}: exists and is not a directory; OUTDIR must be a directory")
    if p.is_dir() and any(p.iterdir()) and not (p / OUTPUT_MARKER).exists():
        raise ValueError(f"{p}: the directory holds files insthermal did not write; choose a new or empty OUTDIR "
                         "(nothing is replaced there)")
    return p


class staged_output_dir:
    """Write a set of outputs together: into a hidden directory beside OUTDIR, then swap it in.

    A run leaves either the complete new set or the previous state (no stale or half-written
    files). Use as ``with staged_output_dir(outdir) as d: ...`` and write into ``d``.
    """

    def __init__(self, path):
        self.path = check_output_dir(path)

    def __enter__(self):
        import tempfile
        from pathlib import Path

        parent = self.path.resolve().parent
        parent.mkdir(parents=True, exist_ok=True)
        self.tmp = Path(tempfile.mkdtemp(prefix=f".{self.path.name}.", suffix=".part", dir=parent))
        return self.tmp

    def __exit__(self, exc_type, exc, tb):
        import os
        import shutil

        if exc_type is not None:
            shutil.rmtree(self.tmp, ignore_errors=True)
            return False
        (self.tmp / OUTPUT_MARKER).write_text("written by insthermal; the directory is replaced by the next run\n")
        target = self.path.resolve()
        if target.exists():
            old = self.tmp.with_name(self.tmp.name + ".old")
            os.rename(target, old)
            os.rename(self.tmp, target)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.rename(self.tmp, target)
        return False


def _spec(v):
    return "%.15g" if np.asarray(v).dtype.kind == "f" else "%d"


def _rewrite_chunk(bodies, kp, rep_vals, add_vals, layout):
    """The output text of one chunk of data lines (a top-level function: it runs in worker processes too)."""
    nk = int(np.count_nonzero(kp))
    sep, ending, nfield = layout["sep"], layout["ending"], layout["nfield"]
    fmt_r, fmt_a = ",".join(layout["spec_r"]), ",".join(layout["spec_a"])

    def rows(fmt, arrays):
        if not arrays:
            return [""] * nk
        return [fmt % t for t in zip(*(v.tolist() for v in arrays), strict=True)]

    tails = rows(fmt_a, add_vals)
    cols = layout["cols"]
    if layout["contiguous"]:
        rtx = rows(fmt_r, rep_vals)
        c0, c1 = cols[0], cols[-1] + 1
    else:
        rc = [(c, list(map(sp.__mod__, v.tolist()))) for c, v, sp in zip(cols, rep_vals, layout["spec_r"],
                                                                           strict=True)]
    buf = []
    jj = 0
    for body, k in zip(bodies, kp.tolist(), strict=True):
        if not k:
            continue
        fields = body.split(",")
        quoted = len(fields) != nfield and '"' in body
        if quoted:
            # a quoted field with a comma inside: the only case a plain split gets wrong
            fields = next(csv.reader([body]))
        if layout["contiguous"] and not quoted:
            fields[c0:c1] = [rtx[jj]]
        elif layout["contiguous"]:
            fields[c0:c1] = rtx[jj].split(",")
        else:
            for c, vals in rc:
                fields[c] = vals[jj]
        if quoted:
            sio = io.StringIO()
            csv.writer(sio, lineterminator="").writerow(fields)
            buf.append(sio.getvalue() + sep + tails[jj])
        else:
            buf.append(",".join(fields) + sep + tails[jj])
        jj += 1
    return ending.join(buf) + ending if buf else ""


def rewrite_record_csv(src, dst, keep, replace, added):
    """Copy a record CSV line by line, replacing some columns' numbers and appending columns.

    Every field of a column not in ``replace`` is carried byte for byte (time stamps included);
    replaced and added numbers are written in the shortest form that reads back to the same
    double. The copy goes through a temporary file beside ``dst`` (all or nothing).

    Parameters
    ----------
    src, dst : str or path-like
    keep : ndarray of bool, shape (N,)
        Which data rows (non-blank lines after the header, in order) are written.
    replace : dict of str → ndarray, shape (K,)
        New values of existing columns, K = keep.sum().
    added : dict of str → ndarray, shape (K,)
        Columns appended after the existing ones (integers are written as integers).
    """
    name = str(src)
    keep = np.asarray(keep, dtype=bool)
    K = int(keep.sum())
    with _open_text(src, name) as fh:
        header_line = fh.readline()
        header = _parse_header(header_line, name)
        # a column to append that exists already (a record compensated before) is replaced in place
        replace = dict(replace)
        for k in [k for k in added if k in header]:
            replace[k] = added[k]
        added = {k: v for k, v in added.items() if k not in header}
        idx = {c: header.index(c) for c in replace}
        for k, v in list(replace.items()) + list(added.items()):
            if len(v) != K:
                raise ValueError(f"{k}: {len(v)} values for {K} rows")
        # numbers → text a chunk at a time (bounded memory), a row's numbers in one %-format (the fastest
        # formatting Python has); 15 significant digits: every decimal of ≤ 15 digits comes back as written
        rep = sorted(((idx[c], np.asarray(v)) for c, v in replace.items()), key=lambda x: x[0])
        add = [np.asarray(v) for v in added.values()]
        cols_r = [c for c, _ in rep]
        layout = {"cols": cols_r, "nfield": len(header), "sep": "," if added else "",
                  "contiguous": bool(rep) and cols_r == list(range(cols_r[0], cols_r[0] + len(cols_r))),
                  "spec_r": [_spec(v) for _, v in rep], "spec_a": [_spec(v) for v in add]}
        sep = layout["sep"]
        ending = "\r\n" if header_line.endswith("\r\n") else "\n"
        layout["ending"] = ending
        # the formatting is the work: on a large file, two processes format the chunks in turn
        pool = None
        if K > 1_000_000 and (os.cpu_count() or 1) > 1:
            import multiprocessing
            from concurrent.futures import ProcessPoolExecutor

            pool = ProcessPoolExecutor(max_workers=min(2, os.cpu_count()),
                                       mp_context=multiprocessing.get_context("spawn"))

        def write(out):
            import itertools
            from collections import deque

            out.write(header_line.rstrip("\r\n") + sep + ",".join(added) + ending)
            i = j = 0
            pending = deque()
            while True:
                chunk = list(itertools.islice(fh, 200_000))
                if not chunk:
                    break
                bodies = [x.rstrip("\r\n") for x in chunk]
                bodies = [x for x in bodies if x.strip()]
                if i + len(bodies) > keep.size:
                    raise ValueError(f"{name}: more data rows than were read; the file changed while being read")
                kp = keep[i:i + len(bodies)]
                nk = int(kp.sum())
                args = (bodies, kp, [v[j:j + nk] for _, v in rep], [v[j:j + nk] for v in add], layout)
                if pool is None:
                    out.write(_rewrite_chunk(*args))
                else:
                    pending.append(pool.submit(_rewrite_chunk, *args))
                    while len(pending) > 3:  # bounded memory: at most a few chunks in flight
                        out.write(pending.popleft().result())
                i += len(bodies)
                j += nk
            while pending:
                out.write(pending.popleft().result())
            if j != K:
                raise ValueError(f"{name}: {j} data rows written, {K} expected; the file changed while being read")

        try:
            atomic_write(dst, write)
        finally:
            if pool is not None:
                pool.shutdown(cancel_futures=True)
        return



GLITCH_POLICIES = ("exclude", "keep", "error")


def find_glitches(t_s, temp_c, gyro, max_temp_rate_cps=1.0, spike_sigma=50.0, block=64):
    """Samples no physical thermal record can hold: temperature jumps and gyro spikes.

    - a temperature jump: |ΔT|/Δt above ``max_temp_rate_cps`` (°C/s) to the previous *and* the next
      sample (a housing does not move by 1 °C in a second; a step that stays is a level change, kept);
    - a gyro spike: a sample further than ``spike_sigma`` robust σ (1.4826·MAD of the deviations) from
      the median of its block of ``block`` samples, per axis.

    Parameters
    ----------
    t_s : ndarray, shape (N,)
    temp_c : ndarray, shape (N,)
    gyro : ndarray, shape (N, 3)
        Any unit (only compared with itself).

    Returns
    -------
    temp_bad, gyro_bad : ndarray of bool, shape (N,)
    """
    t = np.asarray(t_s, dtype=float)
    T = np.asarray(temp_c, dtype=float)
    g = np.asarray(gyro, dtype=float)
    n = t.size
    temp_bad = np.zeros(n, dtype=bool)
    ch = np.flatnonzero(np.diff(T) != 0) + 1  # where a new reading appears (a logger holds the last one)
    if ch.size >= 2:
        # the rate of each change over the time since the previous change: a held 1 Hz reading logged at 1 kHz
        # steps by 0.01 °C after a second, not in a millisecond
        prev_t = t[np.r_[0, ch[:-1]]]
        rate = np.abs(T[ch] - T[ch - 1]) / np.maximum(t[ch] - prev_t, 1e-12)
        jump = rate > max_temp_rate_cps
        for k in np.flatnonzero(jump):
            # entered by a jump and left by the next change if that is a jump back within 60 s
            if k + 1 < ch.size and jump[k + 1] and t[ch[k + 1]] - t[ch[k]] <= 60.0:
                temp_bad[ch[k]:ch[k + 1]] = True
    gyro_bad = np.zeros(n, dtype=bool)
    m = (n // block) * block
    if m >= block:
        gb = g[:m].reshape(-1, block, 3)
        dev = np.abs(gb - np.median(gb, axis=1, keepdims=True)).reshape(-1, 3)
        s = 1.4826 * np.median(dev, axis=0)
        s = np.where(s > 0, s, np.inf)
        gyro_bad[:m] = np.any(dev > spike_sigma * s, axis=1)
    return temp_bad, gyro_bad


def screen_glitches(record, policy="exclude", **kw):
    """Apply :func:`find_glitches` to a record: report (warning), drop or refuse.

    Returns
    -------
    ThermalRecord
        The record without the glitch samples (``exclude``), or unchanged (``keep``).
    """
    if policy not in GLITCH_POLICIES:
        raise ValueError(f"`glitch` must be one of {', '.join(GLITCH_POLICIES)}, got {policy!r}")
    tb, gb = find_glitches(record.t_s, record.temp_c, record.gyro, **kw)
    bad = tb | gb
    if not bad.any():
        return record
    parts = []
    if tb.any():
        parts.append(f"{int(tb.sum())} temperature sample(s) jumping faster than {kw.get('max_temp_rate_cps', 1.0):g} "
                     f"°C/s (rows {_runs(np.flatnonzero(tb) + 2)})")
    if gb.any():
        parts.append(f"{int(gb.sum())} gyro spike(s) beyond {kw.get('spike_sigma', 50.0):g} robust σ "
                     f"(rows {_runs(np.flatnonzero(gb) + 2)})")
    msg = f"{record.name}: glitches: " + "; ".join(parts)
    if policy == "error":
        raise ValueError(msg + " (--glitch keep to use them, exclude to drop them)")
    if policy == "keep":
        warnings.warn(msg + "; kept (--glitch keep)", RecordWarning, stacklevel=2)
        return record
    warnings.warn(msg + "; left out of the fit and the calibrated range", RecordWarning, stacklevel=2)
    return record.select(~bad)


TEMPERATURE_UNITS = ("C", "K", "F")


def to_celsius(x, unit="C", name="temperature_unit"):
    """Temperatures in ``unit`` (C, K or F) → °C."""
    u = str(unit).strip().upper().lstrip("°")
    if u not in TEMPERATURE_UNITS:
        raise ValueError(f"`{name}`: unknown temperature unit {unit!r}; expected one of {', '.join(TEMPERATURE_UNITS)}")
    x = np.asarray(x, dtype=float)
    return x if u == "C" else x - 273.15 if u == "K" else (x - 32.0) * 5.0 / 9.0


def check_plausible_rate(gyro_rps, declared_unit, name="record"):
    """Warn when rates are implausible for a thermal record in the declared unit (a unit mix-up).

    A static unit sees earth rate (7.3e-5 rad/s) plus a bias; a median magnitude above 0.05 rad/s (10 000 °/h)
    means the numbers are probably in a smaller unit than declared (deg/h given as rad/s).
    """
    g = np.asarray(gyro_rps, dtype=float)
    med = float(np.nanmedian(np.abs(g))) if g.size else 0.0
    if med > 0.05:
        warnings.warn(f"{name}: median gyro magnitude {med:.3g} rad/s ({med * 206264.8:.3g} deg/h) with gyro_unit="
                      f"{declared_unit!r}: far above any static rate; is the unit right?", RecordWarning, stacklevel=3)


def parse_column_map(text):
    """``time=t,temperature=T_imu,gyro_x=wx`` → {contract name: file name} (``time``/``temperature`` accepted)."""
    alias = {"time": "time_s", "temperature": "temperature_c", "temp": "temperature_c"}
    known = set(REQUIRED_COLUMNS) | set(NAV_COLUMNS) | set(POSITION_COLUMNS) | set(VELOCITY_COLUMNS)
    out = {}
    if not text:
        return out
    for part in str(text).split(","):
        if "=" not in part:
            raise ValueError(f"--columns: {part!r} is not NAME=FILE_COLUMN (e.g. time=t,gyro_x=wx)")
        k, v = (x.strip() for x in part.split("=", 1))
        k = alias.get(k, k)
        if k not in known:
            raise ValueError(f"--columns: unknown column {k!r}; expected one of {', '.join(sorted(known))}")
        if not v:
            raise ValueError(f"--columns: no file column given for {k}")
        out[k] = v
    return out


TIME_FORMATS = ("s", "ms", "iso")


def _read_time_column(path, header, name, time_format, columns=None):
    """The ``time_s`` column as seconds: numbers in s or ms, or ISO-8601 stamps (seconds since 1970, UTC)."""
    if time_format not in TIME_FORMATS:
        raise ValueError(f"--time-format: unknown {time_format!r}; expected one of {', '.join(TIME_FORMATS)}")
    fname = (columns or {}).get("time_s", "time_s")
    i = [h.strip().strip('"') for h in header].index(fname)
    with _open_text(path, name) as fh:
        fh.readline()
        raw = np.loadtxt(fh, delimiter=",", usecols=[i], dtype=str, comments=None, ndmin=1)
    raw = np.char.strip(np.char.strip(raw), '"')
    try:
        stamps = raw.astype("datetime64[ns]")
    except ValueError as e:
        bad = next((k for k, x in enumerate(raw) if not _is_iso(x)), 0)
        raise ValueError(f"{name}: row {bad + 2}, column {fname}: not an ISO-8601 time stamp: {raw[bad]!r} "
                         f"({e})") from None
    if np.isnat(stamps).any():
        k = int(np.flatnonzero(np.isnat(stamps))[0])
        raise ValueError(f"{name}: row {k + 2}, column {fname}: empty time stamp")
    return (stamps - np.datetime64("1970-01-01T00:00:00", "ns")).astype(np.int64) / 1e9


def _is_iso(x):
    try:
        np.datetime64(x)
        return True
    except ValueError:
        return False


def _header_of(path, name):
    with _open_text(path, name) as fh:
        return _parse_header(fh.readline(), name)
