"""The filter epoch's cost (issue #23): the compiled engine against filterpy's, same jobs, same run.

Jobs (warm: numba compiled first, best of three):

1. 1 h of 100 Hz IMU on a land vehicle with 1 Hz GNSS position + velocity, 15 states (target ≤ 0.25 s);
2. 1 h static with ZUPTs at 1 Hz and at 100 Hz (target: 100 Hz ≤ 8 × 1 Hz);
3. ``--day``: 24 h at 100 Hz with 10 Hz GNSS, 24 states (targets ≤ 60 s and ≤ 2 GB without the smoother; run in a
   child process for its peak memory).

Each job is run with ``NavConfig(engine="compiled")`` and ``engine="filterpy"`` (the engine of record, the baseline
measured in the same run); the bare mechanization of the same record is printed beside the first.

Run: ``python benchmarks/bench_epochs.py [--day]``.
"""

from __future__ import annotations

import dataclasses
import subprocess
import sys
import time
import warnings

from insthermal.navigate import NavConfig, navigate
from sim import trajectory as tj
from sim.closedloop import initial_rpy, make_aiding, make_imu_record
from sim.imu import ImuErrorModel, get_preset
from sim.thermal import ThermalProfile, sensor_reading, simulate_thermal


def _job(kind, dur, rate_hz=100, aid_rate=1.0, states=15, seed=1):
    traj = (tj.static(dur, rate_hz, 40.0) if kind == "zupt" else
            tj.manoeuvre(tj.LAND_VEHICLE, dur, rate_hz, 40.0, heading_deg=30))
    sol = simulate_thermal(ThermalProfile("warmup", 20.0), dur + 2)
    rec, truth = make_imu_record(traj, ImuErrorModel(get_preset("navigation"), seed=seed), sol, sensor_reading(sol),
                                 int(round(rate_hz / aid_rate)))
    aids = make_aiding(traj, truth, "zupt" if kind == "zupt" else "gnss", 0.01 if kind == "zupt" else 0.5, seed + 2,
                       velocity_sigma=0.05)
    from insthermal.ekf import EKFConfig

    rot = states == 24
    cfg = NavConfig(init_llh=(float(traj.lat[0]), float(traj.lon[0]), float(traj.h[0])),
                    init_rpy=tuple(initial_rpy(traj)), output_interval_s=1.0,
                    ekf=EKFConfig(scale_factor_states=rot, misalignment_states=rot))
    return traj, rec, aids, cfg


def _best(rec, aids, cfg, n=3):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        navigate(rec, aids, None, cfg)  # warm-up (numba)
        out = []
        for _ in range(n):
            t0 = time.perf_counter()
            navigate(rec, aids, None, cfg)
            out.append(time.perf_counter() - t0)
    return min(out)


def gnss_hour():
    traj, rec, aids, cfg = _job("gnss", 3600.0)
    fast = _best(rec, aids, cfg)
    slow = _best(rec, aids, dataclasses.replace(cfg, engine="filterpy"))
    from bench_navigate import bare_mechanization_s

    mech = bare_mechanization_s(traj, rec)
    print(f"1 h, 100 Hz IMU, 1 Hz GNSS position + velocity (7,200 updates, 3,600 propagations), 15 states: compiled "
          f"{fast:.3f} s (target ≤ 0.25 s), filterpy {slow:.3f} s: {slow / fast:.1f}× faster; bare mechanization of "
          f"the record {mech:.3f} s", flush=True)


def zupt_hour():
    res = {}
    for rate in (1.0, 100.0):
        _, rec, aids, cfg = _job("zupt", 3600.0, aid_rate=rate)
        res[rate] = _best(rec, aids, cfg, n=1 if rate > 10 else 3)
    print(f"1 h static, 100 Hz IMU, ZUPT at 1 Hz: {res[1.0]:.3f} s; at 100 Hz (360,000 updates): {res[100.0]:.2f} s, "
          f"{res[100.0] / res[1.0]:.0f}× the 1 Hz run (target ≤ 8×)", flush=True)


_MAKE_DAY = ("import numpy as np; from benchmarks.bench_epochs import _job;"
             "traj, rec, aids, cfg = _job('gnss', 86400.0, aid_rate=10.0, states=24);"
             "p, v = aids; np.savez({path!r}, t=rec.t_s, dth=rec.dtheta, dv=rec.dv, temp=rec.temp_c, dt=rec.dt,"
             "pt=p.t_s, llh=p.llh, ps=p.sigma_m, vt=v.t_s, vn=v.v_n, vs=v.sigma_mps,"
             "init=np.r_[cfg.init_llh, cfg.init_rpy])")
_RUN_DAY = ("import time, warnings; import numpy as np; from insthermal.navigate import NavConfig, navigate;"
            "from insthermal.records import NavRecord; from insthermal.aiding import PositionFixes, VelocityFixes;"
            "from insthermal.ekf import EKFConfig;"
            "d = np.load({path!r}); rec = NavRecord(d['t'], d['dth'], d['dv'], d['temp'], float(d['dt']));"
            "aids = [PositionFixes(d['pt'], d['llh'], d['ps']), VelocityFixes(d['vt'], d['vn'], d['vs'])];"
            "i = d['init']; cfg = NavConfig(init_llh=tuple(i[:3]), init_rpy=tuple(i[3:]), engine={engine!r},"
            "ekf=EKFConfig(scale_factor_states=True, misalignment_states=True)); del d;"
            "warnings.simplefilter('ignore'); t = time.perf_counter(); sol = navigate(rec, aids, None, cfg);"
            "w = time.perf_counter() - t;"
            "hwm = [int(x.split()[1]) for x in open('/proc/self/status') if x.startswith('VmHWM')][0];"
            "print(w, hwm / 1024, rec.dtheta.nbytes * 2 / 1024**2)")


def gnss_day():
    import os
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "day.npz")
        env = dict(os.environ, PYTHONPATH=os.pathsep.join([os.getcwd(), os.environ.get("PYTHONPATH", "")]))
        subprocess.run([sys.executable, "-c", _MAKE_DAY.format(path=path)], check=True, env=env)
        w, mb, rec_mb = subprocess.run([sys.executable, "-c", _RUN_DAY.format(path=path, engine="compiled")],
                                       capture_output=True, text=True, check=True, env=env).stdout.split()[-3:]
    print(f"24 h, 100 Hz IMU, 10 Hz GNSS position + velocity (1.73 M updates), 24 states, no smoother: compiled "
          f"{float(w):.1f} s (target ≤ 60 s), peak RSS of the navigating process {float(mb):.0f} MB (target ≤ 2 GB; "
          f"the record's increments alone {float(rec_mb):.0f} MB)")


if __name__ == "__main__":
    gnss_hour()
    zupt_hour()
    if "--day" in sys.argv:
        gnss_day()
