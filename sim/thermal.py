"""Lumped thermal network of the IMU and its temperature sensor (python-control).

Three nodes: housing (h), fibre coil (c) and the temperature sensor (s), which
sits on the housing and lags it::

    C_h dT_h/dt = (T_amb − T_h)/R_ha + (T_c − T_h)/R_hc + (1 − φ)·P
    C_c dT_c/dt = (T_h − T_c)/R_hc + φ·P
    τ_s dT_s/dt = T_h − T_s

Inputs u = [T_amb (°C), P (W)]. Outputs the coil temperature, the housing
temperature and the sensor node. The sensor *reading* adds 0.01 °C quantisation,
white noise and a 1 Hz update on top of the sensor node.

The parameter values are ASSUMPTIONS (no public source we trust): a 15 W unit
warming 15 °C above ambient with a ~20 min housing time constant, the coil
lagging the housing by minutes. They make the warm-up drift tens of times the
bias instability, which is the problem the paper solves.

The network is simulated at the temperature rate (1 Hz) with the ZOH-discretised
state space (``control.c2d``) and interpolated to the IMU rate; python-control's
``forced_response`` at 100 Hz for hours would be seconds of pure Python.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import control as ct
import numpy as np

__all__ = ["replay_solution",
           "ThermalParams", "ThermalProfile", "ThermalSolution", "thermal_system", "simulate_thermal",
           "sensor_reading", "PROFILES"]

PROFILES = ("warmup", "chamber", "constant")


@dataclass(frozen=True)
class ThermalParams:
    """Thermal network parameters (assumptions, see module docstring).

    Attributes
    ----------
    c_housing_jpk, c_coil_jpk : float
        Heat capacities, J/K.
    r_housing_ambient_kpw, r_housing_coil_kpw : float
        Thermal resistances, K/W.
    power_w : float
        Self-heating power when on, W.
    coil_power_fraction : float
        Fraction of the power dissipated at the coil (source electronics, SLD).
    sensor_tau_s : float
        Sensor lag behind the housing, s.
    sensor_resolution_c, sensor_noise_c : float
        Quantisation step and white-noise σ of the reading, °C.
    sensor_rate_hz : float
        Update rate of the reading (held in between).
    """

    c_housing_jpk: float = 1200.0
    c_coil_jpk: float = 250.0
    r_housing_ambient_kpw: float = 1.0
    r_housing_coil_kpw: float = 1.6
    power_w: float = 15.0
    coil_power_fraction: float = 0.15
    sensor_tau_s: float = 40.0
    sensor_resolution_c: float = 0.01
    sensor_noise_c: float = 0.005
    sensor_rate_hz: float = 1.0

    def __post_init__(self):
        for k in ("c_housing_jpk", "c_coil_jpk", "r_housing_ambient_kpw", "r_housing_coil_kpw",
                  "sensor_tau_s", "sensor_rate_hz"):
            v = getattr(self, k)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"`{k}` must be positive, got {v!r}")
        for k in ("power_w", "sensor_resolution_c", "sensor_noise_c"):
            v = getattr(self, k)
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"`{k}` must be non-negative, got {v!r}")
        if not 0 <= self.coil_power_fraction <= 1:
            raise ValueError(f"`coil_power_fraction` must be in [0, 1], got {self.coil_power_fraction!r}")

    def equilibrium(self, ambient_c, power_w=None):
        """Steady state [T_h, T_c, T_s] (°C) for constant ambient and power."""
        P = self.power_w if power_w is None else power_w
        th = ambient_c + P * self.r_housing_ambient_kpw
        tc = th + self.coil_power_fraction * P * self.r_housing_coil_kpw
        return np.array([th, tc, th])


def thermal_system(p: ThermalParams):
    """Continuous state space (states [T_h, T_c, T_s], inputs [T_amb, P], outputs = states)."""
    ch, cc = p.c_housing_jpk, p.c_coil_jpk
    gha, ghc = 1.0 / p.r_housing_ambient_kpw, 1.0 / p.r_housing_coil_kpw
    phi = p.coil_power_fraction
    A = np.array([
        [-(gha + ghc) / ch, ghc / ch, 0.0],
        [ghc / cc, -ghc / cc, 0.0],
        [1.0 / p.sensor_tau_s, 0.0, -1.0 / p.sensor_tau_s],
    ])
    B = np.array([[gha / ch, (1 - phi) / ch], [0.0, phi / cc], [0.0, 0.0]])
    return ct.ss(A, B, np.eye(3), np.zeros((3, 2)),
                 inputs=["T_amb", "P"], outputs=["T_h", "T_c", "T_s"], states=["T_h", "T_c", "T_s"])


@dataclass(frozen=True)
class ThermalProfile:
    """Ambient and power history.

    Attributes
    ----------
    kind : {'warmup', 'chamber', 'constant'}
        ``warmup``: unit soaked at ambient, power on at t = 0 (the paper's case).
        ``chamber``: unit warm at the start ambient, then ramp/soak cycles between
        ``low_c`` and ``high_c`` at ``ramp_cpm`` with ``soak_s`` soaks.
        ``constant``: at equilibrium at ambient, power on.
    ambient_c : float
        Ambient (start ambient for the chamber).
    low_c, high_c, ramp_cpm, soak_s : float
        Chamber cycle (°C, °C/min, s).
    """

    kind: str = "warmup"
    ambient_c: float = 20.0
    low_c: float = -20.0
    high_c: float = 60.0
    ramp_cpm: float = 1.0
    soak_s: float = 1800.0

    def __post_init__(self):
        if self.kind not in PROFILES:
            raise ValueError(f"thermal `profile` must be one of {PROFILES}, got {self.kind!r}")
        if not np.isfinite(self.ambient_c) or not -60 <= self.ambient_c <= 90:
            raise ValueError(f"`ambient_c` must be within −60…90 °C, got {self.ambient_c!r}")
        if self.kind == "chamber":
            if not self.low_c < self.high_c:
                raise ValueError(f"chamber `low_c` ({self.low_c}) must be below `high_c` ({self.high_c})")
            if not self.ramp_cpm > 0 or not self.soak_s >= 0:
                raise ValueError("chamber `ramp_cpm` must be positive and `soak_s` non-negative")

    def ambient(self, t_s):
        """Ambient temperature (°C) at times ``t_s`` (s), shape (N,)."""
        t = np.asarray(t_s, dtype=float)
        if self.kind != "chamber":
            return np.full(t.shape, float(self.ambient_c))
        r = self.ramp_cpm / 60.0
        # start soak at ambient, ramp to high, soak, ramp to low, soak, back to ambient; repeat
        pts = [self.ambient_c, self.high_c, self.low_c, self.ambient_c]
        tt, vv = [0.0, self.soak_s], [pts[0], pts[0]]
        for a, b in zip(pts[:-1], pts[1:], strict=True):
            tt.append(tt[-1] + abs(b - a) / r)
            vv.append(b)
            tt.append(tt[-1] + self.soak_s)
            vv.append(b)
        period = tt[-1]
        return np.interp(np.mod(t, period), tt, vv)

    def power_on(self):
        """True: the unit is powered from t = 0."""
        return True

    def initial_state(self, p: ThermalParams):
        """[T_h, T_c, T_s] at t = 0 (°C)."""
        if self.kind == "warmup":
            return np.full(3, float(self.ambient_c))
        return p.equilibrium(self.ambient_c)


@dataclass(frozen=True)
class ThermalSolution:
    """Thermal truth at the temperature rate.

    Attributes
    ----------
    t_s : ndarray, shape (K,)
    coil_c, housing_c, sensor_node_c : ndarray, shape (K,)
        °C.
    coil_rate_cps : ndarray, shape (K,)
        dT_c/dt, °C/s (exact, from the state derivative).
    gradient_c : ndarray, shape (K,)
        Housing − coil, °C.
    gradient_rate_cps : ndarray, shape (K,)
        d(T_h − T_c)/dt, °C/s.
    """

    t_s: np.ndarray
    coil_c: np.ndarray
    housing_c: np.ndarray
    sensor_node_c: np.ndarray
    coil_rate_cps: np.ndarray
    gradient_c: np.ndarray
    gradient_rate_cps: np.ndarray
    extras: dict = field(default_factory=dict)

    def __post_init__(self):
        n = self.t_s.shape
        for k in ("coil_c", "housing_c", "sensor_node_c", "coil_rate_cps", "gradient_c", "gradient_rate_cps"):
            if getattr(self, k).shape != n:
                raise ValueError(f"`{k}` must have shape {n}")

    def at(self, t_s):
        """Linear interpolation to other times: dict of (N,) arrays (coil, rate, gradient, gradient rate, and a
        replayed gyro thermal bias if the solution carries one)."""
        out = {k: np.interp(t_s, self.t_s, getattr(self, k))
               for k in ("coil_c", "housing_c", "coil_rate_cps", "gradient_c", "gradient_rate_cps")}
        g = self.extras.get("gyro_thermal_rps")
        if g is not None:
            out["gyro_thermal_rps"] = np.column_stack([np.interp(t_s, self.t_s, g[:, i]) for i in range(3)])
        return out


def replay_solution(record, average_s=10.0):
    """A thermal 'solution' that replays a measured record: its temperature as every node, and its own drift.

    The thermal gyro bias of the simulated unit becomes the record's gyro, ``average_s`` averages with the
    level (earth rate, turn-on bias) removed, as a function of time from the record's start; the
    temperature profile is the record's sensor reading.

    Parameters
    ----------
    record : insthermal.records.ThermalRecord
    average_s : float
        Averaging of the measured gyro (its white noise is not a thermal bias).

    Returns
    -------
    ThermalSolution
        With ``extras['gyro_thermal_rps']`` (K, 3) and ``extras['ambient_c']``.
    """
    from insthermal.records import block_average

    t, T, g = block_average(record.t_s - record.t_s[0], record.temp_c, record.gyro, average_s)
    g = g - g.mean(axis=0)
    rate = np.gradient(T, t) if t.size > 1 else np.zeros_like(T)
    z = np.zeros_like(T)
    return ThermalSolution(t_s=t, coil_c=T, housing_c=T, sensor_node_c=T, coil_rate_cps=rate, gradient_c=z,
                           gradient_rate_cps=z, extras={"ambient_c": T, "gyro_thermal_rps": g})


def simulate_thermal(profile: ThermalProfile, duration_s, params: ThermalParams | None = None, dt_s=1.0):
    """Simulate the thermal network at ``dt_s`` over ``[0, duration_s]``.

    Parameters
    ----------
    profile : ThermalProfile
    duration_s : float
        > 0.
    params : ThermalParams, optional
    dt_s : float
        Simulation step (the temperature rate; 1 s).

    Returns
    -------
    ThermalSolution
    """
    if not (np.isfinite(duration_s) and duration_s > 0):
        raise ValueError(f"`duration_s` must be positive, got {duration_s!r}")
    if not (np.isfinite(dt_s) and dt_s > 0):
        raise ValueError(f"`dt_s` must be positive, got {dt_s!r}")
    p = params or ThermalParams()
    sys_c = thermal_system(p)
    sys_d = ct.c2d(sys_c, dt_s, "zoh")
    n = int(np.floor(duration_s / dt_s + 1e-9)) + 1
    t = np.arange(n) * dt_s
    # ZOH holds the input over each step: sample it at mid-step so ramps are not delayed by dt/2
    u = np.vstack([profile.ambient(t + dt_s / 2), np.full(n, p.power_w if profile.power_on() else 0.0)])
    x0 = profile.initial_state(p)
    resp = ct.forced_response(sys_d, T=t, U=u, X0=x0)
    x = np.asarray(resp.states)  # (3, n)
    u_now = np.vstack([profile.ambient(t), u[1]])
    xdot = sys_c.A @ x + sys_c.B @ u_now
    return ThermalSolution(
        t_s=t, housing_c=x[0], coil_c=x[1], sensor_node_c=x[2], coil_rate_cps=xdot[1],
        gradient_c=x[0] - x[1], gradient_rate_cps=xdot[0] - xdot[1], extras={"ambient_c": u_now[0]},
    )


def sensor_reading(sol: ThermalSolution, params: ThermalParams | None = None, rng=None):
    """Temperature *sensor* reading: sensor node + noise, quantised, at ``sensor_rate_hz``.

    Parameters
    ----------
    sol : ThermalSolution
    params : ThermalParams, optional
    rng : numpy.random.Generator, optional
        Noise source (none without it).

    Returns
    -------
    t_s : ndarray, shape (K,)
        Update times, s.
    temp_c : ndarray, shape (K,)
        Reading, °C.
    """
    p = params or ThermalParams()
    t = np.arange(0.0, sol.t_s[-1] + 1e-9, 1.0 / p.sensor_rate_hz)
    T = np.interp(t, sol.t_s, sol.sensor_node_c)
    if rng is not None and p.sensor_noise_c > 0:
        T = T + p.sensor_noise_c * rng.standard_normal(t.size)
    if p.sensor_resolution_c > 0:
        T = np.round(T / p.sensor_resolution_c) * p.sensor_resolution_c
    return t, T
