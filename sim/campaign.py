"""Campaigns: one scenario over N seeds, locally (all cores) or on a Dask cluster, and the outputs.

The unit of work is :func:`run_one` (a scenario dict and a seed → summary dict), so that
the local process pool and ``dask.distributed`` run the very same function and give
identical numbers for the same seeds.
"""

from __future__ import annotations

import csv
import json
import multiprocessing
import os
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from sim.scenario import ScenarioResult, parse_scenario, run_scenario

__all__ = ["run_one", "run_campaign", "aggregate", "write_outputs", "write_campaign"]


def run_one(cfg, name, seed):
    """Run one seed of a scenario given as a plain dict; return its summary (picklable)."""
    scn = parse_scenario(cfg, name).with_seed(seed)
    return run_scenario(scn).summary()


def run_campaign(scn, runs, workers=None, scheduler=None, progress=None):
    """Run ``runs`` seeds (run.seed, run.seed + 1, …) and return their summaries in seed order.

    Parameters
    ----------
    scn : Scenario
    runs : int
        ≥ 1.
    workers : int, optional
        Local processes (default: all cores).
    scheduler : str or dask.distributed.Client, optional
        Dask scheduler address (``tcp://host:8786``) or a client: run there instead.
    progress : callable, optional
        Called once per finished run.
    """
    if int(runs) != runs or runs < 1:
        raise ValueError(f"`runs` must be a positive integer, got {runs!r}")
    seeds = [scn["run"]["seed"] + i for i in range(int(runs))]
    tick = progress or (lambda: None)
    if scheduler is not None:
        try:
            from dask.distributed import Client, as_completed
        except ImportError:  # pragma: no cover - optional extra
            raise RuntimeError("--scheduler needs dask.distributed: pip install 'insthermal[dask]'") from None
        own = not isinstance(scheduler, Client)
        client = Client(scheduler) if own else scheduler
        try:
            futs = client.map(run_one, [scn.cfg] * len(seeds), [scn.name] * len(seeds), seeds, pure=False)
            for _ in as_completed(futs):
                tick()
            return client.gather(futs)
        finally:
            if own:
                client.close()
    n_workers = min(len(seeds), workers or os.cpu_count() or 1)
    if n_workers == 1:
        out = []
        for s in seeds:
            out.append(run_one(scn.cfg, scn.name, s))
            tick()
        return out
    # spawn, not fork: numba's OpenMP threads in the parent make fork() unsafe
    with ProcessPoolExecutor(max_workers=n_workers, mp_context=multiprocessing.get_context("spawn")) as ex:
        futs = [ex.submit(run_one, scn.cfg, scn.name, s) for s in seeds]
        out = []
        for f in futs:
            out.append(f.result())
            tick()
        return out


def _leaves(d, prefix=()):
    for k, v in d.items():
        if isinstance(v, dict):
            yield from _leaves(v, prefix + (k,))
        elif isinstance(v, float | int) and not isinstance(v, bool):
            yield prefix + (k,), float(v)


def _set(d, path, v):
    for k in path[:-1]:
        d = d.setdefault(k, {})
    d[path[-1]] = v


def aggregate(summaries):
    """Mean in the contract layout, plus ``campaign`` → ``std``/``min``/``max`` and the seeds."""
    keys = [p for p, _ in _leaves(summaries[0]) if p != ("seed",)]
    vals = {p: np.array([dict(_leaves(s))[p] for s in summaries]) for p in keys}
    out = {k: v for k, v in summaries[0].items() if not isinstance(v, dict | float | int) or isinstance(v, bool)}
    spread = {"runs": len(summaries), "seeds": [s["seed"] for s in summaries], "std": {}, "min": {}, "max": {}}
    for p, a in vals.items():
        _set(out, p, float(a.mean()))
        _set(spread["std"], p, float(a.std(ddof=1)) if a.size > 1 else 0.0)
        _set(spread["min"], p, float(a.min()))
        _set(spread["max"], p, float(a.max()))
    out["campaign"] = spread
    return out


def write_outputs(res: ScenarioResult, outdir):
    """summary.json, 1 Hz series CSVs and the PNG figures of one run."""
    from insthermal import plots

    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    summ = res.summary()
    with open(out / "summary.json", "w", encoding="utf-8") as fh:
        json.dump(summ, fh, indent=1)
    for name, v in res.variants.items():
        fn = out / f"series_{name.replace('+', '_')}.csv"
        cols = {"t_s": v.t_s}
        for i, a in enumerate(("roll", "pitch", "yaw")):
            cols[f"{a}_err_deg"] = v.att_err_deg[:, i]
        for i, a in enumerate(("north", "east", "down")):
            cols[f"pos_err_{a}_m"] = v.pos_err_m[:, i]
        for i, a in enumerate("xyz"):
            cols[f"bias_true_{a}_dph"] = v.gyro_bias_true_dph[:, i]
            cols[f"thermal_bias_true_{a}_dph"] = v.gyro_thermal_true_dph[:, i]
            cols[f"bias_removed_{a}_dph"] = v.gyro_bias_est_dph[:, i]
        _write_csv(fn, cols)
    th = res.thermal
    _write_csv(out / "thermal.csv", {k: th[k] for k in ("t_s", "ambient_c", "housing_c", "coil_c", "sensor_c")})
    plots.attitude_errors({k: (v.t_s, v.att_err_deg) for k, v in res.variants.items()}, out / "attitude_errors.png")
    any_v = next(iter(res.variants.values()))
    est = {k: v.gyro_bias_est_dph for k, v in res.variants.items() if k != "none"}
    plots.bias_tracking(any_v.t_s, any_v.gyro_bias_true_dph, est, out / "gyro_bias.png")
    plots.temperature_profile(th["t_s"], {"ambient": th["ambient_c"], "housing": th["housing_c"],
                                          "coil": th["coil_c"], "sensor reading": th["sensor_c"]},
                              out / "temperature.png")
    return summ


def write_campaign(summaries, outdir):
    """summary.json (mean + spread) and the spread figure of a campaign."""
    from insthermal import plots

    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    agg = aggregate(summaries)
    with open(out / "summary.json", "w", encoding="utf-8") as fh:
        json.dump(agg, fh, indent=1)
    with open(out / "runs.json", "w", encoding="utf-8") as fh:
        json.dump(summaries, fh, indent=1)
    variants = summaries[0]["variants"]
    plots.campaign_spread({v: [60 * s[v]["attitude_error_deg"]["yaw"]["rms"] for s in summaries] for v in variants},
                          out / "spread_yaw_rms.png")
    return agg


def _write_csv(path, cols):
    names = list(cols)
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(names)
        for row in zip(*(np.asarray(cols[n]) for n in names), strict=True):
            w.writerow([f"{x:.9g}" for x in row])
