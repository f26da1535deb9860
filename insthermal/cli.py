"""The ``insthermal`` command.

Contract (stable)::

    insthermal fit RECORD.csv [MORE.csv ...] -o MODEL.json [--method uniform|ols] [--centers N]
                   [--width W] [--rho R] [--inputs temperature|temperature+rate] [--gyro-unit U]
    insthermal compensate RECORD.csv -m MODEL.json -o OUT.csv
    insthermal evaluate RECORD.csv -m MODEL.json [--window-s S] [--json]
    insthermal navigate RECORD.csv [-m MODEL.json] [--position FIX.csv] [--velocity VEL.csv]
                   [--zupt all|INTERVALS.csv] [--init-llh LAT,LON,H] [--init-rpy R,P,Y | --align-s S] -o OUTDIR
    insthermal compare SOLUTION.csv TRUTH.csv [--json]
    insthermal simulate SCENARIO.toml -o OUTDIR [--json] [--runs N] [--scheduler ADDRESS] [--records]
    insthermal demo [--runs N] [--scheduler ADDRESS] [--paper]

Exit status 0 on success, 2 on bad input (with one line on stderr naming the problem).
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings

import numpy as np

from insthermal import interrupts
from insthermal.cliargs import HelpFormatter, _empty_values, _join_negative_values, _missing_inputs  # noqa: F401
from insthermal.metrics import drift_stats
from insthermal.model import INPUTS, ExtrapolationWarning, ThermalBiasModel
from insthermal.records import RecordWarning, check_outputs, read_record_csv
from insthermal.selection import load_model
from insthermal.units import GYRO_UNITS, gyro_unit_factor


def _add_lab_opts(p):
    p.add_argument("--columns", default=None, metavar="NAME=COL,...",
                   help="map the file's column names onto the contract, e.g. time=t,temperature=T_imu,gyro_x=wx")
    p.add_argument("--temperature-unit", default="C", choices=("C", "K", "F"), help="unit of the temperature column")
    p.add_argument("--time-format", default="s", choices=("s", "ms", "iso"),
                   help="time column in seconds, milliseconds or ISO-8601 stamps")


def _add_read_opts(p):
    _add_lab_opts(p)
    p.add_argument("--gyro-unit", default=None,
                   help=f"unit of gyro columns: {', '.join(GYRO_UNITS)}; default: the one the file's units line "
                        "declares (# insthermal units: gyro=…), else deg/h")
    p.add_argument("--drop-nan", action="store_true", help="drop rows with missing/NaN/inf values")
    p.add_argument("--skip-s", type=float, default=None, help="drop the first S seconds of each record")
    p.add_argument("--until-s", type=float, default=None, help="drop data after S seconds")


def _read(path, a):
    from insthermal.fileio import parse_column_map

    return read_record_csv(path, gyro_unit=a.gyro_unit, drop_nonfinite=a.drop_nan, skip_s=a.skip_s,
                           until_s=a.until_s, carry=False, columns=parse_column_map(a.columns),
                           temperature_unit=a.temperature_unit, time_format=a.time_format)


def build_parser():
    """The argparse parser of the ``insthermal`` command."""
    from insthermal import __version__

    p = argparse.ArgumentParser(prog="insthermal", description="FOG temperature compensation (RBF + EKF) and a "
                                "filter-integrated INS. Units at the edges: deg/h, deg, °C, s; SI inside.")
    p.add_argument("--version", action="version", version=f"insthermal {__version__}")
    sub = p.add_subparsers(dest="cmd", required=True)
    D = HelpFormatter

    f = sub.add_parser("fit", help="fit a thermal bias model on one or more records", formatter_class=D,
                       epilog="examples: insthermal fit warmup_20C.csv -o fog.json   (the paper's network)\n"
                              "          insthermal fit a.csv b.csv -o fog.json --select auto")
    f.add_argument("records", nargs="+", metavar="RECORD.csv",
                   help="thermal records (time_s, temperature_c, gyro_x, gyro_y, gyro_z); several = separate runs "
                        "fitted together, one level each")
    f.add_argument("-o", "--output", required=True, metavar="MODEL.json", help="the model file to write (JSON)")
    f.add_argument("--method", choices=("uniform", "ols"), default="uniform",
                   help="centres evenly spread over the temperature range (the paper), or chosen by orthogonal least "
                        "squares (Chen–Cowan–Grant) up to --rho")
    f.add_argument("--centers", type=int, default=4, help="centres for --method uniform (paper: 4)")
    f.add_argument("--width", type=float, default=None, help="Gaussian width, normalised input units")
    f.add_argument("--rho", type=float, default=0.01, help="OLS tolerance on 1 − Σ err")
    f.add_argument("--max-centers", type=int, default=30, help="OLS cap on centres")
    f.add_argument("--inputs", choices=INPUTS, default="temperature",
                   help="network inputs: temperature alone (the paper), or with its rate (heating/cooling hysteresis)")
    f.add_argument("--affine", action="store_true", help="affine tail: extrapolate linearly")
    f.add_argument("--extrapolation", choices=("clamp", "linear", "network"), default="clamp",
                   help="outside the calibrated range: hold the edge value, continue the edge tangent, or "
                        "evaluate the network as is")
    f.add_argument("--average-s", type=float, default=1.0, help="block averaging before the fit, s")
    f.add_argument("--robust", choices=("none", "huber"), default="none", help="robust (IRLS) loss")
    f.add_argument("--median-window", type=int, default=0, help="odd median pre-filter length (0 = off)")
    f.add_argument("--temp-lag-s", default="0", metavar="S|auto",
                   help="the networks take the temperature through a first-order lag of S seconds (the coil behind "
                        "its sensor); auto: the lag the held-out residual favours (0 = the reading itself, the paper)")
    f.add_argument("--earth-rate", default=None, metavar="LAT[,ROLL,PITCH,YAW]",
                   help="the bench's latitude and the unit's attitude on it, deg: the target is the bias against the "
                        "earth rate it senses (the model then carries the turn-on level); default: the drift about "
                        "each run's own level")
    f.add_argument("--select", choices=("none", "auto"), default="none",
                   help="auto: choose the model family per axis by leave-one-run-out (several records) or "
                        "blocked (one record) validation; an axis whose drift does not repeat is not compensated")
    f.add_argument("--folds", type=int, default=5, help="blocks for --select auto on a single record")
    f.add_argument("--glitch", choices=("exclude", "keep", "error"), default="exclude",
                   help="temperature jumps (> 1 °C/s) and gyro spikes (> 50 robust σ): reported, and left out of the "
                        "fit and the calibrated range, kept, or refused")
    f.add_argument("--plot", default=None, metavar="DIR",
                   help="write the bias–temperature map and the residual against temperature into DIR")
    f.add_argument("--max-memory-gb", type=float, default=4.0,
                   help="refuse a fit whose design matrices would need more than this")
    _add_read_opts(f)

    c = sub.add_parser("compensate", help="write a compensated copy of a record", formatter_class=D,
                       epilog="example: insthermal compensate run.csv -m fog.json -o run_comp.csv")
    c.add_argument("record", metavar="RECORD.csv", help="the thermal record to compensate")
    c.add_argument("-m", "--model", required=True, metavar="MODEL.json", help="the model file (insthermal fit)")
    c.add_argument("-o", "--output", required=True, metavar="OUT.csv",
                   help="the compensated copy: every row and column kept, bias_x/y/z and extrapolated added")
    c.add_argument("--force", action="store_true",
                   help="compensate a record that already carries bias_x/y/z (its bias columns are replaced)")
    _add_read_opts(c)

    e = sub.add_parser("evaluate", help="drift before/after compensation on a record", formatter_class=D,
                       epilog="example: insthermal evaluate warmup_25C.csv -m fog.json --json")
    e.add_argument("record", metavar="RECORD.csv", help="a thermal record the model was not fitted on")
    e.add_argument("-m", "--model", required=True, metavar="MODEL.json", help="the model file (insthermal fit)")
    e.add_argument("--window-s", type=float, default=60.0, help="averaging window of the drift figures, s")
    e.add_argument("--json", action="store_true", help="machine-readable output")
    e.add_argument("--plot", default=None, metavar="DIR",
                   help="write the bias–temperature map with this record, the drift and Allan deviation before/after "
                        "and the residual against temperature into DIR")
    _add_read_opts(e)

    sm = sub.add_parser("simulate", help="run a scenario end to end (a file, or a shipped scenario by name)",
                        formatter_class=D,
                        epilog="examples: insthermal simulate land_vehicle_gnss -o out\n"
                               "          insthermal simulate my.toml -o out --set run.duration_s=600 "
                               "--set imu.grade=tactical\n          insthermal scenarios   (the shipped ones)")
    sm.add_argument("scenario", metavar="SCENARIO.toml|NAME",
                    help="a scenario file, or the name of a shipped one (insthermal scenarios)")
    sm.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                    help="override a scenario key (TOML value syntax; validated like the file); repeatable")
    sm.add_argument("-o", "--output", required=True, metavar="OUTDIR",
                    help="output directory: summary.json, series CSVs, figures (and records/ with --records)")
    sm.add_argument("--records", action="store_true",
                    help="also write the test run as files (OUTDIR/records: imu.csv, aiding, truth.csv, calibration "
                         "record, model) that `insthermal navigate` reproduces the variants from")
    _add_campaign_opts(sm)

    from insthermal.navcli import add_navigate_parser

    add_navigate_parser(sub, _add_lab_opts)

    cp = sub.add_parser("compare", help="error statistics of a solution against a reference (truth) solution")
    cp.add_argument("solution", metavar="SOLUTION.csv", help="a navigate solution (solution.csv)")
    cp.add_argument("truth", metavar="TRUTH.csv",
                    help="the reference: time_s, latitude_deg, longitude_deg, height_m, roll_deg, pitch_deg, yaw_deg "
                         "(and, to judge the biases, gyro_bias_x_dph, gyro_bias_y_dph, gyro_bias_z_dph); a "
                         "simulation's truth.csv has them")
    cp.add_argument("--json", action="store_true", help="machine-readable output")

    sub.add_parser("scenarios", help="list the shipped scenarios")
    im = sub.add_parser("imus", help="list the shipped IMU specifications (navigate --imu NAME)")
    im.add_argument("name", nargs="?", default=None, help="print this one as TOML (a start for your own file)")

    d = sub.add_parser("demo", help="the main job: the default scenario end to end", formatter_class=D)
    d.add_argument("-o", "--output", default="insthermal-out", metavar="OUTDIR",
                   help="output directory: summary.json, series CSVs and figures")
    d.add_argument("--paper", action="store_true", help="print the paper reproduction table instead")
    d.add_argument("--seed", type=int, default=None, help="override the scenario seed")
    _add_campaign_opts(d)
    return p


def _add_campaign_opts(p):
    p.add_argument("--json", action="store_true", help="print summary.json to stdout instead of the table")
    p.add_argument("--runs", type=int, default=1, help="N seeds: mean and spread per metric")
    p.add_argument("--workers", type=int, default=None, help="local processes for --runs (default: all cores)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run the campaign on a Dask cluster (needs the 'dask' extra)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def _cmd_fit(a):
    from insthermal.screening import screen_glitches

    if not a.max_memory_gb > 0:  # NaN would pass every comparison below: no limit at all
        raise ValueError(f"--max-memory-gb must be a positive number of GB (inf: no limit), got {a.max_memory_gb!r}")
    check_outputs([a.output], a.records, files=[(a.output, "-o")])
    recs = [screen_glitches(_read(p, a), a.glitch) for p in a.records]
    n = sum(len(r) for r in recs)
    ncols = (a.centers if a.method == "uniform" else a.max_centers) + len(recs) + 3
    avg = max(1.0, a.average_s / max(min(float(np.median(np.diff(r.t_s))) for r in recs), 1e-9))
    need = (n / avg) * ncols * 8 * 6 / 1e9 + n * 8 * 10 / 1e9  # design copies + the records themselves
    if need > a.max_memory_gb:
        raise ValueError(f"this fit would need about {need:.1f} GB ({n} samples, {ncols} design columns); "
                         f"raise --max-memory-gb (now {a.max_memory_gb:g}) or use fewer centres / a longer --average-s")
    robust = None if a.robust == "none" else a.robust
    if a.select == "auto":
        from insthermal.selection import select_model

        fixed = [f"--{n.replace('_', '-')}" for n, default in (("method", "uniform"), ("centers", 4), ("width", None),
                                                                ("inputs", "temperature"), ("affine", False),
                                                                ("extrapolation", "clamp"), ("rho", 0.01))
                 if getattr(a, n) != default]
        fixed += [f for f, given in (("--earth-rate", a.earth_rate is not None), ("--temp-lag-s", a.temp_lag_s != "0"))
                  if given]
        if fixed:
            raise ValueError(f"{', '.join(fixed)} cannot be combined with --select auto, which chooses the family "
                             "per axis")

        if a.plot:
            from insthermal.outdir import check_output_dir

            check_output_dir(a.plot, a.records)
        m = select_model(recs, folds=a.folds, average_s=a.average_s, robust=robust, median_window=a.median_window)
        m.save(a.output)
        if a.plot:
            _fit_plots(m, recs, a.plot)
        rep = m.report
        print(f"model selection ({rep['validation']}, {rep['runs']} record(s)); {rep['score']}:")
        for ax, r in rep["axes"].items():
            h = r["held_out_drift_rms_dph"]
            print(f"  {ax}: {r['family']:<24} held-out drift {h['uncompensated']:.4f} → "
                  f"{(h['best'] if r['compensated'] else h['uncompensated']):.4f} deg/h  ({r['why']})")
        # what each axis's fit measured of its own error: the filter's residual prior (as for one model)
        for line in _residual_lines(m):
            print(line)
        print(f"wrote {a.output}")
        return 0
    auto_lag = a.temp_lag_s.strip().lower() == "auto"
    try:  # a number; its range is the model's own check (below)
        lag = 0.0 if auto_lag else float(a.temp_lag_s)
    except ValueError:
        raise ValueError(f"--temp-lag-s must be a number of seconds ≥ 0 or 'auto', got {a.temp_lag_s!r}") from None
    m = ThermalBiasModel(method=a.method, n_centers=a.centers, width=a.width, rho=a.rho,
                         max_centers=a.max_centers, inputs=a.inputs, affine=a.affine,
                         average_s=a.average_s, extrapolation=a.extrapolation,
                         robust=robust, median_window=a.median_window,
                         temp_lag_s=lag)
    m._check_params()
    if a.plot:
        from insthermal.outdir import check_output_dir

        check_output_dir(a.plot, a.records)
    ref = _earth_rate(a.earth_rate)
    if auto_lag:
        from insthermal.residual import choose_temp_lag

        m = choose_temp_lag(m, recs, reference_rate=ref)
        tl = m.provenance_["temp_lag"]
        print("temperature lag (held-out misfit relative to none, mean over the axes): "
              + ", ".join(f"{g:g} s {s:.3f}" for g, s in zip(tl["lags_s"], tl["score"], strict=True))
              + f"; chosen {tl['chosen_s']:g} s")
    else:
        m.fit(recs, reference_rate=ref)
    m.save(a.output)
    if a.plot:
        _fit_plots(m, recs, a.plot)
    ncent = [n.centers_.shape[0] for n in m.nets_]
    print(f"fitted {len(recs)} record(s), {m.provenance_['averaged_samples']} averaged samples; "
          f"temperature range {m.x_lo_[0]:.2f}–{m.x_hi_[0]:.2f} °C"
          + (f" (the reading through a {m.temp_lag_s:g} s lag)" if m.temp_lag_s else ""))
    for i, ax in enumerate("xyz"):
        extra = f", {m.downweighted_[i]} down-weighted" if m.robust else ""
        print(f"  {ax}: {ncent[i]} centres, train NMSE {m.train_nmse_[i]:.2e}{extra}")
    for line in _residual_lines(m):
        print(line)
    print(f"wrote {a.output}")
    return 0


def _earth_rate(text):
    """``--earth-rate LAT[,ROLL,PITCH,YAW]`` (deg) → the earth rate a static unit senses, body axes, rad/s."""
    if text is None:
        return None
    from insthermal.units import parse_numbers

    v = parse_numbers(text)
    if len(v) not in (1, 4) or not all(np.isfinite(v)) or abs(v[0]) > 90 or any(abs(x) > 360 for x in v[1:]):
        raise ValueError(f"--earth-rate must be LAT[,ROLL,PITCH,YAW] in degrees (|LAT| ≤ 90), got {text!r}")
    from insthermal.earth import omega_ie_n
    from insthermal.rotation import euler_to_dcm

    rpy = np.radians(v[1:] if len(v) == 4 else [0.0, 0.0, 0.0])
    return np.asarray(euler_to_dcm(rpy)).T @ omega_ie_n(np.radians(v[0]))


def _fit_plots(m, recs, outdir):
    from insthermal import plots
    from insthermal.outdir import staged_output_dir

    with staged_output_dir(outdir, [r.name for r in recs]) as d:
        names = ", ".join(r.name for r in recs)
        plots.bias_temperature_map(m, recs, d / "bias_temperature.png",
                                   title=f"bias against temperature — fitted on {names}")
        T = np.concatenate([m.input_temperature(r.t_s, r.temp_c) for r in recs])  # the axis of the range
        res = np.vstack([_level_free(r.gyro - _predict(m, r, quiet=True)[0]) for r in recs])
        plots.residual_vs_temperature(T, res / gyro_unit_factor("deg/h"), d / "residual_temperature.png",
                                      calibrated=(float(m.x_lo_[0]), float(m.x_hi_[0])))
    print(f"wrote {outdir}/bias_temperature.png, residual_temperature.png")


def _level_free(x):
    return x - x.mean(axis=0)


def _predict(m, r, quiet=False):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", ExtrapolationWarning)
        bias, flags = m.predict(r.temp_c, r.t_s, return_extrapolated=True)
    if not quiet:
        for w in caught:
            print(f"warning: {w.message}", file=sys.stderr)
    return bias, flags


def _cmd_compensate(a):
    from insthermal.records import REQUIRED_COLUMNS, ThermalRecord, read_table_csv, rewrite_record_csv, validate_series
    from insthermal.units import canonical_gyro_unit

    check_outputs([a.output], [a.record, a.model], files=[(a.output, "-o")])
    m = load_model(a.model)
    from insthermal.fileunits import declared_units, resolve_unit

    a.gyro_unit = resolve_unit(declared_units(a.record), "gyro", a.gyro_unit, "deg/h", "--gyro-unit", a.record)
    factor = gyro_unit_factor(a.gyro_unit)
    from insthermal.records import parse_column_map, to_celsius

    cmap = parse_column_map(a.columns)
    if a.time_format != "s":
        raise ValueError("compensate carries time_s as written; --time-format applies to fit, evaluate and navigate")
    header, d, _ = read_table_csv(a.record, REQUIRED_COLUMNS, columns=cmap)
    d["temperature_c"] = to_celsius(d["temperature_c"], a.temperature_unit)
    done = [c for c in ("bias_x", "bias_y", "bias_z") if c in header]
    if done and not a.force:
        raise ValueError(f"{a.record}: already carries {', '.join(done)} (a compensated record?); compensating it "
                         "again would subtract the bias twice; use --force to do it anyway")
    g = np.column_stack([d[c] for c in ("gyro_x", "gyro_y", "gyro_z")]) * factor
    # a row whose gyro is missing keeps its place: NaN out, flagged in `gyro_missing` (time and temperature are
    # needed for every row)
    g_nan = ~np.isfinite(g) & (np.isfinite(d["time_s"]) & np.isfinite(d["temperature_c"]))[:, None]
    g_fill = np.where(g_nan, 0.0, g)
    t, T, g, keep = validate_series(d["time_s"], d["temperature_c"], g_fill, a.record, drop_nonfinite=a.drop_nan)
    g_nan = g_nan[keep]
    if a.skip_s is not None or a.until_s is not None:
        r = ThermalRecord(t, T, g, name=a.record).trim(a.skip_s, a.until_s)
        sel = np.isin(t, r.t_s)
        keep[np.flatnonzero(keep)[~sel]] = False
        t, T, g = r.t_s, r.temp_c, r.gyro
        g_nan = g_nan[sel]
    r = ThermalRecord(t, T, g, name=a.record, gyro_unit=canonical_gyro_unit(a.gyro_unit))
    bias, flags = _predict(m, r)
    comp = (g - bias) / factor
    b = bias / factor
    if not (np.all(np.isfinite(comp)) and np.all(np.isfinite(b))):
        raise ValueError(f"{a.model}: the model predicts non-finite biases for {a.record}; nothing written")
    comp[g_nan] = np.nan
    added = {"bias_x": b[:, 0], "bias_y": b[:, 1], "bias_z": b[:, 2], "extrapolated": flags.astype(int)}
    if g_nan.any():
        added["gyro_missing"] = g_nan.any(axis=1).astype(int)
    rewrite_record_csv(a.record, a.output, keep,
                       {cmap.get(c, c): comp[:, i] for i, c in enumerate(("gyro_x", "gyro_y", "gyro_z"))}, added)
    print(f"wrote {a.output}: {len(r)} rows, {int(flags.sum())} extrapolated"
          + (f", {int(g_nan.any(axis=1).sum())} with a missing gyro sample (NaN out, gyro_missing = 1)"
             if g_nan.any() else ""))
    return 0


def evaluate_record(m, r, window_s=60.0):
    """Evaluation report (dict, deg/h) of model ``m`` on record ``r``."""
    bias, flags = _predict(m, r)
    before = drift_stats(r.t_s, r.gyro, window_s)
    after = drift_stats(r.t_s, r.gyro - bias, window_s)
    k = gyro_unit_factor("deg/h")
    axes = {}
    for i, ax in enumerate("xyz"):
        axes[ax] = {
            "compensated": bool(m.enabled_[i]),
            "model": (m.report.get("axes", {}).get(ax, {}).get("family", "selected") if hasattr(m, "report") else
                      f"{m.method} {m.nets_[i].centers_.shape[0]} centres, {m.inputs}"
                      + (f" lagged {m.temp_lag_s:g} s" if m.temp_lag_s else "")),
            "drift_std_before_dph": float(before["std"][i] / k),
            "drift_std_after_dph": float(after["std"][i] / k),
            "drift_p2p_before_dph": float(before["p2p"][i] / k),
            "drift_p2p_after_dph": float(after["p2p"][i] / k),
            "reduction": float(before["std"][i] / after["std"][i]) if after["std"][i] > 0 else float("inf"),
        }
    return {
        "record": r.name,
        "window_s": window_s,
        "samples": len(r),
        "temperature_c": [float(r.temp_c.min()), float(r.temp_c.max())],
        "calibrated_range_c": [float(m.x_lo_[0]), float(m.x_hi_[0])],
        # the range is of the model's input temperature: the reading through this lag (0: the reading)
        "temp_lag_s": float(getattr(m, "temp_lag_s", 0.0)),
        "extrapolated_samples": int(flags.sum()),
        "extrapolated_fraction": float(flags.mean()),
        "axes": axes,
    }


def _nan_to_null(v):
    """A JSON-ready copy: NaN (nothing measured) as None, through lists and dicts."""
    if isinstance(v, dict):
        return {k: _nan_to_null(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_nan_to_null(x) for x in v]
    return None if isinstance(v, float) and v != v else v


def _residual_lines(m):
    """What the model measured of its own error at fit (the filter's residual prior comes from it)."""
    r = getattr(m, "residual_", None)
    if not r or "cv_rms_dph" not in r:
        why = (r or {}).get("validation", "not measured (a model file from before this was stored)")
        return [f"held-out residual: {why}"]
    # an axis with no model (per-axis selection) measured nothing: "–"
    f = lambda k: "/".join("–" if x != x else f"{x:.3g}" for x in r[k])
    lines = [f"held-out residual ({r['validation']}), x/y/z [deg/h]: misfit of 120 s means {f('cv_rms_dph')}, "
             f"noise {f('noise_dph')}",
             f"  moves {f('temp_slope_dph_per_c')} per °C; rate coefficient {f('rate_coeff_dph_per_cpm')} per °C/min"
             + ("" if r.get("rate_separable") else " (rate not separable from temperature here)")
             + (f"; hysteresis {f('hysteresis_dph')}" if r.get("hysteresis_dph") else "")]
    lines.append(f"  curve slope {f('curve_slope_dph_per_c')} per °C; calibration ambients "
                 + ", ".join(f"{x:.1f}" for x in r.get("ambients_c", [])) + " °C")
    return lines


def _cmd_evaluate(a):
    if a.plot:
        from insthermal.outdir import check_output_dir

        check_output_dir(a.plot, [a.record, a.model])
    m = load_model(a.model)
    r = _read(a.record, a)
    rep = evaluate_record(m, r, a.window_s)
    res = getattr(m, "residual_", None)
    # JSON has no NaN: an axis that measured nothing (no model there) is null
    rep["model_residual"] = _nan_to_null(res)
    if a.plot:
        _evaluate_plots(m, r, a.plot, a.window_s)
    if a.json:
        print(json.dumps(rep, indent=1))
        return 0
    print(f"{r.name}: {len(r)} samples, temperature {rep['temperature_c'][0]:.2f}–{rep['temperature_c'][1]:.2f} °C "
          f"(calibrated {rep['calibrated_range_c'][0]:.2f}–{rep['calibrated_range_c'][1]:.2f} °C)")
    print(f"extrapolated: {rep['extrapolated_samples']} samples ({100 * rep['extrapolated_fraction']:.1f} %)")
    print(f"drift of {a.window_s:g} s averages [deg/h]")
    print(f"{'axis':<5}{'std before':>12}{'std after':>11}{'p2p before':>12}{'p2p after':>11}{'reduction':>11}")
    for ax, v in rep["axes"].items():
        note = f"  {v['model']}" if v["compensated"] else "  (not compensated: model selection)"
        print(f"{ax:<5}{v['drift_std_before_dph']:>12.4f}{v['drift_std_after_dph']:>11.4f}"
              f"{v['drift_p2p_before_dph']:>12.4f}{v['drift_p2p_after_dph']:>11.4f}{v['reduction']:>10.1f}×{note}")
    for line in _residual_lines(m):
        print(line)
    return 0


def _evaluate_plots(m, r, outdir, window_s):
    from insthermal import plots
    from insthermal.metrics import window_average
    from insthermal.outdir import staged_output_dir

    k = gyro_unit_factor("deg/h")
    bias, _ = _predict(m, r, quiet=True)
    with staged_output_dir(outdir) as d:
        plots.bias_temperature_map(m, [], d / "bias_temperature.png", test=r,
                                   title=f"bias against temperature — {r.name} (grey) against the fitted curve")
        plots.drift_before_after(r.t_s, r.gyro / k, (r.gyro - bias) / k, window_s, d / "drift.png",
                                 title=f"{r.name}: {window_s:g} s averages before and after compensation")
        # Allan deviation on 1 s averages (a long record at 1 kHz would take long and tell nothing more)
        w1 = window_average(r.t_s, r.gyro / k, 1.0)
        w2 = window_average(r.t_s, (r.gyro - bias) / k, 1.0)
        if w1.shape[0] >= 20:
            plots.allan_before_after(w1, w2, 1.0, d / "allan.png")
        plots.residual_vs_temperature(m.input_temperature(r.t_s, r.temp_c), _level_free(r.gyro - bias) / k,
                                      d / "residual_temperature.png",
                                      calibrated=(float(m.x_lo_[0]), float(m.x_hi_[0])))
    print(f"wrote {outdir}/bias_temperature.png, drift.png, allan.png, residual_temperature.png", file=sys.stderr)


def _table(summary):
    """Variant × roll/pitch/yaw RMS and final error table (arc-minutes)."""
    lines = [f"{'variant':<14}" + "".join(f"{a + ' rms':>11}{a + ' final':>12}" for a in ("roll", "pitch", "yaw"))
             + "   [arcmin]"]
    for v in summary["variants"]:
        att = summary[v]["attitude_error_deg"]
        lines.append(f"{v:<14}" + "".join(f"{60 * att[a]['rms']:>11.3f}{60 * att[a]['final']:>12.3f}"
                                           for a in ("roll", "pitch", "yaw")))
    if "rbf" in summary and "drift_reduction" in summary["rbf"]:
        r, n = summary["rbf"]["drift_reduction"], summary["rbf"]["train_nmse"]
        lines.append("RBF thermal drift reduction on the test run: "
                     + ", ".join(f"{a} {r[a]:.1f}×" for a in "xyz")
                     + "; train NMSE " + ", ".join(f"{n[a]:.1e}" for a in "xyz"))
    if "campaign" in summary:
        c = summary["campaign"]
        lines.append(f"mean of {c['runs']} runs (seeds {c['seeds'][0]}–{c['seeds'][-1]}); spread in summary.json")
    return "\n".join(lines)


def _simulate(scn, a):
    # sim is the simulated world shipped beside insthermal; only simulate/demo reach into it
    from tqdm import tqdm

    from sim.campaign import run_campaign, write_campaign, write_outputs
    from sim.scenario import run_scenario

    if a.runs < 1:
        raise ValueError(f"--runs must be at least 1, got {a.runs}")
    from insthermal.outdir import check_output_dir

    check_output_dir(a.output, getattr(a, "inputs", ()))
    quiet = a.no_progress or a.json
    if a.runs == 1 and a.scheduler is None:
        stages = ["calibration"] + list(scn["compensation"]["variants"])
        with tqdm(total=len(stages), desc=scn.name, disable=quiet, file=sys.stderr) as bar:
            res = run_scenario(scn, progress=lambda label: (bar.set_postfix_str(label), bar.update()))
        if getattr(a, "records", False):
            from sim.campaign import write_records

            summary = write_outputs(res, a.output, extra=lambda d: write_records(res, d))
        else:
            summary = write_outputs(res, a.output)
    else:
        if getattr(a, "records", False):
            raise ValueError("--records writes the files of one run; it cannot be combined with --runs or --scheduler")
        with tqdm(total=a.runs, desc=f"{scn.name} × {a.runs}", disable=quiet, file=sys.stderr) as bar:
            sums = run_campaign(scn, a.runs, workers=a.workers, scheduler=a.scheduler, progress=bar.update)
        summary = write_campaign(sums, a.output)
    if a.json:
        print(json.dumps(summary, indent=1))
    else:
        print(_table(summary))
        what = ("series CSVs and figures" if "campaign" not in summary
                else "runs.json (every seed), spread_yaw_rms.png and campaign_metrics.png")
        print(f"wrote {a.output}/summary.json, {what}")
    return 0


def _cmd_simulate(a):
    from sim.scenario import load_scenario, resolve_scenario

    path = resolve_scenario(a.scenario)
    scn = load_scenario(path, a.set or ())
    # what the run reads: an OUTDIR holding one of them is refused
    a.inputs = [path] + list(scn["calibration"]["records"] or []) + \
        ([scn["imu"]["thermal_record"]] if scn["imu"]["thermal_record"] else [])
    return _simulate(scn, a)


def _cmd_scenarios(a):
    import textwrap

    from sim.scenario import SCENARIO_DIR

    for p in sorted(SCENARIO_DIR.glob("*.toml")):
        # the file's opening comment up to its first full stop (a sentence may run over several lines)
        words = []
        for line in p.read_text(encoding="utf-8").splitlines():
            if not line.startswith("#"):
                break
            words.append(line.lstrip("# ").strip())
            if words[-1].endswith("."):
                break
        print(textwrap.fill(" ".join(words), 120, initial_indent=f"{p.stem:<24} ", subsequent_indent=" " * 25))
    print(f"(in {SCENARIO_DIR}; run one with: insthermal simulate NAME -o OUTDIR)")
    return 0


def _cmd_imus(a):
    from insthermal.imuspec import IMU_DIR, load_imu_spec, shipped_imus

    if a.name:
        print(load_imu_spec(a.name).to_toml(), end="")
        return 0
    for name in shipped_imus():
        s = load_imu_spec(name)
        print(f"{name:<18} {s.description}")
        print(f"{'':<18} gyro {s.gyro_bias_instability_dph:g} deg/h in-run, {s.gyro_turn_on_bias_dph:g} deg/h turn-on, "
              f"ARW {s.gyro_arw_dpsh:g} deg/√h; accel {s.accel_turn_on_bias_ug:g} µg turn-on, "
              f"VRW {s.accel_vrw_mpsph:g} m/s/√h")
    print(f"(in {IMU_DIR}; insthermal imus NAME prints one as TOML; navigate --imu NAME|FILE)")
    return 0


def _cmd_demo(a):
    if a.paper:
        from insthermal.outdir import check_output_dir
        from sim.paper import format_paper_table, reproduce_paper, write_paper_outputs

        check_output_dir(a.output)
        res = reproduce_paper(seed=1 if a.seed is None else a.seed)
        print(format_paper_table(res))
        write_paper_outputs(res, a.output)
        print(f"wrote {a.output}/paper.json and the paper's Fig. 2–5 analogues (paper_fig*.png)")
        return 0
    from sim.scenario import SCENARIO_DIR, load_scenario

    scn = load_scenario(SCENARIO_DIR / "static_warmup_zupt.toml")
    if a.seed is not None:
        scn = scn.with_seed(a.seed)
    return _simulate(scn, a)


def main(argv=None):
    """Entry point of the ``insthermal`` console script."""
    argv = _join_negative_values(list(sys.argv[1:] if argv is None else argv))
    parser = build_parser()
    a = parser.parse_args(argv)
    from insthermal.navcli import cmd_compare, cmd_navigate

    cmds = {"fit": _cmd_fit, "compensate": _cmd_compensate, "evaluate": _cmd_evaluate,
            "simulate": _cmd_simulate, "demo": _cmd_demo, "navigate": cmd_navigate, "compare": cmd_compare,
            "scenarios": _cmd_scenarios, "imus": _cmd_imus}
    stopped = f"insthermal {a.cmd}: interrupted; nothing partial written"
    try:
        with interrupts.handled(), warnings.catch_warnings():
            warnings.simplefilter("always", RecordWarning)
            warnings.showwarning = lambda m, *args, **kw: print(f"warning: {m}", file=sys.stderr)
            _empty_values(a, parser)
            _missing_inputs(a)
            return cmds[a.cmd](a)
    except (ValueError, OSError, RuntimeError) as e:
        # a library's own error on the way out of an interrupt (matplotlib: "Invalid bounding box")
        if interrupts.caused_by_interrupt(e):
            print(stopped, file=sys.stderr)
            return 130
        print(f"insthermal {a.cmd}: error: {e}", file=sys.stderr)
        return 2
    except (KeyboardInterrupt, interrupts.Terminated):
        print(stopped, file=sys.stderr)
        return 130
    except MemoryError:
        print(f"insthermal {a.cmd}: error: out of memory; use a shorter record, fewer centres or a longer "
              "--average-s", file=sys.stderr)
        return 2
    except Exception as e:  # a bug, not bad input: one line, no traceback, and say so
        if interrupts.caused_by_interrupt(e):
            print(stopped, file=sys.stderr)
            return 130
        print(f"insthermal {a.cmd}: internal error ({type(e).__name__}: {e}); please report it with the command "
              "line", file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
