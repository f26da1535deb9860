"""Closed-loop mechanization + residual-bias EKF speed.

Target (issue #4): 1 h of 100 Hz IMU with 1 Hz aiding in ≤ 1.5 s after JIT warm-up.
Also the per-update cost of the filter alone, against filterpy's raw predict+update
on the same 15-state matrices (the baseline measured in the same run).
"""

from __future__ import annotations

import time

import numpy as np
from filterpy.kalman import ExtendedKalmanFilter

from insthermal.ekf import EKFConfig, ResidualBiasEKF
from sim import trajectory as tj
from sim.closedloop import run_closed_loop
from sim.imu import ImuErrorModel, get_preset
from sim.thermal import ThermalProfile, sensor_reading, simulate_thermal


def main():
    dur = 3600.0
    sol = simulate_thermal(ThermalProfile("warmup", 20.0), dur)
    reading = sensor_reading(sol)
    for name, tr, aiding, sigma in (("static, ZUPT", tj.static(dur, 100, 40.0), "zupt", 0.01),
                                    ("manoeuvre, position fixes",
                                     tj.manoeuvre(tj.LAND_VEHICLE, dur, 100, 40.0, heading_deg=30), "position", 0.5)):
        run_closed_loop(tj.static(10, 100, 40.0), ImuErrorModel(get_preset("navigation"), seed=1), sol, reading,
                        None, EKFConfig(), aiding, 1.0, sigma)  # JIT warm-up
        t0 = time.perf_counter()
        run_closed_loop(tr, ImuErrorModel(get_preset("navigation"), seed=1), sol, reading, None, EKFConfig(),
                        aiding, 1.0, sigma)
        wall = time.perf_counter() - t0
        print(f"{name:>26}: 1 h, 100 Hz IMU, 1 Hz aiding, full error model + mechanization + EKF: "
              f"{wall:.2f} s (target ≤ 1.5 s)")
    f = ResidualBiasEKF()
    C, fn, v = np.eye(3), np.array([0.0, 0.0, -9.8]), np.zeros(3)
    s = np.zeros(16)
    s[0], s[6] = 0.7, 1.0
    n = 3000
    t0 = time.perf_counter()
    for _ in range(n):
        f.propagate(1.0, C, fn, 0.7, 0.0, v)
        f.update_zupt(v + 1e-3, 0.01)
        f.correct(s)
    ours = (time.perf_counter() - t0) / n
    kf = ExtendedKalmanFilter(15, 3)
    H = np.zeros((3, 15))
    H[:, 3:6] = np.eye(3)
    kf.F, kf.Q, kf.R = np.eye(15), np.eye(15) * 1e-9, np.eye(3) * 1e-4
    z = np.full((3, 1), 1e-3)
    t0 = time.perf_counter()
    for _ in range(n):
        kf.predict()
        kf.update(z, lambda x: H, lambda x: H @ x)
    raw = (time.perf_counter() - t0) / n
    print(f"filter cycle (build Φ and Q_d, predict, ZUPT update, NIS, closed-loop correction): {ours * 1e6:.0f} µs; "
          f"filterpy predict+update alone: {raw * 1e6:.0f} µs (ratio {ours / raw:.1f}×)")


if __name__ == "__main__":
    main()
