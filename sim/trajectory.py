"""Reference trajectories and their exact ideal IMU increments.

A trajectory is truth at every IMU epoch: position, NED velocity and attitude.
Manoeuvres are built from segments (hold, accelerate, turn, climb, pitch/roll
sweeps, smooth rotations for a turntable); position follows the velocity by the
mechanization's own trapezoidal rule, and the ideal increments are the exact
inverse of one mechanization step (:mod:`sim.strapdown`), so that mechanizing
them reproduces the truth to rounding ("zero test").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from insthermal.rotation import euler_to_quat, quat_to_euler
from insthermal.strapdown import NavState
from insthermal.units import DEG
from sim.strapdown import _ideal_increments_kernel, _integrate_position_kernel

__all__ = ["Segment", "Trajectory", "static", "manoeuvre", "LAND_VEHICLE", "TURNTABLE", "SEGMENT_KINDS"]

SEGMENT_KINDS = ("hold", "accelerate", "turn", "climb", "pitch_sweep", "roll_sweep", "rotate")


@dataclass(frozen=True)
class Segment:
    """One manoeuvre segment.

    Attributes
    ----------
    kind : str
        ``hold``; ``accelerate`` (``value`` m/s² along the track); ``turn`` (yaw rate
        ``value`` deg/s); ``climb`` (pitch rises to ``value`` deg and returns,
        sin² profile); ``pitch_sweep``/``roll_sweep`` (sinusoid of amplitude
        ``value`` deg, ``period_s``); ``rotate`` (``value`` deg about ``axis``
        with zero rate at both ends).
    duration_s : float
    value : float
    period_s : float
    axis : {'roll', 'pitch', 'yaw'}
    """

    kind: str
    duration_s: float
    value: float = 0.0
    period_s: float = 10.0
    axis: str = "yaw"

    def __post_init__(self):
        if self.kind not in SEGMENT_KINDS:
            raise ValueError(f"unknown segment kind {self.kind!r}; expected one of {', '.join(SEGMENT_KINDS)}")
        if not (np.isfinite(self.duration_s) and self.duration_s > 0):
            raise ValueError(f"segment `duration_s` must be positive, got {self.duration_s!r}")
        if self.axis not in ("roll", "pitch", "yaw"):
            raise ValueError(f"segment `axis` must be roll, pitch or yaw, got {self.axis!r}")
        if not (np.isfinite(self.period_s) and self.period_s > 0):
            raise ValueError(f"segment `period_s` must be positive, got {self.period_s!r}")


# a land vehicle: accelerate, cruise, turns both ways, a hill, stop — repeated to fill the run
LAND_VEHICLE = (
    Segment("hold", 60.0), Segment("accelerate", 10.0, 1.0), Segment("hold", 60.0),
    Segment("turn", 18.0, 5.0), Segment("hold", 60.0), Segment("climb", 30.0, 3.0),
    Segment("turn", 18.0, -5.0), Segment("hold", 40.0), Segment("turn", 36.0, -5.0),
    Segment("hold", 60.0), Segment("accelerate", 10.0, -1.0), Segment("hold", 60.0),
    Segment("turn", 36.0, 5.0),
)
# a turntable-like sequence (stationary): smooth 90° rotations about each axis and sweeps
TURNTABLE = (
    Segment("hold", 30.0), Segment("rotate", 20.0, 90.0, axis="yaw"), Segment("hold", 30.0),
    Segment("rotate", 20.0, 30.0, axis="roll"), Segment("hold", 30.0), Segment("rotate", 20.0, -30.0, axis="roll"),
    Segment("pitch_sweep", 40.0, 10.0, 20.0), Segment("roll_sweep", 40.0, 10.0, 20.0),
    Segment("rotate", 20.0, -90.0, axis="yaw"),
)


@dataclass(frozen=True)
class Trajectory:
    """Truth at every IMU epoch k = 0..N (SI, radians).

    Attributes
    ----------
    dt : float
        IMU interval, s.
    lat, lon, h : ndarray, shape (N+1,)
    v_n : ndarray, shape (N+1, 3)
    q_nb : ndarray, shape (N+1, 4)
    vertical : {'free', 'hold'}
        Vertical channel convention the truth was integrated with.
    """

    dt: float
    lat: np.ndarray
    lon: np.ndarray
    h: np.ndarray
    v_n: np.ndarray
    q_nb: np.ndarray
    vertical: str = "free"

    def __post_init__(self):
        n = self.lat.shape
        if self.lon.shape != n or self.h.shape != n or self.v_n.shape != n + (3,) or self.q_nb.shape != n + (4,):
            raise ValueError("trajectory arrays must share their first dimension: (N+1,), (N+1, 3), (N+1, 4)")

    @property
    def n_steps(self):
        return self.lat.size - 1

    @property
    def t_s(self):
        return np.arange(self.lat.size) * self.dt

    def rpy(self, idx=None):
        """Roll, pitch, yaw (rad), shape (N+1, 3), or at the epochs ``idx``."""
        return quat_to_euler(self.q_nb if idx is None else self.q_nb[idx])

    def initial_state(self):
        """NavState at epoch 0."""
        return NavState(float(self.lat[0]), float(self.lon[0]), float(self.h[0]), self.v_n[0].copy(),
                        self.q_nb[0].copy(), np.zeros(3), np.zeros(3))

    def increments(self):
        """Ideal (Δθ, Δv), each (N, 3), that the mechanization turns back into this truth."""
        n = self.n_steps
        dth, dv = np.empty((n, 3)), np.empty((n, 3))
        _ideal_increments_kernel(self.lat, self.lon, self.h, self.v_n, self.q_nb, self.dt,
                                 self.vertical == "hold", 0, dth, dv, np.zeros(6))
        return dth, dv

    def iter_increments(self, block_steps):
        """Yield ``(start, Δθ, Δv)`` blocks of at most ``block_steps`` steps (bounded memory for long runs)."""
        if int(block_steps) != block_steps or block_steps < 1:
            raise ValueError(f"`block_steps` must be a positive integer, got {block_steps!r}")
        prev = np.zeros(6)
        for k0 in range(0, self.n_steps, int(block_steps)):
            m = min(int(block_steps), self.n_steps - k0)
            dth, dv = np.empty((m, 3)), np.empty((m, 3))
            _ideal_increments_kernel(self.lat, self.lon, self.h, self.v_n, self.q_nb, self.dt,
                                     self.vertical == "hold", k0, dth, dv, prev)
            yield k0, dth, dv


def _check_common(duration_s, rate_hz, lat_deg):
    if not (np.isfinite(duration_s) and duration_s > 0):
        raise ValueError(f"`duration_s` must be positive, got {duration_s!r}")
    if not (np.isfinite(rate_hz) and rate_hz > 0):
        raise ValueError(f"`rate_hz` must be positive, got {rate_hz!r}")
    if not (np.isfinite(lat_deg) and abs(lat_deg) < 90):
        raise ValueError(f"`latitude_deg` must be within ±90° (exclusive), got {lat_deg!r}")
    return int(round(duration_s * rate_hz)), 1.0 / rate_hz


def static(duration_s, rate_hz, lat_deg, lon_deg=0.0, h_m=0.0, rpy_deg=(0.0, 0.0, 0.0)):
    """A stationary unit.

    Returns
    -------
    Trajectory
        N = duration_s·rate_hz steps. The constant truth is stored as read-only broadcast
        views (no memory per epoch), so a 24 h, 100 Hz static run costs nothing to hold.
    """
    n, dt = _check_common(duration_s, rate_hz, lat_deg)
    q = euler_to_quat(np.asarray(rpy_deg, dtype=float) * DEG)

    def const(v, shape):
        return np.broadcast_to(np.asarray(v, dtype=float), shape)

    return Trajectory(dt, const(lat_deg * DEG, (n + 1,)), const(lon_deg * DEG, (n + 1,)), const(h_m, (n + 1,)),
                      const(np.zeros(3), (n + 1, 3)), const(q, (n + 1, 4)))


def static_increments(rate_hz, lat_deg, h_m=0.0, rpy_deg=(0.0, 0.0, 0.0)):
    """The constant ideal (Δθ, Δv) of a static unit, each (3,).

    For a stationary unit both increments are constant and the coning and sculling
    memory terms vanish, so one inverted step gives every step.
    """
    tr = static(2.0 / rate_hz, rate_hz, lat_deg, 0.0, h_m, rpy_deg)
    dth, dv = tr.increments()
    return dth[0], dv[0]


def manoeuvre(segments, duration_s, rate_hz, lat_deg, lon_deg=0.0, h_m=0.0, heading_deg=0.0, speed_mps=0.0):
    """Truth for a sequence of segments, repeated until ``duration_s``.

    The vehicle moves along its body x axis with the current pitch; roll and
    pitch sweeps and rotations are applied on top.

    Returns
    -------
    Trajectory
    """
    n, dt = _check_common(duration_s, rate_hz, lat_deg)
    segs = list(segments)
    if not segs:
        raise ValueError("`segments` must not be empty")
    t = np.arange(n + 1) * dt
    speed = np.empty(n + 1)
    rpy = np.empty((n + 1, 3))
    u, r0, p0, y0 = float(speed_mps), 0.0, 0.0, heading_deg * DEG
    i, t0 = 0, 0.0
    while i <= n:
        for sg in segs:
            if i > n:
                break
            T = sg.duration_s
            j = min(n + 1, int(np.floor((t0 + T) / dt + 1e-9)) + 1)
            tau = t[i:j] - t0
            sp, ro, pi, ya = np.full(tau.size, u), np.full(tau.size, r0), np.full(tau.size, p0), np.full(tau.size, y0)
            v = sg.value
            if sg.kind == "accelerate":
                sp = u + v * tau
                u = max(0.0, u + v * T)
                sp = np.maximum(sp, 0.0)
            elif sg.kind == "turn":
                ya = y0 + v * DEG * tau
                y0 += v * DEG * T
            elif sg.kind == "climb":
                pi = p0 + v * DEG * np.sin(np.pi * tau / T) ** 2
            elif sg.kind in ("pitch_sweep", "roll_sweep"):
                s = v * DEG * np.sin(2 * np.pi * tau / sg.period_s) * np.sin(np.pi * tau / T) ** 2
                if sg.kind == "pitch_sweep":
                    pi = p0 + s
                else:
                    ro = r0 + s
            elif sg.kind == "rotate":
                prof = v * DEG * (tau / T - np.sin(2 * np.pi * tau / T) / (2 * np.pi))
                if sg.axis == "yaw":
                    ya = y0 + prof
                    y0 += v * DEG
                elif sg.axis == "pitch":
                    pi = p0 + prof
                    p0 += v * DEG
                else:
                    ro = r0 + prof
                    r0 += v * DEG
            speed[i:j], rpy[i:j, 0], rpy[i:j, 1], rpy[i:j, 2] = sp, ro, pi, ya
            i, t0 = j, t0 + T
    cp = np.cos(rpy[:, 1])
    v_n = np.column_stack([speed * cp * np.cos(rpy[:, 2]), speed * cp * np.sin(rpy[:, 2]), -speed * np.sin(rpy[:, 1])])
    lat, lon, h = np.empty(n + 1), np.empty(n + 1), np.empty(n + 1)
    _integrate_position_kernel(lat_deg * DEG, lon_deg * DEG, float(h_m), v_n, dt, False, lat, lon, h)
    return Trajectory(dt, lat, lon, h, v_n, euler_to_quat(rpy))
