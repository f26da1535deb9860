"""The self-describing unit: IMU specifications, what a model measures of its own error, one tuning path."""

import math
import tomllib

import numpy as np
import pytest
from conftest import static_nav_csv

from insthermal.cli import main
from insthermal.imuspec import load_imu_spec, mounting_matrix, parse_imu_spec, shipped_imus
from insthermal.model import ThermalBiasModel
from insthermal.records import ThermalRecord
from insthermal.tuning import DEFAULTS, axes_values, filter_values, nav_config
from insthermal.units import DPH_TO_RPS


def test_the_shipped_classes_load_and_round_trip_exactly(capsys):
    names = set(shipped_imus())
    assert {"navigation-fog", "tactical-fog", "industrial-mems", "consumer-mems"} <= names
    for n in names:
        s = load_imu_spec(n)
        again = parse_imu_spec(tomllib.loads(s.to_toml()), n)
        assert again.to_toml() == s.to_toml()
        assert again == s and np.array_equal(again.mounting, s.mounting)
    assert main(["imus"]) == 0
    out = capsys.readouterr().out
    assert all(n in out for n in names)
    assert main(["imus", "consumer-mems"]) == 0
    assert parse_imu_spec(tomllib.loads(capsys.readouterr().out)).gyro_turn_on_bias_dph == 36000.0


def test_gyrocompassing_is_judged_from_the_datasheet():
    lat = math.radians(40.0)
    # heading σ = ε / (Ω_ie cos L): 0.0112 °/h against 11.52 °/h → 0.0557°
    assert load_imu_spec("navigation-fog").gyrocompass_heading_sigma_deg(lat) == pytest.approx(
        math.degrees(math.asin(math.hypot(0.01, 0.005) / 11.5226)), rel=1e-3)
    assert math.isinf(load_imu_spec("consumer-mems").gyrocompass_heading_sigma_deg(lat))


def _doc(**gyro):
    s = load_imu_spec("navigation-fog")
    d = tomllib.loads(s.to_toml())
    d["gyro"].update(gyro)
    return d


@pytest.mark.parametrize("edit, match", [
    (dict(arw_deg_per_rth=0.1), "did you mean arw_dpsh"),
    (dict(arw_dpsh=-1.0), r"\[gyro\] arw_dpsh must be a positive number"),
    (dict(arw_dpsh="0.002"), "must be a number"),
    (dict(turn_on_bias_dph=math.nan), "turn_on_bias_dph"),
    # a correlation time below a millisecond is white noise at any rate (1e-300 s was an internal ZeroDivisionError)
    (dict(bias_instability_tau_s=1e-300), r"\[gyro\] bias_instability_tau_s must be a number from 0.001 up to"),
])
def test_a_bad_specification_is_refused_naming_the_key(edit, match):
    with pytest.raises(ValueError, match=match):
        parse_imu_spec(_doc(**edit), "my.toml")


