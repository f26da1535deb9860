"""Strapdown mechanization speed, against a plain-Python loop of the same algorithm.

Targets (issue #3): ≤ 0.05 s per simulated hour at 100 Hz after JIT warm-up; ≥ 300×
the plain loop; a 24 h, 100 Hz record with the full error model generated and
mechanized in ≤ 30 s and ≤ 3 GB peak memory (stored at 1 Hz).
"""

from __future__ import annotations

import os
import resource
import subprocess
import sys
import tempfile
import time

import numpy as np


def compile_time():
    """One-off compile: import + first call in a fresh process with an empty numba cache."""
    code = ("import time; t=time.perf_counter(); import numpy as np; from sim import trajectory as tj;"
            "from sim.strapdown import mechanize; tr=tj.static(1,100,40.0); d=tr.increments();"
            "mechanize(tr.initial_state(),*d,tr.dt); print(time.perf_counter()-t)")
    with tempfile.TemporaryDirectory() as d:
        env = dict(os.environ, NUMBA_CACHE_DIR=d)
        out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    return float(out.stdout.strip())


def main():
    from sim import trajectory as tj
    from sim.imu import ImuErrorModel, get_preset
    from sim.strapdown import _mechanize_kernel, mechanize
    from sim.thermal import ThermalProfile, simulate_thermal

    print(f"one-off JIT compile (fresh cache, incl. imports): {compile_time():.1f} s")
    for name, tr in (("static", tj.static(3600, 100, 40.0)),
                     ("manoeuvre", tj.manoeuvre(tj.LAND_VEHICLE, 3600, 100, 40.0, heading_deg=30))):
        dth, dv = tr.increments()
        mechanize(tr.initial_state(), dth[:10], dv[:10], tr.dt)
        ts = []
        for _ in range(3):
            t0 = time.perf_counter()
            mechanize(tr.initial_state(), dth, dv, tr.dt, store_every=100)
            ts.append(time.perf_counter() - t0)
        t_fast = min(ts)
        # the same kernel as plain Python (numba's py_func) on 60 s, scaled to 1 h
        n = 6000
        s = tr.initial_state().to_array()
        out, sums = np.empty((n // 100, 10)), np.zeros(12)
        t0 = time.perf_counter()
        _mechanize_kernel.py_func(s, dth[:n], dv[:n], tr.dt, False, 100, out, sums)
        t_py = (time.perf_counter() - t0) * (dth.shape[0] / n)
        print(f"{name:>9}: 1 h at 100 Hz in {t_fast:.3f} s (target ≤ 0.05 s); plain Python loop ≈ {t_py:.1f} s "
              f"→ ratio {t_py / t_fast:.0f}× (target ≥ 300×)")

    # 24 h static, full navigation-grade error model, in 1 h chunks, stored at 1 Hz
    t0 = time.perf_counter()
    rate, hours = 100, 24
    dth0, dv0 = tj.static_increments(rate, 40.0)
    sol = simulate_thermal(ThermalProfile("chamber", 20.0), hours * 3600.0)
    imu = ImuErrorModel(get_preset("navigation"), seed=1)
    state = tj.static(1, rate, 40.0).initial_state()
    n = 3600 * rate
    stored = []
    for h in range(hours):
        t = (h * n + np.arange(n) + 0.5) / rate
        dth, dv, truth = imu.corrupt(np.tile(dth0, (n, 1)), np.tile(dv0, (n, 1)), 1.0 / rate, sol.at(t))
        res = mechanize(state, dth, dv, 1.0 / rate, vertical="hold", store_every=rate)
        state = res.state
        stored.append(res.q_nb)
    wall = time.perf_counter() - t0
    peak_gb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024**2
    print(f"24 h, 100 Hz (8.64 M steps), full error model + mechanization: {wall:.1f} s (target ≤ 30 s), "
          f"peak RSS {peak_gb:.2f} GB (target ≤ 3 GB), {sum(len(q) for q in stored)} epochs stored at 1 Hz")


if __name__ == "__main__":
    main()
