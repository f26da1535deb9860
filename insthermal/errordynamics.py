"""The INS error-state dynamics and their discrete transition over an epoch: F, Φ and Q_d of the filter's states.

The continuous error-state matrix F (:func:`error_dynamics`; Groves eq. 14.63–14.71 in the local navigation frame,
15–24 states: see :mod:`insthermal.ekf` for the state vector) and, over an epoch, Φ = I + FΔt + (FΔt)²/2 and the
trapezoidal Q_d (:func:`_phi_qd`), which :class:`insthermal.ekf.ResidualBiasEKF` and the compiled epoch loop
(:mod:`insthermal.fastloop`) both propagate with. Compiled (numba); the ``_into`` forms write into arrays their
caller allocated once.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from insthermal import earth
from insthermal.diagnostics import SMALL_ANGLE_SIGMA
from insthermal.rotation import quat_to_dcm_s, rotvec_to_quat_s

__all__ = ["error_dynamics", "at_rest", "rest_corrected"]

_REST_TILT_VAR = SMALL_ANGLE_SIGMA**2  # at_rest: the tilt variance under which a still epoch is linearised at rest


# the off-diagonal gyro misalignment states, in order: (row, column) of M in δω = M·ω
_MA_ROW = np.array([0, 0, 1, 1, 2, 2])
_MA_COL = np.array([1, 2, 0, 2, 0, 1])


@njit(cache=True)
def error_dynamics(C_nb, f_n, lat, h, v_n, gm_rate, omega_b, n):
    """Continuous error-state matrix F (n×n, n = 15 or 18: with the gyro scale-factor states).

    See :func:`_dynamics` for the terms; this is its public form without misalignment states.
    """
    return _dynamics(C_nb, f_n, lat, h, v_n, gm_rate, omega_b, n, n == 18, -1)


@njit(cache=True)
def _dynamics(C_nb, f_n, lat, h, v_n, gm_rate, omega_b, n, sf, ima, iat=-1, dT=0.0, ib=-1, irc=-1, rate=0.0):
    """Continuous error-state matrix F (n×n, 15–24 states) of the local-navigation-frame INS error equations.

    Groves eq. 14.63–14.71 with the terms that matter for a land or marine INS: attitude
    error driven by the earth/transport rate, by the velocity and latitude errors (the
    Schuler loop) and by the residual gyro bias; velocity error by the tilt through the
    specific force, Coriolis, the accelerometer bias and the vertical gravity gradient.
    With ``sf`` the gyro scale-factor errors (states 15–17) drive the attitude error through C_nb·diag(ω_ib_b);
    with ``ima`` ≥ 0 the six off-diagonal misalignments m (states ima…ima+5; δω_r = m_rc·ω_c) through
    C_nb[:, r]·ω_c. With ``ib`` ≥ 0 a second gyro-bias part (the Gauss–Markov instability, states ib…ib+2, −1/τ on
    their diagonal from ``gm_rate[3:]``) drives the attitude like the first.
    With ``iat`` ≥ 0 the accelerometer bias temperature coefficients κ (states iat…iat+2, random constants) drive the
    velocity error through C_nb·κ·ΔT, ΔT = ``dT`` the epoch's temperature less the run's start, °C. With ``irc`` ≥ 0
    the gyro bias rate coefficients κ_r (states irc…irc+2) drive the attitude through C_nb·κ_r·Ṫ, Ṫ = ``rate``
    (°C/s).
    """
    return _dynamics_into(np.empty((n, n)), C_nb, f_n, lat, h, v_n, gm_rate, omega_b, n, sf, ima, iat, dT, ib, irc,
                          rate)


@njit(cache=True)
def _dynamics_into(F, C_nb, f_n, lat, h, v_n, gm_rate, omega_b, n, sf, ima, iat, dT, ib, irc, rate):
    """:func:`_dynamics` written into F (n × n), returned."""
    rn, re = earth.radii(lat)
    sl, cl = math.sin(lat), math.cos(lat)
    om = earth.OMEGA_IE
    # written entry by entry: this runs at every epoch, and each small temporary array costs more than its arithmetic
    w0, w1, w2 = om * cl + v_n[1] / (re + h), -v_n[0] / (rn + h), -om * sl - v_n[1] * sl / cl / (re + h)  # ω_in
    F[:, :] = 0.0
    F[0, 3] = F[1, 4] = F[2, 5] = 1.0
    _neg_skew(F, 3, 3, w0 + om * cl, w1, w2 - om * sl)  # 2ω_ie + ω_en: Coriolis
    _neg_skew(F, 3, 6, f_n[0], f_n[1], f_n[2])
    for i in range(3):
        for j in range(3):
            F[3 + i, 12 + j] = C_nb[i, j]
            F[6 + i, 9 + j] = C_nb[i, j]
            if iat >= 0:
                F[3 + i, iat + j] = C_nb[i, j] * dT
            if irc >= 0:
                F[6 + i, irc + j] = C_nb[i, j] * rate
            if ib >= 0:
                F[6 + i, ib + j] = C_nb[i, j]
    F[5, 2] = 2.0 * earth.gravity(lat, h) / math.sqrt(rn * re)  # vertical channel: g grows going down
    _neg_skew(F, 6, 6, w0, w1, w2)
    # −δω_en from the velocity error, −δω_ie from the latitude error
    F[6, 4] = -1.0 / (re + h)
    F[7, 3] = 1.0 / (rn + h)
    F[8, 4] = sl / cl / (re + h)
    F[6, 0] = om * sl / (rn + h)
    F[8, 0] = om * cl / (rn + h)
    for i in range(3):
        F[9 + i, 9 + i] = gm_rate[i]
    if ib >= 0:
        for i in range(3):
            F[ib + i, ib + i] = gm_rate[3 + i]
    if sf:
        for j in range(3):
            for i in range(3):
                F[6 + i, 15 + j] = C_nb[i, j] * omega_b[j]
    if ima >= 0:
        for k in range(6):
            r, c = _MA_ROW[k], _MA_COL[k]
            for i in range(3):
                F[6 + i, ima + k] = C_nb[i, r] * omega_b[c]
    return F


@njit(cache=True)
def at_rest(still, first, P, C_nb, f_n, lat, h, R, rest, out, turn_rad=0.0, turn_max_rad=-1.0):
    """The specific force and attitude the error dynamics take over an epoch the aiding may say is still.

    Parameters
    ----------
    still : bool
        The aiding says the unit is still over the epoch (a ZUPT at it).
    first : bool
        The unit finds north by gyrocompassing: take the still span's first attitude
        (``NavConfig.rest_first_estimate``).
    P : ndarray, shape (n, n)
        The covariance before the epoch (its tilt states 6–7 decide whether the tilt is small).
    C_nb : ndarray, shape (3, 3)
        The epoch's mean estimated attitude.
    f_n : ndarray, shape (3,)
        The epoch's mean specific force, NED, m/s²; replaced in place by the gravity reaction (0, 0, −g) at a
        still epoch whose tilt σ is under the small-angle limit (3°).
    lat, h : float
        Position, rad and m (for g).
    R, rest : ndarray, shape (3, 3) and (1,) integer
        The still span's corrections so far (:func:`rest_corrected`), or for a unit that cannot gyrocompass its
        first attitude, and whether a span is open (0; 1 correcting, 2 holding): the run's state, carried from
        epoch to epoch.
    out : ndarray, shape (3, 3)
        Written with Rᵀ·C_nb where that is the attitude taken.
    turn_rad, turn_max_rad : float
        For a unit that cannot gyrocompass (not ``first``): the epoch's compensated rotation ‖Σ Δθ‖, rad, and the
        most a still unit turns in it (the static test's rate limit times the epoch). While it turns less, F
        holds the span's first attitude; ``turn_max_rad`` < 0 never holds.

    Returns
    -------
    ndarray, shape (3, 3)
        The attitude F takes: ``out``, ``R`` (held), or ``C_nb`` itself.

    Notes
    -----
    Still, the true specific force is the gravity reaction, and the attitude changes only as the gyros say. The
    epoch's mean specific force differs from it by the accelerometers' noise and the tilt error, and the estimated
    attitude from the still span's first by the filter's own corrections. Taken as they are, both give the filter
    heading information a still unit does not have: the noise couples the heading into the velocity error
    (−[f×]ψ) as a manoeuvre would, and each heading correction turns the mapping of the body-frame biases (C_nb) as
    if the body had turned. A still tactical unit told its heading to 5° was told it to 2.3° after an hour, where
    its gyrocompass allows 3.5°; self-aligned through the chamber cycle (heading σ 8.5°) its attitude ANEES
    averaged 14.6 where 3 is expected.

    So F takes the gravity reaction and, with ``first``, the attitude without the span's corrections, Rᵀ·C_nb (a
    first-estimate Jacobian, Huang, Mourikis & Roumeliotis 2010: the still unit's unobservable heading–east-bias
    direction stays unobservable). Both differ from the epoch's values by second-order terms while the errors are
    small. A unit levelled anew after a fast motion, its tilt tens of degrees uncertain, keeps the Jacobian at its
    estimate until its tilt is small. The corrected first attitude is for a unit that gyrocompasses; one that
    cannot holds the span's first attitude instead (below).

    Such a unit's tilt is the one the still span cannot tell from the accelerometer bias (ψ = b/g, 2.3° for a 40 mg
    bias), and each tilt correction the ZUPTs make turns the bias mapping as the heading corrections did: parked,
    its tilt σ fell to a third of b/g in a minute while the error stayed (12 seeds of a consumer unit: tilt
    (e/σ)² 5.1 / 4.1). So while it does not turn (``turn_rad`` ≤ ``turn_max_rad``), F holds the span's first
    attitude (0.87 / 0.60, tilt σ kept). The corrected form above ran away on this unit (its estimate left by
    degrees a second after 30 s), and a unit that turns while still (a turntable, a foot in its stance) keeps the
    Jacobian at its estimate.
    """
    if not still or max(P[6, 6], P[7, 7]) > _REST_TILT_VAR:
        rest[0] = 0
        return C_nb
    f_n[0] = 0.0
    f_n[1] = 0.0
    f_n[2] = -earth.gravity(lat, h)
    if not first:
        if turn_max_rad < 0.0 or turn_rad > turn_max_rad:
            rest[0] = 0
            return C_nb
        if rest[0] != 2:
            for i in range(3):
                for j in range(3):
                    R[i, j] = C_nb[i, j]
            rest[0] = 2
        return R
    if rest[0] != 1:
        for i in range(3):
            for j in range(3):
                R[i, j] = 1.0 if i == j else 0.0
        rest[0] = 1
    for i in range(3):
        for j in range(3):
            out[i, j] = R[0, i] * C_nb[0, j] + R[1, i] * C_nb[1, j] + R[2, i] * C_nb[2, j]
    return out


@njit(cache=True)
def rest_corrected(R, rest, psi0, psi1, psi2):
    """After a closed-loop correction C ← exp(−[ψ×])·C at a still epoch: R ← exp(−[ψ×])·R (see :func:`at_rest`).

    Parameters
    ----------
    R, rest : ndarray, shape (3, 3) and (1,) integer
        The still span's corrections and whether a span is open; R is updated in place inside a span only.
    psi0, psi1, psi2 : float
        The correction's attitude error ψ (N, E, D), rad.
    """
    if rest[0] != 1:  # no span open, or a held attitude (at_rest)
        return
    # in scalars, column by column: this runs at every still update, where three small arrays cost more than the
    # product
    d00, d01, d02, d10, d11, d12, d20, d21, d22 = quat_to_dcm_s(*rotvec_to_quat_s(-psi0, -psi1, -psi2))
    for j in range(3):
        r0, r1, r2 = R[0, j], R[1, j], R[2, j]
        R[0, j] = d00 * r0 + d01 * r1 + d02 * r2
        R[1, j] = d10 * r0 + d11 * r1 + d12 * r2
        R[2, j] = d20 * r0 + d21 * r1 + d22 * r2


@njit(cache=True)
def _neg_skew(F, r, c, a, b, d):
    """F[r:r+3, c:c+3] = −[v×] for v = (a, b, d), in place."""
    F[r, c + 1] = d
    F[r, c + 2] = -b
    F[r + 1, c] = -d
    F[r + 1, c + 2] = a
    F[r + 2, c] = b
    F[r + 2, c + 1] = -a


@njit(cache=True)
def _transition(C_nb, f_n, lat, h, v_n, gm_rate, omega_b, n, ds, sf, ima, iat, dT, ib, irc, rate):
    """Φ = I + FΔt + (FΔt)²/2 over one interval Δt = ``ds`` (:func:`_dynamics` at its means), and Φᵀ (both n × n,
    contiguous: the products with Φᵀ then need no transposed copy)."""
    Pi, PiT = np.empty((n, n)), np.empty((n, n))
    _transition_into(Pi, PiT, np.empty((n, n)), np.empty((n, n)), C_nb, f_n, lat, h, v_n, gm_rate, omega_b, n, ds, sf,
                     ima, iat, dT, ib, irc, rate)
    return Pi, PiT


@njit(cache=True)
def _transition_into(Pi, PiT, Fd, F2, C_nb, f_n, lat, h, v_n, gm_rate, omega_b, n, ds, sf, ima, iat, dT, ib, irc,
                     rate):
    """:func:`_transition` written into Pi and PiT (n × n); Fd and F2 (n × n) are scratch."""
    _dynamics_into(Fd, C_nb, f_n, lat, h, v_n, gm_rate, omega_b, n, sf, ima, iat, dT, ib, irc, rate)
    for i in range(n):
        for j in range(n):
            Fd[i, j] *= ds
    np.dot(Fd, Fd, F2)
    for i in range(n):
        for j in range(n):
            v = (Fd[i, j] + 1.0 if i == j else Fd[i, j]) + 0.5 * F2[i, j]
            Pi[i, j] = v
            PiT[j, i] = v


@njit(cache=True)
def _phi_qd(C_nb, f_n, lat, h, v_n, gm_rate, omega_b, qc, dt, sf, ima, iat=-1, dT=0.0, ib=-1, irc=-1, rate=0.0):
    """Φ and Q_d over an interval, accumulated over S sub-intervals.

    C_nb (S, 3, 3), f_n (S, 3) and omega_b (S, 3) are the means over each sub-interval of
    length dt/S. Per sub-interval Φ_i = I + FΔt + (FΔt)²/2 and the trapezoidal
    Q_i = ½(Φ_i Q_c Φ_iᵀ + Q_c)·Δt; then Φ = Φ_S ⋯ Φ_1 and Q_d = Φ_i Q_d Φ_iᵀ + Q_i in turn.
    The biases live in the body frame and the white noises are isotropic, so the noise input
    matrix drops out of Q_c.
    """
    n = qc.shape[0]
    S = C_nb.shape[0]
    ds = dt / S
    Phi = np.eye(n)
    Qd = np.zeros((n, n))
    for s in range(S):
        Pi, PiT = _transition(C_nb[s], f_n[s], lat, h, v_n, gm_rate, omega_b[s], n, ds, sf, ima, iat, dT, ib, irc, rate)
        Qi = (Pi * qc) @ PiT
        for i in range(n):
            Qi[i, i] += qc[i]
        if s == 0:
            # Φ = I, Q_d = 0 so far: Φ_1 and Q_1 themselves (the products with I and 0 are exact, and cost n³)
            Qd = Qi * (0.5 * ds)
            Phi = Pi
        else:
            Qd = (Pi @ Qd) @ PiT + Qi * (0.5 * ds)
            Phi = Pi @ Phi
    return Phi, Qd
