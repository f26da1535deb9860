"""Units declared in the files insthermal writes, and checked by every reader: the units sidecar
(``imu.units.json``) and the in-file units line (``# insthermal units: gyro=deg/h``)."""

from __future__ import annotations

import os

__all__ = ["UNITS_PREFIX", "units_line", "units_path", "write_units", "declared_units", "resolve_unit"]


UNITS_PREFIX = "# insthermal units:"
"""A units line a CSV may open with (``# insthermal units: gyro=deg/h, accel=m/s2``), the in-file form of the units
sidecar (:func:`write_units`): every reader checks either against what it is told."""


def units_line(**units):
    """A units line (keys ``gyro``, ``accel``, ``temperature``, ``time``), with its newline."""
    return UNITS_PREFIX + " " + ", ".join(f"{k}={v}" for k, v in units.items()) + "\n"


def units_path(path):
    """The units sidecar of a CSV: ``imu.csv`` → ``imu.units.json``."""
    from pathlib import Path

    return Path(path).with_suffix(".units.json")


def write_units(path, **units):
    """Write the units sidecar of the CSV ``path`` (``{"gyro": "deg/h", "accel": "m/s2"}``): a file insthermal
    writes says its units beside it, every reader checks them, and the CSV itself stays plain for other tools."""
    import json

    from insthermal.fileio import atomic_write

    body = json.dumps({"format": "insthermal-units", "file": os.path.basename(str(path)), **units}, indent=1) + "\n"
    atomic_write(units_path(path), lambda fh: fh.write(body))


def declared_units(path, name=None):
    """The units a CSV's units line declares ({} without one): ``gyro``, ``accel``, ``temperature``, ``time``.

    Raises
    ------
    ValueError
        A units line that does not parse, or names an unknown unit.
    """
    import json

    from insthermal.fileio import TIME_FORMATS, _open_text
    from insthermal.screening import check_known_keys
    from insthermal.units import ACCEL_UNITS, GYRO_UNITS, TEMPERATURE_UNITS, accel_unit_factor, canonical_gyro_unit

    name = str(path) if name is None else name
    with _open_text(path, name) as fh:
        pre = fh.preamble
    out = {}
    side = units_path(path)
    if side.is_file():
        try:
            d = json.loads(side.read_text(encoding="utf-8"))
        except (ValueError, UnicodeDecodeError) as e:
            raise ValueError(f"{side}: not a units file ({e})") from None
        if not (isinstance(d, dict) and d.get("format") == "insthermal-units"
                and all(isinstance(d.get(k, ""), str) for k in ("gyro", "accel", "temperature", "time"))):
            raise ValueError(f"{side}: not an insthermal units file (format 'insthermal-units', string units)")
        # a misspelt key ("gyro_unit", "Gyro") would leave its unit undeclared, silently
        check_known_keys(d, ("format", "file", "gyro", "accel", "temperature", "time"), str(side))
        if d.get("file") not in (None, os.path.basename(str(path))):
            raise ValueError(f"{side}: the units of {d['file']!r}, not of {os.path.basename(str(path))!r}")
        pre = [UNITS_PREFIX + " " + ", ".join(f"{k}={d[k]}" for k in ("gyro", "accel", "temperature", "time")
                                              if k in d)] + pre
    for line in pre:
        if not line.startswith(UNITS_PREFIX):
            continue
        for item in line[len(UNITS_PREFIX):].strip().split(","):
            if not item.strip():
                continue
            k, eq, v = (x.strip() for x in item.partition("="))
            if not eq or k not in ("gyro", "accel", "temperature", "time") or not v:
                raise ValueError(f"{name}: units line: {item.strip()!r} is not KEY=UNIT with KEY gyro, accel, "
                                 "temperature or time")
            if k == "gyro":
                canonical_gyro_unit(v, f"{name}: units line gyro (one of {', '.join(GYRO_UNITS)})")
            elif k == "accel":
                accel_unit_factor(v, f"{name}: units line accel (one of {', '.join(ACCEL_UNITS)})")
            elif k == "temperature" and v not in TEMPERATURE_UNITS:
                raise ValueError(f"{name}: units line temperature={v!r}; expected one of "
                                 f"{', '.join(TEMPERATURE_UNITS)}")
            elif k == "time" and v not in TIME_FORMATS:
                raise ValueError(f"{name}: units line time={v!r}; expected one of {', '.join(TIME_FORMATS)}")
            if k in out and out[k] != v:
                raise ValueError(f"{name}: its units sidecar and its units line disagree on {k} ({out[k]} against "
                                 f"{v})")
            out[k] = v
    return out


def resolve_unit(declared, key, given, fallback, option, name):
    """The unit to read ``key`` columns in: the one given (an option or argument), which must agree with the
    file's units line; else the file's; else ``fallback``."""
    from insthermal.units import accel_unit_factor, gyro_unit_factor

    d = declared.get(key)
    if given is None:
        return d if d is not None else fallback
    if d is not None:
        same = {"gyro": lambda a, b: gyro_unit_factor(a) == gyro_unit_factor(b),
                "accel": lambda a, b: accel_unit_factor(a) == accel_unit_factor(b)}.get(key, lambda a, b: a == b)
        if not same(d, given):
            raise ValueError(f"{name}: its units line declares {key}={d}, but {option} says {given}: one of them "
                             "is wrong (leave the option out to use the file's)")
    return given
