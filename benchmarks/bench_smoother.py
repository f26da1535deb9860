"""Memory and time of the RTS smoother on a field run: in memory against spilled to temporary files.

One hour of the land vehicle at 100 Hz with GNSS fixes at 10 Hz (36 000 filter epochs, 24 states: the
smoother stores 3 × 36 000 × 24² doubles = 0.50 GB). Each case runs in its own process, which reports its
peak anonymous memory (RssAnon, sampled: what the kernel cannot page out — the mapped file's pages count in
RSS while resident but are written back and dropped under pressure) and its peak RSS: the filter without the
smoother (the baseline, same run), with the smoother in memory, and spilled to memory-mapped temporary files
(``NavConfig.smoother_memory_gb`` below the need). Target: spilled, within 1.2× the baseline's anonymous memory
whatever the run's length.

Run: ``python benchmarks/bench_smoother.py``
"""

import json
import subprocess
import sys

CHILD = r"""
import json, resource, sys, threading, time, warnings
warnings.simplefilter("ignore")

peak_anon = [0.0]


def watch():
    # anonymous memory (what the kernel cannot page out to a file), sampled: the peak of /proc/self RssAnon
    while True:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("RssAnon:"):
                    peak_anon[0] = max(peak_anon[0], float(line.split()[1]) / 1024)
        time.sleep(0.02)


threading.Thread(target=watch, daemon=True).start()
from sim import scenario as sc
from sim.scenario import SCENARIO_DIR, load_scenario, with_overrides
from insthermal.navigate import navigate

mode = sys.argv[1]
scn = with_overrides(load_scenario(SCENARIO_DIR / "land_vehicle_gnss.toml"), ["aiding.rate_hz=10.0"])
spec, tp = sc.imu_spec(scn), sc.thermal_params(scn)
m = sc.calibrate(scn.shortened(calibration_s=3600.0))[0]["rbf"]
traj, sol, reading, record, truth, aids, init = sc._world(scn, spec, tp, 7)
del traj, sol, truth
cfg = sc.variant_config(scn, spec, "rbf+ekf", m, init, smooth=mode != "none",
                        smoother_memory_gb=0.05 if mode == "spill" else 2.0)
base = peak_anon[0]
t0 = time.perf_counter()
nav = navigate(record, aids, m, cfg)
el = time.perf_counter() - t0
time.sleep(0.05)
print(json.dumps({"peak_mb": peak_anon[0], "rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                  "before_mb": base,
                  "s": el, "epochs": len(nav), "spill_gb": nav.info.get("smoother_spill_gb")}))
"""


def run(mode):
    r = subprocess.run([sys.executable, "-c", CHILD, mode], capture_output=True, text=True, check=True)
    return json.loads(r.stdout.strip().splitlines()[-1])


def main():
    res = {mode: run(mode) for mode in ("none", "memory", "spill")}
    b = res["none"]
    print(f"land vehicle 1 h at 100 Hz, GNSS at 10 Hz: {b['epochs']} epochs, 24 states")
    for mode, label in (("none", "filter, no smoother (baseline)"), ("memory", "smoother in memory"),
                        ("spill", "smoother spilled to temporary files")):
        r = res[mode]
        grow = r["peak_mb"] - r["before_mb"]
        print(f"  {label:<38} peak anonymous memory {r['peak_mb']:5.0f} MB (+{grow:4.0f} MB in navigate; peak RSS "
              f"with file pages {r['rss_mb']:4.0f} MB), {r['s']:5.1f} s"
              + ("" if mode == "none" else f"; ×{r['peak_mb'] / b['peak_mb']:.2f} the baseline's memory, "
                                           f"×{r['s'] / b['s']:.2f} its time"))
    print(f"  stored by the smoother: {res['spill']['spill_gb']:.2f} GB (3 × epochs × n² doubles)")


if __name__ == "__main__":
    main()
