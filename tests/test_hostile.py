"""Hostile input (issue #11): random corruptions of a good record, model file and scenario.

For every case: exit status 0 (a harmless corruption, with a complete finite output) or 2 with exactly
one line on stderr naming the problem — never a traceback or an internal error; the inputs are
unchanged (hash before and after) and a failed command leaves no output.
"""

import hashlib
import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from insthermal.cli import main
from insthermal.records import ThermalRecord, write_record_csv
from sim.scenario import SCENARIO_DIR, ScenarioError, parse_scenario

SETTINGS = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


def _sha(p):
    return hashlib.sha256(p.read_bytes()).hexdigest()


@pytest.fixture(scope="module")
def good(tmp_path_factory):
    d = tmp_path_factory.mktemp("hostile")
    t = np.arange(0.0, 1800.0, 1.0)
    T = 20 + 15 * (1 - np.exp(-t / 600))
    g = np.column_stack([0.3 * np.tanh((T - 25) / 5), -0.2 * (T - 20) / 15, 0.1 * np.sin(T / 3)])
    rng = np.random.default_rng(0)
    rec = ThermalRecord(t, T, g + 0.01 * rng.standard_normal(g.shape), name="good", gyro_unit="deg/h")
    p = d / "good.csv"
    write_record_csv(p, rec, gyro=rec.gyro * (np.pi / 180 / 3600), fmt="%.10g")
    m = d / "model.json"
    assert main(["fit", str(p), "-o", str(m)]) == 0
    return d, p, m


def _check(rc, err, out_path):
    assert rc in (0, 2), (rc, err)
    lines = [x for x in err.strip().splitlines() if not x.startswith("warning:")]
    assert "Traceback" not in err
    if rc == 2:
        assert len(lines) == 1 and ": error: " in lines[0], err
        assert not out_path.exists()
    return rc


_values = st.one_of(st.none(), st.booleans(), st.text(max_size=5), st.integers(-10**9, 10**9),
                    st.floats(allow_nan=True, allow_infinity=True), st.lists(st.floats(allow_nan=True), max_size=4),
                    st.dictionaries(st.text(max_size=3), st.integers(), max_size=2))


def _paths(d, prefix=()):
    if isinstance(d, dict):
        for k, v in d.items():
            yield prefix + (k,)
            yield from _paths(v, prefix + (k,))
    elif isinstance(d, list):
        for i, v in enumerate(d):
            yield prefix + (i,)
            yield from _paths(v, prefix + (i,))


@SETTINGS
@given(data=st.data())
def test_corrupted_model_files(good, tmp_path, capsys, data):
    d, rec, m = good
    doc = json.loads(m.read_text())
    paths = list(_paths(doc))
    path = data.draw(st.sampled_from(paths))
    val = data.draw(_values)
    node = doc
    for k in path[:-1]:
        node = node[k]
    if data.draw(st.booleans()) and isinstance(node, dict):
        node.pop(path[-1])
    else:
        node[path[-1]] = val
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(doc, allow_nan=True))
    out = tmp_path / "out.csv"
    if out.exists():
        out.unlink()
    before = (_sha(rec), _sha(bad))
    capsys.readouterr()
    rc = main(["compensate", str(rec), "-m", str(bad), "-o", str(out)])
    err = capsys.readouterr().err
    _check(rc, err, out)
    assert (_sha(rec), _sha(bad)) == before
    if rc == 0:
        rows = out.read_text().splitlines()[1:]
        vals = np.array([[float(x) for x in r.split(",")] for r in rows])
        assert np.all(np.isfinite(vals)), "exit 0 with non-finite numbers written"


_edits = st.sampled_from(["nan", "", "x", "1e999", "-", "\ufeff", "\xe9", ",", "1,2", "\x00", "--5", "inf"])