def test_missing_keys_units_encoding_and_mounting(tmp_path):
    d = _doc()
    del d["gyro"]["turn_on_bias_dph"]
    with pytest.raises(ValueError, match=r"\[gyro\] turn_on_bias_dph is missing"):
        parse_imu_spec(d)
    d = _doc()
    d["record"]["gyro_unit"] = "rpm"
    with pytest.raises(ValueError, match="gyro_unit 'rpm'"):
        parse_imu_spec(d)
    p = tmp_path / "latin.toml"
    p.write_bytes(load_imu_spec("navigation-fog").to_toml().replace("navigation-grade", "navigaci\xf3n").encode(
        "latin-1"))
    with pytest.raises(ValueError, match="not UTF-8"):
        load_imu_spec(p)
    p = tmp_path / "bom.toml"
    p.write_bytes(b"\xef\xbb\xbf" + load_imu_spec("tactical-fog").to_toml().encode())
    assert load_imu_spec(p).gyro_turn_on_bias_dph == 1.0
    with pytest.raises(ValueError, match="neither a shipped specification"):
        load_imu_spec(tmp_path / "none.toml")
    # a signed permutation is a rotation: x forward, sensor y along body -y and z along body -z (upside down)
    C = mounting_matrix({"axes": ["x", "-y", "-z"]})
    assert np.allclose(C @ [0, 1, 0], [0, -1, 0]) and np.linalg.det(C) == pytest.approx(1.0)
    with pytest.raises(ValueError, match="reflection"):
        mounting_matrix({"axes": ["x", "y", "-z"]})
    with pytest.raises(ValueError, match="twice"):
        mounting_matrix({"axes": ["x", "x", "z"]})
    # one sign at most: "--x" had been read as −x (and "+-x" as +x)
    for typo in ("--x", "+-x", "-+x"):
        with pytest.raises(ValueError, match=r"is not a body axis"):
            mounting_matrix({"axes": [typo, "y", "z"]})
    assert np.array_equal(mounting_matrix({"axes": ["+x", "+y", "+z"]}), np.eye(3))
    R = mounting_matrix({"rpy_deg": [0, 0, 90]})
    assert np.allclose(R @ [1, 0, 0], [0, 1, 0], atol=1e-12)


def _record(curve, seconds=7200.0, noise_dph=0.05, seed=0, T0=20.0):
    t = np.arange(0.0, seconds, 0.1)
    T = T0 + 15.0 * (1 - np.exp(-t / 1200.0))
    rng = np.random.default_rng(seed)
    g = curve(T)[:, None] * np.ones(3) + noise_dph * rng.standard_normal((t.size, 3))
    return ThermalRecord(t, T, g * DPH_TO_RPS, name="bench")


def test_a_model_measures_its_own_noise_and_misfit():
    # a curve the 4-centre network represents (a line): the misfit is a small part of the 1 s noise, which is
    # the 10 Hz white noise / √10
    smooth = ThermalBiasModel().fit(_record(lambda T: 0.01 * (T - 20)))
    r = smooth.residual_
    assert r["noise_dph"] == pytest.approx([0.05 / math.sqrt(10)] * 3, rel=0.1)
    assert max(r["cv_rms_dph"]) < 0.2 * 0.05 / math.sqrt(10)
    # a kink at 30 °C it cannot follow: the held-out misfit says so, and it is what the filter is told
    kink = ThermalBiasModel().fit(_record(lambda T: 0.5 * np.maximum(T - 30.0, 0.0) ** 0.5))
    assert min(kink.residual_["cv_rms_dph"]) > 5 * max(r["cv_rms_dph"])
    assert kink.residual_["curve_slope_dph_per_c"][0] > 0.05
    d = kink.to_dict()
    again = ThermalBiasModel.from_dict(d)
    assert again.residual_["cv_rms_dph"] == kink.residual_["cv_rms_dph"]
    d["residual"]["cv_rms_dph"] = ["0.1", 0, 0]
    with pytest.raises(ValueError, match="residual.cv_rms_dph"):
        ThermalBiasModel.from_dict(d)
    # every field the filter reads is checked by name (a count given as text was a bare int() error)
    d = kink.to_dict()
    d["residual"]["held_out_blocks"] = "many"
    with pytest.raises(ValueError, match=r"residual.held_out_blocks` must be a whole number of blocks, got 'many'"):
        ThermalBiasModel.from_dict(d)


