"""The navigator on records: known answers, alignment closed forms, rates vs increments, CLI round trip."""

import json
import math
import subprocess
import sys
import warnings

import numpy as np
import pytest
from scipy.stats import chi2

from insthermal import earth
from insthermal.alignment import coarse_alignment
from insthermal.cli import main
from insthermal.navigate import NavConfig, NavigationWarning, navigate
from insthermal.records import NavRecord, PositionFixes, Zupt, read_nav_csv, write_columns_csv
from insthermal.rotation import small_angle_error
from insthermal.units import ARCMIN, DPH_TO_RPS
from sim import trajectory as tj
from sim.closedloop import judge, make_aiding, make_imu_record
from sim.imu import ImuErrorModel, get_preset
from sim.scenario import SCENARIO_DIR
from sim.thermal import ThermalProfile, sensor_reading, simulate_thermal


def _record(traj, imu, m=None):
    sol = simulate_thermal(ThermalProfile("constant", 20.0), traj.n_steps * traj.dt + 2)
    m = m or int(round(1.0 / traj.dt))
    return make_imu_record(traj, imu, sol, sensor_reading(sol), m)


def _increment_columns(rec):
    """The increments CSV columns of a record (rad, m/s per row)."""
    cols = {"time_s": rec.t_s}
    for i, a in enumerate("xyz"):
        cols[f"gyro_{a}"] = rec.dtheta[:, i]
    for i, a in enumerate("xyz"):
        cols[f"accel_{a}"] = rec.dv[:, i]
    return cols


def _init(traj):
    from sim.closedloop import initial_rpy

    return dict(init_llh=(float(traj.lat[0]), float(traj.lon[0]), float(traj.h[0])), init_v_n=tuple(traj.v_n[0]),
                init_rpy=tuple(initial_rpy(traj)))


@pytest.mark.parametrize("rate_hz", [1, 10, 100, 1000])
def test_ideal_record_navigates_to_the_truth_at_every_rate(rate_hz):
    """Error-free increments of a manoeuvre, free inertial: the solution is the truth (any IMU rate)."""
    dur = 120.0 if rate_hz < 1000 else 30.0
    traj = tj.manoeuvre(tj.LAND_VEHICLE, dur, rate_hz, 40.0, heading_deg=30) if rate_hz >= 10 else \
        tj.static(dur, rate_hz, 40.0, rpy_deg=(3.0, -2.0, 75.0))
    imu = ImuErrorModel(get_preset("navigation"), seed=0, noise=False, thermal=False)  # no sensor error at all
    rec, truth = _record(traj, imu)
    assert np.all(truth.gyro_bias == 0)
    sol = navigate(rec, None, None, NavConfig(vertical="free", **_init(traj)))
    res = judge(sol, traj, truth)
    # the mechanization inverts the ideal increments to rounding, whatever the rate
    assert np.abs(res.att_err).max() < 1e-10  # rad: rounding over 10⁴–10⁵ steps
    assert np.abs(res.pos_err).max() < 1e-6
    assert np.abs(res.vel_err).max() < 1e-9


def test_rates_and_increments_give_the_same_solution(tmp_path):
    traj = tj.manoeuvre(tj.LAND_VEHICLE, 300.0, 50, 40.0, heading_deg=30)
    rec, truth = _record(traj, ImuErrorModel(get_preset("tactical"), seed=4))
    aids = make_aiding(traj, truth, "position", 0.5, 7)
    cols = {"time_s": rec.t_s}
    w, f = rec.omega_ib_b, rec.f_ib_b
    for i, a in enumerate("xyz"):
        cols[f"gyro_{a}"] = w[:, i] / (math.pi / 180)  # deg/s
    for i, a in enumerate("xyz"):
        cols[f"accel_{a}"] = f[:, i] / 9.80665  # g
    write_columns_csv(tmp_path / "rates.csv", cols)
    write_columns_csv(tmp_path / "inc.csv", _increment_columns(rec))
    r1 = read_nav_csv(tmp_path / "rates.csv", gyro_unit="deg/s", accel_unit="g")
    r2 = read_nav_csv(tmp_path / "inc.csv", increments=True)
    cfg = NavConfig(**_init(traj))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NavigationWarning)
        s0, s1, s2 = (navigate(r, aids, None, cfg) for r in (rec, r1, r2))
    for s in (s1, s2):
        np.testing.assert_allclose(s.llh[:, :2], s0.llh[:, :2], rtol=0, atol=1e-12)
        np.testing.assert_allclose(s.q_nb, s0.q_nb, rtol=0, atol=1e-10)
        np.testing.assert_allclose(s.gyro_bias, s0.gyro_bias, rtol=0, atol=1e-13)


