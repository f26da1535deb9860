"""``insthermal navigate`` and ``insthermal compare``: the navigator on files.

Contract::

    insthermal navigate RECORD.csv [-m MODEL.json] [--position FIX.csv] [--velocity VEL.csv]
                        [--zupt all|INTERVALS.csv] [--init-llh LAT,LON,H] [--init-rpy R,P,Y | --align-s S]
                        -o OUTDIR
        → OUTDIR/solution.csv, summary.json, figures
    insthermal compare SOLUTION.csv TRUTH.csv [--json]
"""

from __future__ import annotations

import json
import math
import sys
import warnings

import numpy as np

from insthermal.tuning import _positive
from insthermal.units import DEG

__all__ = ["cmd_navigate", "cmd_compare", "compare_solutions", "SOLUTION_COLUMNS"]

SOLUTION_COLUMNS = ("time_s", "latitude_deg", "longitude_deg", "height_m", "v_north_mps", "v_east_mps", "v_down_mps",
                    "roll_deg", "pitch_deg", "yaw_deg")


def add_navigate_parser(sub, add_lab_opts):
    """The ``navigate`` subcommand's options (``add_lab_opts`` adds the lab-file options every reader shares)."""
    from insthermal.cliargs import HelpFormatter
    from insthermal.kalman import ENGINES
    from insthermal.units import GYRO_UNITS

    nv = sub.add_parser("navigate", help="run the INS + residual-bias filter on an IMU record and its aiding",
                        formatter_class=HelpFormatter,
                        epilog="example: insthermal navigate imu.csv -m fog.json --position gnss.csv "
                               "--velocity gnss_vel.csv --align auto -o nav")
    nv.add_argument("record", metavar="RECORD.csv",
                    help="time_s, gyro_x..z, accel_x..z[, temperature_c]; rates unless --increments")
    nv.add_argument("-m", "--model", default=None, metavar="MODEL.json", help="thermal model (needs temperature_c)")
    nv.add_argument("-o", "--output", required=True, metavar="OUTDIR",
                    help="output directory: solution.csv, summary.json, solution.png")
    nv.add_argument("--imu", default=None, metavar="NAME|SPEC.toml",
                    help="the unit's specification (insthermal imus lists the shipped ones): every filter noise, "
                         "prior and covering term comes from it and the model file; the filter options below "
                         "override single values")
    add_lab_opts(nv)
    nv.add_argument("--gyro-unit", default=None,
                    help=f"gyro rate unit: {', '.join(GYRO_UNITS)} (default: the --imu specification's, or the file's "
                         "units line, else deg/h)")
    nv.add_argument("--accel-unit", default=None,
                    help="accelerometer unit: m/s2, g, mg (default: the --imu specification's, or the file's units "
                         "line, else m/s2)")
    nv.add_argument("--increments", action="store_true",
                    help="the IMU columns are angle (rad) and velocity (m/s) increments over each row's interval")
    nv.add_argument("--position", default=None, metavar="FIX.csv",
                    help="position fixes: time_s, latitude_deg, longitude_deg, height_m[, sigma_m]")
    nv.add_argument("--velocity", default=None, metavar="VEL.csv",
                    help="velocity fixes: time_s, v_north_mps, v_east_mps, v_down_mps[, sigma_mps]")
    nv.add_argument("--zupt", default=None, metavar="all|auto|INTERVALS.csv",
                    help="zero-velocity updates over the whole record, over the still spans found in it (auto), or "
                         "over start_s, end_s intervals")
    nv.add_argument("--nhc", action="store_true",
                    help="non-holonomic constraints of a land vehicle (no lateral or vertical velocity in body axes)")
    nv.add_argument("--nhc-sigma", type=float, default=0.05, help="σ of the constraints (side slip, suspension), m/s")
    nv.add_argument("--odometer", default=None, metavar="ODO.csv",
                    help="odometer speeds: time_s, speed_mps[, sigma_mps] (forward body velocity)")
    nv.add_argument("--odometer-sigma", type=float, default=None,
                    help="odometer σ where the file has no sigma_mps column, m/s (default 0.05)")
    nv.add_argument("--position-sigma", type=float, default=None,
                    help="position σ where the file has no sigma_m column, m (default 1.0)")
    nv.add_argument("--velocity-sigma", type=float, default=None,
                    help="velocity σ where the file has no sigma_mps column, m/s (default 0.05)")
    nv.add_argument("--zupt-sigma", type=float, default=0.01, help="ZUPT σ (residual motion), m/s")
    nv.add_argument("--zupt-rate", type=float, default=1.0, help="ZUPT rate inside the intervals, Hz")
    nv.add_argument("--init-llh", default=None, metavar="LAT,LON,H",
                    help="initial position, deg, deg, m (default: the first position fix)")
    nv.add_argument("--init-vel", default=None, metavar="VN,VE,VD", help="initial NED velocity, m/s (default 0)")
    g = nv.add_mutually_exclusive_group()
    g.add_argument("--init-rpy", default=None, metavar="R,P,Y", help="initial roll, pitch, yaw, deg")
    g.add_argument("--align-s", type=float, default=300.0,
                   help="static coarse alignment over the first S seconds (levelling + gyrocompassing)")
    g.add_argument("--align", default=None, metavar="START:END|auto",
                   help="static coarse alignment over the record's time stamps START to END, s, or over the "
                        "longest still span (auto)")
    nv.add_argument("--init-heading", default=None, metavar="DEG[,SIGMA]",
                    help="a known initial heading, deg (and its σ, deg; default 5): the alignment levels only — "
                         "for units whose gyros cannot see the earth rate")
    nv.add_argument("--vertical", choices=("auto", "free", "hold"), default="auto",
                    help="vertical channel; auto holds it when there is no aiding")
    nv.add_argument("--output-interval-s", type=float, default=1.0, help="solution (and propagation) interval, s")
    nv.add_argument("--engine", choices=ENGINES, default="compiled",
                    help="who runs the filter's predict and update: the compiled twin, or filterpy's "
                         "ExtendedKalmanFilter (the engine of record; same numbers to 1e-10, several times slower)")
    nv.add_argument("--gyro-arw", type=float, default=None, help="filter: gyro angle random walk, deg/√h (0.002)")
    nv.add_argument("--accel-vrw", type=float, default=None, help="filter: accelerometer VRW, m/s/√h (2.5e-5)")
    nv.add_argument("--gyro-bias-sigma", default=None, metavar="DPH[,DPH,DPH]",
                    help="filter: σ of the residual gyro bias, deg/h, one value or x,y,z (Gauss–Markov; 0.01)")
    nv.add_argument("--gyro-bias-tau-s", type=float, default=None,
                    help="filter: its correlation time, s ('inf': a random constant; 3600)")
    nv.add_argument("--gyro-bias-instability", type=float, default=None, metavar="DPH",
                    help="filter: gyro bias instability, deg/h: a fast Gauss–Markov part beside the bias state "
                         "(use with --gyro-bias-tau-s inf; see --gyro-bias-instability-model)")
    nv.add_argument("--gyro-bias-instability-tau-s", type=float, default=None,
                    help="filter: its correlation time, s (300)")
    nv.add_argument("--gyro-bias-instability-model", choices=("states", "attitude-noise"), default=None,
                    help="filter: how the instability is carried: three Gauss–Markov states of its own (with "
                         "--imu: the datasheet's bias exactly), or attitude noise 2σ²τ (without --imu)")
    nv.add_argument("--accel-bias-sigma", type=float, default=None, help="filter: accelerometer bias σ, µg (25)")
    nv.add_argument("--scale-factor-states", action="store_true",
                    help="filter: estimate the three gyro scale factors (observable while the body turns)")
    nv.add_argument("--gyro-sf-sigma", type=float, default=None, help="filter: their initial σ, ppm (1000)")
    nv.add_argument("--misalignment-states", action="store_true",
                    help="filter: estimate the six gyro misalignments (observable while the body turns)")
    nv.add_argument("--gyro-misalignment-sigma", type=float, default=None, help="filter: their initial σ, µrad (100)")
    nv.add_argument("--init-tilt-sigma", type=float, default=None,
                    help="filter: initial roll/pitch σ, deg (default: from the alignment, or 0.005)")
    nv.add_argument("--init-heading-sigma", type=float, default=None,
                    help="filter: initial heading σ, deg (default: from the alignment, or 0.05)")
    nv.add_argument("--accel-bias-instability", type=float, default=None,
                    help="filter: accelerometer bias instability, µg (random walk 2σ²/τ; 5)")
    nv.add_argument("--accel-bias-tau-s", type=float, default=None, help="filter: its correlation time, s (600)")
    nv.add_argument("--accel-temp-coeff-model", choices=("states", "walk"), default=None,
                    help="filter: how the accelerometer bias temperature coefficient is used: three coefficient "
                         "states multiplying the temperature less the run's start (with --imu), or a random walk "
                         "(k·abs(dT/dt))²·τ (without --imu)")
    nv.add_argument("--gyro-rate-coeff-model", choices=("states", "walk"), default=None,
                    help="filter: how the gyro bias coefficient on the temperature rate is used: three coefficient "
                         "states multiplying dT/dt (with -m, where the model measured one), or a random walk "
                         "(k·abs(d²T/dt²))²·τ")
    nv.add_argument("--gyro-temp-coeff", default=None, metavar="K[,K,K]",
                    help="filter: gyro bias temperature coefficient the filter must track, deg/h/°C (with a "
                         "model: what the model leaves); needs temperature_c")
    nv.add_argument("--gyro-temp-coeff-extrapolated", default=None, metavar="K[,K,K]",
                    help="filter: the same where the model extrapolates (outside its calibrated range a clamped "
                         "model leaves the whole slope), deg/h/°C; default --gyro-temp-coeff")
    nv.add_argument("--accel-temp-coeff", default=None, metavar="K[,K,K]",
                    help="filter: accelerometer bias temperature coefficient, µg/°C; needs temperature_c")
    nv.add_argument("--gyro-rate-coeff", default=None, metavar="K[,K,K]",
                    help="filter: gyro bias sensitivity to the temperature rate, deg/h per °C/min")
    nv.add_argument("--temp-coeff-tau-s", type=float, default=None,
                    help="filter: how long a temperature-driven drift lasts one way (a warm-up, a ramp), s (600)")
    nv.add_argument("--gyro-sf-misalignment", type=float, default=None,
                    help="filter: unmodelled gyro scale factor + misalignment, ppm (µrad): covers turns")
    nv.add_argument("--accel-sf-misalignment", type=float, default=None,
                    help="filter: unmodelled accelerometer scale factor + misalignment, ppm (µrad): covers turns "
                         "across the specific force")
    nv.add_argument("--rotation-tau-s", default=None, metavar="S|auto",
                    help="filter: duration of a typical turn for --gyro-sf-misalignment and "
                         "--accel-sf-misalignment, s; 'auto': the longest turn in the record (10)")
    nv.add_argument("--init-pos-sigma", type=float, default=None, help="filter: initial position σ, m (1.0)")
    nv.add_argument("--init-vel-sigma", type=float, default=None, help="filter: initial velocity σ, m/s (0.01)")
    nv.add_argument("--recalibrate", default=None, metavar="FIELD.json",
                    help="with -m: smooth the run's residual-bias estimates (RTS) and write the model recalibrated "
                         "on them (the bench model as the prior; unobserved axes kept)")
    nv.add_argument("--no-plots", action="store_true", help="do not write figures")


