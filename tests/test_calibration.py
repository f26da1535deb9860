"""Calibration from lab records built to be hard (issue: robust ingest, extrapolation, selection)."""

import json
import warnings

import numpy as np
import pytest

from insthermal import ExtrapolationWarning, ThermalBiasModel
from insthermal.cli import main
from insthermal.metrics import drift_reduction
from insthermal.records import RecordWarning, ThermalRecord, read_record_csv, write_record_csv
from insthermal.selection import DEFAULT_FAMILIES, SelectedModel, load_model, select_model
from insthermal.units import DPH_TO_RPS
from sim.lab import synthetic_record


def _red(m, r):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ExtrapolationWarning)
        return drift_reduction(r.t_s, r.gyro, m.compensate(r.gyro, r.temp_c, r.t_s), 60.0)


def _gmean(a):
    return float(np.exp(np.mean(np.log(a))))


@pytest.fixture(scope="module")
def two_warmups():
    return [synthetic_record("warmup", a, 7200, 10, grade="navigation", seed=s).record for a, s in ((20, 1), (22, 2))]


def test_test_run_beyond_the_calibrated_range(two_warmups):
    sel = select_model(two_warmups)
    r = synthetic_record("warmup", 25.0, 7200, 10, grade="navigation", seed=3).record
    hi = max(rec.temp_c.max() for rec in two_warmups)
    assert r.temp_c.max() > hi + 2.5  # leaves the range by several °C
    with pytest.warns(ExtrapolationWarning):
        _, flags = sel.predict(r.temp_c, r.t_s, return_extrapolated=True)
    lo = min(rec.temp_c.min() for rec in two_warmups)
    out_T = (r.temp_c > hi) | (r.temp_c < lo)
    assert np.all(flags[out_T])  # every sample beyond the temperature range is flagged
    if flags.sum() > out_T.sum():  # the rest: outside the temperature-rate range of an axis that uses it
        assert any("+rate" in v["family"] for v in sel.report["axes"].values())
    red = _red(sel, r)
    plain = ThermalBiasModel(extrapolation="network").fit(two_warmups)  # a Gaussian network decays to w0 outside
    assert np.all(red > 2.0), red
    assert _gmean(red) > 1.3 * _gmean(_red(plain, r))


def test_axis_whose_drift_changes_sign_is_not_compensated():
    labs = [synthetic_record("warmup", a, 7200, 2, grade="navigation", seed=s) for a, s in ((20, 1), (21, 2), (22, 3))]
    recs = []
    for i, lab in enumerate(labs):
        g = lab.record.gyro.copy()
        if i == 1:  # the y drift runs the other way in the second run
            g[:, 1] -= 2.0 * lab.truth.gyro_thermal[:, 1]
        recs.append(ThermalRecord(lab.record.t_s, lab.record.temp_c, g, name=f"run{i}"))
    sel = select_model(recs)
    axes = sel.report["axes"]
    assert not axes["y"]["compensated"] and "does not repeat" in axes["y"]["why"]
    assert axes["x"]["compensated"] and axes["z"]["compensated"]
    assert sel.models[1] is None
    r = labs[0].record
    np.testing.assert_array_equal(sel.predict(r.temp_c, r.t_s)[:, 1], 0.0)


def test_hysteresis_needs_the_rate_input():
    """Two 4 h chamber cycles (one heating and one cooling ramp each, at 1 °C/min): the selection takes the rate
    input on at least two axes, and on a third cycle it reduces the drift 1.5× more than the temperature-only
    families and by more than 8× (measured 17 / 38 / 49× against 4.4 / 6.6 / 5.9×; 8 h cycles gave 10 / 26 / 29×
    against 3.6 / 5.6 / 5.1× at twice the time)."""
    ch = [synthetic_record("chamber", 20, 14400, 1, grade="navigation", seed=s).record for s in (11, 12)]
    test = synthetic_record("chamber", 20, 14400, 1, grade="navigation", seed=13).record
    sel = select_model(ch)
    assert sum("+rate" in v["family"] for v in sel.report["axes"].values()) >= 2
    temp_only = select_model(ch, families=[f for f in DEFAULT_FAMILIES if f["inputs"] == "temperature"])
    a, b = _red(sel, test), _red(temp_only, test)
    assert np.all(a > 1.5 * b), (a, b)
    assert np.all(a > 8.0)


