"""How wrong a thermal model is, measured at fit on data it did not see, and what a calibration record must be
for a model to be fitted on it at all.

:func:`residual_report` is the model file's ``residual`` block (the filter's residual prior and walk come from it,
:mod:`insthermal.tuning`); :func:`check_calibration_data` refuses unfit data before a fit.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from insthermal.rbf import gaussian_design
from insthermal.records import temperature_rate
from insthermal.units import gyro_unit_factor

__all__ = ["residual_report", "check_calibration_data", "SAMPLES_PER_PARAMETER", "MOTION_RATIO"]


SAMPLES_PER_PARAMETER = 10
"""A calibration needs at least this many averaged samples per fitted parameter."""


MOTION_RATIO = 20.0
"""A calibration record whose 1 s means vary this many times more than its sample noise allows is moving."""


def check_calibration_data(records, X, n_params, average_s):
    """Refuse data no thermal model should be fitted on: too few averaged samples for the parameters, a temperature
    span the sensor's own resolution and noise cannot resolve, or a unit that moves (a calibration is static)."""
    n = X.shape[0]
    if n < SAMPLES_PER_PARAMETER * n_params:
        raise ValueError(f"{n} averaged samples (average_s = {average_s:g} s) for {n_params} parameters: a fit needs "
                         f"at least {SAMPLES_PER_PARAMETER} per parameter ({SAMPLES_PER_PARAMETER * n_params}); use a "
                         "longer record, fewer centres or a shorter --average-s")
    for r in records:
        T = r.temp_c
        d = np.abs(np.diff(T))
        step = float(np.min(d[d > 0])) if np.any(d > 0) else 0.0
        # the reading's noise: the scatter of successive changes (its resolution where it is quantised)
        noise = max(step, float(1.4826 * np.median(np.abs(np.diff(T[np.r_[True, d > 0]])))) / math.sqrt(2)
                    if np.count_nonzero(d) > 2 else step)
        span = float(np.ptp(T))
        if span < 10 * noise:
            raise ValueError(f"{r.name}: the temperature spans {span:.3g} °C, under ten times the sensor's own "
                             f"resolution and noise ({noise:.3g} °C): no thermal curve can be resolved from it")
        # motion: 1 s means that change far more from second to second than the samples' own noise allows
        k = int(round(1.0 / float(np.median(np.diff(r.t_s))))) if np.median(np.diff(r.t_s)) < 0.25 else 0
        if k >= 4 and len(r) >= 20 * k:
            m = (len(r) // k) * k
            g = r.gyro[:m].reshape(-1, k, 3)
            # the samples' white noise from their successive differences (a smooth motion inside a second does
            # not count as noise), as the noise of a 1 s mean
            white = np.median(np.diff(g, axis=1).std(axis=1, ddof=1), axis=0) / math.sqrt(2 * k)
            step_sd = 1.4826 * np.median(np.abs(np.diff(g.mean(axis=1), axis=0)), axis=0) / math.sqrt(2)
            ratio = step_sd / np.maximum(white, 1e-300)
            ax = int(np.argmax(ratio))
            if ratio[ax] > MOTION_RATIO:
                raise ValueError(f"{r.name}: the unit moves: the {'xyz'[ax]} gyro's 1 s means change by "
                                 f"{step_sd[ax] / 4.8481368e-6:.3g} deg/h from second to second, {ratio[ax]:.0f}× what "
                                 "its sample noise allows; a thermal calibration is a static record")


def _rows_of_blocks(rec, t_avg, keep, average_s):
    """The raw rows of ``rec`` inside the averaging blocks (starting at ``t_avg``) where ``keep`` is true."""
    t0 = rec.t_s[0]
    k_row = np.floor((rec.t_s - t0) / average_s + 1e-9).astype(int)
    k_blk = np.floor((t_avg - t0) / average_s + 1e-9).astype(int)
    return rec.select(np.isin(k_row, k_blk[keep]))


def residual_report(model, records, ref):
    """How wrong the model is, measured at fit on data it did not see, per axis (edge units: deg/h).

    Held out: each run in turn with two or more runs (leave-one-run-out: another turn-on, another ambient), or
    with one run five interleaved folds of 120 s blocks. On the held-out samples, with each held-out
    run's level removed (the level is the turn-on bias, which the filter holds):

    - ``cv_rms_dph``: the RMS of the residual's 120 s means, their white-noise share removed (the misfit);
    - ``noise_dph``: the residual's scatter about those means (the sensor noise at ``average_s``);
    - ``temp_slope_dph_per_c``: how fast it moves with temperature (RMS over the folds of its least-squares
      slope against temperature, less the slope variance the blocks' scatter alone gives);
    - ``rate_coeff_dph_per_cpm``: its least-squares coefficient on the temperature rate (the Shupe term a
      temperature-only model leaves), deg/h per °C/min — its upper 95 % bound abs(c) + 2 SE where significant at
      2 SE, else 0 — and ``cv_rms_rate_removed_dph`` the misfit without it;
    - ``hysteresis_dph``: the mean abs(heating − cooling) difference of the residual in the 0.5 °C bins where
      both occur (null without both);
    - ``curve_slope_dph_per_c``: the RMS slope of the fitted curve over the calibration data (what a shift
      of the map by δ °C costs: about slope·δ), and ``edge_slope_dph_per_c`` at the two range edges.

    Also the calibration ambients: each run's starting temperature (median of its first 60 s).
    """
    k = gyro_unit_factor("deg/h")
    data = []
    for i, rec in enumerate(records):
        X, g, t = model.training_data(rec)
        if ref is not None:
            g = g - ref[i]
        data.append((X, g, t))
    starts = [float(np.median(r.temp_c[r.t_s - r.t_s[0] <= 60.0])) for r in records]
    if len(records) >= 2:
        scheme = "leave-one-run-out"
        folds = [[(j, np.ones(len(data[j][2]), bool)) for j in range(len(records)) if j != h] for h in
                 range(len(records))]
        held = [[(h, np.ones(len(data[h][2]), bool))] for h in range(len(records))]
    else:
        scheme = "5 interleaved folds of 120 s blocks"
        t = data[0][2]
        blk = ((t - t[0]) // 120.0).astype(int) % 5
        if np.unique(blk).size < 5:
            return {"validation": "too short for held-out folds", "ambients_c": starts}
        folds = [[(0, blk != f)] for f in range(5)]
        held = [[(0, blk == f)] for f in range(5)]
    blocks = _held_out_blocks(model, records, data, folds, held, ref, k)
    if blocks is None:
        return {"validation": f"{scheme}: a fold could not be fitted", "ambients_c": starts}
    rb, Tb, Rb, vb, within, slopes = blocks
    if len(rb) < 3:
        return {"validation": f"{scheme}: too few held-out blocks", "ambients_c": starts}
    rb, Tb, Rb, vb, within = map(np.asarray, (rb, Tb, Rb, vb, within))
    out = {"validation": scheme, "ambients_c": starts, "held_out_blocks": int(rb.shape[0])}
    out["cv_rms_dph"] = np.sqrt(np.maximum(np.mean(rb**2, axis=0) - np.mean(vb, axis=0), 0.0)).tolist()
    out["noise_dph"] = np.sqrt(np.mean(within, axis=0)).tolist()
    # the RMS slope over the folds less what their estimation noise alone gives
    out["temp_slope_dph_per_c"] = (np.sqrt(np.maximum(np.mean([b**2 for b, _ in slopes], axis=0)
                                                      - np.mean([v for _, v in slopes], axis=0), 0.0)).tolist()
                                   if slopes else [0.0, 0.0, 0.0])
    out.update(_rate_term(rb, Tb, Rb, vb))
    out["hysteresis_dph"] = _hysteresis(rb, Tb, Rb)
    out.update(_curve_slopes(model, data, k))
    return out


def _held_out_blocks(model, records, data, folds, held, ref, k):
    """Fit on each fold's training part, predict its held-out part; per held-out 120 s block the mean residual,
    temperature, rate and the noise variance of that mean, and per fold the residual's slope with temperature and
    that slope's variance. None if a fold cannot be fitted."""
    # per held-out 120 s block: the mean residual (the misfit the filter must hold), its temperature and rate,
    # and the variance of that mean from the white noise inside it (removed from the misfit)
    rb, Tb, Rb, vb, within, slopes = [], [], [], [], [], []
    for train, test in zip(folds, held, strict=True):
        sub = [_rows_of_blocks(records[j], data[j][2], msk, model.average_s) for j, msk in train]
        m = type(model)(**model.get_params())
        m._cv = False
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                m.fit(sub, reference_rate=None if ref is None else ref[[j for j, _ in train]])
        except ValueError:
            return None
        f_r, f_T = [], []
        for j, msk in test:
            X, g, t = data[j]
            Xh, gh, th = X[msk], g[msk], t[msk]
            Xn = m._normalise_x(Xh, clamp=False)
            fl = m._out_of_range(Xh)
            pred = np.column_stack([(m._net_out(a, Xn, fl) * m.y_half_[a]) + m.y_mid_[a] for a in range(3)])
            r = (gh - pred) / k
            r = r - r.mean(axis=0)  # the held-out level is its turn-on bias, which the filter holds
            rate = temperature_rate(th, Xh[:, 0]) * 60.0 if th.size > 2 else np.zeros(th.size)
            blk = np.floor((th - th[0]) / 120.0).astype(int)
            for q in np.unique(blk):
                sel = blk == q
                if sel.sum() < 10:
                    continue
                rb.append(r[sel].mean(axis=0))
                Tb.append(Xh[sel, 0].mean())
                Rb.append(rate[sel].mean())
                w = r[sel].var(axis=0, ddof=1)
                within.append(w)
                vb.append(w / sel.sum())
                f_r.append(rb[-1])
                f_T.append(Tb[-1])
        fr, fT = np.asarray(f_r), np.asarray(f_T)
        if fT.size >= 3 and np.ptp(fT) > 0:
            A = np.column_stack([np.ones_like(fT), fT - fT.mean()])
            coef = np.linalg.lstsq(A, fr, rcond=None)[0]
            # and the variance of that slope from the blocks' scatter about the line (noise alone has a slope)
            s2 = np.sum((fr - A @ coef) ** 2, axis=0) / max(fT.size - 2, 1)
            slopes.append((coef[1], s2 / np.sum((fT - fT.mean()) ** 2)))
    return rb, Tb, Rb, vb, within, slopes


def _rate_term(rb, Tb, Rb, vb):
    """The residual's coefficient on the temperature rate (its upper 95 % bound where significant) and the misfit
    left without it."""
    out = {}
    # the rate is separable from the temperature only where they are not collinear (a first-order warm-up
    # has dT/dt linear in T: there a temperature-only model absorbs the rate term for that history)
    sep = np.std(Rb) > 0 and np.std(Tb) > 0 and abs(np.corrcoef(Rb, Tb)[0, 1]) < 0.98
    out["rate_separable"] = bool(sep)
    if sep:
        A = np.column_stack([np.ones_like(Rb), Rb, Tb - Tb.mean()])
        coef, *_ = np.linalg.lstsq(A, rb, rcond=None)
        # kept where it is significant (2 standard errors): the rate is collinear with the temperature in a
        # warm-up, and an insignificant coefficient is noise the filter need not cover
        dof = max(rb.shape[0] - 3, 1)
        s2 = np.sum((rb - A @ coef) ** 2, axis=0) / dof
        se = np.sqrt(s2 * np.linalg.pinv(A.T @ A)[1, 1])
        c = np.abs(coef[1])
        keep = c > 2 * se
        # reported as its upper 95 % bound, |c| + 2 SE: what the filter covers must not fall short of it
        out["rate_coeff_dph_per_cpm"] = np.where(keep, c + 2 * se, 0.0).tolist()
        # what is left of the misfit once the filter's rate walk has taken the rate term
        left = rb - np.where(keep, coef[1], 0.0) * (Rb - Rb.mean())[:, None]
        out["cv_rms_rate_removed_dph"] = np.sqrt(np.maximum(np.mean((left - left.mean(axis=0)) ** 2, axis=0)
                                                            - np.mean(vb, axis=0), 0.0)).tolist()
    else:
        out["rate_coeff_dph_per_cpm"] = [0.0, 0.0, 0.0]
    return out


def _hysteresis(rb, Tb, Rb):
    """Mean abs(heating − cooling) residual in the 0.5 °C bins where both occur, or None."""
    heat, cool = Rb > 0.01, Rb < -0.01
    bins = np.floor(Tb / 0.5)
    both = np.intersect1d(bins[heat], bins[cool])
    if both.size:
        d = [np.abs(rb[heat & (bins == x)].mean(axis=0) - rb[cool & (bins == x)].mean(axis=0)) for x in both]
        return np.mean(d, axis=0).tolist()
    return None


def _curve_slopes(model, data, k):
    """The fitted curve's RMS slope over the calibration temperatures and its slope at the two range edges."""
    out = {}
    # the fitted curve's own slope (the whole model, on its calibration temperatures)
    Tg = np.linspace(model.x_lo_[0], model.x_hi_[0], 65)
    Xg = np.column_stack([Tg] + ([np.zeros_like(Tg)] if model.uses_rate else []))
    fg = np.column_stack([(model.nets_[a].predict(model._normalise_x(Xg, clamp=False)) * model.y_half_[a])
                          for a in range(3)]) / k
    dfdT = np.gradient(fg, Tg, axis=0)
    Tall = np.concatenate([x[0][:, 0] for x in data])
    w = np.histogram(Tall, bins=np.r_[Tg[0] - 1e-9, 0.5 * (Tg[1:] + Tg[:-1]), Tg[-1] + 1e-9])[0].astype(float)
    w = w / w.sum() if w.sum() > 0 else np.full(Tg.size, 1.0 / Tg.size)
    out["curve_slope_dph_per_c"] = np.sqrt(np.sum(w[:, None] * dfdT**2, axis=0)).tolist()
    out["edge_slope_dph_per_c"] = [np.abs(dfdT[0]).tolist(), np.abs(dfdT[-1]).tolist()]
    return out


_RESIDUAL_VECTORS = ("cv_rms_dph", "noise_dph", "temp_slope_dph_per_c", "rate_coeff_dph_per_cpm",
                     "curve_slope_dph_per_c", "cv_rms_rate_removed_dph")


def _check_residual(r, where):
    """The model file's ``residual`` block (what the filter covers): used, so validated to the last field."""
    if r is None:
        return None
    if not isinstance(r, dict):
        raise ValueError(f"{where}: `residual` must be a JSON object or null")

    def vec3(k, v, allow_none=False):
        if v is None and allow_none:
            return None
        ok = isinstance(v, list) and len(v) == 3 and all(isinstance(x, int | float) and not isinstance(x, bool)
                                                          and math.isfinite(x) and 0 <= x < 1e7 for x in v)
        if not ok:
            raise ValueError(f"{where}: `residual.{k}` must be 3 non-negative numbers (deg/h units), got {v!r}")
        return [float(x) for x in v]

    out = dict(r)
    known = set(_RESIDUAL_VECTORS) | {"validation", "ambients_c", "held_out_blocks", "hysteresis_dph",
                                      "rate_separable",
                                      "edge_slope_dph_per_c"}
    unknown = set(r) - known
    if unknown:
        raise ValueError(f"{where}: `residual` has unknown field(s) {', '.join(sorted(unknown))}")
    for k in _RESIDUAL_VECTORS:
        if k in r:
            out[k] = vec3(k, r[k])
    if "hysteresis_dph" in r:
        out["hysteresis_dph"] = vec3("hysteresis_dph", r["hysteresis_dph"], allow_none=True)
    if "edge_slope_dph_per_c" in r:
        e = r["edge_slope_dph_per_c"]
        if not (isinstance(e, list) and len(e) == 2):
            raise ValueError(f"{where}: `residual.edge_slope_dph_per_c` must be [low edge, high edge], got {e!r}")
        out["edge_slope_dph_per_c"] = [vec3("edge_slope_dph_per_c", x) for x in e]
    a = r.get("ambients_c", [])
    if not (isinstance(a, list) and all(isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)
                                        and -100 < x < 200 for x in a)):
        raise ValueError(f"{where}: `residual.ambients_c` must be a list of temperatures in °C, got {a!r}")
    hb = r.get("held_out_blocks", 0)
    if not (isinstance(hb, int) and not isinstance(hb, bool) and 0 <= hb < 10**9):
        raise ValueError(f"{where}: `residual.held_out_blocks` must be a whole number of blocks, got {hb!r}")
    if not isinstance(r.get("rate_separable", False), bool):
        raise ValueError(f"{where}: `residual.rate_separable` must be true or false")
    if not isinstance(r.get("validation", ""), str):
        raise ValueError(f"{where}: `residual.validation` must be a string")
    return out


#: the lags ``fit --temp-lag-s auto`` tries, s: from none to a coil three times slower than a typical FOG's
TEMP_LAG_GRID_S = (0.0, 120.0, 240.0, 360.0, 480.0, 720.0, 1200.0)


def choose_temp_lag(model, records, reference_rate=None, grid_s=TEMP_LAG_GRID_S):
    """Fit ``model`` at the lag of its input temperature that held-out data favour: the sensor leads the coil
    through ramps and soaks, and a model of the reading itself leaves that lead's misfit for the filter.

    Each lag in ``grid_s`` is scored on the records' 10 s averages with a fixed basis (eight Gaussians evenly
    over the lagged range, an affine term, the temperature rate where the model takes it, one level per run),
    least squares, held out as :func:`residual_report` holds out (leave-one-run-out, or five interleaved folds of
    120 s blocks of one run): the score is the mean over the axes of the held-out 120 s means' power relative to
    no lag (each axis counts alike, whatever its size; the block means keep the white noise out of it). The
    parabola through the best grid lag and its neighbours gives one more lag to score. A lag is kept only where it
    lowers the score by a tenth or more: a record whose temperature only drifts (one warm-up) cannot tell a lag
    from the curve's shape, and noise alone would pick one. The model is then fitted once, at that lag.

    Parameters
    ----------
    model : ThermalBiasModel
        Unfitted; its parameters (but ``temp_lag_s``) are kept.
    records : ThermalRecord or sequence of them
    reference_rate : array_like, optional
        As for :meth:`ThermalBiasModel.fit`.
    grid_s : sequence of float
        Lags to try, s (0 among them).

    Returns
    -------
    ThermalBiasModel
        Fitted at the chosen lag; ``provenance_['temp_lag']`` holds the lags tried, their scores and the choice.
    """
    from insthermal.model import as_records

    records = as_records(records)
    grid = sorted({0.0, *(float(g) for g in grid_s)})
    scores = [_lag_score(model, records, lag) for lag in grid]
    rel = _relative(scores)
    b = int(np.argmin(rel))
    if 0 < b < len(grid) - 1:
        # the vertex of the parabola through the best lag and its neighbours, scored too
        x, y = np.array(grid[b - 1:b + 2]), rel[b - 1:b + 2]
        c2, c1, _ = np.polyfit(x, y, 2)
        if c2 > 0:
            grid.append(float(np.clip(round(-c1 / (2 * c2), 1), x[0], x[2])))
            scores.append(_lag_score(model, records, grid[-1]))
            rel = _relative(scores)
    best = int(np.argmin(rel))
    if rel[best] > 0.9:
        best = 0
    chosen = type(model)(**{**model.get_params(), "temp_lag_s": grid[best]}).fit(records,
                                                                                 reference_rate=reference_rate)
    chosen.provenance_["temp_lag"] = {"lags_s": grid, "score": rel.tolist(), "chosen_s": grid[best],
                                      "scored_by": "held-out 120 s means of a fixed 8-Gaussian affine basis, "
                                                   "relative to no lag, mean over the axes"}
    return chosen


def _relative(scores):
    """Mean over the axes of each lag's misfit power relative to the first lag's (no lag), (L,); an axis with no
    misfit at no lag does not count."""
    P = np.array(scores)  # (L, 3)
    use = P[0] > 0
    return np.mean(P[:, use] / P[0, use], axis=1) if use.any() else np.ones(P.shape[0])


def _lag_score(model, records, lag, n_basis=8):
    """Held-out misfit power per axis, (3,) (rad/s)², of a fixed basis in the temperature lagged by ``lag``: the
    sum of the squared held-out 120 s means (see :func:`choose_temp_lag`)."""
    # 10 s averages (or the model's, if longer): the score is of 120 s means, and a tenth of the rows costs a tenth
    trial = type(model)(**{**model.get_params(), "temp_lag_s": lag, "average_s": max(model.average_s, 10.0)})
    data = [trial.training_data(r) for r in records]
    X = np.vstack([d[0] for d in data])
    lo, hi = X[:, 0].min(), X[:, 0].max()
    x = 2.0 * (X[:, 0] - lo) / max(hi - lo, 1e-9) - 1.0
    centres = np.linspace(-1.0, 1.0, n_basis)[:, None]
    cols = [gaussian_design(x[:, None], centres, np.full(n_basis, 2.0 / (n_basis - 1))), x[:, None]]
    if X.shape[1] > 1:
        cols.append((X[:, 1] / max(np.abs(X[:, 1]).max(), 1e-12))[:, None])
    run = np.concatenate([np.full(len(d[2]), i) for i, d in enumerate(data)])
    A = np.hstack(cols + [(run[:, None] == np.arange(len(data))[None, :]).astype(float)])
    Y = np.vstack([d[1] for d in data])
    blk = np.concatenate([((d[2] - d[2][0]) // 120.0).astype(int) for d in data])
    if len(data) >= 2:
        folds = [run == h for h in range(len(data))]
    else:
        folds = [blk % 5 == f for f in range(5)]
    if any(f.all() or not f.any() for f in folds) or np.unique(blk).size < 5:
        raise ValueError("--temp-lag-s auto needs held-out data to compare lags: a record longer than 10 min "
                         "(five folds of 120 s blocks), or two runs")
    out = np.zeros(3)
    for f in folds:
        keep = np.any(A[~f] != 0, axis=0)  # a held-out run's level column is empty in training
        beta = np.linalg.lstsq(A[~f][:, keep], Y[~f], rcond=None)[0]
        e = Y[f] - A[f][:, keep] @ beta
        e -= e.mean(axis=0)  # the held-out level (a run's turn-on bias) is the filter's
        key = run[f] * 100000 + blk[f]  # the held-out 120 s blocks
        _, inv = np.unique(key, return_inverse=True)
        cnt = np.bincount(inv)
        for a in range(3):
            out[a] += np.sum((np.bincount(inv, weights=e[:, a]) / cnt) ** 2)
    return out
