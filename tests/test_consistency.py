"""Monte Carlo consistency of the navigator with the full sensor error model (issue #10).

20 seeds of a shipped scenario, shortened; the truth the navigator never sees gives the NEES of
the attitude (ψ) and gyro-bias blocks after every epoch; the NIS comes from the filter itself.
Bands: two-sided 95 % of χ²(3·20)/20 for the per-epoch averages.
"""

import numpy as np
import pytest
from scipy.stats import chi2

from insthermal.navigate import NavigationWarning
from insthermal.units import DPH_TO_RPS
from sim.campaign import nees_campaign
from sim.scenario import SCENARIO_DIR, load_scenario, run_scenario, with_overrides

RUNS = 20


def _campaign(name, variant, duration_s, imu_rate_hz, calibration_s, aid_rate_hz=None, over=()):
    """Per-epoch ANEES of attitude and bias, ANIS per 3 dof, and RMS(error/σ) per state over the 20 seeds."""
    r = nees_campaign(name, variant, duration_s, imu_rate_hz, calibration_s, aid_rate_hz, over, runs=RUNS)
    rms = {k: np.sqrt(np.mean(r[k].reshape(-1, 3) ** 2, axis=0)) for k in ("z_attitude", "z_gyro_bias")}
    return (r["nees_attitude"].mean(axis=0), r["nees_gyro_bias"].mean(axis=0), r["nis"].mean(axis=0),
            rms["z_attitude"], rms["z_gyro_bias"])


LO, HI = chi2.ppf([0.025, 0.975], 3 * RUNS) / RUNS


def _never_over_confident(anees_a, anees_b, anis, rz_a, rz_b):
    """The measurements agree with the filter (ANIS inside its band on > 90 % of epochs), the ANEES of the
    attitude and bias blocks is under its upper band on > 90 %, and RMS(error/σ) < 1.5 for every state."""
    ok = np.isfinite(anis)
    assert np.mean((anis[ok] > LO) & (anis[ok] < HI)) > 0.9
    assert np.mean(anees_a < HI) > 0.9, anees_a.mean()
    assert np.mean(anees_b < HI) > 0.9, anees_b.mean()
    assert np.all(rz_a < 1.5) and np.all(rz_b < 1.5), (rz_a, rz_b)


@pytest.mark.parametrize("variant", ["rbf+ekf", "ekf"])
def test_land_vehicle_gnss_full_error_model_is_consistent(variant):
    """Noise, scale factor, misalignment, thermal drift of the navigation preset; GNSS position + velocity; the
    whole hour (at 10 min the warm-up's accelerometer drift and eight turns' misalignment had not yet shown:
    with a fixed 1200 s temperature τ and 10 s turn τ the attitude ANEES left its band on 28 % of the epochs)."""
    anees_a, anees_b, anis, rz_a, rz_b = _campaign("land_vehicle_gnss.toml", variant, 3600.0, 10.0, 3600.0)
    # the measurements agree with the filter (two NIS of 3 dof per epoch, averaged per 3 dof)
    _never_over_confident(anees_a, anees_b, anis, rz_a, rz_b)
    # and not uselessly timid in attitude: mean ANEES above a third of its dof
    assert anees_a.mean() > 1.0


def test_a_world_of_random_errors_tuned_from_its_datasheet_is_consistent_both_ways():
    """Issue #20: where the simulated unit has only random errors (no thermal law) and its datasheet is the truth,
    the filter tuned from that datasheet alone (``ekf.tuning = "specification"``, variant 'ekf': what ``navigate
    --imu imu.toml`` does) is neither over- nor under-confident: the ANEES of attitude and bias inside the two-sided
    band on > 90 % of the epochs. The instability as three Gauss–Markov states gives 96 % and 99 %; carried as
    attitude noise 2σ²τ beside a random constant it gave 89 % and 81 % (20 seeds, the same records)."""
    r = nees_campaign("land_vehicle_gnss.toml", "ekf", 3600.0, 10.0, 3600.0,
                      over=("imu.thermal=false", "ekf.tuning=specification"), runs=RUNS)
    for k in ("attitude", "gyro_bias"):
        a = r[f"nees_{k}"].mean(axis=0)
        assert np.mean((a > LO) & (a < HI)) > 0.9, (k, np.mean((a > LO) & (a < HI)))
        rz = np.sqrt(np.mean(r[f"z_{k}"].reshape(-1, 3) ** 2, axis=0))
        assert np.all((rz > 0.75) & (rz < 1.25)), (k, rz)


