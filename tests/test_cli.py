import csv
import json

import numpy as np
import pytest

from insthermal.cli import main
from insthermal.records import write_record_csv
from insthermal.units import DPH_TO_RPS


@pytest.fixture(scope="module")
def csvs(tmp_path_factory, paper_runs):
    d = tmp_path_factory.mktemp("cli")
    train, test = paper_runs
    paths = []
    for name, lab in (("train", train), ("test", test)):
        r = lab.record.select(np.arange(len(lab.record)) % 10 == 0)  # 10 Hz is plenty for the CLI path
        r = r.__class__(r.t_s, r.temp_c, r.gyro, name=name, gyro_unit="deg/h",
                        columns=r.columns + ("run",), extra={"run": np.full(len(r), name, dtype=object)})
        p = d / f"{name}.csv"
        write_record_csv(p, r)
        paths.append(p)
    return d, paths


def test_fit_compensate_evaluate(csvs, capsys):
    d, (train, test) = csvs
    model = d / "m.json"
    assert main(["fit", str(train), "-o", str(model)]) == 0
    assert "train NMSE" in capsys.readouterr().out
    out = d / "comp.csv"
    assert main(["compensate", str(test), "-m", str(model), "-o", str(out)]) == 0
    with open(out) as fh:
        rows = list(csv.DictReader(fh))
    with open(test) as fh:
        orig = list(csv.DictReader(fh))
    assert len(rows) == len(orig)
    assert list(rows[0].keys()) == list(orig[0].keys()) + ["bias_x", "bias_y", "bias_z", "extrapolated"]
    assert rows[0]["run"] == "test"
    # compensated = raw − bias, in the file's unit (deg/h)
    g = np.array([[float(r[f"gyro_{a}"]) for a in "xyz"] for r in rows])
    g0 = np.array([[float(r[f"gyro_{a}"]) for a in "xyz"] for r in orig])
    b = np.array([[float(r[f"bias_{a}"]) for a in "xyz"] for r in rows])
    np.testing.assert_allclose(g, g0 - b, atol=1e-9)
    assert set(r["extrapolated"] for r in rows) <= {"0", "1"}
    capsys.readouterr()
    assert main(["evaluate", str(test), "-m", str(model), "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    for ax in "xyz":
        assert rep["axes"][ax]["reduction"] >= 10.0
        assert rep["axes"][ax]["drift_std_before_dph"] > 10 * rep["axes"][ax]["drift_std_after_dph"]


def test_fit_ols_and_units(csvs, capsys, tmp_path):
    d, (train, _) = csvs
    m = tmp_path / "ols.json"
    assert main(["fit", str(train), "-o", str(m), "--method", "ols", "--rho", "0.001"]) == 0
    # the same file read as rad/s gives a model whose bias is 1/DPH_TO_RPS larger
    m2 = tmp_path / "rad.json"
    assert main(["fit", str(train), "-o", str(m2), "--gyro-unit", "rad/s"]) == 0
    m3 = tmp_path / "dph.json"
    assert main(["fit", str(train), "-o", str(m3)]) == 0
    a = json.loads(m2.read_text())["normalisation"]["y_half"]
    b = json.loads(m3.read_text())["normalisation"]["y_half"]
    np.testing.assert_allclose(np.array(a) * DPH_TO_RPS, b, rtol=1e-12)


def test_cli_errors_are_one_line_exit_2(csvs, capsys, tmp_path):
    d, (train, test) = csvs
    assert main(["fit", str(train), "-o", str(tmp_path / "x.json"), "--gyro-unit", "rpm"]) == 2
    assert "unknown gyro unit 'rpm'" in capsys.readouterr().err
    bad = tmp_path / "bad.json"
    bad.write_text('{"kind": "something else"}')
    assert main(["evaluate", str(test), "-m", str(bad)]) == 2
    assert "not an insthermal model" in capsys.readouterr().err
    assert main(["fit", str(tmp_path / "missing.csv"), "-o", str(bad)]) == 2
    assert "No such file" in capsys.readouterr().err
