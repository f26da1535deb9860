"""Real logs: still windows anywhere, a given heading, the mounting, dropped samples, and a filter that says when
its errors outgrow its σ (issue #20)."""

import json
import math

import numpy as np
import pytest

from insthermal.alignment import coarse_alignment, find_still_spans
from insthermal.cli import main
from insthermal.fileio import write_columns_csv
from insthermal.navigate import NavConfig, NavigationWarning, navigate
from insthermal.records import NavRecord, RecordWarning, read_nav_csv
from insthermal.rotation import euler_to_dcm


def _static_then_moving(rate=100.0, still=((0, 20), (50, 80)), seconds=90.0, rpy_deg=(2.0, -1.0, 40.0), seed=0,
                        lat_deg=40.0):
    """A unit still in the given spans and shaken (rotation ±30 °/s, ±2 m/s² swings) between them; gravity and the
    earth rate in body axes at the attitude ``rpy_deg``, white noise of a MEMS-class unit."""
    from insthermal import earth

    rng = np.random.default_rng(seed)
    n = int(seconds * rate)
    t = (np.arange(n) + 1) / rate
    C_nb = euler_to_dcm(np.radians(rpy_deg))
    lat = math.radians(lat_deg)
    g_n = np.array([0.0, 0.0, earth.gravity(lat, 0.0)])
    w_n = earth.OMEGA_IE * np.array([math.cos(lat), 0.0, -math.sin(lat)])
    f_b = np.tile(C_nb.T @ -g_n, (n, 1))
    w_b = np.tile(C_nb.T @ w_n, (n, 1))
    moving = np.ones(n, dtype=bool)
    for a, b in still:
        moving &= ~((t > a) & (t <= b))
    ph = 2 * np.pi * 0.7 * t
    w_b[moving] += np.radians(30.0) * np.column_stack([np.sin(ph), np.cos(ph), np.sin(0.5 * ph)])[moving]
    f_b[moving] += 2.0 * np.column_stack([np.cos(ph), np.sin(ph), np.zeros(n)])[moving]
    w_b += np.radians(0.005) * np.sqrt(rate) * rng.standard_normal((n, 3))
    f_b += 0.002 * np.sqrt(rate) * rng.standard_normal((n, 3))
    return t, w_b, f_b


def test_still_spans_are_found_wherever_they_are():
    t, w, f = _static_then_moving()
    rec = NavRecord.from_rates(t, w, f)
    sp = find_still_spans(rec, max_rate_dev_dps=0.1, max_accel_dev_mps2=0.1)
    assert sp.shape == (2, 2)
    # inside the true still spans, and covering most of each
    assert sp[0, 0] >= 0.0 and sp[0, 1] <= 20.0 + 1e-9 and sp[0, 1] - sp[0, 0] > 17.0
    assert sp[1, 0] >= 50.0 and sp[1, 1] <= 80.0 + 1e-9 and sp[1, 1] - sp[1, 0] > 27.0
    # alignment on the later window: levelling to the noise (b/g-free here), the heading given
    al = coarse_alignment(rec, math.radians(40.0), 0.0, window_s=tuple(sp[1]), heading=math.radians(40.0))
    assert np.degrees(al.rpy[:2]) == pytest.approx([2.0, -1.0], abs=0.02)
    assert np.degrees(al.rpy[2]) == pytest.approx(40.0)
    with pytest.raises(ValueError, match="at least 2 s"):
        coarse_alignment(rec, math.radians(40.0), 0.0, window_s=(50.0, 51.0))
    with pytest.raises(ValueError, match="not static in the alignment window"):
        coarse_alignment(rec, math.radians(40.0), 0.0, window_s=(15.0, 30.0))


def _csv(path, t, w, f, C_sb=None):
    """Write rates in deg/s and g, rotated into a sensor frame by C_sb (sensor ← body)."""
    C_sb = np.eye(3) if C_sb is None else C_sb
    ws, fs = w @ C_sb.T, f @ C_sb.T
    cols = {"time_s": t}
    for i, a in enumerate("xyz"):
        cols[f"gyro_{a}"] = np.degrees(ws[:, i])
    for i, a in enumerate("xyz"):
        cols[f"accel_{a}"] = fs[:, i] / 9.80665
    write_columns_csv(path, cols)
    return path


