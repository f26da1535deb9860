"""Campaigns: one scenario over N seeds, locally (all cores) or on a Dask cluster, and the outputs.

The unit of work is :func:`run_one` (a scenario dict and a seed → summary dict), so that
the local process pool and ``dask.distributed`` run the very same function and give
identical numbers for the same seeds.
"""

from __future__ import annotations

import csv
import math
import multiprocessing
import os
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from insthermal.units import ARW_DPSH_TO_RPSS, DPH_TO_RPS, UG_TO_MPS2, VRW_MPSSH_TO_MPSS
from sim.scenario import ScenarioResult, parse_scenario, run_scenario

__all__ = ["run_one", "run_campaign", "aggregate", "write_outputs", "write_campaign", "nees_campaign"]


def run_one(cfg, name, seed):
    """Run one seed of a scenario given as a plain dict; return its summary (picklable)."""
    scn = parse_scenario(cfg, name).with_seed(seed)
    return run_scenario(scn).summary()


def run_campaign(scn, runs, workers=None, scheduler=None, progress=None):
    """Run ``runs`` seeds (run.seed, run.seed + 1, …) and return their summaries in seed order.

    Parameters
    ----------
    scn : Scenario
    runs : int
        ≥ 1.
    workers : int, optional
        Local processes (default: all cores).
    scheduler : str or dask.distributed.Client, optional
        Dask scheduler address (``tcp://host:8786``) or a client: run there instead.
    progress : callable, optional
        Called once per finished run.
    """
    if int(runs) != runs or runs < 1:
        raise ValueError(f"`runs` must be a positive integer, got {runs!r}")
    seeds = [scn["run"]["seed"] + i for i in range(int(runs))]
    tick = progress or (lambda: None)
    if scheduler is not None:
        try:
            from dask.distributed import Client, as_completed
        except ImportError:  # pragma: no cover - optional extra
            raise RuntimeError("--scheduler needs dask.distributed: pip install 'insthermal[dask]'") from None
        own = not isinstance(scheduler, Client)
        client = Client(scheduler) if own else scheduler
        try:
            futs = client.map(run_one, [scn.cfg] * len(seeds), [scn.name] * len(seeds), seeds, pure=False)
            for _ in as_completed(futs):
                tick()
            return client.gather(futs)
        finally:
            if own:
                client.close()
    n_workers = min(len(seeds), workers or os.cpu_count() or 1)
    if n_workers == 1:
        out = []
        for s in seeds:
            out.append(run_one(scn.cfg, scn.name, s))
            tick()
        return out
    # spawn, not fork: numba's OpenMP threads in the parent make fork() unsafe
    with ProcessPoolExecutor(max_workers=n_workers, mp_context=multiprocessing.get_context("spawn")) as ex:
        futs = [ex.submit(run_one, scn.cfg, scn.name, s) for s in seeds]
        out = []
        for f in futs:
            out.append(f.result())
            tick()
        return out


def _leaves(d, prefix=()):
    for k, v in d.items():
        if isinstance(v, dict):
            yield from _leaves(v, prefix + (k,))
        elif isinstance(v, float | int) and not isinstance(v, bool):
            yield prefix + (k,), float(v)


def _set(d, path, v):
    for k in path[:-1]:
        d = d.setdefault(k, {})
    d[path[-1]] = v