def _triple(text, flag):
    from insthermal.units import parse_numbers

    v = parse_numbers(text)
    if len(v) != 3 or not all(math.isfinite(x) for x in v):
        raise ValueError(f"{flag} must be three comma-separated numbers, got {text!r}")
    return v


def _check_model_against_spec(model, spec, model_path, imu):
    """Refuse a model whose prediction over its own calibrated range no unit of this specification could have:
    beyond ten times its turn-on bias, instability and temperature coefficient over the range (or its range)."""
    lo, hi = getattr(model, "x_lo_", None), getattr(model, "x_hi_", None)
    if lo is None or not np.all(np.isfinite(lo)):
        return
    T = np.linspace(float(lo[0]), float(hi[0]), 101)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rate = np.zeros_like(T) if getattr(model, "uses_rate", False) else None
        f = np.abs(model.predict(T, temp_rate_cps=rate, gyro_unit="deg/h", lagged=True))
    bound = 10.0 * (spec.gyro_turn_on_bias_dph + spec.gyro_bias_instability_dph
                    + spec.gyro_bias_temp_coeff_dph_per_c * max(float(hi[0] - lo[0]), 1.0))
    bound = min(bound, spec.gyro_range_dps * 3600.0)
    if not np.all(np.isfinite(f)) or f.max() > bound:
        ax = int(np.nanargmax(np.where(np.isfinite(f), f, np.inf).max(axis=0)))
        top = float(np.nanmax(f[:, ax]))
        raise ValueError(f"-m {model_path}: the model predicts up to {top:.4g} deg/h ({'xyz'[ax]}) "
                         f"over its calibrated range {lo[0]:.2f}–{hi[0]:.2f} °C, beyond what a unit of --imu {imu} "
                         f"can have ({bound:.4g} deg/h: ten times its turn-on bias, instability and temperature "
                         "coefficient over that range); is it this unit's model, fitted on a static record in the "
                         "right unit?")


