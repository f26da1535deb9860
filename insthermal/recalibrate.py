"""Field recalibration: the filter's smoothed bias estimates of a navigation run update the thermal model.

A bench model is fitted once; on the vehicle the map from sensor temperature to bias shifts with ambient.
With aiding that makes the biases observable (GNSS and manoeuvres), the residual-bias estimates of a run,
smoothed backward in time (:func:`insthermal.navigate.rts_smooth`), are calibration samples:
(temperature, f(T) + b̂ˢ, σˢ). Per axis, the updated model is fitted on

- the bench model as the prior: its prediction on a grid over its calibrated range, with a spread
  ``prior_sigma`` (how far a bench model is trusted at another ambient) — a tenth of it where no field run
  went, so that the fit keeps the bench curve there rather than bend it to follow the field samples
  elsewhere — and
- the field samples, binned by temperature (the smoothed estimates are correlated in time: a bin keeps the
  σ of its samples rather than shrinking by √n), weighted by 1/σ²,

with one level per run (turn-on biases do not repeat), so the fit takes the shape. The level of an updated
axis is then the mean of the field runs' levels (each one's σ-weighted agreement with its own samples): every
run — bench, field or test — has its own turn-on bias, but the bench's level also carries the ambient shift the
field runs were made to see. A recalibrated prior's level counts as the field runs it came from. An axis the
run did not observe (its field σ not smaller than the prior's spread, or the smoother not narrowing the
filter's σ — a parked vehicle's vertical axis) keeps the prior model exactly. The result is
a per-axis model (:class:`insthermal.selection.SelectedModel`) whose report records the provenance: the
bench fit and every field run (span, temperature range, samples, axes updated). Recalibrating a
recalibrated model accumulates: its own prediction is the next prior.
"""

from __future__ import annotations

import datetime as _dt
import math
import warnings
from dataclasses import dataclass

import numpy as np

from insthermal.model import ExtrapolationWarning, ThermalBiasModel
from insthermal.records import ThermalRecord
from insthermal.units import DPH_TO_RPS

__all__ = ["FieldSamples", "field_samples", "recalibrate", "RecalibrationError", "check_field_run"]


class RecalibrationError(ValueError):
    """A field run cannot be used for recalibration (inconsistent filter, no smoother, no temperature)."""


@dataclass(frozen=True)
class FieldSamples:
    """Calibration samples from one filtered navigation run.

    Attributes
    ----------
    t_s, temp_c, temp_rate_cps : ndarray, shape (K,)
        Time, the model's input temperature (the reading through the model's lag, ``temp_lag_s``) and its rate.
    bias : ndarray, shape (K, 3)
        Total gyro bias f(T) + b̂ˢ (smoothed), rad/s.
    sigma : ndarray, shape (K, 3)
        Its smoothed 1σ, rad/s.
    name : str
    """

    t_s: np.ndarray
    temp_c: np.ndarray
    temp_rate_cps: np.ndarray
    bias: np.ndarray
    sigma: np.ndarray
    name: str = "field run"
    prior_sigma: np.ndarray = None
    """Median ratio of the smoothed to the forward σ of the residual bias per axis (3,): about 1 for an axis
    the run did not observe (smoothing adds nothing), clearly below 1 for one it did."""


def field_samples(sol, skip_s=30.0, name=None):
    """The smoothed bias estimates of a solution as calibration samples.

    Parameters
    ----------
    sol : insthermal.navigate.NavSolution
        From ``navigate(..., config=NavConfig(smooth=True))`` on a record with a temperature column.
    skip_s : float
        Leave out the first seconds (the smoother has the whole run behind it, so little is needed).
    name : str, optional

    Raises
    ------
    RecalibrationError
        Without a smoother or a temperature, or when the filter failed its consistency check (NIS monitor).
    """
    nm = name or sol.info.get("name", "field run")
    if not sol.info.get("filter") or sol.smoothed is None:
        raise RecalibrationError(f"{nm}: recalibration needs a filtered run with the smoother (NavConfig(smooth=True))")
    if sol.smoothed.get("temp_c") is None:
        raise RecalibrationError(f"{nm}: the record has no temperature_c column; nothing to calibrate against")
    flags, ratio = sol.nis_monitor(sol.info.get("nis_window", 60))
    if flags.any():
        raise RecalibrationError(
            f"{nm}: the filter failed its consistency check (the NIS monitor flagged {int(flags.sum())} epochs, "
            f"windowed NIS/dof up to {np.nanmax(ratio):.2f}); its bias estimates are not calibration data")
    keep = sol.t_s - sol.info.get("t0_s", sol.t_s[0]) >= skip_s
    if keep.sum() < 10:
        raise RecalibrationError(f"{nm}: fewer than 10 epochs after the first {skip_s:g} s")
    sm = sol.smoothed
    # what the filter alone knew at each epoch (its forward σ): smoothing brings no information to an
    # unobserved state, so the ratio smoothed/forward tells which axes the run observed
    ps = np.median(sm["sigma"][keep, 9:12] / sol.sigma[keep, 9:12], axis=0)
    return FieldSamples(sol.t_s[keep], sm["temp_c"][keep], sm["temp_rate_cps"][keep], sm["gyro_bias"][keep],
                        sm["sigma"][keep, 9:12], nm, ps)