def nees_campaign(name, variant, duration_s, imu_rate_hz, calibration_s, aid_rate_hz=None, over=(), runs=20,
                  first_seed=100):
    """Monte Carlo consistency of one filter variant of a shipped scenario, shortened.

    Parameters
    ----------
    name : str
        Scenario file in ``SCENARIO_DIR``.
    variant : str
        A filter variant ('ekf', 'rbf+ekf', …).
    duration_s, imu_rate_hz, calibration_s : float
        The shortened run.
    aid_rate_hz : float, optional
        Aiding rate instead of the scenario's.
    over : sequence of str
        ``section.key=value`` overrides.
    runs, first_seed : int
        Seeds ``first_seed … first_seed + runs − 1``.

    Returns
    -------
    dict of ndarray
        Per seed (axis 0) and epoch (axis 1): ``nees_attitude``, ``nees_gyro_bias`` (R, K) of the ψ and
        gyro-bias blocks against the truth, ``nis`` (R, K) per 3 degrees of freedom, ``z_attitude``,
        ``z_gyro_bias`` (R, K, 3) error/σ per state, ``gyro_bias_error_dph`` (R, K, 3).
    """
    from sim.closedloop import judge
    from sim.scenario import SCENARIO_DIR, load_scenario, with_overrides

    base = load_scenario(SCENARIO_DIR / name).shortened(duration_s=duration_s, calibration_s=calibration_s,
                                                        imu_rate_hz=imu_rate_hz)
    if over:
        base = with_overrides(base, list(over))
    cfg = {k: dict(v) for k, v in base.cfg.items()}
    cfg["compensation"]["variants"] = [variant]
    if aid_rate_hz:
        cfg["aiding"]["rate_hz"] = aid_rate_hz
    base = parse_scenario(cfg, base.name)
    out = {k: [] for k in ("nees_attitude", "nees_gyro_bias", "nis", "z_attitude", "z_gyro_bias",
                           "gyro_bias_error_dph")}
    for seed in range(first_seed, first_seed + runs):
        res = run_scenario(base.with_seed(seed))
        nav = res.variants[variant].solution
        j = judge(nav, res.records["trajectory"], res.records["truth"])
        ea, eb = j.att_err, j.gyro_bias_est - j.gyro_bias_true
        for key, e, P in (("attitude", ea, nav.P_att), ("gyro_bias", eb, nav.P_gyro_bias)):
            out[f"nees_{key}"].append(np.einsum("ki,kij,kj->k", e, np.linalg.inv(P), e))
            out[f"z_{key}"].append(e / np.sqrt(np.diagonal(P, axis1=1, axis2=2)))
        out["nis"].append(nav.nis / nav.nis_dof * 3)
        out["gyro_bias_error_dph"].append(eb / DPH_TO_RPS)
    return {k: np.array(v) for k, v in out.items()}


def aggregate(summaries):
    """Mean in the contract layout, plus ``campaign`` → ``std``/``min``/``max`` and the seeds."""
    leaves = [dict(_leaves(s)) for s in summaries]
    # the numbers every run has (a run whose field run was refused has no recalibration block)
    keys = [p for p in leaves[0] if p != ("seed",) and all(p in lv for lv in leaves[1:])]
    vals = {p: np.array([lv[p] for lv in leaves]) for p in keys}
    out = {k: v for k, v in summaries[0].items() if not isinstance(v, dict | float | int) or isinstance(v, bool)}
    spread = {"runs": len(summaries), "seeds": [s["seed"] for s in summaries], "std": {}, "min": {}, "max": {}}
    for p, a in vals.items():
        _set(out, p, float(a.mean()))
        _set(spread["std"], p, float(a.std(ddof=1)) if a.size > 1 else 0.0)
        _set(spread["min"], p, float(a.min()))
        _set(spread["max"], p, float(a.max()))
    out["campaign"] = spread
    return out


