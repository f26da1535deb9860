"""The model's input-temperature lag: the coil behind its sensor, measured at fit (``fit --temp-lag-s``)."""

import json
import subprocess
import sys
import warnings

import numpy as np
import pytest

from insthermal import ExtrapolationWarning, ThermalBiasModel
from insthermal.records import ThermalRecord, lagged_temperature
from insthermal.residual import choose_temp_lag
from insthermal.units import DPH_TO_RPS

COIL_LAG_S = 400.0


def _chamber_temperature(t, ramp_cpm=1.0, soak_s=1800.0, lo=-20.0, hi=60.0, start=20.0):
    """Sensor reading of a ramp/soak chamber cycle: up to ``hi``, soak, down to ``lo``, soak, up again."""
    legs = [(start, hi), (hi, hi), (hi, lo), (lo, lo), (lo, hi)]
    T = np.full(t.size, np.nan)
    t0 = 0.0
    for a, b in legs:
        dur = soak_s if a == b else abs(b - a) / (ramp_cpm / 60.0)
        m = (t >= t0) & (t < t0 + dur)
        T[m] = a + (b - a) * (t[m] - t0) / dur
        t0 += dur
    T[np.isnan(T)] = hi
    return T


def _record(t, T, seed, lag_s=COIL_LAG_S, noise_dph=0.002, name="run"):
    """A gyro whose thermal bias is a curve of the coil temperature (the reading through ``lag_s``)."""
    Tc = lagged_temperature(t, T, lag_s)
    d = Tc - 20.0
    b_dph = np.column_stack([0.03 * d - 6e-4 * d**2, -0.028 * d - 3e-4 * d**2, 0.04 * d + 4e-4 * d**2])
    rng = np.random.default_rng(seed)
    gyro = (b_dph + noise_dph * rng.standard_normal(b_dph.shape)) * DPH_TO_RPS
    return ThermalRecord(t, T, gyro, name=name)


def test_the_lag_is_exact_on_a_ramp_at_any_sampling():
    """On a ramp of slope s the lag's offset is τ·s·(1 − e^(−t/τ)); a reading linear between samples gives the
    same lagged temperature however it is sampled; a zero lag is the reading itself."""
    t = np.arange(0.0, 5000.0, 1.0)
    T = 20.0 + 0.01 * t
    y = lagged_temperature(t, T, 300.0)
    assert T - y == pytest.approx(0.01 * 300.0 * (1.0 - np.exp(-t / 300.0)), abs=1e-9)
    t2 = np.unique(np.r_[t[::7], t[3::11], t[-1]])
    assert lagged_temperature(t2, np.interp(t2, t, T), 300.0) == pytest.approx(np.interp(t2, t, y), abs=1e-9)
    assert np.array_equal(lagged_temperature(t, T, 0.0), T)
    for bad in (-1.0, float("nan"), "10", True):
        with pytest.raises(ValueError, match="temp_lag_s"):
            lagged_temperature(t, T, bad)
    with pytest.raises(ValueError, match="strictly increasing"):
        lagged_temperature(t[::-1], T, 10.0)


