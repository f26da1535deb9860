"""Unit paths (issue #13): every gyro and temperature unit, lab files with their own column names."""

import json

import numpy as np
import pytest

from insthermal.cli import main
from insthermal.model import ThermalBiasModel
from insthermal.records import RecordWarning, ThermalRecord, read_record_csv, write_columns_csv
from insthermal.units import DPH_TO_RPS, gyro_unit_factor


@pytest.fixture(scope="module")
def arrays():
    t = np.arange(0.0, 3600.0, 1.0)
    T = 20 + 15 * (1 - np.exp(-t / 900))
    rng = np.random.default_rng(2)
    g_dph = np.column_stack([0.4 * np.tanh((T - 27) / 4), -0.3 * (T - 20) / 15, 0.2 * np.sin(T / 4)])
    return t, T, g_dph + 0.005 * rng.standard_normal(g_dph.shape)


@pytest.mark.parametrize("unit", ["deg/h", "deg/s", "rad/s", "mrad/s", "mdeg/s"])
@pytest.mark.parametrize("tunit", ["C", "K", "F"])
def test_every_unit_path_gives_the_same_model(arrays, tmp_path, unit, tunit):
    t, T, g_dph = arrays
    ref = ThermalBiasModel().fit((t, T, g_dph), gyro_unit="deg/h")
    k = gyro_unit_factor("deg/h") / gyro_unit_factor(unit)
    Tu = {"C": T, "K": T + 273.15, "F": T * 9 / 5 + 32}[tunit]
    p = tmp_path / "lab.csv"
    write_columns_csv(p, {"t": t, "T_imu": Tu, "wx": g_dph[:, 0] * k, "wy": g_dph[:, 1] * k, "wz": g_dph[:, 2] * k})
    out = tmp_path / "m.json"
    assert main(["fit", str(p), "-o", str(out), "--gyro-unit", unit, "--temperature-unit", tunit,
                 "--columns", "time=t,temperature=T_imu,gyro_x=wx,gyro_y=wy,gyro_z=wz"]) == 0
    m = json.loads(out.read_text())
    np.testing.assert_allclose(m["valid_range"]["temperature_c"], [ref.x_lo_[0], ref.x_hi_[0]], rtol=1e-9, atol=1e-9)
    from insthermal.selection import load_model

    got = load_model(out)
    grid = np.linspace(21, 34, 50)
    np.testing.assert_allclose(got.predict(grid, gyro_unit="deg/h"), ref.predict(grid, gyro_unit="deg/h"),
                               rtol=1e-6, atol=1e-9)
    # the API converts both ways: predict and compensate in the declared unit
    np.testing.assert_allclose(got.predict(grid, gyro_unit=unit) * gyro_unit_factor(unit), got.predict(grid),
                               rtol=1e-12)


def test_api_takes_arrays_and_warns_on_a_unit_mixup(arrays):
    t, T, g_dph = arrays
    with pytest.warns(RecordWarning, match="far above any static rate"):
        ThermalRecord.from_arrays(t, T, g_dph * 1e5, gyro_unit="rad/s")  # deg/h numbers declared rad/s
    m = ThermalBiasModel().fit((t, T, g_dph), gyro_unit="deg/h")
    c = m.compensate(g_dph, T, gyro_unit="deg/h")
    assert np.std(c[:, 0]) < 0.2 * np.std(g_dph[:, 0])


def test_iso_time_stamps_and_a_lab_file_as_it_is(arrays, tmp_path):
    t, T, g_dph = arrays
    stamps = (np.datetime64("2026-12-13T08:00:00") + (t * 1e3).astype("timedelta64[ms]")).astype(str)
    p = tmp_path / "lab_iso.csv"
    with open(p, "w") as fh:
        fh.write("stamp,T_imu,wx,wy,wz\n")
        for i in range(t.size):
            fh.write(f"{stamps[i]},{T[i]:.4f},{g_dph[i, 0]:.6f},{g_dph[i, 1]:.6f},{g_dph[i, 2]:.6f}\n")
    r = read_record_csv(p, columns={"time_s": "stamp", "temperature_c": "T_imu", "gyro_x": "wx", "gyro_y": "wy",
                                    "gyro_z": "wz"}, time_format="iso")
    assert r.t_s[0] == 1797148800.0  # 2026-12-13T08:00:00 UTC in seconds since 1970
    np.testing.assert_allclose(np.diff(r.t_s), 1.0, atol=1e-6)
    with pytest.raises(ValueError, match="--columns names nope, not in the header"):
        read_record_csv(p, columns={"time_s": "nope"})


def _warmup(n=7200):
    t = np.arange(n) * 1.0
    T = 20.0 + 15.0 * (1 - np.exp(-t / 900.0))
    g = np.column_stack([0.3 * (T - 20), -0.2 * (T - 20), 0.25 * (T - 20)]) * DPH_TO_RPS + 1e-5
    g = g + 0.002 * DPH_TO_RPS * np.random.default_rng(1).standard_normal(g.shape)
    return t, T, g


