"""Scenario files: the TOML schema (every key with its type, default and check), parsing with the nearest key
suggested for a typo, overrides (``--set``), and the IMU and thermal network a scenario describes."""

from __future__ import annotations

import difflib
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

from insthermal.units import GYRO_UNITS
from sim.imu import PRESETS, get_preset
from sim.thermal import PROFILES

__all__ = ["Scenario", "ScenarioError", "load_scenario", "parse_scenario", "resolve_scenario", "with_overrides",
           "VARIANTS", "SCENARIO_DIR", "IMU_KEYS", "THERMAL_KEYS", "imu_spec", "thermal_params"]


VARIANTS = ("none", "rbf", "ekf", "rbf+ekf", "rbf-rate+ekf")
SCENARIO_DIR = Path(__file__).parent / "scenarios"


class ScenarioError(ValueError):
    """A scenario file is malformed (one clear message, before any long run)."""


# schema: section → key → (type(s), required, default, check)
_NUM = (int, float)


def _pos(v):
    return v > 0


def _nonneg(v):
    return v >= 0


def _vec3(v):
    return isinstance(v, list) and len(v) == 3 and all(isinstance(x, _NUM) and not isinstance(x, bool)
                                                       and math.isfinite(x) for x in v)


# [imu] keys for the user's own unit (override the preset): scenario key → (ImuSpec field, per axis, unit)
IMU_KEYS = {
    "gyro_turn_on_dph": ("gyro_turn_on_dph", False, "deg/h, 1σ of the turn-on bias (random constant)"),
    "gyro_bias_instability_dph": ("gyro_bi_dph", False, "deg/h, 1σ of the Gauss–Markov instability"),
    "gyro_bias_instability_tau_s": ("gyro_bi_tau_s", False, "s, its correlation time"),
    "gyro_arw_dpsh": ("gyro_arw_dpsh", False, "deg/√h, angle random walk"),
    "gyro_rrw_dphsh": ("gyro_rrw_dphsh", False, "deg/h/√h, rate random walk"),
    "gyro_sf_ppm": ("gyro_sf_ppm", False, "ppm, 1σ of the scale-factor error (random constant)"),
    "gyro_sf_tc_ppm_per_c": ("gyro_sf_tc_ppm_per_c", False, "ppm/°C, scale-factor temperature coefficient"),
    "gyro_misalignment_urad": ("gyro_misalign_urad", False, "µrad, 1σ of each axis misalignment"),
    "gyro_k1_dph_per_c": ("gyro_k1_dph_per_c", True, "deg/h/°C, thermal bias, linear (coil − t_ref)"),
    "gyro_k2_dph_per_c2": ("gyro_k2_dph_per_c2", True, "deg/h/°C², thermal bias, quadratic"),
    "gyro_kr_dph_per_cpm": ("gyro_kr_dph_per_cpm", True, "deg/h per °C/min, coil temperature rate (Shupe)"),
    "gyro_kg_dph_per_c": ("gyro_kg_dph_per_c", True, "deg/h/°C, housing − coil gradient"),
    "accel_turn_on_ug": ("accel_turn_on_ug", False, "µg, 1σ of the turn-on bias"),
    "accel_bias_instability_ug": ("accel_bi_ug", False, "µg, 1σ of the Gauss–Markov instability"),
    "accel_bias_instability_tau_s": ("accel_bi_tau_s", False, "s, its correlation time"),
    "accel_vrw_mpsph": ("accel_vrw_mpsph", False, "m/s/√h, velocity random walk"),
    "accel_sf_ppm": ("accel_sf_ppm", False, "ppm, 1σ of the scale-factor error"),
    "accel_tc_ug_per_c": ("accel_tc_ug_per_c", True, "µg/°C, bias temperature coefficient"),
    "thermal_ref_c": ("t_ref_c", False, "°C, reference temperature of the thermal law"),
}
# [thermal] keys of the thermal network (sim.thermal.ThermalParams)
THERMAL_KEYS = {
    "power_w": "power_w", "housing_heat_capacity_jpk": "c_housing_jpk", "coil_heat_capacity_jpk": "c_coil_jpk",
    "housing_to_ambient_kpw": "r_housing_ambient_kpw", "housing_to_coil_kpw": "r_housing_coil_kpw",
    "coil_power_fraction": "coil_power_fraction", "sensor_tau_s": "sensor_tau_s",
    "sensor_resolution_c": "sensor_resolution_c", "sensor_noise_c": "sensor_noise_c",
}
_NUMVEC = (int, float, list)
# the physical range of each [thermal] key (beyond, a unit mistake: a 1 GW unit was refused by the fit as "the unit
# moves", a chamber at 1e300 °C overflowed): key → (low, high, unit)
THERMAL_RANGES = {
    "power_w": (0.0, 1e4, "W"), "housing_heat_capacity_jpk": (1e-3, 1e7, "J/K"),
    "coil_heat_capacity_jpk": (1e-3, 1e7, "J/K"), "housing_to_ambient_kpw": (1e-6, 1e4, "K/W"),
    "housing_to_coil_kpw": (1e-6, 1e4, "K/W"), "coil_power_fraction": (0.0, 1.0, ""),
    "sensor_tau_s": (1e-3, 1e6, "s"), "sensor_resolution_c": (0.0, 10.0, "°C"), "sensor_noise_c": (0.0, 10.0, "°C"),
    "low_c": (-100.0, 200.0, "°C"), "high_c": (-100.0, 200.0, "°C"), "ramp_cpm": (1e-4, 100.0, "°C/min"),
    "soak_s": (0.0, 1e7, "s"),
}


