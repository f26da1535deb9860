"""Monte Carlo consistency of the navigator, the long version of ``tests/test_consistency.py`` (issue #10).

20 seeds × 1 h of the land vehicle with GNSS position + velocity (10 Hz IMU, 1 h bench run), ``rbf+ekf``:
per epoch the ANEES of the attitude and residual-bias blocks against the two-sided 95 % band of
χ²(3·20)/20, and the bias error split into its mean over the seeds and the spread about that mean.

Every seed draws its own noise, turn-on biases, scale factors and misalignments, but the thermal law, the
trajectory and the temperature history are the same in all of them: the model's thermal misfit is one
deterministic error repeated 20 times, which no average over seeds removes. The run with the thermal law
switched off (``imu.thermal = false``) shows the filter on errors that are random across seeds.

Run: ``python benchmarks/mc_consistency.py [--runs 20] [--duration 3600]``.
"""

import argparse
import time
import warnings

import numpy as np
from scipy.stats import chi2

from insthermal.units import DPH_TO_RPS
from sim.closedloop import judge
from sim.scenario import SCENARIO_DIR, load_scenario, parse_scenario, run_scenario, with_overrides


def campaign(runs, duration_s, over=()):
    base = load_scenario(SCENARIO_DIR / "land_vehicle_gnss.toml").shortened(duration_s=duration_s,
                                                                           calibration_s=3600.0, imu_rate_hz=10.0)
    if over:
        base = with_overrides(base, list(over))
    cfg = {k: dict(v) for k, v in base.cfg.items()}
    cfg["compensation"]["variants"] = ["rbf+ekf"]
    base = parse_scenario(cfg, base.name)
    na, nb, eb_all = [], [], []
    for seed in range(runs):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            res = run_scenario(base.with_seed(100 + seed))
        nav = res.variants["rbf+ekf"].solution
        j = judge(nav, res.records["trajectory"], res.records["truth"])
        ea, eb = j.att_err, j.gyro_bias_est - j.gyro_bias_true
        na.append(np.einsum("ki,kij,kj->k", ea, np.linalg.inv(nav.P_att), ea))
        nb.append(np.einsum("ki,kij,kj->k", eb, np.linalg.inv(nav.P_gyro_bias), eb))
        eb_all.append(eb / DPH_TO_RPS)
    return np.mean(na, axis=0), np.mean(nb, axis=0), np.array(eb_all)


def report(label, runs, anees_a, anees_b, eb):
    lo, hi = chi2.ppf([0.025, 0.975], 3 * runs) / runs
    print(f"{label}  (band {lo:.2f}–{hi:.2f})")
    for name, a in (("attitude", anees_a), ("gyro bias", anees_b)):
        print(f"  ANEES {name:<9} mean {a.mean():5.2f}   in band {np.mean((a > lo) & (a < hi)):4.0%}   "
              f"above {np.mean(a >= hi):4.0%}   below {np.mean(a <= lo):4.0%}")
    common = np.sqrt(np.mean(eb.mean(axis=0) ** 2, axis=0))
    spread = np.sqrt(np.mean(eb.std(axis=0, ddof=1) ** 2, axis=0))
    print("  bias error over the run, deg/h: common to all seeds x/y/z", np.round(common, 4),
          "  spread about it", np.round(spread, 4))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=20)
    ap.add_argument("--duration", type=float, default=3600.0)
    a = ap.parse_args()
    for label, over in (("full error model (noise, scale factor, misalignment, thermal)", ()),
                        ("thermal law off (imu.thermal = false)", ("imu.thermal=false",))):
        t0 = time.perf_counter()
        r = campaign(a.runs, a.duration, over)
        report(label, a.runs, *r)
        print(f"  {a.runs} runs in {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
