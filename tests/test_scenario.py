import json
import re
import warnings

import numpy as np
import pytest

from insthermal.cli import main
from insthermal.units import ARCMIN
from sim.campaign import aggregate, run_campaign
from sim.scenario import SCENARIO_DIR, ScenarioError, load_scenario, parse_scenario, run_scenario


@pytest.fixture(scope="module")
def default_result():
    """The demo's scenario at 50 Hz instead of 100 Hz (same durations)."""
    scn = load_scenario(SCENARIO_DIR / "static_warmup_zupt.toml").shortened(imu_rate_hz=50)
    return run_scenario(scn).summary()


def _yaw_rms(s, v):
    return s[v]["attitude_error_deg"]["yaw"]["rms"]


def test_shipped_scenarios_parse():
    names = sorted(p.name for p in SCENARIO_DIR.glob("*.toml"))
    assert names == ["free_inertial.toml", "land_vehicle_gnss.toml", "land_vehicle_nhc.toml",
                     "land_vehicle_position.toml", "static_warmup_zupt.toml",
                     "thermal_chamber.toml"]
    for p in SCENARIO_DIR.glob("*.toml"):
        load_scenario(p)


def test_default_scenario_shows_the_improvement(default_result):
    s = default_result
    red = s["rbf"]["drift_reduction"]
    assert min(red.values()) >= 10.0, red
    assert _yaw_rms(s, "rbf") < _yaw_rms(s, "none") / 5
    for a in ("roll", "pitch"):
        assert s["rbf"]["attitude_error_deg"][a]["rms"] < s["none"]["attitude_error_deg"][a]["rms"]
    # the east-gyro drift is unobservable to a stationary filter: the RBF prior is what removes it
    assert _yaw_rms(s, "rbf+ekf") * 2 <= _yaw_rms(s, "ekf")
    # the filter estimates the total bias better when the RBF carries the thermal part
    for ax in "xyz":
        assert s["rbf+ekf"]["gyro_bias_error_dph"][ax]["rms"] < s["ekf"]["gyro_bias_error_dph"][ax]["rms"]


def test_summary_contract_keys(default_result):
    s = default_result
    for v in ("none", "rbf", "ekf", "rbf+ekf"):
        for grp, names in (("attitude_error_deg", ("roll", "pitch", "yaw")),
                           ("position_error_m", ("north", "east", "down"))):
            for n in names:
                assert set(s[v][grp][n]) == {"rms", "max", "final"}
    for v in ("ekf", "rbf+ekf"):
        assert set(s[v]["gyro_bias_error_dph"]) == {"x", "y", "z"}
    assert set(s["rbf"]["train_nmse"]) == {"x", "y", "z"}
    assert set(s["rbf"]["drift_reduction"]) == {"x", "y", "z"}


def _ideal(**over):
    base = load_scenario(SCENARIO_DIR / "static_warmup_zupt.toml").cfg
    cfg = {k: dict(v) for k, v in base.items()}
    cfg["imu"].update(noise=False, thermal=False)
    for sec, kv in over.items():
        cfg[sec].update(kv)
    return parse_scenario(cfg)


def test_closed_form_gyrocompass_heading_through_scenario_api():
    scn = _ideal(run={"duration_s": 5400.0, "imu_rate_hz": 20.0}, imu={"gyro_bias_dph": [0.0, 0.01, 0.0]},
                 compensation={"variants": ["none", "ekf"]},
                 ekf={"initial_heading_sigma_deg": 1.0})
    s = run_scenario(scn).summary()
    # ZUPT filter: heading settles at ε_E / (Ω_ie cos L) = 2.98′ at 40° for 0.01 °/h
    assert abs(s["ekf"]["attitude_error_deg"]["yaw"]["final"]) * 60 == pytest.approx(2.98, rel=0.08)
    # free inertial with a perfect initial heading: an east bias tilts (Schuler) but barely turns heading
    assert abs(s["none"]["attitude_error_deg"]["yaw"]["rms"]) < 0.5 * abs(s["ekf"]["attitude_error_deg"]["yaw"]["rms"])


