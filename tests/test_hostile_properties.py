"""Generated hostile cases (hypothesis), per class of issue #22: whatever the case, the command ends in one line that
names what is wrong (exit 2), never an internal error (exit 1), and writes nothing; a model file is used or refused
field by field; compare's JSON stays JSON."""

import copy
import json
import math
import re

import numpy as np
import pytest
from conftest import static_nav_csv
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from insthermal.cli import main
from insthermal.model import ThermalBiasModel
from insthermal.outdir import OUTPUT_MARKER

_FIXTURES = [HealthCheck.function_scoped_fixture]
_HOSTILE_NUMBERS = st.one_of(st.sampled_from([float("nan"), float("inf"), -float("inf"), 0.0, -0.0, 1e308, -1e308,
                                              5e-324]),
                             st.floats(allow_nan=False, allow_infinity=False, min_value=-1e300, max_value=1e300))


def _leaves(d, path=()):
    """Every (path, value) of a JSON document's numbers and strings."""
    if isinstance(d, dict):
        for k, v in d.items():
            yield from _leaves(v, path + (k,))
    elif isinstance(d, list):
        for i, v in enumerate(d):
            yield from _leaves(v, path + (i,))
    else:
        yield path, d


@settings(max_examples=120, deadline=None, derandomize=True, suppress_health_check=_FIXTURES)
@given(data=st.data())
def test_class4_any_single_field_edit_is_used_or_refused_never_crashes(model_dict, data):
    """Replace one field of a model file by a hostile value: it loads and predicts finite numbers, or it is refused
    with a ValueError — never another exception, never a non-finite prediction."""
    leaves = [p for p, v in _leaves(model_dict) if not isinstance(v, bool)]
    path = data.draw(st.sampled_from(leaves))
    value = data.draw(st.one_of(_HOSTILE_NUMBERS, st.text(max_size=5), st.none(), st.booleans(),
                                st.lists(st.floats(allow_nan=True), max_size=3), st.just({})))
    d = copy.deepcopy(model_dict)
    node = d
    for k in path[:-1]:
        node = node[k]
    node[path[-1]] = value
    try:
        m = ThermalBiasModel.from_dict(json.loads(json.dumps(d, allow_nan=True)))
    except ValueError as e:
        assert str(e).strip() and "\n" not in str(e).strip()
        return
    with np.errstate(all="ignore"):
        try:
            y = m.predict(np.array([20.0, 27.0, 35.0]))
        except ValueError:
            return  # refused at use, by name
    assert np.all(np.isfinite(y))


_OPTIONS = ["--gyro-arw", "--accel-vrw", "--gyro-bias-sigma", "--gyro-bias-tau-s", "--accel-bias-sigma",
            "--zupt-sigma", "--zupt-rate", "--output-interval-s", "--align-s", "--init-pos-sigma", "--init-vel-sigma",
            "--gyro-sf-sigma", "--gyro-misalignment-sigma", "--accel-bias-instability", "--temp-coeff-tau-s",
            "--accel-bias-tau-s", "--gyro-bias-instability", "--gyro-bias-instability-tau-s", "--gyro-rate-coeff",
            "--gyro-sf-misalignment", "--gyro-temp-coeff", "--gyro-temp-coeff-extrapolated", "--accel-temp-coeff",
            "--rotation-tau-s"]


@settings(max_examples=40, deadline=None, derandomize=True, suppress_health_check=_FIXTURES)
@given(opt=st.sampled_from(_OPTIONS), value=_HOSTILE_NUMBERS)
def test_class5_6_any_hostile_option_value_ends_in_one_line_naming_it(tmp_path_factory, capsys, opt, value):
    """An option with a hostile number: the run succeeds, or ends with exit 2 in one line naming the option (or the
    parameter it sets) — never an internal error, never a traceback."""
    d = tmp_path_factory.mktemp("h")
    p = static_nav_csv(d / "imu.csv", n=300)
    rc = main(["navigate", str(p), "--init-llh", "40,116,0", "--align-s", "10", "--zupt", "all", opt, repr(value),
               "-o", str(d / "o")])
    err = [x for x in capsys.readouterr().err.splitlines() if x and not x.startswith("warning:")]
    assert rc in (0, 2), err
    if rc == 2:
        assert len(err) == 1, err
        name = opt.lstrip("-").replace("-", "_")
        assert opt in err[0] or name in err[0] or re.search(r"`\w+`", err[0]), err[0]
        assert not (d / "o").exists()


