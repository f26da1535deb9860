"""NED strapdown mechanization on WGS84 (numba), run in chunks.

Per IMU interval k with angle and velocity increments Δθ_k, Δv_k (Groves 2nd ed.
§5.4–5.5; Savage, *Strapdown Analytics*, ch. 7–8 for the two-sample corrections):

- coning:   φ = Δθ_k + (Δθ_{k−1} × Δθ_k)/12
- sculling: Δv_sf = Δv_k + ½ Δθ_k × Δv_k + (Δθ_{k−1} × Δv_k + Δv_{k−1} × Δθ_k)/12
- n-frame rotation over the interval: ζ = (ω_ie + ω_en)·Δt at the start of the interval
- velocity: v_k = v_{k−1} + (I − ½[ζ×]) C_nb Δv_sf + (g − (2ω_ie + ω_en) × v_{k−1})·Δt
- attitude: q_nb,k = q(−ζ) ⊗ q_nb,k−1 ⊗ q(φ)
- position: trapezoidal in height, latitude and longitude.

``vertical='hold'`` clamps the vertical channel (v_D = 0, h constant) — the usual
land-navigation choice for free-inertial runs, since the free vertical channel
diverges with a ~9.5 min time constant.

The state is a flat (16,) array ``[lat, lon, h, v_N, v_E, v_D, q0..q3, Δθ_prev(3), Δv_prev(3)]``
so that a filter can correct it between aiding epochs and continue.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from insthermal.earth import OMEGA_IE
from insthermal.earth import earth_terms as _earth_terms
from insthermal.earth import earth_terms_sc as _earth_terms_sc
from insthermal.earth import gravity_from_surface as _gravity_h
from insthermal.rotation import dcm_to_euler, quat_to_dcm
from insthermal.screening import check_array, check_times, is_positive_number, real_array

__all__ = ["NavState", "mechanize", "MechanizationResult", "STATE_SIZE", "rates_to_increments", "nominal_interval",
           "sample_intervals"]

STATE_SIZE = 16


@njit(cache=True, inline="always")
def _cross(ax, ay, az, bx, by, bz):
    return ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx


@njit(cache=True, inline="always")
def _qmul(a0, a1, a2, a3, b0, b1, b2, b3):
    return (a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3,
            a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
            a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1,
            a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0)


@njit(cache=True, inline="always")
def _rv2q(x, y, z):
    a2 = x * x + y * y + z * z
    if a2 < 1e-4:
        # cos(a/2) and sin(a/2)/a by their series: below |a| = 0.01 rad (a step's rotation at up to 1 rad/s and
        # 100 Hz) the first omitted terms, a⁸/10321920 and a⁸/185794560, are below 1e-22: exact to rounding, and no
        # sin/cos in the hot loop
        c = 1.0 - a2 * (1.0 / 8.0 - a2 * (1.0 / 384.0 - a2 * (1.0 / 46080.0)))
        s = 0.5 - a2 * (1.0 / 48.0 - a2 * (1.0 / 3840.0 - a2 * (1.0 / 645120.0)))
    else:
        a = math.sqrt(a2)
        c = math.cos(0.5 * a)
        s = math.sin(0.5 * a) / a
    return c, s * x, s * y, s * z


@njit(cache=True, inline="always")
def _earth_terms_step(lat1, dlat, sl, cl, exact):
    """The earth terms at lat1 = lat + dlat from sin and cos at lat by the angle-sum rule (a step moves the
    latitude by under 1e-6 rad, where the series of cos and sin of dlat are exact to rounding); exactly every
    ``exact`` step, so that rounding cannot accumulate."""
    if exact or abs(dlat) > 1e-4:
        return _earth_terms(lat1)
    d2 = dlat * dlat
    cd = 1.0 - d2 * (0.5 - d2 * (1.0 / 24.0))
    sd = dlat * (1.0 - d2 * (1.0 / 6.0))
    return _earth_terms_sc(sl * cd + cl * sd, cl * cd - sl * sd)


@njit(cache=True, inline="always")
def _solve_skew(ax, ay, az, bx, by, bz):
    """x with (I + [a×]) x = b: x = (b − a×b + (a·b) a) / (1 + |a|²)."""
    cx, cy, cz = _cross(ax, ay, az, bx, by, bz)
    ab = ax * bx + ay * by + az * bz
    den = 1.0 + ax * ax + ay * ay + az * az
    return (bx - cx + ab * ax) / den, (by - cy + ab * ay) / den, (bz - cz + ab * az) / den


@njit(cache=True, fastmath=True)
def _mechanize_kernel(state, dth, dv, dt, hold_vertical, store_every, out, sums):
    """Advance ``state`` in place over all rows of dth/dv; store every ``store_every``-th epoch.

    fastmath: the inputs are checked finite before the call, and the reassociation it allows
    changes results only at rounding level (the zero tests hold at 1e-9°).

    out: (M, 10) rows [lat, lon, h, vN, vE, vD, q0..q3] after steps store_every, 2·store_every, ...
    sums: (12,) accumulates Σ C_nb (row-major, 9) and Σ f_n·dt (3) over the chunk.
    The earth terms of the new latitude are carried to the next step (one sin/cos/sqrt a step).
    """
    lat, lon, h = state[0], state[1], state[2]
    vn, ve, vd = state[3], state[4], state[5]
    q0, q1, q2, q3 = state[6], state[7], state[8], state[9]
    pax, pay, paz = state[10], state[11], state[12]
    pbx, pby, pbz = state[13], state[14], state[15]
    sl, cl, rn, re, g0, s2 = _earth_terms(lat)
    m = 0
    n = dth.shape[0]
    # chunk sums in registers, written once at the end
    a00 = a01 = a02 = a10 = a11 = a12 = a20 = a21 = a22 = 0.0
    afx = afy = afz = 0.0
    countdown = store_every
    for k in range(n):
        ax, ay, az = dth[k, 0], dth[k, 1], dth[k, 2]
        bx, by, bz = dv[k, 0], dv[k, 1], dv[k, 2]
        cx, cy, cz = _cross(pax, pay, paz, ax, ay, az)
        phx, phy, phz = ax + cx / 12.0, ay + cy / 12.0, az + cz / 12.0
        rx, ry, rz = _cross(ax, ay, az, bx, by, bz)
        s1x, s1y, s1z = _cross(pax, pay, paz, bx, by, bz)
        s2x, s2y, s2z = _cross(pbx, pby, pbz, ax, ay, az)
        ux = bx + 0.5 * rx + (s1x + s2x) / 12.0
        uy = by + 0.5 * ry + (s1y + s2y) / 12.0
        uz = bz + 0.5 * rz + (s1z + s2z) / 12.0
        wiex, wiez = OMEGA_IE * cl, -OMEGA_IE * sl
        wenx, weny, wenz = ve / (re + h), -vn / (rn + h), -ve * sl / cl / (re + h)
        zx, zy, zz = (wiex + wenx) * dt, weny * dt, (wiez + wenz) * dt
        # C_nb of the attitude at the start of the interval
        c00 = q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3
        c01 = 2.0 * (q1 * q2 - q0 * q3)
        c02 = 2.0 * (q1 * q3 + q0 * q2)
        c10 = 2.0 * (q1 * q2 + q0 * q3)
        c11 = q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3
        c12 = 2.0 * (q2 * q3 - q0 * q1)
        c20 = 2.0 * (q1 * q3 - q0 * q2)
        c21 = 2.0 * (q2 * q3 + q0 * q1)
        c22 = q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3
        fx = c00 * ux + c01 * uy + c02 * uz
        fy = c10 * ux + c11 * uy + c12 * uz
        fz = c20 * ux + c21 * uy + c22 * uz
        ex, ey, ez = _cross(zx, zy, zz, fx, fy, fz)
        dvnx, dvny, dvnz = fx - 0.5 * ex, fy - 0.5 * ey, fz - 0.5 * ez
        g = _gravity_h(g0, s2, h)
        kx, ky, kz = _cross(2.0 * wiex + wenx, weny, 2.0 * wiez + wenz, vn, ve, vd)
        vn1 = vn + dvnx - kx * dt
        ve1 = ve + dvny - ky * dt
        vd1 = vd + dvnz + (g - kz) * dt
        if hold_vertical:
            vd1 = 0.0
        # attitude
        e0, e1, e2, e3 = _rv2q(-zx, -zy, -zz)
        f0, f1, f2, f3 = _rv2q(phx, phy, phz)
        t0, t1, t2, t3 = _qmul(e0, e1, e2, e3, q0, q1, q2, q3)
        t0, t1, t2, t3 = _qmul(t0, t1, t2, t3, f0, f1, f2, f3)
        nq = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2 + t3 * t3)
        # position (trapezoidal)
        h1 = h if hold_vertical else h - 0.5 * (vd + vd1) * dt
        lat1 = lat + 0.5 * dt * (vn / (rn + h) + vn1 / (rn + h1))
        sl1, cl1, rn1, re1, g01, s21 = _earth_terms_step(lat1, lat1 - lat, sl, cl, k & 1023 == 0)
        lon1 = lon + 0.5 * dt * (ve / ((re + h) * cl) + ve1 / ((re1 + h1) * cl1))
        a00 += c00
        a01 += c01
        a02 += c02
        a10 += c10
        a11 += c11
        a12 += c12
        a20 += c20
        a21 += c21
        a22 += c22
        afx += fx
        afy += fy
        afz += fz
        lat, lon, h, vn, ve, vd = lat1, lon1, h1, vn1, ve1, vd1
        sl, cl, rn, re, g0, s2 = sl1, cl1, rn1, re1, g01, s21
        q0, q1, q2, q3 = t0 / nq, t1 / nq, t2 / nq, t3 / nq
        pax, pay, paz, pbx, pby, pbz = ax, ay, az, bx, by, bz
        countdown -= 1
        if countdown == 0:
            countdown = store_every
            if m < out.shape[0]:
                out[m, 0], out[m, 1], out[m, 2] = lat, lon, h
                out[m, 3], out[m, 4], out[m, 5] = vn, ve, vd
                out[m, 6], out[m, 7], out[m, 8], out[m, 9] = q0, q1, q2, q3
                m += 1
    sums[0] += a00
    sums[1] += a01
    sums[2] += a02
    sums[3] += a10
    sums[4] += a11
    sums[5] += a12
    sums[6] += a20
    sums[7] += a21
    sums[8] += a22
    sums[9] += afx
    sums[10] += afy
    sums[11] += afz
    state[0], state[1], state[2], state[3], state[4], state[5] = lat, lon, h, vn, ve, vd
    state[6], state[7], state[8], state[9] = q0, q1, q2, q3
    state[10], state[11], state[12], state[13], state[14], state[15] = pax, pay, paz, pbx, pby, pbz
    return m


@dataclass
class NavState:
    """Navigation state between chunks (SI, radians).

    Attributes
    ----------
    lat, lon, h : float
        Geodetic latitude, longitude (rad), height (m).
    v_n : ndarray, shape (3,)
        Velocity, NED, m/s.
    q_nb : ndarray, shape (4,)
        Attitude quaternion, scalar first.
    dtheta_prev, dv_prev : ndarray, shape (3,)
        Previous increments (coning/sculling memory).
    """

    lat: float
    lon: float
    h: float
    v_n: np.ndarray
    q_nb: np.ndarray
    dtheta_prev: np.ndarray
    dv_prev: np.ndarray

    def __post_init__(self):
        if not (np.isfinite(self.lat) and abs(self.lat) <= np.pi / 2 - 1e-9):
            raise ValueError(f"latitude must be within ±90° (exclusive), got {np.degrees(self.lat)!r}°")
        self.v_n = np.asarray(self.v_n, dtype=float).reshape(3)
        q = np.asarray(self.q_nb, dtype=float).reshape(4)
        if not np.all(np.isfinite(q)) or abs(np.linalg.norm(q) - 1) > 1e-6:
            raise ValueError("`q_nb` must be a unit quaternion")
        self.q_nb = q
        self.dtheta_prev = np.zeros(3) if self.dtheta_prev is None else np.asarray(self.dtheta_prev, float)
        self.dv_prev = np.zeros(3) if self.dv_prev is None else np.asarray(self.dv_prev, float)

    @classmethod
    def from_array(cls, a):
        return cls(float(a[0]), float(a[1]), float(a[2]), a[3:6].copy(), a[6:10].copy(), a[10:13].copy(),
                   a[13:16].copy())

    def to_array(self):
        """Flat (16,) kernel state."""
        return np.concatenate([[self.lat, self.lon, self.h], self.v_n, self.q_nb, self.dtheta_prev, self.dv_prev])

    @property
    def C_nb(self):
        return quat_to_dcm(self.q_nb)

    @property
    def rpy(self):
        """Roll, pitch, yaw (rad)."""
        return dcm_to_euler(self.C_nb)


@dataclass(frozen=True)
class MechanizationResult:
    """Output of one chunk.

    Attributes
    ----------
    state : NavState
        State after the last step.
    lat, lon, h : ndarray, shape (M,)
    v_n : ndarray, shape (M, 3)
    q_nb : ndarray, shape (M, 4)
        Stored every ``store_every`` steps (after steps store_every, 2·store_every, …).
    mean_C_nb : ndarray, shape (3, 3)
        Average attitude matrix over the chunk (for the filter's transition matrix).
    mean_f_n : ndarray, shape (3,)
        Average specific force in n, m/s².
    """

    state: NavState
    lat: np.ndarray
    lon: np.ndarray
    h: np.ndarray
    v_n: np.ndarray
    q_nb: np.ndarray
    mean_C_nb: np.ndarray
    mean_f_n: np.ndarray


def _check_increments(dtheta, dv):
    dth = np.ascontiguousarray(dtheta, dtype=float)
    dvv = np.ascontiguousarray(dv, dtype=float)
    if dth.ndim != 2 or dth.shape[1] != 3:
        raise ValueError(f"`dtheta` must have shape (N, 3), got {dth.shape}")
    if dvv.shape != dth.shape:
        raise ValueError(f"`dv` must have shape {dth.shape}, got {dvv.shape}")
    if not (np.all(np.isfinite(dth)) and np.all(np.isfinite(dvv))):
        bad = int(np.sum(~np.isfinite(dth).all(1) | ~np.isfinite(dvv).all(1)))
        raise ValueError(f"increments contain non-finite values in {bad} row(s)")
    return dth, dvv


def mechanize(state: NavState, dtheta, dv, dt, vertical="free", store_every=1):
    """Run the mechanization over a chunk of increments.

    Parameters
    ----------
    state : NavState
        Start state (not modified).
    dtheta, dv : array_like, shape (N, 3)
        Angle (rad) and velocity (m/s) increments, body frame.
    dt : float
        IMU interval, s (> 0).
    vertical : {'free', 'hold'}
        Vertical channel free or clamped.
    store_every : int
        Decimation of the stored epochs (≥ 1).

    Returns
    -------
    MechanizationResult
    """
    dth, dvv = _check_increments(dtheta, dv)
    if not is_positive_number(dt):
        raise ValueError(f"`dt` must be positive, got {dt!r}")
    if vertical not in ("free", "hold"):
        raise ValueError(f"`vertical` must be 'free' or 'hold', got {vertical!r}")
    if int(store_every) != store_every or store_every < 1:
        raise ValueError(f"`store_every` must be a positive integer, got {store_every!r}")
    s = state.to_array()
    n = dth.shape[0]
    out = np.empty((n // int(store_every), 10))
    sums = np.zeros(12)
    _mechanize_kernel(s, dth, dvv, float(dt), vertical == "hold", int(store_every), out, sums)
    k = max(n, 1)
    return MechanizationResult(
        state=NavState.from_array(s), lat=out[:, 0], lon=out[:, 1], h=out[:, 2], v_n=out[:, 3:6],
        q_nb=out[:, 6:10], mean_C_nb=(sums[:9] / k).reshape(3, 3), mean_f_n=sums[9:] / (k * dt),
    )


def nominal_interval(t_s, name="record", tolerance=0.5):
    """Median sample interval of an IMU time series, with the irregular intervals checked.

    Parameters
    ----------
    t_s : ndarray, shape (N,)
        Sample times, s, strictly increasing.
    name : str
        Used in messages.
    tolerance : float
        Largest accepted relative deviation of one interval from the median (a dropped sample
        is a deviation of 1.0: a gap the mechanization would bridge with a wrong interval).

    Returns
    -------
    float
        The nominal interval, s.
    """
    t = real_array(t_s, "t_s", name)
    if t.ndim != 1 or t.size < 2:
        raise ValueError(f"{name}: `t_s` needs at least 2 samples, got shape {t.shape}")
    d = np.diff(t)
    if not np.all(np.isfinite(d)) or np.any(d <= 0):
        k = int(np.flatnonzero(~(d > 0))[0])
        raise ValueError(f"{name}: `time_s` must be strictly increasing; row {k + 3} (1-based, header = row 1) "
                         f"has t = {float(t[k + 1])!r} s after {float(t[k])!r} s")
    dt = float(np.median(d))
    bad = np.flatnonzero(np.abs(d - dt) > tolerance * dt)
    if bad.size:
        k = int(bad[0])
        raise ValueError(f"{name}: {bad.size} irregular IMU interval(s) (more than {100 * tolerance:.0f} % from "
                         f"the nominal {dt:.6g} s), first {t[k]:.6f}–{t[k + 1]:.6f} s (rows {k + 2}–{k + 3}); "
                         "the mechanization needs a gap-free record")
    return dt


def rates_to_increments(t_s, omega_ib_b, f_ib_b, dt=None, overwrite=False):
    """Angle and velocity increments from rate samples: Δθ_k = ω_k·Δt_k, Δv_k = f_k·Δt_k.

    Each sample is taken as the mean over the interval that *ends* at its time stamp, so
    Δt_k = t_k − t_{k−1}; the first sample gets the nominal interval. For a uniformly
    sampled record this is exactly ω·dt, and ``increments / dt`` gives the rates back.

    Parameters
    ----------
    t_s : ndarray, shape (N,)
        s, strictly increasing.
    omega_ib_b : ndarray, shape (N, 3)
        Body angular rate, rad/s.
    f_ib_b : ndarray, shape (N, 3)
        Specific force, m/s².
    dt : float, optional
        Nominal interval, s (default: the median interval).
    overwrite : bool
        The increments may be written into the rate arrays (float64 ones are then returned, changed): a long
        record's reader keeps one copy instead of two.

    Returns
    -------
    dtheta : ndarray, shape (N, 3)
        rad.
    dv : ndarray, shape (N, 3)
        m/s.
    """
    t = check_times(t_s, "rates_to_increments", "t_s")
    w = check_array(omega_ib_b, (t.size, 3), "omega_ib_b", "rates_to_increments")
    f = check_array(f_ib_b, (t.size, 3), "f_ib_b", "rates_to_increments")
    for name, a in (("omega_ib_b", w), ("f_ib_b", f)):
        bad = ~np.all(np.isfinite(a), axis=1)
        if bad.any():
            raise ValueError(f"rates_to_increments: `{name}` is not finite at row {int(np.flatnonzero(bad)[0])} "
                             f"(0-based) and {int(bad.sum()) - 1} more")
    d = sample_intervals(t, nominal_interval(t) if dt is None else float(dt))
    if overwrite:
        w *= d[:, None]
        f *= d[:, None]
        return w, f
    return w * d[:, None], f * d[:, None]


def sample_intervals(t_s, dt):
    """The interval each sample integrates over, s, shape (N,): t_k − t_{k−1}, the first one nominal.

    Time stamps printed with finite digits jitter at rounding level: there the nominal ``dt`` is used, so that
    a uniform record gives exactly ``dt`` everywhere.
    """
    t = np.asarray(t_s, dtype=float)
    d = np.empty(t.size)
    d[0] = dt
    d[1:] = np.diff(t)
    d[np.abs(d - dt) <= 1e-6 * dt] = dt
    return d
