"""Quaternions, direction cosine matrices, rotation vectors and Euler angles.

Conventions: quaternions are scalar-first ``[w, x, y, z]``; ``C_nb``
maps body to navigation (``v_n = C_nb @ v_b``); Euler angles are roll, pitch, yaw
in the aerospace ZYX sequence, ``C_nb = Rz(yaw) Ry(pitch) Rx(roll)``.

Each conversion has a numba scalar kernel (``*_1``) that the strapdown loop calls,
and a public function that accepts one item or a stack with time on axis 0.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from insthermal.screening import check_square_safe, real_array

__all__ = [
    "skew",
    "quat_mult",
    "quat_conj",
    "quat_normalize",
    "rotvec_to_quat",
    "quat_to_rotvec",
    "quat_to_dcm",
    "dcm_to_quat",
    "euler_to_dcm",
    "dcm_to_euler",
    "euler_to_quat",
    "quat_to_euler",
    "small_angle_error",
]


# --------------------------------------------------------------------------- kernels
@njit(cache=True)
def skew_1(v):
    """Cross-product matrix [v×] of a (3,) vector."""
    m = np.zeros((3, 3))
    m[0, 1] = -v[2]
    m[0, 2] = v[1]
    m[1, 0] = v[2]
    m[1, 2] = -v[0]
    m[2, 0] = -v[1]
    m[2, 1] = v[0]
    return m


@njit(cache=True)
def quat_mult_1(a, b):
    """Hamilton product a ⊗ b of scalar-first quaternions."""
    out = np.empty(4)
    out[0], out[1], out[2], out[3] = quat_mult_s(a[0], a[1], a[2], a[3], b[0], b[1], b[2], b[3])
    return out


@njit(cache=True)
def quat_mult_s(a0, a1, a2, a3, b0, b1, b2, b3):
    """:func:`quat_mult_1` in scalars (no array: for per-sample loops), a tuple of four."""
    return (a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3, a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
            a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1, a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0)


@njit(cache=True)
def rotvec_to_quat_1(phi):
    """Quaternion of the rotation vector ``phi`` (rad); series near zero keeps full precision."""
    out = np.empty(4)
    out[0], out[1], out[2], out[3] = rotvec_to_quat_s(phi[0], phi[1], phi[2])
    return out


@njit(cache=True)
def rotvec_to_quat_s(p0, p1, p2):
    """:func:`rotvec_to_quat_1` in scalars, a tuple of four."""
    a2 = p0 * p0 + p1 * p1 + p2 * p2
    if a2 < 1e-8:
        # cos(a/2) and sin(a/2)/a to O(a^6): exact in double precision for a < 1e-4
        w = 1.0 - a2 / 8.0 + a2 * a2 / 384.0
        s = 0.5 - a2 / 48.0 + a2 * a2 / 3840.0
    else:
        a = math.sqrt(a2)
        w = math.cos(0.5 * a)
        s = math.sin(0.5 * a) / a
    return w, s * p0, s * p1, s * p2


@njit(cache=True)
def quat_to_rotvec_1(q):
    """Rotation vector (rad) of a unit quaternion, angle in [0, π]."""
    w = q[0]
    x, y, z = q[1], q[2], q[3]
    if w < 0.0:
        w, x, y, z = -w, -x, -y, -z
    s = math.sqrt(x * x + y * y + z * z)
    if s < 1e-12:
        k = 2.0 / w
    else:
        k = 2.0 * math.atan2(s, w) / s
    out = np.empty(3)
    out[0] = k * x
    out[1] = k * y
    out[2] = k * z
    return out


@njit(cache=True)
def quat_to_dcm_1(q):
    """DCM of a unit quaternion (q_nb → C_nb)."""
    c = np.empty((3, 3))
    (c[0, 0], c[0, 1], c[0, 2], c[1, 0], c[1, 1], c[1, 2], c[2, 0], c[2, 1],
     c[2, 2]) = quat_to_dcm_s(q[0], q[1], q[2], q[3])
    return c


@njit(cache=True)
def quat_to_dcm_s(w, x, y, z):
    """:func:`quat_to_dcm_1` in scalars (no array: for per-update loops), its nine entries row by row."""
    return (w * w + x * x - y * y - z * z, 2.0 * (x * y - w * z), 2.0 * (x * z + w * y),
            2.0 * (x * y + w * z), w * w - x * x + y * y - z * z, 2.0 * (y * z - w * x),
            2.0 * (x * z - w * y), 2.0 * (y * z + w * x), w * w - x * x - y * y + z * z)


@njit(cache=True)
def dcm_to_quat_1(c):
    """Unit quaternion (w ≥ 0) of a DCM, Shepperd's method for numerical robustness."""
    tr = c[0, 0] + c[1, 1] + c[2, 2]
    q = np.empty(4)
    if tr > c[0, 0] and tr > c[1, 1] and tr > c[2, 2]:
        s = 2.0 * math.sqrt(1.0 + tr)
        q[0] = 0.25 * s
        q[1] = (c[2, 1] - c[1, 2]) / s
        q[2] = (c[0, 2] - c[2, 0]) / s
        q[3] = (c[1, 0] - c[0, 1]) / s
    elif c[0, 0] > c[1, 1] and c[0, 0] > c[2, 2]:
        s = 2.0 * math.sqrt(1.0 + c[0, 0] - c[1, 1] - c[2, 2])
        q[0] = (c[2, 1] - c[1, 2]) / s
        q[1] = 0.25 * s
        q[2] = (c[0, 1] + c[1, 0]) / s
        q[3] = (c[0, 2] + c[2, 0]) / s
    elif c[1, 1] > c[2, 2]:
        s = 2.0 * math.sqrt(1.0 - c[0, 0] + c[1, 1] - c[2, 2])
        q[0] = (c[0, 2] - c[2, 0]) / s
        q[1] = (c[0, 1] + c[1, 0]) / s
        q[2] = 0.25 * s
        q[3] = (c[1, 2] + c[2, 1]) / s
    else:
        s = 2.0 * math.sqrt(1.0 - c[0, 0] - c[1, 1] + c[2, 2])
        q[0] = (c[1, 0] - c[0, 1]) / s
        q[1] = (c[0, 2] + c[2, 0]) / s
        q[2] = (c[1, 2] + c[2, 1]) / s
        q[3] = 0.25 * s
    if q[0] < 0.0:
        q = -q
    return q / math.sqrt(q[0] ** 2 + q[1] ** 2 + q[2] ** 2 + q[3] ** 2)


