import json
import warnings

import numpy as np
import pytest

from insthermal import ExtrapolationWarning, ThermalBiasModel
from insthermal.metrics import drift_reduction
from sim.lab import synthetic_record


def _reduction(model, rec):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ExtrapolationWarning)
        comp = model.compensate(rec.gyro, rec.temp_c, rec.t_s)
    return drift_reduction(rec.t_s, rec.gyro, comp, 60.0)


def test_paper_reproduction_uniform(paper_runs):
    train, test = paper_runs
    m = ThermalBiasModel().fit(train.record)  # paper defaults: uniform, 4 centres, T input, 1 s
    assert all(n.centers_.shape == (4, 1) for n in m.nets_)
    assert np.all(m.train_nmse_ < 1e-3), m.train_nmse_
    red = _reduction(m, test.record)
    assert np.all(red >= 10.0), red


def test_paper_reproduction_ols_few_centres(paper_runs):
    train, test = paper_runs
    m = ThermalBiasModel(method="ols", rho=1e-3, max_centers=20).fit(train.record)
    n = [net.centers_.shape[0] for net in m.nets_]
    assert max(n) <= 12, n  # few centres out of 150 candidates
    assert np.all(m.train_nmse_ < 1e-3)
    assert np.all(_reduction(m, test.record) >= 10.0)


def test_compensation_keeps_earth_rate_by_default(paper_runs):
    train, _ = paper_runs
    m = ThermalBiasModel().fit(train.record)
    r = train.record
    comp = m.compensate(r.gyro, r.temp_c)
    # drift relative to the run mean is removed; the constant part (earth rate + turn-on bias) stays
    np.testing.assert_allclose(comp.mean(axis=0), r.gyro.mean(axis=0), atol=1e-12)


def test_reference_rate_target(paper_runs):
    train, _ = paper_runs
    r = train.record
    m = ThermalBiasModel().fit(r, reference_rate=train.earth_rate_b)
    comp = m.compensate(r.gyro, r.temp_c)
    # with the true rate known, the whole bias (turn-on included) is modelled: what is left is earth rate
    truth_const = train.truth.gyro_bias.mean(axis=0)
    np.testing.assert_allclose(comp.mean(axis=0), train.earth_rate_b, atol=0.02 * np.abs(truth_const).max())


def test_json_roundtrip_is_bit_exact(tmp_path, paper_runs):
    train, test = paper_runs
    for kw in ({}, {"method": "ols", "rho": 1e-3}, {"inputs": "temperature+rate", "affine": True}):
        m = ThermalBiasModel(**kw).fit(train.record)
        p = tmp_path / "m.json"
        m.save(p)
        m2 = ThermalBiasModel.load(p)
        r = test.record
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ExtrapolationWarning)
            a, b = m.predict(r.temp_c, r.t_s), m2.predict(r.temp_c, r.t_s)
        assert np.array_equal(a, b)
        assert json.loads(p.read_text())["format_version"] == 1


def test_extrapolation_warns_and_flags(paper_runs):
    train, _ = paper_runs
    m = ThermalBiasModel().fit(train.record)
    lo, hi = m.x_lo_[0], m.x_hi_[0]
    T = np.array([lo, (lo + hi) / 2, hi + 5.0])
    with pytest.warns(ExtrapolationWarning, match="1 of 3 samples outside the calibrated range"):
        b, flags = m.predict(T, return_extrapolated=True)
    assert flags.tolist() == [False, False, True]
    # clamp: the bias is held at the range edge
    with pytest.warns(ExtrapolationWarning):
        np.testing.assert_array_equal(m.predict(np.array([hi + 5.0])), m.predict(np.array([hi])))


def test_model_bad_input(tmp_path, paper_runs):
    train, _ = paper_runs
    r = train.record
    flat = synthetic_record("constant", 20.0, 600.0, 10.0, noise=False, thermal=True)
    flat_rec = flat.record.__class__(flat.record.t_s, np.full(len(flat.record), 21.0), flat.record.gyro)
    with pytest.raises(ValueError, match="temperature is constant"):
        ThermalBiasModel().fit(flat_rec)
    with pytest.raises(ValueError, match="fewer than"):
        ThermalBiasModel(n_centers=4).fit(r.trim(until_s=3.0))
    with pytest.raises(RuntimeError, match="not fitted"):
        ThermalBiasModel().predict([20.0])
    with pytest.raises(ValueError, match="inputs"):
        ThermalBiasModel(inputs="humidity").fit(r)
    m = ThermalBiasModel().fit(r)
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(ValueError, match="not valid JSON"):
        ThermalBiasModel.load(bad)
    d = m.to_dict()
    d["format_version"] = 99
    bad.write_text(json.dumps(d))
    with pytest.raises(ValueError, match="unsupported format_version 99"):
        ThermalBiasModel.load(bad)
    d = m.to_dict()
    d["axes"][1]["network"]["weights"] = d["axes"][1]["network"]["weights"][:2]
    bad.write_text(json.dumps(d))
    with pytest.raises(ValueError, match="axis 1.*inconsistent shapes"):
        ThermalBiasModel.load(bad)
    with pytest.raises(ValueError, match="gyro"):
        m.compensate(np.zeros((3, 5)), np.zeros(5))