def write_outputs(res: ScenarioResult, outdir, extra=None):
    """summary.json, 1 Hz series CSVs and the PNG figures of one run, written together.

    ``extra(d)`` may write more files into the staged directory (``--records``).
    """
    from insthermal import plots
    from insthermal.fileio import write_json
    from insthermal.outdir import staged_output_dir

    summ = res.summary()
    with staged_output_dir(outdir) as out:
        write_json(out / "summary.json", summ)
        for name, v in res.variants.items():
            fn = out / f"series_{name.replace('+', '_')}.csv"
            cols = {"t_s": v.t_s}
            for i, a in enumerate(("roll", "pitch", "yaw")):
                cols[f"{a}_err_deg"] = v.att_err_deg[:, i]
            for i, a in enumerate(("north", "east", "down")):
                cols[f"pos_err_{a}_m"] = v.pos_err_m[:, i]
            for i, a in enumerate("xyz"):
                cols[f"bias_true_{a}_dph"] = v.gyro_bias_true_dph[:, i]
                cols[f"thermal_bias_true_{a}_dph"] = v.gyro_thermal_true_dph[:, i]
                cols[f"bias_removed_{a}_dph"] = v.gyro_bias_est_dph[:, i]
            if v.solution is not None and v.solution.info.get("filter"):
                sol = v.solution
                srpy = np.degrees(sol.sigma_rpy())
                for i, a in enumerate(("roll", "pitch", "yaw")):
                    cols[f"sigma_{a}_deg"] = srpy[:, i]
                for i, a in enumerate(("north", "east", "down")):
                    cols[f"sigma_pos_{a}_m"] = sol.sigma[:, i]
                for i, a in enumerate("xyz"):
                    cols[f"sigma_bias_{a}_dph"] = sol.sigma[:, 9 + i] / DPH_TO_RPS
                cols["nis"] = sol.nis
            _write_csv(fn, cols)
        th = res.thermal
        _write_csv(out / "thermal.csv", {k: th[k] for k in ("t_s", "ambient_c", "housing_c", "coil_c", "sensor_c")})
        scn = res.scenario
        what = (f"{scn.name}, seed {scn['run']['seed']}, {scn['imu']['grade']} grade, aiding {scn['aiding']['kind']}"
                + (" + NHC" if scn["aiding"].get("nhc") else ""))
        filt = {k: v.solution for k, v in res.variants.items() if v.solution is not None and v.solution.info["filter"]}
        plots.attitude_errors({k: (v.t_s, v.att_err_deg) for k, v in res.variants.items()},
                              out / "attitude_errors.png",
                              title=f"attitude errors (bands ±3σ)\n{what}",
                              sigma={k: np.degrees(s.sigma_rpy()) for k, s in filt.items()})
        any_v = next(iter(res.variants.values()))
        est = {k: v.gyro_bias_est_dph for k, v in res.variants.items() if k != "none"}
        plots.bias_tracking(any_v.t_s, any_v.gyro_bias_true_dph, est, out / "gyro_bias.png",
                            sigma={k: s.sigma[:, 9:12] / DPH_TO_RPS for k, s in filt.items()},
                            title=f"gyro bias: true total bias and f(T) + b̂ removed (bands ±3σ)\n{what}")
        plots.position_errors({k: (v.t_s, v.pos_err_m) for k, v in res.variants.items()}, out / "position_errors.png",
                              title=f"position errors (bands ±3σ)\n{what}",
                              sigma={k: s.sigma[:, 0:3] for k, s in filt.items()})
        if scn["trajectory"]["kind"] == "manoeuvre":
            tr = res.records["trajectory"]
            idx = res.records["truth"].idx
            from insthermal import earth

            rn, re = earth.radii(float(tr.lat[0]))
            north = (tr.lat[idx] - tr.lat[0]) * rn
            east = (tr.lon[idx] - tr.lon[0]) * re * np.cos(tr.lat[0])
            fixes = None
            pos = next((a for a in res.records["aiding"] if a.kind == "position"), None)
            if pos is not None:
                fixes = ((pos.llh[:, 0] - tr.lat[0]) * rn, (pos.llh[:, 1] - tr.lon[0]) * re * np.cos(tr.lat[0]))
            plots.trajectory_ne(north, east, out / "trajectory.png", title=f"trajectory (north–east)\n{what}",
                                fixes=fixes)
        plots.temperature_profile(th["t_s"], {"ambient": th["ambient_c"], "housing": th["housing_c"],
                                              "coil": th["coil_c"], "sensor reading": th["sensor_c"]},
                                  out / "temperature.png")
        if extra is not None:
            extra(out)
    return summ