@njit(cache=True)
def euler_to_dcm_1(e):
    """C_nb from roll, pitch, yaw (rad), ZYX sequence."""
    cr, sr = math.cos(e[0]), math.sin(e[0])
    cp, sp = math.cos(e[1]), math.sin(e[1])
    cy, sy = math.cos(e[2]), math.sin(e[2])
    c = np.empty((3, 3))
    c[0, 0] = cp * cy
    c[0, 1] = -cr * sy + sr * sp * cy
    c[0, 2] = sr * sy + cr * sp * cy
    c[1, 0] = cp * sy
    c[1, 1] = cr * cy + sr * sp * sy
    c[1, 2] = -sr * cy + cr * sp * sy
    c[2, 0] = -sp
    c[2, 1] = sr * cp
    c[2, 2] = cr * cp
    return c


@njit(cache=True)
def dcm_to_euler_1(c):
    """Roll, pitch, yaw (rad) of C_nb; yaw in (−π, π]."""
    out = np.empty(3)
    out[0] = math.atan2(c[2, 1], c[2, 2])
    out[1] = -math.asin(min(1.0, max(-1.0, c[2, 0])))
    out[2] = math.atan2(c[1, 0], c[0, 0])
    return out


# ------------------------------------------------------------------ stacked loops
@njit(cache=True)
def _many_quat_mult(a, b):
    n = a.shape[0]
    out = np.empty((n, 4))
    for i in range(n):
        out[i] = quat_mult_1(a[i], b[i])
    return out


@njit(cache=True)
def _many_rotvec_to_quat(v):
    out = np.empty((v.shape[0], 4))
    for i in range(v.shape[0]):
        out[i] = rotvec_to_quat_1(v[i])
    return out


@njit(cache=True)
def _many_quat_to_rotvec(q):
    out = np.empty((q.shape[0], 3))
    for i in range(q.shape[0]):
        out[i] = quat_to_rotvec_1(q[i])
    return out


@njit(cache=True)
def _many_quat_to_dcm(q):
    out = np.empty((q.shape[0], 3, 3))
    for i in range(q.shape[0]):
        out[i] = quat_to_dcm_1(q[i])
    return out


@njit(cache=True)
def _many_dcm_to_quat(c):
    out = np.empty((c.shape[0], 4))
    for i in range(c.shape[0]):
        out[i] = dcm_to_quat_1(c[i])
    return out


@njit(cache=True)
def _many_euler_to_dcm(e):
    out = np.empty((e.shape[0], 3, 3))
    for i in range(e.shape[0]):
        out[i] = euler_to_dcm_1(e[i])
    return out


@njit(cache=True)
def _many_dcm_to_euler(c):
    out = np.empty((c.shape[0], 3))
    for i in range(c.shape[0]):
        out[i] = dcm_to_euler_1(c[i])
    return out


