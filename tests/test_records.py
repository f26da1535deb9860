import numpy as np
import pytest

from insthermal.records import (
    RecordWarning,
    ThermalRecord,
    block_average,
    read_record_csv,
    temperature_rate,
    write_record_csv,
)
from insthermal.units import DPH_TO_RPS, gyro_unit_factor


def _write(path, header, rows):
    path.write_text(",".join(header) + "\n" + "\n".join(",".join(str(v) for v in r) for r in rows) + "\n")
    return path


HDR = ["time_s", "temperature_c", "gyro_x", "gyro_y", "gyro_z"]


def test_units_known_and_unknown():
    assert gyro_unit_factor("deg/h") == pytest.approx(np.pi / 180 / 3600)
    assert gyro_unit_factor("mrad/s") == 1e-3
    assert gyro_unit_factor("mdeg/s") == pytest.approx(np.pi / 180e3)
    with pytest.raises(ValueError, match="gyro_unit.*furlong"):
        gyro_unit_factor("furlong/fortnight")


def test_read_roundtrip_carries_extra_columns(tmp_path):
    rows = [[i * 0.01, 20 + 0.001 * i, 1.5, -2.0, 3.25, f"tag{i}"] for i in range(50)]
    p = _write(tmp_path / "r.csv", HDR + ["note"], rows)
    r = read_record_csv(p)
    assert r.gyro[0, 0] == pytest.approx(1.5 * DPH_TO_RPS)
    assert list(r.extra["note"][:2]) == ["tag0", "tag1"]
    out = tmp_path / "o.csv"
    write_record_csv(out, r, added={"extrapolated": np.zeros(50, int)})
    r2 = read_record_csv(out)
    np.testing.assert_allclose(r2.gyro, r.gyro, rtol=1e-11)
    assert r2.columns == tuple(HDR + ["note", "extrapolated"])
    assert list(r2.extra["note"]) == [f"tag{i}" for i in range(50)]


def test_missing_column(tmp_path):
    p = _write(tmp_path / "r.csv", ["time_s", "temperature_c", "gyro_x", "gyro_y"], [[0, 1, 2, 3]])
    with pytest.raises(ValueError, match="missing column.*gyro_z"):
        read_record_csv(p)


def test_nan_rows_reported_and_dropped(tmp_path):
    rows = [[i, 20 + i * 0.01, 1, 2, 3] for i in range(20)]
    rows[5][2] = "nan"
    rows[6][3] = ""
    rows[15][1] = "inf"
    p = _write(tmp_path / "r.csv", HDR, rows)
    with pytest.raises(ValueError, match=r"3 row\(s\) with NaN/inf values at rows 7–8, 17 \(1-based, header = row 1\)"):
        read_record_csv(p)
    with pytest.warns(RecordWarning, match="3 row"):
        r = read_record_csv(p, drop_nonfinite=True)
    assert len(r) == 17


def test_time_order(tmp_path):
    rows = [[t, 20, 1, 2, 3] for t in (0, 1, 2, 2, 3)]
    with pytest.raises(ValueError, match="duplicate timestamp"):
        read_record_csv(_write(tmp_path / "a.csv", HDR, rows))
    rows = [[t, 20, 1, 2, 3] for t in (0, 1, 3, 2, 4)]
    with pytest.raises(ValueError, match="non-monotonic"):
        read_record_csv(_write(tmp_path / "b.csv", HDR, rows))


def test_not_a_number(tmp_path):
    rows = [[0, 20, 1, 2, 3], [1, "warm", 1, 2, 3]]
    with pytest.raises(ValueError, match="row 3, column temperature_c: not a number: 'warm'"):
        read_record_csv(_write(tmp_path / "a.csv", HDR, rows))


def test_record_shape_errors():
    with pytest.raises(ValueError, match=r"`gyro` must have shape \(5, 3\)"):
        ThermalRecord(np.arange(5.0), np.zeros(5), np.zeros((3, 5)))