def _write_run(d, rec, aiding):
    """One run's IMU log and aiding as lab files in directory ``d``; returns {navigate option: file name}."""
    from insthermal.fileio import write_columns_csv

    w, f = rec.omega_ib_b, rec.f_ib_b
    cols = {"time_s": rec.t_s}
    for i, a in enumerate("xyz"):
        cols[f"gyro_{a}"] = w[:, i] / DPH_TO_RPS
    for i, a in enumerate("xyz"):
        cols[f"accel_{a}"] = f[:, i]
    cols["temperature_c"] = rec.temp_c
    write_columns_csv(d / "imu.csv", cols, units={"gyro": "deg/h", "accel": "m/s2"})
    files = {}
    for a in aiding:
        if a.kind == "position":
            files["position"] = "position.csv"
            write_columns_csv(d / "position.csv", {"time_s": a.t_s, "latitude_deg": np.degrees(a.llh[:, 0]),
                                                   "longitude_deg": np.degrees(a.llh[:, 1]), "height_m": a.llh[:, 2],
                                                   "sigma_m": a.sigma_m[:, 0]})
        elif a.kind == "nhc":
            # the odometer as navigate reads it, and the constraints as --nhc with the values the simulation drew
            # (v_right_mps, v_down_mps: its constraint noise), so that the runs from the files are the scenario's
            files["odometer"] = "odometer.csv"
            cols = {"time_s": a.t_s, "speed_mps": a.v_b[:, 0], "sigma_mps": a.sigma_mps[:, 0]}
            if np.isfinite(a.v_b[:, 1:]).all():
                cols.update(v_right_mps=a.v_b[:, 1], v_down_mps=a.v_b[:, 2])
                files["nhc"] = ""
                files["nhc-sigma"] = f"{float(a.sigma_mps[0, 1])!r}"
            write_columns_csv(d / "odometer.csv", cols)
        else:
            v = a.v_n
            fn = "zupt_velocity.csv" if a.kind == "zupt" else "velocity.csv"
            files["velocity"] = fn
            write_columns_csv(d / fn, {"time_s": a.t_s, "v_north_mps": v[:, 0], "v_east_mps": v[:, 1],
                                       "v_down_mps": v[:, 2], "sigma_mps": a.sigma_mps[:, 0]})
    return files