@pytest.mark.parametrize("opt", ["--accel-bias-tau-s=1e-300", "--gyro-bias-instability=1e300",
                                 "--gyro-bias-instability-tau-s=1e-300", "--gyro-rate-coeff=1e300",
                                 "--gyro-sf-misalignment=1e300", "--gyro-temp-coeff=1e300", "--rotation-tau-s=1e300",
                                 "--temp-coeff-tau-s=1e300", "--accel-sf-misalignment=1e300"])
def test_class5_the_option_sweeps_internal_errors_are_refused_by_name(tmp_path, capsys, opt):
    """A sweep of every navigate option at 10 hostile values (370 runs on a record with a model, an --imu
    specification, position and velocity fixes) ended 8 runs in 'internal error (ZeroDivisionError)' from the
    compiled loop: the covering noise of these values overflowed the covariance. Each is now refused, naming the
    option in its own unit."""
    p = static_nav_csv(tmp_path / "imu.csv", n=300, temp_c=np.linspace(20.0, 25.0, 300))
    rc = main(["navigate", str(p), "--init-llh", "40,116,0", "--align-s", "10", "--zupt", "all", opt,
               "-o", str(tmp_path / "o")])
    err = [x for x in capsys.readouterr().err.splitlines() if x and not x.startswith("warning:")]
    assert rc == 2 and len(err) == 1 and opt.split("=")[0] in err[0], err
    assert "internal error" not in err[0]


def test_a_covariance_breakdown_in_the_compiled_loop_names_its_time_span():
    """The last guard behind the option bounds: a division by zero inside the compiled epochs (a singular
    innovation covariance) ends as an error with the time span, which the command line reports as bad input."""
    from types import SimpleNamespace

    from insthermal.fastloop import _breakdown_named

    rec = SimpleNamespace(t_s=np.arange(100.0))
    with pytest.raises(RuntimeError, match="broke down .* between t = 10 and 49 s"):
        with _breakdown_named(rec, np.array([10, 30]), np.array([30, 50])):
            raise ZeroDivisionError("division by zero")


@settings(max_examples=25, deadline=None, derandomize=True, suppress_health_check=_FIXTURES)
@given(nan_rows=st.lists(st.integers(min_value=0, max_value=19), max_size=19, unique=True),
       col=st.sampled_from(["roll_deg", "yaw_deg", "latitude_deg", "height_m"]))
def test_class10_compare_writes_json_whatever_rows_are_missing(tmp_path_factory, capsys, nan_rows, col):
    from insthermal.fileio import write_columns_csv

    d = tmp_path_factory.mktemp("c")
    n = 20
    cols = {"time_s": np.arange(n, dtype=float), "latitude_deg": np.full(n, 40.0), "longitude_deg": np.full(n, 116.0),
            "height_m": np.zeros(n), "roll_deg": np.zeros(n), "pitch_deg": np.zeros(n), "yaw_deg": np.full(n, 10.0)}
    write_columns_csv(d / "truth.csv", cols)
    sol = {k: v.copy() for k, v in cols.items()}
    sol["roll_deg"] += 0.01
    sol[col][nan_rows] = np.nan
    write_columns_csv(d / "sol.csv", sol)
    rc = main(["compare", str(d / "sol.csv"), str(d / "truth.csv"), "--json"])
    cap = capsys.readouterr()
    if len(nan_rows) == n:
        assert rc == 2
        return
    assert rc == 0, cap.err
    rep = json.loads(cap.out, parse_constant=lambda c: pytest.fail(f"{c} in the JSON"))
    assert rep["epochs_compared"] == n - len(nan_rows)
    assert math.isclose(rep["attitude_error_deg"]["roll"]["rms"], 0.01, rel_tol=1e-9) or col == "roll_deg"


_NAMES = st.sampled_from(["notes.txt", "solution.csv", "summary.json", "solution.png", "imu.csv", ".hidden",
                          "sub/dir.txt", "README", "model.json"])


