"""WGS84 Earth model: radii of curvature, normal gravity, earth and transport rate.

References: Groves, *Principles of GNSS, Inertial, and Multisensor Integrated
Navigation Systems*, 2nd ed., §2.4 (radii, eq. 2.105–2.106), §2.4.7 (Somigliana
gravity with height, eq. 2.134, 2.139), §5.4 (earth and transport rate in NED,
eq. 5.41–5.44).

The scalar kernels are numba-compiled and usable from the strapdown loop; the
same functions accept plain floats from Python.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

A = 6378137.0
"""WGS84 semi-major axis, m."""
F = 1.0 / 298.257223563
"""WGS84 flattening."""
B = A * (1.0 - F)
E2 = F * (2.0 - F)
"""First eccentricity squared."""
OMEGA_IE = 7.292115e-5
"""Earth rotation rate, rad/s."""
GM = 3.986004418e14
"""Earth gravitational constant, m³/s²."""
G_EQ = 9.7803253359
"""Somigliana equatorial gravity, m/s²."""
K_SOM = 0.001931852652
"""Somigliana constant (b·g_p / (a·g_e) − 1)."""
R0 = math.sqrt(A * B)
"""Geometric mean radius, m (used for Schuler frequency)."""


@njit(cache=True)
def radii(lat):
    """Meridian and transverse radii of curvature (m) at geodetic latitude ``lat`` (rad)."""
    s = math.sin(lat)
    d = 1.0 - E2 * s * s
    return A * (1.0 - E2) / (d * math.sqrt(d)), A / math.sqrt(d)


_M_GRAV = OMEGA_IE**2 * A * A * B / GM


@njit(cache=True, inline="always")
def earth_terms(lat):
    """sin L, cos L, R_N, R_E, surface gravity g0(L) and sin²L — one sin, cos and sqrt (hot loops)."""
    return earth_terms_sc(math.sin(lat), math.cos(lat))


@njit(cache=True, inline="always")
def earth_terms_sc(sl, cl):
    """:func:`earth_terms` from sin L and cos L (a loop that carries them from step to step)."""
    s2 = sl * sl
    d = 1.0 - E2 * s2
    sd = math.sqrt(d)
    return sl, cl, A * (1.0 - E2) / (d * sd), A / sd, G_EQ * (1.0 + K_SOM * s2) / sd, s2


@njit(cache=True, inline="always")
def gravity_from_surface(g0, s2, h):
    """Normal gravity at height ``h`` from the surface value ``g0`` and sin²L (Groves eq. 2.139)."""
    return g0 * (1.0 - 2.0 / A * (1.0 + F + _M_GRAV - 2.0 * F * s2) * h + 3.0 * h * h / (A * A))


@njit(cache=True)
def gravity(lat, h):
    """Normal gravity magnitude (m/s², down positive) at latitude (rad) and height (m).

    Somigliana on the ellipsoid with the second-order free-air height correction
    (Groves eq. 2.134 and 2.139).
    """
    sl, cl, rn, re, g0, s2 = earth_terms(lat)
    return gravity_from_surface(g0, s2, h)


@njit(cache=True)
def omega_ie_n(lat):
    """Earth rate resolved in NED (rad/s), shape (3,)."""
    out = np.empty(3)
    out[0] = OMEGA_IE * math.cos(lat)
    out[1] = 0.0
    out[2] = -OMEGA_IE * math.sin(lat)
    return out


@njit(cache=True)
def omega_en_n(lat, h, v_n):
    """Transport rate of the NED frame (rad/s), shape (3,), for velocity ``v_n`` (m/s)."""
    r_n, r_e = radii(lat)
    out = np.empty(3)
    out[0] = v_n[1] / (r_e + h)
    out[1] = -v_n[0] / (r_n + h)
    out[2] = -v_n[1] * math.tan(lat) / (r_e + h)
    return out


def schuler_period_s(lat: float = 0.0, h: float = 0.0) -> float:
    """Schuler period 2π·sqrt(R/g) (s) with R the geometric mean radius of curvature."""
    r_n, r_e = radii(lat)
    return 2.0 * math.pi * math.sqrt(math.sqrt(r_n * r_e) / gravity(lat, h))
