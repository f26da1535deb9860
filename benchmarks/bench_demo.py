"""Wall time of `insthermal demo` (cold: JIT compile included; warm: numba cache filled) and a 24 h scenario.

Targets (issue #5): demo ≤ 20 s warm on this 2-core machine; a 24 h scenario ≤ 60 s and ≤ 3 GB peak.
Each figure is measured in a fresh process; the cold run gets an empty numba cache.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile

SCENARIO_24H = """
[run]
duration_s = 86400.0
imu_rate_hz = 100.0
seed = 1
[site]
latitude_deg = 40.0
[trajectory]
kind = "static"
[imu]
grade = "navigation"
[thermal]
profile = "chamber"
ambient_c = 20.0
[calibration]
duration_s = 28800.0
profile = "chamber"
ambient_c = 20.0
[aiding]
kind = "zupt"
rate_hz = 1.0
[compensation]
variants = ["none", "rbf+ekf"]
"""


def timed(cmd, env, cwd):
    code = ("import resource, subprocess, sys, time; t = time.perf_counter();"
            f"r = subprocess.run({cmd!r}, stdout=subprocess.DEVNULL); w = time.perf_counter() - t;"
            "m = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024**2;"
            "print(w, m, r.returncode)")
    out = subprocess.run([sys.executable, "-c", code], env=env, cwd=cwd, capture_output=True, text=True, check=True)
    w, m, rc = out.stdout.split()
    if rc != "0":
        raise RuntimeError(f"{cmd} failed with {rc}")
    return float(w), float(m)


def main():
    exe = os.path.join(os.path.dirname(sys.executable), "insthermal")
    with tempfile.TemporaryDirectory() as d:
        env = dict(os.environ, NUMBA_CACHE_DIR=os.path.join(d, "numba"))
        cold, _ = timed([exe, "demo", "--no-progress", "-o", os.path.join(d, "out1")], env, d)
        warm, mem = timed([exe, "demo", "--no-progress", "-o", os.path.join(d, "out2")], env, d)
        print(f"insthermal demo: cold {cold:.1f} s (JIT compile included), warm {warm:.1f} s (target ≤ 20 s), "
              f"peak RSS {mem:.2f} GB; cold/warm = {cold / warm:.1f}×")
        scn = os.path.join(d, "day.toml")
        with open(scn, "w") as fh:
            fh.write(SCENARIO_24H)
        w24, m24 = timed([exe, "simulate", scn, "--no-progress", "-o", os.path.join(d, "out3")], env, d)
        print(f"24 h scenario (100 Hz, 8.64 M IMU steps, chamber cycle, 8 h calibration, variants none + rbf+ekf): "
              f"{w24:.1f} s (target ≤ 60 s), peak RSS {m24:.2f} GB (target ≤ 3 GB)")


if __name__ == "__main__":
    main()
