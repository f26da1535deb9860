"""Scenarios: a TOML file → calibration run, RBF fit, test run, variants, results.

Contract keys (more are accepted, never renamed)::

    [run]          duration_s, imu_rate_hz, seed
    [site]         latitude_deg, longitude_deg, height_m
    [trajectory]   kind = "static" | "manoeuvre", heading_deg
    [imu]          grade = "navigation" | "tactical" | "paper"; noise; thermal; gyro_bias_dph; accel_bias_ug
    [thermal]      profile = "warmup" | "chamber" | "constant"; ambient_c
    [calibration]  duration_s, profile, ambient_c
    [aiding]       kind = "none" | "zupt" | "position" | "gnss"; rate_hz (+ sigma, velocity_sigma_mps, vertical)
    [compensation] variants = ["none", "rbf", "ekf", "rbf+ekf"] (+ "rbf-rate+ekf")

Variants all run on the *same* sensor record (same seed): ``none`` — raw gyro, no
filter (free inertial); ``rbf`` — RBF-compensated gyro, no filter; ``ekf`` — the
filter estimates the whole bias with the configured aiding; ``rbf+ekf`` — the RBF
prediction is a deterministic input and the filter takes the residual;
``rbf-rate+ekf`` — the same with the temperature-rate input.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numpy as np

from insthermal.metrics import drift_reduction, named_error_stats
from insthermal.model import ExtrapolationWarning, ThermalBiasModel
from insthermal.navigate import NavigationWarning, navigate
from insthermal.residual import choose_temp_lag
from insthermal.units import DPH_TO_RPS
from sim import trajectory as tj
from sim.closedloop import initial_rpy, judge, make_aiding, make_imu_record
from sim.config import (  # noqa: F401  (re-exported: the names lived here before the split)
    IMU_KEYS,
    SCENARIO_DIR,
    SCHEMA,
    THERMAL_KEYS,
    VARIANTS,
    Scenario,
    ScenarioError,
    imu_spec,
    load_scenario,
    parse_scenario,
    resolve_scenario,
    thermal_params,
    with_overrides,
)
from sim.imu import ImuErrorModel
from sim.lab import static_earth_rate_b, synthetic_record
from sim.thermal import ThermalProfile, sensor_reading, simulate_thermal
from sim.variants import (  # noqa: F401  (re-exported)
    _ekf_config,
    consistency,
    residual_fraction,
    scenario_datasheet,
    specification_config,
    variant_config,
)

__all__ = ["run_scenario", "ScenarioResult", "VariantResult", "calibrate"]


@dataclass(frozen=True)
class VariantResult:
    """Series (1 per aiding epoch) and summary of one variant."""

    name: str
    t_s: np.ndarray
    att_err_deg: np.ndarray
    pos_err_m: np.ndarray
    gyro_bias_true_dph: np.ndarray
    gyro_thermal_true_dph: np.ndarray
    gyro_bias_est_dph: np.ndarray
    summary: dict
    sigma: np.ndarray = None
    solution: object = None


@dataclass(frozen=True)
class ScenarioResult:
    """Everything a scenario produced.

    Attributes
    ----------
    scenario : Scenario
    variants : dict of str → VariantResult
    rbf : dict
        ``train_nmse`` (3,), ``drift_reduction`` (3,) and the fitted models.
    thermal : dict of arrays
        1 Hz coil, housing, sensor and ambient temperatures of the test run.
    """

    scenario: Scenario
    variants: dict
    rbf: dict
    thermal: dict = field(default_factory=dict)
    records: dict = field(default_factory=dict)

    def summary(self):
        """The ``summary.json`` content."""
        out = {"scenario": self.scenario.name, "seed": self.scenario["run"]["seed"],
               "variants": list(self.variants)}
        for k, v in self.variants.items():
            out[k] = dict(v.summary)
        if self.rbf:
            # the 'rbf' key holds the rbf variant's errors (if run) and the model's figures
            out.setdefault("rbf", {}).update(train_nmse=_xyz(self.rbf["train_nmse"]),
                                             drift_reduction=_xyz(self.rbf["drift_reduction"]),
                                             # the lag of the model's input temperature, s (fit --temp-lag-s)
                                             temp_lag_s=float(getattr(self.rbf["model"], "temp_lag_s", 0.0)))
            if "bench_drift_reduction" in self.rbf:
                out["rbf"]["bench_drift_reduction"] = _xyz(self.rbf["bench_drift_reduction"])
                out["rbf"]["recalibration"] = getattr(self.rbf["model"], "report", {}).get("recalibration")
                out["rbf"]["field_runs_refused"] = list(self.rbf.get("field_runs_refused", []))
            if "rate_train_nmse" in self.rbf:
                out["rbf"]["rate_input"] = {"train_nmse": _xyz(self.rbf["rate_train_nmse"]),
                                            "drift_reduction": _xyz(self.rbf["rate_drift_reduction"])}
        return out


def _xyz(v):
    return {a: float(x) for a, x in zip("xyz", v, strict=True)}


def _trajectory(scn, duration_s):
    run, site, tr = scn["run"], scn["site"], scn["trajectory"]
    if tr["kind"] == "static":
        return tj.static(duration_s, run["imu_rate_hz"], site["latitude_deg"], site["longitude_deg"],
                         site["height_m"], (tr["roll_deg"], tr["pitch_deg"], tr["heading_deg"]))
    segs = tj.LAND_VEHICLE if tr["segments"] == "land_vehicle" else tj.TURNTABLE
    return tj.manoeuvre(segs, duration_s, run["imu_rate_hz"], site["latitude_deg"], site["longitude_deg"],
                        site["height_m"], tr["heading_deg"])


def _profile(sec):
    return ThermalProfile(sec["profile"], sec["ambient_c"], low_c=sec.get("low_c", -20.0),
                          high_c=sec.get("high_c", 60.0), ramp_cpm=sec.get("ramp_cpm", 1.0),
                          soak_s=sec.get("soak_s", 1800.0))


def calibrate(scn):
    """Fit the RBF model(s) on the calibration run; returns (models dict, calibration LabRecord)."""
    run, site, cal, comp, imu = scn["run"], scn["site"], scn["calibration"], scn["compensation"], scn["imu"]
    rpy = (scn["trajectory"]["roll_deg"], scn["trajectory"]["pitch_deg"], scn["trajectory"]["heading_deg"])
    # the same unit on the bench: same thermal law, its own turn-on bias and noise (another seed)
    lab = synthetic_record(cal["profile"], cal["ambient_c"], cal["duration_s"], run["imu_rate_hz"],
                           grade=imu_spec(scn), seed=run["seed"] + 7919, lat_deg=site["latitude_deg"],
                           rpy_deg=rpy, noise=imu["noise"], thermal=imu["thermal"], thermal_params=thermal_params(scn),
                           imu_kw={"gyro_sf_ppm": tuple(imu["gyro_sf_fixed_ppm"])})
    ref = static_earth_rate_b(site["latitude_deg"], rpy) if cal["reference"] == "earth-rate" else None
    models = {}
    lag = comp["temp_lag_s"]
    kw = dict(method=comp["method"], n_centers=comp["centers"], affine=comp["affine"], rho=comp["rho"],
              temp_lag_s=0.0 if lag == "auto" else float(lag))

    def fit(recs, ref=None, **extra):  # as `insthermal fit`, with --temp-lag-s auto where asked
        m = ThermalBiasModel(**kw, **extra)
        return choose_temp_lag(m, recs, reference_rate=ref) if lag == "auto" else m.fit(recs, reference_rate=ref)

    if cal["records"]:
        # the user's real calibration runs; their earth rate is unknown here, so the drift is fitted relative
        # to each run's level
        from insthermal.records import read_record_csv

        recs = [read_record_csv(p, gyro_unit=cal["records_gyro_unit"], carry=False) for p in cal["records"]]
        if any(v.startswith("rbf") and "rate" not in v for v in comp["variants"]):
            models["rbf"] = fit(recs)
        if "rbf-rate+ekf" in comp["variants"]:
            models["rbf-rate"] = fit(recs, inputs="temperature+rate")
        return models, None
    if any(v.startswith("rbf") and "rate" not in v for v in comp["variants"]):
        models["rbf"] = fit(lab.record, ref)
    if "rbf-rate+ekf" in comp["variants"]:
        models["rbf-rate"] = fit(lab.record, ref, inputs="temperature+rate")
    return models, lab


def _world(scn, spec, tparams, seed):
    """One simulated run as the records a lab would write: trajectory, thermal truth and reading, the IMU record
    (shared by every variant), its truth, the aiding and the initial state."""
    run, imu_s, th, aid = scn["run"], scn["imu"], scn["thermal"], scn["aiding"]
    duration = run["duration_s"]
    traj = _trajectory(scn, duration)
    if imu_s["thermal_record"]:
        # replay: the unit's thermal bias and temperature are the ones measured in the user's record
        from insthermal.records import read_record_csv
        from sim.thermal import ThermalParams, replay_solution

        rec_T = read_record_csv(imu_s["thermal_record"], gyro_unit=imu_s["thermal_record_gyro_unit"], carry=False)
        sol = replay_solution(rec_T)
        if sol.t_s[-1] < duration:
            raise ScenarioError(f"{scn.name}: imu.thermal_record spans {sol.t_s[-1]:.0f} s, shorter than "
                                f"run.duration_s = {duration:g} s")
        reading = sensor_reading(sol, ThermalParams(sensor_noise_c=0.0, sensor_resolution_c=0.0))
    else:
        sol = simulate_thermal(_profile(th), duration, tparams)
        rng_T = np.random.default_rng(np.random.SeedSequence([seed, 23]))
        reading = sensor_reading(sol, tparams, rng=rng_T if imu_s["noise"] else None)
    # the records a lab would write: one IMU log shared by every variant, and the aiding
    imu = ImuErrorModel(spec, seed=seed, noise=imu_s["noise"], thermal=imu_s["thermal"],
                        gyro_bias_dph=tuple(imu_s["gyro_bias_dph"]), accel_bias_ug=tuple(imu_s["accel_bias_ug"]),
                        gyro_sf_ppm=tuple(imu_s["gyro_sf_fixed_ppm"]))
    m = int(round(run["imu_rate_hz"] / aid["rate_hz"]))
    record, truth = make_imu_record(traj, imu, sol, reading, m, name=f"{scn.name} IMU")
    aids = make_aiding(traj, truth, aid["kind"], aid["sigma"], seed + 101, aid["velocity_sigma_mps"],
                       nhc=aid["nhc"], nhc_sigma=aid["nhc_sigma_mps"], odometer_sigma=aid["odometer_sigma_mps"])
    init = dict(init_llh=(float(traj.lat[0]), float(traj.lon[0]), float(traj.h[0])), init_v_n=tuple(traj.v_n[0]),
                init_rpy=tuple(initial_rpy(traj)), output_interval_s=m * traj.dt)
    if scn["ekf"]["initial_attitude"] == "aligned":
        init["init_rpy"], init["align_s"] = None, _first_still_s(scn, spec, record)
    return traj, sol, reading, record, truth, aids, init


def _first_still_s(scn, spec, record):
    """How long the record stands still from its start (whole seconds, at most navigate's default 300 s: a
    chamber run is still for hours, and an alignment over a thermal ramp averages biases that move), found as a
    user's tool finds it: the alignment window of ``ekf.initial_attitude = "aligned"``."""
    from insthermal.alignment import find_still_spans, static_thresholds

    spans = find_still_spans(record, None, *static_thresholds(spec.gyro_arw_dpsh, spec.accel_vrw_mpsph))
    if spans.shape[0] == 0 or spans[0, 0] > record.t0_s + 1e-9:
        raise ScenarioError(f"{scn.name}: ekf.initial_attitude = 'aligned' needs a trajectory that starts still")
    return float(min(math.floor(spans[0, 1] - record.t0_s), 300.0))


