"""Model files are used or refused field by field, and compare never writes NaN (issue #22, classes 4 and 10)."""

import copy
import json
import math
import re

import numpy as np
import pytest
from conftest import static_nav_csv

from insthermal.cli import main
from insthermal.model import ThermalBiasModel


@pytest.mark.parametrize("edit, match", [
    (lambda d: d["units"].update(bias="deg/h"), "`units` must be"),
    (lambda d: d["units"].update(temperature="K"), "`units` must be"),
    (lambda d: (d["axes"][0].update(axis=2), d["axes"][2].update(axis=0)), r"axes\[0\] says `axis` 2"),
    (lambda d: [a.update(axis=0) for a in d["axes"]], r"axes\[1\] says `axis` 0"),
    (lambda d: d["valid_range"].update(temperature_c=[-40.0, 85.0]), "`valid_range`"),
    (lambda d: d["axes"][1]["network"].update(weights=[str(x) for x in d["axes"][1]["network"]["weights"]]),
     "must hold numbers only"),
    # found by a random campaign over the files (a number where an object belongs)
    (lambda d: d.update(selection=1e308), "`selection` must be a JSON object or null"),
    (lambda d: d.update(params=-1), "`params` must be a JSON object, got int"),
    (lambda d: d.update(normalisation=1e308), "`normalisation` must be a JSON object, got float"),
    (lambda d: d.pop("params"), "missing field `params`"),
    # found by a mutation campaign (seed 97): a field the reader does not know was ignored, silently
    (lambda d: d.update(provenance_extra=1), "unknown field.*'provenance_extra'"),
    (lambda d: d.update(residuals=d["residual"]), "unknown field.*'residuals'"),
    (lambda d: d["normalisation"].update(y_scale=[1.0] * 3), r"`normalisation`: unknown field.*'y_scale'"),
    (lambda d: d["axes"][2].update(enable=False), r"axes\[2\]: unknown field.*'enable'"),
    (lambda d: d["axes"][0]["network"].update(weight=[0.0]), r"`network`: unknown field.*'weight'"),
    # a boolean for a number (seed 100): true was read as 1
    (lambda d: d["params"].update(rate_window_s=True), "`rate_window_s` must be a number of seconds"),
    (lambda d: d["params"].update(n_centers=True), "`n_centers` must be a number"),
    (lambda d: d["params"].update(affine="yes"), "`affine` must be true or false"),
])
def test_an_edited_model_file_is_refused_not_ignored(model_dict, edit, match):
    d = copy.deepcopy(model_dict)
    edit(d)
    with pytest.raises(ValueError, match=match):
        ThermalBiasModel.from_dict(json.loads(json.dumps(d)))
    # the unedited file still loads and predicts the same
    m = ThermalBiasModel.from_dict(json.loads(json.dumps(model_dict)))
    assert np.all(np.isfinite(m.predict(np.array([25.0]))))


def test_compare_skips_rows_without_numbers_and_writes_valid_json(tmp_path, capsys):
    from insthermal.fileio import write_columns_csv

    n = 20
    cols = {"time_s": np.arange(n, dtype=float), "latitude_deg": np.full(n, 40.0), "longitude_deg": np.full(n, 116.0),
            "height_m": np.zeros(n), "roll_deg": np.zeros(n), "pitch_deg": np.zeros(n), "yaw_deg": np.full(n, 10.0)}
    write_columns_csv(tmp_path / "truth.csv", cols)
    sol = dict(cols, roll_deg=np.full(n, 0.01))
    sol["yaw_deg"] = sol["yaw_deg"].copy()
    sol["yaw_deg"][5] = np.nan
    write_columns_csv(tmp_path / "sol.csv", sol)
    assert main(["compare", str(tmp_path / "sol.csv"), str(tmp_path / "truth.csv"), "--json"]) == 0
    cap = capsys.readouterr()
    rep = json.loads(cap.out, parse_constant=lambda c: pytest.fail(f"{c} in the JSON"))
    assert rep["epochs_compared"] == n - 1
    assert rep["attitude_error_deg"]["roll"]["rms"] == pytest.approx(0.01)
    assert "1 row(s) with NaN/empty values at rows 7" in cap.err


