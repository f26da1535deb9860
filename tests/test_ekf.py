import dataclasses

import numpy as np
import pytest
from scipy.stats import chi2

from insthermal.ekf import EKFConfig, MeasurementWarning, ResidualBiasEKF
from insthermal.units import ARCMIN, ARW_DPSH_TO_RPSS, DPH_TO_RPS, UG_TO_MPS2, VRW_MPSSH_TO_MPSS
from sim import trajectory as tj
from sim.closedloop import run_closed_loop
from sim.imu import ImuErrorModel, get_preset
from sim.thermal import ThermalProfile, sensor_reading, simulate_thermal


@pytest.fixture(scope="module")
def static_zupt():
    """2 h static at 40° N, 20 Hz, 1 Hz ZUPT, 0.01 °/h on every gyro axis, no other errors."""
    dur = 7200.0
    tr = tj.static(dur, 20, 40.0)
    sol = simulate_thermal(ThermalProfile("constant", 20.0), dur)
    imu = ImuErrorModel(get_preset("navigation"), seed=0, noise=False, thermal=False, gyro_bias_dph=(0.01,) * 3)
    cfg = EKFConfig(gyro_arw=1e-8, accel_vrw=1e-6, gyro_bias_sigma=(0.02 * DPH_TO_RPS,) * 3,
                    gyro_bias_tau_s=(np.inf,) * 3, gyro_bias_rw=(1e-20,) * 3,
                    accel_bias_sigma=(50 * UG_TO_MPS2,) * 3, att_sigma_rad=(1e-4, 1e-4, 1e-2))
    return run_closed_loop(tr, imu, sol, sensor_reading(sol), None, cfg, "zupt", 1.0, 0.001)


def test_static_zupt_observability(static_zupt):
    r = static_zupt
    eps = 0.01 * DPH_TO_RPS
    err = np.abs(r.gyro_bias_err[-1])
    # north (body x at heading 0) converges fast, vertical slowly, east not at all
    assert err[0] < 0.01 * eps
    assert err[2] < 0.1 * eps
    assert err[1] > 0.9 * eps
    assert r.sigma[-1, 10] > 0.9 * 0.02 * DPH_TO_RPS  # the filter knows it cannot see the east bias
    assert r.sigma[-1, 9] < 0.1 * r.sigma[-1, 10]
    # the heading error settles at ε_E / (Ω_ie cos L): 2.98′ for 0.01 °/h at 40°
    assert abs(r.att_err[-1, 2]) / ARCMIN == pytest.approx(2.98, rel=0.06)
    # the tilts are held by the ZUPTs
    assert np.all(np.abs(r.att_err[-1, :2]) < 0.01 * ARCMIN)


def test_covariance_stays_symmetric_positive_definite(static_zupt):
    f = ResidualBiasEKF()
    C = np.eye(3)
    for k in range(2000):
        f.propagate(1.0, C, np.array([0, 0, -9.8]), 0.7, 0.0, np.zeros(3))
        f.update_zupt(np.zeros(3) + 1e-3 * np.sin(k), 0.01)
        s = np.zeros(16)
        s[0], s[6] = 0.7, 1.0
        f.correct(s)
    P = f.P
    assert np.array_equal(P, P.T)
    assert np.linalg.eigvalsh(P).min() > 0
    assert np.all(np.isfinite(f.gyro_bias_))


def test_ekf_bad_input():
    f = ResidualBiasEKF()
    with pytest.raises(ValueError, match="sigma_mps"):
        f.update_zupt(np.zeros(3), 0.0)
    with pytest.raises(ValueError, match="measurement has 2 components, expected 3"):
        f.update_zupt(np.zeros(2), 0.01)
    with pytest.raises(ValueError, match="`dt` must be positive"):
        f.propagate(-1.0, np.eye(3), np.zeros(3), 0.7, 0.0, np.zeros(3))
    with pytest.warns(MeasurementWarning, match="skipped"):
        u = f.update_zupt(np.array([np.nan, 0, 0]), 0.01)
    assert u.skipped and f.n_skipped == 1
    with pytest.raises(ValueError, match="gyro_bias_sigma"):
        EKFConfig(gyro_bias_sigma=(1.0, -1.0, 1.0))


