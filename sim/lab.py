"""Synthetic lab records: a static IMU on a bench through a thermal profile.

This is the stand-in for the paper's data: a FOG triad at rest (measuring earth
rate plus its errors) at ``rate_hz`` with the temperature sensor at 1 Hz, held
between its updates as a real logger writes it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from insthermal import earth
from insthermal.records import ThermalRecord
from insthermal.rotation import euler_to_dcm
from insthermal.units import DEG
from sim.imu import ImuErrorModel, ImuErrorTruth, ImuSpec, get_preset
from sim.thermal import ThermalParams, ThermalProfile, ThermalSolution, sensor_reading, simulate_thermal

__all__ = ["LabRecord", "static_earth_rate_b", "synthetic_record"]


@dataclass(frozen=True)
class LabRecord:
    """A synthetic record with its truth.

    Attributes
    ----------
    record : ThermalRecord
        What a logger writes: time, held 1 Hz temperature reading, gyro (rad/s).
    truth : ImuErrorTruth
        Error truth at the gyro rate.
    thermal : ThermalSolution
        Thermal truth at 1 Hz.
    earth_rate_b : ndarray, shape (3,)
        True rate of the static unit (earth rate in body), rad/s.
    """

    record: ThermalRecord
    truth: ImuErrorTruth
    thermal: ThermalSolution
    earth_rate_b: np.ndarray


def static_earth_rate_b(lat_deg, rpy_deg):
    """Earth rate sensed by a static unit, body frame (rad/s), shape (3,)."""
    C_nb = euler_to_dcm(np.asarray(rpy_deg, dtype=float) * DEG)
    return C_nb.T @ earth.omega_ie_n(lat_deg * DEG)


def synthetic_record(profile="warmup", ambient_c=20.0, duration_s=7200.0, rate_hz=100.0, grade="navigation",
                     seed=0, lat_deg=40.0, rpy_deg=(0.0, 0.0, 0.0), noise=True, thermal=True,
                     thermal_params=None, name=None, imu_kw=None):
    """Generate a static thermal record.

    Parameters
    ----------
    profile : {'warmup', 'chamber', 'constant'} or ThermalProfile
    ambient_c : float
        Ambient, °C (ignored when ``profile`` is a ThermalProfile).
    duration_s, rate_hz : float
        Length (s) and gyro rate (Hz), both > 0.
    grade : {'navigation', 'tactical', 'paper'} or ImuSpec
    seed : int
    lat_deg : float
    rpy_deg : sequence of 3 floats
        Attitude of the unit on the bench.
    noise, thermal : bool
        Switch random / thermal errors.
    thermal_params : ThermalParams, optional
    name : str, optional
    imu_kw : dict, optional
        More :class:`sim.imu.ImuErrorModel` options (deterministic biases, scale factors).

    Returns
    -------
    LabRecord
    """
    if not (np.isfinite(rate_hz) and rate_hz > 0):
        raise ValueError(f"`rate_hz` must be positive, got {rate_hz!r}")
    if not (np.isfinite(duration_s) and duration_s > 0):
        raise ValueError(f"`duration_s` must be positive, got {duration_s!r}")
    prof = profile if isinstance(profile, ThermalProfile) else ThermalProfile(profile, ambient_c)
    tp = thermal_params or ThermalParams()
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 17]))
    sol = simulate_thermal(prof, duration_s, tp)
    dt = 1.0 / rate_hz
    n = int(round(duration_s * rate_hz))
    t = np.arange(n) * dt
    w_b = static_earth_rate_b(lat_deg, rpy_deg)
    C_nb = euler_to_dcm(np.asarray(rpy_deg, dtype=float) * DEG)
    f_b = C_nb.T @ np.array([0.0, 0.0, -earth.gravity(lat_deg * DEG, 0.0)])
    spec = grade if isinstance(grade, ImuSpec) else get_preset(grade)
    imu = ImuErrorModel(spec, seed=seed, noise=noise, thermal=thermal, **(imu_kw or {}))
    # time stamps mark the end of each interval; thermal inputs taken at mid-interval
    dth, _, truth = imu.corrupt(np.tile(w_b * dt, (n, 1)), np.tile(f_b * dt, (n, 1)), dt,
                                sol.at(t + dt / 2))
    t_T, T = sensor_reading(sol, tp, rng if noise else None)
    # the logger holds the last temperature update
    idx = np.clip(np.searchsorted(t_T, t + dt, side="right") - 1, 0, t_T.size - 1)
    rec = ThermalRecord(t + dt, T[idx], dth / dt, name=name or f"{prof.kind}-{ambient_c:g}C-seed{seed}")
    return LabRecord(record=rec, truth=truth, thermal=sol, earth_rate_b=w_b)
