"""Model selection that does no harm: per-axis choice of the thermal model family by validation.

Real records are messy and a compensation that looks good on its training run can make the
drift worse on the next run. Given several calibration runs, every candidate family is scored
by **leave-one-run-out** validation; given one run, by **blocked time-series** validation
(contiguous blocks held out in turn — never random shuffles of correlated samples). The score
is the mean square of the 60 s-averaged residual drift on the held-out data. Per axis the best
family wins, unless it does not beat "no compensation" by a clear margin: an axis whose drift
does not repeat across runs is left uncompensated, and the report says so.

Families: ``affine`` (linear in T), ``rbf-N`` (N uniform centres, width factor w; outside the
range clamped, or continued along the edge tangent), ``rbf-N+affine`` (linear tail, evaluated as
is outside the range), each with or without the temperature-rate input. Holding out the first or last block of a warm-up
is holding out the ends of the temperature range, so the choice between clamping and an
affine tail is made by validation too.
"""

from __future__ import annotations

import copy
import json
import math
import warnings
from dataclasses import dataclass

import numpy as np

from insthermal.model import ExtrapolationWarning, ThermalBiasModel, read_model_json
from insthermal.records import ThermalRecord, block_average
from insthermal.screening import check_known_keys

__all__ = ["DEFAULT_FAMILIES", "select_model", "SelectedModel", "load_model"]

_KIND = "insthermal.SelectedModel"


def _families(rate=True):
    fam = [{"label": "affine", "n_centers": 0, "affine": True, "extrapolation": "network"}]
    for n in (3, 4, 6):
        for w in (0.7, 1.0, 1.5):
            for ex in ("clamp", "linear"):
                fam.append({"label": f"rbf-{n} w{w:g} {ex}", "n_centers": n, "width_factor": w, "extrapolation": ex})
            fam.append({"label": f"rbf-{n}+affine w{w:g}", "n_centers": n, "width_factor": w, "affine": True,
                        "extrapolation": "network"})
    out = []
    for f in fam:
        out.append({**f, "inputs": "temperature"})
        if rate:
            out.append({**f, "label": f["label"] + " +rate", "inputs": "temperature+rate"})
    return out


DEFAULT_FAMILIES = _families()


def _model(fam, base):
    kw = {k: v for k, v in base.items()}
    kw.update(inputs=fam["inputs"], n_centers=fam["n_centers"], affine=fam.get("affine", False),
              extrapolation=fam["extrapolation"], method="uniform")
    n = fam["n_centers"]
    # width in normalised units: the factor times the centre spacing 2/(n − 1)
    kw["width"] = fam["width_factor"] * 2.0 / max(n - 1, 1) if n > 0 else None
    return ThermalBiasModel(**kw)


def _score(model, rec, ref, offset_from=None, window_s=60.0):
    """Mean square (per axis) of window-averaged residual drift; offset from the held-out data or given."""
    X, g, t = model.training_data(rec)
    if ref is not None:
        g = g - ref
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ExtrapolationWarning)
        f = model.predict(X[:, 0], temp_rate_cps=X[:, 1] if X.shape[1] > 1 else None, lagged=True)
    r = g - f
    r = r - (r.mean(axis=0) if offset_from is None else offset_from)
    return _window_ms(t, r, window_s), (g - f).mean(axis=0)


def _window_ms(t, r, window_s):
    """Mean square per axis of the ``window_s`` averages of r (N, 3); a partial last window counts."""
    k = np.floor((t - t[0]) / window_s).astype(int)
    cnt = np.bincount(k)
    ok = cnt > 0
    w = np.column_stack([np.bincount(k, weights=r[:, i])[ok] / cnt[ok] for i in range(3)])
    return np.mean(w**2, axis=0)


def _splits(records, folds):
    """(train records, test record, same_run) triples: leave-one-run-out, or blocked folds of one run."""
    if len(records) > 1:
        for i in range(len(records)):
            yield [r for j, r in enumerate(records) if j != i], records[i], False
        return
    r = records[0]
    edges = np.linspace(r.t_s[0], r.t_s[-1] + 1e-9, folds + 1)
    for i in range(folds):
        test = (r.t_s >= edges[i]) & (r.t_s < edges[i + 1])
        yield [r.select(~test)], r.select(test), True


def _averaged(rec, period_s):
    t, T, g = block_average(rec.t_s, rec.temp_c, rec.gyro, period_s)
    return ThermalRecord(t, T, g, name=rec.name, gyro_unit=rec.gyro_unit)