def _matched_tactical():
    """A tactical IMU whose errors are exactly what the filter models, and that filter (initial σ att0)."""
    spec = dataclasses.replace(get_preset("tactical"), gyro_turn_on_dph=0.0, gyro_sf_ppm=0.0,
                               gyro_misalign_urad=0.0, accel_sf_ppm=0.0, accel_bi_ug=0.0)
    att0 = np.array([2e-4, 2e-4, 2e-3])
    cfg = EKFConfig(gyro_arw=spec.gyro_arw_dpsh * ARW_DPSH_TO_RPSS, accel_vrw=spec.accel_vrw_mpsph * VRW_MPSSH_TO_MPSS,
                    gyro_bias_sigma=(spec.gyro_bi_dph * DPH_TO_RPS,) * 3, gyro_bias_tau_s=(spec.gyro_bi_tau_s,) * 3,
                    accel_bias_sigma=(spec.accel_turn_on_ug * UG_TO_MPS2,) * 3, pos_sigma_m=1e-3,
                    vel_sigma_mps=1e-4, att_sigma_rad=tuple(att0))
    return spec, cfg, att0


def test_monte_carlo_consistency_nees_nis():
    """20 seeded static ZUPT runs whose truth matches the filter model: NEES, NIS in their 95% bands."""
    spec, cfg, att0 = _matched_tactical()
    dur, n_runs = 1200.0, 20
    tr = tj.static(dur, 10, 40.0)
    sol = simulate_thermal(ThermalProfile("constant", 20.0), dur)
    nees, nis, z = [], [], []
    for seed in range(n_runs):
        rng = np.random.default_rng(100 + seed)
        imu = ImuErrorModel(spec, seed=seed, noise=True, thermal=False)
        r = run_closed_loop(tr, imu, sol, sensor_reading(sol), None, cfg, "zupt", 1.0, 0.01, seed=seed,
                            init_att_err_rad=rng.standard_normal(3) * att0)
        e, P = r.prior_err, r.prior_P
        nees.append(np.einsum("ki,kij,kj->k", e, np.linalg.inv(P), e))
        nis.append(r.nis)
        z.append(e / np.sqrt(np.diagonal(P, axis1=1, axis2=2)))
    anees, anis, z = np.mean(nees, axis=0), np.mean(nis, axis=0), np.concatenate(z)
    lo, hi = chi2.ppf([0.025, 0.975], 9 * n_runs) / n_runs
    assert lo < anees.mean() < hi
    assert np.mean((anees > lo) & (anees < hi)) > 0.9
    lo3, hi3 = chi2.ppf([0.025, 0.975], 3 * n_runs) / n_runs
    assert lo3 < anis.mean() < hi3
    assert np.mean((anis > lo3) & (anis < hi3)) > 0.9
    rms = np.sqrt(np.mean(z**2, axis=0))
    assert np.all(rms < 1.5), rms


def test_manoeuvre_with_position_fixes_makes_heading_and_biases_observable():
    dur = 3600.0
    tr = tj.manoeuvre(tj.LAND_VEHICLE, dur, 20, 40.0, heading_deg=30)
    sol = simulate_thermal(ThermalProfile("constant", 20.0), dur)
    imu = ImuErrorModel(get_preset("tactical"), seed=0, noise=False, thermal=False, gyro_bias_dph=(1.0, -1.0, 1.0),
                        accel_bias_ug=(200, -200, 300))
    cfg = EKFConfig(gyro_arw=1e-6, accel_vrw=1e-5, gyro_bias_sigma=(2 * DPH_TO_RPS,) * 3,
                    gyro_bias_tau_s=(np.inf,) * 3, gyro_bias_rw=(1e-22,) * 3,
                    accel_bias_sigma=(500 * UG_TO_MPS2,) * 3, att_sigma_rad=(1e-3, 1e-3, 2e-2), vel_sigma_mps=0.1)
    r = run_closed_loop(tr, imu, sol, sensor_reading(sol), None, cfg, "position", 1.0, 0.5,
                        init_att_err_rad=(0.0, 0.0, 0.01))
    # every residual bias converges to within a few % of its 1 °/h, and inside 3σ
    err = np.abs(r.gyro_bias_err[-1])
    assert np.all(err < 0.03 * DPH_TO_RPS), err / DPH_TO_RPS
    assert np.all(err < 3 * r.sigma[-1, 9:12])
    assert r.sigma[-1, 10] < 0.02 * DPH_TO_RPS  # unlike the static case, east is observable
    # a 34′ initial heading error is removed
    assert abs(r.att_err[-1, 2]) < 1.0 * ARCMIN
    assert abs(r.att_err[-1, 2]) < 3 * r.sigma[-1, 8]