def _window(text):
    """'START:END' (record time stamps, s) or 'auto' → the alignment window."""
    if str(text).strip().lower() == "auto":
        return "auto"
    try:
        a, b = (float(x) for x in str(text).split(":"))
    except ValueError:
        a = b = math.nan
    if not (math.isfinite(a) and math.isfinite(b) and b > a):
        raise ValueError(f"--align must be START:END in the record's time stamps (s, END > START) or auto, got "
                         f"{text!r}")
    return (a, b)



def _ekf_config(a, alignment_sigmas=None):
    """The EKFConfig of parsed navigate options without a specification (the defaults for what is not given)."""
    from insthermal.tuning import DEFAULTS, ekf_config_from_values

    v = {k: (getattr(a, k) if getattr(a, k, None) is not None else d) for k, d in DEFAULTS.items()}
    tilt, head = a.init_tilt_sigma, a.init_heading_sigma
    if alignment_sigmas is not None:
        tilt = alignment_sigmas[0] if tilt is None else tilt
        head = alignment_sigmas[1] if head is None else head
    tilt = 0.005 if tilt is None else _positive(tilt, "--init-tilt-sigma")
    head = 0.05 if head is None else _positive(head, "--init-heading-sigma")
    return ekf_config_from_values(v, a.scale_factor_states, a.misalignment_states, tilt, head)