@settings(max_examples=12, deadline=None, derandomize=True, suppress_health_check=_FIXTURES)
@given(foreign=st.lists(_NAMES, min_size=1, max_size=4, unique=True), rerun=st.booleans(),
       input_inside=st.booleans())
def test_class1_a_run_never_deletes_or_changes_a_file_it_did_not_write(tmp_path_factory, capsys, foreign, rerun,
                                                                      input_inside):
    """Whatever foreign files an OUTDIR holds (names the run also writes included), and whether or not the input
    lives inside it: after the run every foreign file is there, byte for byte, and the input too."""
    import os

    d = tmp_path_factory.mktemp("o")
    out = d / "out"
    rec = (out / "imu.csv") if input_inside else (d / "imu.csv")
    out.mkdir()
    if rerun and not input_inside:
        rec = static_nav_csv(rec, n=300)
        assert main(["navigate", str(rec), "--init-llh", "40,116,0", "--zupt", "all", "--align-s", "10", "-o",
                     str(out)]) == 0
    before = {}
    for i, n in enumerate(foreign):
        p = out / n
        if p == rec or (p.exists() and not rerun):
            continue
        if rerun and p.exists():
            continue  # an output of the first run: insthermal's own, which it may replace
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_bytes(f"user file {i}\n".encode())
        before[n] = p.read_bytes()
    if not rec.exists():
        static_nav_csv(rec, n=300)
    rec_bytes = rec.read_bytes()
    rc = main(["navigate", str(rec), "--init-llh", "40,116,0", "--zupt", "all", "--align-s", "10", "-o", str(out)])
    capsys.readouterr()
    assert rc in (0, 2)
    for n, b in before.items():
        assert (out / n).read_bytes() == b, n
    assert rec.read_bytes() == rec_bytes
    assert os.path.exists(rec)


@settings(max_examples=40, deadline=None, derandomize=True, suppress_health_check=_FIXTURES)
@given(written=st.sampled_from(["deg/h", "deg/s", "mdeg/s", "rad/s", "mrad/s"]),
       told=st.sampled_from([None, "deg/h", "deg/s", "mdeg/s", "rad/s", "mrad/s"]))
def test_class3_a_record_with_its_units_is_read_right_or_refused(tmp_path_factory, written, told):
    """A record written in any gyro unit with its units sidecar reads back to the same rad/s whatever the default,
    and a reader told another unit refuses it naming both — never silently scaled."""
    from insthermal.records import ThermalRecord, read_record_csv, write_record_csv
    from insthermal.units import gyro_unit_factor

    d = tmp_path_factory.mktemp("u")
    t = np.arange(600) * 1.0
    T = 20.0 + 10.0 * (1 - np.exp(-t / 200.0))
    g = np.column_stack([1e-5 + 1e-7 * T, -2e-5 + 0 * T, 3e-5 - 1e-7 * T])
    p = d / "r.csv"
    write_record_csv(p, ThermalRecord(t, T, g, gyro_unit=written), fmt="%.17g", units=True)
    if told is None or gyro_unit_factor(told) == gyro_unit_factor(written):
        assert np.allclose(read_record_csv(p, gyro_unit=told).gyro, g, rtol=1e-12, atol=0)
    else:
        with pytest.raises(ValueError, match=f"declares gyro={re.escape(written)}, but --gyro-unit says"):
            read_record_csv(p, gyro_unit=told)


@settings(max_examples=8, deadline=None, derandomize=True, suppress_health_check=_FIXTURES)
@given(umask=st.sampled_from([0o002, 0o022, 0o027, 0o077, 0o007, 0o037]))
def test_class9_every_output_follows_the_umask(tmp_path_factory, capsys, umask):
    import os
    import stat

    d = tmp_path_factory.mktemp("m")
    rec = static_nav_csv(d / "imu.csv", n=300)
    old = os.umask(umask)
    try:
        assert main(["navigate", str(rec), "--init-llh", "40,116,0", "--zupt", "all", "--align-s", "10", "-o",
                     str(d / "out")]) == 0
    finally:
        os.umask(old)
    capsys.readouterr()
    assert stat.S_IMODE(os.stat(d / "out").st_mode) == 0o777 & ~umask
    for f in (d / "out").iterdir():
        assert stat.S_IMODE(os.stat(f).st_mode) == 0o666 & ~umask, f.name


