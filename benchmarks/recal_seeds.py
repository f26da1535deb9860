"""Field recalibration over seeds (issue #14): the land vehicle with GNSS, bench at 20 °C, one field run and
the test run at 25 °C (20 Hz IMU), for several seeds — the test in ``tests/test_recalibrate.py`` is one.

Per seed: thermal drift reduction on the test run with the bench and the recalibrated model, the ratio, and
the free-inertial ``rbf`` and filtered ``rbf+ekf`` yaw RMS; then how many seeds meet "≥ 2× the bench on every
axis" and "≥ 10× against no compensation on every axis". A field run refused by its consistency check (the
NIS monitor false-alarms on ~1 % of runs) is counted as such.

Run: ``python benchmarks/recal_seeds.py [--aid-rate HZ] [SEED ...]`` (default 11 12 14 … 21; GNSS at the
scenario's 1 Hz unless ``--aid-rate``).
"""

import sys
import warnings

import numpy as np

from sim.scenario import SCENARIO_DIR, load_scenario, run_scenario, with_overrides


def main(seeds, aid_rate=None):
    two, ten, refused = [], [], []
    extra = [f"aiding.rate_hz={aid_rate}"] if aid_rate else []
    print("seed  bench x/y/z        recalibrated x/y/z   ratio x/y/z       rbf yaw  rbf+ekf yaw  (arcmin)")
    for seed in seeds:
        scn = with_overrides(load_scenario(SCENARIO_DIR / "land_vehicle_gnss.toml").shortened(imu_rate_hz=20),
                             ["thermal.ambient_c=25.0", f"run.seed={seed}", "calibration.field_runs=1", *extra])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            s = run_scenario(scn).summary()
        if s["rbf"]["field_runs_refused"]:
            refused.append(seed)
            print(f"{seed:4d}  field run refused: {s['rbf']['field_runs_refused'][0][:80]}")
            continue
        b = np.array(list(s["rbf"]["bench_drift_reduction"].values()))
        r = np.array(list(s["rbf"]["drift_reduction"].values()))
        two.append(bool(np.all(r >= 2 * b)))
        ten.append(bool(np.all(r >= 10)))
        yaw = [60 * s[v]["attitude_error_deg"]["yaw"]["rms"] for v in ("rbf", "rbf+ekf")]
        print(f"{seed:4d}  {'/'.join(f'{x:4.1f}' for x in b)}   {'/'.join(f'{x:5.1f}' for x in r)}   "
              f"{'/'.join(f'{x:4.1f}' for x in r / b)}   {yaw[0]:6.2f}   {yaw[1]:6.2f}", flush=True)
    n = len(two)
    print(f"≥ 2× the bench on every axis: {sum(two)} of {n}; ≥ 10× against none on every axis: {sum(ten)} of {n}; "
          f"field runs refused: {len(refused)}")


if __name__ == "__main__":
    args = sys.argv[1:]
    rate = None
    if args[:1] == ["--aid-rate"]:
        rate, args = float(args[1]), args[2:]
    main([int(a) for a in args] or [11, 12, 14, 15, 16, 17, 18, 19, 20, 21], rate)