@SETTINGS
@given(data=st.data())
def test_corrupted_records(good, tmp_path, capsys, data):
    d, rec, m = good
    lines = rec.read_text().splitlines()
    for _ in range(data.draw(st.integers(1, 3))):
        i = data.draw(st.integers(0, len(lines) - 1))
        fields = lines[i].split(",")
        j = data.draw(st.integers(0, len(fields) - 1))
        op = data.draw(st.sampled_from(["replace", "drop_row", "dup_row", "swap_rows"]))
        if op == "replace":
            fields[j] = data.draw(_edits)
            lines[i] = ",".join(fields)
        elif op == "drop_row" and i > 0:
            del lines[i]
        elif op == "dup_row" and i > 0:
            lines.insert(i, lines[i])
        elif op == "swap_rows" and 0 < i < len(lines) - 1:
            lines[i], lines[i + 1] = lines[i + 1], lines[i]
    bad = tmp_path / "bad.csv"
    enc = data.draw(st.sampled_from(["utf-8", "utf-8-sig", "latin-1"]))
    bad.write_bytes("\n".join(lines).encode(enc, errors="replace") + b"\n")
    out = tmp_path / "m2.json"
    if out.exists():
        out.unlink()
    before = _sha(bad)
    capsys.readouterr()
    rc = main(["fit", str(bad), "-o", str(out)])
    _check(rc, capsys.readouterr().err, out)
    assert _sha(bad) == before
    if rc == 0:
        json.loads(out.read_text())  # a complete model file


def test_a_field_past_the_csv_limit_is_named_or_carried(good, tmp_path, capsys):
    """A field of over 131,072 characters (csv's limit) was an internal error. In a numeric column it is named, with
    its row and its length, not quoted whole; in a carried text column (quoted, with commas: the csv path) it is
    carried byte for byte."""
    d, rec, m = good
    lines = rec.read_text().splitlines()
    bad = tmp_path / "long.csv"
    bad.write_text("\n".join(lines[:5] + [lines[5] + "x" * 200_000] + lines[6:]) + "\n")
    out = tmp_path / "m.json"
    rc = main(["fit", str(bad), "-o", str(out)])
    err = capsys.readouterr().err
    assert _check(rc, err, out) == 2 and "row 6, column" in err and "(200,0" in err and len(err) < 400
    note = '"' + "y, " * 70_000 + '"'
    rows = [lines[0] + ",note"] + [r + ("," + note if i == 7 else ",ok") for i, r in enumerate(lines[1:], start=2)]
    carried = tmp_path / "carried.csv"
    carried.write_text("\n".join(rows) + "\n")
    before = _sha(carried)
    out = tmp_path / "comp.csv"
    rc = main(["compensate", str(carried), "-m", str(m), "-o", str(out)])
    err = capsys.readouterr().err
    assert _check(rc, err, out) == 0 and _sha(carried) == before
    back = out.read_text().splitlines()
    assert ("," + note + ",") in back[6] and all(",ok," in r for i, r in enumerate(back[1:], 2) if i != 7)


def test_a_row_with_an_extra_field_is_refused_by_row(good, tmp_path, capsys):
    """numpy's reader took the columns it was asked for and ignored a row's extra fields: a decimal comma in the
    last column ("21,5") was read as 21, exit 0 (a mutation campaign, seed 98). Now the row is named — in a
    calibration record (fit) and in an aiding file — while a quoted comma in a carried column is still carried."""
    from insthermal.aiding import read_position_csv

    d, rec, m = good
    lines = rec.read_text().splitlines()
    f = lines[9].split(",")
    f[-1] = f[-1][:4] + "," + f[-1][4:]
    bad = tmp_path / "comma.csv"
    bad.write_text("\n".join(lines[:9] + [",".join(f)] + lines[10:]) + "\n")
    out = tmp_path / "m.json"
    rc = main(["fit", str(bad), "-o", str(out)])
    err = capsys.readouterr().err
    assert _check(rc, err, out) == 2 and "row 10: 6 fields, the header has 5" in err
    pos = tmp_path / "position.csv"
    pos.write_text("time_s,latitude_deg,longitude_deg,height_m\n1,40.0,116.0,50\n2,40.0,116,0,50\n3,40.0,116.0,50\n")
    with pytest.raises(ValueError, match="row 3: 5 fields, the header has 4"):
        read_position_csv(pos, sigma_m=0.5)
    pos.write_text("# a logger's note, with, commas\ntime_s,latitude_deg,longitude_deg,height_m\n1,40.0,116.0,50\n"
                   "2,40.0,116.0,50\n")
    assert read_position_csv(pos, sigma_m=0.5).t_s.size == 2


def _scenario_dict():
    import tomllib

    return tomllib.loads((SCENARIO_DIR / "static_warmup_zupt.toml").read_text())


@settings(max_examples=150, deadline=None)
@given(data=st.data())
def test_corrupted_scenarios_fail_cleanly(data):
    cfg = _scenario_dict()
    sec = data.draw(st.sampled_from(sorted(cfg)))
    key = data.draw(st.sampled_from(sorted(cfg[sec]) + ["bogus_key"]))
    cfg[sec][key] = data.draw(_values)
    try:
        scn = parse_scenario(cfg, "hostile.toml")
    except ScenarioError as e:
        msg = str(e)
        assert msg.startswith("hostile.toml: ") and "\n" not in msg
        assert "np.float64" not in msg
        return
    # accepted: every number finite and the run buildable in principle
    for s, kv in scn.cfg.items():
        for k, v in kv.items():
            if isinstance(v, float):
                assert math.isfinite(v), (s, k, v)