@dataclass
class SelectedModel:
    """One chosen :class:`ThermalBiasModel` per axis (or none); the same interface as a single model.

    Attributes
    ----------
    models : list of ThermalBiasModel or None, length 3
    report : dict
        Per axis: chosen family, validation scores, and why.
    """

    models: list
    report: dict

    @property
    def enabled_(self):
        return np.array([m is not None for m in self.models])

    @property
    def _any(self):
        return next((m for m in self.models if m is not None), None)

    @property
    def uses_rate(self):
        """True if any axis's model takes the temperature rate."""
        return any(m is not None and m.uses_rate for m in self.models)

    @property
    def average_s(self):
        return next((m.average_s for m in self.models if m is not None), 1.0)

    @property
    def temp_lag_s(self):
        """The lag of the input temperature, s: one for the three axes (one sensor; their fit shares it)."""
        lags = {float(m.temp_lag_s) for m in self.models if m is not None}
        if len(lags) > 1:
            raise ValueError(f"the axes' models lag their temperature input differently ({sorted(lags)} s): one "
                             "temperature sensor has one lag")
        return lags.pop() if lags else 0.0

    def input_temperature(self, t_s, temp_c):
        """The temperature the axes' models take, (N,) °C (:meth:`ThermalBiasModel.input_temperature`)."""
        self.temp_lag_s  # noqa: B018  (one lag, or a clear error)
        m = self._any
        return np.asarray(temp_c, dtype=float) if m is None else m.input_temperature(t_s, temp_c)

    @property
    def x_lo_(self):
        return np.array([min(m.x_lo_[0] for m in self.models if m is not None)]) if self._any else np.array([np.nan])

    @property
    def x_hi_(self):
        return np.array([max(m.x_hi_[0] for m in self.models if m is not None)]) if self._any else np.array([np.nan])

    @property
    def reference_(self):
        """'given' where every axis's model was fitted against a known reference rate, else 'run-mean'."""
        refs = {getattr(m, "reference_", "run-mean") for m in self.models if m is not None}
        return "given" if refs == {"given"} else "run-mean"

    @property
    def residual_(self):
        """What each axis's fit measured of its own error (:attr:`ThermalBiasModel.residual_`), axis by axis.

        A vector field takes axis i from axis i's model; an axis with no model, or whose model measured nothing,
        is NaN there (the filter then covers that axis from the datasheet, as without a model). The calibration
        ambients are the union over the axes, and per axis in ``axis_ambients_c`` (a recalibrated axis has seen
        its field runs' ambients, a kept one has not). None where no axis measured anything.
        """
        from insthermal.residual import _RESIDUAL_VECTORS

        reps = [None if m is None else getattr(m, "residual_", None) for m in self.models]
        reps = [r if isinstance(r, dict) and "cv_rms_dph" in r else None for r in reps]
        if all(r is None for r in reps):
            return None
        got = [r for r in reps if r is not None]
        out = {"validation": "; ".join(dict.fromkeys(r["validation"] for r in got)),
               "axis_ambients_c": [list(r.get("ambients_c", [])) if r is not None else [] for r in reps],
               "held_out_blocks": min(int(r.get("held_out_blocks", 0)) for r in got),
               "rate_separable": all(bool(r.get("rate_separable", False)) for r in got)}
        out["ambients_c"] = sorted({float(a) for amb in out["axis_ambients_c"] for a in amb})

        def axis(r, i, k):
            if r is None:
                return math.nan
            v = r.get(k)
            if v is None and k == "cv_rms_rate_removed_dph":
                v = r["cv_rms_dph"]  # not separable on this axis: nothing was removed
            return 0.0 if v is None else float(v[i])

        for k in _RESIDUAL_VECTORS + ("hysteresis_dph",):
            if any(k in r and r[k] is not None for r in got):
                out[k] = [axis(r, i, k) for i, r in enumerate(reps)]
        if any("edge_slope_dph_per_c" in r for r in got):
            def edge(r, e, i):
                ok = r is not None and "edge_slope_dph_per_c" in r
                return float(r["edge_slope_dph_per_c"][e][i]) if ok else math.nan

            out["edge_slope_dph_per_c"] = [[edge(r, e, i) for i, r in enumerate(reps)] for e in (0, 1)]
        return out

    @property
    def train_nmse_(self):
        return np.array([m.train_nmse_[i] if m is not None else np.nan for i, m in enumerate(self.models)])

    @property
    def nets_(self):
        return [m.nets_[i] if m is not None else None for i, m in enumerate(self.models)]

    def predict(self, temp_c, t_s=None, temp_rate_cps=None, return_extrapolated=False, gyro_unit="rad/s",
                lagged=False):
        """Bias (N, 3) in ``gyro_unit`` (rad/s by default) from each axis's own model (0 where none); flags where
        any axis extrapolates. ``lagged``: ``temp_c`` is already the input temperature (:meth:`input_temperature`)."""
        T = np.asarray(temp_c, dtype=float)
        out = np.zeros((T.size, 3))
        flags = np.zeros(T.size, dtype=bool)
        done = {}
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ExtrapolationWarning)  # one warning below, not one per axis
            for i, m in enumerate(self.models):
                if m is None:
                    continue
                if id(m) not in done:
                    done[id(m)] = m.predict(T, t_s, temp_rate_cps, return_extrapolated=True, lagged=lagged)
                b, f = done[id(m)]
                out[:, i] = b[:, i]
                flags |= f
        if flags.any():
            warnings.warn(
                f"{int(flags.sum())} of {flags.size} samples outside the calibrated range of at least one axis "
                f"(temperature {self.x_lo_[0]:.2f}–{self.x_hi_[0]:.2f} °C; given {T.min():.2f}–{T.max():.2f} °C)",
                ExtrapolationWarning, stacklevel=2)
        if gyro_unit != "rad/s":
            from insthermal.units import gyro_unit_factor

            out /= gyro_unit_factor(gyro_unit)
        return (out, flags) if return_extrapolated else out

    def compensate(self, gyro, temp_c, t_s=None, temp_rate_cps=None, gyro_unit="rad/s"):
        """``ω − f(T)`` with each axis's model, (N, 3), taken and returned in ``gyro_unit``."""
        g = np.asarray(gyro, dtype=float)
        if g.shape != (np.shape(temp_c)[0], 3):
            raise ValueError(f"`gyro` must have shape ({np.shape(temp_c)[0]}, 3), got {g.shape}")
        return g - self.predict(temp_c, t_s, temp_rate_cps, gyro_unit=gyro_unit)

    def to_dict(self):
        return {"format_version": 1, "kind": _KIND, "report": copy.deepcopy(self.report),
                "axes": [None if m is None else m.to_dict() for m in self.models]}

    def save(self, path):
        """Write the model file (JSON) through a temporary file beside it."""
        from insthermal.fileio import atomic_write

        text = json.dumps(self.to_dict(), indent=1, allow_nan=False)
        atomic_write(path, lambda fh: fh.write(text))

    @classmethod
    def from_dict(cls, d, where="model"):
        if d.get("format_version") != 1:
            raise ValueError(f"{where}: unsupported format_version {d.get('format_version')!r}")
        check_known_keys(d, ("format_version", "kind", "report", "axes"), where)
        axes = d.get("axes")
        if not isinstance(axes, list) or len(axes) != 3:
            raise ValueError(f"{where}: `axes` must list 3 axes")
        models = [None if a is None else ThermalBiasModel.from_dict(a, where=f"{where}: axis {i}")
                  for i, a in enumerate(axes)]
        rep = d.get("report", {})
        if not isinstance(rep, dict) or not isinstance(rep.get("axes", {}), dict):
            raise ValueError(f"{where}: `report` must be a JSON object with an `axes` object")
        return cls(models, rep)