def test_closed_form_vertical_gyro_drift_through_scenario_api():
    scn = _ideal(run={"duration_s": 600.0, "imu_rate_hz": 20.0}, imu={"gyro_bias_dph": [0.0, 0.0, 0.1]},
                 aiding={"kind": "none"}, compensation={"variants": ["none"]})
    s = run_scenario(scn).summary()
    # heading error ε_D·t: 0.1 °/h for 10 min → 1.0′
    assert abs(s["none"]["attitude_error_deg"]["yaw"]["final"]) / ARCMIN * np.radians(1) == pytest.approx(1.0,
                                                                                                       rel=0.01)


@pytest.mark.parametrize("mutate, message", [
    (lambda c: c["run"].update(durration_s=1), r"unknown key run\.durration_s; did you mean run\.duration_s\?"),
    (lambda c: c.update(sitee=c.pop("site")), r"unknown section \[sitee\]; did you mean \[site\]\?"),
    (lambda c: c["run"].pop("imu_rate_hz"), r"missing required key run\.imu_rate_hz"),
    (lambda c: c["run"].update(duration_s="1h"), r"run\.duration_s must be a number, got '1h'"),
    (lambda c: c["imu"].update(noise=1), r"imu\.noise must be true/false"),
    (lambda c: c["site"].update(latitude_deg=95.0), r"site\.latitude_deg = 95\.0 is not a possible value"),
    (lambda c: c["run"].update(duration_s=-5.0), r"run\.duration_s = -5\.0 is not a possible value"),
    (lambda c: c["imu"].update(grade="consumer"), r"imu\.grade = 'consumer' is not a possible value"),
    (lambda c: c["compensation"].update(variants=["none", "kalman"]), r"compensation\.variants"),
    (lambda c: c["aiding"].update(kind="none"), r"need a filter but aiding\.kind = 'none'"),
    (lambda c: c["imu"].update(gyro_bias_dph=[1, 2]), r"imu\.gyro_bias_dph"),
    (lambda c: c.update(ekf={"initial_attitude": "truth"}),
     r"ekf\.initial_attitude = 'truth' is not a possible value; expected 'given' or 'aligned'"),
    # a knob of the simulator's own rules is not silently ignored by the user's path (the default)
    (lambda c: c.update(ekf={"bias_tau_s": 1e7}), r"ekf\.bias_tau_s set the simulator's own rules and apply to "
                                                   r"ekf\.tuning = 'scenario' only"),
])
def test_bad_scenarios_fail_before_running(mutate, message):
    cfg = {k: dict(v) for k, v in load_scenario(SCENARIO_DIR / "static_warmup_zupt.toml").cfg.items()}
    mutate(cfg)
    with pytest.raises(ScenarioError, match=message):
        parse_scenario(cfg)


