"""Mechanization + residual-bias EKF in closed loop over a simulated run.

The gyro fed to the INS is ``ω̃ − f(T) − b̂_g`` (RBF prediction from the 1 Hz sensor
reading, held; filter estimate), the accelerometer ``f̃ − b̂_a``. Between aiding
epochs the strapdown kernel runs over the IMU chunk; at each epoch the filter
propagates with the chunk means, updates (ZUPT or position fix), corrects the state
and resets. The sensor errors are generated in blocks (vectorised) ahead of the loop.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from insthermal import earth
from insthermal.ekf import ResidualBiasEKF
from insthermal.model import ExtrapolationWarning
from insthermal.rotation import quat_mult, rotvec_to_quat, small_angle_error
from sim.strapdown import _mechanize_kernel

__all__ = ["ClosedLoopResult", "run_closed_loop", "AIDING_KINDS"]

AIDING_KINDS = ("zupt", "position", "none")


@dataclass(frozen=True)
class ClosedLoopResult:
    """Errors at the aiding epochs (estimate − truth, SI).

    Attributes
    ----------
    t_s : ndarray, shape (K,)
    att_err : ndarray, shape (K, 3)
        ψ (rad): tilts about N, E and the heading error about D.
    pos_err : ndarray, shape (K, 3)
        NED metres.
    vel_err : ndarray, shape (K, 3)
        m/s.
    gyro_bias_true : ndarray, shape (K, 3)
        True additive gyro bias (mean over each aiding interval), rad/s.
    gyro_thermal_true : ndarray, shape (K, 3)
        Thermal part of the true bias (interval mean), rad/s.
    gyro_bias_est : ndarray, shape (K, 3)
        Total bias the INS removed: f(T) + b̂_g (rad/s).
    sigma : ndarray, shape (K, n)
        Filter 1σ after each update, n = 15 or 18 states (NaN without a filter).
    gyro_sf_est : ndarray, shape (K, 3)
        Gyro scale-factor estimate (zeros without those states).
    prior_err : ndarray, shape (K, 9)
        [δv, ψ, δb_g] errors just before each update (NaN without a filter), for NEES.
    prior_P : ndarray, shape (K, 9, 9)
        The matching prior covariance block.
    nis : ndarray, shape (K,)
    """

    t_s: np.ndarray
    att_err: np.ndarray
    pos_err: np.ndarray
    vel_err: np.ndarray
    gyro_bias_true: np.ndarray
    gyro_thermal_true: np.ndarray
    gyro_bias_est: np.ndarray
    sigma: np.ndarray
    prior_err: np.ndarray
    prior_P: np.ndarray
    nis: np.ndarray
    gyro_sf_est: np.ndarray = None

    @property
    def gyro_bias_err(self):
        """Total bias estimate minus truth, (K, 3) rad/s."""
        return self.gyro_bias_est - self.gyro_bias_true


def _nav_errors(states, traj, idx):
    """Attitude, position, velocity errors of stored states (K, 10) against the truth at epochs idx."""
    lat, lon, h = traj.lat[idx], traj.lon[idx], traj.h[idx]
    rn, re = np.vectorize(earth.radii)(lat)
    att = small_angle_error(states[:, 6:10], traj.q_nb[idx])
    pos = np.column_stack([(states[:, 0] - lat) * (rn + h), (states[:, 1] - lon) * (re + h) * np.cos(lat),
                           -(states[:, 2] - h)])
    return att, pos, states[:, 3:6] - traj.v_n[idx]


def run_closed_loop(traj, imu, thermal_sol, temp_reading, model=None, ekf_config=None, aiding="zupt",
                    aid_rate_hz=1.0, aid_sigma=0.01, vertical="free", seed=0, init_att_err_rad=(0.0, 0.0, 0.0),
                    block_s=3600.0, ekf_extra_q=None, covariance_substeps=1):
    """Run one closed-loop case.

    Parameters
    ----------
    traj : sim.trajectory.Trajectory
    imu : sim.imu.ImuErrorModel
        Consumed (its noise streams advance).
    thermal_sol : sim.thermal.ThermalSolution
    temp_reading : tuple (t_s (K,), temp_c (K,))
        The 1 Hz sensor reading.
    model : ThermalBiasModel, optional
        RBF compensation (deterministic input); none without it.
    ekf_config : EKFConfig, optional
        Filter; with ``aiding='none'`` or ``ekf_config=None`` the INS runs free.
    aiding : {'zupt', 'position', 'none'}
    aid_rate_hz : float
        Aiding (and output) rate; the IMU rate must be a multiple of it.
    aid_sigma : float
        ZUPT σ (m/s) or position σ (m).
    vertical : {'free', 'hold'}
    seed : int
        Position-fix noise.
    init_att_err_rad : sequence of 3
        Initial attitude error ψ applied to the INS.
    block_s : float
        Length of the blocks in which sensor errors are generated.
    ekf_extra_q : callable, optional
        ``f(t_s, temp_rate_cps, extrapolated) -> (3,)`` extra residual-bias PSD (rad²/s³).
    covariance_substeps : int
        The filter's transition matrix over an aiding interval is accumulated over this many
        sub-intervals (chunk means of C_nb, f_n, ω_ib_b over each); 1 = one step per interval.

    Returns
    -------
    ClosedLoopResult
    """
    if aiding not in AIDING_KINDS:
        raise ValueError(f"`aiding` must be one of {AIDING_KINDS}, got {aiding!r}")
    if not (np.isfinite(aid_rate_hz) and aid_rate_hz > 0):
        raise ValueError(f"`aid_rate_hz` must be positive, got {aid_rate_hz!r}")
    if not (np.isfinite(aid_sigma) and aid_sigma > 0):
        raise ValueError(f"`aid_sigma` must be positive, got {aid_sigma!r}")
    dt = traj.dt
    rate = 1.0 / dt
    m = int(round(rate / aid_rate_hz))
    if m < 1 or abs(m - rate / aid_rate_hz) > 1e-6 * m:
        raise ValueError(f"IMU rate {rate:g} Hz must be a multiple of the aiding rate {aid_rate_hz:g} Hz")
    n = traj.n_steps
    K = n // m
    use_filter = ekf_config is not None and aiding != "none"
    ekf = ResidualBiasEKF(ekf_config) if use_filter else None
    rng = np.random.default_rng(seed)
    t_T, T = (np.asarray(a, dtype=float) for a in temp_reading)
    s = traj.initial_state().to_array()
    s[6:10] = quat_mult(rotvec_to_quat(np.asarray(init_att_err_rad, float)), s[6:10])
    out = np.empty((1, 10))
    post = np.empty((K, 10))
    prior = np.full((K, 10), np.nan)
    sig = np.full((K, ekf.DIM if ekf is not None else 15), np.nan)
    prior_P = np.full((K, 9, 9), np.nan)
    prior_b = np.full((K, 3), np.nan)
    nis = np.full(K, np.nan)
    b_true = np.empty((K, 3))
    b_therm = np.empty((K, 3))
    b_est = np.zeros((K, 3))
    sf_est = np.zeros((K, 3))
    # RBF prediction at the held reading, for every aiding epoch (the reading in force during it)
    t_epoch_end = (np.arange(K) + 1) * m * dt
    i_T = np.clip(np.searchsorted(t_T, t_epoch_end - m * dt, side="right") - 1, 0, t_T.size - 1)
    f_epoch = np.zeros((K, 3))
    extrap = np.zeros(K, dtype=bool)
    rate_T = np.zeros(K)
    if model is not None:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ExtrapolationWarning)
            f_T, flags = model.predict(T, t_T, return_extrapolated=True)
        f_epoch, extrap = f_T[i_T], flags[i_T]
    if ekf_extra_q is not None:
        from insthermal.records import temperature_rate

        rate_T = temperature_rate(t_T, T)[i_T]
    # measurement noise matching the σ the filter is told (ZUPT: residual motion of a parked vehicle)
    meas_noise = aid_sigma * rng.standard_normal((K, 3))
    S = int(covariance_substeps)
    if S != covariance_substeps or S < 1 or m % S:
        raise ValueError(f"`covariance_substeps` must divide the {m} IMU steps of an aiding interval, got "
                         f"{covariance_substeps!r}")
    sub = m // S
    sums_sub = np.zeros((S, 12))
    per_block = max(1, int(block_s * aid_rate_hz))
    hold = vertical == "hold"
    # ideal increments are generated block by block too: memory stays bounded on 24 h runs
    for start, dth_i, dv_i in traj.iter_increments(per_block * m):
        k0 = start // m
        k1 = min(K, k0 + per_block)
        if k1 <= k0:
            break
        cut = (k1 - k0) * m
        t_imu = (np.arange(start, start + cut) + 0.5) * dt
        dth_b, dv_b, truth = imu.corrupt(dth_i[:cut], dv_i[:cut], dt,
                                         thermal_sol.at(t_imu) if imu.thermal else None)
        b_true[k0:k1] = truth.gyro_bias.reshape(k1 - k0, m, 3).mean(axis=1)
        b_therm[k0:k1] = truth.gyro_thermal.reshape(k1 - k0, m, 3).mean(axis=1)
        # the deterministic RBF input is known for the whole block
        dth_b -= np.repeat(f_epoch[k0:k1], m, axis=0) * dt
        for k in range(k0, k1):
            j = (k - k0) * m
            dth, dv = dth_b[j:j + m], dv_b[j:j + m]
            if ekf is not None:
                dth = dth - ekf.gyro_bias_ * dt
                if ekf.DIM == 18:
                    dth = dth - ekf.gyro_sf_ * dth  # (ω̃ − b̂)/(1 + ŝ) to first order
                dv = dv - ekf.accel_bias_ * dt
                b_est[k] = f_epoch[k] + ekf.gyro_bias_
            else:
                b_est[k] = f_epoch[k]
            if S == 1:
                sums_sub[0] = 0.0
                _mechanize_kernel(s, dth, dv, dt, hold, m, out, sums_sub[0])
            else:
                sums_sub[:] = 0.0
                for i in range(S):
                    _mechanize_kernel(s, dth[i * sub:(i + 1) * sub], dv[i * sub:(i + 1) * sub], dt, hold, sub,
                                      out, sums_sub[i])
            if ekf is not None:
                extra = None if ekf_extra_q is None else ekf_extra_q(t_epoch_end[k], rate_T[k], extrap[k])
                w_b = dth.reshape(S, sub, 3).sum(axis=1) / (sub * dt) if ekf.DIM == 18 else None
                ekf.propagate(m * dt, (sums_sub[:, :9] / sub).reshape(S, 3, 3), sums_sub[:, 9:] / (sub * dt),
                              s[0], s[2], s[3:6], extra, omega_ib_b=w_b)
                prior[k] = s[:10]
                prior_P[k] = ekf.P[3:12, 3:12]
                prior_b[k] = b_est[k]
                if aiding == "zupt":
                    u = ekf.update_zupt(s[3:6] - traj.v_n[(k + 1) * m] - meas_noise[k], aid_sigma)
                else:
                    jj = (k + 1) * m
                    rn0, re0 = earth.radii(traj.lat[jj])
                    e = meas_noise[k]
                    meas = np.array([traj.lat[jj] + e[0] / rn0, traj.lon[jj] + e[1] / (re0 * np.cos(traj.lat[jj])),
                                     traj.h[jj] - e[2]])
                    u = ekf.update_position(s[0:3], meas, aid_sigma)
                nis[k] = u.nis
                ekf.correct(s)
                sig[k] = ekf.sigma
                sf_est[k] = ekf.gyro_sf_
            post[k] = s[:10]
    idx = (np.arange(K) + 1) * m
    att, pos, vel = _nav_errors(post, traj, idx)
    prior_err = np.full((K, 9), np.nan)
    if ekf is not None:
        pa, _, pv = _nav_errors(prior, traj, idx)
        # the filter's bias state is the residual the INS still sees: truth − removed estimate
        prior_err = np.column_stack([pv, pa, b_true - prior_b])
    return ClosedLoopResult(t_s=t_epoch_end, att_err=att, pos_err=pos, vel_err=vel, gyro_bias_true=b_true,
                            gyro_thermal_true=b_therm, gyro_bias_est=b_est, sigma=sig, prior_err=prior_err,
                            prior_P=prior_P, nis=nis, gyro_sf_est=sf_est)
