"""The IMU specification: what a datasheet and a mounting drawing say about a unit.

It is the one source of every filter noise, prior and covering term (:mod:`insthermal.tuning`): a user names
their unit (``navigate --imu NAME|FILE``) instead of setting fifteen flags. A specification is a TOML file with
the unit in every key name::

    name = "my-imu"
    [gyro]      arw_dpsh, bias_instability_dph, bias_instability_tau_s, turn_on_bias_dph,
                rate_random_walk_dphsh, scale_factor_ppm, misalignment_urad, bias_temp_coeff_dph_per_c, range_dps
    [accel]     vrw_mpsph, bias_instability_ug, bias_instability_tau_s, turn_on_bias_ug, scale_factor_ppm,
                misalignment_urad, bias_temp_coeff_ug_per_c, range_g
    [record]    gyro_unit, accel_unit                       (the units of the unit's log)
    [mounting]  axes = ["x", "y", "z"]  or  rpy_deg = [r, p, y]   (sensor → body)

Every σ is 1σ. ``axes[i]`` is the body axis that sensor axis ``i`` points along (``"-y"``: against body y);
``rpy_deg`` is the sensor frame's roll, pitch, yaw relative to the body. Shipped specifications for the classes
users have (``insthermal imus``): navigation-grade FOG, tactical FOG, industrial MEMS, consumer MEMS.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

import numpy as np

from insthermal.units import GYRO_UNITS, accel_unit_factor, canonical_gyro_unit

__all__ = ["ImuSpecification", "load_imu_spec", "parse_imu_spec", "shipped_imus", "IMU_DIR", "mounting_matrix"]

IMU_DIR = Path(__file__).parent / "imus"
"""The shipped specifications."""

# section → key → (dataclass field, lower bound (exclusive unless 0), upper bound, what it is)
_SCHEMA = {
    "gyro": {
        "arw_dpsh": ("gyro_arw_dpsh", 0.0, 1e3, "angle random walk, deg/√h"),
        "bias_instability_dph": ("gyro_bias_instability_dph", 0.0, 1e6, "1σ in-run bias instability, deg/h"),
        # below a millisecond a correlation time is white noise at any IMU rate (and 1e-300 s divided by zero)
        "bias_instability_tau_s": ("gyro_bias_instability_tau_s", 1e-3, 1e6, "its correlation time, s"),
        "turn_on_bias_dph": ("gyro_turn_on_bias_dph", 0.0, 1e7, "1σ turn-on bias, deg/h"),
        "rate_random_walk_dphsh": ("gyro_rrw_dphsh", 0.0, 1e6, "rate random walk, deg/h/√h"),
        "scale_factor_ppm": ("gyro_scale_factor_ppm", 0.0, 1e5, "1σ scale-factor error, ppm"),
        "misalignment_urad": ("gyro_misalignment_urad", 0.0, 1e5, "1σ misalignment per axis, µrad"),
        "bias_temp_coeff_dph_per_c": ("gyro_bias_temp_coeff_dph_per_c", 0.0, 1e5,
                                      "bound of the bias temperature sensitivity, deg/h/°C"),
        "range_dps": ("gyro_range_dps", 0.0, 1e5, "measurement range, deg/s"),
    },
    "accel": {
        "vrw_mpsph": ("accel_vrw_mpsph", 0.0, 1e3, "velocity random walk, m/s/√h"),
        "bias_instability_ug": ("accel_bias_instability_ug", 0.0, 1e6, "1σ in-run bias instability, µg"),
        "bias_instability_tau_s": ("accel_bias_instability_tau_s", 1e-3, 1e6, "its correlation time, s"),
        "turn_on_bias_ug": ("accel_turn_on_bias_ug", 0.0, 1e6, "1σ turn-on bias, µg"),
        "scale_factor_ppm": ("accel_scale_factor_ppm", 0.0, 1e5, "1σ scale-factor error, ppm"),
        "misalignment_urad": ("accel_misalignment_urad", 0.0, 1e5, "1σ misalignment per axis, µrad"),
        "bias_temp_coeff_ug_per_c": ("accel_bias_temp_coeff_ug_per_c", 0.0, 1e6,
                                     "bound of the bias temperature sensitivity, µg/°C"),
        "range_g": ("accel_range_g", 0.0, 1e5, "measurement range, g"),
    },
}
# keys that must be positive (a zero noise or time constant makes the filter singular)
_POSITIVE = {"gyro_arw_dpsh", "gyro_bias_instability_tau_s", "accel_vrw_mpsph", "accel_bias_instability_tau_s",
             "gyro_range_dps", "accel_range_g"}
# datasheet figures a specification may leave out (their defaults: no rate random walk, wide ranges)
_OPTIONAL = {"gyro_rrw_dphsh", "gyro_range_dps", "accel_scale_factor_ppm", "accel_misalignment_urad", "accel_range_g"}
_AXES = {"x": 0, "y": 1, "z": 2}


@dataclass(frozen=True)
class ImuSpecification:
    """A unit's datasheet and mounting (edge units, as in the TOML file; see the module docstring).

    Attributes
    ----------
    name, description : str
    gyro_* , accel_* : float
        The datasheet figures (1σ), units in the names.
    gyro_unit, accel_unit : str
        The units of the unit's log (``navigate``'s defaults when this specification is given).
    mounting : ndarray, shape (3, 3)
        C_bs, sensor → body (``v_b = C_bs @ v_s``); a rotation (det +1).
    source : str
        Where it was read from.
    """

    name: str
    gyro_arw_dpsh: float
    gyro_bias_instability_dph: float
    gyro_bias_instability_tau_s: float
    gyro_turn_on_bias_dph: float
    gyro_scale_factor_ppm: float
    gyro_misalignment_urad: float
    gyro_bias_temp_coeff_dph_per_c: float
    accel_vrw_mpsph: float
    accel_bias_instability_ug: float
    accel_bias_instability_tau_s: float
    accel_turn_on_bias_ug: float
    accel_bias_temp_coeff_ug_per_c: float
    gyro_rrw_dphsh: float = 0.0
    gyro_range_dps: float = 2000.0
    accel_scale_factor_ppm: float = 0.0
    accel_misalignment_urad: float = 0.0
    accel_range_g: float = 40.0
    gyro_unit: str = "deg/h"
    accel_unit: str = "m/s2"
    description: str = ""
    mounting: np.ndarray = field(default_factory=lambda: np.eye(3), compare=False)  # equal by mounting_text
    mounting_text: str = 'axes = ["x", "y", "z"]'
    source: str = ""

    @property
    def gyro_bias_sigma_dph(self):
        """Turn-on and in-run bias together (1σ), deg/h: what a gyro measures of the earth rate against."""
        return math.hypot(self.gyro_turn_on_bias_dph, self.gyro_bias_instability_dph)

    def gyrocompass_heading_sigma_deg(self, lat_rad):
        """1σ heading from gyrocompassing at ``lat_rad``: ε/(Ω_ie cos L) with ε the gyro bias σ, deg (inf at a pole
        or where ε exceeds the horizontal earth rate)."""
        from insthermal.earth import OMEGA_IE
        from insthermal.units import DPH_TO_RPS

        horiz = OMEGA_IE * abs(math.cos(lat_rad))
        eps = self.gyro_bias_sigma_dph * DPH_TO_RPS
        return math.inf if eps >= horiz or horiz <= 0 else math.degrees(math.asin(eps / horiz))

    @property
    def is_identity_mounting(self):
        return bool(np.array_equal(self.mounting, np.eye(3)))

    def to_toml(self):
        """The specification as TOML text (every figure; :func:`parse_imu_spec` reads it back exactly)."""
        lines = [f"# {self.description}" if self.description else "# IMU specification",
                 f"name = {_q(self.name)}", f"description = {_q(self.description)}", ""]
        for sec, keys in _SCHEMA.items():
            lines.append(f"[{sec}]")
            lines += [f"{k} = {float(getattr(self, f))!r}" for k, (f, *_rest) in keys.items()]
            lines.append("")
        lines += ["[record]", f"gyro_unit = {_q(self.gyro_unit)}", f"accel_unit = {_q(self.accel_unit)}", "",
                  "[mounting]", self.mounting_text, ""]
        return "\n".join(lines)

    def to_dict(self):
        d = {k: v for k, v in asdict(self).items() if k not in ("mounting",)}
        d["mounting"] = np.asarray(self.mounting).tolist()
        return d


def _q(s):
    return '"' + str(s).replace("\\", "\\\\").replace('"', '\\"') + '"'


def mounting_matrix(sec, where="mounting"):
    """C_bs (sensor → body) from a ``[mounting]`` table: ``axes`` (a signed permutation) or ``rpy_deg``."""
    if not isinstance(sec, dict):
        raise ValueError(f"{where}: must be a table")
    unknown = set(sec) - {"axes", "rpy_deg"}
    if unknown:
        raise ValueError(f"{where}: unknown key(s) {', '.join(sorted(unknown))}; expected axes or rpy_deg")
    if "axes" in sec and "rpy_deg" in sec:
        raise ValueError(f"{where}: give axes or rpy_deg, not both")
    if "rpy_deg" in sec:
        v = sec["rpy_deg"]
        if not (isinstance(v, list) and len(v) == 3 and all(isinstance(x, int | float) and not isinstance(x, bool)
                                                             and math.isfinite(x) and abs(x) <= 360 for x in v)):
            raise ValueError(f"{where}.rpy_deg: must be 3 angles in degrees (|angle| ≤ 360), got {v!r}")
        from insthermal.rotation import euler_to_dcm

        return np.asarray(euler_to_dcm(np.radians(np.asarray(v, dtype=float))), dtype=float)
    v = sec.get("axes", ["x", "y", "z"])
    if not (isinstance(v, list) and len(v) == 3 and all(isinstance(x, str) for x in v)):
        raise ValueError(f"{where}.axes: must be 3 strings such as [\"x\", \"-y\", \"-z\"], got {v!r}")
    C = np.zeros((3, 3))
    for i, a in enumerate(v):
        s = a.strip().lower()
        sign = -1.0 if s.startswith("-") else 1.0
        s = s[1:] if s[:1] in ("+", "-") else s  # one sign at most: "--x" is a typo, not +x or −x
        if s not in _AXES:
            raise ValueError(f"{where}.axes[{i}]: {a!r} is not a body axis (x, y, z, optionally signed)")
        C[_AXES[s], i] = sign
    if abs(abs(np.linalg.det(C)) - 1.0) > 1e-9:
        raise ValueError(f"{where}.axes: {v!r} names a body axis twice")
    if np.linalg.det(C) < 0:
        raise ValueError(f"{where}.axes: {v!r} is a reflection (a left-handed sensor frame); a mounting is a "
                         "rotation — check the signs")
    return C


def parse_imu_spec(d, where="IMU specification"):
    """Validate a parsed TOML document and build the :class:`ImuSpecification`; every error names the key."""
    if not isinstance(d, dict):
        raise ValueError(f"{where}: expected a TOML document")
    top = set(d) - {"name", "description", "gyro", "accel", "record", "mounting"}
    if top:
        raise ValueError(f"{where}: unknown key(s) or section(s) {', '.join(sorted(top))}; expected name, "
                         "description, [gyro], [accel], [record], [mounting]")
    kw = {}
    name = d.get("name", Path(where).stem)
    if not isinstance(name, str) or not name.strip():
        raise ValueError(f"{where}: `name` must be a non-empty string")
    kw["name"] = name
    desc = d.get("description", "")
    if not isinstance(desc, str):
        raise ValueError(f"{where}: `description` must be a string")
    kw["description"] = desc
    for sec, keys in _SCHEMA.items():
        t = d.get(sec)
        if not isinstance(t, dict):
            raise ValueError(f"{where}: the [{sec}] section is missing; it needs " + ", ".join(keys))
        unknown = set(t) - set(keys)
        if unknown:
            bad = sorted(unknown)[0]
            near = min(keys, key=lambda k: _distance(k, bad))
            raise ValueError(f"{where}: [{sec}] {bad}: unknown key (units are part of every key's name: "
                             f"did you mean {near}?)")
        for k, (fld, lo, hi, what) in keys.items():
            if k not in t:
                if fld in _OPTIONAL:
                    continue
                raise ValueError(f"{where}: [{sec}] {k} is missing ({what})")
            v = t[k]
            if isinstance(v, bool) or not isinstance(v, int | float):
                raise ValueError(f"{where}: [{sec}] {k} must be a number ({what}), got {v!r}")
            v = float(v)
            positive = fld in _POSITIVE
            if not math.isfinite(v) or v < lo or (positive and v <= 0) or v > hi:
                need = f"a number from {lo:g}" if lo > 0 else "a positive number" if positive else \
                    "a non-negative number"
                raise ValueError(f"{where}: [{sec}] {k} must be {need} up to {hi:g} ({what}), got {t[k]!r}")
            kw[fld] = v
    rec = d.get("record", {})
    if not isinstance(rec, dict) or set(rec) - {"gyro_unit", "accel_unit"}:
        raise ValueError(f"{where}: [record] takes gyro_unit and accel_unit only")
    if "gyro_unit" in rec:
        try:
            kw["gyro_unit"] = canonical_gyro_unit(rec["gyro_unit"])
        except ValueError:
            raise ValueError(f"{where}: [record] gyro_unit {rec['gyro_unit']!r} is not one of "
                             f"{', '.join(GYRO_UNITS)}") from None
    if "accel_unit" in rec:
        try:
            accel_unit_factor(rec["accel_unit"])
        except (ValueError, TypeError):
            raise ValueError(f"{where}: [record] accel_unit {rec['accel_unit']!r} is not one of m/s2, g, mg") from None
        kw["accel_unit"] = str(rec["accel_unit"])
    mnt = d.get("mounting", {"axes": ["x", "y", "z"]})
    kw["mounting"] = mounting_matrix(mnt, f"{where}: [mounting]")
    kw["mounting_text"] = ("rpy_deg = " + repr([float(x) for x in mnt["rpy_deg"]]) if "rpy_deg" in mnt else
                           "axes = [" + ", ".join(_q(a) for a in mnt.get("axes", ["x", "y", "z"])) + "]")
    kw["source"] = where
    return ImuSpecification(**kw)


def _distance(a, b):
    """Levenshtein distance (for 'did you mean')."""
    prev = list(range(len(b) + 1))
    for i, ca in enumerate(a, 1):
        cur = [i]
        for j, cb in enumerate(b, 1):
            cur.append(min(prev[j] + 1, cur[j - 1] + 1, prev[j - 1] + (ca != cb)))
        prev = cur
    return prev[-1]


def shipped_imus():
    """{name: path} of the shipped specifications."""
    return {p.stem: p for p in sorted(IMU_DIR.glob("*.toml"))}


def load_imu_spec(name_or_path):
    """A shipped specification by name (``insthermal imus``) or a TOML file.

    Raises
    ------
    ValueError
        Unknown name, unreadable file (the encoding named), invalid TOML or a key out of its schema.
    """
    if isinstance(name_or_path, ImuSpecification):
        return name_or_path
    s = str(name_or_path)
    ships = shipped_imus()
    p = ships.get(s)
    if p is None:
        p = Path(s)
        if not p.is_file():
            raise ValueError(f"--imu {s}: neither a shipped specification ({', '.join(ships)}) nor a file")
    from insthermal.fileio import read_toml

    d = read_toml(p, f"--imu {p}")
    return parse_imu_spec(d, where=str(p) if p not in ships.values() else p.stem)


def spec_fields():
    """Names of the datasheet figures (for reports)."""
    return [f.name for f in fields(ImuSpecification) if f.name.startswith(("gyro_", "accel_"))
            and f.name not in ("gyro_unit", "accel_unit")]
