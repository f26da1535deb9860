"""How well one field run observes the thermal residual (issue #14): the floor under "≥ 2× the bench".

The land vehicle with GNSS (bench at 20 °C; field run and test run at 25 °C; 20 Hz IMU), per seed, every figure
the std of 60-s means over the test run (as ``drift_reduction`` computes it; a constant level — a run's turn-on
bias — drops out), deg/h per axis:

- what the criteria need: half the bench model's thermal residual ("≥ 2× the bench") and a tenth of the
  uncompensated thermal drift ("≥ 10× against none");
- what one field run gives: the thermal residual left by the recalibrated model;
- the floor: the same field run with the thermal residual taken out of its IMU record, so that the unit is
  exactly what the bench model says (the bench prior is then right) and what is left is how well the turns and
  the fixes observe a bias at all — the recalibrated curve's departure from the bench curve, and the field
  samples' own error (the field data without any prior). A criterion below the curve's floor is out of reach
  for that seed with this weighting; where the samples' error is as large (slow errors, which a fit cannot
  average out: the vertical axis), weighting the field data more does not reach it either.

Run: ``python benchmarks/recal_observability.py [SEED ...]`` (default 3 11 12 14 15; ~10 s a seed).
"""

import sys
import warnings

import numpy as np

from insthermal.metrics import drift_stats
from insthermal.navigate import navigate
from insthermal.recalibrate import field_samples, recalibrate
from insthermal.units import DPH_TO_RPS
from sim import scenario as sc
from sim.scenario import SCENARIO_DIR, load_scenario, with_overrides


def _shape_std(t_s, x):
    """std of the 60-s means of x (K, 3), per axis (its mean, the level, drops out)."""
    return drift_stats(t_s, x, 60.0)["std"]


def main(seeds):
    print("per axis x/y/z, deg/h: std of 60-s means over the test run (the level drops out)")
    print("                                                                  floor (residual removed):")
    print("seed  needs: ½·bench residual  ⅒·none           | recalibrated residual  | curve error         samples' "
          "error")
    above2, above10 = np.zeros(3, dtype=int), np.zeros(3, dtype=int)
    for seed in seeds:
        scn = with_overrides(load_scenario(SCENARIO_DIR / "land_vehicle_gnss.toml").shortened(imu_rate_hz=20),
                             ["thermal.ambient_c=25.0", f"run.seed={seed}"])
        spec, tp = sc.imu_spec(scn), sc.thermal_params(scn)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            bench = sc.calibrate(scn)[0]["rbf"]
            # the test run: what the criteria are measured on
            test = sc._world(scn, spec, tp, seed)
            tt, Tt = test[3].t_s[np.minimum(test[4].idx, len(test[3]) - 1)], test[2]
            T_test = np.interp(tt, *Tt)
            th_test = test[4].gyro_thermal
            # the field run of `calibration.field_runs = 1` (seed + 1000), and its filter configuration
            traj, sol, reading, record, truth, aids, init = sc._world(scn, spec, tp, seed + 1000)
            cfg = sc.variant_config(scn, spec, "rbf+ekf", bench, init, residual_fraction=sc.residual_fraction(scn),
                                    smooth=True)
            t_ep = record.t_s[np.minimum(truth.idx, len(record) - 1)]
            f_rows = bench.predict(record.temp_c)
            fb_test = bench.predict(T_test)
        # the thermal residual per IMU row: the truth's thermal bias (epoch means, smooth) less the bench model
        th_rows = np.column_stack([np.interp(record.t_s, t_ep, truth.gyro_thermal[:, i]) for i in range(3)])
        resid = th_rows - f_rows
        out = []
        for removed in (False, True):
            # removed: the unit is exactly what the bench model says (plus its turn-on, instability and noise)
            rec = (type(record)(**{**record.__dict__, "dtheta": record.dtheta - resid * record.dt}) if removed
                   else record)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                fs = field_samples(navigate(rec, aids, bench, cfg))
                new = recalibrate(bench, fs)
                f_new = new.predict(T_test)
            if removed:
                # the samples themselves against the truth (the field data alone, without the bench prior)
                true_fs = (np.column_stack([np.interp(fs.t_s, t_ep, truth.gyro_bias[:, i]) for i in range(3)])
                           - np.column_stack([np.interp(fs.t_s, record.t_s, resid[:, i]) for i in range(3)]))
                samples = _shape_std(fs.t_s, fs.bias - true_fs) / DPH_TO_RPS
            # as run: what is left of the truth; removed: the truth is the bench curve, so the difference of the
            # two curves is the estimation error alone
            out.append(_shape_std(tt, (th_test if not removed else fb_test) - f_new) / DPH_TO_RPS)
        need2 = 0.5 * _shape_std(tt, th_test - fb_test) / DPH_TO_RPS
        need10 = 0.1 * _shape_std(tt, th_test) / DPH_TO_RPS
        above2 += out[1] > need2
        above10 += out[1] > need10
        f = "/".join
        print(f"{seed:4d}  {f(f'{x:.3f}' for x in need2)}     {f(f'{x:.3f}' for x in need10)}  | "
              f"{f(f'{x:.3f}' for x in out[0])}      | {f(f'{x:.3f}' for x in out[1])}   "
              f"{f(f'{x:.3f}' for x in samples)}", flush=True)
    print(f"seeds whose floor is above ½·bench residual (2× the bench out of reach), x/y/z: "
          f"{'/'.join(map(str, above2))} of {len(seeds)}; above ⅒·none (10× out of reach): "
          f"{'/'.join(map(str, above10))} of {len(seeds)}")


if __name__ == "__main__":
    main([int(a) for a in sys.argv[1:]] or [3, 11, 12, 14, 15])