def write_records(res: ScenarioResult, outdir):
    """The test run as the files a lab would have, in ``outdir/records``.

    ``imu.csv`` (rates in deg/h and m/s², the held temperature reading), the aiding
    (``position.csv``, ``velocity.csv``; a ZUPT with the drawn residual motion of the parked vehicle
    is written as ``zupt_velocity.csv``, a zero-velocity fix in the velocity format; an odometer as
    ``odometer.csv`` with the constraints' drawn values, navigated with ``--nhc``),
    ``truth.csv`` (true trajectory and gyro bias at the epochs), the calibration record
    (``calibration.csv``), the fitted model(s) and ``commands.txt`` with the ``insthermal
    navigate`` line that reproduces each variant. With ``calibration.field_runs``: each field run's IMU log
    and aiding in ``field_N/``, the bench fit as ``model_rbf_bench.json`` (``model_rbf.json`` is the
    recalibrated model the variants use), and in ``commands.txt`` the ``navigate … --recalibrate`` chain that
    recalibrates the bench model run by run (``model_rbf_field_N.json``; the last one is ``model_rbf.json``).
    """
    from insthermal.records import write_columns_csv, write_record_csv

    K = DPH_TO_RPS

    r = res.records
    d = Path(outdir) / "records"
    d.mkdir()
    traj, truth = r["trajectory"], r["truth"]
    files = _write_run(d, r["imu"], r["aiding"])
    idx = truth.idx
    rpy = np.degrees(traj.rpy(idx))
    tcols = {"time_s": idx * traj.dt, "latitude_deg": np.degrees(traj.lat[idx]),
             "longitude_deg": np.degrees(traj.lon[idx]), "height_m": traj.h[idx],
             "v_north_mps": traj.v_n[idx, 0], "v_east_mps": traj.v_n[idx, 1], "v_down_mps": traj.v_n[idx, 2],
             "roll_deg": rpy[:, 0], "pitch_deg": rpy[:, 1], "yaw_deg": rpy[:, 2]}
    for i, a in enumerate("xyz"):
        tcols[f"gyro_bias_{a}_dph"] = truth.gyro_bias[:, i] / K
    for i, a in enumerate("xyz"):
        tcols[f"gyro_bias_thermal_{a}_dph"] = truth.gyro_thermal[:, i] / K
    write_columns_csv(d / "truth.csv", tcols)
    if r.get("calibration") is not None:
        write_record_csv(d / "calibration.csv", r["calibration"].record, fmt="%.17g", units=True)
    for key, m in r.get("models", {}).items():
        m.save(d / f"model_{key.replace('-', '_')}.json")
    scn = res.scenario
    aid = scn["aiding"]
    # the unit's datasheet, what a user has of it (the simulator's thermal law stays inside the simulator)
    from sim.scenario import imu_spec, scenario_datasheet

    (d / "imu.toml").write_text(scenario_datasheet(scn, imu_spec(scn)).to_toml())
    spec_tuned = scn["ekf"]["tuning"] == "specification"
    # 15 significant digits: what a user would type (116, not 116.00000000000001: radians back to degrees), a
    # nanometre and 1e-14° from the scenario's own start
    g15 = lambda v: ",".join(f"{float(x) + 0.0:.15g}" for x in v)
    llh = g15((np.degrees(traj.lat[0]), np.degrees(traj.lon[0]), traj.h[0]))
    r0 = g15(np.degrees(traj.rpy(np.array([0]))[0]))
    v0 = g15(traj.v_n[0])
    start = (f"--align-s {r['align_s']!r}" if scn["ekf"]["initial_attitude"] == "aligned" else
             f"--init-rpy={r0}")
    opts = f"--init-llh={llh} {start} --init-vel={v0} --output-interval-s {1.0 / aid['rate_hz']!r}"
    lines = [f"# {scn.name}, seed {scn['run']['seed']}: reproduce each variant from these files", ""]
    if r.get("calibration") is not None and r.get("models"):
        lines += ["# the bench fit (calibration.csv holds rad/s: the simulator's own unit)"]
        lines += [_fit_line(scn, key) for key in r["models"]] + [""]
    if r.get("field_runs"):
        res.rbf["bench_model"].save(d / "model_rbf_bench.json")
        lines += ["# field recalibration: each field run (same trajectory, test ambient, its own seed) updates the",
                  "# model in turn, from the bench fit; model_rbf.json, which the variants below use, is the last one"]
        prior = "model_rbf_bench.json"
        for j, fr in enumerate(r["field_runs"], start=1):
            sub = d / f"field_{j}"
            sub.mkdir()
            ff = _write_run(sub, fr["imu"], fr["aiding"])
            out = f"model_rbf_field_{j}.json"
            fj = {k: f"field_{j}/{fn}" for k, fn in ff.items()}
            imu_j = f"field_{j}/imu.csv"
            cmd = ((_navigate_line(imu_j, opts, prior, fj, aid["vertical"]) + " " + _spec_flags(scn))
                   if spec_tuned else _navigate_line(imu_j, opts, prior, fj, aid["vertical"], fr["info"]))
            cmd += f" --recalibrate {out} -o nav_field_{j}"
            if fr["refused"]:
                lines += [f"# {fr['name']} was refused ({fr['refused']}); the next run starts from {prior}",
                          f"# {cmd}"]
            else:
                lines.append(cmd)
                prior = out
        lines.append("")
    for v in scn["compensation"]["variants"]:
        model = f"model_{'rbf_rate' if 'rate' in v else 'rbf'}.json" if v.startswith("rbf") else None
        if v.endswith("ekf") and spec_tuned:
            cmd = _navigate_line("imu.csv", opts, model, files, aid["vertical"]) + " " + _spec_flags(scn)
        elif v.endswith("ekf"):
            cmd = _navigate_line("imu.csv", opts, model, files, aid["vertical"], res.variants[v].solution.info)
        else:
            cmd = _navigate_line("imu.csv", opts, model)
        lines.append(f"{cmd} -o nav_{v.replace('+', '_')}")
        lines.append(f"insthermal compare nav_{v.replace('+', '_')}/solution.csv truth.csv")
    (d / "commands.txt").write_text("\n".join(lines) + "\n")