def test_filter_values_follow_the_datasheet_and_the_model():
    spec = load_imu_spec("navigation-fog")
    rec = _record(lambda T: 0.02 * (T - 20) ** 1.5)
    # no model: a random constant of the turn-on bias, the thermal drift the walk (k·|dT/dt|)²·τ of the datasheet
    # coefficient with τ the warm-up's one-way run, (∫|Ṫ|)²/∫Ṫ² = 2·1200 s·(1 − e^−6)²/(1 − e^−12) for this record
    v, why = filter_values(spec, None, rec.temp_c, rec.t_s)
    assert v["gyro_bias_sigma"] == pytest.approx(math.hypot(0.01, 1e-4), rel=1e-9)
    assert math.isinf(v["gyro_bias_tau_s"]) and v["gyro_temp_coeff"] == "0.08,0.08,0.08"
    # the datasheet's instability beside the constant, as three Gauss–Markov states of its own
    assert v["gyro_bias_instability"] == 0.005 and v["gyro_bias_instability_model"] == "states"
    assert v["temp_coeff_tau_s"] == pytest.approx(2 * 1200.0 * (1 - math.exp(-6)) ** 2 / (1 - math.exp(-12)),
                                                  rel=0.02)
    # with a model: √2 × turn-on (the model's level is the bench run's with the earth rate as reference) and its
    # measured misfit
    m = ThermalBiasModel().fit(rec, reference_rate=np.zeros(3))
    v, why = filter_values(spec, m, rec.temp_c, rec.t_s)
    misfit = np.sqrt(np.maximum(np.square(m.residual_["cv_rms_dph"]) - 0.005**2, 0.0))
    # per axis: one axis's misfit is no prior for another's
    assert axes_values(v["gyro_bias_sigma"], "s") == pytest.approx(np.sqrt(2 * 0.01**2 + misfit**2 + 1e-8), rel=1e-5)
    # and the instability × √2: the model's shape carries the calibration run's realisation, the run has its own
    assert math.isinf(v["gyro_bias_tau_s"]) and v["gyro_bias_instability"] == pytest.approx(0.005 * math.sqrt(2))
    assert v["gyro_bias_instability_model"] == "states"
    assert v["gyro_temp_coeff_extrapolated"] == "0.08,0.08,0.08"
    # a record starting 5 °C above the calibration ambient: the map errs by f'(T)·5 °C, which moves as the run's
    # temperature moves along the curve — a slow part beside the misfit, and the state a 30 min Gauss–Markov one
    hot = _record(lambda T: 0.02 * (T - 20) ** 1.5, T0=25.0)
    v5, why5 = filter_values(spec, m, hot.temp_c, hot.t_s)
    slow = np.hypot(misfit, np.asarray(m.residual_["curve_slope_dph_per_c"]) * (25.0 - 20.0))
    assert axes_values(v5["gyro_bias_sigma"], "s") == pytest.approx(np.sqrt(2 * 0.01**2 + slow**2 + 1e-8), rel=1e-3)
    assert v5["gyro_bias_tau_s"] == 1800.0 and "slow thermal part" in why5["gyro_bias_tau_s"]
    assert min(axes_values(v5["gyro_bias_sigma"], "s")) > 3 * max(axes_values(v["gyro_bias_sigma"], "s"))
    # the instability stays three states of its own beside the Gauss–Markov residual
    assert v5["gyro_bias_instability_model"] == "states"
    assert set(v) <= set(DEFAULTS)