def test_bad_toml_file(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text("[run\nduration_s = 1")
    with pytest.raises(ScenarioError, match="not valid TOML"):
        load_scenario(p)


def _small():
    return _ideal(run={"duration_s": 300.0, "imu_rate_hz": 10.0}, imu={"noise": True, "thermal": True},
                  calibration={"duration_s": 1800.0}, compensation={"variants": ["none", "rbf+ekf"]})


def test_campaign_local_equals_dask_localcluster():
    distributed = pytest.importorskip("dask.distributed")
    scn = _small()
    local = run_campaign(scn, 3, workers=2)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        remote = run_campaign(scn, 3, scheduler=client)
    assert local == remote
    assert [s["seed"] for s in local] == [1, 2, 3]
    assert local[0] != local[1]  # different seeds, different numbers
    agg = aggregate(local)
    yaw = [s["rbf+ekf"]["attitude_error_deg"]["yaw"]["rms"] for s in local]
    assert agg["rbf+ekf"]["attitude_error_deg"]["yaw"]["rms"] == pytest.approx(np.mean(yaw))
    assert agg["campaign"]["std"]["rbf+ekf"]["attitude_error_deg"]["yaw"]["rms"] == pytest.approx(np.std(yaw, ddof=1))


def test_simulate_cli_writes_outputs(tmp_path, capsys):
    scn_file = tmp_path / "s.toml"
    scn_file.write_text((SCENARIO_DIR / "free_inertial.toml").read_text().replace("duration_s = 3600.0",
                                                                                 "duration_s = 600.0")
                        .replace("imu_rate_hz = 100.0", "imu_rate_hz = 10.0"))
    out = tmp_path / "out"
    assert main(["simulate", str(scn_file), "-o", str(out), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s == json.loads((out / "summary.json").read_text())
    for f in ("series_none.csv", "series_rbf.csv", "thermal.csv", "attitude_errors.png", "gyro_bias.png",
              "temperature.png"):
        assert (out / f).stat().st_size > 0
    header = (out / "series_rbf.csv").read_text().splitlines()[0].split(",")
    assert header[:4] == ["t_s", "roll_err_deg", "pitch_err_deg", "yaw_err_deg"]
    rows = (out / "series_rbf.csv").read_text().splitlines()
    assert len(rows) == 1 + 600  # 1 Hz
    bad = tmp_path / "bad.toml"
    bad.write_text(scn_file.read_text().replace("[aiding]", "[aidng]"))
    assert main(["simulate", str(bad), "-o", str(out)]) == 2
    assert "did you mean [aiding]" in capsys.readouterr().err


def test_land_vehicle_with_position_fixes():
    s = run_scenario(load_scenario(SCENARIO_DIR / "land_vehicle_position.toml").shortened(imu_rate_hz=20)).summary()
    assert min(s["rbf"]["drift_reduction"].values()) >= 10.0
    assert _yaw_rms(s, "rbf") < _yaw_rms(s, "none") / 5
    assert 2 * _yaw_rms(s, "rbf+ekf") < _yaw_rms(s, "ekf")
    # position fixes bound the position error of the filter variants, not of free inertial
    pn = {v: s[v]["position_error_m"]["north"]["rms"] for v in s["variants"]}
    assert pn["rbf+ekf"] < 2.0 and pn["ekf"] < 2.0 and pn["none"] > 10 * pn["rbf+ekf"]


def test_thermal_chamber_needs_the_coil_lag_and_on_x_the_rate_input():
    """Through the chamber cycle the sensor on the housing leads the coil by τ·dT/dt. The fit measures the lag
    (360–390 s: the coil's 400 s behind the housing, less the sensor's 40 s) and the temperature-only model then
    reduces the y and z drift 344× and 56× (7.8× and 6.9× on the reading itself, the fit told no lag). What is left
    is the rate (Shupe) and gradient terms, which nearly cancel on y and z and add on x: there the rate input
    reduces the drift 33× against 2.3×. The heading follows: rbf+ekf's yaw is 1.7′ (9.0′ without the lag),
    rbf-rate+ekf's 0.56′ (2.9′), ekf's 137′."""
    scn = load_scenario(SCENARIO_DIR / "thermal_chamber.toml").shortened(duration_s=7200.0, calibration_s=14400.0,
                                                                          imu_rate_hz=10)
    res = run_scenario(scn)
    s = res.summary()
    assert 300.0 < s["rbf"]["temp_lag_s"] < 450.0
    rate_red, temp_red = s["rbf"]["rate_input"]["drift_reduction"], s["rbf"]["drift_reduction"]
    assert temp_red["y"] > 100 and temp_red["z"] > 30
    assert rate_red["x"] > 10 * temp_red["x"]
    assert 2 * _yaw_rms(s, "rbf-rate+ekf") < _yaw_rms(s, "rbf+ekf") < _yaw_rms(s, "ekf") / 50


def test_upside_down_unit_reads_small_roll_errors():
    """A unit mounted upside down (roll 180°) reads roll ≈ ±180°: the summary's Euler errors are wrapped, so
    they are the ZUPT-observed tilt errors (the b/g floor, inside the filter's 3σ), not 360°."""
    scn = load_scenario(SCENARIO_DIR / "static_warmup_zupt.toml").shortened(duration_s=600.0, calibration_s=1800.0,
                                                                            imu_rate_hz=20.0)
    cfg = {k: dict(v) for k, v in scn.cfg.items()}
    cfg["trajectory"].update(roll_deg=180.0, heading_deg=-170.0)
    cfg["compensation"]["variants"] = ["rbf+ekf"]
    res = run_scenario(parse_scenario(cfg))
    s = res.summary()["rbf+ekf"]["attitude_error_deg"]
    sig = np.degrees(res.variants["rbf+ekf"].solution.sigma_rpy())[-1]
    for i, a in enumerate(("roll", "pitch")):
        assert abs(s[a]["final"]) < 3 * sig[i], (a, s[a], sig)
        assert s[a]["rms"] * 60 < 0.5
    with pytest.raises(ScenarioError, match=r"trajectory.roll_deg = 190.0 is not a possible value; expected −180…180°"):
        cfg["trajectory"]["roll_deg"] = 190.0
        parse_scenario(cfg)


def test_thermal_off_means_the_bench_unit_has_no_thermal_law_either():
    """``imu.thermal = false`` switches the thermal law off for the unit — on the bench too: the model fitted
    there then predicts (almost) no drift, and the filter that trusts it stays consistent. (The bench unit
    used to keep its thermal law: the model then added a 0.5 °/h drift the test unit did not have, and
    rbf+ekf's bias error was 13–32 σ.)"""
    scn = load_scenario(SCENARIO_DIR / "land_vehicle_gnss.toml").shortened(duration_s=1800.0, calibration_s=3600.0,
                                                                           imu_rate_hz=10.0)
    cfg = {k: dict(v) for k, v in scn.cfg.items()}
    cfg["imu"]["thermal"] = False
    cfg["compensation"]["variants"] = ["rbf+ekf"]
    res = run_scenario(parse_scenario(cfg))
    z = res.summary()["rbf+ekf"]["consistency"]["nees_gyro_bias"]["rms_error_over_sigma"]
    assert max(z.values()) < 1.5, z
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the test run may leave the bench's range: clamped, flagged
        f = res.rbf["model"].predict(res.thermal["sensor_c"], gyro_unit="deg/h")
    assert np.all(np.ptp(f, axis=0) < 0.05), np.ptp(f, axis=0)  # with the thermal law: 0.5 °/h


def test_campaign_aggregates_the_numbers_every_run_has():
    """A run whose field run was refused has no recalibration block: the campaign means what all runs have
    (it raised KeyError)."""
    a = {"seed": 1, "rbf": {"drift_reduction": {"x": 4.0}, "recalibration": {"bench": {"duration_s": 7200.0}}}}
    b = {"seed": 2, "rbf": {"drift_reduction": {"x": 2.0}, "recalibration": None}}
    out = aggregate([a, b])
    assert out["rbf"] == {"drift_reduction": {"x": 3.0}}
    assert out["campaign"]["min"]["rbf"]["drift_reduction"]["x"] == 2.0 and out["campaign"]["seeds"] == [1, 2]


@pytest.mark.parametrize("key, value", [("imu.gyro_arw_dpsh", "1e12"), ("imu.accel_bias_ug", "[1e15, 0, 0]"),
                                        ("imu.gyro_turn_on_dph", "1e30"), ("imu.gyro_k1_dph_per_c", "[-1e9, 0, 0]"),
                                        # a sweep of 29 keys at 8 values (232 runs of simulate --set) found these:
                                        # a zero correlation time divided by zero in the error model; a 1 GW unit
                                        # was refused by the fit as "the unit moves"; a chamber to 1e300 °C
                                        ("imu.gyro_bias_instability_tau_s", "0"), ("thermal.power_w", "1e9"),
                                        ("thermal.high_c", "1e300"), ("thermal.ramp_cpm", "1e-300"),
                                        ("thermal.housing_to_ambient_kpw", "1e300"), ("thermal.soak_s", "1e300")])
def test_an_impossible_unit_is_refused_naming_the_key(key, value):
    """Absurd error-model values (a unit mistake) are refused at parse time, naming the key and the bound."""
    from sim.scenario import ScenarioError, load_scenario, with_overrides

    scn = load_scenario(SCENARIO_DIR / "static_warmup_zupt.toml")
    with pytest.raises(ScenarioError, match=re.escape(key) + r".*not a possible value.*(≤|…)"):
        with_overrides(scn, [f"{key}={value}"])


def test_aiding_faster_than_the_imu_is_refused():
    """aiding.rate_hz = 1e300 passed the 'IMU rate a multiple of the aiding rate' check (1e-299 rounds to 0) and
    ended in a ZeroDivisionError while writing the records."""
    from sim.scenario import ScenarioError, load_scenario, with_overrides

    scn = load_scenario(SCENARIO_DIR / "static_warmup_zupt.toml")
    for rate in ("1e300", "200.0"):
        with pytest.raises(ScenarioError, match=r"aiding.rate_hz = .* is above run.imu_rate_hz"):
            with_overrides(scn, [f"aiding.rate_hz={rate}", "run.imu_rate_hz=100.0"])


def test_a_scenario_file_s_encoding_is_named(tmp_path):
    from sim.scenario import ScenarioError, load_scenario

    text = (SCENARIO_DIR / "static_warmup_zupt.toml").read_text(encoding="utf-8")
    p = tmp_path / "bom.toml"
    p.write_bytes(b"\xef\xbb\xbf" + text.encode("utf-8"))
    assert load_scenario(p)["run"]["duration_s"] == load_scenario(SCENARIO_DIR / "static_warmup_zupt.toml")[
        "run"]["duration_s"]
    p = tmp_path / "latin1.toml"
    p.write_bytes(("# caf\u00e9 au lait\n" + text).encode("latin-1"))
    with pytest.raises(ScenarioError, match="not UTF-8 .*byte 0xe9 on line 1.*Latin-1"):
        load_scenario(p)


def test_set_may_give_a_key_the_file_lacks(tmp_path):
    """--set applies before the validation: a required key the file lacks can come from the command line."""
    text = (SCENARIO_DIR / "static_warmup_zupt.toml").read_text(encoding="utf-8")
    p = tmp_path / "s.toml"
    p.write_text(text.replace("imu_rate_hz = 100.0\n", ""), encoding="utf-8")
    with pytest.raises(ScenarioError, match="missing required key run.imu_rate_hz"):
        load_scenario(p)
    scn = load_scenario(p, ["run.imu_rate_hz=20"])
    assert scn["run"]["imu_rate_hz"] == 20.0 and scn.name == "s.toml (with --set)"
    with pytest.raises(ScenarioError, match="unknown section \\[rnu\\]; did you mean \\[run\\]"):
        load_scenario(p, ["rnu.imu_rate_hz=20"])


def test_the_guides_thermal_ranges_are_the_schemas():
    """docs/guide.md's [thermal] table says what the parser accepts: each row's last column is THERMAL_RANGES."""
    from pathlib import Path

    from sim.config import THERMAL_KEYS, THERMAL_RANGES

    rows = {r.split("`")[1]: r for r in (Path(__file__).parents[1] / "docs" / "guide.md").read_text().splitlines()
            if r.startswith("| `") and r.split("`")[1] in THERMAL_KEYS}
    assert set(rows) == set(THERMAL_KEYS)
    for k, r in rows.items():
        said = [float(x) for x in r.rstrip(" |").rsplit("|", 1)[1].split("…")]
        assert said == list(THERMAL_RANGES[k][:2]), r