def test_fit_finds_the_coil_lag_and_removes_the_misfit_it_leaves():
    """A 4 h chamber cycle whose bias follows the coil (400 s behind the sensor): the held-out comparison picks a
    lag within 15 % of it, the model's held-out misfit drops ≥ 5× on every axis against the reading's own model,
    and on a second run at half the ramp rate (another lead of the sensor) the prediction errs ≥ 5× less."""
    t = np.arange(0.0, 14400.0, 1.0)
    rec = _record(t, _chamber_temperature(t), seed=1)
    kw = dict(method="ols", rho=0.001, affine=True)
    plain = ThermalBiasModel(**kw).fit(rec)
    lagged = choose_temp_lag(ThermalBiasModel(**kw), rec)
    assert lagged.temp_lag_s == pytest.approx(COIL_LAG_S, rel=0.15), lagged.provenance_["temp_lag"]
    cv0, cv1 = np.array(plain.residual_["cv_rms_dph"]), np.array(lagged.residual_["cv_rms_dph"])
    assert np.all(cv1 < cv0 / 5), (cv0, cv1)
    # the calibrated range is that of the input temperature: inside the reading's
    Tin = lagged_temperature(t, rec.temp_c, lagged.temp_lag_s)
    assert lagged.x_lo_[0] == pytest.approx(Tin.min()) and lagged.x_hi_[0] == pytest.approx(Tin.max())
    t2 = np.arange(0.0, 14400.0, 1.0)
    other = _record(t2, _chamber_temperature(t2, ramp_cpm=0.5, lo=0.0, hi=50.0), seed=2, noise_dph=0.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ExtrapolationWarning)
        e = [other.gyro - m.predict(other.temp_c, other.t_s) for m in (plain, lagged)]
    rms = [np.sqrt(np.mean((x - x.mean(axis=0)) ** 2, axis=0)) / DPH_TO_RPS for x in e]
    assert np.all(rms[1] < rms[0] / 5), rms


def test_a_warm_up_without_lag_keeps_the_reading():
    """A bias that follows the reading itself, through a warm-up and a cooling: no lag beats none by the tenth
    asked, so the model keeps the paper's f(T)."""
    t = np.arange(0.0, 14400.0, 1.0)
    T = 20.0 + 15.0 * (1 - np.exp(-t / 1200.0)) - 10.0 * (t > 7200) * (1 - np.exp(-(t - 7200) / 900.0))
    rec = _record(t, T, seed=3, lag_s=0.0)
    m = choose_temp_lag(ThermalBiasModel(), rec)
    assert m.temp_lag_s == 0.0
    assert min(m.provenance_["temp_lag"]["score"][1:]) > 0.9


def test_a_lagged_model_round_trips_and_asks_for_time(tmp_path):
    """Save → load keeps the lag and every prediction bit for bit; a prediction needs the time stamps (the lag
    runs in time) and says so; pieces of a record predicted from its input temperature equal the whole; a model
    file from before the lag existed reads as no lag; a bad lag is refused by name."""
    t = np.arange(0.0, 7200.0, 1.0)
    rec = _record(t, _chamber_temperature(t), seed=4)
    m = ThermalBiasModel(temp_lag_s=400.0).fit(rec)
    p = tmp_path / "m.json"
    m.save(p)
    back = ThermalBiasModel.load(p)
    assert back.temp_lag_s == 400.0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ExtrapolationWarning)
        whole = m.predict(rec.temp_c, rec.t_s)
        assert np.array_equal(back.predict(rec.temp_c, rec.t_s), whole)
        Tin = m.input_temperature(rec.t_s, rec.temp_c)
        parts = np.vstack([m.predict(Tin[a:a + 1000], rec.t_s[a:a + 1000], lagged=True)
                           for a in range(0, t.size, 1000)])
    assert np.array_equal(parts, whole)
    with pytest.raises(ValueError, match="lags its temperature input by 400 s: pass `t_s`"):
        m.predict(rec.temp_c)
    d = json.loads(p.read_text())
    del d["params"]["temp_lag_s"]
    p.write_text(json.dumps(d))
    assert ThermalBiasModel.load(p).temp_lag_s == 0.0
    d["params"]["temp_lag_s"] = -5
    p.write_text(json.dumps(d))
    with pytest.raises(ValueError, match="temp_lag_s"):
        ThermalBiasModel.load(p)


