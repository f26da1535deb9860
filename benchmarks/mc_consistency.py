"""Monte Carlo consistency of the navigator, the long version of ``tests/test_consistency.py`` (issue #10).

20 seeds × 1 h of the land vehicle with GNSS position + velocity (10 Hz IMU, 1 h bench run), ``rbf+ekf``:
per epoch the ANEES of the attitude and residual-bias blocks against the two-sided 95 % band of
χ²(3·20)/20, and the bias error split into its mean over the seeds and the spread about that mean.

Every seed draws its own noise, turn-on biases, scale factors and misalignments, but the thermal law, the
trajectory and the temperature history are the same in all of them: the model's thermal misfit is one
deterministic error repeated 20 times, which no average over seeds removes. The run with the thermal law
switched off (``imu.thermal = false``) shows the filter on errors that are random across seeds.

Run: ``python benchmarks/mc_consistency.py [--runs 20] [--duration 3600] [--tuning scenario|specification]``
(``scenario``, the simulator's reference rules, gives the figures on the consistency page's analysis).
"""

import argparse
import time
import warnings

import numpy as np
from scipy.stats import chi2

from sim.campaign import nees_campaign


def campaign(runs, duration_s, over=()):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = nees_campaign("land_vehicle_gnss.toml", "rbf+ekf", duration_s, 10.0, 3600.0, over=over, runs=runs)
    return r["nees_attitude"].mean(axis=0), r["nees_gyro_bias"].mean(axis=0), r["gyro_bias_error_dph"]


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
    ap.add_argument("--tuning", choices=("scenario", "specification"), default="scenario",
                    help="the filter's tuning (ekf.tuning): the reference rules the page's analysis used, or the "
                         "default a user's path has")
    a = ap.parse_args()
    for label, over in (("full error model (noise, scale factor, misalignment, thermal)", ()),
                        ("thermal law off (imu.thermal = false)", ("imu.thermal=false",))):
        t0 = time.perf_counter()
        r = campaign(a.runs, a.duration, tuple(over) + (f"ekf.tuning={a.tuning}",))
        report(label, a.runs, *r)
        print(f"  {a.runs} runs in {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
