"""insthermal against pyins (github nmayorov/pyins, PyPI ``python-ins``), the best open Python INS, on the same job
in the same run (issue #23).

Jobs, both warm (numba compiled first), best of a few runs:

1. the bare strapdown mechanization of the same 360,000 increments (1 h of a land vehicle at 100 Hz):
   ``pyins.strapdown.Integrator.integrate`` against ``insthermal.strapdown._mechanize_kernel`` (target ≥ 50×);
2. the feedback (closed-loop) filter on the same record with 1 Hz GNSS position and velocity fixes, 15 states:
   ``pyins.filters.run_feedback_filter`` (covariance steps of 1 s) against ``insthermal.navigate.navigate``
   (compiled engine; target ≤ 0.25 s and ≥ 300×).

pyins is not a dependency of the product: ``pip install -e '.[bench]'`` (``make bench`` does). The two filters are
the same kind of filter, not the same filter (pyins's error model and noise are its defaults); the job is.

Run: ``python benchmarks/bench_vs_pyins.py [--filter-runs N]``.
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np


def _record():
    from insthermal.navigate import NavConfig
    from sim import trajectory as tj
    from sim.closedloop import initial_rpy, make_aiding, make_imu_record
    from sim.imu import ImuErrorModel, get_preset
    from sim.thermal import ThermalProfile, sensor_reading, simulate_thermal

    dur = 3600.0
    traj = tj.manoeuvre(tj.LAND_VEHICLE, dur, 100, 40.0, heading_deg=30)
    sol = simulate_thermal(ThermalProfile("warmup", 20.0), dur + 2)
    rec, truth = make_imu_record(traj, ImuErrorModel(get_preset("navigation"), seed=1), sol, sensor_reading(sol), 100)
    aids = make_aiding(traj, truth, "gnss", 0.5, 3, velocity_sigma=0.05)
    rpy = initial_rpy(traj)
    cfg = NavConfig(init_llh=(float(traj.lat[0]), float(traj.lon[0]), float(traj.h[0])), init_rpy=tuple(rpy))
    return traj, rec, aids, cfg, rpy


def _pyins_inputs(traj, rec, aids, rpy):
    import pandas as pd
    from pyins import measurements as pm

    inc = pd.DataFrame({"dt": rec.intervals(), "theta_x": rec.dtheta[:, 0], "theta_y": rec.dtheta[:, 1],
                        "theta_z": rec.dtheta[:, 2], "dv_x": rec.dv[:, 0], "dv_y": rec.dv[:, 1],
                        "dv_z": rec.dv[:, 2]}, index=rec.t_s)
    pva = pd.Series({"lat": np.degrees(traj.lat[0]), "lon": np.degrees(traj.lon[0]), "alt": traj.h[0], "VN": 0.0,
                     "VE": 0.0, "VD": 0.0, "roll": np.degrees(rpy[0]), "pitch": np.degrees(rpy[1]),
                     "heading": np.degrees(rpy[2])}, name=rec.t0_s)
    p, v = aids
    pos = pd.DataFrame({"lat": np.degrees(p.llh[:, 0]), "lon": np.degrees(p.llh[:, 1]), "alt": p.llh[:, 2]},
                       index=p.t_s)
    vel = pd.DataFrame({"VN": v.v_n[:, 0], "VE": v.v_n[:, 1], "VD": v.v_n[:, 2]}, index=v.t_s)
    meas = [pm.Position(pos, float(p.sigma_m[0, 0])), pm.NedVelocity(vel, float(v.sigma_mps[0, 0]))]
    return inc, pva, meas


def _best(f, n):
    out = []
    for _ in range(n):
        t0 = time.perf_counter()
        f()
        out.append(time.perf_counter() - t0)
    return min(out)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--filter-runs", type=int, default=1, help="runs of pyins's filter (about a minute each)")
    a = ap.parse_args()
    try:
        from pyins import filters, strapdown
    except ImportError:
        print("pyins is not installed: pip install -e '.[bench]' (PyPI python-ins)")
        return
    from insthermal.navigate import navigate
    from insthermal.strapdown import _mechanize_kernel

    traj, rec, aids, cfg, rpy = _record()
    inc, pva, meas = _pyins_inputs(traj, rec, aids, rpy)

    def ours_mech():
        s = np.zeros(16)
        s[:10] = [traj.lat[0], traj.lon[0], traj.h[0], 0, 0, 0, *traj.q_nb[0]]
        _mechanize_kernel(s, rec.dtheta, rec.dv, rec.dt, False, 100, np.empty((3601, 10)), np.zeros(12))

    def pyins_mech():
        strapdown.Integrator(pva).integrate(inc)

    ours_mech()
    pyins_mech()
    m_ours, m_pyins = _best(ours_mech, 5), _best(pyins_mech, 3)
    print(f"mechanization of 360,000 increments: insthermal {m_ours:.4f} s, pyins {m_pyins:.3f} s: "
          f"{m_pyins / m_ours:.0f}× (target ≥ 50×)", flush=True)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        navigate(rec, aids, None, cfg)
        f_ours = _best(lambda: navigate(rec, aids, None, cfg), 3)
        short = inc.iloc[:2000]
        filters.run_feedback_filter(pva, 1.0, 0.01, 0.005, 0.05, short, measurements=meas, time_step=1.0)  # JIT
        f_pyins = _best(lambda: filters.run_feedback_filter(pva, 1.0, 0.01, 0.005, 0.05, inc, measurements=meas,
                                                            time_step=1.0), a.filter_runs)
    print(f"1 h, 100 Hz, 1 Hz GNSS position + velocity, feedback filter: insthermal {f_ours:.3f} s (target ≤ 0.25 s), "
          f"pyins {f_pyins:.1f} s: {f_pyins / f_ours:.0f}× (target ≥ 300×)")


if __name__ == "__main__":
    main()