def _fit_line(scn, key):
    """The ``insthermal fit`` line that makes the scenario's model ``key`` from ``calibration.csv``."""
    cal, comp, tr = scn["calibration"], scn["compensation"], scn["trajectory"]
    out = f"model_{key.replace('-', '_')}.json"
    if scn["calibration"]["field_runs"] and key == "rbf":
        out = "model_rbf_bench.json"
    cmd = f"insthermal fit calibration.csv -o {out} --gyro-unit rad/s --method {comp['method']}"
    cmd += f" --centers {comp['centers']}" if comp["method"] == "uniform" else f" --rho {comp['rho']!r}"
    if comp["affine"]:
        cmd += " --affine"
    if comp["temp_lag_s"] != 0:
        cmd += f" --temp-lag-s {comp['temp_lag_s']}"
    if key == "rbf-rate":
        cmd += " --inputs temperature+rate"
    if cal["reference"] == "earth-rate":
        cmd += (f" --earth-rate {scn['site']['latitude_deg']!r},{tr['roll_deg']!r},{tr['pitch_deg']!r},"
                f"{tr['heading_deg']!r}")
    return cmd


def _spec_flags(scn):
    """The filter options of a variant tuned from the specification: the datasheet and the model tune it; only
    what a user knows of the start (its σ) and which states to carry are said."""
    e = scn["ekf"]
    out = ["--imu imu.toml"] + ([] if e["initial_attitude"] == "aligned" else [
        f"--init-tilt-sigma {float(e['initial_tilt_sigma_deg'])!r}",
        f"--init-heading-sigma {float(e['initial_heading_sigma_deg'])!r}"]) + [
        "--init-pos-sigma 0.01", "--init-vel-sigma 0.001"]
    if e["scale_factor_states"]:
        out.append("--scale-factor-states")
    if e["misalignment_states"]:
        out.append("--misalignment-states")
    return " ".join(out)


def _navigate_line(imu, opts, model=None, files=None, vertical=None, info=None):
    """``insthermal navigate`` with the initial state ``opts``, the model, and — for a filtered run — the aiding
    ``files`` ({option: path}), the vertical channel and the filter tuning of ``info``; free inertial otherwise."""
    cmd = f"insthermal navigate {imu} {opts}" + (f" -m {model}" if model else "")
    if files is None:
        return cmd + " --vertical hold"
    aid = "".join(f" --{k} {fn}" if fn else f" --{k}" for k, fn in files.items())  # "": a flag (--nhc)
    if info is None:
        return cmd + aid + f" --vertical {vertical}"
    return cmd + aid + f" --vertical {vertical} " + " ".join(_ekf_flags(info))