@pytest.mark.parametrize("rpy_deg,lat_deg,seed", [((0.0, 0.0, 0.0), 40.0, 1), ((25.0, -15.0, 120.0), 40.0, 2),
                                                   ((-170.0, 10.0, -60.0), -33.0, 3), ((5.0, 60.0, 200.0), 60.0, 4)])
def test_coarse_alignment_closed_form(rpy_deg, lat_deg, seed):
    """Levelling within 2·b/g (+ noise), heading within 1.5·ε_E/(Ω cos L) + 3σ of the gyro noise.

    b: horizontal accelerometer bias (n frame); ε_E: east gyro bias; σ = ARW/√T / (Ω cos L).
    """
    spec = get_preset("navigation")
    align_s, rate = 300.0, 20
    traj = tj.static(align_s + 10, rate, lat_deg, rpy_deg=rpy_deg)
    imu = ImuErrorModel(spec, seed=seed, noise=True, thermal=False)
    rec, truth_s = _record(traj, imu)
    # the truth of the biases over the window, resolved in n
    imu2 = ImuErrorModel(spec, seed=seed, noise=True, thermal=False)
    dth, dv = traj.increments()
    n = int(align_s * rate)
    _, _, tr = imu2.corrupt(dth[:n], dv[:n], traj.dt, None)
    C = traj.initial_state().C_nb
    eps_n = C @ tr.gyro_bias.mean(axis=0)
    b_n = C @ tr.accel_bias.mean(axis=0)
    al = coarse_alignment(rec, math.radians(lat_deg), 0.0, align_s)
    from insthermal.rotation import euler_to_quat

    psi = small_angle_error(euler_to_quat(al.rpy), traj.q_nb[0])
    g = earth.gravity(math.radians(lat_deg), 0.0)
    om = earth.OMEGA_IE * math.cos(math.radians(lat_deg))
    vrw_noise = spec.accel_vrw_mpsph / 60 / math.sqrt(align_s) / g
    arw_noise = spec.gyro_arw_dpsh * math.radians(1) / 60 / math.sqrt(align_s) / om
    tilt = math.hypot(psi[0], psi[1])
    assert tilt < 2 * math.hypot(b_n[0], b_n[1]) / g + 3 * vrw_noise, (tilt, b_n)
    assert abs(psi[2]) < 1.5 * abs(eps_n[1]) / om + 3 * arw_noise, (psi[2] / ARCMIN, eps_n / DPH_TO_RPS)
    # and the error is the closed form itself, not just bounded: ψ_D ≈ −ε_E/(Ω cos L) within the noise
    assert abs(psi[2] + eps_n[1] / om) < 0.5 * abs(eps_n[1]) / om + 3 * arw_noise


def _self_aligned_z(segments, dur, seeds=200):
    """(e/σ) of the attitude (seeds, K, 3) of a static-start navigation-grade unit aligned by ``navigate`` itself
    over its first 60 s, with ZUPTs throughout (the trajectory never translates)."""
    from insthermal.tuning import nav_config

    z = []
    for seed in range(seeds):
        traj = tj.manoeuvre(segments, dur, 10, 40.0, heading_deg=30)
        rec, truth = _record(traj, ImuErrorModel(get_preset("navigation"), seed=seed, noise=True, thermal=False))
        cfg = nav_config("navigation-fog", rec, init_llh=(float(traj.lat[0]), float(traj.lon[0]), float(traj.h[0])),
                         align_s=60.0)
        with warnings.catch_warnings():
            # a minute or two of ZUPTs: the NIS monitor's verdict on so short a run is not what these tests are about
            warnings.simplefilter("ignore", NavigationWarning)
            sol = navigate(rec, make_aiding(traj, truth, "zupt", 0.001, seed), None, cfg)
        z.append(judge(sol, traj, truth).att_err / np.sqrt(np.diagonal(sol.P_att, axis1=1, axis2=2)))
    return np.array(z), sol


def test_a_self_aligned_start_has_the_sigma_of_its_alignment():
    """A short alignment is noise-limited: over 60 s a navigation-grade FOG's ARW gives 0.078° of heading against the
    0.056° its bias does. Over 200 seeds of a static unit aligned by ``navigate`` itself, after the filter has seen
    the window's ZUPTs, the attitude error over its σ is χ²(1) per axis: the mean of (e/σ)² lies in the 95 % band
    of χ²(200)/200 (told the bias term alone, the heading's was 3.3)."""
    z, sol = _self_aligned_z((tj.Segment("hold", 70.0),), 70.0)
    lo, hi = chi2.ppf([0.025, 0.975], 200) / 200
    mean_z2 = np.mean(np.square(z[:, -1]), axis=0)
    assert np.all((mean_z2 > lo) & (mean_z2 < hi)), mean_z2
    # the heading σ is the quadrature sum of the bias term (turn-on and instability) and the window's noise
    om = earth.OMEGA_IE * math.cos(math.radians(40.0))
    noise = get_preset("navigation").gyro_arw_dpsh * math.radians(1) / 60 / math.sqrt(60.0) / om
    bias = math.hypot(0.01, 0.005) * DPH_TO_RPS / om
    assert math.sqrt(sol.P_att[-1, 2, 2]) == pytest.approx(math.hypot(bias, noise), rel=0.15)