def check_field_run(bench, temp_c=None, bin_c=0.25, name="field run"):
    """What can be told before a field run is navigated: the prior is a temperature-input model with a
    well-formed recalibration provenance, and the record's temperature spans at least three bins.

    Parameters
    ----------
    bench : ThermalBiasModel or SelectedModel
    temp_c : ndarray, shape (N,), optional
        The record's temperature column, °C.
    bin_c : float
    name : str

    Raises
    ------
    RecalibrationError
    """
    models, report = _axis_models(bench)
    prev = report.get("recalibration", {})
    if not (isinstance(prev, dict) and isinstance(prev.get("field_runs", []), list)
            and all(isinstance(r, dict) for r in prev.get("field_runs", []))):
        # the count of earlier field runs weighs the level: a hand-edited provenance must not skew it silently
        raise RecalibrationError("the prior model's report['recalibration'] is malformed (field_runs must be a list "
                                 "of runs): was the model file edited?")
    for i, m in enumerate(models):
        if m is not None and m.uses_rate:
            raise RecalibrationError(f"axis {'xyz'[i]}: recalibration of a temperature-rate model is not supported")
    if all(m is None for m in models):
        raise RecalibrationError("the prior model compensates no axis; there is nothing to recalibrate")
    if temp_c is not None:
        T = np.asarray(temp_c, dtype=float)
        T = T[np.isfinite(T)]
        if (np.unique(_bin_index(T, bin_c)).size if T.size else 0) < 3:
            raise RecalibrationError(f"{name}: its temperature spans {np.ptp(T) if T.size else 0.0:.2f} °C, less "
                                     f"than three {bin_c:g} °C bins: it cannot teach the model a shape")


def _recalibrated_residual(bench, runs, field_sig):
    """What the filter must cover with a recalibrated curve: the bench fit's figures per axis (its curve slope,
    hysteresis, rate coefficient), a misfit no smaller than the field runs' own σ (the curve now follows their
    smoothed estimates, which are known to that), and their ambients added to the bench's — the map has seen them.

    Parameters
    ----------
    bench : dict or None
        The bench model's ``residual_`` (per axis; NaN where an axis measured nothing).
    runs : list of FieldSamples
    field_sig : list of ndarray, shape (3,)
        Each run's median smoothed σ, rad/s.
    """
    from insthermal.residual import _RESIDUAL_VECTORS

    sig = np.min(np.array(field_sig), axis=0) / DPH_TO_RPS
    starts = [float(np.median(fs.temp_c[fs.t_s - fs.t_s[0] <= 60.0])) for fs in runs]
    b = bench or {}

    def vec(k):
        return np.nan_to_num(np.asarray(b.get(k) or [0.0] * 3, dtype=float), nan=0.0)

    out = {"validation": f"{b.get('validation', 'bench: nothing measured')}; recalibrated by {len(runs)} field "
                         f"run(s), misfit at least their σ",
           "ambients_c": sorted({round(float(a), 2) for a in list(b.get("ambients_c", [])) + starts}),
           "held_out_blocks": int(b.get("held_out_blocks", 0)), "rate_separable": bool(b.get("rate_separable"))}
    for k in _RESIDUAL_VECTORS:
        v = vec(k)
        if k in ("cv_rms_dph", "cv_rms_rate_removed_dph"):
            v = np.hypot(v, sig)
        out[k] = v.tolist()
    out["hysteresis_dph"] = vec("hysteresis_dph").tolist() if b.get("hysteresis_dph") is not None else None
    if "edge_slope_dph_per_c" in b:
        out["edge_slope_dph_per_c"] = [np.nan_to_num(np.asarray(e, dtype=float), nan=0.0).tolist()
                                       for e in b["edge_slope_dph_per_c"]]
    return out


