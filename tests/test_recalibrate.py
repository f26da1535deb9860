"""Field recalibration from navigation runs (issue #14): the smoother, the update, do no harm, refusal."""

import json
import subprocess
import sys
import warnings

import numpy as np
import pytest
from scipy.stats import chi2

from insthermal.navigate import NavConfig, navigate
from insthermal.recalibrate import RecalibrationError, field_samples
from insthermal.selection import load_model
from sim import scenario as sc
from sim.closedloop import judge
from sim.scenario import SCENARIO_DIR, load_scenario, run_scenario, with_overrides

warnings.filterwarnings("ignore", category=UserWarning)


def _scn(name, *over, rate=20):
    return with_overrides(load_scenario(SCENARIO_DIR / name).shortened(imu_rate_hz=rate),
                          ["thermal.ambient_c=25.0", *over])


@pytest.fixture(scope="module")
def land():
    """Bench at 20 °C; one field run and the test run at 25 °C, land vehicle with GNSS position + velocity."""
    return run_scenario(_scn("land_vehicle_gnss.toml", "calibration.field_runs=1"))


def test_one_field_run_lifts_the_drift_reduction(land):
    s = land.summary()["rbf"]
    red, bench = np.array(list(s["drift_reduction"].values())), np.array(list(s["bench_drift_reduction"].values()))
    # x and y: at least 2× the bench model's reduction on the test run and 10× against none (the filter is told
    # that outside the bench model's calibrated range, 20–34.9 °C here, the residual moves with the whole
    # slope); z gains less (1.5×, 1.2× before the fit kept the bench curve where no field run went): the turns
    # observe the vertical bias only weakly at 1 Hz, and beyond the range its smoothed estimate lags the truth
    # by up to 0.16 °/h (2σ) at the hot end of the run, where the smoother has no future to use
    assert np.all(red[:2] >= 2 * bench[:2]) and np.all(red[:2] >= 10.0), (red, bench)
    assert red[2] >= 1.3 * bench[2], (red, bench)
    prov = land.rbf["model"].report["recalibration"]
    assert len(prov["field_runs"]) == 1 and {"x", "y"} <= set(prov["field_runs"][0]["axes_updated"])
    assert prov["field_runs"][0]["temperature_c"][1] > 35.0


def test_a_recalibrated_model_has_seen_its_field_runs_ambient(land, tmp_path):
    """What a recalibrated axis tells the filter: the bench's figures, a misfit no smaller than the field run's own
    σ, and the field run's ambient among those it has seen (a run there is no longer 5 °C from its calibration); a
    kept axis has seen the bench alone. The per-axis model's file keeps it."""
    from insthermal.tuning import filter_values

    m, bench = land.rbf["model"], land.rbf["bench_model"]
    r, rb = m.residual_, bench.residual_
    field = land.records["field_runs"][0]["imu"]
    start = float(np.median(field.temp_c[field.t_s - field.t_s[0] <= 60.0]))
    for i, ax in enumerate("xyz"):
        seen = r["axis_ambients_c"][i]
        if m.report["axes"][ax]["recalibrated"]:
            assert min(abs(np.array(seen) - start)) < 0.5
            assert min(seen) == pytest.approx(min(rb["ambients_c"]), abs=0.01)
            assert r["cv_rms_dph"][i] >= rb["cv_rms_dph"][i]
        else:
            assert seen == rb["ambients_c"]
    p = tmp_path / "m.json"
    m.save(p)
    assert load_model(p).residual_ == r
    # the test run, at the field run's ambient: no ambient shift on a recalibrated axis, 5 °C on a kept one
    rec = land.records["imu"]
    _, why = filter_values(sc.scenario_datasheet(land.scenario, sc.imu_spec(land.scenario)), m, rec.temp_c, rec.t_s)
    shifts = why["gyro_bias_sigma"].split("curve slope × ")[1].split(" °C")[0].split("/")
    for i, ax in enumerate("xyz"):
        d = float(shifts[i] if len(shifts) == 3 else shifts[0])
        assert (d < 0.5) == m.report["axes"][ax]["recalibrated"], (ax, d)