def test_a_self_aligned_start_stays_honest_through_a_turn():
    """The levelling makes the tilt the accelerometer bias itself (ψ_N = −(C b)_E/g, ψ_E = (C b)_N/g) and the
    gyrocompass makes the heading the east gyro bias over Ω cos L: the initial covariance says so. A 90° turn in
    place then separates tilt from bias; over 200 seeds the mean (e/σ)² of every axis 40 s after the turn lies in
    the χ²(200)/200 band (held independent, the tilts' had been 1.8–2.2 and the heading's 1.6)."""
    segs = (tj.Segment("hold", 60.0), tj.Segment("rotate", 20.0, 90.0, axis="yaw"), tj.Segment("hold", 40.0))
    z, _ = _self_aligned_z(segs, 120.0)
    lo, hi = chi2.ppf([0.025, 0.975], 200) / 200
    mean_z2 = np.mean(np.square(z[:, -1]), axis=0)
    assert np.all((mean_z2 > lo) & (mean_z2 < hi)), mean_z2


def test_a_still_unit_is_told_no_more_heading_than_its_gyrocompass_gives():
    """Still, the heading is seen only with the east gyro bias (the east tilt drifts at Ω cos L·ψ_D + ε_E): from a
    told heading σ_h and an east bias σ_ε the filter can know it to 1/√(1/σ_h² + (Ω cos L/σ_ε)²) at best, however
    long the ZUPTs go on. A tactical unit (1 °/h turn-on) told its heading to 5°: 211.6′. Its F had taken the epoch's
    mean specific force, whose noise couples the heading into the velocity error as a manoeuvre would, and told it
    138′ after an hour (self-aligned through the chamber cycle it then reached attitude ANEES 14.6). At a still
    epoch F takes the gravity reaction (``errordynamics.at_rest``): the bound holds, and the σ is no
    more than the instability and the ARW add to it."""
    from insthermal.tuning import nav_config

    traj = tj.static(3600.0, 4, 40.0)
    rec, truth = _record(traj, ImuErrorModel(get_preset("tactical"), seed=1, noise=True, thermal=False))
    cfg = nav_config("tactical-fog", rec, heading_sigma_deg=5.0, **_init(traj))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NavigationWarning)
        sol = navigate(rec, make_aiding(traj, truth, "zupt", 0.01, 3), None, cfg)
    om = earth.OMEGA_IE * math.cos(math.radians(40.0))
    s_h, s_e = math.radians(5.0), cfg.ekf.gyro_bias_sigma[1] / om
    bound = 1.0 / math.sqrt(1.0 / s_h**2 + 1.0 / s_e**2)
    head = np.sqrt(sol.P_att[:, 2, 2])
    late = sol.t_s > 600.0
    assert np.all(head[late] > 0.99 * bound), (head[late].min() / ARCMIN, bound / ARCMIN)
    assert head[-1] < 1.06 * bound, (head[-1] / ARCMIN, bound / ARCMIN)


def test_alignment_refuses_a_moving_unit():
    traj = tj.manoeuvre(tj.LAND_VEHICLE, 400.0, 10, 40.0)
    rec, _ = _record(traj, ImuErrorModel(get_preset("navigation"), seed=1, noise=False, thermal=False))
    with pytest.raises(ValueError, match="not static in the alignment window"):
        coarse_alignment(rec, math.radians(40.0), 0.0, 300.0)


def test_zupt_at_the_imu_rate_and_outside_aiding():
    traj = tj.static(60.0, 10, 40.0)
    rec, truth = _record(traj, ImuErrorModel(get_preset("navigation"), seed=1), m=1)
    z = make_aiding(traj, truth, "zupt", 0.01, 3)
    sol = navigate(rec, z, None, NavConfig(**_init(traj), output_interval_s=0.1))
    assert len(sol) == 600 and sol.updates["zupt"].stats()["used"] == 600
    late = Zupt(np.arange(100.0, 110.0), 0.01)
    with pytest.raises(ValueError, match="no zupt aiding inside the record's span"):
        navigate(rec, late, None, NavConfig(**_init(traj)))
    half = Zupt(np.arange(50.0, 70.0), 0.01)
    with pytest.warns(NavigationWarning, match="9 of 20 zupt measurement"):
        s = navigate(rec, half, None, NavConfig(**_init(traj)))
    assert s.updates["zupt"].stats()["dropped_outside_record"] == 9  # 50…60 s are inside


