"""Consistency of the filter tuned from what a user has: the unit's datasheet and the model file (issue #20).

Each case runs a shipped scenario over seeds with ``ekf.tuning = "specification"`` (the navigator configured by
:func:`insthermal.tuning.nav_config` from the datasheet of the simulated unit, the model file and the record, as
``navigate --imu imu.toml -m MODEL`` does) and, for the same-run ratio, with the scenario's own rules
(``ekf.tuning = "scenario"``, which know the thermal law). Per case: the fraction of epochs with the ANEES of the
attitude and gyro-bias blocks under the upper 95 % bound (one-sided: the thermal misfit is the same
deterministic error in every seed), inside the two-sided band, and RMS(error/σ) per state.

Run: ``python benchmarks/spec_consistency.py [--runs 20] [--cases land0,land5,...] [--first-seed 100]
[--set ekf.initial_attitude=aligned]``.
"""

import argparse
import time
import warnings

import numpy as np
from scipy.stats import chi2

from sim.campaign import nees_campaign

# name → (scenario, variant, duration_s, imu_rate_hz, calibration_s, overrides)
CASES = {
    "land0": ("land_vehicle_gnss.toml", "rbf+ekf", 3600.0, 10.0, 3600.0, ("thermal.ambient_c=20",)),
    "land2": ("land_vehicle_gnss.toml", "rbf+ekf", 3600.0, 10.0, 3600.0, ("thermal.ambient_c=22",)),
    "land5": ("land_vehicle_gnss.toml", "rbf+ekf", 3600.0, 10.0, 3600.0, ("thermal.ambient_c=25",)),
    "land10": ("land_vehicle_gnss.toml", "rbf+ekf", 3600.0, 10.0, 3600.0, ("thermal.ambient_c=30",)),
    "land5-ekf": ("land_vehicle_gnss.toml", "ekf", 3600.0, 10.0, 3600.0, ("thermal.ambient_c=25",)),
    "land-thermal-off": ("land_vehicle_gnss.toml", "rbf+ekf", 3600.0, 10.0, 3600.0, ("imu.thermal=false",)),
    "land-thermal-off-ekf": ("land_vehicle_gnss.toml", "ekf", 3600.0, 10.0, 3600.0, ("imu.thermal=false",)),
    "static": ("static_warmup_zupt.toml", "rbf+ekf", 3600.0, 10.0, 3600.0, ()),
    "static5": ("static_warmup_zupt.toml", "rbf+ekf", 3600.0, 10.0, 3600.0, ("thermal.ambient_c=25",)),
    "nhc": ("land_vehicle_nhc.toml", "rbf+ekf", 3600.0, 10.0, 3600.0, ()),
    "position": ("land_vehicle_position.toml", "rbf+ekf", 3600.0, 10.0, 3600.0, ()),
    "chamber": ("thermal_chamber.toml", "rbf+ekf", 7200.0, 10.0, 14400.0, ()),
    "chamber-tactical": ("thermal_chamber.toml", "rbf+ekf", 7200.0, 10.0, 14400.0, ("imu.grade=tactical",)),
    "land5-tactical": ("land_vehicle_gnss.toml", "rbf+ekf", 3600.0, 10.0, 3600.0,
                       ("thermal.ambient_c=25", "imu.grade=tactical")),
}


def measure(case, tuning, runs, first_seed=100, extra=()):
    name, variant, dur, rate, cal, over = CASES[case]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = nees_campaign(name, variant, dur, rate, cal, over=tuple(over) + tuple(extra) + (f"ekf.tuning={tuning}",),
                          runs=runs, first_seed=first_seed)
    lo, hi = chi2.ppf([0.025, 0.975], 3 * runs) / runs
    out = {}
    for k in ("attitude", "gyro_bias"):
        a = r[f"nees_{k}"].mean(axis=0)
        out[k] = (np.mean(a < hi), np.mean((a > lo) & (a < hi)), a.mean(),
                  np.sqrt(np.mean(r[f"z_{k}"].reshape(-1, 3) ** 2, axis=0)))
    n = r["nis"].mean(axis=0)
    ok = np.isfinite(n)
    out["nis_in_band"] = float(np.mean((n[ok] > lo) & (n[ok] < hi)))
    out["bias_err_rms_dph"] = np.sqrt(np.mean(r["gyro_bias_error_dph"].reshape(-1, 3) ** 2, axis=0))
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=20)
    ap.add_argument("--cases", default=",".join(CASES))
    ap.add_argument("--tunings", default="specification,scenario")
    ap.add_argument("--first-seed", type=int, default=100,
                    help="seeds FIRST … FIRST + runs − 1 (other seeds, other worlds)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="a scenario override for every case (ekf.initial_attitude=aligned: the navigator's own "
                         "alignment instead of the truth's attitude)")
    a = ap.parse_args()
    print(f"{a.runs} seeds from {a.first_seed}; 'under' = ANEES under its upper 95 % bound, 'band' = inside the "
          "two-sided band")
    for case in a.cases.split(","):
        for tuning in a.tunings.split(","):
            t0 = time.perf_counter()
            m = measure(case, tuning, a.runs, a.first_seed, a.set)
            line = f"{case:<21} {tuning:<13}"
            for k, lab in (("attitude", "att"), ("gyro_bias", "bias")):
                under, band, mean, rz = m[k]
                line += (f" {lab} under {under:4.0%} band {band:4.0%} mean {mean:5.2f} "
                         f"RMS(e/σ) {'/'.join(f'{x:.2f}' for x in rz)} |")
            err = "/".join(f"{x:.4f}" for x in m["bias_err_rms_dph"])
            line += f" NIS band {m['nis_in_band']:4.0%} | bias err {err} °/h | {time.perf_counter() - t0:.0f} s"
            print(line, flush=True)


if __name__ == "__main__":
    main()