@pytest.mark.parametrize("col, value, match", [
    ("latitude_deg", 1e300, r"column latitude_deg: latitude .* at row 9 \(1-based, header = row 1\) is outside"),
    ("height_m", -7e6, r"column height_m: height -7000000.0 at row 9"),
    ("pitch_deg", 95.0, r"column pitch_deg: pitch .* at row 9"),
    ("yaw_deg", 1e300, r"column yaw_deg: 1e\+300 at row 9 .* not an angle"),
])
def test_compare_refuses_a_solution_no_vehicle_can_have_by_row(tmp_path, capsys, col, value, match):
    """Found by a random campaign: a 1e300 latitude made compare's statistics inf and its message "Out of range
    float values are not JSON compliant". An unwrapped yaw of two turns (720°) is still an angle."""
    from insthermal.fileio import write_columns_csv

    n = 20
    cols = {"time_s": np.arange(n, dtype=float), "latitude_deg": np.full(n, 40.0), "longitude_deg": np.full(n, 116.0),
            "height_m": np.zeros(n), "roll_deg": np.zeros(n), "pitch_deg": np.zeros(n),
            "yaw_deg": np.linspace(0.0, 720.0, n)}
    write_columns_csv(tmp_path / "truth.csv", cols)
    assert main(["compare", str(tmp_path / "truth.csv"), str(tmp_path / "truth.csv"), "--json"]) == 0
    capsys.readouterr()
    sol = {k: v.copy() for k, v in cols.items()}
    sol[col][7] = value
    write_columns_csv(tmp_path / "sol.csv", sol)
    assert main(["compare", str(tmp_path / "sol.csv"), str(tmp_path / "truth.csv"), "--json"]) == 2
    assert re.search(match, capsys.readouterr().err)


@pytest.mark.parametrize("gyro_unit, accel_unit, increments, match", [
    ("rad/s", "m/s2", False, "median rotation rate is"),       # a static deg/h record declared rad/s
    ("deg/h", "g", False, "median specific force is"),          # m/s² declared g: 9.8 g
    ("deg/h", "m/s2", True, "median specific force is"),        # rates read as increments
])
def test_navigate_asks_whether_the_unit_is_right(tmp_path, capsys, gyro_unit, accel_unit, increments, match):

    p = static_nav_csv(tmp_path / "imu.csv")
    args = ["navigate", str(p), "--gyro-unit", gyro_unit, "--accel-unit", accel_unit, "--init-llh", "40,116,0",
            "--zupt", "all", "--align-s", "20", "-o", str(tmp_path / "o")] + (["--increments"] if increments else [])
    assert main(args) == 2
    err = capsys.readouterr().err
    assert match in err and "is the unit right" in err
    assert not (tmp_path / "o").exists()


# ---- physically impossible input is refused at every edge, naming it (#22 class 2)
from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from insthermal.aiding import BodyVelocity, PositionFixes, VelocityFixes  # noqa: E402
from insthermal.navigate import NavConfig  # noqa: E402
from insthermal.records import NavRecord  # noqa: E402

_far = st.floats(min_value=7.0, max_value=1e12, allow_nan=False) | st.floats(max_value=-7.0, min_value=-1e12)