def _field_recalibration(scn, spec, tparams, bench):
    """``calibration.field_runs`` simulated field runs (same trajectory and aiding, test ambient, other seeds):
    each one's smoothed rbf+ekf bias estimates recalibrate the model in turn. A run whose filter fails its
    consistency check is refused, as ``navigate --recalibrate`` refuses it, with a warning; the others go on.

    Returns
    -------
    model : the recalibrated model (the bench model if every run was refused)
    runs : list of dict
        Per field run, what its lab records are written from: ``name``, ``imu`` (NavRecord), ``aiding``, the
        filter's ``info`` (its EKFConfig and NavConfig) and ``refused`` (the reason, or None).
    """
    from insthermal.recalibrate import RecalibrationError, field_samples, recalibrate

    model, runs = bench, []
    for j in range(scn["calibration"]["field_runs"]):
        seed = scn["run"]["seed"] + 1000 + j
        traj, sol, reading, record, truth, aids, init = _world(scn, spec, tparams, seed)
        # the bench model at another ambient leaves more of the drift (a third at +5 °C): say so
        cfg = variant_config(scn, spec, "rbf+ekf", model, init, residual_fraction=residual_fraction(scn),
                             record=record, smooth=True)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ExtrapolationWarning)
            warnings.simplefilter("ignore", NavigationWarning)
            nav = navigate(record, aids, model, cfg)
        run = {"name": f"field run {j + 1} (seed {seed})", "imu": record, "aiding": aids, "refused": None,
               "info": {k: nav.info[k] for k in ("ekf_config", "nav_config")}}
        runs.append(run)
        try:
            model = recalibrate(model, field_samples(nav, name=run["name"]))
        except RecalibrationError as e:
            # (the NIS monitor's windows false-alarm on about 1 % of consistent runs: seed 1013 of the land
            # scenario at 25 °C is one — it used to end the whole scenario)
            run["refused"] = str(e)
            warnings.warn(f"{scn.name}: {e}; the model is not updated by it", NavigationWarning, stacklevel=3)
    return model, runs