def test_a_file_insthermal_writes_cannot_be_misread(tmp_path, capsys):
    """A record written in rad/s (as simulate --records writes calibration.csv) carries its units beside it: fit
    without --gyro-unit reads rad/s, a --gyro-unit that disagrees is refused naming both, and navigate's record
    the same (#22 class 3)."""
    import json

    from insthermal.cli import main
    from insthermal.fileunits import units_path
    from insthermal.records import ThermalRecord, read_record_csv, write_record_csv

    t, T, g = _warmup()
    p = tmp_path / "calibration.csv"
    write_record_csv(p, ThermalRecord(t, T, g, gyro_unit="rad/s"), fmt="%.17g", units=True)
    side = units_path(p)
    assert side.name == "calibration.units.json" and json.loads(side.read_text())["gyro"] == "rad/s"
    assert np.allclose(read_record_csv(p).gyro, g, rtol=1e-12, atol=0)
    assert main(["fit", str(p), "-o", str(tmp_path / "a.json")]) == 0
    assert main(["fit", str(p), "-o", str(tmp_path / "b.json"), "--gyro-unit", "rad/s"]) == 0
    a, b = (json.loads((tmp_path / f"{x}.json").read_text()) for x in "ab")
    assert a["axes"] == b["axes"]
    capsys.readouterr()
    assert main(["fit", str(p), "-o", str(tmp_path / "c.json"), "--gyro-unit", "deg/h"]) == 2
    err = capsys.readouterr().err
    assert "declares gyro=rad/s, but --gyro-unit says deg/h" in err and not (tmp_path / "c.json").exists()
    # a sidecar that is not one, or names an unknown unit, is refused by name
    side.write_text('{"format": "insthermal-units", "file": "calibration.csv", "gyro": "rpm"}')
    with pytest.raises(ValueError, match="units line gyro"):
        read_record_csv(p)
    side.write_text("[1, 2]")
    with pytest.raises(ValueError, match="not an insthermal units file"):
        read_record_csv(p)
    # a misspelt or corrupted key left its unit undeclared, silently (a mutation campaign, seed 97)
    side.write_text('{"format": "insthermal-units", "file": "calibration.csv", "gyro_unit": "rad/s"}')
    with pytest.raises(ValueError, match="unknown field.*'gyro_unit'.*expected `format`, `file`, `gyro`, `accel`"):
        read_record_csv(p)
    # without its sidecar the rad/s numbers read as deg/h are far under the earth rate: said, on the small side too
    side.unlink()
    with pytest.warns(RecordWarning, match="under a hundredth of the earth rate"):
        read_record_csv(p)


def test_a_units_line_in_the_file_is_honoured_and_kept(tmp_path, capsys):
    """A record opening with comment lines (a logger's notes, a units line) is read from its header on, in the
    declared unit; compensate copies those lines byte for byte."""
    from insthermal.cli import main
    from insthermal.fileio import write_columns_csv
    from insthermal.records import read_nav_csv, read_record_csv

    t, T, g = _warmup()
    p = tmp_path / "lab.csv"
    write_columns_csv(p, {"time_s": t, "temperature_c": T, "gyro_x": g[:, 0] * 1e3, "gyro_y": g[:, 1] * 1e3,
                          "gyro_z": g[:, 2] * 1e3})
    body = p.read_bytes()
    pre = b"# logger 7, bench B\r\n# insthermal units: gyro=mrad/s\n"
    p.write_bytes(pre + body)
    assert np.allclose(read_record_csv(p).gyro, g, rtol=1e-12)
    assert main(["fit", str(p), "-o", str(tmp_path / "m.json")]) == 0
    assert main(["compensate", str(p), "-m", str(tmp_path / "m.json"), "-o", str(tmp_path / "c.csv")]) == 0
    assert (tmp_path / "c.csv").read_bytes().startswith(pre + b"time_s,")
    nav = tmp_path / "imu.csv"
    n = 300
    write_columns_csv(nav, {"time_s": (np.arange(n) + 1) / 10.0, "gyro_x": np.full(n, 11.52), "gyro_y": np.zeros(n),
                            "gyro_z": np.full(n, -9.67), "accel_x": np.zeros(n), "accel_y": np.zeros(n),
                            "accel_z": np.full(n, -1.0)})
    nav.write_bytes(b"# insthermal units: gyro=deg/h, accel=g\n" + nav.read_bytes())
    assert read_nav_csv(nav).f_ib_b[0, 2] == pytest.approx(-9.80665)
    with pytest.raises(ValueError, match="declares accel=g, but --accel-unit says m/s2"):
        read_nav_csv(nav, accel_unit="m/s2")
    with pytest.raises(ValueError, match="declares rates .* but --increments"):
        read_nav_csv(nav, increments=True)