def test_24h_run_keeps_covariance_healthy():
    dur = 86400.0
    tr = tj.static(dur, 10, 40.0)
    sol = simulate_thermal(ThermalProfile("chamber", 20.0), dur)
    imu = ImuErrorModel(get_preset("navigation"), seed=5)
    cfg = EKFConfig()
    r = run_closed_loop(tr, imu, sol, sensor_reading(sol), None, cfg, "zupt", 0.1, 0.01)
    assert np.all(np.isfinite(r.att_err)) and np.all(np.isfinite(r.sigma))
    assert np.all(np.isfinite(r.prior_P))
    P = r.prior_P[::100]
    assert np.array_equal(P, np.swapaxes(P, 1, 2))
    assert np.linalg.eigvalsh(P).min() > 0
    assert np.all(r.sigma > 0)


def test_updates_in_time_order_and_velocity_fix():
    f = ResidualBiasEKF()
    f.propagate(1.0, np.eye(3), np.array([0, 0, -9.8]), 0.7, 0.0, np.zeros(3))
    u = f.update_velocity(np.array([0.02, 0.0, 0.0]), np.zeros(3), 0.01, t_s=1.0)
    # the innovation is the velocity difference, its covariance P_vv + R
    np.testing.assert_allclose(u.innovation, [0.02, 0.0, 0.0])
    assert u.nis == pytest.approx(u.innovation @ np.linalg.solve(u.S, u.innovation))
    with pytest.raises(ValueError, match="older than the last update"):
        f.update_zupt(np.zeros(3), 0.01, t_s=0.5)
    with pytest.raises(ValueError, match="propagate to the measurement time first"):
        f.update_zupt(np.zeros(3), 0.01, t_s=2.0)


def test_rbf_process_noise_follows_rate_and_extrapolation():
    from insthermal.ekf import rbf_process_noise

    q0 = rbf_process_noise(0.0, False, (1e-5,) * 3, (1e-7,) * 3, 100.0)
    np.testing.assert_array_equal(q0, 0.0)
    q1 = rbf_process_noise(0.01, False, (1e-5,) * 3, (1e-7,) * 3, 100.0)
    np.testing.assert_allclose(q1, 2 * (1e-7) ** 2 / 100.0)  # σ = k·|dT/dt| = 1e-7 rad/s
    q2 = rbf_process_noise(-0.01, True, (1e-5,) * 3, (1e-7,) * 3, 100.0)
    np.testing.assert_allclose(q2, 2 * q1)  # extrapolation adds its σ in quadrature