@pytest.mark.parametrize("ambient", ["thermal.ambient_c=30", "thermal.ambient_c=10;calibration.ambient_c=30"])
def test_land_vehicle_away_from_the_calibration_ambient_is_never_over_confident(ambient):
    """The bench model used 10 °C (20 °C) from its calibration ambient: the map from sensor temperature to
    bias has shifted (the model file's ambients against the run's start), and a run at 10 °C starts 20 °C below
    the model's range, where
    the clamped model leaves the whole slope times that distance. Told 10 % and the prior of the calibration
    ambient, the filter was over-confident: bias ANEES under its upper band on 64 % of the epochs at 30 °C,
    mean 5.9 at 10 °C."""
    anees_a, anees_b, anis, rz_a, rz_b = _campaign("land_vehicle_gnss.toml", "rbf+ekf", 1800.0, 10.0, 3600.0,
                                                   over=tuple(ambient.split(";")))
    _never_over_confident(anees_a, anees_b, anis, rz_a, rz_b)


def test_a_short_bench_run_extrapolated_for_most_of_the_hour():
    """A 10-min bench run: beyond 26 °C the clamped model leaves the whole slope, for as long as the warm-up
    keeps rising. The walk then covers the ramp to the end of its one-way run (τ from the record, 2170 s
    here) — with the 1200 s of a warm-up's rate term, attitude ANEES under its upper band on 86 %, bias 73 %,
    z bias RMS(e/σ) 1.56; now 95 %, 86 % and 1.09. (The bias misses 90 %: in the last ten minutes the z error
    stays at 0.2 °/h, common to all seeds, while its σ falls to 0.1 — not solved.)"""
    anees_a, anees_b, anis, rz_a, rz_b = _campaign("land_vehicle_gnss.toml", "rbf+ekf", 3600.0, 10.0, 600.0)
    assert np.mean(anees_a < HI) > 0.9, anees_a.mean()
    assert np.all(rz_a < 1.5) and np.all(rz_b < 1.5), (rz_a, rz_b)


def test_longest_temperature_run_closed_forms():
    from insthermal.navigate import _longest_temperature_run_s as run

    t = np.arange(0.0, 3600.0, 0.1)
    assert run(t, np.full(t.size, 0.01)) == pytest.approx(3600.0, rel=1e-6)  # a ramp: its duration
    tau = 1200.0  # a warm-up's decaying rate: (∫|Ṫ|)²/∫Ṫ² = 2τ(1 − e^{−T/τ})²/(1 − e^{−2T/τ})
    assert run(t, 0.01 * np.exp(-t / tau)) == pytest.approx(2 * tau * (1 - np.exp(-3)) ** 2 / (1 - np.exp(-6)),
                                                            rel=1e-3)
    assert run(t, np.where(t < 1800.0, 1 / 60, -1 / 60)) == pytest.approx(1800.0, rel=1e-6)  # up, then down
    assert run(t, np.where(t < 600.0, 0.0, 0.01)) == pytest.approx(3000.0, rel=1e-6)  # still, then a ramp
    assert run(t, np.zeros(t.size)) == 1.0


def test_static_zupt_at_the_imu_rate_is_consistent():
    """ZUPT at 100 Hz (the IMU rate) on the static warm-up: the covariance is right at any aiding rate."""
    anees_a, anees_b, anis, rz_a, rz_b = _campaign("static_warmup_zupt.toml", "rbf+ekf", 150.0, 100.0, 1800.0,
                                                   aid_rate_hz=100.0)
    _never_over_confident(anees_a, anees_b, anis, rz_a, rz_b)