def test_a_per_axis_model_says_how_wrong_each_axis_is_and_an_axis_without_one_is_covered_as_such():
    """``fit --select auto`` writes one model per axis (SelectedModel): what each axis's fit measured is that axis's
    (it was not read at all: the filter was tuned as without a model, σ 1.08 °/h against 0.02–0.07). An axis the
    selection leaves uncompensated gets the datasheet's terms, as without a model."""
    from insthermal.selection import SelectedModel

    spec = load_imu_spec("navigation-fog")
    rec = _record(lambda T: 0.02 * (T - 20) ** 1.5)
    kink = _record(lambda T: 0.5 * np.maximum(T - 30.0, 0.0) ** 0.5, seed=1)
    a = ThermalBiasModel().fit(rec, reference_rate=np.zeros(3))
    b = ThermalBiasModel().fit(kink, reference_rate=np.zeros(3))
    sel = SelectedModel([a, b, None], {})
    r = sel.residual_
    assert r["cv_rms_dph"][:2] == [a.residual_["cv_rms_dph"][0], b.residual_["cv_rms_dph"][1]]
    assert math.isnan(r["cv_rms_dph"][2]) and sel.reference_ == "given"
    v, why = filter_values(spec, sel, rec.temp_c, rec.t_s)
    sig = axes_values(v["gyro_bias_sigma"], "s")
    misfit = np.sqrt(np.maximum(np.square(r["cv_rms_dph"][:2]) - 0.005**2, 0.0))
    assert sig[:2] == pytest.approx(np.sqrt(2 * 0.01**2 + misfit**2 + 1e-8), rel=1e-5)
    # z: no model: the turn-on bias, and the datasheet coefficient as its walk
    assert sig[2] == pytest.approx(math.hypot(0.01, 1e-4), rel=1e-5) and "axis z: no model" in why["gyro_bias_sigma"]
    assert [float(x) for x in v["gyro_temp_coeff"].split(",")][2] == 0.08


def test_a_model_fitted_against_each_runs_mean_leaves_its_level_to_the_filter():
    """Without a reference rate (``fit`` without ``--earth-rate``: the default) the model's level is the calibration
    run's mean bias, which the file does not measure: the residual state's constant is bounded by √2×turn-on ⊕ the
    datasheet coefficient × the calibrated range's distance from 25 °C (told the turn-on alone, a parked unit's yaw
    erred 0.63° against its σ of 0.07°)."""
    spec = load_imu_spec("navigation-fog")
    rec = _record(lambda T: 0.02 * (T - 20) ** 1.5)
    m = ThermalBiasModel().fit(rec)
    assert m.reference_ == "run-mean"
    v, why = filter_values(spec, m, rec.temp_c, rec.t_s)
    level = 0.08 * max(abs(m.x_lo_[0] - 25.0), abs(m.x_hi_[0] - 25.0))
    misfit = np.sqrt(np.maximum(np.square(m.residual_["cv_rms_dph"]) - 0.005**2, 0.0))
    assert axes_values(v["gyro_bias_sigma"], "s") == pytest.approx(
        np.sqrt(2 * 0.01**2 + level**2 + misfit**2 + 1e-8), rel=1e-5)
    assert math.isinf(v["gyro_bias_tau_s"]) and "unknown level" in why["gyro_bias_sigma"]


def test_the_api_and_the_command_line_build_the_same_filter(tmp_path, capsys):
    import json

    from insthermal.records import read_nav_csv

    p = static_nav_csv(tmp_path / "imu.csv", n=1200, temp_c=25.0 + 0.002 * (np.arange(1200) + 1) / 10.0)
    assert main(["navigate", str(p), "--imu", "tactical-fog", "--init-llh", "40,116,0", "--zupt", "all",
                 "--align-s", "60", "--gyro-arw", "0.1", "-o", str(tmp_path / "out")]) == 0
    s = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert s["tuning"]["imu"]["name"] == "tactical-fog"
    assert s["tuning"]["values"]["gyro_arw"] == 0.1 and s["tuning"]["from"]["gyro_arw"] == "--gyro-arw"
    assert s["tuning"]["values"]["gyro_bias_instability"] == 0.5
    rec = read_nav_csv(p)
    cfg = nav_config("tactical-fog", rec, overrides={"gyro_arw": 0.1}, init_llh=(math.radians(40), 0.0, 0.0))
    assert cfg.ekf.gyro_arw == pytest.approx(0.1 * math.radians(1) / 60)
    assert cfg.ekf.gyro_bias_sigma == pytest.approx(np.array(axes_values(s["tuning"]["values"]["gyro_bias_sigma"], "s"))
                                                    * DPH_TO_RPS)
    # --gyro-bias-sigma takes one value or x,y,z; anything else is refused by name
    assert main(["navigate", str(p), "--imu", "tactical-fog", "--init-llh", "40,116,0", "--zupt", "all",
                 "--align-s", "60", "--gyro-bias-sigma", "1,2,3", "-o", str(tmp_path / "axes")]) == 0
    s3 = json.loads((tmp_path / "axes" / "summary.json").read_text())
    assert s3["tuning"]["values"]["gyro_bias_sigma"] == "1,2,3"
    for bad in ("1,2", "1,-2,3", "nan", "x"):
        assert main(["navigate", str(p), "--imu", "tactical-fog", "--init-llh", "40,116,0", "--zupt", "all",
                     "--gyro-bias-sigma", bad, "-o", str(tmp_path / "bad")]) == 2
        assert "--gyro-bias-sigma must be one or three positive numbers" in capsys.readouterr().err
        assert not (tmp_path / "bad").exists()
    # the datasheet's accelerometer temperature coefficient: the prior σ of three coefficient states, not a walk
    assert cfg.accel_bias_temp_coeff is None and cfg.ekf.accel_temp_coeff_sigma[0] == pytest.approx(40.0 * 9.80665e-6)
    assert s["tuning"]["values"]["accel_temp_coeff_model"] == "states"