def test_a_consumer_unit_needs_a_heading_and_its_mounting(tmp_path, capsys):
    """A consumer board mounted upside down, still, rolled and turned, still again (the simulator's record: every
    error of its datasheet drawn, motion and gravity consistent). It cannot gyrocompass and says so; given a
    heading it levels through its mounting, and in both still spans its tilt is within 3σ of the truth — after the
    turns too, where the accelerometers' 1.5 % scale factor moved their error by 7 mg (0.4°): before the filter was
    told of it, the second span's roll was 6–15σ off on six seeds out of six."""
    from insthermal.fileio import read_table_csv
    from insthermal.rotation import quat_to_euler
    from sim import trajectory as tj

    segs = (tj.Segment("hold", 30.0), tj.Segment("rotate", 10.0, 30.0, axis="roll"),
            tj.Segment("rotate", 10.0, 90.0, axis="yaw"), tj.Segment("rotate", 10.0, -30.0, axis="roll"),
            tj.Segment("hold", 30.0))
    traj = tj.manoeuvre(segs, 90.0, 100.0, 40.0)
    rec, _, spec = _consumer_unit(traj, seed=0)
    # the board lies upside down in the body: sensor z up (body z down), sensor y to the left
    p = _csv(tmp_path / "imu.csv", rec.t_s, rec.dtheta / rec.dt, rec.dv / rec.dt, C_sb=np.diag([1.0, -1.0, -1.0]))
    board = tmp_path / "board.toml"
    board.write_text(spec.to_toml().replace('axes = ["x", "y", "z"]', 'axes = ["x", "-y", "-z"]')
                     .replace('gyro_unit = "deg/h"', 'gyro_unit = "deg/s"').replace('accel_unit = "m/s2"',
                                                                                  'accel_unit = "g"'))
    out = tmp_path / "out"
    base = ["navigate", str(p), "--imu", str(board), "--init-llh", "40,0,0", "--zupt", "auto", "-o", str(out)]
    # it cannot gyrocompass: it says so instead of trying
    assert main(base) == 2
    assert "cannot find north by gyrocompassing; give --init-heading" in capsys.readouterr().err
    assert main(base + ["--init-heading", "0,5", "--align", "auto"]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["alignment"]["heading"] == "given"
    _, sol, _ = read_table_csv(out / "solution.csv", ("time_s", "roll_deg", "pitch_deg", "sigma_roll_deg",
                                                      "sigma_pitch_deg", "accel_bias_x_ug", "sigma_accel_bias_x_ug"))
    t = sol["time_s"]
    true = np.degrees(np.array([quat_to_euler(traj.q_nb[i]) for i in np.round(t / traj.dt).astype(int)]))
    # levelled in body axes through the mounting (not 180° off), within 3σ of the truth (the bias tilts it by b/g)
    assert np.all(np.abs(np.array(s["alignment"]["rpy_deg"][:2]) - true[0, :2])
                  < 3 * np.array(s["alignment"]["initial_sigma_deg"][:2]))
    # in both still spans the tilt is within 3σ of the truth
    still = ((t > 2.0) & (t <= 30.0)) | ((t > 62.0) & (t <= 90.0))
    assert np.all(np.abs(sol["roll_deg"] - true[:, 0])[still] < 3 * sol["sigma_roll_deg"][still])
    assert np.all(np.abs(sol["pitch_deg"] - true[:, 1])[still] < 3 * sol["sigma_pitch_deg"][still])
    assert np.all(sol["sigma_accel_bias_x_ug"] > 0)
    # its heading σ of 5° is past the small-angle model, and the summary says so
    assert s["small_angle"]["axis"] == "D"


def test_dropped_samples_of_a_rate_log_are_bridged_and_said(tmp_path):
    t, w, f = _static_then_moving(still=((0, 90),))
    keep = np.ones(t.size, dtype=bool)
    keep[[1000, 2000, 2001, 5000]] = False  # a logger that drops a sample now and then
    p = _csv(tmp_path / "imu.csv", t[keep], w[keep], f[keep])
    with pytest.warns(RecordWarning, match=r"3 gap\(s\) of up to 2 dropped sample\(s\).*bridged"):
        rec = read_nav_csv(p, gyro_unit="deg/s", accel_unit="g")
    # the angle of a held rate is kept: the integrated rotation differs from the full log's only by the noise of the
    # four dropped samples (0.05 °/s each over 10 ms: 5σ of their sum is 8.7e-5 rad), not by their earth rate
    full = NavRecord.from_rates(t, w, f)
    assert rec.dtheta.sum(axis=0) == pytest.approx(full.dtheta.sum(axis=0), abs=5 * 2 * np.radians(0.05) * 0.01)
    # a gap of more than five samples is not bridged
    keep[3000:3010] = False
    p2 = _csv(tmp_path / "gap.csv", t[keep], w[keep], f[keep])
    with pytest.raises(ValueError, match="irregular IMU interval"):
        read_nav_csv(p2, gyro_unit="deg/s", accel_unit="g")


def test_a_filter_told_the_wrong_unit_says_so():
    """A tactical-grade filter on a MEMS-class record: the accelerometer bias estimate leaves what its prior allows
    by far, and the navigator names it (it used to exit 0 with the filter over-confident)."""
    t, w, f = _static_then_moving(still=((0, 90),), seconds=90.0)
    f = f + np.array([0.3, 0.0, 0.0])  # a 30 mg accelerometer bias
    rec = NavRecord.from_rates(t, w, f)
    from insthermal.aiding import Zupt
    from insthermal.tuning import nav_config

    cfg = nav_config("tactical-fog", rec, init_llh=(math.radians(40.0), 0.0, 0.0), init_rpy=(0.0, 0.0, 0.0),
                     tilt_sigma_deg=0.05, heading_sigma_deg=1.0)
    z = Zupt.from_intervals([[1.0, 90.0]], 1.0, 0.01)
    with pytest.warns(NavigationWarning, match=r"accelerometer bias estimate .* of what its prior allows"):
        sol = navigate(rec, z, None, cfg)
    assert sol.summary()["bias_departure"]["accelerometer"]["max_sigma"] > 5


def test_a_short_run_whose_aiding_disagrees_is_warned_over_the_run():
    t, w, f = _static_then_moving(still=((0, 90),), seconds=40.0)
    rec = NavRecord.from_rates(t, w, f)
    from insthermal.aiding import Zupt

    z = Zupt(np.arange(1.0, 40.0), 0.01, np.full((39, 3), 0.05))  # 5 cm/s of motion told as 1 cm/s
    with pytest.warns(NavigationWarning, match="zupt updates disagree with the filter over the run"):
        sol = navigate(rec, z, None, NavConfig(init_llh=(math.radians(40.0), 0.0, 0.0), init_rpy=(0.0, 0.0, 0.0)))
    assert sol.summary()["run_nis"]["zupt"]["nis_per_dof"] > 5


def test_the_mounting_is_a_rotation_of_the_record(tmp_path):
    """The same motion logged by a unit mounted rotated, with that mounting in its specification, gives the same
    solution as the unrotated log."""
    t, w, f = _static_then_moving(still=((0, 30), (60, 90)), rpy_deg=(1.0, 2.0, 30.0))
    C_sb = euler_to_dcm(np.radians([0.0, 0.0, 90.0])).T  # the sensor turned 90° about body z
    a = _csv(tmp_path / "a.csv", t, w, f)
    b = _csv(tmp_path / "b.csv", t, w, f, C_sb=C_sb)
    spec = tmp_path / "s.toml"
    from insthermal.imuspec import load_imu_spec

    text = load_imu_spec("industrial-mems").to_toml()
    spec.write_text(text)
    turned = tmp_path / "t.toml"
    turned.write_text(text.replace('axes = ["x", "y", "z"]', "rpy_deg = [0.0, 0.0, 90.0]"))
    for rec, sp, out in ((a, spec, "oa"), (b, turned, "ob")):
        assert main(["navigate", str(rec), "--imu", str(sp), "--accel-unit", "g", "--init-llh", "40,116,0",
                     "--zupt", "auto", "--init-heading", "30", "--align", "auto", "-o", str(tmp_path / out)]) == 0
    from insthermal.fileio import read_table_csv

    cols = ("roll_deg", "pitch_deg", "yaw_deg", "v_north_mps", "height_m")
    _, sa, _ = read_table_csv(tmp_path / "oa" / "solution.csv", cols)
    _, sb, _ = read_table_csv(tmp_path / "ob" / "solution.csv", cols)
    for c in cols:
        np.testing.assert_allclose(sb[c], sa[c], atol=1e-6 if c != "height_m" else 1e-5)


def _consumer_unit(traj, seed):
    """A consumer-class MEMS unit on a trajectory (the simulator's record and truth: every error of the shipped
    consumer-mems datasheet drawn, no thermal law) and the datasheet it has."""
    from sim.closedloop import make_imu_record
    from sim.imu import CONSUMER, ImuErrorModel, datasheet
    from sim.thermal import ThermalProfile, sensor_reading, simulate_thermal

    th = simulate_thermal(ThermalProfile("warmup", 20.0), traj.n_steps * traj.dt + 2)
    rec, truth = make_imu_record(traj, ImuErrorModel(CONSUMER, seed=seed, thermal=False), th, sensor_reading(th), 100)
    return rec, truth, datasheet(CONSUMER, thermal=False)


def _parked_consumer_unit(seed, seconds=60.0):
    """:func:`_consumer_unit` parked at 40° N, with ZUPTs at 1 Hz."""
    from sim import trajectory as tj
    from sim.closedloop import make_aiding

    traj = tj.static(seconds, 100.0, 40.0, rpy_deg=(1.0, -2.0, 30.0))
    rec, truth, spec = _consumer_unit(traj, seed)
    return traj, rec, truth, make_aiding(traj, truth, "zupt", 0.01, seed + 2), spec


def test_a_still_window_gives_a_unit_that_cannot_gyrocompass_its_gyro_bias():
    """Parked, a consumer unit's heading is seen by no aiding, so it drifts by the vertical gyro bias — 10 °/s at
    1σ — unless the still window's mean rate is taken as the bias (less the earth rate). And a tilt cannot be told
    from the accelerometer bias there: its σ must stay at b/g. With the Jacobian at the estimate, which the ZUPTs'
    tilt corrections turn, it fell to a third in a minute while the error stayed (12 seeds: tilt (e/σ)² 5.1 / 4.1);
    a still span holds its first attitude (0.87 / 0.60)."""
    from insthermal.tuning import nav_config
    from sim.closedloop import judge

    z2, tilt_ratio = [], []
    for seed in range(6):
        traj, rec, truth, aids, spec = _parked_consumer_unit(seed)
        heading = math.radians(30.0 + 5.0 * np.random.default_rng(seed).standard_normal())
        cfg = nav_config(spec, rec, init_llh=(float(traj.lat[0]), float(traj.lon[0]), 0.0), init_heading=heading,
                         heading_sigma_deg=5.0, align_s=20.0)
        with pytest.warns(NavigationWarning):  # its heading σ of 5° is past the small-angle model: said
            sol = navigate(rec, aids, None, cfg)
        al = sol.info["alignment"]
        # the window's bias: within 3σ of the truth's mean over the window, and its σ tens of °/h, not 36,000
        b_true = np.degrees(truth.gyro_bias[truth.idx * 0.01 <= 20.0].mean(axis=0)) * 3600.0
        err = np.asarray(al["gyro_bias_dph"]) - b_true
        assert np.all(np.abs(err) < 3 * np.asarray(al["gyro_bias_sigma_dph"])), (seed, err, al)
        assert max(al["gyro_bias_sigma_dph"]) < 60.0
        r = judge(sol, traj, truth)
        sig = np.sqrt(np.einsum("kii->ki", sol.P_att))
        # the heading keeps (about) the σ it was given, and its error is inside 3σ of it
        assert sig[-1, 2] < math.radians(5.5) and abs(r.att_err[-1, 2]) < 3 * sig[-1, 2], (seed, r.att_err[-1])
        tilt_ratio.append(sig[-1, :2] / sig[0, :2])
        z2.append((r.att_err[:, :2] / sig[:, :2]) ** 2)
    assert np.min(tilt_ratio) > 0.9, tilt_ratio
    assert np.mean(z2) < 2.0, np.mean(z2, axis=(0, 1))


def test_the_alignment_takes_a_consumer_unit_that_reads_one_g_six_percent_off():
    t, w, f = _static_then_moving(still=((0, 90),), seconds=30.0)
    lat = math.radians(40.0)
    low = NavRecord.from_rates(t, w, 0.94 * f)  # a 40 mg bias and a 1.5 % scale factor along gravity: 1.5σ
    with pytest.raises(ValueError, match="not about 1 g"):
        coarse_alignment(low, lat, 0.0, 20.0)  # no bias σ told: 5 % of g
    al = coarse_alignment(low, lat, 0.0, 20.0, accel_bias_sigma_mps2=0.39)
    assert np.degrees(al.rpy[:2]) == pytest.approx([2.0, -1.0], abs=0.05)
    # a record in m/s² read as g is refused whatever the bias σ
    with pytest.raises(ValueError, match="check --accel-unit"):
        coarse_alignment(NavRecord.from_rates(t, w, 9.80665 * f), lat, 0.0, 20.0, accel_bias_sigma_mps2=0.39)