def _between(lo, hi):
    return lambda v: lo <= v <= hi
# the largest magnitude any unit has, per [imu] key (in the key's unit): beyond them a number is a unit mistake, and
# the error model's arithmetic overflows (a consumer MEMS: turn-on ~1e4 deg/h, ARW ~1 deg/√h, 1e4 ppm, 5e4 µg)
IMU_TOPS = {
    "gyro_turn_on_dph": 1e6, "gyro_bias_instability_dph": 1e5, "gyro_bias_instability_tau_s": 1e7,
    "gyro_arw_dpsh": 100.0, "gyro_rrw_dphsh": 1e4, "gyro_sf_ppm": 1e5, "gyro_sf_tc_ppm_per_c": 1e4,
    "gyro_misalignment_urad": 1e5, "gyro_k1_dph_per_c": 1e4, "gyro_k2_dph_per_c2": 1e3, "gyro_kr_dph_per_cpm": 1e5,
    "gyro_kg_dph_per_c": 1e4, "accel_turn_on_ug": 1e6, "accel_bias_instability_ug": 1e6,
    "accel_bias_instability_tau_s": 1e7, "accel_vrw_mpsph": 100.0, "accel_sf_ppm": 1e5, "accel_tc_ug_per_c": 1e5,
    "thermal_ref_c": 200.0, "gyro_bias_dph": 1e6, "accel_bias_ug": 1e7, "gyro_sf_fixed_ppm": 1e5,
}


def _within(top, signed):
    return (lambda x: abs(x) <= top) if signed else (lambda x: 0 <= x <= top)


def _vec3_or(check):
    """A number (every axis) or a list of 3 numbers, each passing ``check``."""
    def ok(v):
        vals = v if isinstance(v, list) else [v]
        if isinstance(v, list) and not _vec3(v):
            return False
        return all(isinstance(x, _NUM) and not isinstance(x, bool) and math.isfinite(x) for x in vals) and \
            (check is None or all(check(x) for x in vals))
    return ok


def imu_spec(scn):
    """The scenario's IMU: the preset with every [imu] override applied."""
    from dataclasses import replace

    spec = get_preset(scn["imu"]["grade"])
    kw = {}
    for k, (fld, vec, _) in IMU_KEYS.items():
        v = scn["imu"].get(k)
        if v is None:
            continue
        kw[fld] = tuple(float(x) for x in (v if isinstance(v, list) else [v] * 3)) if vec else float(v)
    return replace(spec, **kw) if kw else spec


def thermal_params(scn):
    """The scenario's thermal network: defaults with every [thermal] override applied."""
    from sim.thermal import ThermalParams

    kw = {fld: float(scn["thermal"][k]) for k, fld in THERMAL_KEYS.items() if scn["thermal"].get(k) is not None}
    return ThermalParams(**kw)