def test_spikes_robust_fit():
    cal = synthetic_record("warmup", 20, 7200, 10, grade="navigation", seed=21).record
    rng = np.random.default_rng(0)
    g = cal.gyro.copy()
    idx = rng.choice(len(g), len(g) // 500, replace=False)
    g[idx] += rng.choice([-1, 1], (idx.size, 1)) * 300 * DPH_TO_RPS  # someone touched the unit
    spiky = ThermalRecord(cal.t_s, cal.temp_c, g)
    test = synthetic_record("warmup", 20.5, 7200, 10, grade="navigation", seed=22).record
    clean = _red(ThermalBiasModel().fit(cal), test)
    plain = _red(ThermalBiasModel().fit(spiky), test)
    robust_m = ThermalBiasModel(robust="huber").fit(spiky)
    robust = _red(robust_m, test)
    median = _red(ThermalBiasModel(median_window=5).fit(spiky), test)
    assert np.all(robust > 0.9 * clean) and np.all(median > 0.9 * clean)
    assert np.all(plain < 0.8 * clean)  # the spikes do harm without the robust options
    assert np.all(robust_m.downweighted_ > 0)


def test_gaps_are_reported_and_fitted_around(tmp_path):
    lab = synthetic_record("warmup", 20.0, 7200, 10, grade="paper", seed=4)
    r = lab.record
    keep = ~(((r.t_s > 1500) & (r.t_s < 2100)) | ((r.t_s > 4000) & (r.t_s < 4300)))
    p = tmp_path / "gappy.csv"
    rg = r.select(keep)
    write_record_csv(p, ThermalRecord(rg.t_s, rg.temp_c, rg.gyro, gyro_unit="deg/h"))
    with pytest.warns(RecordWarning, match=r"2 gap\(s\) in time_s \(1500\.\d+–2100\.\d+ s, 4000\.\d+–4300\.\d+ s\)"):
        rec = read_record_csv(p)
    m = ThermalBiasModel().fit(rec)
    assert np.all(m.train_nmse_ < 1e-3)
    test = synthetic_record("warmup", 19.0, 7200, 10, grade="paper", seed=5).record
    assert np.all(_red(m, test) >= 10.0)


def test_10hz_gyro_with_1hz_temperature_matches_100hz():
    a10 = synthetic_record("warmup", 20.0, 7200, 10, grade="paper", seed=6).record
    # the logger holds the 1 Hz temperature between updates
    assert np.mean(np.diff(a10.temp_c) == 0) > 0.85
    m10 = ThermalBiasModel().fit(a10)
    m100 = ThermalBiasModel().fit(synthetic_record("warmup", 20.0, 7200, 100, grade="paper", seed=6).record)
    test = synthetic_record("warmup", 19.0, 7200, 10, grade="paper", seed=7).record
    assert np.all(m10.train_nmse_ < 1e-3)
    r10, r100 = _red(m10, test), _red(m100, test)
    assert np.all(r10 >= 10.0) and np.all(r10 > 0.7 * r100)


def test_cli_select_auto_two_runs_evaluate_third(tmp_path, two_warmups, capsys):
    paths = []
    for i, rec in enumerate(two_warmups + [synthetic_record("warmup", 23.0, 7200, 10, grade="navigation",
                                                            seed=9).record]):
        p = tmp_path / f"run{i}.csv"
        write_record_csv(p, ThermalRecord(rec.t_s, rec.temp_c, rec.gyro, gyro_unit="mdeg/s"))
        paths.append(p)
    model = tmp_path / "auto.json"
    assert main(["fit", str(paths[0]), str(paths[1]), "-o", str(model), "--select", "auto",
                 "--gyro-unit", "mdeg/s"]) == 0
    out = capsys.readouterr().out
    assert "leave-one-run-out" in out
    assert all(f"  {ax}: " in out for ax in "xyz")
    # what each axis's fit measured of its own error, which the filter is told (as for one model)
    assert "held-out residual (leave-one-run-out" in out and "calibration ambients" in out
    assert isinstance(load_model(model), SelectedModel)
    assert main(["evaluate", str(paths[2]), "-m", str(model), "--json", "--gyro-unit", "mdeg/s"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["extrapolated_samples"] > 0
    assert rep["model_residual"]["cv_rms_dph"] == load_model(model).residual_["cv_rms_dph"]
    # an axis the file leaves without a model measured nothing: null in the JSON, "–" on the console
    d = json.loads(model.read_text())
    d["axes"][2] = None
    (tmp_path / "xy.json").write_text(json.dumps(d))
    assert main(["evaluate", str(paths[2]), "-m", str(tmp_path / "xy.json"), "--json", "--gyro-unit", "mdeg/s"]) == 0
    rep2 = json.loads(capsys.readouterr().out, parse_constant=lambda c: pytest.fail(f"{c} in the JSON"))
    assert rep2["model_residual"]["cv_rms_dph"][2] is None and rep2["model_residual"]["cv_rms_dph"][0] > 0
    assert main(["evaluate", str(paths[2]), "-m", str(tmp_path / "xy.json"), "--gyro-unit", "mdeg/s"]) == 0
    assert "/–, noise" in capsys.readouterr().out
    for ax in "xyz":
        v = rep["axes"][ax]
        assert v["drift_std_after_dph"] < v["drift_std_before_dph"]  # no harm
    assert main(["fit", str(paths[0]), "-o", str(model), "--gyro-unit", "furlong/s"]) == 2
    assert "unknown gyro unit" in capsys.readouterr().err
    assert main(["fit", str(paths[0]), "-o", str(model), "--select", "auto", "--centers", "6"]) == 2
    assert "--centers cannot be combined with --select auto" in capsys.readouterr().err