def test_scale_factor_states_on_a_turning_vehicle():
    dur = 3600.0
    tr = tj.manoeuvre(tj.LAND_VEHICLE, dur, 20, 40.0, heading_deg=30)
    sol = simulate_thermal(ThermalProfile("constant", 20.0), dur)
    out = {}
    for sfs in (False, True):
        imu = ImuErrorModel(get_preset("tactical"), seed=0, noise=False, thermal=False,
                            gyro_bias_dph=(1.0, -1.0, 1.0), accel_bias_ug=(200, -200, 300), gyro_sf_ppm=(0, 0, 2000))
        cfg = EKFConfig(gyro_arw=1e-6, accel_vrw=1e-5, gyro_bias_sigma=(2 * DPH_TO_RPS,) * 3,
                        gyro_bias_tau_s=(np.inf,) * 3, gyro_bias_rw=(1e-22,) * 3,
                        accel_bias_sigma=(500 * UG_TO_MPS2,) * 3, att_sigma_rad=(1e-3, 1e-3, 2e-2),
                        vel_sigma_mps=0.1, scale_factor_states=sfs, gyro_sf_sigma=5e-3)
        out[sfs] = run_closed_loop(tr, imu, sol, sensor_reading(sol), None, cfg, "position", 1.0, 0.5,
                                   init_att_err_rad=(0.0, 0.0, 0.01))
    with_sf, without = out[True], out[False]
    assert with_sf.sigma.shape[1] == 18
    # the z scale factor is observable in yaw turns: 2000 ppm estimated within 5 %
    assert with_sf.gyro_sf_est[-1, 2] == pytest.approx(2000e-6, rel=0.05)
    # without those states the turns corrupt the bias estimates and the heading
    assert np.abs(with_sf.gyro_bias_err[-1]).max() < 0.5 * np.abs(without.gyro_bias_err[-1]).max()
    assert abs(with_sf.att_err[-1, 2]) < 0.5 * abs(without.att_err[-1, 2])
    with pytest.raises(ValueError, match="omega_ib_b"):
        ResidualBiasEKF(EKFConfig(scale_factor_states=True)).propagate(1.0, np.eye(3), np.zeros(3), 0.7, 0.0,
                                                                       np.zeros(3))


def test_accumulated_transition_matrix_converges_to_the_matrix_exponential():
    from scipy.linalg import expm

    from insthermal.ekf import _phi_qd, error_dynamics

    C = np.eye(3)
    f = np.array([0.5, -0.2, -9.8])
    v = np.array([10.0, 5.0, 0.0])
    gm = np.full(3, -1 / 300.0)
    qc = np.full(15, 1e-10)
    dt = 1.0  # one aiding interval
    F = error_dynamics(C, f, 0.7, 100.0, v, gm, np.zeros(3), 15)
    exact = expm(F * dt)
    errs = []
    for S in (1, 4, 16):
        Phi, Qd = _phi_qd(np.tile(C, (S, 1, 1)), np.tile(f, (S, 1)), 0.7, 100.0, v, gm, np.zeros((S, 3)), qc, dt,
                          False, -1)
        errs.append(np.abs(Phi - exact).max())
        assert np.allclose(Qd, Qd.T) and np.linalg.eigvalsh(Qd).min() > -1e-18
    assert errs[0] > errs[1] > errs[2]
    assert errs[2] < errs[0] / 100  # a second-order series per sub-interval: error ∝ 1/S²


def test_monte_carlo_consistency_manoeuvre_with_position_fixes():
    """20 seeded manoeuvring runs, position fixes, transition accumulated over 5 sub-intervals."""
    spec, cfg, att0 = _matched_tactical()
    dur, n_runs = 600.0, 20
    tr = tj.manoeuvre(tj.LAND_VEHICLE, dur, 10, 40.0, heading_deg=30)
    sol = simulate_thermal(ThermalProfile("constant", 20.0), dur)
    nees, nis = [], []
    for seed in range(n_runs):
        rng = np.random.default_rng(200 + seed)
        imu = ImuErrorModel(spec, seed=seed, noise=True, thermal=False)
        r = run_closed_loop(tr, imu, sol, sensor_reading(sol), None, cfg, "position", 1.0, 0.5, seed=seed,
                            init_att_err_rad=rng.standard_normal(3) * att0, covariance_substeps=5)
        nees.append(np.einsum("ki,kij,kj->k", r.prior_err, np.linalg.inv(r.prior_P), r.prior_err))
        nis.append(r.nis)
    anees, anis = np.mean(nees, axis=0), np.mean(nis, axis=0)
    lo, hi = chi2.ppf([0.025, 0.975], 9 * n_runs) / n_runs
    lo3, hi3 = chi2.ppf([0.025, 0.975], 3 * n_runs) / n_runs
    assert lo < anees.mean() < hi and np.mean((anees > lo) & (anees < hi)) > 0.9
    assert lo3 < anis.mean() < hi3 and np.mean((anis > lo3) & (anis < hi3)) > 0.9