def test_chamber_cycle_tuned_from_the_datasheet_and_the_model_is_never_over_confident():
    """The shipped chamber scenario (navigation grade, −20 → +60 °C ambient at 1 °C/min, ZUPT at 1 Hz, the RBF from
    a 4 h cycle through its fitted lag of the input temperature), 2 h, tuned as a user is (the default,
    ``ekf.tuning = "specification"``): attitude and bias under their upper bound on every epoch (100 % / 100 %),
    largest RMS(e/σ) 0.97 (``benchmarks/spec_consistency.py``). (Before the model took the coil's lag, the
    simulator's own rules were over-confident here, 56 % / 81 %; with it they are 100 % / 100 % too.)"""
    anees_a, anees_b, anis, rz_a, rz_b = _campaign("thermal_chamber.toml", "rbf+ekf", 7200.0, 10.0, 14400.0)
    _never_over_confident(anees_a, anees_b, anis, rz_a, rz_b)


@pytest.mark.parametrize("start", ["given", "aligned"])
def test_tactical_chamber_cycle_with_zupt_is_consistent(start):
    """A tactical-grade unit (1 °/h turn-on, 0.5 °/h instability, 500 ppm) through 2 h of the chamber cycle
    (−20 → +60 °C ambient at 1 °C/min, sensor up to 69 °C), ZUPT at 1 Hz, the RBF from a 4 h chamber cycle, tuned
    as a user is (from the datasheet and the model file), started at the truth's attitude or aligned by the
    navigator itself (gyrocompassing: heading σ 8.5°).

    The model takes the temperature through the lag its fit measured (``fit --temp-lag-s auto``, 360–390 s): the
    sensor on the housing leads the coil by τ·dT/dt, 6 °C on a 1 °C/min ramp, and a model of the reading itself
    left a misfit that moved at each ramp's end while the reading stood still. Without the lag the attitude was
    under its bound on 89 % of the epochs and the bias on 93 %. At a still epoch the error dynamics take the
    gravity reaction for the specific force (``errordynamics.at_rest``): with the epoch's mean, whose noise they
    read as a manoeuvre, the filter took heading information the unit does not have, and the self-aligned start was
    under its bound on 1 % of the epochs (ANEES 14.6, heading RMS(e/σ) 2.9), the given start on 98 % / 99 %
    (``benchmarks/spec_consistency.py``).
    """
    over = ("imu.grade=tactical",) + (("ekf.initial_attitude=aligned",) if start == "aligned" else ())
    anees_a, anees_b, anis, rz_a, rz_b = _campaign("thermal_chamber.toml", "rbf+ekf", 7200.0, 10.0, 14400.0,
                                                   over=over)
    _never_over_confident(anees_a, anees_b, anis, rz_a, rz_b)


def test_land_vehicle_gnss_ranking_and_where_it_stops_the_filter_says_why():
    """rbf+ekf against ekf, rbf and none with GNSS position + velocity (the shipped scenario at 20 Hz IMU, with
    its scale-factor and misalignment states): lower roll, pitch and yaw RMS than every other variant — also
    than free-inertial rbf, which starts with an exactly right attitude (with the misalignment covered by
    attitude noise instead of estimated, the tilt stopped at the b/g floor, 0.086′, above rbf's 0.064′).

    The bias error after 10 minutes: x, y within 5× the 0.005 °/h instability; z not, and the filter says why:
    the turns observe the vertical bias only to σ_z ≈ 11× the instability, and the error is inside it.
    """
    res = run_scenario(load_scenario(SCENARIO_DIR / "land_vehicle_gnss.toml").shortened(imu_rate_hz=20))
    s = res.summary()
    rms = {v: np.array([s[v]["attitude_error_deg"][a]["rms"] for a in ("roll", "pitch", "yaw")]) for v in s["variants"]}
    for other in ("ekf", "rbf", "none"):
        assert np.all(rms["rbf+ekf"] < rms[other]), (other, rms["rbf+ekf"] * 60, rms[other] * 60)
    best = res.variants["rbf+ekf"]
    late = best.t_s > 600.0
    err = np.sqrt(np.mean((best.gyro_bias_est_dph - best.gyro_bias_true_dph)[late] ** 2, axis=0))
    assert np.all(err[:2] <= 5 * 0.005), err
    sig_z = best.solution.sigma[late, 11].mean() / DPH_TO_RPS
    assert sig_z > 5 * 0.005 and err[2] < sig_z, (err, sig_z)
    # the states it carries for that: the yaw turns observe the two misalignments that couple the z rate into
    # x and y (σ down by a fifth or more from the prior, the datasheet's 20 µrad, and the error inside 3σ); the
    # other four stay within 1 % of their prior
    from sim.imu import ImuErrorModel
    from sim.scenario import imu_spec

    sol = best.solution
    names = sol.state_names
    j = names.index("gyro_mis_xy")
    assert names[j:j + 6] == ("gyro_mis_xy", "gyro_mis_xz", "gyro_mis_yx", "gyro_mis_yz", "gyro_mis_zx", "gyro_mis_zy")
    scn = res.scenario
    M = ImuErrorModel(imu_spec(scn), seed=scn["run"]["seed"], noise=True, thermal=True).constants["g_M"]
    true = np.array([M[0, 1], M[0, 2], M[1, 0], M[1, 2], M[2, 0], M[2, 1]])
    sig, prior = sol.sigma[-1, j:j + 6], sol.sigma[0, j:j + 6]
    for k in (1, 3):  # m_xz, m_yz
        assert sig[k] < 0.8 * prior[k] and abs(sol.gyro_misalignment[-1, k] - true[k]) < 3 * sig[k], (k, sig, true)
    assert np.all(sig[[0, 2, 4, 5]] > 0.99 * prior[[0, 2, 4, 5]])


