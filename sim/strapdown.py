"""What only a simulator has: the exact inverse of one mechanization step, and truth positions.

The mechanization itself lives in :mod:`insthermal.strapdown` (the product); these kernels use
its step equations backwards so that mechanizing the ideal increments reproduces the truth
trajectory to rounding.
"""

from __future__ import annotations

import math

from numba import njit

from insthermal.earth import OMEGA_IE
from insthermal.earth import earth_terms as _earth_terms
from insthermal.earth import gravity_from_surface as _gravity_h
from insthermal.strapdown import _cross, _qmul, _rv2q, _solve_skew

__all__ = []


@njit(cache=True)
def _ideal_increments_kernel(lat, lon, h, v, q, dt, hold_vertical, k0, dth, dv, prev):
    """Invert the mechanization step exactly: the increments that reproduce the truth.

    lat, lon, h: (N+1,); v: (N+1, 3); q: (N+1, 4). Writes steps k0 … k0 + len(dth) − 1 into
    dth, dv: (M, 3); ``prev`` (6,) carries the previous increments in and out (coning/sculling memory).
    """
    pax, pay, paz, pbx, pby, pbz = prev[0], prev[1], prev[2], prev[3], prev[4], prev[5]
    for i in range(dth.shape[0]):
        k = k0 + i
        la, hh = lat[k], h[k]
        vn, ve, vd = v[k, 0], v[k, 1], v[k, 2]
        sl, cl, rn, re, g0, s2 = _earth_terms(la)
        wiex, wiez = OMEGA_IE * cl, -OMEGA_IE * sl
        wenx, weny, wenz = ve / (re + hh), -vn / (rn + hh), -ve * sl / cl / (re + hh)
        zx, zy, zz = (wiex + wenx) * dt, weny * dt, (wiez + wenz) * dt
        # q(φ) = q_old* ⊗ q(ζ) ⊗ q_new
        e0, e1, e2, e3 = _rv2q(zx, zy, zz)
        t0, t1, t2, t3 = _qmul(q[k, 0], -q[k, 1], -q[k, 2], -q[k, 3], e0, e1, e2, e3)
        t0, t1, t2, t3 = _qmul(t0, t1, t2, t3, q[k + 1, 0], q[k + 1, 1], q[k + 1, 2], q[k + 1, 3])
        if t0 < 0.0:
            t0, t1, t2, t3 = -t0, -t1, -t2, -t3
        s = math.sqrt(t1 * t1 + t2 * t2 + t3 * t3)
        kk = 2.0 / t0 if s < 1e-12 else 2.0 * math.atan2(s, t0) / s
        phx, phy, phz = kk * t1, kk * t2, kk * t3
        ax, ay, az = _solve_skew(pax / 12.0, pay / 12.0, paz / 12.0, phx, phy, phz)
        g = _gravity_h(g0, s2, hh)
        kx, ky, kz = _cross(2.0 * wiex + wenx, weny, 2.0 * wiez + wenz, vn, ve, vd)
        vd1 = 0.0 if hold_vertical else v[k + 1, 2]
        dvnx = v[k + 1, 0] - vn + kx * dt
        dvny = v[k + 1, 1] - ve + ky * dt
        dvnz = vd1 - vd - (g - kz) * dt
        fx, fy, fz = _solve_skew(-0.5 * zx, -0.5 * zy, -0.5 * zz, dvnx, dvny, dvnz)
        q0, q1, q2, q3 = q[k, 0], q[k, 1], q[k, 2], q[k, 3]
        # u = C_nbᵀ f
        ux = (q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3) * fx + 2.0 * (q1 * q2 + q0 * q3) * fy \
            + 2.0 * (q1 * q3 - q0 * q2) * fz
        uy = 2.0 * (q1 * q2 - q0 * q3) * fx + (q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3) * fy \
            + 2.0 * (q2 * q3 + q0 * q1) * fz
        uz = 2.0 * (q1 * q3 + q0 * q2) * fx + 2.0 * (q2 * q3 - q0 * q1) * fy \
            + (q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3) * fz
        wx, wy, wz = _cross(pbx, pby, pbz, ax, ay, az)
        bx, by, bz = _solve_skew(0.5 * ax + pax / 12.0, 0.5 * ay + pay / 12.0, 0.5 * az + paz / 12.0,
                                 ux - wx / 12.0, uy - wy / 12.0, uz - wz / 12.0)
        dth[i, 0], dth[i, 1], dth[i, 2] = ax, ay, az
        dv[i, 0], dv[i, 1], dv[i, 2] = bx, by, bz
        pax, pay, paz, pbx, pby, pbz = ax, ay, az, bx, by, bz
    prev[0], prev[1], prev[2], prev[3], prev[4], prev[5] = pax, pay, paz, pbx, pby, pbz


@njit(cache=True)
def _integrate_position_kernel(lat0, lon0, h0, v, dt, hold_vertical, lat, lon, h):
    """Truth position from truth velocity with the mechanization's trapezoidal rule."""
    lat[0], lon[0], h[0] = lat0, lon0, h0
    for k in range(v.shape[0] - 1):
        la, hh = lat[k], h[k]
        sl, cl, rn, re, g0, s2 = _earth_terms(la)
        h1 = hh if hold_vertical else hh - 0.5 * (v[k, 2] + v[k + 1, 2]) * dt
        la1 = la + 0.5 * dt * (v[k, 0] / (rn + hh) + v[k + 1, 0] / (rn + h1))
        sl1, cl1, rn1, re1, g01, s21 = _earth_terms(la1)
        lon[k + 1] = lon[k] + 0.5 * dt * (v[k, 1] / ((re + hh) * cl) + v[k + 1, 1] / ((re1 + h1) * cl1))
        lat[k + 1], h[k + 1] = la1, h1