def load_model(path):
    """Load a model file written by ``insthermal fit`` (single or selected per axis); never a pickle."""
    d = read_model_json(path)
    if isinstance(d, dict) and d.get("kind") == _KIND:
        return SelectedModel.from_dict(d, where=f"model file {path}")
    return ThermalBiasModel.from_dict(d, where=f"model file {path}")


def select_model(records, reference_rate=None, families=None, folds=5, margin=0.8, tolerance=1.25, window_s=60.0,
                 **base):
    """Choose, per axis, the family with the best held-out drift — or none.

    Parameters
    ----------
    records : ThermalRecord or sequence of ThermalRecord
        Calibration runs. Several: leave-one-run-out; one: ``folds`` contiguous blocks.
    reference_rate : array_like (3,), optional
        Known true rate to subtract (rad/s).
    families : list of dict, optional
        Candidates (default :data:`DEFAULT_FAMILIES`).
    folds : int
        Blocks for a single run (≥ 2).
    margin : float
        An axis is compensated only if the best validation score is below ``margin`` times
        that of no compensation (mean-square ratio; 0.8 ≈ 11 % lower drift RMS).
    tolerance : float
        Among families scoring within this factor of the best (mean square), the simplest is
        chosen (fewest centres, no tail, no rate input).
    window_s : float
        Averaging window of the drift score, s.
    **base
        Other :class:`ThermalBiasModel` parameters (robust, median_window, average_s, ...).

    Returns
    -------
    SelectedModel
    """
    if isinstance(records, ThermalRecord):
        records = [records]
    records = list(records)
    if not records:
        raise ValueError("`records` must not be empty")
    if int(folds) != folds or folds < 2:
        raise ValueError(f"`folds` must be an integer ≥ 2, got {folds!r}")
    fams = families or DEFAULT_FAMILIES
    # average once (every candidate fit would repeat it): 1 s blocks of the raw records
    avg_s = base.get("average_s", 1.0)
    records = [_averaged(r, avg_s) for r in records]
    base = {**base, "average_s": avg_s}
    ref = None if reference_rate is None else np.asarray(reference_rate, dtype=float)
    none_score = np.zeros(3)
    scores = np.full((len(fams), 3), np.inf)
    splits = list(_splits(records, int(folds)))
    for train, test, same_run in splits:
        # no compensation: the drift itself (around the level of the held-out data, or of its own run)
        probe = ThermalBiasModel(**base)
        X, g, t = probe.training_data(test)
        if ref is not None:
            g = g - ref
        off = None
        if same_run:
            _, g_tr, _ = probe.training_data(train[0])
            off = (g_tr - (ref if ref is not None else 0)).mean(axis=0)
        none_score += _window_ms(t, g - (g.mean(axis=0) if off is None else off), window_s)
    cache = {}
    for j, fam in enumerate(fams):
        total = np.zeros(3)
        key = tuple(sorted((k, v) for k, v in fam.items() if k not in ("label", "extrapolation")))
        try:
            for s_i, (train, test, same_run) in enumerate(splits):
                # families that differ only in extrapolation share their fit
                if (key, s_i) not in cache:
                    cache[(key, s_i)] = _model(fam, base).fit(train, reference_rate=ref)
                m = cache[(key, s_i)]
                m.extrapolation = fam["extrapolation"]
                off = None
                if same_run:
                    _, off = _score(m, train[0], ref, None, window_s)
                s, _ = _score(m, test, ref, off, window_s)
                total += s
        except ValueError:  # e.g. too few samples for this family in a fold
            continue
        scores[j] = total
    report = {"validation": "leave-one-run-out" if len(records) > 1 else f"blocked, {folds} folds",
              "runs": len(records), "score": "RMS of 60 s-averaged held-out drift [deg/h]", "axes": {}}
    dph = np.pi / 180 / 3600
    chosen = []
    complexity = np.array([f["n_centers"] + (1 if f.get("affine") else 0) + (3 if f["inputs"] != "temperature" else 0)
                           for f in fams])
    for ax in range(3):
        # the simplest family within `tolerance` of the best score: validation on a few runs flatters
        # flexible models, and the next run may leave the range they were validated on
        best_all = np.min(scores[:, ax])
        near = np.flatnonzero(scores[:, ax] <= tolerance * best_all)
        j = int(near[np.lexsort((scores[near, ax], complexity[near]))[0]]) if near.size else 0
        best, none = scores[j, ax] / len(splits), none_score[ax] / len(splits)
        rms_best, rms_none = float(np.sqrt(best) / dph), float(np.sqrt(none) / dph)
        ok = np.isfinite(best) and best < margin * none
        chosen.append(j if ok else None)
        report["axes"]["xyz"[ax]] = {
            "family": fams[j]["label"] if ok else "none",
            "held_out_drift_rms_dph": {"uncompensated": rms_none, "best": rms_best},
            "compensated": bool(ok),
            "why": ("held-out drift reduced %.1f×" % (rms_none / rms_best)) if ok else
                   ("not compensated: no family reduces the held-out drift (%.4f → %.4f deg/h); the drift does not "
                    "repeat across the calibration data" % (rms_none, rms_best)),
        }
    models = [None] * 3
    fitted = {}
    for ax, j in enumerate(chosen):
        if j is None:
            continue
        if j not in fitted:
            fitted[j] = _model(fams[j], base).fit(records, reference_rate=ref)
        models[ax] = fitted[j]
    return SelectedModel(models, report)
