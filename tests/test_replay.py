"""Replay my measured drift (issue #13): a scenario driven by the user's own records."""

import sys
from pathlib import Path

import numpy as np
import pytest

from insthermal.metrics import window_average
from insthermal.records import read_record_csv
from sim.scenario import load_scenario, run_scenario

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def records(tmp_path_factory):
    d = tmp_path_factory.mktemp("replay")
    sys.path.insert(0, str(ROOT / "tools"))
    from make_example_records import main as make

    make(d)
    return d


def test_replay_scenario_reproduces_the_records_drift(records):
    d = records
    (d / "replay.toml").write_text('''
[run]
duration_s = 3600.0
imu_rate_hz = 10.0
seed = 4
[site]
latitude_deg = 40.0
[trajectory]
kind = "manoeuvre"
heading_deg = 10.0
[imu]
grade = "navigation"
thermal_record = "warmup_25C.csv"
[thermal]
profile = "warmup"
ambient_c = 25.0
[calibration]
duration_s = 7200.0
profile = "warmup"
ambient_c = 20.0
records = ["warmup_20C.csv", "warmup_22C.csv"]
[aiding]
kind = "gnss"
[compensation]
variants = ["none", "rbf", "rbf+ekf"]
''')
    scn = load_scenario(d / "replay.toml")
    res = run_scenario(scn)
    s = res.summary()
    v = res.variants["none"]
    # the simulated unit's thermal bias, as 60 s averages, is the record's drift (level removed)
    rec = read_record_csv(d / "warmup_25C.csv", carry=False)
    keep = rec.t_s - rec.t_s[0] < 3600.0
    w_rec = window_average(rec.t_s[keep], rec.gyro[keep] / (np.pi / 180 / 3600), 60.0)
    w_sim = window_average(v.t_s, v.gyro_thermal_true_dph, 60.0)
    n = min(len(w_rec), len(w_sim))
    a, b = w_rec[:n] - w_rec[:n].mean(axis=0), w_sim[:n] - w_sim[:n].mean(axis=0)
    # within the noise of a 60 s average of the record (ARW 0.002 °/√h → 0.016 °/h) plus its instability
    assert np.sqrt(np.mean((a - b) ** 2, axis=0)).max() < 0.03, np.sqrt(np.mean((a - b) ** 2, axis=0))
    assert np.all(np.std(a, axis=0) > 0.05)  # there is a drift to reproduce
    # and the question a user asks: how much does compensation buy on this trajectory
    yaw = {k: s[k]["attitude_error_deg"]["yaw"]["rms"] for k in s["variants"]}
    assert yaw["rbf"] < yaw["none"] and yaw["rbf+ekf"] < yaw["none"]