def test_land_vehicle_nhc_odometer_ranking_and_the_heading_it_cannot_see():
    """NHC + odometer, no GNSS (the shipped scenario at 20 Hz IMU): rbf+ekf beats ekf and none on every axis
    and rbf in roll and pitch; in yaw the constraints observe the heading only weakly — the filter's σ_yaw
    stays near 3′, above the 0.67′ that free-inertial rbf drifts from an exactly right start, and the
    filter's yaw error is inside that σ (no tuning can make it beat a perfect start)."""
    res = run_scenario(load_scenario(SCENARIO_DIR / "land_vehicle_nhc.toml").shortened(imu_rate_hz=20))
    s = res.summary()
    rms = {v: np.array([s[v]["attitude_error_deg"][a]["rms"] for a in ("roll", "pitch", "yaw")]) for v in s["variants"]}
    assert np.all(rms["rbf+ekf"] < rms["ekf"]) and np.all(rms["rbf+ekf"] < rms["none"])
    assert np.all(rms["rbf+ekf"][:2] < rms["rbf"][:2])
    best = res.variants["rbf+ekf"]
    late = best.t_s > 600.0
    sig_yaw = np.degrees(best.solution.sigma_rpy())[late, 2].mean()
    assert sig_yaw > 2 * rms["rbf"][2], (sig_yaw * 60, rms["rbf"][2] * 60)
    assert rms["rbf+ekf"][2] < sig_yaw


def test_a_filter_beyond_its_small_angle_model_says_so():
    """A tactical unit parked for an hour with ZUPT and no thermal model (`ekf`): the whole thermal bias is
    left to the filter, the east drift turns the gyrocompassed heading by degrees, and the heading σ passes
    3° — where the error-state linearisation no longer holds (its errors reached 10–13° against a σ of 4°).
    The navigator warns and the summary says where; with the RBF model (`rbf+ekf`) it stays small."""
    scn = load_scenario(SCENARIO_DIR / "static_warmup_zupt.toml").shortened(imu_rate_hz=10.0)
    with pytest.warns(NavigationWarning, match=r"variant ekf: .*attitude σ reaches [0-9.]+° \(ψ_D.*small-angle"):
        s = run_scenario(with_overrides(scn, ["imu.grade=tactical"])).summary()
    sa = s["ekf"]["consistency"]["small_angle"]
    assert sa["axis"] == "D" and sa["max_sigma_deg"] > 3.0 and 0 < sa["first_s"] < 3600.0
    assert "small_angle" not in s["rbf+ekf"]["consistency"]
    big = np.abs(s["ekf"]["attitude_error_deg"]["yaw"]["max"])
    assert big > 3.0  # what it warns about: degrees of heading error
