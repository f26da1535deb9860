"""Mechanization + residual-bias EKF in closed loop over a simulated run.

The gyro fed to the INS is ``ω̃ − f(T) − b̂_g`` (RBF prediction from the 1 Hz sensor
reading, held; filter estimate), the accelerometer ``f̃ − b̂_a``. Between aiding
epochs the strapdown kernel runs over the IMU chunk; at each epoch the filter
propagates with the chunk means, updates (ZUPT or position fix), corrects the state
and resets.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from insthermal import earth
from insthermal.ekf import ResidualBiasEKF
from insthermal.rotation import small_angle_error
from sim.strapdown import _mechanize_kernel

__all__ = ["ClosedLoopResult", "run_closed_loop"]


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
    gyro_bias_err : ndarray, shape (K, 3)
        Total bias estimate (f(T) + b̂_g) minus true bias (chunk mean), rad/s; NaN without a filter.
    sigma : ndarray, shape (K, 15)
        Filter 1σ after the update (NaN without a filter).
    prior_err : ndarray, shape (K, 9)
        [δv, ψ, δb_g] errors just before each update, for NEES.
    prior_P : ndarray, shape (K, 9, 9)
        The matching prior covariance block.
    nis : ndarray, shape (K,)
    """

    t_s: np.ndarray
    att_err: np.ndarray
    pos_err: np.ndarray
    vel_err: np.ndarray
    gyro_bias_err: np.ndarray
    sigma: np.ndarray
    prior_err: np.ndarray
    prior_P: np.ndarray
    nis: np.ndarray


def run_closed_loop(traj, imu, thermal_sol, temp_reading, model=None, ekf_config=None, aiding="zupt",
                    aid_rate_hz=1.0, aid_sigma=0.01, vertical="free", seed=0, init_att_err_rad=(0.0, 0.0, 0.0)):
    """Run one closed-loop case.

    Parameters
    ----------
    traj : sim.trajectory.Trajectory
    imu : sim.imu.ImuErrorModel
    thermal_sol : sim.thermal.ThermalSolution
    temp_reading : tuple (t_s (K,), temp_c (K,))
        The 1 Hz sensor reading.
    model : ThermalBiasModel, optional
        RBF compensation (deterministic input); none without it.
    ekf_config : EKFConfig, optional
        Filter; with ``aiding='none'`` or ``ekf_config=None`` the INS runs free.
    aiding : {'zupt', 'position', 'none'}
    aid_rate_hz : float
    aid_sigma : float
        ZUPT σ (m/s) or position σ (m).
    vertical : {'free', 'hold'}
    seed : int
        Position-fix noise.
    init_att_err_rad : sequence of 3
        Initial attitude error ψ applied to the INS.

    Returns
    -------
    ClosedLoopResult
    """
    import warnings

    from insthermal.model import ExtrapolationWarning
    from insthermal.rotation import quat_mult, rotvec_to_quat

    if aiding not in ("zupt", "position", "none"):
        raise ValueError(f"`aiding` must be 'zupt', 'position' or 'none', got {aiding!r}")
    rate = 1.0 / traj.dt
    m = int(round(rate / aid_rate_hz))
    if m < 1 or abs(m - rate / aid_rate_hz) > 1e-9:
        raise ValueError(f"IMU rate {rate:g} Hz must be a multiple of the aiding rate {aid_rate_hz:g} Hz")
    dth_ideal, dv_ideal = traj.increments()
    n = dth_ideal.shape[0]
    k_epochs = n // m
    use_filter = ekf_config is not None and aiding != "none"
    ekf = ResidualBiasEKF(ekf_config) if use_filter else None
    rng = np.random.default_rng(seed)
    t_T, T = temp_reading
    s = traj.initial_state().to_array()
    s[6:10] = quat_mult(rotvec_to_quat(np.asarray(init_att_err_rad, float)), s[6:10])
    out = np.empty((1, 10))
    res = {k: np.full((k_epochs, 3), np.nan) for k in ("att", "pos", "vel", "berr")}
    sig = np.full((k_epochs, 15), np.nan)
    prior_err = np.full((k_epochs, 9), np.nan)
    prior_P = np.full((k_epochs, 9, 9), np.nan)
    nis = np.full(k_epochs, np.nan)
    dt = traj.dt
    t_imu = (np.arange(n) + 0.5) * dt
    # RBF prediction at the held 1 Hz reading, evaluated once per reading
    if model is not None:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ExtrapolationWarning)
            f_T = model.predict(T, t_T)
    for k in range(k_epochs):
        sl = slice(k * m, (k + 1) * m)
        dth, dv, truth = imu.corrupt(dth_ideal[sl], dv_ideal[sl], dt, thermal_sol.at(t_imu[sl]))
        comp = np.zeros(3)
        if model is not None:
            idx = np.clip(np.searchsorted(t_T, (k + 1) * m * dt, side="right") - 1, 0, t_T.size - 1)
            comp = f_T[idx]
        if ekf is not None:
            comp = comp + ekf.gyro_bias_
            dv = dv - ekf.accel_bias_ * dt
        dth = dth - comp * dt
        sums = np.zeros(12)
        _mechanize_kernel(s, dth, dv, dt, vertical == "hold", m, out, sums)
        j = (k + 1) * m
        if ekf is not None:
            ekf.propagate(m * dt, (sums[:9] / m).reshape(3, 3), sums[9:] / (m * dt), s[0], s[2], s[3:6])
            # prior errors for NEES: INS errors and the residual-bias error the filter should hold
            rn, re = earth.radii(traj.lat[j])
            ve = s[3:6] - traj.v_n[j]
            pe = small_angle_error(s[6:10], traj.q_nb[j])
            be = (comp - truth.gyro_bias.mean(axis=0))
            prior_err[k] = np.r_[ve, pe, be]
            prior_P[k] = ekf.P[3:12, 3:12]
            if aiding == "zupt":
                u = ekf.update_zupt(s[3:6], aid_sigma)
            else:
                meas = np.array([traj.lat[j], traj.lon[j], traj.h[j]])
                rn0, re0 = earth.radii(meas[0])
                noise = aid_sigma * rng.standard_normal(3)
                meas = meas + np.array([noise[0] / rn0, noise[1] / (re0 * np.cos(meas[0])), -noise[2]])
                u = ekf.update_position(s[0:3], meas, aid_sigma)
            nis[k] = u.nis
            ekf.correct(s)
            sig[k] = ekf.sigma
            total = (f_T[idx] if model is not None else 0.0) + ekf.gyro_bias_
            res["berr"][k] = total - truth.gyro_bias.mean(axis=0)
        rn, re = earth.radii(traj.lat[j])
        res["att"][k] = small_angle_error(s[6:10], traj.q_nb[j])
        res["pos"][k] = [(s[0] - traj.lat[j]) * (rn + traj.h[j]),
                         (s[1] - traj.lon[j]) * (re + traj.h[j]) * np.cos(traj.lat[j]), -(s[2] - traj.h[j])]
        res["vel"][k] = s[3:6] - traj.v_n[j]
    return ClosedLoopResult(t_s=(np.arange(k_epochs) + 1) * m * dt, att_err=res["att"], pos_err=res["pos"],
                            vel_err=res["vel"], gyro_bias_err=res["berr"], sigma=sig, prior_err=prior_err,
                            prior_P=prior_P, nis=nis)
