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


def test_compensate_carries_columns_byte_for_byte_and_refuses_double_compensation(csvs, tmp_path, capsys):
    """Epoch time stamps at 1 kHz and text columns come out exactly as they went in."""
    d, (train, _) = csvs
    model = tmp_path / "m.json"
    assert main(["fit", str(train), "-o", str(model)]) == 0
    n = 3000
    rng = np.random.default_rng(3)
    lines = ["time_s,temperature_c,gyro_x,gyro_y,gyro_z,note"]
    for k in range(n):
        t = f"{1702460000 + (k + 1) // 1000}.{(k + 1) % 1000:03d}"  # 1 kHz epoch stamps: 12 digits do not hold them
        lines.append(f"{t},{25 + k * 1e-3:.3f},{rng.normal():.6f},{rng.normal():.6f},{rng.normal():.6f},run \"A\"")
    src = tmp_path / "epoch.csv"
    src.write_text("\n".join(lines) + "\n")
    out = tmp_path / "comp.csv"
    assert main(["compensate", str(src), "-m", str(model), "-o", str(out)]) == 0
    rows_in = [r.split(",") for r in src.read_text().splitlines()]
    rows_out = [r.split(",") for r in out.read_text().splitlines()]
    assert rows_out[0] == rows_in[0] + ["bias_x", "bias_y", "bias_z", "extrapolated"]
    assert len(rows_out) == len(rows_in)
    for a, b in zip(rows_in[1:], rows_out[1:], strict=True):
        assert (a[0], a[1], a[5]) == (b[0], b[1], b[5])  # time, temperature, the text column: byte for byte
        for i in (2, 3, 4):  # compensated = raw − bias, in the file's unit
            assert float(b[i]) == pytest.approx(float(a[i]) - float(b[4 + i]), abs=1e-12)
    capsys.readouterr()
    again = tmp_path / "twice.csv"
    assert main(["compensate", str(out), "-m", str(model), "-o", str(again)]) == 2
    assert "already carries bias_x" in capsys.readouterr().err
    assert not again.exists()
    assert main(["compensate", str(out), "-m", str(model), "-o", str(again), "--force"]) == 0
    rows2 = [r.split(",") for r in again.read_text().splitlines()]
    assert rows2[0] == rows_out[0]  # the bias columns are replaced, not appended twice
    assert [r[0] for r in rows2] == [r[0] for r in rows_in]
    before = src.read_bytes()
    assert main(["compensate", str(src), "-m", str(model), "-o", str(src)]) == 2
    assert "would overwrite the input" in capsys.readouterr().err
    assert src.read_bytes() == before
    # a file output that cannot be written is refused before the work, naming the option
    for cmd in (["compensate", str(src), "-m", str(model)], ["fit", str(src)]):
        assert main(cmd + ["-o", str(tmp_path / "nodir" / "x.out")]) == 2
        assert "-o " in (err := capsys.readouterr().err) and "nodir does not exist" in err
        assert main(cmd + ["-o", str(tmp_path)]) == 2
        assert "is a directory" in capsys.readouterr().err
    assert not (tmp_path / "nodir").exists()


def test_plotting_leaves_the_backend_alone(tmp_path):
    import matplotlib

    from insthermal import plots

    before = matplotlib.get_backend()
    fig = plots.temperature_profile(np.arange(10.0), {"coil": np.arange(10.0)}, tmp_path / "t.png")
    assert matplotlib.get_backend() == before
    assert (tmp_path / "t.png").stat().st_size > 1000
    assert type(fig).__name__ == "Figure"