def run_scenario(scn: Scenario, progress=None):
    """Run every variant of a scenario.

    Parameters
    ----------
    scn : Scenario
    progress : callable, optional
        Called with a short label after each stage (the CLI's progress bar).

    Returns
    -------
    ScenarioResult
    """
    tick = progress or (lambda label: None)
    run = scn["run"]
    spec = imu_spec(scn)
    tparams = thermal_params(scn)
    variants = scn["compensation"]["variants"]
    models, cal_lab = calibrate(scn) if any(v.startswith("rbf") for v in variants) else ({}, None)
    tick("calibration")
    traj, sol, reading, record, truth, aids, init = _world(scn, spec, tparams, run["seed"])
    bench, field_runs = None, []
    if models.get("rbf") is not None and scn["calibration"]["field_runs"]:
        bench = models["rbf"]
        models["rbf"], field_runs = _field_recalibration(scn, spec, tparams, bench)
        tick("field recalibration")
    results = {}
    for v in variants:
        model = models.get("rbf-rate" if v == "rbf-rate+ekf" else "rbf") if v.startswith("rbf") else None
        use_ekf = v.endswith("ekf")
        ncfg = variant_config(scn, spec, v, model, init, residual_fraction=residual_fraction(scn), record=record)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("ignore", ExtrapolationWarning)
            warnings.simplefilter("always", NavigationWarning)
            nav = navigate(record, aids if use_ekf else [], model, ncfg)
        for w in caught:
            if issubclass(w.category, NavigationWarning):
                warnings.warn(f"variant {v}: {w.message}", NavigationWarning, stacklevel=2)
        res = judge(nav, traj, truth)
        idx = truth.idx
        # Euler-angle errors (what a user reads off the INS), wrapped: roll and yaw both live on ±180°
        # (an upside-down unit reads roll −179.99° for a true 180°)
        e = nav.rpy - traj.rpy(idx)
        e = (e + np.pi) % (2 * np.pi) - np.pi
        att_deg = np.degrees(e)
        summ = {"attitude_error_deg": named_error_stats(att_deg, ("roll", "pitch", "yaw")),
                "position_error_m": named_error_stats(res.pos_err, ("north", "east", "down"))}
        if use_ekf:
            summ["gyro_bias_error_dph"] = named_error_stats(res.gyro_bias_err / DPH_TO_RPS, ("x", "y", "z"))
            summ["consistency"] = consistency(nav, res)
        results[v] = VariantResult(v, res.t_s, att_deg, res.pos_err, res.gyro_bias_true / DPH_TO_RPS,
                                   res.gyro_thermal_true / DPH_TO_RPS, res.gyro_bias_est / DPH_TO_RPS, summ,
                                   sigma=res.sigma, solution=nav)
        tick(v)
    rbf = {}
    if models:
        any_res = next(iter(results.values()))
        # drift reduction of the *thermal* drift (the RBF cannot and should not follow bias instability)
        b_true = any_res.gyro_thermal_true_dph
        t_T, T = reading
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ExtrapolationWarning)
            for key, m in models.items():
                f = m.predict(np.interp(any_res.t_s, t_T, T), any_res.t_s) / DPH_TO_RPS
                red = drift_reduction(any_res.t_s, b_true, b_true - f, 60.0)
                if key == "rbf":
                    rbf.update(train_nmse=getattr(m, "train_nmse_", np.full(3, np.nan)), drift_reduction=red,
                               model=m)
                    if bench is not None:
                        fb = bench.predict(np.interp(any_res.t_s, t_T, T), any_res.t_s) / DPH_TO_RPS
                        rbf.update(bench_drift_reduction=drift_reduction(any_res.t_s, b_true, b_true - fb, 60.0),
                                   bench_model=bench,
                                   field_runs_refused=[r["refused"] for r in field_runs if r["refused"]])
                else:
                    rbf.update(rate_train_nmse=m.train_nmse_, rate_drift_reduction=red, rate_model=m)
    thermal = {"t_s": sol.t_s, "coil_c": sol.coil_c, "housing_c": sol.housing_c,
               "sensor_c": np.interp(sol.t_s, *reading), "ambient_c": sol.extras["ambient_c"]}
    return ScenarioResult(scn, results, rbf, thermal,
                          records={"imu": record, "aiding": aids, "truth": truth, "trajectory": traj,
                                   "models": models, "calibration": cal_lab, "reading": reading,
                                   "field_runs": field_runs, "align_s": init.get("align_s")})