def test_bias_instability_outside_the_state_is_the_attitude_walk_that_bounds_its_integral():
    """EKFConfig.gyro_bias_instability: the attitude PSD grows by 2σ²τ, which bounds the variance of the
    integral of a Gauss–Markov bias, 2σ²τ[t − τ(1 − e^(−t/τ))], at every t (checked against 4000 sampled
    paths); the bias states are untouched and the reported instability variance is σ²."""
    s_bi, tau = 0.5 * DPH_TO_RPS, 300.0
    base = dict(gyro_arw=1e-7, gyro_bias_tau_s=(np.inf,) * 3, gyro_bias_rw=(0.0,) * 3)
    plain = ResidualBiasEKF(EKFConfig(**base))
    split = ResidualBiasEKF(EKFConfig(**base, gyro_bias_instability=(s_bi, 0.5 * s_bi, s_bi),
                                      gyro_bias_instability_tau_s=(tau,) * 3))
    C, f = np.eye(3), np.array([0.0, 0.0, -9.8])
    for _ in range(30):  # 30 s: the Schuler and earth-rate couplings are negligible
        for k in (plain, split):
            k.propagate(1.0, C, f, 0.7, 0.0, np.zeros(3))
    added = np.diag(split.P - plain.P)
    # the largest axis, isotropic; the earth-rate coupling of the level axes moves it by 5e-4 over 30 s
    assert added[6:9] == pytest.approx(2 * s_bi**2 * tau * 30.0, rel=1e-3)
    assert np.allclose(added[9:12], 0.0, atol=1e-30)
    assert split.bias_instability_var == pytest.approx(np.array([1.0, 0.25, 1.0]) * s_bi**2)
    # the bound, against sampled Gauss–Markov paths
    rng = np.random.default_rng(3)
    dt, n = 1.0, 3600
    a = np.exp(-dt / tau)
    b = s_bi * rng.standard_normal(4000)
    integral = np.zeros(4000)
    var_path = []
    for _ in range(n):
        integral += b * dt
        var_path.append(integral.var())
        b = a * b + s_bi * np.sqrt(1 - a * a) * rng.standard_normal(4000)
    t = dt * np.arange(1, n + 1)
    closed = 2 * s_bi**2 * tau * (t - tau * (1 - np.exp(-t / tau)))
    assert np.all(np.array(var_path) < 1.15 * 2 * s_bi**2 * tau * t)
    assert np.array(var_path)[-1] == pytest.approx(closed[-1], rel=0.1)