def _axis_models(model):
    from insthermal.selection import SelectedModel

    if isinstance(model, SelectedModel):
        return list(model.models), dict(model.report)
    return [model] * 3, {}


def _bin_index(temp_c, width_c):
    """The temperature bin of each sample (N,) → (N,) int, bins of ``width_c`` on a grid of its multiples."""
    lo = math.floor(temp_c.min() / width_c) * width_c
    return np.floor((temp_c - lo) / width_c).astype(int)


def _bins(fs, width_c):
    """Temperature bins of the field samples: mean temperature, σ-weighted bias, typical σ (not /√n)."""
    k = _bin_index(fs.temp_c, width_c)
    T, B, S = [], [], []
    for b in np.unique(k):
        m = k == b
        w = 1.0 / fs.sigma[m] ** 2
        T.append(fs.temp_c[m].mean())
        B.append((w * fs.bias[m]).sum(axis=0) / w.sum(axis=0))
        S.append(np.median(fs.sigma[m], axis=0))
    return np.array(T), np.array(B), np.array(S)


def recalibrate(bench, runs, prior_sigma_dph=None, bin_c=0.25, grid=60):
    """Update a thermal model with the samples of one or more field runs.

    Parameters
    ----------
    bench : ThermalBiasModel or SelectedModel
        The prior (a bench fit, or a model recalibrated before). Temperature-input models only.
    runs : FieldSamples or sequence of FieldSamples
    prior_sigma_dph : float or array_like (3,), optional
        Spread of the prior per axis, deg/h (default: a quarter of the bench curve's span over its range,
        at least 0.01 °/h — a bench model at another ambient misses by that much, see the README).
    bin_c : float
        Temperature bin of the field samples, °C.
    grid : int
        Points of the prior's pseudo-samples over its calibrated range.

    Returns
    -------
    SelectedModel
        Per axis the updated or the kept model; ``report['recalibration']`` holds the provenance.
    """
    from insthermal.selection import SelectedModel

    runs = [runs] if isinstance(runs, FieldSamples) else list(runs)
    if not runs:
        raise RecalibrationError("no field runs given")
    check_field_run(bench)
    models, report = _axis_models(bench)
    ref = next(m for m in models if m is not None)
    lo, hi = float(ref.x_lo_[0]), float(ref.x_hi_[0])
    Tg = np.linspace(lo, hi, grid)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ExtrapolationWarning)
        # the grid, the bins and the field samples are all in the model's input temperature (navigate lags the
        # record through the model's lag before it smooths): the refit takes them as they are
        prior = np.column_stack([np.zeros(grid) if m is None else m.predict(Tg, lagged=True)[:, i]
                                 for i, m in enumerate(models)])
    if prior_sigma_dph is None:
        ps = np.maximum(0.25 * np.ptp(prior, axis=0), 0.01 * DPH_TO_RPS)
    else:
        ps = np.broadcast_to(np.asarray(prior_sigma_dph, dtype=float) * DPH_TO_RPS, (3,)).copy()
        if np.any(~(ps > 0)):
            raise RecalibrationError(f"`prior_sigma_dph` must be positive, got {prior_sigma_dph!r}")
    recs = [ThermalRecord(np.arange(grid, dtype=float), Tg, prior, name="bench prior")]
    weights = [np.tile(1.0 / ps**2, (grid, 1))]
    field_sig = []
    span = []
    for fs in runs:
        T, B, S = _bins(fs, bin_c)
        if T.size < 3:
            raise RecalibrationError(f"{fs.name}: its temperature spans {np.ptp(fs.temp_c):.2f} °C, less than "
                                     f"three {bin_c:g} °C bins")
        recs.append(ThermalRecord(np.arange(T.size, dtype=float), T, B, name=fs.name))
        weights.append(1.0 / S**2)
        field_sig.append(np.median(fs.sigma, axis=0))
        span.append((float(fs.temp_c.min()), float(fs.temp_c.max())))
    # where no field run went the bench is all there is: the fit must keep it there rather than bend the curve
    # (at its spread ps, a field run 25–38.5 °C that agreed with the bench exactly left the recalibrated z curve
    # 0.14 °/h off it at 20 °C)
    seen = np.zeros(grid, dtype=bool)
    for a, b in span:
        seen |= (Tg >= a - bin_c) & (Tg <= b + bin_c)
    weights[0][~seen] *= 100.0
    sig = np.min(np.array(field_sig), axis=0)
    # observed: the run knows the bias better than the prior model does, and the data taught its filter
    # something (the smoother narrows σ by 10 % or more; an unobserved axis it leaves as it is)
    ratios = [fs.prior_sigma for fs in runs if fs.prior_sigma is not None]
    learnt = np.any([r < 0.9 for r in ratios], axis=0) if ratios else np.ones(3, dtype=bool)
    observed = (sig < ps) & learnt
    params = {k: v for k, v in ref.get_params().items()}
    params.update(average_s=1.0, robust=None, median_window=0, temp_lag_s=0.0)
    new = ThermalBiasModel(**params).fit(recs, sample_weight=[w / np.max(weights[0]) for w in weights]) \
        if observed.any() else None
    prev = report.get("recalibration", {})
    if new is not None:
        # the level: each field run's σ-weighted mean offset from the new curve, averaged over the runs, with
        # a recalibrated prior's level counting as the field runs it came from (a bench prior's level counts
        # for none: it carries its own turn-on bias as any run does, and the ambient shift besides — a bench
        # level kept at +5 °C left the z residual of the test run at −0.034 °/h on average and made the
        # free-inertial yaw worse than the bench model's, 1.89′ → 2.62′)
        k_prev = len(prev.get("field_runs", []))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ExtrapolationWarning)
            d_prior = (prior - new.predict(Tg)).mean(axis=0)
            d_runs = [np.sum((r.gyro - new.predict(r.temp_c)) * w, axis=0) / np.sum(w, axis=0)
                      for r, w in zip(recs[1:], weights[1:], strict=True)]
        d = (k_prev * d_prior + np.sum(d_runs, axis=0)) / (k_prev + len(d_runs))
        for i in range(3):
            new.nets_[i].bias_ += d[i] / new.y_half_[i]
        new.temp_lag_s = ref.temp_lag_s  # fitted on input temperatures: the curve keeps the bench model's lag
    if new is not None:
        new.residual_ = _recalibrated_residual(SelectedModel(models, report).residual_, runs, field_sig)
    out = [new if observed[i] else models[i] for i in range(3)]
    hist = list(prev.get("field_runs", []))
    for fs, (a, b), s in zip(runs, span, field_sig, strict=True):
        hist.append({"name": fs.name, "span_s": [float(fs.t_s[0]), float(fs.t_s[-1])],
                     "temperature_c": [a, b], "epochs": int(fs.t_s.size),
                     "median_sigma_dph": {ax: float(x / DPH_TO_RPS) for ax, x in zip("xyz", s, strict=True)},
                     "axes_updated": [ax for ax, o in zip("xyz", observed, strict=True) if o],
                     "utc": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")})
    axes = {}
    for i, ax in enumerate("xyz"):
        base = report.get("axes", {}).get(ax, {})
        fam = base.get("family", f"{ref.method} {ref.n_centers} centres")
        axes[ax] = {**base, "family": fam + (" + field" if observed[i] else ""), "compensated": out[i] is not None,
                    "recalibrated": bool(observed[i]),
                    "why": (f"field σ {sig[i] / DPH_TO_RPS:.4f} < prior spread {ps[i] / DPH_TO_RPS:.4f} deg/h"
                            if observed[i] else
                            f"kept: field σ {sig[i] / DPH_TO_RPS:.4f} deg/h against prior spread "
                            f"{ps[i] / DPH_TO_RPS:.4f} deg/h and the filter's own prior σ (the run did not observe "
                            "this axis)")}
    rep = {**report, "axes": axes,
           "recalibration": {"bench": prev.get("bench", getattr(ref, "provenance_", {})),
                             "prior_sigma_dph": [float(x / DPH_TO_RPS) for x in ps], "field_runs": hist}}
    return SelectedModel(out, rep)