def cmd_navigate(a):
    """``insthermal navigate``: record + aiding (+ model) → OUTDIR/solution.csv, summary.json, figures."""
    from insthermal.navigate import navigate

    inputs, spec, model, rec = _navigate_inputs(a)
    aids, unused = _navigate_aiding(a, rec, spec)
    cfg, values, why = _navigate_config(a, spec, model, rec, aids)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sol = navigate(rec, aids, model, cfg)
    for w in caught:
        print(f"warning: {w.message}", file=sys.stderr)
    summ = sol.summary()
    summ["warnings"] = unused + [str(w.message) for w in caught]
    summ["tuning"] = {"imu": None if spec is None else {"name": spec.name, "source": spec.source},
                      "values": {k: (v if not isinstance(v, float) or math.isfinite(v) else "inf")
                                 for k, v in values.items()},
                      "from": why}
    return _navigate_outputs(a, sol, rec, model, inputs, summ)


def _navigate_inputs(a):
    """Check the outputs, read the specification, the model and the record (in the specification's units), and
    refuse what cannot be navigated: unit mix-ups, a model no unit of the specification could have."""
    from insthermal.fileio import parse_column_map
    from insthermal.outdir import check_output_dir
    from insthermal.records import check_outputs, read_nav_csv
    from insthermal.selection import load_model
    from insthermal.tuning import DEFAULTS

    inputs = [a.record] + [p for p in (a.model, a.position, a.velocity, a.odometer) if p] + \
        ([a.zupt] if a.zupt not in (None, "all", "auto") else [])
    check_outputs([a.output] + ([a.recalibrate] if a.recalibrate else []), inputs,
                  files=[(a.recalibrate, "--recalibrate")] if a.recalibrate else [])
    check_output_dir(a.output, inputs)
    if a.recalibrate and not a.model:
        raise ValueError("--recalibrate needs the bench model (-m MODEL.json) as its prior")
    _positive(a.output_interval_s, "--output-interval-s")
    model = load_model(a.model) if a.model else None

    spec = None
    if a.imu:
        from insthermal.imuspec import load_imu_spec

        spec = load_imu_spec(a.imu)
    # the record's units: the option, else the specification's [record]; either must agree with the file's units
    # line; else the file's; else the defaults
    from insthermal.fileunits import declared_units, resolve_unit

    declared = {} if a.increments else declared_units(a.record)
    for k, key in (("gyro_unit", "gyro"), ("accel_unit", "accel")):
        given, opt = getattr(a, k), f"--{k.replace('_', '-')}"
        if given is None and spec is not None:
            given, opt = getattr(spec, k), f"--imu {a.imu} ([record] {k})"
        setattr(a, k, resolve_unit(declared, key, given, DEFAULTS[k], opt, a.record))
    rec = read_nav_csv(a.record, gyro_unit=a.gyro_unit, accel_unit=a.accel_unit, increments=a.increments,
                       columns=parse_column_map(a.columns), temperature_unit=a.temperature_unit,
                       time_format=a.time_format)
    if model is not None and rec.temp_c is None:
        raise ValueError(f"{a.record}: -m {a.model} needs a temperature_c column, and the record has none")
    if a.output_interval_s < rec.dt * (1 - 1e-9) or a.output_interval_s > float(rec.t_s[-1] - rec.t0_s):
        raise ValueError(f"--output-interval-s {a.output_interval_s:g} s must lie between the IMU interval "
                         f"({rec.dt:.6g} s) and the record's length ({float(rec.t_s[-1] - rec.t0_s):.6g} s)")
    from insthermal.screening import check_nav_units

    check_nav_units(rec, a.gyro_unit, a.accel_unit, a.increments, None if spec is None else spec.gyro_range_dps,
                    None if spec is None else spec.accel_range_g)
    if spec is not None and model is not None:
        _check_model_against_spec(model, spec, a.model, a.imu)
    if spec is not None and not spec.is_identity_mounting:
        if a.recalibrate:
            raise ValueError(f"--recalibrate with --imu {a.imu}: the specification mounts the sensor rotated to the "
                             "body, and a recalibration is of the sensor axes; recalibrate on an unrotated mounting")
        from insthermal.tuning import mount

        # the solution's biases are then in body axes
        rec, model = mount(rec, model, spec.mounting)
    if a.recalibrate:
        # what would refuse the recalibration after the run is refused before it
        from insthermal.recalibrate import check_field_run

        T = rec.temp_c if rec.temp_c is None else model.input_temperature(rec.t_s, rec.temp_c)
        check_field_run(model, T, name=str(a.record))
    return inputs, spec, model, rec