def test_unfit_calibration_data_is_refused():
    rng = np.random.default_rng(1)
    # eight 1 s samples over 0.22 °C: 6 parameters need 60
    t = np.arange(0.0, 8.0, 0.01)
    few = ThermalRecord(t, 20.0 + 0.0275 * t, 1e-6 * rng.standard_normal((t.size, 3)), name="few")
    with pytest.raises(ValueError, match="a fit needs at least 10 per parameter"):
        ThermalBiasModel().fit(few)
    # a temperature held within its 0.01 °C resolution: nothing to resolve
    t = np.arange(0.0, 600.0, 0.1)
    flat = ThermalRecord(t, 20.0 + 0.01 * (t > 300), 1e-6 * rng.standard_normal((t.size, 3)), name="flat")
    with pytest.raises(ValueError, match="under ten times the sensor's own resolution"):
        ThermalBiasModel().fit(flat)
    # a unit waved about (a vehicle's, a hand's motion): 1 s means jump by degrees per second
    w = np.radians(20.0) * np.sin(2 * np.pi * 0.05 * t)[:, None] * np.ones(3) + 1e-6 * rng.standard_normal((t.size, 3))
    moving = ThermalRecord(t, 20.0 + 0.003 * t, w, name="moving")
    with pytest.raises(ValueError, match="the unit moves"):
        ThermalBiasModel().fit(moving)