def test_interrupt_exits_130_with_nothing_partial(good, tmp_path, capsys, monkeypatch):
    d, rec, m = good
    import insthermal.model as model_mod

    def boom(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(model_mod.ThermalBiasModel, "predict", boom)
    out = tmp_path / "c.csv"
    capsys.readouterr()
    assert main(["compensate", str(rec), "-m", str(m), "-o", str(out)]) == 130
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "interrupted" in err[0]
    assert not out.exists() and not list(tmp_path.glob(".c.csv*"))


def test_resource_limits_refuse_before_the_work(good, tmp_path, capsys):
    d, rec, m = good
    out = tmp_path / "m.json"
    capsys.readouterr()
    assert main(["fit", str(rec), "-o", str(out), "--centers", "20000", "--average-s", "0.5",
                 "--max-memory-gb", "0.01"]) == 2
    assert "would need about" in capsys.readouterr().err
    cfg = _scenario_dict()
    cfg["run"]["imu_rate_hz"] = 1e6
    with pytest.raises(ScenarioError, match="imu_rate_hz = 1000000.0 is not a possible value; expected 0 < rate"):
        parse_scenario(cfg, "s")
    cfg = _scenario_dict()
    cfg["calibration"]["duration_s"] = 1e9
    with pytest.raises(ScenarioError, match=r"would need about .* GB"):
        parse_scenario(cfg, "s")
    cfg = _scenario_dict()
    cfg["calibration"]["duration_s"] = 5.0
    with pytest.raises(ScenarioError, match="too short to calibrate"):
        parse_scenario(cfg, "s")
    cfg = _scenario_dict()
    cfg["run"]["duration_s"] = 2.0
    with pytest.raises(ScenarioError, match="too short to judge"):
        parse_scenario(cfg, "s")
    cfg["run"]["duration_s"] = 120.0  # its 1 Hz series spans 1–120 s: one 60 s window short (it failed at the end)
    with pytest.raises(ScenarioError, match="at least 121 s"):
        parse_scenario(cfg, "s")


def test_glitches_are_reported_and_kept_out_of_the_fit(good, tmp_path, capsys):
    d, rec, m = good
    lines = rec.read_text().splitlines()
    f = lines[500].split(",")
    f[1] = "1000"  # one 1000 °C temperature sample
    lines[500] = ",".join(f)
    f = lines[900].split(",")
    f[2] = "1000000"  # one 1e6 °/h gyro spike
    lines[900] = ",".join(f)
    bad = tmp_path / "glitch.csv"
    bad.write_text("\n".join(lines) + "\n")
    out = tmp_path / "g.json"
    capsys.readouterr()
    assert main(["fit", str(bad), "-o", str(out)]) == 0
    err = capsys.readouterr().err
    assert "1 temperature sample(s) jumping" in err and "rows 501" in err and "1 gyro spike(s)" in err
    a, b = json.loads(out.read_text()), json.loads(m.read_text())
    assert a["valid_range"]["temperature_c"] == pytest.approx(b["valid_range"]["temperature_c"], abs=0.05)
    assert main(["fit", str(bad), "-o", str(tmp_path / "g2.json"), "--glitch", "error"]) == 2


def test_a_held_temperature_at_a_high_rate_is_not_a_glitch():
    """A 1 Hz reading held in a 1 kHz log steps by 0.01 °C in a millisecond: that is not a jump."""
    from insthermal.records import find_glitches

    t = np.arange(0.0, 600.0, 0.001)
    T_1hz = np.round((20 + 10 * (1 - np.exp(-np.arange(601) / 300))) / 0.01) * 0.01
    T = T_1hz[np.floor(t).astype(int)]
    g = 1e-6 * np.random.default_rng(1).standard_normal((t.size, 3))
    tb, gb = find_glitches(t, T, g)
    assert not tb.any() and gb.sum() == 0
    T2 = T.copy()
    T2[(t >= 300) & (t < 301)] = 1000.0  # one bad reading, held for its second
    tb, _ = find_glitches(t, T2, g)
    assert tb.sum() == 1000 and tb[(t >= 300) & (t < 301)].all()