def _navigate_aiding(a, rec, spec):
    """The aiding sources of the options; the σ options a file's own column overrides are named as unused."""
    from insthermal.aiding import Zupt, read_position_csv, read_velocity_csv, read_zupt_csv

    aids = []
    unused = []

    def file_sigma(flag, given, per_row, path, col):
        # the file's own per-row σ wins over the option: say so rather than ignore what the user typed
        if given is not None and not np.allclose(per_row, given):
            unused.append(f"{flag} {given:g} is not used: {path} has its own {col} column")
            print(f"warning: {unused[-1]}", file=sys.stderr)

    for path, flag, given, default, reader, col in (
            (a.position, "--position-sigma", a.position_sigma, 1.0, read_position_csv, "sigma_m"),
            (a.velocity, "--velocity-sigma", a.velocity_sigma, 0.05, read_velocity_csv, "sigma_mps")):
        if not path:
            continue
        fix = reader(path, _positive(default if given is None else given, flag))
        file_sigma(flag, given, getattr(fix, col), path, col)
        aids.append(fix)
    if a.zupt:
        _positive(a.zupt_rate, "--zupt-rate")
        if a.zupt_rate > rec.rate_hz * 1.0001:
            raise ValueError(f"--zupt-rate {a.zupt_rate:g} Hz is above the IMU rate ({rec.rate_hz:g} Hz): an update "
                             "between two IMU samples adds nothing")
        span = float(rec.t_s[-1] - rec.t0_s)
        if a.zupt_rate * span < 1.0:
            raise ValueError(f"--zupt-rate {a.zupt_rate:g} Hz gives no update in the record's {span:g} s")
        _positive(a.zupt_sigma, "--zupt-sigma")
        if a.zupt == "all":
            aids.append(Zupt.from_intervals([[rec.t0_s + 1.0 / a.zupt_rate, rec.t_s[-1]]], a.zupt_rate, a.zupt_sigma,
                                            "ZUPT (whole record)"))
        elif a.zupt == "auto":
            from insthermal.alignment import find_still_spans, static_thresholds

            thr = static_thresholds(spec.gyro_arw_dpsh, spec.accel_vrw_mpsph) if spec is not None else (0.1, 0.1)
            spans = find_still_spans(rec, None, *thr, min_s=2.0)
            if spans.shape[0] == 0:
                raise ValueError(f"--zupt auto: {a.record} has no still span of 2 s or more (1 s means within "
                                 f"{thr[0]:g} deg/s and {thr[1]:g} m/s²)")
            spans[:, 0] += 1.0 / a.zupt_rate
            print(f"ZUPT auto: {spans.shape[0]} still span(s), {float(np.sum(spans[:, 1] - spans[:, 0])):.1f} s: "
                  + ", ".join(f"{x:.1f}–{y:.1f} s" for x, y in spans[:8]) + (" …" if spans.shape[0] > 8 else ""),
                  file=sys.stderr)
            aids.append(Zupt.from_intervals(spans, a.zupt_rate, a.zupt_sigma, "ZUPT (still spans found)"))
        else:
            aids.append(read_zupt_csv(a.zupt, a.zupt_rate, a.zupt_sigma))
    if a.odometer:
        from insthermal.aiding import read_odometer_csv

        given = a.odometer_sigma
        odo = read_odometer_csv(a.odometer, _positive(0.05 if given is None else given, "--odometer-sigma"),
                                _positive(a.nhc_sigma, "--nhc-sigma") if a.nhc else None)
        file_sigma("--odometer-sigma", given, odo.sigma_mps[:, 0], a.odometer, "sigma_mps")
        aids.append(odo)
    elif a.nhc:
        from insthermal.aiding import BodyVelocity

        step = _positive(a.output_interval_s, "--output-interval-s")
        t_c = np.arange(rec.t0_s + step, rec.t_s[-1] + 1e-9, step)
        aids.append(BodyVelocity.constraints(t_c, _positive(a.nhc_sigma, "--nhc-sigma"), name="NHC"))
    if a.recalibrate and not aids:
        raise ValueError("--recalibrate needs aiding (--position, --velocity, --zupt, --odometer or --nhc): the "
                         "field run's bias estimates come from the filter")
    return aids, unused