SCHEMA = {
    "run": {"duration_s": (_NUM, True, None, _pos), "imu_rate_hz": (_NUM, True, None, lambda v: 0 < v <= 10000),
            "seed": (int, False, 0, _nonneg), "max_memory_gb": (_NUM, False, 8.0, _pos)},
    "site": {"latitude_deg": (_NUM, True, None, lambda v: abs(v) < 89.0), "longitude_deg": (_NUM, False, 0.0,
             lambda v: -360 <= v <= 360), "height_m": (_NUM, False, 0.0, lambda v: -1000 <= v <= 20000)},
    "trajectory": {"kind": (str, True, None, lambda v: v in ("static", "manoeuvre")),
                   "heading_deg": (_NUM, False, 0.0, lambda v: -360 <= v <= 360),
                   "segments": (str, False, "land_vehicle", lambda v: v in ("land_vehicle", "turntable")),
                   "roll_deg": (_NUM, False, 0.0, lambda v: abs(v) <= 180),
                   "pitch_deg": (_NUM, False, 0.0, lambda v: abs(v) < 90)},
    "imu": {"grade": (str, True, None, lambda v: v in PRESETS), "noise": (bool, False, True, None),
            "thermal": (bool, False, True, None),
            **{k: (list, False, [0.0, 0.0, 0.0],
                   lambda v, t=IMU_TOPS[k]: _vec3(v) and all(abs(float(x)) <= t for x in v))
               for k in ("gyro_bias_dph", "accel_bias_ug", "gyro_sf_fixed_ppm")},
            "thermal_record": (str, False, None, None),
            "thermal_record_gyro_unit": (str, False, "deg/h", lambda v: v in GYRO_UNITS),
            **{k: (_NUMVEC if vec else _NUM, False, None,
                   _vec3_or(_between(1e-3, IMU_TOPS[k]) if k.endswith("_tau_s") else
                            _within(IMU_TOPS[k], vec or k == "thermal_ref_c")))
               for k, (_, vec, _u) in IMU_KEYS.items()}},
    "thermal": {**{k: (_NUM, False, None, _between(*THERMAL_RANGES[k][:2])) for k in THERMAL_KEYS},
                "profile": (str, True, None, lambda v: v in PROFILES),
                "ambient_c": (_NUM, True, None, lambda v: -60 <= v <= 90),
                "low_c": (_NUM, False, -20.0, _between(*THERMAL_RANGES["low_c"][:2])),
                "high_c": (_NUM, False, 60.0, _between(*THERMAL_RANGES["high_c"][:2])),
                "ramp_cpm": (_NUM, False, 1.0, _between(*THERMAL_RANGES["ramp_cpm"][:2])),
                "soak_s": (_NUM, False, 1800.0, _between(*THERMAL_RANGES["soak_s"][:2]))},
    "calibration": {"duration_s": (_NUM, True, None, _pos), "profile": (str, True, None, lambda v: v in PROFILES),
                    "ambient_c": (_NUM, True, None, lambda v: -60 <= v <= 90),
                    "reference": (str, False, "earth-rate", lambda v: v in ("earth-rate", "mean")),
                    "records": (list, False, None, lambda v: len(v) > 0 and all(isinstance(x, str) for x in v)),
                    "records_gyro_unit": (str, False, "deg/h", lambda v: v in GYRO_UNITS),
                    "field_runs": (int, False, 0, lambda v: 0 <= v <= 20)},
    "aiding": {"kind": (str, True, None, lambda v: v in ("none", "zupt", "position", "gnss")),
               "rate_hz": (_NUM, False, 1.0, _pos), "sigma": (_NUM, False, None, _pos),
               "velocity_sigma_mps": (_NUM, False, 0.05, _pos),
               "nhc": (bool, False, False, None), "nhc_sigma_mps": (_NUM, False, 0.05, _pos),
               "odometer_sigma_mps": (_NUM, False, None, _pos),
               "vertical": (str, False, "free", lambda v: v in ("free", "hold"))},
    "compensation": {"variants": (list, True, None, lambda v: len(v) > 0 and all(x in VARIANTS for x in v)
                                  and len(set(v)) == len(v)),
                     "method": (str, False, "uniform", lambda v: v in ("uniform", "ols")),
                     "centers": (int, False, 4, _pos), "affine": (bool, False, False, None),
                     "rho": (_NUM, False, 0.01, lambda v: 0 < v < 1),
                     # the lag of the model's input temperature, s, or 'auto' (fit --temp-lag-s; 0: the reading)
                     "temp_lag_s": ((int, float, str), False, 0.0,
                                    lambda v: v == "auto" if isinstance(v, str) else math.isfinite(v) and v >= 0)},
    "ekf": {"residual_sigma_dph": (_NUM, False, None, _pos), "bias_tau_s": (_NUM, False, None, _pos),
            "rate_sigma_dph_per_cpm": (_NUM, False, 0.0, _nonneg),
            # what the filter is told of the (perfect) initial attitude: a gyrocompass alignment's accuracy
            "initial_heading_sigma_deg": (_NUM, False, 0.05, _pos),
            "initial_tilt_sigma_deg": (_NUM, False, 0.005, _pos),
            # where the start's attitude comes from: 'given' (the truth's, told the two σ above) or 'aligned' (the
            # navigator's own static alignment over the trajectory's first still span, as a user's --align-s, with
            # the σ of that alignment: the specification's bias terms and the window's noise)
            "initial_attitude": (str, False, "given", lambda v: v in ("given", "aligned")),
            "scale_factor_states": (bool, False, False, None),
            "misalignment_states": (bool, False, False, None),
            # how the filter is tuned: 'specification' (the default: what a user has, the unit's datasheet and the
            # model file, insthermal.tuning) or 'scenario' (the simulator's rules, which read the true thermal law:
            # a reference to compare against)
            "tuning": (str, False, "specification", lambda v: v in ("scenario", "specification"))},
}
_OPTIONAL_SECTIONS = {"ekf"}
# keys where +inf means something (a random constant)
_MAY_BE_INF = {("ekf", "bias_tau_s")}
# what a check accepts, said in its error message
_ALLOWED = {
    ("run", "duration_s"): "a positive number of seconds", ("run", "imu_rate_hz"): "0 < rate ≤ 10000 Hz",
    ("run", "seed"): "a non-negative integer", ("run", "max_memory_gb"): "a positive number",
    ("site", "latitude_deg"): "|latitude| < 89°", ("site", "longitude_deg"): "−360…360°",
    ("site", "height_m"): "−1000…20000 m", ("trajectory", "kind"): "'static' or 'manoeuvre'",
    ("trajectory", "segments"): "'land_vehicle' or 'turntable'", ("trajectory", "heading_deg"): "−360…360°",
    ("trajectory", "roll_deg"): "−180…180°", ("trajectory", "pitch_deg"): "|pitch| < 90°",
    ("imu", "grade"): "one of " + ", ".join(repr(p) for p in PRESETS),
    ("thermal", "profile"): "one of " + ", ".join(repr(p) for p in PROFILES), ("thermal", "ambient_c"): "−60…90 °C",
    ("calibration", "profile"): "one of " + ", ".join(repr(p) for p in PROFILES),
    ("calibration", "ambient_c"): "−60…90 °C", ("calibration", "reference"): "'earth-rate' or 'mean'",
    ("ekf", "bias_tau_s"): "a positive number of seconds, or inf",
    ("ekf", "tuning"): "'scenario' or 'specification'", ("ekf", "initial_attitude"): "'given' or 'aligned'",
    **{("imu", k): (f"three numbers of magnitude ≤ {t:g}" if k in ("gyro_bias_dph", "accel_bias_ug",
                                                                   "gyro_sf_fixed_ppm") else
                    (f"magnitude ≤ {t:g} " if IMU_KEYS[k][1] or k == "thermal_ref_c" else
                     f"1e-3 … {t:g} " if k.endswith("_tau_s") else f"0 … {t:g} ")
                    + f"({IMU_KEYS[k][2].split(',')[0]}; beyond any unit: check the unit)")
       for k, t in IMU_TOPS.items()},
    **{("thermal", k): f"{lo:g} … {hi:g} {u}".rstrip() for k, (lo, hi, u) in THERMAL_RANGES.items()},
    ("aiding", "kind"): "'none', 'zupt', 'position' or 'gnss'", ("aiding", "vertical"): "'free' or 'hold'",
    ("compensation", "variants"): "distinct names from " + ", ".join(repr(v) for v in VARIANTS),
    ("compensation", "method"): "'uniform' or 'ols'", ("compensation", "rho"): "0 < rho < 1",
}
_HINT = {
    "run": "duration_s, imu_rate_hz, seed", "thermal": "profile, ambient_c",
    "calibration": "duration_s, profile, ambient_c",
}