def test_nis_monitor_warns_for_a_filter_told_a_wrong_noise_level():
    traj = tj.manoeuvre(tj.LAND_VEHICLE, 600.0, 10, 40.0, heading_deg=30)
    rec, truth = _record(traj, ImuErrorModel(get_preset("tactical"), seed=2, noise=True, thermal=False))
    fixes = make_aiding(traj, truth, "position", 2.0, 5)[0]
    lie = PositionFixes(fixes.t_s, fixes.llh, 0.2)  # the fixes are 2 m, the filter is told 0.2 m
    from insthermal.ekf import EKFConfig

    cfg = EKFConfig(gyro_arw=2e-5, accel_vrw=3e-4, gyro_bias_sigma=(3e-6,) * 3, accel_bias_sigma=(1e-2,) * 3,
                    att_sigma_rad=(1e-3, 1e-3, 1e-2))
    with pytest.warns(NavigationWarning, match="disagrees with its measurements"):
        sol = navigate(rec, lie, None, NavConfig(ekf=cfg, **_init(traj)))
    assert sol.summary()["nis_monitor"]["epochs_flagged"] > 0


def test_fixes_from_another_place_are_named_as_the_cause():
    """Position fixes 1° of latitude (111 km) from the given initial position: the filter's biases then run away
    and the bias warning blames the unit; a warning first names the fixes against --init-llh. The same
    fixes where they belong say nothing of the kind."""
    traj = tj.manoeuvre(tj.LAND_VEHICLE, 120.0, 10, 40.0, heading_deg=30)
    rec, truth = _record(traj, ImuErrorModel(get_preset("navigation"), seed=2, noise=True, thermal=False))
    fixes = make_aiding(traj, truth, "position", 0.5, 5)[0]
    far = PositionFixes(fixes.t_s, fixes.llh + np.array([math.radians(1.0), 0.0, 0.0]), 0.5)
    with pytest.warns(NavigationWarning, match=r"first position fix \(t = 1.000 s\) is 1.11e\+05 m from the initial"):
        navigate(rec, far, None, NavConfig(**_init(traj)))
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        navigate(rec, fixes, None, NavConfig(**_init(traj)))
    assert not [x for x in w if "first position fix" in str(x.message)]


def test_zero_velocity_updates_on_a_moving_vehicle_are_named_as_the_cause():
    """``--zupt all`` on a vehicle the position fixes show moving: a warning names the ZUPTs against the fixes (the
    bias warning that follows would blame the unit); ZUPTs in the vehicle's still start only say nothing."""
    traj = tj.manoeuvre(tj.LAND_VEHICLE, 180.0, 10, 40.0, heading_deg=30)
    rec, truth = _record(traj, ImuErrorModel(get_preset("navigation"), seed=2, noise=True, thermal=False))
    fixes = make_aiding(traj, truth, "position", 0.5, 5)[0]
    speed = np.linalg.norm(traj.v_n, axis=1)
    still_end = float(np.flatnonzero(speed > 0.05)[0] * traj.dt) if np.any(speed > 0.05) else 0.0
    assert still_end > 5.0  # the manoeuvre starts still
    every = Zupt(np.arange(1.0, 180.0), 0.01)
    with pytest.warns(NavigationWarning, match=r"of 179 zero-velocity updates .* fall where the position or velocity "
                                               r"fixes show the unit moving"):
        navigate(rec, [fixes, every], None, NavConfig(**_init(traj)))
    start = Zupt(np.arange(1.0, np.floor(still_end)), 0.01)
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        navigate(rec, [fixes, start], None, NavConfig(**_init(traj)))
    assert not [x for x in w if "zero-velocity updates" in str(x.message)]