def test_navigate_refuses_a_model_no_unit_of_its_specification_could_have(tmp_path, capsys):

    rec = _record(lambda T: 7000.0 * np.tanh(T - 27.0))  # 7,000 °/h of "thermal drift"
    m = ThermalBiasModel().fit(rec)
    mp = tmp_path / "m.json"
    m.save(mp)
    p = static_nav_csv(tmp_path / "imu.csv", temp_c=25.0)
    assert main(["navigate", str(p), "-m", str(mp), "--imu", "navigation-fog", "--init-llh", "40,116,0",
                 "--zupt", "all", "--align-s", "20", "-o", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "beyond what a unit of --imu navigation-fog can have" in err and "m.json" in err


def test_a_record_beyond_its_specifications_range_is_refused_per_axis(tmp_path, capsys):
    """Each axis against 1.5 × the specification's range (the accelerometer's was not checked: a ±0.5 g range on a
    unit reading 1 g navigated); a turn about a diagonal reads more than one axis's range in magnitude and is
    still inside it."""
    from pathlib import Path

    import insthermal

    text = (Path(insthermal.__file__).parent / "imus" / "navigation-fog.toml").read_text(encoding="utf-8")
    low = tmp_path / "low.toml"
    low.write_text(text.replace("range_g = 20.0", "range_g = 0.5"), encoding="utf-8")
    assert load_imu_spec(str(low)).accel_range_g == 0.5
    p = static_nav_csv(tmp_path / "imu.csv")
    assert main(["navigate", str(p), "--imu", str(low), "--init-llh", "40,116,0", "--zupt", "all",
                 "-o", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "accelerometer sample at row 2" in err and "1.5 × the specification's range (range_g)" in err
    assert not (tmp_path / "o").exists()
    # a second at 300 °/s about each axis at once (520 °/s in magnitude) against a 400 °/s range: inside it
    spin = np.zeros(600)
    spin[100:110] = 300.0 * 3600.0  # deg/h
    q = static_nav_csv(tmp_path / "spin.csv", n=600, gyro_x=spin, gyro_y=spin, gyro_z=spin)
    from insthermal.records import read_nav_csv
    from insthermal.screening import check_nav_units

    rec = read_nav_csv(q)
    check_nav_units(rec, "deg/h", "m/s2", gyro_range_dps=400.0, accel_range_g=20.0)
    with pytest.raises(ValueError, match=r"gyro sample at row 102 .* reads 300 deg/s, beyond 1.5 × the specification"):
        check_nav_units(rec, "deg/h", "m/s2", gyro_range_dps=150.0, accel_range_g=20.0)


@pytest.mark.parametrize("start", ["given", "aligned"])
def test_a_scenario_tuned_from_its_written_files_is_what_a_user_runs(tmp_path, start):
    """simulate --records with ekf.tuning = specification: the bench fit and the navigate lines of commands.txt use
    the written files only (imu.toml, the model, the record); the scenario's navigator configuration equals the one
    built from those files, and the shell reproduces the scenario's errors. With ``ekf.initial_attitude =
    'aligned'`` the line aligns on the record's first still span (``--align-s``) instead of taking the truth's
    attitude, and says no attitude σ."""
    import dataclasses
    import json
    import subprocess
    import sys

    from insthermal.records import read_nav_csv
    from insthermal.selection import load_model
    from sim.scenario import SCENARIO_DIR

    text = (SCENARIO_DIR / "land_vehicle_gnss.toml").read_text()
    text = (text.replace("duration_s = 3600.0", "duration_s = 600.0").replace("duration_s = 7200.0",
                                                                              "duration_s = 1800.0")
            .replace("imu_rate_hz = 100.0", "imu_rate_hz = 20.0").replace("ambient_c = 21.0", "ambient_c = 25.0"))
    scn = tmp_path / "lv.toml"
    scn.write_text(text)
    exe = [sys.executable, "-m", "insthermal.cli"]
    out = tmp_path / "sim"
    # the aligned start also fits a lagged input temperature (the model file's temp_lag_s, the fit's --temp-lag-s)
    lag = ["compensation.temp_lag_s=300.0"] if start == "aligned" else []
    r = subprocess.run(exe + ["simulate", str(scn), "-o", str(out), "--records", "--json", "--no-progress", "--set",
                              "ekf.tuning=specification", "--set", "compensation.variants=['rbf+ekf']", "--set",
                              f"ekf.initial_attitude={start!r}"] + [x for a in lag for x in ("--set", a)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    summ = json.loads(r.stdout)
    rec = out / "records"
    cmds = [c for c in (rec / "commands.txt").read_text().splitlines() if c.startswith("insthermal")]
    nav = next(c for c in cmds if c.endswith("-o nav_rbf_ekf"))
    # nothing derived from the truth: no covering coefficient, no bias σ on the line
    for flag in ("--gyro-temp-coeff", "--gyro-rate-coeff", "--gyro-bias-sigma", "--gyro-arw", "--accel-bias-sigma"):
        assert flag not in nav
    assert "--imu imu.toml" in nav and "-m model_rbf.json" in nav
    if start == "aligned":
        assert "--init-rpy" not in nav and "--init-heading-sigma" not in nav and "--align-s 60.0" in nav
    # the bench fit from the shell gives the scenario's model
    fit = next(c for c in cmds if c.startswith("insthermal fit"))
    r = subprocess.run(exe + fit.replace("-o model_rbf.json", "-o refit.json").split()[1:], cwd=rec,
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    a, b = load_model(rec / "model_rbf.json"), load_model(rec / "refit.json")
    assert ("--temp-lag-s 300.0" in fit) == bool(lag) and a.temp_lag_s == b.temp_lag_s == (300.0 if lag else 0.0)
    T = np.linspace(a.x_lo_[0], a.x_hi_[0], 50)
    np.testing.assert_allclose(b.predict(T, lagged=True), a.predict(T, lagged=True), rtol=1e-9, atol=1e-15)
    r = subprocess.run(exe + nav.split()[1:], cwd=rec, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    r = subprocess.run(exe + ["compare", "nav_rbf_ekf/solution.csv", "truth.csv", "--json"], cwd=rec,
                       capture_output=True, text=True)
    got = json.loads(r.stdout)
    for ax in ("roll", "pitch", "yaw"):
        assert got["attitude_error_deg"][ax]["rms"] == pytest.approx(summ["rbf+ekf"]["attitude_error_deg"][ax]["rms"],
                                                                     rel=1e-6)
    # the configuration itself, from the files, against the scenario's
    from sim.scenario import load_scenario, run_scenario, with_overrides

    res = run_scenario(with_overrides(load_scenario(scn), ["ekf.tuning=specification",
                                                           "compensation.variants=['rbf+ekf']",
                                                           f"ekf.initial_attitude={start!r}"] + lag))
    ncfg = res.variants["rbf+ekf"].solution.info["nav_config"]
    e = res.scenario["ekf"]
    files = nav_config(load_imu_spec(rec / "imu.toml"), read_nav_csv(rec / "imu.csv"),
                       load_model(rec / "model_rbf.json"), scale_factor_states=e["scale_factor_states"],
                       misalignment_states=e["misalignment_states"],
                       **({} if start == "aligned" else {"tilt_sigma_deg": e["initial_tilt_sigma_deg"],
                                                         "heading_sigma_deg": e["initial_heading_sigma_deg"]}),
                       overrides={"init_pos_sigma": 0.01, "init_vel_sigma": 0.001})
    assert files.ekf == ncfg.ekf
    for f in ("gyro_bias_temp_coeff", "gyro_bias_temp_coeff_extrapolated", "accel_bias_temp_coeff",
              "gyro_bias_rate_coeff", "temp_coeff_tau_s", "gyro_sf_misalignment", "rotation_tau_s"):
        assert getattr(files, f) == getattr(ncfg, f), f
    assert dataclasses.is_dataclass(ncfg)


def test_the_shipped_fog_specifications_are_the_simulated_units_datasheets():
    """The simulator's presets and the product's shipped specifications are one unit each: the datasheet of the
    preset (its thermal law reduced to one bound, max |k1| + 2|k2|·40 °C) is the shipped file, figure by figure."""
    from dataclasses import fields

    from sim.imu import PRESETS, datasheet

    for grade, name in (("navigation", "navigation-fog"), ("tactical", "tactical-fog")):
        d, s = datasheet(PRESETS[grade]), load_imu_spec(name)
        for f in fields(s):
            if f.name.startswith(("gyro_", "accel_")) and f.name not in ("gyro_unit", "accel_unit", "gyro_range_dps",
                                                                           "accel_range_g", "accel_misalignment_urad"):
                assert getattr(d, f.name) == getattr(s, f.name), (grade, f.name)
    # a world without a thermal law has a datasheet without a temperature coefficient
    assert datasheet(PRESETS["navigation"], thermal=False).gyro_bias_temp_coeff_dph_per_c == 0.0
