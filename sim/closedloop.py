"""The simulator's side of a closed-loop run: make the records, call the navigator, judge it.

Data flow one way: truth trajectory + sensor-error model → an IMU record and aiding
(:class:`insthermal.records.NavRecord`, :class:`~insthermal.records.Zupt`,
:class:`~insthermal.records.PositionFixes`) → :func:`insthermal.navigate.navigate`, which sees
no truth → the solution compared with the truth here (:func:`judge`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from insthermal import earth
from insthermal.navigate import NavConfig, navigate
from insthermal.records import BodyVelocity, NavRecord, PositionFixes, VelocityFixes, Zupt
from insthermal.rotation import quat_mult, quat_to_euler, rotvec_to_quat, small_angle_error

__all__ = ["ClosedLoopResult", "run_closed_loop", "AIDING_KINDS", "make_imu_record", "make_aiding", "judge",
           "TruthSeries"]

AIDING_KINDS = ("zupt", "position", "gnss", "velocity", "none")


@dataclass(frozen=True)
class TruthSeries:
    """Truth the navigator never sees, at the epochs (every ``epoch_steps`` IMU steps).

    Attributes
    ----------
    idx : ndarray of int, shape (K,)
        Trajectory index of each epoch end.
    gyro_bias : ndarray, shape (K, 3)
        True additive gyro bias (mean over each epoch), rad/s.
    gyro_thermal : ndarray, shape (K, 3)
        Its thermal part, rad/s.
    """

    idx: np.ndarray
    gyro_bias: np.ndarray
    gyro_thermal: np.ndarray


@dataclass(frozen=True)
class ClosedLoopResult:
    """Errors at the epochs (estimate − truth, SI).

    Attributes
    ----------
    t_s : ndarray, shape (K,)
    att_err : ndarray, shape (K, 3)
        ψ (rad): tilts about N, E and the heading error about D.
    pos_err : ndarray, shape (K, 3)
        NED metres.
    vel_err : ndarray, shape (K, 3)
        m/s.
    gyro_bias_true, gyro_thermal_true : ndarray, shape (K, 3)
        True additive gyro bias and its thermal part (epoch means), rad/s.
    gyro_bias_est : ndarray, shape (K, 3)
        Total bias the INS removed: f(T) + b̂_g (rad/s).
    sigma : ndarray, shape (K, n)
        Filter 1σ after each epoch (NaN without a filter).
    prior_err : ndarray, shape (K, 9)
        [δv, ψ, δb_g] just before each update (NaN without a filter or ``store_prior``), for NEES.
    prior_P : ndarray, shape (K, 9, 9)
        The matching prior covariance block.
    nis : ndarray, shape (K,)
    gyro_sf_est : ndarray, shape (K, 3)
    solution : insthermal.navigate.NavSolution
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
    solution: object = None

    @property
    def gyro_bias_err(self):
        """Total bias estimate minus truth, (K, 3) rad/s."""
        return self.gyro_bias_est - self.gyro_bias_true


def make_imu_record(traj, imu, thermal_sol, temp_reading, epoch_steps, block_s=3600.0, name="simulated IMU"):
    """The record a lab would log: corrupted increments and the held temperature reading.

    Parameters
    ----------
    traj : sim.trajectory.Trajectory
    imu : sim.imu.ImuErrorModel
        Consumed (its noise streams advance).
    thermal_sol : sim.thermal.ThermalSolution
    temp_reading : tuple (t_s (M,), temp_c (M,))
        The sensor reading (1 Hz); each IMU row carries the latest reading at its time stamp.
    epoch_steps : int
        Truth is averaged over epochs of this many steps; the record holds whole epochs.
    block_s : float
        Sensor errors are generated in blocks of this length.

    Returns
    -------
    record : NavRecord
        Row k is the interval ((k)·dt, (k+1)·dt], stamped (k+1)·dt.
    truth : TruthSeries
    """
    dt = traj.dt
    m = int(epoch_steps)
    K = traj.n_steps // m
    n = K * m
    dth = np.empty((n, 3))
    dv = np.empty((n, 3))
    b_true = np.empty((K, 3))
    b_therm = np.empty((K, 3))
    per_block = max(1, int(round(block_s / (m * dt)))) * m
    for start, dth_i, dv_i in traj.iter_increments(per_block):
        if start >= n:
            break
        cut = min(dth_i.shape[0], n - start)
        t_imu = (np.arange(start, start + cut) + 0.5) * dt
        a, b, truth = imu.corrupt(dth_i[:cut], dv_i[:cut], dt, thermal_sol.at(t_imu) if imu.thermal else None)
        dth[start:start + cut], dv[start:start + cut] = a, b
        k0, k1 = start // m, (start + cut) // m
        b_true[k0:k1] = truth.gyro_bias.reshape(k1 - k0, m, 3).mean(axis=1)
        b_therm[k0:k1] = truth.gyro_thermal.reshape(k1 - k0, m, 3).mean(axis=1)
    t_rows = (np.arange(n) + 1) * dt
    t_T, T = (np.asarray(x, dtype=float) for x in temp_reading)
    iT = np.clip(np.searchsorted(t_T, t_rows, side="right") - 1, 0, t_T.size - 1)
    rec = NavRecord(t_rows, dth, dv, T[iT], dt, name)
    return rec, TruthSeries((np.arange(K) + 1) * m, b_true, b_therm)