def test_with_5_hz_fixes_one_field_run_meets_both_targets_on_every_axis():
    """The same field run with GNSS at 5 Hz (five times the velocity fixes): ≥ 2× the bench's drift reduction
    and ≥ 10× against none on every axis, z included (30 / 35 / 15× against the bench's 3.1 / 2.8 / 2.7×;
    10 of 11 seeds meet the first, 7 of 11 the second: ``benchmarks/recal_seeds.py --aid-rate 5``)."""
    s = run_scenario(_scn("land_vehicle_gnss.toml", "calibration.field_runs=1", "aiding.rate_hz=5.0")).summary()["rbf"]
    red, bench = np.array(list(s["drift_reduction"].values())), np.array(list(s["bench_drift_reduction"].values()))
    assert np.all(red >= 2 * bench) and np.all(red >= 10.0), (red, bench)


def test_rbf_ekf_attitude_improves_with_the_recalibrated_model(land):
    """rbf+ekf on every axis; and free-inertial rbf in yaw, which integrates the z residual's *level*: the
    recalibrated level is the field run's (with the bench level kept, the test run's z residual averaged
    −0.034 °/h and the yaw went 1.89′ → 2.62′; now 0.66′)."""
    base = run_scenario(_scn("land_vehicle_gnss.toml")).summary()
    new = land.summary()
    for a in ("roll", "pitch", "yaw"):
        assert new["rbf+ekf"]["attitude_error_deg"][a]["rms"] <= 1.02 * base["rbf+ekf"]["attitude_error_deg"][a]["rms"]
    assert new["rbf+ekf"]["attitude_error_deg"]["yaw"]["rms"] < base["rbf+ekf"]["attitude_error_deg"]["yaw"]["rms"]
    assert new["rbf"]["attitude_error_deg"]["yaw"]["rms"] < 0.5 * base["rbf"]["attitude_error_deg"]["yaw"]["rms"]


def test_a_refused_field_run_is_skipped_not_fatal(monkeypatch):
    """A field run whose filter fails its consistency check (the NIS monitor false-alarms on ~1 % of
    consistent runs: seed 1013 of this scenario is one) is refused with a warning and named in the summary;
    the other runs still recalibrate (it used to end the whole scenario)."""
    import insthermal.recalibrate as rc
    from insthermal.navigate import NavigationWarning

    real, calls = rc.field_samples, []

    def first_fails(nav, **kw):
        calls.append(kw.get("name"))
        if len(calls) == 1:
            raise RecalibrationError(f"{kw.get('name')}: the filter failed its consistency check (test)")
        return real(nav, **kw)

    monkeypatch.setattr(rc, "field_samples", first_fails)
    scn = _scn("static_warmup_zupt.toml", "calibration.field_runs=2", "run.duration_s=1800.0", rate=10)
    with pytest.warns(NavigationWarning, match=r"field run 1 \(seed \d+\): .*; the model is not updated by it"):
        res = run_scenario(scn)
    s = res.summary()["rbf"]
    assert len(s["field_runs_refused"]) == 1 and "field run 1" in s["field_runs_refused"][0]
    runs = s["recalibration"]["field_runs"]
    assert len(runs) == 1 and runs[0]["name"].startswith("field run 2")


@pytest.mark.parametrize("heading_sigma_deg", [0.05, 2.0])
def test_static_field_run_does_no_harm(heading_sigma_deg):
    """Parked with ZUPT through a warm-up (heading 0°: body y is east). The vertical axis is not observed and
    keeps the bench model exactly. The east axis is: gyrocompassing sees ε_E + Ω_N·ψ_D, so the heading
    hides the east bias's *level*, but its change with temperature shows in the tilt the ZUPTs see (ψ_D
    could only follow it if the z bias drove it) — the temperature *shape* that recalibration takes (the
    level stays the bench's). With the heading known only to 2° (a gyrocompassed
    start) the east σ is three times wider and y is still learnt."""
    res = run_scenario(_scn("static_warmup_zupt.toml", "calibration.field_runs=1",
                            f"ekf.initial_heading_sigma_deg={heading_sigma_deg}"))
    s = res.summary()["rbf"]
    red, bench = np.array(list(s["drift_reduction"].values())), np.array(list(s["bench_drift_reduction"].values()))
    assert np.all(red >= 0.95 * bench), (red, bench)
    m, b = res.rbf["model"], res.rbf["bench_model"]
    kept = [i for i, ax in enumerate("xyz") if not m.report["axes"][ax]["recalibrated"]]
    assert kept, "a parked vehicle's vertical axis is not observed well enough in an hour"
    T = np.linspace(20, 40, 50)
    for i in kept:  # a kept axis is the bench model itself: the same numbers
        np.testing.assert_array_equal(m.predict(T)[:, i], b.predict(T)[:, i])
    if heading_sigma_deg < 1.0:
        assert m.report["axes"]["y"]["recalibrated"] and red[1] >= 2 * bench[1], (red, bench)
    else:
        assert not m.report["axes"]["y"]["recalibrated"] and "prior spread" in m.report["axes"]["y"]["why"]