def _navigate_config(a, spec, model, rec, aids):
    """The navigator's configuration: the defaults, then the specification and the model (what a user has), then
    every option given on the command line, one value each; the initial state and the alignment."""
    from insthermal.tuning import DEFAULTS, filter_values

    init_llh = None
    if a.init_llh:
        la, lo, h = _triple(a.init_llh, "--init-llh")
        if abs(la) >= 90:
            raise ValueError(f"--init-llh latitude must be within ±90°, got {la!r}")
        from insthermal.screening import check_range

        check_range(lo * DEG, "longitude_rad", "--init-llh longitude", deg=True)
        check_range(h, "height_m", "--init-llh height")
        init_llh = (la * DEG, lo * DEG, h)
    init_v = tuple(_triple(a.init_vel, "--init-vel")) if a.init_vel else None
    init_rpy = tuple(x * DEG for x in _triple(a.init_rpy, "--init-rpy")) if a.init_rpy else None
    if init_rpy is not None:
        from insthermal.screening import check_range

        for k, x in zip(("roll_rad", "pitch_rad", "yaw_rad"), init_rpy, strict=True):
            check_range(x, k, f"--init-rpy {k.split('_')[0]}", deg=True)
    if init_v is not None:
        from insthermal.screening import check_range

        check_range(float(np.linalg.norm(init_v)), "speed_mps", "--init-vel")
    # the filter's numbers: the defaults, then the specification and the model (what a user has), then every
    # option given on the command line, one value each
    values, why = dict(DEFAULTS), {}
    if spec is not None:
        tuned, why = filter_values(spec, model, rec.temp_c, rec.t_s, a.scale_factor_states, a.misalignment_states)
        values.update(tuned)
    for k in DEFAULTS:
        if getattr(a, k, None) is not None:
            values[k] = getattr(a, k)
            why[k] = f"--{k.replace('_', '-')}"
    # the values other numbers are derived from (the alignment's σ), checked under their own names first
    from insthermal.tuning import axes_values

    axes_values(values["gyro_bias_sigma"], "--gyro-bias-sigma")
    _positive(values["accel_bias_sigma"], "--accel-bias-sigma")
    align_window, init_heading, heading_sigma = None, None, None
    if a.align is not None:
        if init_rpy is not None:
            raise ValueError("--align cannot be combined with --init-rpy")
        align_window = _window(a.align)
    if a.init_heading is not None:
        if init_rpy is not None:
            raise ValueError("--init-heading cannot be combined with --init-rpy (which gives the heading)")
        from insthermal.units import parse_numbers

        vals = parse_numbers(a.init_heading)
        if len(vals) not in (1, 2) or not all(math.isfinite(x) for x in vals) or abs(vals[0]) > 360 or (
                len(vals) == 2 and not 0 < vals[1] <= 30):
            raise ValueError(f"--init-heading must be DEG[,SIGMA] (|DEG| ≤ 360, 0 < SIGMA ≤ 30 deg), got "
                             f"{a.init_heading!r}")
        init_heading, heading_sigma = vals[0] * DEG, (vals[1] if len(vals) == 2 else 5.0)
    # the start's latitude: given, or the first position fix's
    lat0 = init_llh[0] if init_llh else (aids[0].llh[0, 0] if aids and aids[0].kind == "position" else None)
    if spec is not None and init_rpy is None and init_heading is None and lat0 is not None:
        from insthermal.earth import OMEGA_IE
        from insthermal.tuning import GYROCOMPASS_LIMIT_DEG

        hs = spec.gyrocompass_heading_sigma_deg(lat0)
        if hs > GYROCOMPASS_LIMIT_DEG:
            horiz_dph = math.degrees(OMEGA_IE) * 3600 * math.cos(lat0)
            raise ValueError(f"--imu {a.imu}: a gyro bias of {spec.gyro_bias_sigma_dph:.3g} deg/h (1σ) against the "
                             f"horizontal earth rate of {horiz_dph:.3g} deg/h here: this unit cannot find north by "
                             "gyrocompassing; give --init-heading DEG[,SIGMA] or --init-rpy")
    tilt, head = a.init_tilt_sigma, a.init_heading_sigma
    if heading_sigma is not None and head is None:
        head = heading_sigma
    if init_rpy is None:
        # the alignment's own accuracy is the filter's initial attitude σ: tilt b/g, heading ε/(Ω cos L)
        from insthermal.tuning import alignment_sigmas_deg

        t_al, h_al = alignment_sigmas_deg(values, 0.7 if lat0 is None else lat0)
        tilt = t_al if tilt is None else tilt
        head = h_al if head is None else head
    tilt = 0.005 if tilt is None else _positive(tilt, "--init-tilt-sigma")
    head = 0.05 if head is None else _positive(head, "--init-heading-sigma")
    from insthermal.tuning import config_from_values, ekf_config_from_values

    ekf = ekf_config_from_values(values, a.scale_factor_states, a.misalignment_states, tilt, head)
    from insthermal.alignment import static_thresholds

    thr = static_thresholds(spec.gyro_arw_dpsh, spec.accel_vrw_mpsph) if spec is not None else (0.1, 0.1)
    cfg = config_from_values(values, ekf, init_llh=init_llh, init_v_n=init_v, init_rpy=init_rpy,
                             align_s=_positive(a.align_s, "--align-s"), vertical=a.vertical,
                             output_interval_s=a.output_interval_s, smooth=bool(a.recalibrate),
                             align_window_s=align_window, init_heading=init_heading, align_max_rate_dps=thr[0],
                             align_max_accel_mps2=thr[1], engine=a.engine)
    given = [f for f, x in (("--gyro-temp-coeff", a.gyro_temp_coeff),
                            ("--gyro-temp-coeff-extrapolated", a.gyro_temp_coeff_extrapolated),
                            ("--accel-temp-coeff", a.accel_temp_coeff), ("--gyro-rate-coeff", a.gyro_rate_coeff))
             if x is not None]
    if rec.temp_c is None and given:
        raise ValueError(f"{a.record}: {', '.join(given)} need{'s' if len(given) == 1 else ''} a temperature_c "
                         "column, and the record has none")
    return cfg, values, why