def test_cli_fit_takes_the_lag(tmp_path):
    """``insthermal fit --temp-lag-s auto`` prints the lags it compared and writes the chosen one; a lag that
    is no number is refused by name, before anything is written."""
    t = np.arange(0.0, 14400.0, 1.0)
    rec = _record(t, _chamber_temperature(t), seed=5)
    csv = tmp_path / "cal.csv"
    np.savetxt(csv, np.column_stack([rec.t_s, rec.temp_c, rec.gyro]), delimiter=",",
               header="time_s,temperature_c,gyro_x,gyro_y,gyro_z", comments="")
    run = lambda *a: subprocess.run([sys.executable, "-m", "insthermal", "fit", str(csv), "--gyro-unit", "rad/s",
                                     *a], capture_output=True, text=True)
    out = run("-o", str(tmp_path / "m.json"), "--method", "ols", "--rho", "0.001", "--affine", "--temp-lag-s", "auto")
    assert out.returncode == 0, out.stderr
    m = ThermalBiasModel.load(tmp_path / "m.json")
    assert m.temp_lag_s == pytest.approx(COIL_LAG_S, rel=0.15)
    assert f"chosen {m.temp_lag_s:g} s" in out.stdout and "through a" in out.stdout
    bad = run("-o", str(tmp_path / "n.json"), "--temp-lag-s", "slow")
    assert bad.returncode != 0 and "--temp-lag-s must be a number of seconds" in bad.stderr
    assert not (tmp_path / "n.json").exists()


def test_the_scenario_key_takes_a_number_or_auto_and_says_what_else_is_wrong():
    """``[compensation] temp_lag_s``: seconds ≥ 0 or "auto" (the fit's --temp-lag-s); anything else is refused by
    name, and the fit line of ``commands.txt`` carries what was given."""
    from sim.campaign import _fit_line
    from sim.config import ScenarioError
    from sim.scenario import SCENARIO_DIR, load_scenario, with_overrides

    scn = load_scenario(SCENARIO_DIR / "thermal_chamber.toml")
    assert scn["compensation"]["temp_lag_s"] == "auto" and "--temp-lag-s auto" in _fit_line(scn, "rbf")
    assert "--temp-lag-s 300.0" in _fit_line(with_overrides(scn, ["compensation.temp_lag_s=300"]), "rbf")
    assert "--temp-lag-s" not in _fit_line(with_overrides(scn, ["compensation.temp_lag_s=0"]), "rbf")
    for bad in ("'slow'", "-1", "true"):
        with pytest.raises(ScenarioError, match=r"compensation\.temp_lag_s"):
            with_overrides(scn, [f"compensation.temp_lag_s={bad}"])


def test_recalibration_keeps_the_bench_models_lag():
    """A field run's smoothed biases come in the model's input temperature (navigate lags the record first): the
    recalibrated curve is fitted on them as they are and keeps the bench model's lag, and it follows the field's
    curve where the run went (a 0.3 °/h tilt over 20 °C here, taken to a tenth or better)."""
    from insthermal.recalibrate import FieldSamples, recalibrate

    t = np.arange(0.0, 14400.0, 1.0)
    bench = ThermalBiasModel(temp_lag_s=300.0).fit(_record(t, _chamber_temperature(t), seed=6, lag_s=300.0))
    tf = np.arange(0.0, 7200.0, 10.0)
    T_in = np.linspace(10.0, 30.0, tf.size)
    tilt = 0.3 * DPH_TO_RPS * (T_in - 20.0) / 20.0
    b = bench.predict(T_in, lagged=True) + tilt[:, None]
    fs = FieldSamples(tf, T_in, np.gradient(T_in, tf), b, np.full(b.shape, 0.002 * DPH_TO_RPS), name="field")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        new = recalibrate(bench, [fs])
    assert new.temp_lag_s == 300.0
    inside = slice(10, -10)
    err_new = np.abs(new.predict(T_in, lagged=True) - b)[inside].max(axis=0)
    err_old = np.abs(bench.predict(T_in, lagged=True) - b)[inside].max(axis=0)
    assert np.all(err_new < err_old / 10), (err_new / DPH_TO_RPS, err_old / DPH_TO_RPS)