def test_instability_states_carry_the_datasheet_bias_exactly():
    """EKFConfig.gyro_bias_instability_states: the bias is a random constant plus a Gauss–Markov part of its own
    (three states, the last): the reported bias keeps its stationary variance σ_c² + σ_bi² without measurements,
    and the attitude variance is the closed form of the integral of that bias, σ_c²t² + 2σ_bi²τ[t − τ(1 − e^(−t/τ))]
    (not the 2σ_bi²τ·t of the attitude-noise bound, larger at every t); both paths of the bias feed back."""
    s_c, s_bi, tau = 0.01 * DPH_TO_RPS, 0.5 * DPH_TO_RPS, 300.0
    cfg = EKFConfig(gyro_arw=1e-9, gyro_bias_sigma=(s_c,) * 3, gyro_bias_tau_s=(np.inf,) * 3,
                    gyro_bias_rw=(0.0,) * 3, gyro_bias_instability=(s_bi,) * 3,
                    gyro_bias_instability_tau_s=(tau,) * 3, gyro_bias_instability_states=True,
                    att_sigma_rad=(1e-9,) * 3)
    f = ResidualBiasEKF(cfg)
    noise = ResidualBiasEKF(dataclasses.replace(cfg, gyro_bias_instability_states=False))
    assert f.DIM == 18 and f.i_instability == 15 and noise.DIM == 15 and noise.i_instability == -1
    np.testing.assert_array_equal(f.bias_instability_var, 0.0)
    C, fn = np.eye(3), np.array([0.0, 0.0, -9.8])
    t = 0.0
    for _ in range(60):  # 60 s: the Schuler and earth-rate couplings are negligible (checked below at 1e-3)
        f.propagate(1.0, C, fn, 0.7, 0.0, np.zeros(3))
        noise.propagate(1.0, C, fn, 0.7, 0.0, np.zeros(3))
        t += 1.0
    Pb = f.bias_cov(f.P)
    # (to the trapezoidal Q_d's error over 1 s steps, of order (Δt/τ)² = 1e-5)
    np.testing.assert_allclose(np.diag(Pb), s_c**2 + s_bi**2, rtol=1e-5)
    closed = s_c**2 * t**2 + 2 * s_bi**2 * tau * (t - tau * (1 - np.exp(-t / tau)))
    # the down axis (ψ_d: no Schuler coupling to the level velocity errors)
    assert f.P[8, 8] == pytest.approx(closed, rel=1e-3)
    assert noise.P[8, 8] == pytest.approx(s_c**2 * t**2 + 2 * s_bi**2 * tau * t, rel=1e-3)
    assert noise.P[8, 8] > 1.1 * f.P[8, 8]
    # the correction feeds both parts back: the reported bias is their sum, the Gauss–Markov part decays
    x = np.zeros(f.DIM)
    x[9:12], x[15:18] = 1e-7, 2e-7
    f.kf.x = x.reshape(-1, 1)
    f.correct(np.r_[0.7, 0.0, 0.0, np.zeros(3), 1.0, 0.0, 0.0, 0.0, np.zeros(6)])
    np.testing.assert_allclose(f.gyro_bias_, 3e-7, rtol=1e-15)
    f.propagate(tau, C, fn, 0.7, 0.0, np.zeros(3))
    np.testing.assert_allclose(f.gyro_bias_, 1e-7 + 2e-7 * np.exp(-1.0), rtol=1e-12)


def test_accelerometer_temperature_coefficient_states_multiply_the_temperature_change():
    """EKFConfig.accel_temp_coeff_sigma: three coefficient states κ (after the instability states) drive the velocity
    error through C_nb·κ·ΔT; the reported accelerometer bias is b̂_a + κ̂·ΔT with variance
    var b + ΔT² var κ + 2ΔT cov(b, κ); the feedback accumulates κ̂."""
    from insthermal.ekf import _dynamics
    from insthermal.rotation import euler_to_dcm

    C = euler_to_dcm(np.array([0.1, -0.2, 0.7]))
    F = _dynamics(C, np.array([0.0, 0.0, -9.8]), 0.7, 0.0, np.zeros(3), np.zeros(6), np.zeros(3), 21, False, -1,
                  18, 12.5, 15)
    np.testing.assert_allclose(F[3:6, 18:21], 12.5 * C, rtol=1e-15)
    np.testing.assert_array_equal(F[3:6, 12:15], C)
    np.testing.assert_array_equal(F[6:9, 15:18], C)  # the instability states before them drive the attitude
    f = ResidualBiasEKF(EKFConfig(gyro_bias_instability=(1e-8,) * 3, gyro_bias_instability_states=True,
                                  gyro_bias_tau_s=(np.inf,) * 3, accel_temp_coeff_sigma=(40 * UG_TO_MPS2,) * 3))
    assert (f.DIM, f.i_instability, f.i_accel_tc) == (21, 15, 18)
    np.testing.assert_allclose(np.sqrt(np.diag(f.P)[18:21]), 40 * UG_TO_MPS2, rtol=1e-15)
    P = f.P.copy()
    P[12, 18] = P[18, 12] = 1e-9
    dT = -7.0
    assert f.accel_bias_var(P, dT)[0] == pytest.approx(P[12, 12] + dT**2 * P[18, 18] + 2 * dT * 1e-9, rel=1e-15)
    x = np.zeros(21)
    x[12:15], x[18:21] = 1e-4, 2e-6
    f.kf.x = x.reshape(-1, 1)
    f.correct(np.r_[0.7, 0.0, 0.0, np.zeros(3), 1.0, 0.0, 0.0, 0.0, np.zeros(6)])
    np.testing.assert_allclose(f.accel_bias_at(dT), 1e-4 + 2e-6 * dT, rtol=1e-14)
    with pytest.raises(ValueError, match="accel_temp_coeff_sigma"):
        EKFConfig(accel_temp_coeff_sigma=(0.0, 1e-4, 1e-4))