def _navigate_outputs(a, sol, rec, model, inputs, summ):
    """The recalibration (with --recalibrate), the output set, the console summary."""
    from insthermal.fileio import write_columns_csv, write_json
    from insthermal.outdir import staged_output_dir

    recal = refused = None
    if a.recalibrate:
        from insthermal.recalibrate import RecalibrationError, field_samples, recalibrate

        try:
            recal = recalibrate(model, field_samples(sol, name=str(a.record)))
            summ["recalibration"] = {ax: v for ax, v in recal.report["axes"].items()}
        except RecalibrationError as e:
            # the navigation solution is still written (it is the user's run); the model is not
            refused = e
            summ["recalibration"] = {"refused": str(e)}
    with staged_output_dir(a.output, inputs) as d:
        write_columns_csv(d / "solution.csv", sol.to_columns())
        write_json(d / "summary.json", summ)
        if not a.no_plots:
            from insthermal import plots

            plots.navigation_solution(sol, d / "solution.png")
    print(f"{rec.name}: {len(rec)} IMU samples at {rec.rate_hz:g} Hz, {len(sol)} epochs"
          + ("" if not sol.info["filter"] else ", filter on"))
    for kind, st in summ["aiding"].items():
        print(f"  {kind:<9} {st['used']} updates ({st['skipped']} skipped, {st['dropped_outside_record']} outside), "
              f"mean NIS {st['mean_nis']:.2f} (dof {st['nis_dof']}), "
              f"{100 * st['nis_in_95']:.0f} % inside the 95 % band")
    f = summ["final"]
    print(f"  final: {f['latitude_deg']:.7f}° {f['longitude_deg']:.7f}° {f['height_m']:.2f} m, "
          f"roll {f['roll_deg']:.4f}° pitch {f['pitch_deg']:.4f}° yaw {f['yaw_deg']:.4f}°")
    print(f"wrote {a.output}/solution.csv, summary.json" + ("" if a.no_plots else ", solution.png"))
    if refused is not None:
        raise RecalibrationError(f"{refused}; {a.recalibrate} not written")
    if recal is not None:
        recal.save(a.recalibrate)
        for ax, v in recal.report["axes"].items():
            print(f"  recalibration {ax}: {'updated' if v['recalibrated'] else 'kept'} ({v['why']})")
        print(f"wrote {a.recalibrate}")
    return 0


def _read_solution(path, need_bias=False):
    from insthermal.records import read_table_csv

    opt = tuple(f"gyro_bias_{a}_dph" for a in "xyz")
    _, d, _ = read_table_csv(path, ("time_s", "latitude_deg", "longitude_deg", "height_m", "roll_deg", "pitch_deg",
                                    "yaw_deg"), optional=opt, name=str(path))
    t = d["time_s"]
    if not np.all(np.isfinite(t)):
        k = int(np.flatnonzero(~np.isfinite(t))[0])
        raise ValueError(f"{path}: time_s is not a number at row {k + 2} (1-based, header = row 1)")
    if np.any(np.diff(t) <= 0):
        k = int(np.flatnonzero(np.diff(t) <= 0)[0])
        raise ValueError(f"{path}: time_s must be strictly increasing; row {k + 3} (1-based, header = row 1)")
    # a row without a number (NaN, empty) is not compared — said, never averaged into NaN statistics
    bad = ~np.all(np.isfinite(np.column_stack([d[k] for k in d])), axis=1)
    if bad.all():
        raise ValueError(f"{path}: no row has finite values in every column")
    # a position or attitude no vehicle can have is refused with its row (the rows not compared stand in as 0)
    from insthermal.screening import check_range

    for col, what in (("latitude_deg", "latitude_rad"), ("longitude_deg", "longitude_rad"), ("height_m", "height_m"),
                      ("pitch_deg", "pitch_rad")):
        x = np.where(bad, 0.0, d[col])
        check_range(x if what == "height_m" else np.radians(x), what, f"{path}: column {col}", rows=True,
                    deg=what != "height_m")
    # roll and yaw may come unwrapped from another INS (720° after two turns): only a number no angle reaches
    for col in ("roll_deg", "yaw_deg"):
        big = ~bad & (np.abs(d[col]) > 1e6)
        if big.any():
            k = int(np.flatnonzero(big)[0])
            raise ValueError(f"{path}: column {col}: {float(d[col][k])!r} at row {k + 2} (1-based, header = row 1) "
                             "is not an angle in degrees (beyond ±1e6°)")
    if bad.any():
        from insthermal.screening import RecordWarning, row_spans

        rows = row_spans(np.flatnonzero(bad) + 2)
        warnings.warn(f"{path}: {int(bad.sum())} row(s) with NaN/empty values at rows {rows} (1-based, header = row "
                      "1): not compared", RecordWarning, stacklevel=2)
        d = {k: v[~bad] for k, v in d.items()}
    return d


