"""The navigator's speed and the record reader's speed and memory (issue #9).

Targets: ``navigate`` on 1 h of 100 Hz IMU with 1 Hz aiding, arrays in memory, warm: ≤ 0.6 s;
reading that record from CSV: ≤ 1 s with peak memory ≤ 3 × the file size. Baselines measured
in the same run: the bare mechanization over the same record (what the filter adds on top), and
the standard library's ``csv`` reader (the reader used before) on the same file.
With ``--big``: a 1 kHz × 2 h thermal record fitted and compensated (≤ 30 s, ≤ 2 GB each).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
import warnings

import numpy as np

from insthermal.navigate import NavConfig, NavigationWarning, navigate
from insthermal.records import write_columns_csv
from insthermal.strapdown import _mechanize_kernel
from sim import trajectory as tj
from sim.closedloop import initial_rpy, make_aiding, make_imu_record
from sim.imu import ImuErrorModel, get_preset
from sim.thermal import ThermalProfile, sensor_reading, simulate_thermal

# VmHWM, not ru_maxrss: ru_maxrss of an exec'd child starts at its parent's size at fork
_PEAK = ("import resource, sys, time; {setup}; t = time.perf_counter(); {body}; w = time.perf_counter() - t;"
         "hwm = [int(x.split()[1]) for x in open('/proc/self/status') if x.startswith('VmHWM')][0];"
         "print(w, hwm / 1024)")


def _in_child(body, setup="pass"):
    """Wall time of ``body`` (after ``setup``) and the peak RSS of the child process, MB."""
    out = subprocess.run([sys.executable, "-c", _PEAK.format(body=body, setup=setup)], capture_output=True, text=True,
                         check=True)
    w, m = out.stdout.split()[-2:]
    return float(w), float(m)


def bare_mechanization_s(traj, rec):
    """Wall time of the bare mechanization kernel over a record's increments (warm), s."""
    s = np.zeros(16)
    s[:10] = [traj.lat[0], traj.lon[0], traj.h[0], 0, 0, 0, *traj.q_nb[0]]
    m = int(round(1.0 / rec.dt))
    out, sums = np.empty((len(rec) // m + 1, 10)), np.zeros(12)
    _mechanize_kernel(s.copy(), rec.dtheta, rec.dv, rec.dt, False, m, out, sums)
    t0 = time.perf_counter()
    _mechanize_kernel(s.copy(), rec.dtheta, rec.dv, rec.dt, False, m, out, sums)
    return time.perf_counter() - t0


def main():
    dur = 3600.0
    traj = tj.manoeuvre(tj.LAND_VEHICLE, dur, 100, 40.0, heading_deg=30)
    sol = simulate_thermal(ThermalProfile("warmup", 20.0), dur)
    rec, truth = make_imu_record(traj, ImuErrorModel(get_preset("navigation"), seed=1), sol, sensor_reading(sol), 100)
    aids = make_aiding(traj, truth, "position", 0.5, 3)
    cfg = NavConfig(init_llh=(float(traj.lat[0]), float(traj.lon[0]), float(traj.h[0])),
                    init_rpy=tuple(initial_rpy(traj)))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NavigationWarning)
        navigate(rec, aids, None, cfg)  # JIT warm-up
        best = []
        for _ in range(3):
            t0 = time.perf_counter()
            navigate(rec, aids, None, cfg)
            best.append(time.perf_counter() - t0)
        # the same job tuned as `navigate --imu navigation-fog` is: the instability and the accelerometer temperature
        # coefficients as states of their own (21)
        from insthermal.tuning import nav_config

        scfg = nav_config("navigation-fog", rec, init_llh=cfg.init_llh, init_rpy=cfg.init_rpy)
        navigate(rec, aids, None, scfg)
        best_s = []
        for _ in range(3):
            t0 = time.perf_counter()
            sol = navigate(rec, aids, None, scfg)
            best_s.append(time.perf_counter() - t0)
    nav = min(best)
    mech = bare_mechanization_s(traj, rec)
    print(f"navigate, 1 h of 100 Hz IMU, 1 Hz position fixes, 15-state filter, warm: {nav:.3f} s (target ≤ 0.6 s); "
          f"bare mechanization of the same record {mech:.3f} s; navigate/mechanization = {nav / mech:.0f}×")
    print(f"the same, tuned from --imu navigation-fog ({sol.sigma.shape[1]} states): {min(best_s):.3f} s "
          f"({min(best_s) / nav:.2f}× the 15-state run)")

    with tempfile.TemporaryDirectory() as d:
        p = os.path.join(d, "imu.csv")
        cols = {"time_s": rec.t_s}
        for i, a in enumerate("xyz"):
            cols[f"gyro_{a}"] = rec.omega_ib_b[:, i] * 206264.806
        for i, a in enumerate("xyz"):
            cols[f"accel_{a}"] = rec.f_ib_b[:, i]
        cols["temperature_c"] = rec.temp_c
        write_columns_csv(p, cols)
        size = os.path.getsize(p) / 1024**2
        ours, mem = _in_child(f"r = read_nav_csv({p!r})", "from insthermal.records import read_nav_csv")
        base_body = (f"fh = open({p!r}); rd = csv.reader(fh); next(rd);"
                     "cols = list(zip(*rd)); x = [[float(v) for v in c] for c in cols]")
        old, old_mem = _in_child(base_body, "import csv")
        imp, imp_mem = _in_child("pass", "from insthermal.records import read_nav_csv")
        print(f"read_nav_csv, {size:.0f} MB ({rec.t_s.size} rows × 8 columns): {ours:.2f} s (target ≤ 1 s), peak RSS "
              f"{mem:.0f} MB of which {imp_mem:.0f} MB is the interpreter + numpy ({(mem - imp_mem) / size:.1f}× the "
              f"file; target ≤ 3×); csv.reader + float(): {old:.2f} s, {old_mem:.0f} MB (ratio {old / ours:.1f}× "
              f"slower)")
        if "--big" in sys.argv:
            _big(d)


def _big(d):
    from sim.lab import synthetic_record

    p = os.path.join(d, "big.csv")
    lab = synthetic_record("warmup", 20.0, 7200.0, 1000.0, grade="navigation", seed=1)
    from insthermal.records import write_record_csv

    write_record_csv(p, lab.record)
    size = os.path.getsize(p) / 1024**2
    exe = os.path.join(os.path.dirname(sys.executable), "insthermal")
    m = os.path.join(d, "m.json")
    out = []
    for cmd in (["fit", p, "-o", m], ["compensate", p, "-m", m, "-o", os.path.join(d, "c.csv")]):
        t = time.perf_counter()
        r = subprocess.run(["/usr/bin/time", "-f", "%M", exe] + cmd, capture_output=True, text=True, check=True)
        out.append((time.perf_counter() - t, int(r.stderr.strip().splitlines()[-1]) / 1024))
    print(f"1 kHz × 2 h thermal record ({size:.0f} MB): fit {out[0][0]:.1f} s, {out[0][1]:.0f} MB peak; compensate "
          f"{out[1][0]:.1f} s, {out[1][1]:.0f} MB peak (targets ≤ 30 s, ≤ 2 GB)")


if __name__ == "__main__":
    main()