def make_aiding(traj, truth, kind, sigma, seed, velocity_sigma=None, nhc=False, nhc_sigma=0.05, odometer_sigma=None):
    """Aiding measured from the truth at the epochs, with seeded white noise of the stated σ.

    ``zupt``: the residual motion of a parked vehicle (drawn, σ) is what the ZUPT claims to be
    zero; ``position``: fixes; ``gnss``: fixes and velocities (``velocity_sigma``);
    ``velocity``: velocities only.
    """
    rng = np.random.default_rng(seed)
    idx = truth.idx
    K = idx.size
    noise = sigma * rng.standard_normal((K, 3))
    t = idx * traj.dt
    out = []
    if nhc or odometer_sigma is not None:
        # the truth moves along body x: v_b = (speed, 0, 0); the constraints hold within their σ
        rng_b = np.random.default_rng(np.random.SeedSequence([seed, 77]))
        from insthermal.rotation import quat_to_dcm

        C = quat_to_dcm(traj.q_nb[idx])
        vb = np.einsum("kji,kj->ki", C, traj.v_n[idx])
        meas = vb + rng_b.standard_normal((K, 3)) * np.array([odometer_sigma or 0.0, nhc_sigma, nhc_sigma])
        if odometer_sigma is None:
            meas[:, 0] = np.nan
        if not nhc:
            meas[:, 1:] = np.nan
        out.append(BodyVelocity(t, meas, np.array([odometer_sigma or np.nan, nhc_sigma, nhc_sigma]),
                                name="NHC/odometer"))
    if kind == "none":
        return out
    if kind == "zupt":
        return out + [Zupt(t, sigma, v_n=traj.v_n[idx] + noise, name="ZUPT")]
    if kind in ("position", "gnss"):
        lat = traj.lat[idx]
        rn, re = np.vectorize(earth.radii)(lat)
        llh = np.column_stack([lat + noise[:, 0] / rn, traj.lon[idx] + noise[:, 1] / (re * np.cos(lat)),
                               traj.h[idx] - noise[:, 2]])
        out.append(PositionFixes(t, llh, sigma, name="position fixes"))
    if kind in ("gnss", "velocity"):
        vs = velocity_sigma if velocity_sigma is not None else (sigma if kind == "velocity" else 0.05)
        vn = traj.v_n[idx] + vs * rng.standard_normal((K, 3))
        out.append(VelocityFixes(t, vn, vs, name="velocity fixes"))
    return out


def judge(sol, traj, truth):
    """Errors of a navigation solution against the truth (see :class:`ClosedLoopResult`)."""
    idx = np.round((sol.t_s - 0.0) / traj.dt).astype(int)
    if not np.array_equal(idx, truth.idx):
        raise ValueError("the solution's epochs are not the truth's epochs")
    lat, lon, h = traj.lat[idx], traj.lon[idx], traj.h[idx]
    rn, re = np.vectorize(earth.radii)(lat)

    def errs(states):
        att = small_angle_error(states[:, 6:10], traj.q_nb[idx])
        pos = np.column_stack([(states[:, 0] - lat) * (rn + h), (states[:, 1] - lon) * (re + h) * np.cos(lat),
                               -(states[:, 2] - h)])
        return att, pos, states[:, 3:6] - traj.v_n[idx]

    post = np.column_stack([sol.llh, sol.v_n, sol.q_nb])
    att, pos, vel = errs(post)
    K = idx.size
    prior_err = np.full((K, 9), np.nan)
    prior_P = np.full((K, 9, 9), np.nan)
    if sol.prior_state is not None:
        pa, _, pv = errs(sol.prior_state)
        # the filter's bias state is the residual the INS still sees: truth − removed estimate
        prior_err = np.column_stack([pv, pa, truth.gyro_bias - sol.prior_gyro_bias])
        prior_P = sol.prior_P[:, 3:12, 3:12]
    return ClosedLoopResult(t_s=sol.t_s, att_err=att, pos_err=pos, vel_err=vel, gyro_bias_true=truth.gyro_bias,
                            gyro_thermal_true=truth.gyro_thermal, gyro_bias_est=sol.gyro_bias, sigma=sol.sigma,
                            prior_err=prior_err, prior_P=prior_P, nis=sol.nis, gyro_sf_est=sol.gyro_sf, solution=sol)