@settings(max_examples=15, deadline=None, derandomize=True)
@given(n_centres=st.integers(min_value=1, max_value=6000), n=st.integers(min_value=1, max_value=2500),
       seed=st.integers(min_value=0, max_value=2**16))
def test_class8_a_large_model_predicts_in_chunks_what_it_predicts_in_one_piece(n_centres, n, seed):
    """The chunked prediction (bounded memory for a 10 000-centre model) is the one-piece design matrix's."""
    from insthermal.rbf import RBFNetwork, gaussian_design

    rng = np.random.default_rng(seed)
    c = np.sort(rng.uniform(-1, 1, n_centres))
    d = {"method": "uniform", "centers": c.reshape(-1, 1).tolist(), "widths": rng.uniform(0.05, 1, n_centres).tolist(),
         "weights": rng.normal(size=n_centres).tolist(), "bias": 0.3, "affine": [0.1]}
    net = RBFNetwork.from_dict(d)
    x = rng.uniform(-1.2, 1.2, n)
    one = gaussian_design(x.reshape(-1, 1), net.centers_, net.widths_) @ net.weights_ + 0.1 * x + 0.3
    np.testing.assert_allclose(net.predict(x), one, rtol=1e-12, atol=1e-12)


@settings(max_examples=8, deadline=None, derandomize=True, suppress_health_check=_FIXTURES)
@given(delay_s=st.floats(min_value=0.0, max_value=5.0), rerun=st.booleans(),
       sig=st.sampled_from(["SIGTERM", "SIGINT"]), engine=st.sampled_from(["compiled", "filterpy"]))
def test_class7_a_killed_run_leaves_the_previous_outputs_or_nothing(tmp_path_factory, delay_s, rerun, sig, engine):
    """SIGTERM or SIGINT at any moment of a run, whichever engine (filterpy's epochs run in Python, calling compiled
    kernels whose cached code loads at their first call): it ends 0 with every output, or 130 (or killed before it
    started) with the OUTDIR as it was before (none on a first run) and no staging left anywhere."""
    import os
    import signal
    import subprocess
    import sys
    import time

    d = tmp_path_factory.mktemp("k")
    rec = static_nav_csv(d / "imu.csv", n=36000, rate_hz=100.0)
    out = d / "out"
    args = ["navigate", str(rec), "--init-llh", "40,116,0", "--zupt", "all", "--align-s", "20", "-o", str(out),
            "--engine", engine]
    signum = getattr(signal, sig)
    before = None
    if rerun:
        assert main(args) == 0
        before = {p.name: p.read_bytes() for p in out.iterdir()}
    p = subprocess.Popen([sys.executable, "-m", "insthermal.cli", *args], stderr=subprocess.PIPE,
                         stdout=subprocess.DEVNULL)
    time.sleep(delay_s)
    p.send_signal(signum)
    rc = p.wait(timeout=120)
    err = p.stderr.read().decode()
    # a SIGINT while the interpreter is still importing its own startup modules is Python's KeyboardInterrupt,
    # exit 1, before any insthermal code (or its handler) exists: nothing was written yet
    at_startup = (rc == 1 and sig == "SIGINT" and err.rstrip().endswith("KeyboardInterrupt")
                  and "insthermal/cli.py" not in err and "insthermal/navcli.py" not in err)
    # 130: interrupted; -signum: killed while the interpreter was starting or after insthermal had returned
    assert rc in (0, 130, -signum) or at_startup, err[-500:]
    names = {x.name for x in d.iterdir()} | ({x.name for x in out.iterdir()} if out.exists() else set())
    assert not [x for x in names if ".part" in x or "insthermal-stage" in x or x.startswith(".out.")], names
    now = {x.name: x.read_bytes() for x in out.iterdir()} if out.exists() else None
    complete = now is not None and {"solution.csv", "summary.json", "solution.png", OUTPUT_MARKER} <= set(now)
    # never a partial set: the previous outputs (none on a first run), or the whole new one
    assert complete or now == before, sorted(now or [])
    if rc == 0:
        assert complete
    assert os.path.exists(rec)
