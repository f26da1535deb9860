"""The error-state filter's configuration: its noises, priors and optional state blocks (SI), validated.

:class:`EKFConfig` is what :class:`insthermal.ekf.ResidualBiasEKF` is built from; ``navigate`` fills it from the
IMU specification and the model file (:mod:`insthermal.tuning`) or from its options.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["EKFConfig"]


COVERING_TOPS = {"gyro_bias_temp_coeff": (0.1, "rad/s per °C"),
                 "gyro_bias_temp_coeff_extrapolated": (0.1, "rad/s per °C"),
                 "accel_bias_temp_coeff": (1.0, "m/s² per °C"),
                 "gyro_bias_rate_coeff": (100.0, "rad/s per °C/s")}
"""The covering coefficients' largest magnitude, SI, and its unit: far past any unit (a consumer MEMS drifts 1e-3 rad/s
per °C); beyond, their noise overflows the covariance, and the number is a unit mistake."""

MIN_CORRELATION_S = 1e-3
"""The shortest correlation time of a bias state, s: below it the Gauss–Markov noise 2σ²/τ overflows the covariance,
and no bias decorrelates that fast (it is white noise at any IMU rate)."""

GYRO_BIAS_TOP_RPS = 10.0
"""The largest gyro bias σ or instability any unit has (a consumer MEMS: 0.2 rad/s), rad/s; above it the number is
a unit mistake."""


@dataclass(frozen=True)
class EKFConfig:
    """Noise and initial uncertainty (SI).

    Attributes
    ----------
    gyro_arw : float
        Angle random walk, rad/√s.
    accel_vrw : float
        Velocity random walk, m/s/√s.
    gyro_bias_sigma : array_like (3,)
        Steady-state σ of the residual gyro bias, rad/s (also its initial σ).
    gyro_bias_tau_s : array_like (3,)
        Gauss–Markov correlation time per axis, s; ``inf`` = random walk with PSD
        ``gyro_bias_rw`` instead.
    gyro_bias_rw : array_like (3,)
        Random-walk PSD of the residual bias, rad²/s³ (used where τ is inf).
    accel_bias_sigma : array_like (3,)
        Initial σ of the accelerometer bias, m/s² (random constant + tiny walk).
    pos_sigma_m, vel_sigma_mps : float
        Initial σ.
    att_sigma_rad : array_like (3,)
        Initial σ of ψ (roll/pitch tilt, heading).
    scale_factor_states : bool
        Add three gyro scale-factor error states (18 states): δω = s∘ω + b. Observable only
        about axes that rotate (a land vehicle's z in turns).
    gyro_sf_sigma : float
        Initial σ of the scale-factor errors (random constants), dimensionless.
    accel_bias_rw : array_like (3,), optional
        Random-walk PSD of the accelerometer bias, m²/s⁵ (default: a token 0.1 % of σ per hour).
        Use it to cover bias instability (2σ²/τ) and thermal drift (:func:`accel_process_noise`).
    gyro_bias_instability : array_like (3,), optional
        1σ of a fast Gauss–Markov part of the gyro bias that is *not* a state (rad/s; a datasheet's
        bias instability), with correlation time ``gyro_bias_instability_tau_s``. Its integral is an
        attitude random walk: var ∫₀ᵗ b = 2σ²τ[t − τ(1 − e^(−t/τ))] ≤ 2σ²τ·t for every t, so an attitude
        PSD of 2σ²τ bounds it, and the bias states carry the slow part alone (a random constant
        then stays one: the heading of a static unit cannot walk away on a Gauss–Markov state that
        forgets its turn-on bias). The reported bias covariance adds σ² (the error of the
        instantaneous bias): :attr:`ResidualBiasEKF.bias_instability_var`.
    gyro_bias_instability_tau_s : array_like (3,)
        Its correlation time, s.
    gyro_bias_instability_states : bool
        Carry the instability as three Gauss–Markov states of its own (the last three, σ and τ as above) instead
        of attitude noise: the gyro bias is then the random constant plus the Gauss–Markov part, which is what a
        datasheet's turn-on bias and in-run instability describe. The attitude-noise bound over-covers the
        integral at short lags and cannot say that the instantaneous bias is correlated with what the filter has
        seen; the states carry both, and the reported bias (its estimate and covariance) is the sum.
    gyro_rate_coeff_sigma : array_like (3,), optional
        Carry the gyro bias coefficients on the temperature rate κ_r (the Shupe-like term a temperature-only model
        leaves) as three states after all others, random constants with this prior σ (rad/s per °C/s): the gyro bias
        is then b + κ_r·Ṫ (:meth:`ResidualBiasEKF.propagate`'s ``temp_rate_cps``). A walk driven by abs(T̈) covers
        each reversal of the ramp anew; the coefficient is learnt at the first and predicts the next.
    accel_temp_coeff_sigma : array_like (3,), optional
        Carry the accelerometer bias temperature coefficients κ as three states (random constants with this prior
        σ, m/s²/°C; a datasheet's bias temperature sensitivity) after all others: the accelerometer bias is
        b_a + κ·ΔT with ΔT the temperature less the run's start (:meth:`ResidualBiasEKF.propagate`'s
        ``temp_offset_c``). A random walk covering the same drift lets a static filter explain a drift that follows
        the temperature as tilt; the coefficient is what the datasheet describes and is separable from the tilt
        wherever the temperature moves.
    misalignment_states : bool
        Add six gyro misalignment / non-orthogonality states (the off-diagonal of M in δω = M·ω, random
        constants, rad): what turns a vehicle's tilt in its turns. Observable only while the body rotates.
    gyro_misalignment_sigma : float
        Their initial σ, rad.
    """

    gyro_arw: float = 5.8e-7
    accel_vrw: float = 4.2e-7
    gyro_bias_sigma: tuple = (2.4e-8, 2.4e-8, 2.4e-8)
    gyro_bias_tau_s: tuple = (3600.0, 3600.0, 3600.0)
    gyro_bias_rw: tuple = (0.0, 0.0, 0.0)
    accel_bias_sigma: tuple = (2.5e-4, 2.5e-4, 2.5e-4)
    pos_sigma_m: float = 1.0
    vel_sigma_mps: float = 0.01
    att_sigma_rad: tuple = (1e-4, 1e-4, 1e-3)
    scale_factor_states: bool = False
    gyro_sf_sigma: float = 1e-3
    accel_bias_rw: tuple | None = None
    gyro_bias_instability: tuple | None = None
    gyro_bias_instability_tau_s: tuple = (300.0, 300.0, 300.0)
    misalignment_states: bool = False
    gyro_misalignment_sigma: float = 1e-4
    gyro_bias_instability_states: bool = False
    accel_temp_coeff_sigma: tuple | None = None
    gyro_rate_coeff_sigma: tuple | None = None

    def __post_init__(self):
        # upper bounds far beyond any unit (a consumer MEMS: ARW 9e-5 rad/√s, bias 0.2 rad/s): above them the
        # covariance overflows, and the number is a unit mistake
        tops = {"gyro_arw": 0.1, "accel_vrw": 10.0, "pos_sigma_m": 1e7, "vel_sigma_mps": 1e4, "gyro_sf_sigma": 1.0,
                "gyro_misalignment_sigma": 1.0}
        from insthermal.screening import bound_text, is_positive_number

        for k, top in tops.items():
            v = getattr(self, k)
            if not is_positive_number(v):  # (True is not a σ of 1)
                raise ValueError(f"`{k}` must be a positive number, got {v!r}")
            if v > top:
                raise ValueError(f"`{k}` = {v!r} is beyond any unit (at most {top:g} in SI); check its unit")
        for k, top in (("gyro_bias_sigma", GYRO_BIAS_TOP_RPS), ("accel_bias_sigma", 1e3),
                       ("att_sigma_rad", 2 * math.pi), ("gyro_bias_tau_s", math.inf)):
            v = np.asarray(getattr(self, k), dtype=float)
            if v.shape != (3,) or np.any(~(v > 0)):
                raise ValueError(f"`{k}` must be 3 positive numbers, got {getattr(self, k)!r}")
            if np.any(v > top):
                raise ValueError(f"`{k}` = {getattr(self, k)!r} is beyond any unit (at most {top:g} in SI); check "
                                 "its unit")
        # the coefficient states' prior σ: a zero would make the covariance singular; their bound is the covering
        # coefficients' (a unit mistake beyond it)
        for k, cover in (("gyro_rate_coeff_sigma", "gyro_bias_rate_coeff"),
                         ("accel_temp_coeff_sigma", "accel_bias_temp_coeff")):
            if getattr(self, k) is not None:
                v, (top, unit) = np.asarray(getattr(self, k), dtype=float), COVERING_TOPS[cover]
                if v.shape != (3,) or np.any(~(v > 0)) or np.any(v > top):
                    raise ValueError(f"`{k}` must be 3 positive numbers ≤ {top:g} {unit}, got {getattr(self, k)!r}")
        if self.gyro_bias_instability is not None and np.any(np.asarray(self.gyro_bias_instability, float)
                                                             > GYRO_BIAS_TOP_RPS):
            raise ValueError(f"`gyro_bias_instability` = {self.gyro_bias_instability!r} is beyond any unit (at most "
                             f"{GYRO_BIAS_TOP_RPS:g} rad/s); check its unit")
        for k in ("scale_factor_states", "misalignment_states", "gyro_bias_instability_states"):
            if not isinstance(getattr(self, k), bool | np.bool_):
                raise TypeError(f"`{k}` must be True or False, got {getattr(self, k)!r}")
        tau_bi = np.asarray(self.gyro_bias_instability_tau_s, dtype=float)
        if tau_bi.shape != (3,) or np.any(~(tau_bi >= MIN_CORRELATION_S)) or not np.all(np.isfinite(tau_bi)):
            raise ValueError(f"`gyro_bias_instability_tau_s` must be 3 finite numbers ≥ "
                             f"{bound_text(MIN_CORRELATION_S)} s, got {self.gyro_bias_instability_tau_s!r}")
        for k in ("gyro_bias_rw",) + (("accel_bias_rw",) if self.accel_bias_rw is not None else ()) + (
                ("gyro_bias_instability",) if self.gyro_bias_instability is not None else ()):
            rw = np.asarray(getattr(self, k), dtype=float)
            if rw.shape != (3,) or np.any(rw < 0) or not np.all(np.isfinite(rw)):
                raise ValueError(f"`{k}` must be 3 non-negative numbers, got {getattr(self, k)!r}")
