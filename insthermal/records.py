"""Thermal records: CSV I/O, validation, block averaging to the temperature rate.

A record is time (s), temperature (°C) and a gyro triad. In the CSV the gyro is in
a user unit (deg/h by default); inside, :class:`ThermalRecord` holds rad/s. Columns
other than the five known ones are carried through untouched (as text), so that
``insthermal compensate`` writes back every input row and column.
"""

from __future__ import annotations

import csv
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
        msg = f"{name}: {idx.size} row(s) with NaN/inf values at data rows {_runs(idx)}"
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
            f"first at data row {k[0] + 1} (t = {t[k[0] + 1]!r} s after {t[k[0]]!r} s)"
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


def read_record_csv(path, gyro_unit="deg/h", drop_nonfinite=False, skip_s=None, until_s=None):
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

    Returns
    -------
    ThermalRecord
    """
    factor = gyro_unit_factor(gyro_unit)
    unit = canonical_gyro_unit(gyro_unit)
    name = str(path)
    with open(path, newline="", encoding="utf-8") as fh:
        reader = csv.reader(fh)
        try:
            header = [h.strip() for h in next(reader)]
        except StopIteration:
            raise ValueError(f"{name}: empty file, expected a header row") from None
        missing = [c for c in REQUIRED_COLUMNS if c not in header]
        if missing:
            raise ValueError(f"{name}: missing column(s) {', '.join(missing)}; found {', '.join(header)}")
        dup = sorted({h for h in header if header.count(h) > 1})
        if dup:
            raise ValueError(f"{name}: duplicate column name(s) {', '.join(dup)}")
        rows = [r for r in reader if r and any(x.strip() for x in r)]
    if not rows:
        raise ValueError(f"{name}: no data rows")
    short = [i + 1 for i, r in enumerate(rows) if len(r) != len(header)]
    if short:
        raise ValueError(f"{name}: {len(short)} row(s) do not have {len(header)} fields, first data row {short[0]}")
    cols = list(zip(*rows, strict=True))

    def _num(cname):
        raw = cols[header.index(cname)]
        out = np.empty(len(raw))
        for i, v in enumerate(raw):
            v = v.strip()
            try:
                out[i] = float(v) if v else np.nan
            except ValueError:
                raise ValueError(f"{name}: column {cname!r}, data row {i + 1}: not a number: {v!r}") from None
        return out

    t = _num("time_s")
    T = _num("temperature_c")
    g = np.column_stack([_num(c) for c in GYRO_COLUMNS]) * factor
    extra = {h: np.asarray(cols[i], dtype=object) for i, h in enumerate(header) if h not in REQUIRED_COLUMNS}
    t, T, g, keep = validate_series(t, T, g, name, drop_nonfinite=drop_nonfinite)
    rec = ThermalRecord(t, T, g, name=name, gyro_unit=unit, columns=tuple(header),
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