def test_a_long_series_is_drawn_as_its_envelope():
    """A day at 10 Hz (864,001 epochs) is drawn from at most 2 × 2,000 samples: every bin's extremes in time order,
    a NaN gap kept as a gap, a band that contains every sample's; short series are drawn whole."""
    from insthermal.plots import _PLOT_BINS, _band_envelope, _envelope

    rng = np.random.default_rng(3)
    K = 864_001
    t = np.arange(K) * 0.1
    y = np.cumsum(rng.normal(size=K))
    y[1000:50_000] = np.nan
    y[777_777] = 1e4  # one outlier: a line thinned by striding would miss it
    te, ye = _envelope(t, y)
    assert te.size <= 2 * _PLOT_BINS and np.all(np.diff(te) >= 0)
    assert np.array_equal(ye, y[np.searchsorted(t, te)], equal_nan=True)  # samples of the series itself
    w = -(-K // _PLOT_BINS)
    for b in range(0, K // w):
        seg = y[b * w:(b + 1) * w]
        kept = ye[(te >= t[b * w]) & (te < t[b * w] + w * 0.1 - 1e-9)]
        if np.isfinite(seg).any():
            assert np.nanmax(kept) == np.nanmax(seg) and np.nanmin(kept) == np.nanmin(seg)
        else:
            assert kept.size and np.isnan(kept).all()
    tb, lo, hi = _band_envelope(t, y - 1.0, y + 1.0)
    assert tb.size <= 2 * _PLOT_BINS and np.all(np.diff(tb) >= 0)
    inside = np.searchsorted(tb, t, side="right") - 1  # each sample within the band drawn at its time
    ok = np.isfinite(y)
    assert np.all(lo[inside[ok]] <= y[ok] - 1.0) and np.all(hi[inside[ok]] >= y[ok] + 1.0)
    assert _envelope(t[:4 * _PLOT_BINS], y[:4 * _PLOT_BINS])[0].size == 4 * _PLOT_BINS


def test_zero_model_round_trip_and_missing_gyro_rows(csvs, tmp_path, capsys):
    """compensate twice (--force) with a zero model: time_s and every carried column byte for byte; a row with
    a missing gyro sample stays, NaN out and flagged."""
    d, (train, _) = csvs
    model = tmp_path / "m.json"
    assert main(["fit", str(train), "-o", str(model)]) == 0
    doc = json.loads(model.read_text())
    for ax in doc["axes"]:
        net = ax["network"]
        net["weights"] = [0.0] * len(net["weights"])
        net["affine"] = [0.0] * len(net["affine"])
        net["bias"] = 0.0
        net["group_offsets"] = [0.0] * len(net.get("group_offsets", [0.0]))
    doc["normalisation"]["y_mid"] = [0.0, 0.0, 0.0]
    zero = tmp_path / "zero.json"
    zero.write_text(json.dumps(doc))
    lines = train.read_text().splitlines()
    f = lines[7].split(",")
    f[2] = ""  # one missing gyro_x sample
    lines[7] = ",".join(f)
    src = tmp_path / "src.csv"
    src.write_text("\n".join(lines) + "\n")
    once, twice = tmp_path / "once.csv", tmp_path / "twice.csv"
    assert main(["compensate", str(src), "-m", str(zero), "-o", str(once)]) == 0
    assert "1 with a missing gyro sample" in capsys.readouterr().out
    assert main(["compensate", str(once), "-m", str(zero), "-o", str(twice), "--force"]) == 0
    a = [r.split(",") for r in src.read_text().splitlines()]
    b = [r.split(",") for r in twice.read_text().splitlines()]
    assert len(a) == len(b)
    hdr = a[0]
    carried = [i for i, h in enumerate(hdr) if not h.startswith("gyro_")]
    for ra, rb in zip(a, b, strict=True):
        assert [ra[i] for i in carried] == [rb[i] for i in carried]
    assert b[7][2] == "nan" and b[7][-1] == "1" and b[0][-1] == "gyro_missing"
    for ra, rb in zip(a[1:], b[1:], strict=True):  # a zero model changes no gyro value
        for i in (2, 3, 4):
            if ra[i]:
                assert float(rb[i]) == float(ra[i])


def test_navigate_filter_flags_for_a_random_constant_bias_with_its_instability_as_attitude_noise():
    """--gyro-bias-tau-s inf and --gyro-bias-instability reach the filter in SI; NaN and 0 are refused by name."""
    import math

    from insthermal.cli import build_parser
    from insthermal.navcli import _ekf_config

    p = build_parser()
    a = p.parse_args(["navigate", "imu.csv", "--gyro-bias-tau-s", "inf", "--gyro-bias-instability", "0.5",
                      "--gyro-bias-instability-tau-s", "300", "-o", "out"])
    c = _ekf_config(a)
    assert math.isinf(c.gyro_bias_tau_s[0])
    assert c.gyro_bias_instability[2] == pytest.approx(0.5 * DPH_TO_RPS) and c.gyro_bias_instability_tau_s[0] == 300
    for flag, bad in (("--gyro-bias-tau-s", "nan"), ("--gyro-bias-instability", "0"),
                      ("--gyro-bias-instability-tau-s", "inf")):
        args = ["navigate", "imu.csv", "--gyro-bias-instability", "0.5", flag, bad, "-o", "out"]
        with pytest.raises(ValueError, match=flag):
            _ekf_config(p.parse_args(args))


def test_cli_help_stands_alone(capsys):
    """Every option and argument has help, each default is printed once, examples stay laid out."""
    import argparse

    from insthermal.cli import build_parser

    p = build_parser()
    sub = next(a for a in p._actions if isinstance(a, argparse._SubParsersAction))
    for name, sp in sub.choices.items():
        for a in sp._actions:
            if not isinstance(a, argparse._HelpAction):
                assert a.help, (name, a.option_strings or a.dest)
        text = sp.format_help()
        assert "(default: None)" not in text and "(default: False)" not in text, name
        for para in text.split("\n  -"):
            assert para.lower().count("default") <= 1 or "default --" in para.lower(), (name, para)
    fit = sub.choices["fit"].format_help()
    assert "examples: insthermal fit warmup_20C.csv -o fog.json" in fit and "\n          insthermal fit a.csv" in fit


@pytest.mark.parametrize("argv, named", [
    (["navigate", "REC", "--position", "gnss_pos.csv", "-o", "out"],
     "--position: No such file or directory: gnss_pos.csv"),
    (["navigate", "REC", "--imu", "./my_unit.toml", "-o", "out"], "--imu: No such file or directory: ./my_unit.toml"),
    (["navigate", "REC", "-m", "fog.json", "-o", "out"], "-m/--model: No such file or directory: fog.json"),
    (["fit", "missing.csv", "-o", "m.json"], "RECORD.csv: No such file or directory: missing.csv"),
    (["compare", "REC", "truth.csv"], "TRUTH.csv: No such file or directory: truth.csv"),
])
def test_a_missing_file_is_named_with_its_option(tmp_path, monkeypatch, capsys, argv, named):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "REC").write_text("time_s\n")
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert named in err and "Errno" not in err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("opt", ["--imu", "-m", "--recalibrate", "--columns", "--position"])
def test_an_option_given_an_empty_value_is_refused_by_name(tmp_path, capsys, opt):
    """``--imu ""`` (a shell variable never set) ran as if no specification were given, and ``--recalibrate ""`` and
    ``--columns ""`` as if those were not: exit 0 on defaults nobody chose. Now refused, naming the option."""
    from conftest import static_nav_csv

    rec = static_nav_csv(tmp_path / "imu.csv", n=300, temp_c=25.0)
    rc = main(["navigate", str(rec), "--init-llh", "40,116,0", "--zupt", "all", "--align-s", "10", opt, "",
               "-o", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc == 2 and "an empty value" in err and opt in err, err
    assert not (tmp_path / "o").exists()