def _type_name(t):
    if t == _NUMVEC:
        return "a number or a list of 3 numbers"
    if t == (int, float, str):
        return "a number or a string"
    if isinstance(t, tuple):
        return "a number"
    return {str: "a string", bool: "true/false", int: "an integer", list: "a list"}[t]


@dataclass(frozen=True)
class Scenario:
    """A validated scenario: ``cfg[section][key]`` with every default filled in."""

    cfg: dict
    name: str = "scenario"

    def __getitem__(self, k):
        return self.cfg[k]

    def with_seed(self, seed):
        """The same scenario with another ``run.seed``."""
        cfg = {k: dict(v) for k, v in self.cfg.items()}
        cfg["run"]["seed"] = int(seed)
        return Scenario(cfg, self.name)

    def shortened(self, duration_s=None, calibration_s=None, imu_rate_hz=None):
        """A shorter/cheaper copy (tests, notebooks' fast mode)."""
        cfg = {k: dict(v) for k, v in self.cfg.items()}
        if duration_s:
            cfg["run"]["duration_s"] = float(duration_s)
        if calibration_s:
            cfg["calibration"]["duration_s"] = float(calibration_s)
        if imu_rate_hz:
            cfg["run"]["imu_rate_hz"] = float(imu_rate_hz)
        return parse_scenario(cfg, self.name)