def test_an_inconsistent_field_run_is_refused():
    scn = _scn("land_vehicle_gnss.toml")
    spec, tp = sc.imu_spec(scn), sc.thermal_params(scn)
    models, _ = sc.calibrate(scn)
    traj, sol, reading, record, truth, aids, init = sc._world(scn, spec, tp, 77)
    cfg = sc.variant_config(scn, spec, "rbf+ekf", models["rbf"], init, record=record, smooth=True)
    # tell the filter its fixes are 10× better than they are
    import dataclasses

    lie = [dataclasses.replace(a, sigma_m=a.sigma_m / 10) if a.kind == "position" else a for a in aids]
    nav = navigate(record, lie, models["rbf"], cfg)
    with pytest.raises(RecalibrationError, match="failed its consistency check"):
        field_samples(nav)
    with pytest.raises(RecalibrationError, match="needs a filtered run with the smoother"):
        field_samples(navigate(record, aids, models["rbf"], NavConfig(**{**cfg.__dict__, "smooth": False})))


@pytest.mark.parametrize("tuning", ["scenario", "specification"])
def test_smoother_is_consistent_and_tighter_than_the_filter(tuning):
    """NEES of the smoothed bias block over seeds inside its band; σ and errors below the forward filter's — also
    with the specification's tuning, whose instability is three states of its own (18: the smoothed bias is the
    sum of both parts, its covariance with the cross terms)."""
    scn = _scn("land_vehicle_gnss.toml", "run.duration_s=900.0", f"ekf.tuning={tuning}")
    spec, tp = sc.imu_spec(scn), sc.thermal_params(scn)
    models, _ = sc.calibrate(scn)
    runs = 20
    nees_s, sig_f, sig_s = [], [], []
    for seed in range(runs):
        traj, sol, reading, record, truth, aids, init = sc._world(scn, spec, tp, 500 + seed)
        cfg = sc.variant_config(scn, spec, "rbf+ekf", models["rbf"], init, residual_fraction=sc.residual_fraction(scn),
                                record=record, smooth=True)
        nav = navigate(record, aids, models["rbf"], cfg)
        assert ("gyro_bias_gm_x" in nav.state_names) == (tuning == "specification")
        j = judge(nav, traj, truth)
        e = nav.smoothed["gyro_bias"] - j.gyro_bias_true
        P = nav.smoothed["P_gyro_bias"]
        nees_s.append(np.einsum("ki,kij,kj->k", e, np.linalg.inv(P), e))
        sig_f.append(nav.sigma[:, 9:12].mean(axis=0))
        sig_s.append(nav.smoothed["sigma"][:, 9:12].mean(axis=0))
    anees = np.mean(nees_s, axis=0)
    hi = chi2.ppf(0.975, 3 * runs) / runs
    # never over-confident (the covering noise makes it pessimistic, as the forward filter is)
    assert np.mean(anees < hi) > 0.9, anees.mean()
    sf, ss = np.mean(sig_f, axis=0), np.mean(sig_s, axis=0)
    assert np.all(ss < sf) and np.all(ss[:2] < 0.8 * sf[:2]), (ss, sf)


def test_recalibration_accumulates_and_round_trips(land, tmp_path):
    m1 = land.rbf["model"]
    p = tmp_path / "field1.json"
    m1.save(p)
    again = load_model(p)
    T = np.linspace(22, 38, 40)
    np.testing.assert_array_equal(again.predict(T), m1.predict(T))
    assert again.report["recalibration"]["field_runs"][0]["name"].startswith("field run 1")


