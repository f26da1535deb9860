"""Reproduction of Yang, Xu & Xu (2010) on synthetic data.

Fit the paper's network (1 input, 4 uniform centres, 1 s averaging) on one
warm-up run of a paper-class FOG, compensate a second warm-up at another ambient
temperature, and report the normalised training MSE and the drift reduction.
"""

from __future__ import annotations

import warnings

import numpy as np

from insthermal.metrics import drift_stats
from insthermal.model import ExtrapolationWarning, ThermalBiasModel
from insthermal.units import DPH_TO_RPS
from sim.lab import synthetic_record

__all__ = ["reproduce_paper", "format_paper_table"]


def reproduce_paper(seed=1, duration_s=7200.0, rate_hz=100.0, train_ambient_c=20.0, test_ambient_c=19.0,
                    grade="paper", window_s=60.0, model_kwargs=None):
    """Run the reproduction.

    Returns
    -------
    dict
        ``train_nmse`` (3,), ``drift_before_dph``/``drift_after_dph`` (std of the
        ``window_s`` averages, (3,), deg/h), ``reduction`` (3,), ``train``/``test``
        records and the fitted ``model``.
    """
    train = synthetic_record("warmup", train_ambient_c, duration_s, rate_hz, grade=grade, seed=seed)
    test = synthetic_record("warmup", test_ambient_c, duration_s, rate_hz, grade=grade, seed=seed + 1000)
    model = ThermalBiasModel(**(model_kwargs or {})).fit(train.record)
    r = test.record
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", ExtrapolationWarning)
        bias, flags = model.predict(r.temp_c, r.t_s, return_extrapolated=True)
    comp = r.gyro - bias
    before = drift_stats(r.t_s, r.gyro, window_s)
    after = drift_stats(r.t_s, comp, window_s)
    return {
        "train_nmse": model.train_nmse_,
        "drift_before_dph": before["std"] / DPH_TO_RPS,
        "drift_after_dph": after["std"] / DPH_TO_RPS,
        "p2p_before_dph": before["p2p"] / DPH_TO_RPS,
        "p2p_after_dph": after["p2p"] / DPH_TO_RPS,
        "reduction": before["std"] / after["std"],
        "extrapolated_fraction": float(np.mean(flags)),
        "warnings": len(caught),
        "model": model,
        "train": train,
        "test": test,
        "compensated": comp,
    }


def format_paper_table(res):
    """Plain-text table of :func:`reproduce_paper` results."""
    lines = [
        "Yang, Xu & Xu (2010) reproduced: fit on warm-up run 1, compensate warm-up run 2",
        f"{'axis':<6}{'train NMSE':>12}{'drift before':>15}{'drift after':>14}{'reduction':>11}",
        f"{'':<6}{'(< 1e-3)':>12}{'[deg/h, 1σ]':>15}{'[deg/h, 1σ]':>14}{'(≥ 10×)':>11}",
    ]
    for i, ax in enumerate("xyz"):
        lines.append(f"{ax:<6}{res['train_nmse'][i]:>12.2e}{res['drift_before_dph'][i]:>15.4f}"
                     f"{res['drift_after_dph'][i]:>14.4f}{res['reduction'][i]:>10.1f}×")
    lines.append(f"test samples outside the calibrated range: {100 * res['extrapolated_fraction']:.1f} %")
    return "\n".join(lines)
