"""Screening of what a record holds: array and time-stamp checks, gaps, glitches, unit plausibility.

Every check names the record and the 1-based file row (the header is row 1), so that a user can find the
sample in their own file.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

__all__ = ["RecordWarning", "row_spans", "real_array", "is_positive_number", "bound_text", "check_square_safe",
           "SQUARE_SAFE", "check_array", "check_times", "check_time_range", "find_gaps", "GLITCH_POLICIES",
           "find_glitches", "screen_glitches", "check_plausible_rate", "check_known_keys"]


class RecordWarning(UserWarning):
    """Something in a record was repaired or dropped (rows with NaN, trimmed spans)."""


def row_spans(idx):
    """Compress sorted indices to 'a–b' ranges for messages."""
    if idx.size == 0:
        return ""
    breaks = np.flatnonzero(np.diff(idx) != 1)
    starts = np.r_[idx[0], idx[breaks + 1]]
    ends = np.r_[idx[breaks], idx[-1]]
    parts = [f"{a}" if a == b else f"{a}–{b}" for a, b in zip(starts, ends, strict=True)]
    more = "" if len(parts) <= 5 else f" and {len(parts) - 5} more spans"
    return ", ".join(parts[:5]) + more


def real_array(a, name, where=None):
    """``a`` as a contiguous float array, refusing what is not real numbers.

    numpy converts a complex array by dropping its imaginary part (with only a warning), booleans to 0/1 and
    ``None`` to NaN: each would go on as numbers nobody gave. Refused by name instead.

    Parameters
    ----------
    a : array_like
    name : str
        The parameter or column, as the message names it.
    where : str, optional
        The record or file, prefixed to the message.

    Returns
    -------
    ndarray of float64, any shape
    """
    pre = f"{where}: " if where else ""
    if a is None:
        raise TypeError(f"{pre}`{name}` is missing (None)")
    if isinstance(a, str | bytes):
        raise TypeError(f"{pre}`{name}` must be numbers, got the text {a[:40]!r}")
    arr = np.asarray(a)
    kind = arr.dtype.kind
    if kind == "c":
        raise TypeError(f"{pre}`{name}` is complex ({arr.dtype}); give real numbers (its .real, if that is meant)")
    if kind == "b":
        raise TypeError(f"{pre}`{name}` is boolean, not numbers")
    try:
        arr = np.asarray(arr, dtype=float)
    except (TypeError, ValueError) as e:  # (objects, text cells)
        raise TypeError(f"{pre}`{name}` must be numbers, got {arr.dtype} ({str(e)[:60]})") from None
    return arr if arr.flags.c_contiguous else np.ascontiguousarray(arr)  # (ascontiguousarray makes a scalar 1-D)


SQUARE_SAFE = 1e150
"""Largest magnitude whose square stays in the float range (a sum of squares, a norm, a Gaussian's exponent)."""


def check_square_safe(a, name):
    """Refuse a finite array holding values beyond :data:`SQUARE_SAFE`, naming ``name``: their squares would
    overflow to inf, and what is computed from them to NaN."""
    top = float(np.max(np.abs(a))) if np.size(a) else 0.0
    if top > SQUARE_SAFE:
        raise ValueError(f"`{name}` holds values up to {top:.3g}, beyond {bound_text(SQUARE_SAFE)}, where their "
                         "squares leave the float range")


def bound_text(x):
    """A bound as the messages and the guide write it: 0.1, 100, 1e-3, 1e9 (not Python's 0.001 or 1e+09)."""
    if x == 0 or 1e-2 <= abs(x) < 1e4:
        return f"{x:g}"
    mant, exp = f"{x:e}".split("e")
    return f"{float(mant):g}e{int(exp)}"


def is_positive_number(x):
    """A finite real number above 0 (not a bool, a string or an array of several): what every length, rate and σ
    must be."""
    if isinstance(x, np.ndarray) and x.ndim == 0:
        x = x[()]
    return bool(isinstance(x, int | float | np.integer | np.floating) and not isinstance(x, bool | np.bool_)
                and math.isfinite(x) and x > 0)


def check_array(a, shape, name, where):
    a = real_array(a, name, where)
    if a.shape != shape:
        raise ValueError(f"{where}: `{name}` must have shape {shape}, got {a.shape}")
    return a


def check_times(t, where, what="time_s"):
    t = real_array(t, what, where)
    if t.ndim != 1 or t.size < 1:
        raise ValueError(f"{where}: `{what}` must have shape (N,) with N ≥ 1, got {t.shape}")
    if not np.all(np.isfinite(t)):
        k = int(np.flatnonzero(~np.isfinite(t))[0])
        raise ValueError(f"{where}: `{what}` is not finite at row {k + 2} (1-based, header = row 1)")
    check_time_range(t, f"{where}: `{what}`")
    d = np.diff(t)
    if np.any(d <= 0):
        k = int(np.flatnonzero(d <= 0)[0])
        kind = "duplicate" if d[k] == 0 else "unsorted"
        raise ValueError(f"{where}: `{what}` must be strictly increasing; {kind} time at row {k + 3} "
                         f"(1-based, header = row 1): {float(t[k + 1])!r} s after {float(t[k])!r} s")
    return t


def as_float(x):
    try:
        return float(x) if not isinstance(x, bool | str) else float("nan")
    except (TypeError, ValueError):
        return float("nan")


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


GLITCH_POLICIES = ("exclude", "keep", "error")


def find_glitches(t_s, temp_c, gyro, max_temp_rate_cps=1.0, spike_sigma=50.0, block=64):
    """Samples no physical thermal record can hold: temperature jumps and gyro spikes.

    - a temperature jump: abs(ΔT)/Δt above ``max_temp_rate_cps`` (°C/s) to the previous *and* the next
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
                     f"°C/s (rows {row_spans(np.flatnonzero(tb) + 2)})")
    if gb.any():
        parts.append(f"{int(gb.sum())} gyro spike(s) beyond {kw.get('spike_sigma', 50.0):g} robust σ "
                     f"(rows {row_spans(np.flatnonzero(gb) + 2)})")
    msg = f"{record.name}: glitches: " + "; ".join(parts)
    if policy == "error":
        raise ValueError(msg + " (--glitch keep to use them, exclude to drop them)")
    if policy == "keep":
        warnings.warn(msg + "; kept (--glitch keep)", RecordWarning, stacklevel=2)
        return record
    warnings.warn(msg + "; left out of the fit and the calibrated range", RecordWarning, stacklevel=2)
    return record.select(~bad)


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
    # and the other side: a static gyro triad senses the earth rate, 15 deg/h in all; a median rate vector a
    # hundredth of it is rad/s (or mrad/s) read as deg/h, unless the lab removed the earth rate
    norm = float(np.nanmedian(np.linalg.norm(g, axis=1))) if g.ndim == 2 and g.shape[0] else np.inf
    if 0 < norm < 7.2921e-7:
        warnings.warn(f"{name}: median rate vector {norm * 206264.8:.3g} deg/h with gyro_unit={declared_unit!r}: "
                      "under a hundredth of the earth rate (15 deg/h) a static triad senses; is the unit right "
                      "(rad/s read as deg/h?) or was the earth rate removed?", RecordWarning, stacklevel=3)


def check_nav_units(record, gyro_unit, accel_unit, increments=False, gyro_range_dps=None, accel_range_g=None):
    """Refuse a navigation record whose numbers cannot be in the declared units (both sides).

    A unit on the earth measures a specific force of about 1 g whatever it does (a vehicle's accelerations are a
    fraction of it): a median magnitude outside 0.5–2 g means the accelerometer unit is wrong (g given as m/s² reads
    0.1 g; m/s² given as g, 9.8 g) or the columns are not what they are said to be (rates read as increments). A
    median rotation rate above 200 °/s (or half the specification's range) is no vehicle's, hand's or bench's: the
    gyro unit is too small (deg/h given as rad/s reads 660 °/s for a static FOG).

    Raises
    ------
    ValueError
        Naming the median, the declared unit and what the other units would give.
    """
    from insthermal.units import G0

    iv = record.intervals()
    f = np.linalg.norm(record.dv, axis=1) / iv
    w = np.linalg.norm(record.dtheta, axis=1) / iv
    fm, wm = float(np.median(f)), float(np.degrees(np.median(w)))
    what = "increments (--increments)" if increments else f"--accel-unit {accel_unit}"
    if not 0.5 * G0 < fm < 2.0 * G0:
        raise ValueError(f"{record.name}: the median specific force is {fm:.4g} m/s² ({fm / G0:.3g} g) read as "
                         f"{what}; a unit on the earth measures about {G0:.2f} m/s² — is the unit right (g ↔ m/s² is "
                         f"a factor {G0:.2f}), or are these rates read as increments?")
    # a single sample beyond the sensor's range (1.5 × the specification's, or any sensor's: 100 000 °/s and
    # 1 000 g): a corrupt row, the wrong unit, or a specification that is not this unit's
    rng = (1.0e5 if gyro_range_dps is None else 1.5 * gyro_range_dps,
           1.0e3 * G0 if accel_range_g is None else 1.5 * accel_range_g * G0)
    given = (gyro_range_dps is not None, accel_range_g is not None)
    # per axis, as a range is specified (a turn about a diagonal may read √3 × one axis's range in magnitude)
    wa = np.degrees(np.max(np.abs(record.dtheta), axis=1) / iv)
    fa = np.max(np.abs(record.dv), axis=1) / iv
    for k, (x, top, u, key) in enumerate(((wa, rng[0], "deg/s", "range_dps"), (fa, rng[1], "m/s²", "range_g"))):
        over = ~(x <= top)
        if over.any():
            i = int(np.flatnonzero(over)[0])
            beyond, why = ((f"1.5 × the specification's range ({key})",
                            "a corrupt row, the wrong unit, or a specification that is not this unit's") if given[k]
                           else ("any sensor's range", "a corrupt row, or the wrong unit"))
            raise ValueError(f"{record.name}: the {'gyro' if k == 0 else 'accelerometer'} sample at row {i + 2} "
                             f"(1-based, header = row 1; t = {float(record.t_s[i]):.6g} s) reads {float(x[i]):.4g} "
                             f"{u}, beyond {beyond} ({top:.4g} {u}): {why}")
    limit = 200.0 if gyro_range_dps is None else min(200.0, 0.5 * gyro_range_dps)
    if wm > limit:
        how = "increments (--increments)" if increments else f"--gyro-unit {gyro_unit}"
        raise ValueError(f"{record.name}: the median rotation rate is {wm:.4g} deg/s read as {how}, above {limit:g} "
                         "deg/s — no vehicle turns that fast half of the time: is the unit right (deg/h read as rad/s "
                         "is a factor 206 265)?")


# One table of physical limits, checked at every edge (files, options, the Python API) before any work and on the
# solution before it is written: (low, high, unit as stated in messages). Generous: any vehicle, aircraft, bench.
LIMITS = {
    "latitude_rad": (-math.pi / 2, math.pi / 2, "rad (±90°)"),
    "longitude_rad": (-2 * math.pi, 2 * math.pi, "rad (±360°)"),
    "height_m": (-1.2e4, 1.0e5, "m (−12 km … 100 km)"),
    "speed_mps": (0.0, 1.0e4, "m/s"),
    "odometer_speed_mps": (-1.0e3, 1.0e3, "m/s"),
    "roll_rad": (-math.pi, math.pi, "rad (±180°)"),
    "pitch_rad": (-math.pi / 2, math.pi / 2, "rad (±90°)"),
    "yaw_rad": (-2 * math.pi, 2 * math.pi, "rad (±360°)"),
    "imu_rate_hz": (1.0, 1.0e4, "Hz"),
    # a GPS or UNIX time in seconds is ~1e9 s; a stamp of 1e12 "s" is a UNIX time in ms, µs or ns
    "time_s": (-1.0e12, 1.0e12, "s (is the time column in seconds?)"),
    "record_span_s": (0.0, 1.0e9, "s (31.7 years; is the time column in seconds?)"),
}
"""Physical ranges of what insthermal reads and writes (SI inside; the messages say the unit)."""


def check_time_range(t, where):
    """Finite time stamps ``t`` (N,) in seconds: each within ``LIMITS['time_s']`` and their span within
    ``LIMITS['record_span_s']`` (a UNIX time in ms, µs or ns is not seconds)."""
    check_range(t, "time_s", where, rows=True)
    check_range(t[-1] - t[0], "record_span_s", where)


def check_range(values, what, where, rows=None, deg=False):
    """Refuse values outside ``LIMITS[what]`` naming ``where``, the first offending row (1-based, header = row 1, when
    ``rows``) and the value.

    Parameters
    ----------
    values : array_like
    what : str
        A key of :data:`LIMITS`.
    where : str
        The file, option or argument, as the message should name it.
    rows : bool
        Values are per file row (row i+2 for index i).
    deg : bool
        Say the value in degrees too (radians inside).
    """
    lo, hi, unit = LIMITS[what]
    v = np.asarray(values, dtype=float)
    bad = ~((v >= lo) & (v <= hi))
    if bad.any():
        i = np.unravel_index(int(np.flatnonzero(bad.reshape(-1))[0]), v.shape) if v.ndim else ()
        x = float(v[i]) if v.ndim else float(v)
        shown = f"{x!r}" + (f" rad ({math.degrees(x):.6g}°)" if deg and math.isfinite(x) else "")
        at = f" at row {i[0] + 2} (1-based, header = row 1)" if rows and v.ndim else ""
        name = what.rsplit("_", 1)[0].replace("_", " ")
        raise ValueError(f"{where}: {name} {shown}{at} is outside its physical range {lo:g} … {hi:g} {unit}")


def check_known_keys(d, allowed, where):
    """Refuse a JSON object's keys outside ``allowed``, naming them: a misspelt field is otherwise ignored, silently
    (a versioned file adds fields with a new version, so an unknown one is an edit, not a newer writer)."""
    unknown = sorted(set(d) - set(allowed))
    if unknown:
        raise ValueError(f"{where}: unknown field(s) {', '.join(map(repr, unknown))}; expected "
                         f"{', '.join(f'`{k}`' for k in allowed)}")