def test_cli_navigate_recalibrate(tmp_path):
    text = (SCENARIO_DIR / "land_vehicle_gnss.toml").read_text().replace("imu_rate_hz = 100.0", "imu_rate_hz = 20.0")
    text = text.replace("ambient_c = 21.0", "ambient_c = 25.0").replace("duration_s = 3600.0", "duration_s = 1800.0")
    (tmp_path / "s.toml").write_text(text.replace("[calibration]\n", "[calibration]\nfield_runs = 1\n"))
    exe = [sys.executable, "-m", "insthermal.cli"]
    r = subprocess.run(exe + ["simulate", str(tmp_path / "s.toml"), "-o", str(tmp_path / "out"), "--records",
                              "--no-progress"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    rec = tmp_path / "out" / "records"
    # the scenario's field run as lab files: its navigate --recalibrate line, run from the shell on them, gives
    # the model the scenario recalibrated (model_rbf.json) from the bench fit (model_rbf_bench.json)
    field = next(c for c in (rec / "commands.txt").read_text().splitlines() if c.startswith("insthermal navigate "
                                                                                           "field_1/imu.csv"))
    r = subprocess.run(exe + field.split()[1:], cwd=rec, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    T = np.linspace(22.0, 38.0, 33)
    sim_m, shell_m, bench_m = (load_model(rec / f).predict(T) for f in ("model_rbf.json", "model_rbf_field_1.json",
                                                                        "model_rbf_bench.json"))
    change = np.abs(sim_m - bench_m).max()
    assert change > 0.01 * 4.848e-6 and np.abs(shell_m - sim_m).max() < 1e-3 * change
    line = next(c for c in (rec / "commands.txt").read_text().splitlines() if c.endswith("-o nav_rbf_ekf"))
    args = line.split()[1:] + ["--recalibrate", "field.json"]
    # the user's line (--imu imu.toml -m model_rbf_bench.json): the model file tells the filter it runs 5 °C off its
    # calibration ambient, no option says so
    assert "--imu" in args and "--gyro-temp-coeff" not in args
    r = subprocess.run(exe + args, cwd=rec, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "recalibration x: updated" in r.stdout
    m = load_model(rec / "field.json")
    assert m.report["recalibration"]["field_runs"][0]["axes_updated"]
    s = json.loads((rec / "nav_rbf_ekf" / "summary.json").read_text())
    assert "recalibration" in s
    # refusing without a bench model
    r = subprocess.run(exe + ["navigate", "imu.csv", "--position", "position.csv", "--recalibrate", "f2.json",
                              "-o", "x"], cwd=rec, capture_output=True, text=True)
    assert r.returncode == 2 and "needs the bench model" in r.stderr
    # refused before the run, not after it: a model path whose directory does not exist (the run used to be
    # navigated and then lost on a raw "[Errno 2]"), a run without aiding (no filter, no bias estimates)
    for extra, why in ((["--recalibrate", "nodir/f.json"], "--recalibrate nodir/f.json: the directory nodir does "
                        "not exist"), (["--recalibrate", "rbf_ekf"], "is a directory")):
        (rec / "rbf_ekf").mkdir(exist_ok=True)
        r = subprocess.run(exe + line.split()[1:-1] + ["nav_early"] + extra, cwd=rec, capture_output=True, text=True)
        assert r.returncode == 2 and why in r.stderr, r.stderr
        assert not (rec / "nav_early").exists()
    free = next(c for c in (rec / "commands.txt").read_text().splitlines() if c.endswith("-o nav_rbf"))
    r = subprocess.run(exe + free.split()[1:-1] + ["nav_free", "--recalibrate", "f3.json"], cwd=rec,
                       capture_output=True, text=True)
    assert r.returncode == 2 and "--recalibrate needs aiding" in r.stderr, r.stderr
    assert not (rec / "nav_free").exists()
    # an inconsistent field run (velocity fixes claimed 17× better than they are): the model is refused, the
    # user's navigation solution is still written, and its summary says why
    vel = (rec / "velocity.csv").read_text().splitlines()
    (rec / "vlie.csv").write_text("\n".join([vel[0]] + [",".join(v.split(",")[:-1] + ["0.003"]) for v in vel[1:]]))
    lie = [x if x != "velocity.csv" else "vlie.csv" for x in line.split()[1:-1]] + ["nav_lie"]
    r = subprocess.run(exe + lie + ["--recalibrate", "f4.json"], cwd=rec, capture_output=True, text=True)
    assert r.returncode == 2 and "failed its consistency check" in r.stderr and "f4.json not written" in r.stderr
    assert not (rec / "f4.json").exists() and (rec / "nav_lie" / "solution.csv").exists()
    assert "failed its consistency check" in json.loads((rec / "nav_lie" / "summary.json").read_text())[
        "recalibration"]["refused"]


def test_field_run_checks_before_the_run():
    """A temperature-rate prior, a prior that compensates nothing, a field record whose temperature spans fewer
    than three bins: refused before navigating (each used to surface only after the run, the last one as a
    StopIteration)."""
    from insthermal.model import ThermalBiasModel
    from insthermal.recalibrate import check_field_run
    from insthermal.records import ThermalRecord
    from insthermal.selection import SelectedModel

    t = np.arange(3600.0)
    T = 20 + 15 * (1 - np.exp(-t / 900))
    rec = ThermalRecord(t, T, np.column_stack([1e-7 * (T - 20)] * 3), name="bench")
    m = ThermalBiasModel().fit(rec)
    check_field_run(m, T)  # 15 °C: fine
    with pytest.raises(RecalibrationError, match=r"spans 0\.30 °C, less than three 0\.25 °C bins"):
        check_field_run(m, np.linspace(30.0, 30.3, 100), name="parked")
    with pytest.raises(RecalibrationError, match="temperature-rate model"):
        check_field_run(ThermalBiasModel(inputs="temperature+rate").fit(rec), T)
    with pytest.raises(RecalibrationError, match="compensates no axis"):
        check_field_run(SelectedModel([None, None, None], {}), T)
    with pytest.raises(RecalibrationError, match="malformed"):
        check_field_run(SelectedModel([m, m, m], {"recalibration": {"field_runs": "abc"}}), T)


def test_outside_the_calibrated_range_the_filter_is_told_the_whole_slope():
    """NavConfig.gyro_bias_temp_coeff_extrapolated: identical σ while the model is inside its range, a wider
    bias σ from the first extrapolated epoch on (the clamped model leaves the unit's whole slope there)."""
    import dataclasses

    scn = _scn("static_warmup_zupt.toml", rate=10)
    spec, tp = sc.imu_spec(scn), sc.thermal_params(scn)
    models, _ = sc.calibrate(scn)
    m = models["rbf"]
    traj, sol, reading, record, truth, aids, init = sc._world(scn, spec, tp, 5)
    cfg = sc.variant_config(scn, spec, "rbf+ekf", m, init, record=record)
    # the datasheet's whole slope outside, the model's residual slope inside (3.5–14× smaller here)
    assert np.all(np.asarray(cfg.gyro_bias_temp_coeff_extrapolated) > 3 * np.asarray(cfg.gyro_bias_temp_coeff))
    told = navigate(record, aids, m, cfg)
    blind = navigate(record, aids, m, dataclasses.replace(cfg, gyro_bias_temp_coeff_extrapolated=None))
    T = np.interp(told.t_s, record.t_s, record.temp_c)
    out = T > float(m.x_hi_[0]) + 0.2
    first = int(np.argmax(out))
    assert out.any() and first > 100
    inside = slice(0, max(first - 60, 1))
    np.testing.assert_array_equal(told.sigma[inside, 9:12], blind.sigma[inside, 9:12])
    assert np.all(told.sigma[out, 11] > blind.sigma[out, 11])


def test_a_run_starting_outside_the_calibrated_range_starts_with_that_residual():
    """A record that starts d °C below the model's range: the clamped model leaves up to the unit's whole
    slope k·d there, so the filter's initial residual σ is √(σ₀² + (k·d)²) per axis (without it a test at
    10 °C ambient with a model from 30 °C started 0.8 °/h off against a 0.034 °/h σ)."""
    import dataclasses

    scn = _scn("static_warmup_zupt.toml", rate=10)
    spec, tp = sc.imu_spec(scn), sc.thermal_params(scn)
    m = sc.calibrate(scn)[0]["rbf"]
    traj, sol, reading, record, truth, aids, init = sc._world(scn, spec, tp, 5)
    cold = dataclasses.replace(record, temp_c=record.temp_c - 12.0)
    d = float(m.x_lo_[0]) - float(np.median(cold.temp_c[:100]))
    assert d > 5.0
    cfg = sc.variant_config(scn, spec, "rbf+ekf", m, init, record=record)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        nav = navigate(cold, aids, m, cfg)
        warm = navigate(record, aids, m, cfg)
    assert nav.info["initial_extrapolation_c"] == pytest.approx(d, abs=0.05)
    assert "initial_extrapolation_c" not in warm.info
    k = np.asarray(cfg.gyro_bias_temp_coeff_extrapolated)
    np.testing.assert_allclose(nav.sigma[0, 9:12] ** 2 - warm.sigma[0, 9:12] ** 2, (k * d) ** 2, rtol=0.05)


def test_a_long_run_smooths_through_temporary_files(tmp_path, monkeypatch):
    """Above ``smoother_memory_gb`` the smoother's stored matrices go to memory-mapped temporary files (ten hours
    of 10 Hz fixes with 24 states would need 5 GB of memory): the same numbers, and the files are gone after.

    A spilled store runs the epochs in Python; the in-memory run is put on the same path (a callable residual PSD,
    here zero), so that the comparison is of the store alone — the compiled epoch loop agrees with the Python epochs
    to rounding (1 ulp from a few hundred epochs on), which the twin test bounds."""
    import dataclasses
    import os
    import tempfile

    scn = _scn("land_vehicle_gnss.toml", "run.duration_s=600.0", rate=10)
    spec, tp = sc.imu_spec(scn), sc.thermal_params(scn)
    m = sc.calibrate(scn)[0]["rbf"]
    traj, sol, reading, record, truth, aids, init = sc._world(scn, spec, tp, 9)
    cfg = dataclasses.replace(sc.variant_config(scn, spec, "rbf+ekf", m, init, record=record, smooth=True),
                              gyro_bias_psd=lambda t, rate, extrapolated: np.zeros(3))
    monkeypatch.setenv("TMPDIR", str(tmp_path))
    monkeypatch.setattr(tempfile, "tempdir", None)
    ram = navigate(record, aids, m, cfg)
    disk = navigate(record, aids, m, dataclasses.replace(cfg, smoother_memory_gb=1e-4))
    assert "smoother_spill_gb" in disk.info and "smoother_spill_gb" not in ram.info
    for k in ("gyro_bias", "sigma", "P_gyro_bias"):
        np.testing.assert_array_equal(disk.smoothed[k], ram.smoothed[k])
    assert not [p for p in os.listdir(tmp_path) if p.startswith("insthermal-smoother-")]


def test_where_no_field_run_went_the_bench_curve_is_kept():
    """A field run 25–38.5 °C whose samples are the truth exactly, of a unit whose bench model is right: the
    recalibrated curve stays the bench's shape over 20–25 °C, where only the bench speaks (weighted by the prior
    spread alone there, the fit bent the z curve 0.14 °/h off at 20 °C to follow the field samples)."""
    from insthermal.model import ThermalBiasModel
    from insthermal.recalibrate import FieldSamples, recalibrate
    from insthermal.records import ThermalRecord
    from insthermal.units import DPH_TO_RPS

    def truth(T):
        d = T - 20.0
        return np.column_stack([0.032 * d - 0.0006 * d * d, -0.028 * d - 0.0003 * d * d + 0.2 * np.tanh(d / 8),
                                0.04 * d + 0.0004 * d * d]) * DPH_TO_RPS

    t = np.arange(7200.0)
    Tb = 20 + 15 * (1 - np.exp(-t / 1500))
    noise = np.random.default_rng(1).normal(0, 0.005 * DPH_TO_RPS, (t.size, 3))
    bench = ThermalBiasModel().fit(ThermalRecord(t, Tb, truth(Tb) + noise))
    tf = np.arange(3600.0)
    Tf = 25 + 13.5 * (1 - np.exp(-tf / 1200))
    fs = FieldSamples(tf, Tf, np.zeros_like(Tf), truth(Tf), np.full((tf.size, 3), 0.01 * DPH_TO_RPS), "exact",
                      np.full(3, 0.5))
    new = recalibrate(bench, fs)
    T = np.linspace(20.0, 35.0, 61)

    def shape_err(m):
        e = m.predict(T) - truth(T)
        return np.abs(e - e.mean(axis=0)).max(axis=0) / DPH_TO_RPS

    assert np.all(shape_err(new) <= 1.1 * shape_err(bench)), (shape_err(new), shape_err(bench))
    e_f = new.predict(Tf) - truth(Tf)
    assert np.abs(e_f - e_f.mean(axis=0)).max() < 0.015 * DPH_TO_RPS  # and the field range follows the samples
