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
            "from insthermal.strapdown import mechanize; tr=tj.static(1,100,40.0); d=tr.increments();"
            "mechanize(tr.initial_state(),*d,tr.dt); print(time.perf_counter()-t)")
    with tempfile.TemporaryDirectory() as d:
        env = dict(os.environ, NUMBA_CACHE_DIR=d)
        out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    return float(out.stdout.strip())


def plain_python_seconds_per_hour(kind, seconds=60):
    """The same kernel with numba disabled (NUMBA_DISABLE_JIT=1): a plain Python loop, scaled to 1 h."""
    code = (
        "import time; from sim import trajectory as tj; from insthermal.strapdown import mechanize;"
        f"tr = tj.static({seconds}, 100, 40.0) if '{kind}' == 'static' else "
        f"tj.manoeuvre(tj.LAND_VEHICLE, {seconds}, 100, 40.0, heading_deg=30);"
        "d = tr.increments(); t = time.perf_counter(); mechanize(tr.initial_state(), *d, tr.dt, store_every=100);"
        "print(time.perf_counter() - t)"
    )
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    return float(out.stdout.strip()) * 3600.0 / seconds


def numpy_loop(state, dth, dv, dt):
    """The same algorithm written the usual numpy way: one step at a time with small arrays."""
    from insthermal.earth import E2, OMEGA_IE, A
    from insthermal.earth import gravity as _g

    grav = _g.py_func
    lat, lon, h = state[0], state[1], state[2]
    v, q = state[3:6].copy(), state[6:10].copy()
    pth, pdv = np.zeros(3), np.zeros(3)

    def qmul(a, b):
        return np.array([a[0] * b[0] - a[1:] @ b[1:], *(a[0] * b[1:] + b[0] * a[1:] + np.cross(a[1:], b[1:]))])

    def rv2q(p):
        a = np.linalg.norm(p)
        return np.r_[1.0, 0.5 * p] if a < 1e-12 else np.r_[np.cos(a / 2), np.sin(a / 2) / a * p]

    def radii(la):
        d = 1 - E2 * np.sin(la) ** 2
        return A * (1 - E2) / d**1.5, A / np.sqrt(d)

    for k in range(dth.shape[0]):
        th, u = dth[k], dv[k]
        phi = th + np.cross(pth, th) / 12
        u = u + 0.5 * np.cross(th, u) + (np.cross(pth, u) + np.cross(pdv, th)) / 12
        rn, re = radii(lat)
        wie = OMEGA_IE * np.array([np.cos(lat), 0.0, -np.sin(lat)])
        wen = np.array([v[1] / (re + h), -v[0] / (rn + h), -v[1] * np.tan(lat) / (re + h)])
        z = (wie + wen) * dt
        w, x, y, zq = q
        C = np.array([[w*w + x*x - y*y - zq*zq, 2*(x*y - w*zq), 2*(x*zq + w*y)],
                      [2*(x*y + w*zq), w*w - x*x + y*y - zq*zq, 2*(y*zq - w*x)],
                      [2*(x*zq - w*y), 2*(y*zq + w*x), w*w - x*x - y*y + zq*zq]])
        f = C @ u
        v1 = v + f - 0.5 * np.cross(z, f) + (np.array([0, 0, grav(lat, h)]) - np.cross(2 * wie + wen, v)) * dt
        q = qmul(qmul(rv2q(-z), q), rv2q(phi))
        q /= np.linalg.norm(q)
        h1 = h - 0.5 * (v[2] + v1[2]) * dt
        lat1 = lat + 0.5 * dt * (v[0] / (rn + h) + v1[0] / (rn + h1))
        rn1, re1 = radii(lat1)
        lon += 0.5 * dt * (v[1] / ((re + h) * np.cos(lat)) + v1[1] / ((re1 + h1) * np.cos(lat1)))
        lat, h, v, pth, pdv = lat1, h1, v1, th, dv[k]
    return lat, lon, h, v, q


def main():
    from insthermal.strapdown import mechanize
    from sim import trajectory as tj
    from sim.imu import ImuErrorModel, get_preset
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
        t_py = plain_python_seconds_per_hour(name)
        n = 6000
        t0 = time.perf_counter()
        numpy_loop(tr.initial_state().to_array(), dth[:n], dv[:n], tr.dt)
        t_np = (time.perf_counter() - t0) * dth.shape[0] / n
        print(f"{name:>9}: 1 h at 100 Hz in {t_fast:.3f} s (target ≤ 0.05 s); plain-numpy loop ≈ {t_np:.1f} s "
              f"→ ratio {t_np / t_fast:.0f}× (target ≥ 300×); the numba kernel run as scalar Python "
              f"≈ {t_py:.1f} s → {t_py / t_fast:.0f}×")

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