def parse_scenario(d, name="scenario"):
    """Validate a scenario dict (as read from TOML); raise :class:`ScenarioError` on the first problem."""
    if not isinstance(d, dict):
        raise ScenarioError(f"{name}: expected a table of sections")
    out = {}
    for sec in d:
        if sec not in SCHEMA:
            near = difflib.get_close_matches(sec, SCHEMA, n=1)
            raise ScenarioError(f"{name}: unknown section [{sec}]" + (f"; did you mean [{near[0]}]?" if near else ""))
    for sec, keys in SCHEMA.items():
        raw = d.get(sec)
        if raw is None:
            if sec in _OPTIONAL_SECTIONS:
                raw = {}
            else:
                raise ScenarioError(f"{name}: missing section [{sec}]")
        if not isinstance(raw, dict):
            raise ScenarioError(f"{name}: [{sec}] must be a table")
        for k in raw:
            if k not in keys:
                near = difflib.get_close_matches(k, keys, n=1)
                raise ScenarioError(f"{name}: unknown key {sec}.{k}" + (f"; did you mean {sec}.{near[0]}?" if near
                                                                         else f" (known: {', '.join(keys)})"))
        sec_out = {}
        for k, (typ, req, default, check) in keys.items():
            if k not in raw or (raw[k] is None and default is None and not req):
                if req:
                    raise ScenarioError(f"{name}: missing required key {sec}.{k}")
                sec_out[k] = list(default) if isinstance(default, list) else default
                continue
            v = raw[k]
            ok = isinstance(v, typ) and not (typ is not bool and isinstance(v, bool))
            if not ok:
                raise ScenarioError(f"{name}: {sec}.{k} must be {_type_name(typ)}, got {v!r}")
            if isinstance(v, float) and not math.isfinite(v) and not ((sec, k) in _MAY_BE_INF and v == math.inf):
                raise ScenarioError(f"{name}: {sec}.{k} must be finite, got {v!r}")
            if check is not None and not check(v):
                allowed = _ALLOWED.get((sec, k))
                raise ScenarioError(f"{name}: {sec}.{k} = {v!r} is not a possible value"
                                    + (f"; expected {allowed}" if allowed else ""))
            sec_out[k] = [float(x) for x in v] if isinstance(v, list) and typ == _NUMVEC else \
                float(v) if isinstance(typ, tuple) and not isinstance(v, str) else v
        out[sec] = sec_out
    # cross-field checks
    run = out["run"]
    n = run["duration_s"] * run["imu_rate_hz"]
    if abs(n - round(n)) > 1e-6:
        raise ScenarioError(f"{name}: run.duration_s × run.imu_rate_hz must be a whole number of samples")
    # what the run would hold: the IMU record (≈ 8 doubles a sample), truth and temporaries, checked before any work
    cal = out["calibration"]
    need = (n * 160 + cal["duration_s"] * run["imu_rate_hz"] * 120) / 1e9
    if need > run["max_memory_gb"]:
        raise ScenarioError(f"{name}: this run would need about {need:.1f} GB ({n:.3g} IMU samples, a "
                            f"{cal['duration_s']:g} s calibration at {run['imu_rate_hz']:g} Hz); raise "
                            f"run.max_memory_gb (now {run['max_memory_gb']:g}) or shorten it")
    for path in ([out["imu"]["thermal_record"]] if out["imu"]["thermal_record"] else []) + (cal["records"] or []):
        if not Path(path).is_file():
            raise ScenarioError(f"{name}: record {path} does not exist")
    rbf = [v for v in out["compensation"]["variants"] if v.startswith("rbf")]
    if rbf and cal["duration_s"] < 600.0:
        raise ScenarioError(f"{name}: calibration.duration_s = {cal['duration_s']:g} s is too short to calibrate "
                            f"the variants {rbf} (at least 600 s of warm-up or chamber data)")
    ar = out["aiding"]["rate_hz"]
    if ar > run["imu_rate_hz"]:
        # an aiding epoch is a whole number of IMU samples (1e300 Hz made it zero: a division by zero)
        raise ScenarioError(f"{name}: aiding.rate_hz = {ar:g} Hz is above run.imu_rate_hz = {run['imu_rate_hz']:g} Hz; "
                            "the aiding can come at most once per IMU sample")
    # the output series starts one epoch (1/aiding rate) in: a row is the interval ending at its stamp
    need = 120.0 + 1.0 / ar
    if rbf and run["duration_s"] < need:
        raise ScenarioError(f"{name}: run.duration_s = {run['duration_s']:g} s is too short to judge a thermal "
                            "model (its drift is measured in two or more 60 s averages of the output series, "
                            f"which starts {1.0 / ar:g} s in: at least {need:g} s)")
    if abs(run["imu_rate_hz"] / ar - round(run["imu_rate_hz"] / ar)) > 1e-9:
        raise ScenarioError(f"{name}: run.imu_rate_hz ({run['imu_rate_hz']:g}) must be a multiple of aiding.rate_hz "
                            f"({ar:g})")
    if run["duration_s"] * ar < 2:
        raise ScenarioError(f"{name}: run.duration_s is shorter than two aiding epochs")
    filt = [v for v in out["compensation"]["variants"] if v.endswith("ekf")]
    body = out["aiding"]["nhc"] or out["aiding"]["odometer_sigma_mps"] is not None
    if body and out["trajectory"]["kind"] != "manoeuvre":
        raise ScenarioError(f"{name}: aiding.nhc / aiding.odometer_sigma_mps need a moving land vehicle "
                            "(trajectory.kind = 'manoeuvre')")
    if filt and out["aiding"]["kind"] == "none" and not body:
        raise ScenarioError(f"{name}: variants {filt} need a filter but aiding.kind = 'none'")
    e = out["ekf"]
    rules = [k for k in ("residual_sigma_dph", "bias_tau_s") if e[k] is not None] + \
        (["rate_sigma_dph_per_cpm"] if e["rate_sigma_dph_per_cpm"] > 0 else [])
    if rules and e["tuning"] == "specification":
        # the user's path has no such knob: every number comes from the datasheet and the model file
        raise ScenarioError(f"{name}: ekf.{', ekf.'.join(rules)} set the simulator's own rules and apply to "
                            "ekf.tuning = 'scenario' only; with 'specification' (the default) the filter is tuned "
                            "from the unit's datasheet and the model file")
    if out["trajectory"]["kind"] == "manoeuvre" and out["aiding"]["kind"] == "zupt":
        raise ScenarioError(f"{name}: aiding.kind = 'zupt' needs a static trajectory")
    if out["thermal"]["profile"] == "chamber" and out["thermal"]["low_c"] >= out["thermal"]["high_c"]:
        raise ScenarioError(f"{name}: thermal.low_c must be below thermal.high_c")
    if out["calibration"]["profile"] == "constant":
        raise ScenarioError(f"{name}: calibration.profile = 'constant' has no temperature range to fit")
    if out["aiding"]["sigma"] is None:
        out["aiding"]["sigma"] = 0.01 if out["aiding"]["kind"] == "zupt" else 0.5
    return Scenario(out, name)