def compare_solutions(sol, ref):
    """Error statistics of a solution against a reference, both as column dicts (edge units).

    The reference is interpolated to the solution times (angles unwrapped); solution epochs outside
    the reference's span are not compared.

    Returns
    -------
    dict
        ``attitude_error_deg`` → roll/pitch/yaw → rms/max/final, ``position_error_m`` →
        north/east/down, and with bias columns in both ``gyro_bias_error_dph`` → x/y/z.
    """
    from insthermal import earth
    from insthermal.metrics import named_error_stats

    t, tr = sol["time_s"], ref["time_s"]
    tol = 1e-6 * max(1.0, float(np.abs(tr).max()))
    inside = (t >= tr[0] - tol) & (t <= tr[-1] + tol)
    if inside.sum() < 1:
        raise ValueError(f"the solution ({t[0]:.3f}–{t[-1]:.3f} s) and the reference ({tr[0]:.3f}–{tr[-1]:.3f} s) "
                         "do not overlap")
    t = t[inside]

    def at(name, angle=False):
        y = ref[name]
        if angle:
            y = np.degrees(np.unwrap(np.radians(y)))
        return np.interp(t, tr, y)

    lat_r = np.radians(at("latitude_deg"))
    h_r = at("height_m")
    rn, re = np.vectorize(earth.radii)(lat_r)
    dlat = np.radians(sol["latitude_deg"][inside]) - lat_r
    dlon = np.radians(sol["longitude_deg"][inside] - at("longitude_deg"))
    dlon = (dlon + np.pi) % (2 * np.pi) - np.pi
    pos = np.column_stack([dlat * (rn + h_r), dlon * (re + h_r) * np.cos(lat_r), -(sol["height_m"][inside] - h_r)])
    att = np.column_stack([sol[f"{a}_deg"][inside] - at(f"{a}_deg", angle=True) for a in ("roll", "pitch", "yaw")])
    att = (att + 180.0) % 360.0 - 180.0

    out = {"epochs_compared": int(inside.sum()), "span_s": [float(t[0]), float(t[-1])],
           "attitude_error_deg": named_error_stats(att, ("roll", "pitch", "yaw")),
           "position_error_m": named_error_stats(pos, ("north", "east", "down"))}
    if all(f"gyro_bias_{a}_dph" in sol and f"gyro_bias_{a}_dph" in ref for a in "xyz"):
        b = np.column_stack([sol[f"gyro_bias_{a}_dph"][inside] - at(f"gyro_bias_{a}_dph") for a in "xyz"])
        out["gyro_bias_error_dph"] = named_error_stats(b, ("x", "y", "z"))
    return out


def cmd_compare(a):
    """``insthermal compare``: the scenario error statistics of any solution against any reference."""
    sol = _read_solution(a.solution)
    ref = _read_solution(a.truth)
    rep = compare_solutions(sol, ref)
    if a.json:
        print(json.dumps(rep, indent=1, allow_nan=False))
        return 0
    print(f"{a.solution} against {a.truth}: {rep['epochs_compared']} epochs, "
          f"{rep['span_s'][0]:.1f}–{rep['span_s'][1]:.1f} s")
    print(f"{'':<16}{'rms':>12}{'max':>12}{'final':>12}")
    for a_ in ("roll", "pitch", "yaw"):
        st = rep["attitude_error_deg"][a_]
        print(f"{a_ + ' [arcmin]':<16}" + "".join(f"{60 * st[k]:>12.4f}" for k in ("rms", "max", "final")))
    for a_ in ("north", "east", "down"):
        st = rep["position_error_m"][a_]
        print(f"{a_ + ' [m]':<16}" + "".join(f"{st[k]:>12.4f}" for k in ("rms", "max", "final")))
    for a_, st in rep.get("gyro_bias_error_dph", {}).items():
        print(f"{'bias ' + a_ + ' [deg/h]':<16}" + "".join(f"{st[k]:>12.5f}" for k in ("rms", "max", "final")))
    return 0