def test_gyro_rate_coefficient_states_multiply_the_temperature_rate():
    """EKFConfig.gyro_rate_coeff_sigma: three coefficient states κ_r (last) turn the attitude through C_nb·κ_r·Ṫ; the
    reported gyro bias is b̂ + ĝ + κ̂_r·Ṫ with covariance L·P·Lᵀ, L = [I, I, Ṫ·I] over the bias, instability and
    coefficient states; the feedback accumulates κ̂_r."""
    from insthermal.ekf import _dynamics
    from insthermal.rotation import euler_to_dcm

    C = euler_to_dcm(np.array([0.1, -0.2, 0.7]))
    rate = 0.02  # °C/s
    F = _dynamics(C, np.array([0.0, 0.0, -9.8]), 0.7, 0.0, np.zeros(3), np.zeros(6), np.zeros(3), 24, False, -1,
                  18, 3.0, 15, 21, rate)
    np.testing.assert_allclose(F[6:9, 21:24], rate * C, rtol=1e-15)
    np.testing.assert_allclose(F[3:6, 18:21], 3.0 * C, rtol=1e-15)
    np.testing.assert_array_equal(F[6:9, 15:18], C)
    cfg = EKFConfig(gyro_bias_instability=(1e-8,) * 3, gyro_bias_instability_states=True,
                    gyro_bias_tau_s=(np.inf,) * 3, accel_temp_coeff_sigma=(1e-4,) * 3,
                    gyro_rate_coeff_sigma=(2e-5,) * 3)
    f = ResidualBiasEKF(cfg)
    assert (f.DIM, f.i_instability, f.i_accel_tc, f.i_rate_coeff) == (24, 15, 18, 21)
    rng = np.random.default_rng(0)
    A = rng.standard_normal((24, 24))
    P = A @ A.T * 1e-12
    L = np.zeros((3, 24))
    L[:, 9:12] = L[:, 15:18] = np.eye(3)
    L[:, 21:24] = rate * np.eye(3)
    np.testing.assert_allclose(f.bias_cov(P, rate), L @ P @ L.T, rtol=1e-12)
    x = np.zeros(24)
    x[9:12], x[15:18], x[21:24] = 1e-7, 2e-7, 5e-6
    f.kf.x = x.reshape(-1, 1)
    f.correct(np.r_[0.7, 0.0, 0.0, np.zeros(3), 1.0, 0.0, 0.0, 0.0, np.zeros(6)])
    np.testing.assert_allclose(f.gyro_bias_at(rate), 3e-7 + 5e-6 * rate, rtol=1e-14)
    with pytest.raises(ValueError, match="gyro_rate_coeff_sigma"):
        EKFConfig(gyro_rate_coeff_sigma=(1e-5, -1.0, 1e-5))


def test_misalignment_states_drive_the_attitude_through_the_rate_they_multiply():
    """δω_r = m_rc·ω_c: each misalignment state turns ψ at C_nb[:, r]·ω_c; the feedback removes M̂·d from the
    increments; 15 + 3 + 6 = 24 states."""
    from insthermal.ekf import _dynamics
    from insthermal.rotation import euler_to_dcm

    C = euler_to_dcm(np.array([0.1, -0.2, 0.7]))
    w = np.array([0.01, -0.02, 0.09])
    F = _dynamics(C, np.array([0.0, 0.0, -9.8]), 0.7, 0.0, np.zeros(3), np.zeros(3), w, 24, True, 18)
    M = np.zeros((3, 3))
    for k, (r, c) in enumerate([(0, 1), (0, 2), (1, 0), (1, 2), (2, 0), (2, 1)]):
        np.testing.assert_allclose(F[6:9, 18 + k], C[:, r] * w[c], rtol=1e-15)
        M[r, c] = 1e-4 * (k + 1)
    # the six columns together are C_nb·M·ω for any M
    np.testing.assert_allclose(F[6:9, 18:24] @ (1e-4 * np.arange(1, 7)), C @ M @ w, rtol=1e-12)
    f = ResidualBiasEKF(EKFConfig(scale_factor_states=True, misalignment_states=True))
    assert f.DIM == 24 and f.i_misalignment == 18
    f.gyro_misalignment_ = 1e-4 * np.arange(1, 7)
    d = np.array([[0.01, -0.02, 0.09]])
    np.testing.assert_allclose(f.compensate_increments(d), d - (M @ d[0])[None, :], rtol=1e-14)


