"""Accuracy of the shipped scenarios with the filter tuned from what a user has, against the simulator's rules.

Every shipped scenario runs over seeds twice: with ``ekf.tuning = "specification"`` (the navigator configured from
the datasheet ``simulate --records`` writes, the model file and the record: what ``navigate --imu … -m …`` does)
and with ``"scenario"`` (the simulator's rules, which read the unit's true thermal law). Per scenario and
filter variant: the RMS attitude error (roll, pitch, yaw, arcmin), the RMS horizontal position error (m) and the
RMS gyro-bias error (x, y, z, deg/h), each the RMS over the seeds of the per-run RMS, and the ratio
specification / scenario of each (the same-run baseline). A ratio above 1 is the user path being worse. With three
seeds or more a last row gives the seeds' spread: the per-seed (paired) ratios' geometric mean and its 95 %
interval (± 2 standard errors of the log-ratio). A change of accuracy is a change only where it leaves that interval:
one batch of 8 seeds moves a ratio by ±20 % on the less observable axes (``docs/validation/consistency.md``).

Run: ``python benchmarks/tuning_accuracy.py [--seeds 5] [--scenarios land_vehicle_gnss,...] [--rate-hz 100]``.
"""

import argparse
import time
import warnings

import numpy as np

from sim.scenario import SCENARIO_DIR, load_scenario, run_scenario, with_overrides

SCENARIOS = ("static_warmup_zupt", "land_vehicle_gnss", "land_vehicle_position", "land_vehicle_nhc",
             "thermal_chamber")


def measure(name, tuning, seeds, rate_hz=None):
    """Per variant: (N seeds, 3) RMS attitude error (arcmin), (N,) RMS horizontal position error (m) and
    (N, 3) RMS gyro-bias error (deg/h)."""
    base = load_scenario(SCENARIO_DIR / f"{name}.toml")
    out = {}
    for k in range(seeds):
        over = [f"ekf.tuning={tuning}", f"run.seed={base['run']['seed'] + 1000 * k}"]
        scn = with_overrides(base, over)
        if rate_hz is not None:
            scn = scn.shortened(imu_rate_hz=rate_hz)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            res = run_scenario(scn)
        for v, r in res.variants.items():
            if not v.endswith("ekf"):
                continue
            d = out.setdefault(v, {"att": [], "pos": [], "bias": []})
            d["att"].append(60.0 * np.sqrt(np.mean(r.att_err_deg**2, axis=0)))
            d["pos"].append(float(np.sqrt(np.mean(np.sum(r.pos_err_m[:, :2] ** 2, axis=1)))))
            d["bias"].append(np.sqrt(np.mean((r.gyro_bias_est_dph - r.gyro_bias_true_dph) ** 2, axis=0)))
    return {v: {k: np.asarray(x) for k, x in d.items()} for v, d in out.items()}


def _rms(a):
    return np.sqrt(np.mean(np.asarray(a) ** 2, axis=0))


def paired_ratio(a, b):
    """Per-seed ratio a / b of (N,) or (N, 3) positive errors: its geometric mean and 95 % interval, each (3,) or
    a number (the log-ratio's mean ± 2 standard errors over the N ≥ 2 seeds)."""
    lr = np.log(np.asarray(a) / np.asarray(b))
    m, se = lr.mean(axis=0), lr.std(axis=0, ddof=1) / np.sqrt(lr.shape[0])
    return np.exp(m), np.exp(m - 2 * se), np.exp(m + 2 * se)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--scenarios", default=",".join(SCENARIOS))
    ap.add_argument("--rate-hz", type=float, default=None, help="IMU rate (default: the scenario's own)")
    a = ap.parse_args()
    print(f"{'scenario':22s} {'variant':8s} {'tuning':13s} {'att rms r/p/y [arcmin]':>26s} {'pos [m]':>8s} "
          f"{'bias rms x/y/z [deg/h]':>28s}")
    for name in a.scenarios.split(","):
        t0 = time.perf_counter()
        r = {tu: measure(name, tu, a.seeds, a.rate_hz) for tu in ("specification", "scenario")}
        for v in r["scenario"]:
            rows = {}
            for tu in ("specification", "scenario"):
                d = r[tu][v]
                rows[tu] = (_rms(d["att"]), float(_rms(d["pos"])), _rms(d["bias"]))
                att, pos, b = rows[tu]
                print(f"{name:22s} {v:8s} {tu:13s} {' / '.join(f'{x:7.3f}' for x in att):>26s} {pos:8.2f} "
                      f"{' / '.join(f'{x:8.4f}' for x in b):>28s}")
            (a1, p1, b1), (a0, p0, b0) = rows["specification"], rows["scenario"]
            print(f"{name:22s} {v:8s} {'ratio':13s} {' / '.join(f'{x:7.2f}' for x in a1 / a0):>26s} "
                  f"{p1 / p0:8.2f} {' / '.join(f'{x:8.2f}' for x in b1 / b0):>28s}")
            if a.seeds >= 3:
                sp, sc = r["specification"][v], r["scenario"][v]
                cells = [np.atleast_1d(*paired_ratio(sp[k], sc[k])) for k in ("att", "pos", "bias")]
                print(f"{name:22s} {v:8s} {'paired 95 %':13s} " + " ".join(
                    " / ".join(f"{m:.2f}({lo:.2f}-{hi:.2f})" for m, lo, hi in zip(*c, strict=True)) for c in cells))
        print(f"  ({a.seeds} seeds, {time.perf_counter() - t0:.0f} s)", flush=True)


if __name__ == "__main__":
    main()