def initial_rpy(traj, init_att_err_rad=(0.0, 0.0, 0.0)):
    """The attitude the INS is started with: the truth rotated by ψ (rad)."""
    q = quat_mult(rotvec_to_quat(np.asarray(init_att_err_rad, float)), traj.q_nb[0])
    return quat_to_euler(q)


def run_closed_loop(traj, imu, thermal_sol, temp_reading, model=None, ekf_config=None, aiding="zupt",
                    aid_rate_hz=1.0, aid_sigma=0.01, vertical="free", seed=0, init_att_err_rad=(0.0, 0.0, 0.0),
                    block_s=3600.0, ekf_extra_q=None, covariance_substeps=1, velocity_sigma=None):
    """Make the records of one simulated run, navigate them and judge the solution.

    Parameters
    ----------
    traj : sim.trajectory.Trajectory
    imu : sim.imu.ImuErrorModel
        Consumed (its noise streams advance).
    thermal_sol : sim.thermal.ThermalSolution
    temp_reading : tuple (t_s (K,), temp_c (K,))
        The 1 Hz sensor reading.
    model : ThermalBiasModel, optional
        RBF compensation (deterministic input).
    ekf_config : EKFConfig, optional
        Filter; with ``aiding='none'`` or ``ekf_config=None`` the INS runs free.
    aiding : {'zupt', 'position', 'gnss', 'velocity', 'none'}
    aid_rate_hz : float
        Aiding (and output) rate; the IMU rate must be a multiple of it.
    aid_sigma : float
        ZUPT σ (m/s) or position σ (m).
    vertical : {'free', 'hold'}
    seed : int
        Aiding noise.
    init_att_err_rad : sequence of 3
        Initial attitude error ψ applied to the INS.
    block_s : float
        Length of the blocks in which sensor errors are generated.
    ekf_extra_q : callable, optional
        ``f(t_s, temp_rate_cps, extrapolated) -> (3,)`` extra residual-bias PSD (rad²/s³).
    covariance_substeps : int
        Sub-intervals of the transition matrix over an aiding interval.
    velocity_sigma : float, optional
        Velocity σ (m/s) for ``gnss``.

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
    rate = 1.0 / traj.dt
    m = int(round(rate / aid_rate_hz))
    if m < 1 or abs(m - rate / aid_rate_hz) > 1e-6 * m:
        raise ValueError(f"IMU rate {rate:g} Hz must be a multiple of the aiding rate {aid_rate_hz:g} Hz")
    S = int(covariance_substeps)
    if S != covariance_substeps or S < 1 or m % S:
        raise ValueError(f"`covariance_substeps` must divide the {m} IMU steps of an aiding interval, got "
                         f"{covariance_substeps!r}")
    rec, truth = make_imu_record(traj, imu, thermal_sol, temp_reading, m, block_s)
    use_filter = ekf_config is not None and aiding != "none"
    aids = make_aiding(traj, truth, aiding, aid_sigma, seed, velocity_sigma) if use_filter else []
    kw = {} if ekf_config is None else {"ekf": ekf_config}
    cfg = NavConfig(init_llh=(float(traj.lat[0]), float(traj.lon[0]), float(traj.h[0])),
                    init_v_n=tuple(traj.v_n[0]), init_rpy=tuple(initial_rpy(traj, init_att_err_rad)),
                    vertical=vertical, output_interval_s=m * traj.dt, covariance_substeps=S,
                    gyro_bias_psd=ekf_extra_q, use_filter=use_filter, store_prior=use_filter, **kw)
    sol = navigate(rec, aids, model, cfg)
    return judge(sol, traj, truth)
