"""Fit time of the 3-axis OLS thermal model; ratio against the textbook OLS in the same run.

Targets (issue #2): ≤ 1 s for 86,400 one-second samples with ``ols``; ≥ 20× faster
than the textbook classical-recursion OLS on N = 2,000 with identical centres.
"""

from __future__ import annotations

import time

import numpy as np

from insthermal._textbook import ols_textbook
from insthermal.model import ThermalBiasModel
from insthermal.rbf import gaussian_design, ols_forward_select
from insthermal.records import ThermalRecord
from sim.imu import get_preset
from sim.thermal import ThermalProfile, simulate_thermal


def one_hz_record(duration_s, seed=0, profile="chamber"):
    """A 1 Hz static record: chamber cycle, paper-class thermal law, white noise."""
    sol = simulate_thermal(ThermalProfile(profile, 20.0), duration_s)
    spec = get_preset("paper")
    rng = np.random.default_rng(seed)
    dT = sol.coil_c - spec.t_ref_c
    g = (np.outer(dT, spec.gyro_k1_dph_per_c) + np.outer(dT**2, spec.gyro_k2_dph_per_c2)) * 4.8e-6
    g += 1e-7 * rng.standard_normal(g.shape)
    return ThermalRecord(sol.t_s + 1.0, np.round(sol.sensor_node_c, 2), g)


def best_of(fn, n=3):
    ts = []
    for _ in range(n):
        t0 = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t0)
    return min(ts), out


def main():
    ThermalBiasModel(method="ols", rho=1e-4).fit(one_hz_record(600, profile="warmup"))  # JIT warm-up
    print("3-axis OLS fit (rho=1e-4, max 30 centres, 100 candidates)")
    for n in (7200, 86400):
        rec = one_hz_record(n - 1)
        t, m = best_of(lambda rec=rec: ThermalBiasModel(method="ols", rho=1e-4).fit(rec))
        cent = [net.centers_.shape[0] for net in m.nets_]
        print(f"  N = {n:6d}: {t:.3f} s  (centres {cent}, target ≤ 1 s for 86,400: "
              f"{'met' if n < 86400 or t <= 1.0 else 'NOT met'})")
    rng = np.random.default_rng(1)
    x = np.sort(rng.uniform(-1, 1, 2000))
    y = np.sin(3 * x) + 0.2 * x**2 + 0.01 * rng.standard_normal(x.size)
    P = gaussian_design(x[:, None], x[::10, None], np.full(200, 0.2))
    F = np.ones((x.size, 1))
    t_fast, (s1, _, th1) = best_of(lambda: ols_forward_select(P, y, 1e-5, 12, forced=F), 5)
    t_slow, (s2, _, th2) = best_of(lambda: ols_textbook(P, y, 1e-5, 12, forced=F), 1)
    same = np.array_equal(s1, s2)
    print(f"OLS selection, N = 2000, 200 candidates, {s1.size} centres: fast {t_fast * 1e3:.1f} ms, "
          f"textbook {t_slow * 1e3:.0f} ms, ratio {t_slow / t_fast:.0f}× (target ≥ 20×), "
          f"identical centres: {same}")


if __name__ == "__main__":
    main()
