"""A unit that cannot gyrocompass, told its heading (issue #20's real-log class): is its filter honest?

The simulator's consumer-class MEMS unit (``sim.imu.CONSUMER``: the shipped ``consumer-mems`` datasheet's errors,
every one drawn per seed; no thermal law) navigated as a user would: ``nav_config`` from its datasheet,
``init_heading`` the truth's plus a 5° error drawn per seed and told as 5°, aligned on its first still seconds,
ZUPTs at 1 Hz. Two worlds:

- ``parked``: 60 s still (align on 20 s). Only the heading–vertical-bias and tilt–accelerometer-bias pairs are
  unobservable; the tilts' σ must stay at b/g.
- ``turntable``: ``sim.trajectory.TURNTABLE``, 250 s: still 30 s (align on 25 s), then 90° and 30° rotations and
  sweeps about each axis, the IMU's centre fixed (ZUPTs hold through the rotations), so the scale factors and
  misalignments move the errors.

Per world, over the seeds: the attitude NEES (mean, and the share of epochs under the 97.5 % χ²(3) bound of one
run, 9.35), the mean (e/σ)² of roll / pitch / heading, the still window's gyro-bias error over its σ
(``summary.json → alignment``), and the RMS of the final attitude errors (deg).

Run: ``python benchmarks/mems_consistency.py [--seeds 8] [--worlds parked,turntable]``.
"""

import argparse
import math
import time
import warnings

import numpy as np

from insthermal.navigate import navigate
from insthermal.tuning import nav_config
from sim import trajectory as tj
from sim.closedloop import initial_rpy, judge, make_aiding, make_imu_record
from sim.imu import CONSUMER, ImuErrorModel, datasheet
from sim.thermal import ThermalProfile, sensor_reading, simulate_thermal

WORLDS = {"parked": (60.0, 20.0), "turntable": (250.0, 25.0)}
NEES_HI = 9.35  # χ²(3) 97.5 %


def run(world, seed):
    """One seed of a world: (NEES (K,), ψ/σ (K, 3), window bias error/σ (3,), final ψ (3,) rad)."""
    dur, align_s = WORLDS[world]
    traj = (tj.static(dur, 100.0, 40.0, rpy_deg=(1.0, -2.0, 30.0)) if world == "parked"
            else tj.manoeuvre(tj.TURNTABLE, dur, 100.0, 40.0, heading_deg=30.0))
    th = simulate_thermal(ThermalProfile("warmup", 20.0), dur + 2)
    rec, truth = make_imu_record(traj, ImuErrorModel(CONSUMER, seed=seed, thermal=False), th, sensor_reading(th), 100)
    aids = make_aiding(traj, truth, "zupt", 0.01, seed + 2)
    heading = float(initial_rpy(traj)[2] + math.radians(5.0) * np.random.default_rng(1000 + seed).standard_normal())
    cfg = nav_config(datasheet(CONSUMER, thermal=False), rec, init_llh=(float(traj.lat[0]), float(traj.lon[0]), 0.0),
                     init_heading=heading, heading_sigma_deg=5.0, align_s=align_s)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a 5° heading σ is past the small-angle model: warned, as it should be
        sol = navigate(rec, aids, None, cfg)
    r = judge(sol, traj, truth)
    e = r.att_err
    nees = np.einsum("ki,kij,kj->k", e, np.linalg.inv(sol.P_att), e)
    z = e / np.sqrt(np.einsum("kii->ki", sol.P_att))
    al = sol.info["alignment"]
    win = truth.idx * traj.dt <= align_s
    b_true = np.degrees(truth.gyro_bias[win].mean(axis=0)) * 3600.0
    # (a navigator that does not measure the window's bias has no such entry: NaN)
    zb = ((np.asarray(al["gyro_bias_dph"]) - b_true) / np.asarray(al["gyro_bias_sigma_dph"])
          if "gyro_bias_dph" in al else np.full(3, np.nan))
    return nees, z, zb, e[-1]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=8)
    ap.add_argument("--worlds", default=",".join(WORLDS))
    a = ap.parse_args()
    for world in a.worlds.split(","):
        t0 = time.perf_counter()
        out = [run(world, s) for s in range(a.seeds)]
        nees = np.concatenate([o[0] for o in out])
        z2 = np.mean(np.concatenate([o[1] for o in out]) ** 2, axis=0)
        zb2 = np.mean(np.array([o[2] for o in out]) ** 2, axis=0)
        fin = np.degrees(np.sqrt(np.mean(np.array([o[3] for o in out]) ** 2, axis=0)))
        print(f"{world:10s} attitude NEES mean {nees.mean():.2f} (3 expected), under {NEES_HI} on "
              f"{100 * np.mean(nees < NEES_HI):.1f} % of epochs; (e/σ)² roll / pitch / heading "
              f"{' / '.join(f'{x:.2f}' for x in z2)}; window gyro bias (e/σ)² x / y / z "
              f"{' / '.join(f'{x:.2f}' for x in zb2)}; final |ψ| RMS {' / '.join(f'{x:.2f}' for x in fin)}° "
              f"({a.seeds} seeds, {time.perf_counter() - t0:.0f} s)", flush=True)


if __name__ == "__main__":
    main()