def _simulate_records(tmp_path, scenario="land_vehicle_position.toml", duration_s=900.0):
    """A shipped scenario shortened to ``duration_s`` (a 1800 s bench run, a 20 Hz IMU), simulated with --records
    from the shell: (its summary, the records directory)."""
    text = (SCENARIO_DIR / scenario).read_text()
    text = text.replace("duration_s = 3600.0", f"duration_s = {duration_s}").replace("duration_s = 7200.0",
                                                                                     "duration_s = 1800.0")
    scn = tmp_path / "small.toml"
    scn.write_text(text.replace("imu_rate_hz = 100.0", "imu_rate_hz = 20.0"))
    out = tmp_path / "sim"
    r = subprocess.run([sys.executable, "-m", "insthermal.cli", "simulate", str(scn), "-o", str(out), "--records",
                        "--json", "--no-progress"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout), out / "records"


def _replay_rbf_ekf(rec, summ):
    """commands.txt's rbf+ekf navigate line and compare, run in the records directory ``rec``: the attitude errors
    are the scenario's (``summ``) to 1e-6. Returns (compare's JSON, (the navigate line, its stderr))."""
    exe = [sys.executable, "-m", "insthermal.cli"]
    nav = next(c for c in (rec / "commands.txt").read_text().splitlines() if c.endswith("-o nav_rbf_ekf"))
    r = subprocess.run(exe + nav.split()[1:], cwd=rec, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    err = r.stderr
    r = subprocess.run(exe + ["compare", "nav_rbf_ekf/solution.csv", "truth.csv", "--json"], cwd=rec,
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    got = json.loads(r.stdout)
    for a in ("roll", "pitch", "yaw"):
        for k in ("rms", "max", "final"):
            assert got["attitude_error_deg"][a][k] == pytest.approx(summ["rbf+ekf"]["attitude_error_deg"][a][k],
                                                                    rel=1e-6, abs=1e-9)
    return got, (nav, err)


def test_simulate_records_navigate_compare_from_the_shell(tmp_path):
    """simulate --records → navigate → compare reproduces the scenario's rbf+ekf attitude errors."""
    summ, rec = _simulate_records(tmp_path)
    # the records say their units beside them: what fit and navigate read without a unit option
    assert json.loads((rec / "calibration.units.json").read_text())["gyro"] == "rad/s"
    assert {k: v for k, v in json.loads((rec / "imu.units.json").read_text()).items() if k in ("gyro", "accel")} \
        == {"gyro": "deg/h", "accel": "m/s2"}
    got, _ = _replay_rbf_ekf(rec, summ)
    for a in "xyz":
        assert got["gyro_bias_error_dph"][a]["rms"] == pytest.approx(
            summ["rbf+ekf"]["gyro_bias_error_dph"][a]["rms"], rel=1e-6)
    s = json.loads((rec / "nav_rbf_ekf" / "summary.json").read_text())
    assert s["aiding"]["position"]["used"] == 900


def test_simulate_records_of_a_body_velocity_scenario(tmp_path):
    """simulate --records on the NHC/odometer scenario was an internal error (AttributeError: 'BodyVelocity' has no
    v_n). It writes the odometer as navigate reads it, with the constraints' drawn values (v_right_mps, v_down_mps),
    and commands.txt navigates it with --nhc: the scenario's rbf+ekf numbers, reproduced from the shell."""
    summ, rec = _simulate_records(tmp_path, "land_vehicle_nhc.toml", 600.0)
    odo = np.genfromtxt(rec / "odometer.csv", delimiter=",", names=True)
    assert odo.size == 600 and np.allclose(odo["sigma_mps"], 0.05)
    # the constraints' values: the simulated side slip and suspension draw, within a few σ of zero
    assert 0.03 < np.std(odo["v_right_mps"]) < 0.07 and 0.03 < np.std(odo["v_down_mps"]) < 0.07
    _, (nav, err) = _replay_rbf_ekf(rec, summ)
    assert "--odometer odometer.csv --nhc --nhc-sigma 0.05 " in nav
    assert "disagrees with its measurements" not in err, err
    s = json.loads((rec / "nav_rbf_ekf" / "summary.json").read_text())
    assert s["aiding"]["nhc"]["used"] == 600
    # the constraints' values are the file's: without them the lateral velocity reads as zero, refused loudly
    from insthermal.aiding import read_odometer_csv

    with pytest.raises(ValueError, match="has v_right_mps and v_down_mps.*give --nhc"):
        read_odometer_csv(rec / "odometer.csv", 0.05)


def _nav_csv(path, n=200, rate=10.0, accel=True, temp=True):
    t = (np.arange(n) + 1) / rate
    cols = {"time_s": t, "gyro_x": np.full(n, 11.52), "gyro_y": np.zeros(n), "gyro_z": np.full(n, -9.67)}
    if accel:
        cols.update(accel_x=np.zeros(n), accel_y=np.zeros(n), accel_z=np.full(n, -9.80))
    if temp:
        cols["temperature_c"] = np.full(n, 25.0)
    write_columns_csv(path, cols)
    return path


def _fails(args, capsys, match):
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and match in err[0], err


def test_navigate_bad_input(tmp_path, capsys):
    out = tmp_path / "out"
    good = _nav_csv(tmp_path / "imu.csv")
    noacc = _nav_csv(tmp_path / "noacc.csv", accel=False)
    _fails(["navigate", str(noacc), "--init-llh", "40,116,0", "-o", str(out)], capsys, "missing column(s) accel_x")
    pos = tmp_path / "pos.csv"
    write_columns_csv(pos, {"time_s": [100.0, 101.0], "latitude_deg": [40.0, 40.0], "longitude_deg": [116.0, 116.0],
                            "height_m": [0.0, 0.0]})
    _fails(["navigate", str(good), "--position", str(pos), "--init-rpy", "0,0,0", "-o", str(out)], capsys,
           "no position aiding inside the record's span")
    dup = tmp_path / "dup.csv"
    write_columns_csv(dup, {"time_s": [1.0, 1.0, 2.0], "latitude_deg": [40.0] * 3, "longitude_deg": [116.0] * 3,
                            "height_m": [0.0] * 3})
    _fails(["navigate", str(good), "--position", str(dup), "--init-rpy", "0,0,0", "-o", str(out)], capsys,
           "duplicate time at row 3 (1-based, header = row 1): 1.0 s after 1.0 s")
    uns = tmp_path / "uns.csv"
    write_columns_csv(uns, {"time_s": [1.0, 3.0, 2.0], "latitude_deg": [40.0] * 3, "longitude_deg": [116.0] * 3,
                            "height_m": [0.0] * 3})
    _fails(["navigate", str(good), "--position", str(uns), "--init-rpy", "0,0,0", "-o", str(out)], capsys,
           "unsorted time at row 4")
    # a moving alignment window
    moving = tmp_path / "moving.csv"
    n = 200
    cols = {"time_s": (np.arange(n) + 1) / 10.0, "gyro_x": np.zeros(n), "gyro_y": np.zeros(n),
            "gyro_z": np.where(np.arange(n) > 100, 36000.0, 0.0),
            "accel_x": np.zeros(n), "accel_y": np.zeros(n), "accel_z": np.full(n, -9.8)}
    write_columns_csv(moving, cols)
    _fails(["navigate", str(moving), "--init-llh", "40,116,0", "--align-s", "15", "-o", str(out)], capsys,
           "not static in the alignment window")
    # a model without a temperature column
    from insthermal.model import ThermalBiasModel
    from insthermal.records import ThermalRecord

    t = np.arange(600.0)
    m = ThermalBiasModel().fit(ThermalRecord(t, 20 + t / 60, np.column_stack([np.sin(t / 100)] * 3) * 1e-6))
    m.save(tmp_path / "m.json")
    notemp = _nav_csv(tmp_path / "notemp.csv", temp=False)
    _fails(["navigate", str(notemp), "-m", str(tmp_path / "m.json"), "--init-llh", "40,116,0", "-o", str(out)], capsys,
           "needs a temperature_c column")
    _fails(["navigate", str(good), "--init-llh", "40,116,0", "--accel-unit", "furlong", "-o", str(out)], capsys,
           "unknown accelerometer unit")
    _fails(["navigate", str(good), "--init-llh", "40,116,0", "-o", str(good)], capsys, "would overwrite the input")
    assert not out.exists()  # nothing written by any failed command
    # the good record runs (static, gyrocompassed)
    assert main(["navigate", str(good), "--init-llh", "40,116,0", "--align-s", "10", "-o", str(out)]) == 0
    assert (out / "solution.csv").exists() and (out / "summary.json").exists()


def test_nav_record_checks():
    t = np.arange(1.0, 11.0)
    with pytest.raises(ValueError, match="irregular IMU interval"):
        NavRecord(np.r_[t[:5], t[6:]], np.zeros((9, 3)), np.zeros((9, 3)))
    with pytest.raises(ValueError, match="`dv` must have shape"):
        NavRecord(t, np.zeros((10, 3)), np.zeros((3, 10)))
    with pytest.raises(ValueError, match="NaN/inf"):
        NavRecord(t, np.full((10, 3), np.nan), np.zeros((10, 3)))
    # a nominal interval given does not let a dropped row through (its angle would be lost silently)
    with pytest.raises(ValueError, match="irregular IMU interval"):
        NavRecord(np.r_[t[:5], t[6:]], np.zeros((9, 3)), np.zeros((9, 3)), dt=1.0)
    with pytest.raises(ValueError, match=r"`dt` = 0.01 s, but the time stamps are 1 s apart"):
        NavRecord(t, np.zeros((10, 3)), np.zeros((10, 3)), dt=0.01)
    for bad in ("1.0", -1.0, True, float("nan")):
        with pytest.raises(ValueError, match="`dt` must be a positive number of seconds"):
            NavRecord(t, np.zeros((10, 3)), np.zeros((10, 3)), dt=bad)
    assert NavRecord(t, np.zeros((10, 3)), np.zeros((10, 3)), dt=np.float32(1.0)).dt == 1.0


def test_navigate_cli_with_nhc_and_odometer(tmp_path):
    """A land vehicle dead-reckoning on NHC + odometer from files: the position stays within metres."""
    from insthermal.records import write_columns_csv as w

    traj = tj.manoeuvre(tj.LAND_VEHICLE, 600.0, 20, 40.0, heading_deg=30)
    rec, truth = _record(traj, ImuErrorModel(get_preset("navigation"), seed=3))
    w(tmp_path / "imu.csv", _increment_columns(rec))
    from insthermal.rotation import quat_to_dcm

    idx = truth.idx
    vb = np.einsum("kji,kj->ki", quat_to_dcm(traj.q_nb[idx]), traj.v_n[idx])
    odo = vb[:, 0] + 0.05 * np.random.default_rng(8).standard_normal(idx.size)  # an odometer of 0.05 m/s
    w(tmp_path / "odo.csv", {"time_s": idx * traj.dt, "speed_mps": odo})
    from sim.closedloop import initial_rpy

    r0 = ",".join(repr(float(x)) for x in np.degrees(initial_rpy(traj)))
    out = tmp_path / "nav"
    assert main(["navigate", str(tmp_path / "imu.csv"), "--increments", "--nhc", "--odometer",
                 str(tmp_path / "odo.csv"), "--init-llh", f"40,{float(np.degrees(traj.lon[0]))!r},{float(traj.h[0])!r}",
                 "--init-rpy", r0, "--init-vel", "0,0,0", "-o", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    # the constraints hold exactly in this world (told 0.05 m/s), the odometer within its σ: NIS below 3, never
    # above its band
    assert s["aiding"]["nhc"]["used"] == 600 and 0.5 < s["aiding"]["nhc"]["mean_nis"] < 3.5
    from insthermal.navcli import _read_solution

    sol = _read_solution(out / "solution.csv")
    lat_err = (np.radians(sol["latitude_deg"]) - traj.lat[idx]) * 6.37e6
    assert np.abs(lat_err).max() < 20.0


def test_southern_latitudes_and_negative_angles_parse(tmp_path):
    """``--init-llh -35,20,0`` (a leading minus) is a value, not an option."""
    from insthermal.cli import _join_negative_values

    assert _join_negative_values(["navigate", "r.csv", "--init-llh", "-35,20,0", "--init-rpy", "-1,2,-3", "-o", "x"]) \
        == ["navigate", "r.csv", "--init-llh=-35,20,0", "--init-rpy=-1,2,-3", "-o", "x"]
    good = _nav_csv(tmp_path / "imu.csv")
    assert main(["navigate", str(good), "--init-llh", "-35,116,0", "--init-rpy", "0,0,-20", "-o",
                 str(tmp_path / "o")]) == 0


def test_aiding_files_rows_without_a_fix_are_skipped_and_named(tmp_path):
    """A receiver writes NaN or nothing where it had no fix: those rows are skipped with a warning naming them
    (file rows, header = row 1); a time that is not a number, or a file without any fix, is an error."""
    from insthermal.records import read_position_csv, read_velocity_csv

    p = tmp_path / "pos.csv"
    p.write_text("time_s,latitude_deg,longitude_deg,height_m,sigma_m\n1,40,116,50,0.5\n2,,,,0.5\n3,40,116,nan,0.5\n"
                 "4,40.0000001,116,50,0.7\n")
    with pytest.warns(UserWarning, match=r"pos.csv: 2 row\(s\) without a position fix \(NaN/empty\) at rows 3–4"):
        fx = read_position_csv(p)
    np.testing.assert_array_equal(fx.t_s, [1.0, 4.0])
    np.testing.assert_array_equal(fx.sigma_m[:, 0], [0.5, 0.7])
    v = tmp_path / "vel.csv"
    v.write_text("time_s,v_north_mps,v_east_mps,v_down_mps\n1,0,0,0\n2,nan,0,0\n3,1,0,0\n")
    with pytest.warns(UserWarning, match="1 row\\(s\\) without a velocity fix .* at rows 3 "):
        assert read_velocity_csv(v, 0.05).t_s.tolist() == [1.0, 3.0]
    v.write_text("time_s,v_north_mps,v_east_mps,v_down_mps\n1,nan,0,0\n2,nan,0,0\n")
    with pytest.raises(ValueError, match="no row has a velocity fix"):
        read_velocity_csv(v, 0.05)
    p.write_text("time_s,latitude_deg,longitude_deg,height_m\n1,40,116,50\n,40,116,50\n")
    with pytest.raises(ValueError, match="time_s is not a number at rows 3"):
        read_position_csv(p, 0.5)


def test_an_aiding_sigma_the_file_overrides_is_said_not_used(tmp_path, capsys):
    """A position file with its own sigma_m column wins over --position-sigma (documented); given and different,
    the option is named as unused on stderr and in summary.json (it used to be ignored silently)."""
    imu = _nav_csv(tmp_path / "imu.csv", n=600)
    pos = tmp_path / "pos.csv"
    t = np.arange(1.0, 60.0)
    write_columns_csv(pos, {"time_s": t, "latitude_deg": np.full(t.size, 40.0), "longitude_deg": np.full(t.size, 116.0),
                            "height_m": np.zeros(t.size), "sigma_m": np.full(t.size, 2.0)})
    base = ["navigate", str(imu), "--position", str(pos), "--init-rpy", "0,0,0", "--no-plots"]
    assert main(base + ["--position-sigma", "0.3", "-o", str(tmp_path / "a")]) == 0
    err = capsys.readouterr().err
    assert f"--position-sigma 0.3 is not used: {pos} has its own sigma_m column" in err
    s = json.loads((tmp_path / "a" / "summary.json").read_text())
    assert any("--position-sigma 0.3 is not used" in w for w in s["warnings"])
    # the same value as the file's, or none given: nothing to say
    for extra in (["--position-sigma", "2.0"], []):
        assert main(base + extra + ["-o", str(tmp_path / f"b{len(extra)}")]) == 0
        assert "is not used" not in capsys.readouterr().err
    odo = tmp_path / "odo.csv"
    write_columns_csv(odo, {"time_s": t, "speed_mps": np.zeros(t.size), "sigma_mps": np.full(t.size, 0.2)})
    assert main(["navigate", str(imu), "--odometer", str(odo), "--odometer-sigma", "0.05", "--init-rpy", "0,0,0",
                 "--init-llh", "40,116,0", "--no-plots", "-o", str(tmp_path / "c")]) == 0
    assert f"--odometer-sigma 0.05 is not used: {odo} has its own sigma_mps column" in capsys.readouterr().err


def _gnss_run(segments, dur, seed=4):
    traj = tj.manoeuvre(segments, dur, 20, 40.0, heading_deg=30)
    rec, truth = _record(traj, ImuErrorModel(get_preset("navigation"), seed=seed))
    aids = make_aiding(traj, truth, "gnss", 0.5, seed, velocity_sigma=0.05)
    llh = (float(traj.lat[0]), float(traj.lon[0]), float(traj.h[0]))
    return traj, rec, truth, aids, llh


def test_a_later_alignment_window_starts_the_solution_there():
    """Still, a 90° turn in place, still again: ``--align auto`` takes the longer later window, and the navigation
    starts there with the heading the window found (applied at the record's start it would be 90° off)."""
    segs = (tj.Segment("hold", 20.0), tj.Segment("rotate", 20.0, 90.0, axis="yaw"), tj.Segment("hold", 80.0))
    traj, rec, truth, aids, llh = _gnss_run(segs, 120.0)
    with pytest.warns(NavigationWarning, match="the solution starts at"):
        sol = navigate(rec, aids, None, NavConfig(init_llh=llh, align_window_s="auto"))
    start = sol.info["alignment"]["span_s"][0]
    assert 40.0 <= start <= 42.0 and sol.info["solution_start_s"] == pytest.approx(start)
    assert sol.t_s[0] > start
    err = judge(sol, traj, type(truth)(truth.idx[truth.idx * traj.dt > start], *(
        x[truth.idx * traj.dt > start] for x in (truth.gyro_bias, truth.gyro_thermal))))
    # the heading gyrocompassing gives there, not the 90° of the turn: off by the east bias over the horizontal
    # earth rate (this unit's uncompensated thermal bias at 20 °C, 2.3°), to its noise (3σ)
    from insthermal.rotation import quat_to_dcm

    i = int(np.searchsorted(truth.idx * traj.dt, 80.0))
    eps_e = (quat_to_dcm(traj.q_nb[truth.idx[i]]) @ truth.gyro_bias[i])[1]
    expected = math.degrees(eps_e / (earth.OMEGA_IE * math.cos(math.radians(40.0))))
    assert abs(expected) > 1.0
    assert abs(abs(math.degrees(err.att_err[0, 2])) - abs(expected)) < 3 * sol.info["alignment"]["heading_noise_deg"]


def test_a_cruise_is_not_an_alignment_window():
    """A vehicle at a constant speed in a straight line looks still to its IMU: the GNSS velocity says it is not."""
    traj, rec, truth, aids, llh = _gnss_run(tj.LAND_VEHICLE[:3], 130.0)
    with pytest.raises(ValueError, match="not still: the aiding shows the unit moving"):
        navigate(rec, aids, None, NavConfig(init_llh=llh, align_window_s=(75.0, 125.0)))
    sol = navigate(rec, aids, None, NavConfig(init_llh=llh, align_window_s="auto"))
    assert sol.info["alignment"]["span_s"][1] <= 60.0 and "solution_start_s" not in sol.info


def test_a_dict_as_config_is_named():
    rec = NavRecord(np.arange(1, 11) * 0.1, np.zeros((10, 3)), np.tile([0.0, 0.0, -0.981], (10, 1)))
    with pytest.raises(ValueError, match=r"`config` must be a NavConfig, got dict \(NavConfig\(\*\*d\)"):
        navigate(rec, None, None, {"init_llh": (0.7, 2.0, 0.0)})
