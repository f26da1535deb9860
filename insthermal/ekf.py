"""Closed-loop error-state EKF: the RBF prediction is a deterministic input, the filter takes the residual.

Fifteen states (Groves 2nd ed. ch. 14, local-navigation-frame form), all SI::

    x = [δr_N, δr_E, δr_D,  δv_N, δv_E, δv_D,  ψ_N, ψ_E, ψ_D,  δb_g (3, body),  δb_a (3, body)]
        (+ δs_g (3, body): gyro scale-factor errors, with ``scale_factor_states``)
        (+ δm_g (6, body): gyro misalignment / non-orthogonality, with ``misalignment_states``)
        (+ δg (3, body): the gyro bias instability as Gauss–Markov states, with ``gyro_bias_instability_states``)
        (+ δκ_a (3, body): accelerometer bias temperature coefficients, with ``accel_temp_coeff_sigma``)
        (+ δκ_r (3, body): gyro bias coefficients on the temperature rate, with ``gyro_rate_coeff_sigma``)

Errors are *estimate minus truth*; ψ is defined by C_nb,est = (I + [ψ×]) C_nb,true. The gyro
fed to the INS is ``ω̃ − f(T) − b̂_g``: the RBF prediction f(T) is removed deterministically
and ``b̂_g`` is the filter's residual-bias estimate. After every update the INS is corrected
and *all* error states are reset to zero (closed loop); the bias estimates are accumulated
in :attr:`gyro_bias_` and :attr:`accel_bias_`. Total thermal bias estimate = f(T) + b̂_g.

Propagation: the transition matrix over an aiding interval is built from the chunk means of
C_nb and f_n (second-order series), so the covariance moves at the aiding rate, not at 100 Hz.
filterpy's ``ExtendedKalmanFilter`` does predict/update (Joseph form); F and Q are set
before every predict (its ``predict`` uses ``self.F``) and z is passed as a (dim_z, 1) column (its ``update`` never
reshapes z: a flat z silently turns x into (dim_x, dim_z)).

This module never imports :mod:`sim`: a user with a real INS feeds it their own solution.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np
from filterpy.kalman import ExtendedKalmanFilter
from numba import njit

from insthermal import earth
from insthermal.ekfconfig import EKFConfig  # noqa: F401  (re-exported: it lived here)
from insthermal.errordynamics import _dynamics, _phi_qd, error_dynamics  # noqa: F401  (re-exported: they lived here)
from insthermal.kalman import ENGINES, _kf_predict, _kf_update  # noqa: F401  (ENGINES re-exported)
from insthermal.rotation import quat_mult_s, rotvec_to_quat_s

__all__ = ["error_dynamics", "ResidualBiasEKF", "UpdateResult", "MeasurementWarning", "rbf_process_noise"]

I3 = np.eye(3)


class MeasurementWarning(UserWarning):
    """A measurement was skipped (NaN)."""


@dataclass(frozen=True)
class UpdateResult:
    """Outcome of a measurement update.

    Attributes
    ----------
    innovation : ndarray, shape (m,)
    S : ndarray, shape (m, m)
        Innovation covariance.
    nis : float
        Normalised innovation squared yᵀS⁻¹y (χ² with m degrees of freedom if consistent).
    skipped : bool
        True if the measurement was NaN and not used.
    """

    innovation: np.ndarray
    S: np.ndarray
    nis: float
    skipped: bool = False


def rbf_process_noise(temp_rate_cps, extrapolated, rate_sigma_rps_per_cps, extrap_sigma_rps, tau_s):
    """Extra residual-bias PSD (rad²/s³, per axis) that follows the RBF model's uncertainty.

    A temperature-only model misses the rate (Shupe) term and is blind outside its
    calibrated range: the residual bias there moves by about ``rate_sigma·|dT/dt|`` and
    ``extrap_sigma``. Spread over the correlation time ``tau_s`` as a Gauss–Markov
    driving noise ``2σ²/τ``.

    Parameters
    ----------
    temp_rate_cps : float
        Magnitude of dT/dt, °C/s.
    extrapolated : bool
    rate_sigma_rps_per_cps : array_like (3,)
    extrap_sigma_rps : array_like (3,)
    tau_s : float

    Returns
    -------
    ndarray, shape (3,)
    """
    s = np.asarray(rate_sigma_rps_per_cps, dtype=float) * abs(float(temp_rate_cps))
    if extrapolated:
        s = np.hypot(s, np.asarray(extrap_sigma_rps, dtype=float))
    return 2.0 * s**2 / tau_s


@njit(cache=True)
def _correct_nav(state, x):
    """Closed-loop feedback of the navigation error states: r, v and attitude (C ← exp(−[ψ×]) C)."""
    lat, h = state[0], state[2]
    rn, re = earth.radii(lat)
    state[0] = lat - x[0] / (rn + h)
    state[1] = state[1] - x[1] / ((re + h) * math.cos(lat))
    state[2] = h + x[2]
    for i in range(3):
        state[3 + i] -= x[3 + i]
    # q ← exp(−ψ/2) ⊗ q, normalised; in scalars (this runs at every update)
    a0, a1, a2, a3 = rotvec_to_quat_s(-x[6], -x[7], -x[8])
    q0, q1, q2, q3 = quat_mult_s(a0, a1, a2, a3, state[6], state[7], state[8], state[9])
    nq = math.sqrt(q0 ** 2 + q1 ** 2 + q2 ** 2 + q3 ** 2)
    state[6], state[7], state[8], state[9] = q0 / nq, q1 / nq, q2 / nq, q3 / nq


@njit(cache=True)
def _reported(gb, grc, irc, rate, ab, atc, iat, dT, gt, abe):
    """Into ``gt`` and ``abe`` (3,): the reported gyro bias — gb (3,), or the sum of its two parts (6,: with
    instability states), plus κ_r·Ṫ with rate coefficients (``irc`` ≥ 0) — and accelerometer bias (+ κ·ΔT with
    coefficient states, ``iat`` ≥ 0)."""
    for c in range(3):
        gt[c] = gb[c] + gb[3 + c] if gb.shape[0] == 6 else gb[c]
        if irc >= 0:
            gt[c] += grc[c] * rate
        abe[c] = ab[c] + atc[c] * dT if iat >= 0 else ab[c]


@njit(cache=True)
def _reported_bias_cov(P, bi_cov, ib, irc, rate, out):
    """Into ``out`` (3, 3): the covariance of the reported gyro bias b + g + κ_r·Ṫ from P (the bias block; the
    instability's states ``ib`` ≥ 0 with the cross terms, or its variance ``bi_cov`` where it is not a state; the rate
    coefficients ``irc`` ≥ 0 at the temperature rate ``rate``)."""
    for a in range(3):
        for c in range(3):
            if ib < 0:
                v = P[9 + a, 9 + c] + bi_cov[a, c]
            else:
                v = P[9 + a, 9 + c] + P[ib + a, ib + c] + P[9 + a, ib + c] + P[ib + a, 9 + c]
            if irc >= 0:
                v += rate * (P[9 + a, irc + c] + P[irc + a, 9 + c]) + rate * rate * P[irc + a, irc + c]
                if ib >= 0:
                    v += rate * (P[ib + a, irc + c] + P[irc + a, ib + c])
            out[a, c] = v


@njit(cache=True)
def _reported_accel_var(P, iat, dT, out):
    """Into ``out`` (3,): the variance of the reported accelerometer bias b_a + κ·ΔT from P (with the coefficient
    states ``iat`` ≥ 0: var b_a + ΔT²·var κ + 2ΔT·cov(b_a, κ))."""
    for c in range(3):
        v = P[12 + c, 12 + c]
        if iat >= 0:
            v = v + dT**2 * P[iat + c, iat + c] + 2 * dT * P[12 + c, iat + c]
        out[c] = v


class ResidualBiasEKF:
    """Closed-loop 15-state INS error filter on filterpy (+3 gyro scale factors, +6 gyro misalignments).

    Parameters
    ----------
    config : EKFConfig
    engine : {'compiled', 'filterpy'}
        Who runs the predict and update equations: filterpy's ``ExtendedKalmanFilter`` (the engine of record), or
        its compiled twin (the same equations, one numba call each: the default, several times faster per epoch).
        Either way ``kf`` holds the filter's x, P, F and Q.

    Attributes
    ----------
    gyro_bias_ : ndarray, shape (3,)
        Accumulated residual gyro bias estimate, rad/s (body).
    accel_bias_ : ndarray, shape (3,)
        Accumulated accelerometer bias estimate, m/s².
    gyro_sf_ : ndarray, shape (3,)
        Accumulated gyro scale-factor estimate (zeros without those states).
    gyro_misalignment_ : ndarray, shape (6,)
        Accumulated misalignment estimate (m_xy, m_xz, m_yx, m_yz, m_zx, m_zy), rad (zeros without).
    P : ndarray, shape (n, n)
    bias_instability_var : ndarray, shape (3,)
        Variance of the bias part that is not a state (the square of ``gyro_bias_instability``), rad²/s²;
        zeros without.
    n_skipped : int
        Measurements skipped because they were NaN.
    """

    def __init__(self, config: EKFConfig | None = None, engine: str = "compiled"):
        if engine not in ENGINES:
            raise ValueError(f"`engine` must be one of {', '.join(ENGINES)}, got {engine!r}")
        self.engine = engine
        self.config = c = config or EKFConfig()
        self.has_scale_factor = bool(c.scale_factor_states)
        # the misalignment states come after the scale factors (or after the accelerometer biases)
        self.i_misalignment = 15 + 3 * self.has_scale_factor if c.misalignment_states else -1
        self.DIM = 15 + 3 * self.has_scale_factor + 6 * bool(c.misalignment_states)
        # the instability's own states come last
        states_bi = c.gyro_bias_instability is not None and bool(c.gyro_bias_instability_states)
        self.i_instability = self.DIM if states_bi else -1
        self.DIM += 3 * states_bi
        states_at = c.accel_temp_coeff_sigma is not None
        self.i_accel_tc = self.DIM if states_at else -1
        self.DIM += 3 * states_at
        states_rc = c.gyro_rate_coeff_sigma is not None
        self.i_rate_coeff = self.DIM if states_rc else -1
        self.DIM += 3 * states_rc
        self.rotates = self.has_scale_factor or bool(c.misalignment_states)
        self.kf = ExtendedKalmanFilter(dim_x=self.DIM, dim_z=3)
        self.kf.x = np.zeros((self.DIM, 1))
        p0 = np.r_[np.full(3, c.pos_sigma_m), np.full(3, c.vel_sigma_mps), c.att_sigma_rad, c.gyro_bias_sigma,
                   c.accel_bias_sigma, np.full(3 if c.scale_factor_states else 0, c.gyro_sf_sigma),
                   np.full(6 if c.misalignment_states else 0, c.gyro_misalignment_sigma),
                   np.asarray(c.gyro_bias_instability, dtype=float) if states_bi else np.zeros(0),
                   np.asarray(c.accel_temp_coeff_sigma, dtype=float) if states_at else np.zeros(0),
                   np.asarray(c.gyro_rate_coeff_sigma, dtype=float) if states_rc else np.zeros(0)]
        self.kf.P = np.diag(p0**2)
        self.gyro_sf_ = np.zeros(3)
        self.gyro_misalignment_ = np.zeros(6)
        # the accumulated bias estimate: the first part, then (with instability states) the Gauss–Markov part
        self._gb = np.zeros(6 if states_bi else 3)
        # measurement matrices of the velocity (ZUPT, velocity fix) and position updates
        self._H_vel = np.zeros((3, self.DIM))
        self._H_vel[:, 3:6] = I3
        self._H_pos = np.zeros((3, self.DIM))
        self._H_pos[:, 0:3] = I3
        self._decay = (None, None)
        self.accel_bias_ = np.zeros(3)
        self.t_s = 0.0
        self.t_last_update_s = -math.inf
        self.n_skipped = 0
        tau = np.asarray(c.gyro_bias_tau_s, dtype=float)
        gm = np.isfinite(tau)
        self._tau = tau
        # −1/τ on the bias diagonal (0 for a random walk), and the continuous white-noise PSDs
        self._gm_rate = np.where(gm, -1.0 / np.where(gm, tau, 1.0), 0.0)
        sig_b = np.asarray(c.gyro_bias_sigma, dtype=float)
        qb = np.where(gm, 2 * sig_b**2 / np.where(gm, tau, 1.0), np.asarray(c.gyro_bias_rw, float))
        q_bi = np.zeros(0)
        if states_bi:
            tau_bi = np.asarray(c.gyro_bias_instability_tau_s, dtype=float)
            self._gm_rate = np.concatenate([self._gm_rate, -1.0 / tau_bi])
            q_bi = 2 * np.asarray(c.gyro_bias_instability, dtype=float) ** 2 / tau_bi
        # accelerometer bias: a random walk; by default a token one (0.1 % of σ an hour)
        qa = (np.full(3, (1e-3 * np.asarray(c.accel_bias_sigma, dtype=float)).max() ** 2 / 3600.0)
              if c.accel_bias_rw is None else np.asarray(c.accel_bias_rw, dtype=float))
        self.accel_bias_rw_psd = qa  # m²/s⁵, (3,)
        # the fast instability as attitude noise (isotropic: the largest axis, since ψ lives in n)
        self.bias_instability_var = np.zeros(3)
        q_att = c.gyro_arw**2
        if c.gyro_bias_instability is not None and not states_bi:
            s_bi = np.asarray(c.gyro_bias_instability, dtype=float)
            self.bias_instability_var = s_bi**2
            q_att += float(np.max(2 * s_bi**2 * np.asarray(c.gyro_bias_instability_tau_s, dtype=float)))
        self.bias_instability_cov = np.diag(self.bias_instability_var)  # (3, 3), what the reported bias adds
        self._qc = np.concatenate([np.zeros(3), np.full(3, c.accel_vrw**2), np.full(3, q_att), qb,
                                   qa, np.full(3 if c.scale_factor_states else 0,
                                                           (1e-3 * c.gyro_sf_sigma) ** 2 / 3600.0),
                                   np.full(6 if c.misalignment_states else 0,
                                           (1e-3 * c.gyro_misalignment_sigma) ** 2 / 3600.0), q_bi,
                                   np.zeros(3 if states_at else 0), np.zeros(3 if states_rc else 0)])
        self.gyro_rate_coeff_ = np.zeros(3)  # the accumulated rate coefficient, rad/s per °C/s (zeros without)
        self.accel_tc_ = np.zeros(3)  # the accumulated coefficient estimate, m/s²/°C (zeros without the states)

    @property
    def gyro_bias_(self):
        """The accumulated residual gyro bias estimate, rad/s (body), shape (3,): with instability states the sum
        of the constant and the Gauss–Markov part."""
        g = self._gb
        return g if g.shape[0] == 3 else g[:3] + g[3:]

    def _reported(self, temp_rate_cps, temp_offset_c):
        """The reported gyro and accelerometer bias estimates (3,) each, by the compiled loop's own formula."""
        gt, abe = np.empty(3), np.empty(3)
        _reported(self._gb, self.gyro_rate_coeff_, self.i_rate_coeff, float(temp_rate_cps), self.accel_bias_,
                  self.accel_tc_, self.i_accel_tc, float(temp_offset_c), gt, abe)
        return gt, abe

    def accel_bias_at(self, temp_offset_c):
        """The accelerometer bias estimate at a temperature offset ΔT (°C from the run's start): b̂_a + κ̂·ΔT, m/s²."""
        return self._reported(0.0, temp_offset_c)[1]

    def accel_bias_var(self, P, temp_offset_c):
        """Its variance per axis from P (n, n), shape (3,): with the coefficient states
        var b_a + ΔT²·var κ + 2ΔT·cov(b_a, κ)."""
        out = np.empty(3)
        _reported_accel_var(np.ascontiguousarray(P), self.i_accel_tc, float(temp_offset_c), out)
        return out

    def gyro_bias_at(self, temp_rate_cps):
        """The reported gyro bias estimate at a temperature rate (°C/s): b̂ (+ the instability's part) + κ̂_r·Ṫ, rad/s."""
        return self._reported(temp_rate_cps, 0.0)[0]

    def bias_cov(self, P, temp_rate_cps=0.0):
        """The covariance of the reported gyro bias from the filter's P (n, n): the bias block, plus the instability
        (its states' block and the cross terms, or its variance where it is not a state) and the rate coefficient's
        part at ``temp_rate_cps`` (°C/s), shape (3, 3)."""
        out = np.empty((3, 3))
        _reported_bias_cov(np.ascontiguousarray(P), self.bias_instability_cov, self.i_instability, self.i_rate_coeff,
                           float(temp_rate_cps), out)
        return out

    @property
    def P(self):
        return self.kf.P

    @property
    def sigma(self):
        """1σ of every error state, shape (n,)."""
        return np.sqrt(np.diag(self.kf.P))

    def propagate(self, dt, C_nb, f_n, lat, h, v_n, extra_gyro_bias_psd=None, omega_ib_b=None,
                  extra_accel_bias_psd=None, extra_attitude_psd=None, temp_offset_c=0.0, temp_rate_cps=0.0):
        """Predict over one aiding interval.

        Parameters
        ----------
        dt : float
            Interval, s (> 0).
        C_nb : ndarray, shape (3, 3) or (S, 3, 3)
            Mean attitude over the interval, or over each of S equal sub-intervals (the
            transition matrix is then accumulated over them).
        f_n : ndarray, shape (3,) or (S, 3)
            Mean specific force in n, m/s².
        lat, h : float
            Position (rad, m).
        v_n : ndarray, shape (3,)
            Velocity, m/s.
        extra_gyro_bias_psd : ndarray, shape (3,), optional
            Additional residual-bias PSD (rad²/s³), e.g. :func:`rbf_process_noise`.
        omega_ib_b : ndarray, shape (3,) or (S, 3), optional
            Mean body rate, rad/s (needed with scale-factor states).
        extra_accel_bias_psd : ndarray, shape (3,), optional
            Additional accelerometer-bias random-walk PSD (m²/s⁵), e.g. the thermal part.
        extra_attitude_psd : float, optional
            Additional attitude white-noise PSD (rad²/s), e.g. unmodelled scale factor and
            misalignment during rotations.
        temp_offset_c : float
            The interval's temperature less the run's start, °C (with accelerometer temperature-coefficient
            states: what they multiply).
        temp_rate_cps : float
            The interval's temperature rate, °C/s (with gyro rate-coefficient states: what they multiply).
        """
        if not (dt > 0 and math.isfinite(dt)):
            raise ValueError(f"`dt` must be positive, got {dt!r}")
        qc = self._qc
        if extra_gyro_bias_psd is not None or extra_accel_bias_psd is not None or extra_attitude_psd is not None:
            qc = qc.copy()
            if extra_attitude_psd is not None:
                qc[6:9] += float(extra_attitude_psd)
            if extra_gyro_bias_psd is not None:
                qc[9:12] += np.asarray(extra_gyro_bias_psd, dtype=float)
            if extra_accel_bias_psd is not None:
                qc[12:15] += np.asarray(extra_accel_bias_psd, dtype=float)
        if self.rotates and omega_ib_b is None:
            raise ValueError("`omega_ib_b` is required when the filter has scale-factor or misalignment states")
        C = np.ascontiguousarray(C_nb, dtype=float).reshape(-1, 3, 3)
        f = np.ascontiguousarray(f_n, dtype=float).reshape(-1, 3)
        w = np.zeros((C.shape[0], 3)) if omega_ib_b is None else np.ascontiguousarray(omega_ib_b,
                                                                                        dtype=float).reshape(-1, 3)
        if f.shape[0] != C.shape[0] or w.shape[0] != C.shape[0]:
            raise ValueError(f"`C_nb`, `f_n` and `omega_ib_b` must describe the same number of sub-intervals, got "
                             f"{C.shape[0]}, {f.shape[0]} and {w.shape[0]}")
        Phi, Qd = _phi_qd(C, f, float(lat), float(h), np.ascontiguousarray(v_n, dtype=float), self._gm_rate, w, qc,
                          float(dt), self.has_scale_factor, self.i_misalignment, self.i_accel_tc, float(temp_offset_c),
                          self.i_instability, self.i_rate_coeff, float(temp_rate_cps))
        self.kf.F = Phi
        self.kf.Q = Qd
        if self.engine == "compiled":
            x, self.kf.P = _kf_predict(Phi, self.kf.P, Qd, self.kf.x[:, 0])
            self.kf.x = x.reshape(-1, 1)
        else:
            self.kf.predict()
            P = self.kf.P
            self.kf.P = 0.5 * (P + P.T)
        # the mean of the accumulated bias estimate follows the Gauss–Markov decay
        if self._decay[0] != dt:
            self._decay = (dt, np.exp(self._gm_rate * dt))
        self._gb = self._gb * self._decay[1]
        self.t_s += dt

    def _check_time(self, t_s, name):
        # a measurement must belong to the filter's current epoch: propagate to it first
        if t_s is None:
            return
        if not math.isfinite(t_s):
            raise ValueError(f"{name}: `t_s` must be finite, got {t_s!r}")
        if t_s < self.t_last_update_s - 1e-9:
            raise ValueError(f"{name}: measurement at t = {t_s:.3f} s is older than the last update "
                             f"({self.t_last_update_s:.3f} s); updates must come in time order")
        if abs(t_s - self.t_s) > 1e-6 * max(1.0, abs(self.t_s)):
            raise ValueError(f"{name}: measurement at t = {t_s:.3f} s but the filter is at {self.t_s:.3f} s; "
                             "propagate to the measurement time first")
        self.t_last_update_s = t_s

    def update(self, z, H, R, name="measurement", t_s=None):
        """A measurement update with the innovation ``z`` (m,), its Jacobian ``H`` (m, DIM) against the error state
        and its noise ``R`` (m, m) — what an aiding source's :meth:`~insthermal.aiding.Measurement.measurement`
        builds. A non-finite ``z`` is skipped (counted, warned). Returns :class:`UpdateResult`."""
        self._check_time(t_s, name)
        H = np.asarray(H, dtype=float)
        R = np.asarray(R, dtype=float)
        if H.ndim != 2 or H.shape[1] != self.DIM or R.shape != (H.shape[0], H.shape[0]):
            raise ValueError(f"{name}: H must be (m, {self.DIM}) and R (m, m), got {H.shape} and {R.shape}")
        return self._update(z, H, R, name)

    def _update(self, z, H, R, name):
        z = np.asarray(z, dtype=float).reshape(-1)
        m = z.size
        if H.shape[0] != m:
            raise ValueError(f"{name}: measurement has {m} components, expected {H.shape[0]}")
        if not np.all(np.isfinite(z)):
            self.n_skipped += 1
            warnings.warn(f"{name}: non-finite measurement at t = {self.t_s:.3f} s skipped "
                          f"({self.n_skipped} so far)", MeasurementWarning, stacklevel=3)
            return UpdateResult(np.full(m, np.nan), np.full((m, m), np.nan), float("nan"), skipped=True)
        if self.engine == "compiled":
            x, self.kf.P, y, S, nis = _kf_update(self.kf.x[:, 0], self.kf.P, z, np.ascontiguousarray(H, dtype=float),
                                                 np.ascontiguousarray(R, dtype=float))
            self.kf.x = x.reshape(-1, 1)
            return UpdateResult(y, S, float(nis))
        self.kf.dim_z = m
        self.kf.update(z.reshape(m, 1), HJacobian=lambda x: H, Hx=lambda x: H @ x, R=R)
        P = self.kf.P
        self.kf.P = 0.5 * (P + P.T)
        y = self.kf.y.reshape(-1).copy()
        S = np.array(self.kf.S, dtype=float)
        return UpdateResult(y, S, float(y @ (self.kf.SI @ y)))

    @staticmethod
    def _sigma3(sigma, name):
        if isinstance(sigma, float | int):
            if not (sigma > 0 and math.isfinite(sigma)):
                raise ValueError(f"`{name}` must be positive and finite, got {sigma!r}")
            return float(sigma) ** 2 * I3
        s = np.broadcast_to(np.asarray(sigma, dtype=float), (3,))
        if np.any(~(s > 0)) or not np.all(np.isfinite(s)):
            raise ValueError(f"`{name}` must be positive and finite, got {sigma!r}")
        return np.diag(s**2)

    def update_zupt(self, v_n_est, sigma_mps=0.01, t_s=None):
        """Zero-velocity update: z = v_est − 0 (m/s). Returns :class:`UpdateResult`.

        ``t_s`` (optional) is the measurement time; it must be the filter's time and not older
        than the previous update (the same holds for every update).
        """
        self._check_time(t_s, "ZUPT")
        R = self._sigma3(sigma_mps, "sigma_mps")
        return self._update(np.asarray(v_n_est, float), self._H_vel, R, "ZUPT")

    def update_velocity(self, v_n_est, v_n_meas, sigma_mps, t_s=None):
        """Velocity fix: z = v_est − v_meas (m/s)."""
        self._check_time(t_s, "velocity fix")
        R = self._sigma3(sigma_mps, "sigma_mps")
        return self._update(np.asarray(v_n_est, float) - np.asarray(v_n_meas, float), self._H_vel, R, "velocity fix")

    def update_body_velocity(self, v_n_est, C_nb_est, v_b_meas, sigma_mps, t_s=None):
        """Body-frame velocity: non-holonomic constraints (lateral, vertical ≈ 0) and an odometer (forward).

        z = Ĉ_bn v̂_n − v_b,meas over the components of ``v_b_meas`` that are finite. With
        Ĉ_nb = (I + [ψ×]) C_nb: δv_b = C_bn δv_n + C_bn [v_n×] ψ (Groves §16.4.3).

        Parameters
        ----------
        v_n_est : array_like (3,)
            INS velocity, NED, m/s.
        C_nb_est : array_like (3, 3)
            INS attitude.
        v_b_meas : array_like (3,)
            Measured body velocity (forward, right, down), m/s; NaN where nothing is measured.
        sigma_mps : array_like (3,)
        """
        from insthermal.aiding import body_velocity_rows

        self._check_time(t_s, "body velocity")
        vb = np.asarray(v_b_meas, dtype=float).reshape(3)
        if not np.isfinite(vb).any():
            raise ValueError("body velocity: no component measured")
        v = np.asarray(v_n_est, dtype=float).reshape(3)
        C_bn = np.asarray(C_nb_est, dtype=float).reshape(3, 3).T
        z, H, use = body_velocity_rows(v, C_bn, vb, self.DIM)
        sig = np.broadcast_to(np.asarray(sigma_mps, dtype=float), (3,))
        if np.any(~(sig[use] > 0)) or not np.all(np.isfinite(sig[use])):
            raise ValueError(f"`sigma_mps` must be positive and finite, got {sigma_mps!r}")
        return self._update(z, H, np.diag(sig[use] ** 2), "body velocity")

    def update_position(self, llh_est, llh_meas, sigma_m, t_s=None):
        """Position fix (as from GNSS): z = r_est − r_meas in NED metres.

        Parameters
        ----------
        llh_est, llh_meas : array_like (3,)
            Latitude, longitude (rad), height (m).
        sigma_m : float or array_like (3,)
        t_s : float, optional
            Measurement time (checked against the filter time).
        """
        self._check_time(t_s, "position fix")
        R = self._sigma3(sigma_m, "sigma_m")
        a, b = np.asarray(llh_est, float), np.asarray(llh_meas, float)
        if a.shape != (3,) or b.shape != (3,):
            raise ValueError("position fix: `llh_est` and `llh_meas` must have shape (3,)")
        from insthermal.aiding import ned_position_error

        return self._update(ned_position_error(a, b), self._H_pos, R, "position fix")

    def compensate_increments(self, d):
        """Remove the estimated scale factor and misalignment from gyro increments ``d`` (R, 3), first order:
        d − ŝ∘d − M̂·d."""
        if self.has_scale_factor:
            d = d - self.gyro_sf_ * d
        if self.i_misalignment >= 0:
            m = self.gyro_misalignment_
            d = d - np.column_stack([m[0] * d[:, 1] + m[1] * d[:, 2], m[2] * d[:, 0] + m[3] * d[:, 2],
                                     m[4] * d[:, 0] + m[5] * d[:, 1]])
        return d

    def correct(self, state):
        """Apply the error estimate to a strapdown state (flat (16,) array, modified in place) and reset.

        The state layout is ``[lat, lon, h, v_N, v_E, v_D, q0..q3, ...]`` (sim.strapdown).
        """
        x = self.kf.x.reshape(-1)
        if state.dtype != np.float64 or state.ndim != 1 or state.size < 10:
            raise ValueError(f"`state` must be a float array of at least 10 elements, got {state.shape}")
        _correct_nav(state, x)
        i = self.i_instability
        self._gb = self._gb + (x[9:12] if i < 0 else np.concatenate([x[9:12], x[i:i + 3]]))
        if self.i_accel_tc >= 0:
            self.accel_tc_ = self.accel_tc_ + x[self.i_accel_tc:self.i_accel_tc + 3]
        if self.i_rate_coeff >= 0:
            self.gyro_rate_coeff_ = self.gyro_rate_coeff_ + x[self.i_rate_coeff:self.i_rate_coeff + 3]
        self.accel_bias_ = self.accel_bias_ + x[12:15]
        if self.has_scale_factor:
            self.gyro_sf_ = self.gyro_sf_ + x[15:18]
        if self.i_misalignment >= 0:
            self.gyro_misalignment_ = self.gyro_misalignment_ + x[self.i_misalignment:self.i_misalignment + 6]
        self.kf.x = np.zeros((self.DIM, 1))
        return state
