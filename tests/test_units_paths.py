"""Unit paths (issue #13): every gyro and temperature unit, lab files with their own column names."""

import json

import numpy as np
import pytest

from insthermal.cli import main
from insthermal.model import ThermalBiasModel
from insthermal.records import RecordWarning, ThermalRecord, read_record_csv, write_columns_csv
from insthermal.units import gyro_unit_factor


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