def resolve_scenario(name_or_path):
    """A scenario file path: the given path if it exists, else a shipped scenario by name (with or without .toml)."""
    p = Path(name_or_path)
    if p.exists():
        return p
    stem = p.name[:-5] if p.name.endswith(".toml") else p.name
    shipped = SCENARIO_DIR / f"{stem}.toml"
    if p.parent == Path(".") and shipped.exists():
        return shipped
    names = sorted(q.stem for q in SCENARIO_DIR.glob("*.toml"))
    near = difflib.get_close_matches(stem, names, n=1)
    raise ScenarioError(f"{name_or_path}: no such file and no shipped scenario of that name"
                        + (f"; did you mean {near[0]}?" if near else f" (shipped: {', '.join(names)})"))


def with_overrides(scn, assignments):
    """The scenario with ``section.key=value`` assignments applied (TOML value syntax), validated again."""
    cfg = {k: dict(v) for k, v in scn.cfg.items()}
    _assign(cfg, assignments)
    # drop the defaults filled in by the first parse that depend on other keys
    return parse_scenario(cfg, scn.name + " (with --set)")


def _assign(cfg, assignments):
    """Apply ``section.key=value`` assignments (TOML value syntax) to a scenario's raw tables, in place."""
    for item in assignments:
        if "=" not in item or "." not in item.split("=", 1)[0]:
            raise ScenarioError(f"--set {item!r}: expected SECTION.KEY=VALUE, e.g. run.duration_s=600")
        key, text = item.split("=", 1)
        sec, k = key.strip().split(".", 1)
        try:
            val = tomllib.loads(f"v = {text.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            val = text.strip()  # a bare word: a string (imu.grade=tactical)
        if sec not in SCHEMA:
            near = difflib.get_close_matches(sec, SCHEMA, n=1)
            raise ScenarioError(f"--set {item!r}: unknown section [{sec}]" + (f"; did you mean [{near[0]}]?" if near
                                                                              else ""))
        if not isinstance(cfg.get(sec, {}), dict):
            raise ScenarioError(f"--set {item!r}: [{sec}] in the file is not a table")
        cfg.setdefault(sec, {})[k] = val


def load_scenario(path, assignments=()):
    """Read and validate a scenario TOML file (standard-library ``tomllib``), with ``section.key=value``
    assignments (``--set``) applied before the validation (so that ``--set`` may give a key the file lacks)."""
    from insthermal.fileio import read_toml

    p = Path(path)
    try:
        d = read_toml(p, str(p))
    except ValueError as e:
        raise ScenarioError(str(e)) from None
    # record paths in the file are relative to the file
    base = p.resolve().parent
    imu, cal = d.get("imu"), d.get("calibration")
    if isinstance(imu, dict) and isinstance(imu.get("thermal_record"), str):
        imu["thermal_record"] = str(base / imu["thermal_record"])
    if isinstance(cal, dict) and isinstance(cal.get("records"), list):
        cal["records"] = [str(base / x) if isinstance(x, str) else x for x in cal["records"]]
    if assignments:
        _assign(d, assignments)
    return parse_scenario(d, name=p.name + (" (with --set)" if assignments else ""))