@pytest.mark.parametrize("layout", ["15", "18 instability", "21 accel-tc", "24 rate-coeff", "24 rotation",
                                    "15 accel-turns", "15 still-held"])
def test_the_compiled_twin_is_filterpy(layout):
    """The compiled engine runs filterpy's predict and update equations: on the same record (a land vehicle with
    GNSS position and velocity; 15 states, + instability, + accelerometer temperature coefficients, + gyro rate
    coefficients, or + scale factors and misalignments; the accelerometer scale factor covered over the turns; a
    parked unit that cannot gyrocompass, its still span's attitude held) states and covariances agree to 1e-10
    relative, NIS to 1e-9."""
    states = int(layout.split()[0])

    from insthermal.navigate import NavConfig, navigate
    from sim.closedloop import initial_rpy, make_aiding, make_imu_record

    dur = 600.0
    still = layout == "15 still-held"
    tr = tj.static(dur, 20, 40.0, rpy_deg=(1.0, -2.0, 30.0)) if still else tj.manoeuvre(tj.LAND_VEHICLE, dur, 20,
                                                                                        40.0, heading_deg=30)
    sol = simulate_thermal(ThermalProfile("warmup", 20.0), dur + 2)
    rec, truth = make_imu_record(tr, ImuErrorModel(get_preset("navigation"), seed=2), sol, sensor_reading(sol), 20)
    aids = make_aiding(tr, truth, "zupt" if still else "gnss", 0.5, 5, velocity_sigma=0.05)
    rot = layout == "24 rotation"
    bi = {} if states == 15 or rot else dict(
        gyro_bias_instability=(0.005 * DPH_TO_RPS,) * 3, gyro_bias_tau_s=(np.inf,) * 3,
        gyro_bias_instability_tau_s=(600.0,) * 3, gyro_bias_instability_states=True)
    if states >= 21 and not rot:
        bi["accel_temp_coeff_sigma"] = (1.5 * UG_TO_MPS2,) * 3
    if layout == "24 rate-coeff":
        bi["gyro_rate_coeff_sigma"] = (0.1 * DPH_TO_RPS * 60.0,) * 3  # 0.1 °/h per °C/min
    cfg = NavConfig(init_llh=(float(tr.lat[0]), float(tr.lon[0]), float(tr.h[0])), init_rpy=tuple(initial_rpy(tr)),
                    ekf=EKFConfig(scale_factor_states=rot, misalignment_states=rot, **bi), store_prior=True,
                    accel_sf_misalignment=1e-3 if layout == "15 accel-turns" else None, rest_first_estimate=not still)
    a = navigate(rec, aids, None, cfg)
    b = navigate(rec, aids, None, dataclasses.replace(cfg, engine="filterpy"))
    assert a.sigma.shape[1] == states

    def rel(x, y):
        return float(np.max(np.abs(x - y)) / np.max(np.abs(y)))

    for name in ("llh", "v_n", "q_nb", "gyro_bias", "accel_bias", "sigma", "prior_P", "P_att", "P_gyro_bias"):
        x, y = getattr(a, name), getattr(b, name)
        assert rel(x, y) < 1e-10, (name, rel(x, y))
    for kind in ("zupt",) if still else ("position", "velocity"):
        na, nb = a.updates[kind].nis, b.updates[kind].nis
        assert np.max(np.abs(na - nb) / nb) < 1e-9, kind
    with pytest.raises(ValueError, match="`engine` must be one of compiled, filterpy"):
        NavConfig(engine="numpy")