@settings(max_examples=40, deadline=None)
@given(lon=_far, h=st.floats(min_value=1.0e5 + 1, max_value=1e12), v=st.floats(min_value=1.0e4 + 1, max_value=1e12))
def test_impossible_aiding_and_initial_states_are_refused_by_name(lon, h, v):
    t = np.arange(1.0, 4.0)
    ok = np.column_stack([np.full(3, 0.7), np.full(3, 2.0), np.zeros(3)])
    for col, val, what in ((1, lon, "longitude"), (2, h, "height")):
        llh = ok.copy()
        llh[1, col] = val
        with pytest.raises(ValueError, match=rf"fixes: {what} .* at row 3 .* outside its physical range"):
            PositionFixes(t, llh, 1.0, name="fixes")
    with pytest.raises(ValueError, match="speed .* outside its physical range"):
        VelocityFixes(t, np.array([[0.0, 0, 0], [v, 0, 0], [0, 0, 0]]), 0.1)
    with pytest.raises(ValueError, match="odometer speed .* outside"):
        BodyVelocity.constraints(t, 0.05, speed_mps=np.array([1.0, v, 1.0]), odometer_sigma_mps=0.1)
    with pytest.raises(ValueError, match="`init_llh` longitude"):
        NavConfig(init_llh=(0.7, lon, 0.0))
    with pytest.raises(ValueError, match=r"`init_rpy`\[1\]"):
        NavConfig(init_rpy=(0.0, math.pi / 2 + abs(lon) / 1e12 + 1e-6, 0.0))
    with pytest.raises(ValueError, match="`init_v_n`"):
        NavConfig(init_v_n=(v, 0.0, 0.0))


@pytest.mark.parametrize("dt, hint", [(1e-6, "µs"), (10.0, "ms read as s")])
def test_an_imu_rate_outside_1_hz_to_10_khz_is_refused(dt, hint):
    t = (np.arange(50) + 1) * dt
    with pytest.raises(ValueError, match=rf"IMU rate is .* outside 1 … 10000 Hz.*{hint}"):
        NavRecord(t, np.zeros((50, 3)), np.zeros((50, 3)))


def test_a_solution_leaving_its_physical_range_stops_the_run():
    from insthermal.navigate import navigate

    n = 2000
    t = (np.arange(n) + 1) / 10.0
    dv = np.tile([0.0, 0.0, -9.80 * 0.1 - 50.0], (n, 1))  # 500 m/s² upward for 200 s: far beyond any vehicle
    rec = NavRecord(t, np.zeros((n, 3)), dv)
    with pytest.raises(ValueError, match=r"leaves its physical range at t = .* nothing written"):
        navigate(rec, None, None, NavConfig(init_llh=(0.7, 2.0, 0.0), init_rpy=(0.0, 0.0, 0.0), vertical="free"))


@pytest.mark.parametrize("extra, match", [
    (["--zupt", "all", "--gyro-arw", "1e300"], "`gyro_arw` = .* is beyond any unit"),            # OverflowError
    (["--zupt", "all", "--zupt-sigma", "1e300"], "`sigma_mps` above 10000"),                      # 'infs or NaNs'
    (["--zupt", "all", "--zupt-rate", "1e7"], "--zupt-rate 1e\\+07 Hz is above the IMU rate"),     # killed (memory)
    (["--nhc", "--output-interval-s", "1e-9"], "--output-interval-s 1e-09 s must lie between"),   # 'out of memory'
    (["--zupt", "all", "--gyro-bias-sigma", "1e300"], "`gyro_bias_sigma` = .* is beyond any unit"),
])
def test_absurd_options_end_in_one_line_naming_them(tmp_path, capsys, extra, match):

    p = static_nav_csv(tmp_path / "imu.csv")
    assert main(["navigate", str(p), "--init-llh", "40,116,0", "--align-s", "20", "-o", str(tmp_path / "o")]
                + extra) == 2
    err = [x for x in capsys.readouterr().err.splitlines() if not x.startswith(("warning:", "ZUPT"))]
    assert len(err) == 1 and re.search(match, err[0]), err


def test_a_corrupt_sample_is_named_with_its_row(tmp_path, capsys):

    g = np.full(600, 11.52)
    g[100] = 1e30  # deg/h: a corrupt row (it made a ZeroDivisionError, then "not static")
    p = static_nav_csv(tmp_path / "imu.csv", gyro_x=g)
    assert main(["navigate", str(p), "--init-llh", "40,116,0", "--zupt", "all", "--align-s", "20", "-o",
                 str(tmp_path / "o")]) == 2
    assert "gyro sample at row 102" in capsys.readouterr().err