def test_block_average_known_answer():
    t = np.arange(1, 1001) * 0.01  # 100 Hz, 10 s
    g = np.column_stack([np.arange(1000.0), np.ones(1000), -np.ones(1000)])
    tb, Tb, gb = block_average(t, np.full(1000, 25.0), g, 1.0)
    assert tb.size == 10
    # blocks start at the first time stamp: block k holds samples 100k … 100k+99
    np.testing.assert_allclose(gb[:, 0], [100 * k + 49.5 for k in range(10)])
    np.testing.assert_allclose(tb, 0.01 + np.arange(10) + 0.495)
    np.testing.assert_allclose(gb[:, 1], 1.0)
    np.testing.assert_allclose(Tb, 25.0)


def test_temperature_rate_of_a_quantised_ramp():
    t = np.arange(0, 3600.0)
    T = np.round((20 + 0.5 / 60 * t) / 0.01) * 0.01  # 0.5 °C/min, 0.01 °C steps
    r = temperature_rate(t, T, 120.0)
    np.testing.assert_allclose(r[100:-100], 0.5 / 60, rtol=2e-3)


def test_allan_deviation_of_white_noise():
    from insthermal.metrics import allan_deviation

    rng = np.random.default_rng(3)
    x = rng.standard_normal(200_000) * 2.0
    tau, ad = allan_deviation(x, 100.0)
    # white rate noise: σ_A(τ) = σ / sqrt(τ·f_s)
    sel = (tau >= 0.1) & (tau <= 20)
    np.testing.assert_allclose(ad[sel], 2.0 / np.sqrt(tau[sel] * 100.0), rtol=0.1)


def test_a_long_record_is_read_a_block_at_a_time_to_the_same_numbers(tmp_path, monkeypatch):
    """The block reader (numpy's parser on 4 MB at a time into the final columns) at a block of 1,000 characters:
    a written record comes back bit for bit, rows cut across blocks, a CRLF file and a last line without a newline
    too; a bad field in a late block is still named by its row, as the whole-file reader names it."""
    from insthermal import csvread, fileio
    from insthermal.records import read_nav_csv

    monkeypatch.setattr(csvread, "_BLOCK_CHARS", 1000)
    rng = np.random.default_rng(7)
    n = 3000
    t = np.arange(1, n + 1) * 0.01
    cols = {"time_s": t}
    for a in "xyz":
        cols[f"gyro_{a}"] = rng.normal(size=n) * 10.0
    for a in "xyz":
        cols[f"accel_{a}"] = rng.normal(size=n) * 1e-4 + (9.8 if a == "z" else 0.0)
    cols["temperature_c"] = 20.0 + np.cumsum(rng.normal(size=n)) * 1e-3
    p = tmp_path / "imu.csv"
    fileio.write_columns_csv(p, cols)
    text = p.read_text()
    crlf = tmp_path / "crlf.csv"
    crlf.write_bytes(text.replace("\n", "\r\n").rstrip("\r\n").encode())  # and no final newline
    calls = []
    real = csvread._read_blocks
    monkeypatch.setattr(csvread, "_read_blocks", lambda *a: calls.append(r := real(*a)) or r)
    for f in (p, crlf):
        r = read_nav_csv(f, gyro_unit="deg/h")
        assert calls[-1] is not None  # read by blocks, not the whole-file path
        np.testing.assert_array_equal(r.t_s, t)
        np.testing.assert_array_equal(r.temp_c, cols["temperature_c"])
        np.testing.assert_array_equal(r.dv[:, 2], cols["accel_z"] * r.intervals())
    lines = text.splitlines()
    lines[2500] = lines[2500].replace(lines[2500].split(",")[3], "1.5x", 1)
    bad = tmp_path / "bad.csv"
    bad.write_text("\n".join(lines) + "\n")
    with pytest.raises(ValueError, match=r"row 2501, column gyro_z: not a number: '1.5x'"):
        read_nav_csv(bad, gyro_unit="deg/h")
    assert calls[-1] is None