def _ekf_flags(info):
    """The filter tuning of a solution (its ``info``: EKFConfig and NavConfig) as navigate flags (edge units)."""
    c = info["ekf_config"]
    r = lambda x: repr(float(x))
    return [f"--gyro-arw {c.gyro_arw / ARW_DPSH_TO_RPSS!r}", f"--accel-vrw {c.accel_vrw / VRW_MPSSH_TO_MPSS!r}",
            f"--gyro-bias-sigma {c.gyro_bias_sigma[0] / DPH_TO_RPS!r}", f"--gyro-bias-tau-s {c.gyro_bias_tau_s[0]!r}",
            f"--accel-bias-sigma {c.accel_bias_sigma[0] / UG_TO_MPS2!r}",
            f"--init-tilt-sigma {r(np.degrees(c.att_sigma_rad[0]))}",
            f"--init-heading-sigma {r(np.degrees(c.att_sigma_rad[2]))}",
            f"--init-pos-sigma {c.pos_sigma_m!r}", f"--init-vel-sigma {c.vel_sigma_mps!r}"] + (
        [f"--gyro-bias-instability {c.gyro_bias_instability[0] / DPH_TO_RPS!r}",
         f"--gyro-bias-instability-tau-s {float(c.gyro_bias_instability_tau_s[0])!r}"]
        if c.gyro_bias_instability is not None else []) + (
        ["--scale-factor-states", f"--gyro-sf-sigma {c.gyro_sf_sigma * 1e6!r}"] if c.scale_factor_states else []) + (
        ["--misalignment-states", f"--gyro-misalignment-sigma {c.gyro_misalignment_sigma * 1e6!r}"]
        if c.misalignment_states else []) + _nav_flags(info, c)


def _nav_flags(info, c):
    """The covering-noise options of a solution's NavConfig as navigate flags (edge units)."""
    n = info["nav_config"]
    out = []
    if c.accel_bias_rw is not None:
        # 2σ²/τ with τ = 600 s written back as σ
        out += [f"--accel-bias-instability {math.sqrt(c.accel_bias_rw[0] * 600.0 / 2) / UG_TO_MPS2!r}",
                "--accel-bias-tau-s 600.0"]
    for flag, v, k in (("--gyro-temp-coeff", n.gyro_bias_temp_coeff, DPH_TO_RPS),
                       ("--gyro-temp-coeff-extrapolated", n.gyro_bias_temp_coeff_extrapolated, DPH_TO_RPS),
                       ("--accel-temp-coeff", n.accel_bias_temp_coeff, UG_TO_MPS2),
                       ("--gyro-rate-coeff", n.gyro_bias_rate_coeff, DPH_TO_RPS * 60.0)):
        if v is not None:
            out.append(f"{flag} " + ",".join(repr(float(x) / k) for x in v))
    out.append(f"--temp-coeff-tau-s {float(n.temp_coeff_tau_s)!r}")
    if n.gyro_sf_misalignment:
        out.append(f"--gyro-sf-misalignment {n.gyro_sf_misalignment * 1e6!r}")
        tau = n.rotation_tau_s
        out.append(f"--rotation-tau-s {tau if isinstance(tau, str) else repr(float(tau))}")
    return out


def write_campaign(summaries, outdir):
    """summary.json (mean + spread) and the spread figure of a campaign, written together."""
    from insthermal import plots
    from insthermal.fileio import write_json
    from insthermal.outdir import staged_output_dir

    agg = aggregate(summaries)
    with staged_output_dir(outdir) as out:
        write_json(out / "summary.json", agg)
        write_json(out / "runs.json", summaries)
        variants = summaries[0]["variants"]
        plots.campaign_spread({v: [60 * s[v]["attitude_error_deg"]["yaw"]["rms"] for s in summaries]
                               for v in variants}, out / "spread_yaw_rms.png")
        plots.campaign_metrics(summaries, out / "campaign_metrics.png",
                               title=f"{summaries[0]['scenario']}: attitude RMS over {len(summaries)} seeds")
    return agg


def _write_csv(path, cols):
    names = list(cols)
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(names)
        for row in zip(*(np.asarray(cols[n]) for n in names), strict=True):
            w.writerow([f"{x:.9g}" for x in row])