def _as(x, tail, name):
    a = real_array(x, name)
    if a.shape[-len(tail):] != tail or a.ndim not in (len(tail), len(tail) + 1):
        shp = ", ".join(str(t) for t in tail)
        one = f"({shp},)" if len(tail) == 1 else f"({shp})"
        raise ValueError(f"`{name}` must have shape {one} or (N, {shp}), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"`{name}` contains non-finite values")
    check_square_safe(a, name)  # no rotation of an angle this large can be formed from its squares
    return a, a.ndim == len(tail)


def _apply(kernel, many, x, tail, name):
    a, single = _as(x, tail, name)
    return kernel(a) if single else many(a)


# ----------------------------------------------------------------------- public API
def skew(v):
    """Cross-product matrix of ``v``: (3,) → (3, 3) or (N, 3) → (N, 3, 3)."""
    a, single = _as(v, (3,), "v")
    m = np.zeros(a.shape[:-1] + (3, 3))
    m[..., 0, 1], m[..., 0, 2] = -a[..., 2], a[..., 1]
    m[..., 1, 0], m[..., 1, 2] = a[..., 2], -a[..., 0]
    m[..., 2, 0], m[..., 2, 1] = -a[..., 1], a[..., 0]
    return m


def quat_mult(a, b):
    """Hamilton product a ⊗ b; (4,) or (N, 4), broadcasting a single quaternion."""
    qa, sa = _as(a, (4,), "a")
    qb, sb = _as(b, (4,), "b")
    if sa and sb:
        return quat_mult_1(qa, qb)
    qa, qb = np.broadcast_arrays(np.atleast_2d(qa), np.atleast_2d(qb))
    return _many_quat_mult(np.ascontiguousarray(qa), np.ascontiguousarray(qb))


def quat_conj(q):
    """Conjugate (inverse of a unit quaternion); (4,) or (N, 4)."""
    a, _ = _as(q, (4,), "q")
    return a * np.array([1.0, -1.0, -1.0, -1.0])


def quat_normalize(q):
    """Unit quaternion with non-negative scalar part; (4,) or (N, 4)."""
    a, _ = _as(q, (4,), "q")
    n = np.linalg.norm(a, axis=-1, keepdims=True)
    if np.any(n == 0):
        raise ValueError("`q` contains a zero quaternion")
    a = a / n
    return np.where(a[..., :1] < 0, -a, a)


def rotvec_to_quat(phi):
    """Quaternion of rotation vector(s) ``phi`` (rad): (3,) → (4,), (N, 3) → (N, 4)."""
    return _apply(rotvec_to_quat_1, _many_rotvec_to_quat, phi, (3,), "phi")


def quat_to_rotvec(q):
    """Rotation vector(s) (rad) of unit quaternion(s): (4,) → (3,), (N, 4) → (N, 3)."""
    return _apply(quat_to_rotvec_1, _many_quat_to_rotvec, q, (4,), "q")


def quat_to_dcm(q):
    """DCM(s) of unit quaternion(s): (4,) → (3, 3), (N, 4) → (N, 3, 3)."""
    return _apply(quat_to_dcm_1, _many_quat_to_dcm, q, (4,), "q")


def dcm_to_quat(c):
    """Unit quaternion(s), scalar part ≥ 0, of DCM(s): (3, 3) → (4,), (N, 3, 3) → (N, 4)."""
    return _apply(dcm_to_quat_1, _many_dcm_to_quat, c, (3, 3), "C")


def euler_to_dcm(rpy):
    """C_nb from roll, pitch, yaw (rad): (3,) → (3, 3), (N, 3) → (N, 3, 3)."""
    return _apply(euler_to_dcm_1, _many_euler_to_dcm, rpy, (3,), "rpy")


def dcm_to_euler(c):
    """Roll, pitch, yaw (rad) of C_nb: (3, 3) → (3,), (N, 3, 3) → (N, 3)."""
    return _apply(dcm_to_euler_1, _many_dcm_to_euler, c, (3, 3), "C")


def euler_to_quat(rpy):
    """q_nb from roll, pitch, yaw (rad)."""
    return dcm_to_quat(euler_to_dcm(rpy))


def quat_to_euler(q):
    """Roll, pitch, yaw (rad) of q_nb."""
    return dcm_to_euler(quat_to_dcm(q))


def small_angle_error(q_est, q_true):
    """Attitude error of an estimate, resolved in n (rad): (4,)|(N, 4) → (3,)|(N, 3).

    Returns ψ with ``C_nb_est = exp([ψ×]) C_nb_true``, i.e. the rotation vector of
    ``q_est ⊗ q_true*``. For small errors ψ_N, ψ_E are the tilts and ψ_D is the
    heading error (positive = estimated heading too large, sign as yaw).
    """
    return quat_to_rotvec(quat_mult(q_est, quat_conj(q_true)))
