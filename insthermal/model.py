"""ThermalBiasModel: one RBF network per gyro axis from temperature (and its rate) to bias.

Paper method (Yang, Xu & Xu 2010): average the 100 Hz gyro to the 1 Hz temperature,
normalise input and target to [−1, 1], fit a 1-input, 4-centre Gaussian RBF network
per axis, compensate ``W = ω − f(T)``.

What the target is: a static record measures earth rate as well as bias, and
compensation must not remove earth rate. With ``reference_rate`` (rad/s per axis,
e.g. :func:`insthermal.earth`-based earth-rate projection) the target is
``ω − reference``; by default it is the drift relative to each run's own level,
and the constant part is left to the EKF. Runs are fitted together with one
offset per run (turn-on bias differs between runs, the thermal shape repeats).
"""

from __future__ import annotations

import copy
import datetime as _dt
import json
import math
import warnings

import numpy as np

from insthermal.rbf import RBFNetwork
from insthermal.records import ThermalRecord, block_average, lagged_temperature, temperature_rate
from insthermal.residual import _check_residual, check_calibration_data
from insthermal.screening import check_known_keys, is_positive_number, real_array
from insthermal.units import gyro_unit_factor

__all__ = ["ThermalBiasModel", "ExtrapolationWarning", "FORMAT_VERSION", "INPUTS", "as_records"]

FORMAT_VERSION = 1
INPUTS = ("temperature", "temperature+rate")
EXTRAPOLATIONS = ("clamp", "linear", "network")
_KIND = "insthermal.ThermalBiasModel"
_UNITS = {"temperature": "degC", "temperature_rate": "degC/s", "bias": "rad/s"}


def as_records(records, gyro_unit="rad/s"):
    """Records from what a user has: ThermalRecord(s), (t_s, temp_c, gyro) tuples, pandas DataFrames, or a list.

    Arrays and DataFrames are in ``gyro_unit`` (and °C); ThermalRecords are SI already.
    """
    def one(r, i):
        if isinstance(r, ThermalRecord):
            return r
        if hasattr(r, "columns") and hasattr(r, "__getitem__"):
            return ThermalRecord.from_frame(r, gyro_unit=gyro_unit, name=f"DataFrame {i}")
        if isinstance(r, tuple) and len(r) == 3:
            return ThermalRecord.from_arrays(*r, gyro_unit=gyro_unit, name=f"arrays {i}")
        raise ValueError(f"`records` item {i}: expected a ThermalRecord, a (t_s, temp_c, gyro) tuple or a DataFrame, "
                         f"got {type(r).__name__}")

    if isinstance(records, ThermalRecord) or (isinstance(records, tuple) and len(records) == 3
                                               and not isinstance(records[0], ThermalRecord | tuple)) \
            or hasattr(records, "columns"):
        records = [records]
    out = [one(r, i) for i, r in enumerate(list(records))]
    if not out:
        raise ValueError("`records` must not be empty")
    return out








class ExtrapolationWarning(UserWarning):
    """Prediction asked for inputs outside the calibrated range."""


def _huber_weights(r, k=1.345):
    s = 1.4826 * np.median(np.abs(r - np.median(r)))
    if s == 0:
        return np.ones_like(r)
    a = np.abs(r) / (k * s)
    return np.where(a <= 1, 1.0, 1.0 / np.maximum(a, 1e-300))


class ThermalBiasModel:
    """Per-axis RBF model of the thermal gyro bias.

    Parameters
    ----------
    method : {'uniform', 'ols'}
        Centre placement (:class:`insthermal.rbf.RBFNetwork`). Paper: 'uniform'.
    n_centers : int
        Centres for 'uniform' (paper: 4).
    width : float, optional
        Gaussian width in normalised input units (default: centre spacing).
    rho : float
        OLS stop tolerance.
    max_centers : int
        OLS cap.
    inputs : {'temperature', 'temperature+rate'}
        Network inputs; the rate is the smoothed dT/dt (°C/s).
    affine : bool
        Affine tail so the model extrapolates linearly (not in the paper).
    average_s : float
        Block averaging before the fit, s (paper: 1 s).
    rate_window_s : float
        Window of the temperature-rate smoother, s.
    extrapolation : {'clamp', 'linear', 'network'}
        Outside the calibrated range: hold the inputs at the range edge (``clamp``),
        continue along the tangent of the fitted curve at the edge (``linear``), or
        evaluate the network as it is (``network``: decays to w0 without the affine
        tail). All warn.
    robust : {None, 'huber'}
        Huber IRLS weights in the fit (spikes, handling).
    median_window : int
        Odd length of a median pre-filter on the averaged gyro (0 = none).

    Attributes
    ----------
    nets_ : list of RBFNetwork, length 3
    enabled_ : ndarray of bool, shape (3,)
        Axes that are compensated (model selection may switch one off).
    x_lo_, x_hi_ : ndarray, shape (d,)
        Calibrated input range (°C, and °C/s for the rate).
    y_mid_, y_half_ : ndarray, shape (3,)
        Target normalisation, rad/s.
    train_nmse_ : ndarray, shape (3,)
        Normalised training MSE (targets scaled to [−1, 1]; paper: < 1e-3).
    downweighted_ : ndarray of int, shape (3,)
        Samples given weight < 1 by the robust fit.
    provenance_ : dict
    """

    def __init__(self, method="uniform", n_centers=4, width=None, rho=0.01, max_centers=30,
                 inputs="temperature", affine=False, average_s=1.0, rate_window_s=120.0,
                 extrapolation="clamp", robust=None, median_window=0, temp_lag_s=0.0):
        self.method = method
        self.n_centers = n_centers
        self.width = width
        self.rho = rho
        self.max_centers = max_centers
        self.inputs = inputs
        self.affine = affine
        self.average_s = average_s
        self.rate_window_s = rate_window_s
        self.extrapolation = extrapolation
        self.robust = robust
        self.median_window = median_window
        self.temp_lag_s = temp_lag_s

    # ------------------------------------------------------------------ params
    def get_params(self):
        """Constructor parameters as a dict."""
        keys = ("method", "n_centers", "width", "rho", "max_centers", "inputs", "affine", "average_s",
                "rate_window_s", "extrapolation", "robust", "median_window", "temp_lag_s")
        return {k: getattr(self, k) for k in keys}

    def _check_params(self):
        if self.inputs not in INPUTS:
            raise ValueError(f"`inputs` must be one of {INPUTS}, got {self.inputs!r}")
        if self.extrapolation not in EXTRAPOLATIONS:
            raise ValueError(f"`extrapolation` must be one of {EXTRAPOLATIONS}, got {self.extrapolation!r}")
        if self.robust not in (None, "huber"):
            raise ValueError(f"`robust` must be None or 'huber', got {self.robust!r}")
        if not (is_positive_number(self.average_s) and self.average_s >= 1e-6):
            # below a microsecond no record is sampled (and the held-out blocks' row indices overflow)
            raise ValueError(f"`average_s` (--average-s) must be a number of seconds ≥ 1e-6, got {self.average_s!r}")
        if not (is_positive_number(self.rate_window_s) and self.rate_window_s <= 1e6):
            # a rate model's predictions depend on it: true, text or 0 (a model file's edit) would change them
            raise ValueError(f"`rate_window_s` must be a number of seconds in (0, 1e6], got {self.rate_window_s!r}")
        self._new_net()._check_params()  # the network's parameters, as its own fit checks them
        lag = self.temp_lag_s
        if not (isinstance(lag, int | float) and not isinstance(lag, bool) and math.isfinite(lag) and 0 <= lag <= 1e5):
            raise ValueError(f"`temp_lag_s` (--temp-lag-s) must be a number of seconds in [0, 1e5], got {lag!r}")
        mw = self.median_window
        if not (isinstance(mw, int | float) and not isinstance(mw, bool) and math.isfinite(mw)) \
                or int(mw) != mw or mw < 0 or (
                self.median_window and self.median_window % 2 == 0):
            raise ValueError(f"`median_window` must be 0 or an odd positive integer, got {self.median_window!r}")

    @property
    def uses_rate(self):
        """True when dT/dt is a network input."""
        return self.inputs == "temperature+rate"

    # ---------------------------------------------------------------- features
    def input_temperature(self, t_s, temp_c):
        """The temperature the networks take, shape (N,) °C: the reading through the model's lag
        (:func:`insthermal.temperature.lagged_temperature`, ``temp_lag_s``; the reading itself without one)."""
        if not self.temp_lag_s:
            return real_array(temp_c, "temp_c")
        if t_s is None:
            raise ValueError(f"this model lags its temperature input by {self.temp_lag_s:g} s: pass `t_s`")
        return lagged_temperature(t_s, temp_c, self.temp_lag_s)

    def features(self, temp_c, t_s=None, temp_rate_cps=None, lagged=False):
        """Raw (un-normalised) inputs, shape (N, d): temperature °C and, if used, dT/dt °C/s.

        Parameters
        ----------
        temp_c : array_like, shape (N,)
        t_s : array_like, shape (N,), optional
            Needed to compute the rate when ``temp_rate_cps`` is not given, and the lag of a model with one.
        temp_rate_cps : array_like, shape (N,), optional
            Rate of the input temperature, °C/s.
        lagged : bool
            ``temp_c`` is already the input temperature (:meth:`input_temperature` of a whole record, so that
            pieces of it are not lagged each from their own start).
        """
        T = real_array(temp_c, "temp_c")
        if T.ndim != 1:
            raise ValueError(f"`temp_c` must have shape (N,), got {T.shape}")
        if not np.all(np.isfinite(T)):
            raise ValueError(f"`temp_c` contains {int((~np.isfinite(T)).sum())} non-finite values")
        if self.temp_lag_s and not lagged:
            if t_s is not None and np.shape(t_s) != T.shape:
                raise ValueError(f"`t_s` must have shape {T.shape}, got {np.shape(t_s)}")
            T = self.input_temperature(t_s, T)
        if not self.uses_rate:
            return T[:, None]
        if temp_rate_cps is None:
            if t_s is None:
                raise ValueError("this model uses the temperature rate: pass `t_s` or `temp_rate_cps`")
            t = real_array(t_s, "t_s")
            if t.shape != T.shape:
                raise ValueError(f"`t_s` must have shape {T.shape}, got {t.shape}")
            if np.any(np.diff(t) <= 0):
                raise ValueError("`t_s` must be strictly increasing")
            r = temperature_rate(t, T, self.rate_window_s)
        else:
            r = real_array(temp_rate_cps, "temp_rate_cps")
            if r.shape != T.shape or not np.all(np.isfinite(r)):
                raise ValueError(f"`temp_rate_cps` must be finite with shape {T.shape}")
        return np.column_stack([T, r])

    def training_data(self, record):
        """Averaged inputs and gyro of one record: (features (K, d), gyro (K, 3) rad/s, t_s (K,))."""
        T_in = self.input_temperature(record.t_s, record.temp_c)
        t, T, g = block_average(record.t_s, T_in, record.gyro, self.average_s)
        if self.median_window:
            from scipy.ndimage import median_filter

            g = median_filter(g, size=(int(self.median_window), 1), mode="nearest")
        # the rate is taken from the full-rate temperature, then averaged like the gyro
        if self.uses_rate:
            r_full = temperature_rate(record.t_s, T_in, self.rate_window_s)
            _, r, _ = block_average(record.t_s, r_full, record.gyro, self.average_s)
            X = np.column_stack([T, r])
        else:
            X = T[:, None]
        return X, g, t

    # --------------------------------------------------------------------- fit
    def fit(self, records, reference_rate=None, gyro_unit="rad/s", sample_weight=None):
        """Fit the three axis networks.

        Parameters
        ----------
        records : ThermalRecord, (t_s, temp_c, gyro) tuple, pandas DataFrame, or a sequence of them
            Separate runs, fitted together (one offset per run; no averaging across runs). Arrays and
            DataFrames (columns ``time_s, temperature_c, gyro_x..z``) are in ``gyro_unit``.
        reference_rate : array_like, shape (3,) or (R, 3), optional
            Known true rate per axis (rad/s) to subtract, e.g. the earth-rate
            projection; per record if 2-D. Default: drift relative to each run's level.
        gyro_unit : str
            Unit of gyro arrays / DataFrames given here (records are SI already).
        sample_weight : sequence of ndarray, shape (N_i, 3), optional
            Per record, per sample and axis, non-negative weights (1/σ², relative): averaged with the
            samples. Used by field recalibration to weigh the filter's estimates by their σ.

        Returns
        -------
        self
        """
        self._check_params()
        records = as_records(records, gyro_unit)
        ref = None
        if reference_rate is not None:
            ref = np.asarray(reference_rate, dtype=float)
            if ref.shape == (3,):
                ref = np.tile(ref, (len(records), 1))
            if ref.shape != (len(records), 3) or not np.all(np.isfinite(ref)):
                raise ValueError(f"`reference_rate` must be finite, shape (3,) or ({len(records)}, 3), got "
                                 f"{np.shape(reference_rate)}")
        if sample_weight is not None and len(sample_weight) != len(records):
            raise ValueError(f"`sample_weight` must hold one array per record ({len(records)}), got "
                             f"{len(sample_weight)}")
        Xs, Ys, G, Ws = [], [], [], []
        for i, rec in enumerate(records):
            X, g, _ = self.training_data(rec)
            if sample_weight is not None:
                w = np.asarray(sample_weight[i], dtype=float)
                if w.shape != (len(rec), 3) or np.any(~(w >= 0)) or not np.all(np.isfinite(w)):
                    raise ValueError(f"`sample_weight[{i}]` must be ({len(rec)}, 3) non-negative finite numbers")
                _, _, wa = block_average(rec.t_s, rec.temp_c, w, self.average_s)
                if wa.shape[0] != X.shape[0]:
                    raise ValueError("`sample_weight` does not align with the averaged samples")
                Ws.append(wa)
            if ref is not None:
                g = g - ref[i]
            Xs.append(X)
            Ys.append(g)
            G.append(np.full(X.shape[0], i))
        X, Y, groups = np.vstack(Xs), np.vstack(Ys), np.concatenate(G)
        W = np.vstack(Ws) if Ws else None
        need = max(int(self.n_centers) if self.method == "uniform" else 1, 1) + len(records)
        if X.shape[0] < need:
            raise ValueError(
                f"{X.shape[0]} averaged samples (average_s={self.average_s} s) are fewer than the "
                f"{need} parameters to fit ({self.n_centers} centres + {len(records)} run offset(s))"
            )
        if sample_weight is None and self._cv:
            check_calibration_data(records, X, need + 1 + int(bool(self.affine)), self.average_s)
        lo, hi = X.min(axis=0), X.max(axis=0)
        # the calibrated temperature range is what the sensor showed (through the lag), not only its 1 s averages
        T_in = [self.input_temperature(r.t_s, r.temp_c) for r in records]
        lo[0] = min(lo[0], min(float(T.min()) for T in T_in))
        hi[0] = max(hi[0], max(float(T.max()) for T in T_in))
        if hi[0] - lo[0] < 1e-3:
            raise ValueError(
                f"temperature is constant ({lo[0]:.3f} °C) over the training data: nothing to fit"
            )
        if self.uses_rate and hi[1] - lo[1] <= 0:
            raise ValueError("temperature rate is constant over the training data: use inputs='temperature'")
        self.x_lo_, self.x_hi_ = lo, hi
        ymin, ymax = Y.min(axis=0), Y.max(axis=0)
        self.y_mid_ = (ymax + ymin) / 2
        self.y_half_ = np.where(ymax > ymin, (ymax - ymin) / 2, 1.0)
        Xn = self._normalise_x(X, clamp=False)
        Yn = (Y - self.y_mid_) / self.y_half_
        self.nets_, self.train_nmse_, self.downweighted_ = [], np.zeros(3), np.zeros(3, dtype=int)
        # the three axes share their inputs: compute the OLS candidate activations once
        cands = self._new_net().candidate_design(Xn) if self.method == "ols" else None
        for ax in range(3):
            net = self._new_net()
            w = None
            w0 = None if W is None else W[:, ax]
            net.fit(Xn, Yn[:, ax], groups=groups, candidates=cands, sample_weight=w0)
            if self.robust == "huber":
                for _ in range(20):
                    r = Yn[:, ax] - net.predict(Xn, groups=groups)
                    w_new = _huber_weights(r)
                    if w is not None and np.max(np.abs(w_new - w)) < 1e-4:
                        break
                    w = w_new
                    net.fit(Xn, Yn[:, ax], groups=groups, sample_weight=w if w0 is None else w * w0, candidates=cands)
                self.downweighted_[ax] = int(np.sum(w < 1.0)) if w is not None else 0
            fit_g = net.predict(Xn, groups=groups)
            res = Yn[:, ax] - fit_g
            self.train_nmse_[ax] = float(np.mean(res**2 if w is None else res[w >= 1.0] ** 2))
            if reference_rate is None:
                # drift relative to the run level: the prediction (w0 in place of the run offsets) has zero
                # mean over the training data
                mean_pred = float(np.mean(fit_g - net.group_offsets_[groups])) + net.bias_
                net.bias_ -= mean_pred + self.y_mid_[ax] / self.y_half_[ax]
            self.nets_.append(net)
        self.enabled_ = np.ones(3, dtype=bool)
        self.reference_ = "given" if ref is not None else "run-mean"
        self.provenance_ = {
            "created_utc": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
            "records": [
                {"name": r.name, "samples": len(r), "t0_s": float(r.t_s[0]), "t1_s": float(r.t_s[-1]),
                 "temp_min_c": float(r.temp_c.min()), "temp_max_c": float(r.temp_c.max())}
                for r in records
            ],
            "averaged_samples": int(X.shape[0]),
            "reference": self.reference_,
            "reference_rate_rps": None if ref is None else ref.tolist(),
        }
        self.residual_ = None
        if self._cv:
            self.residual_ = self._residual_report(records, ref, sample_weight)
        return self

    _cv = True  # the held-out fits of _residual_report set it False on their copies

    def _residual_report(self, records, ref, sample_weight):
        """The held-out residual report (:func:`insthermal.residual.residual_report`)."""
        from insthermal.residual import residual_report

        return residual_report(self, records, ref)

    def _new_net(self):
        return RBFNetwork(method=self.method, n_centers=self.n_centers, width=self.width, rho=self.rho,
                          max_centers=self.max_centers, affine=self.affine)

    def _check_fitted(self):
        if not hasattr(self, "nets_"):
            raise RuntimeError("this ThermalBiasModel is not fitted yet: call fit() or load()")

    def _normalise_x(self, X, clamp):
        span = np.where(self.x_hi_ > self.x_lo_, self.x_hi_ - self.x_lo_, 1.0)
        Xn = 2.0 * (X - self.x_lo_) / span - 1.0
        return np.clip(Xn, -1.0, 1.0) if clamp else Xn

    # ----------------------------------------------------------------- predict
    def extrapolated(self, temp_c, t_s=None, temp_rate_cps=None, lagged=False):
        """Boolean flags (N,): inputs outside the calibrated range."""
        self._check_fitted()
        return self._out_of_range(self.features(temp_c, t_s, temp_rate_cps, lagged))

    def _out_of_range(self, X):
        tol = 1e-9 * np.maximum(1.0, np.abs(self.x_hi_))
        return np.any((X < self.x_lo_ - tol) | (X > self.x_hi_ + tol), axis=1)

    def predict(self, temp_c, t_s=None, temp_rate_cps=None, return_extrapolated=False, gyro_unit="rad/s",
                lagged=False):
        """Predicted thermal gyro bias, in ``gyro_unit`` (rad/s by default).

        Parameters
        ----------
        temp_c : array_like, shape (N,)
            Temperature, °C.
        t_s : array_like, shape (N,), optional
            Time, s (for the rate input, and for the lag of a model with ``temp_lag_s``).
        temp_rate_cps : array_like, shape (N,), optional
            Rate of the input temperature, °C/s (instead of ``t_s``).
        return_extrapolated : bool
            Also return the (N,) flags of samples outside the calibrated range.
        gyro_unit : str
            Unit of the returned bias: rad/s (default), deg/h, deg/s, mdeg/s, mrad/s.
        lagged : bool
            ``temp_c`` is already the model's input temperature (see :meth:`features`).

        Returns
        -------
        bias : ndarray, shape (N, 3)
            In ``gyro_unit``. Axes switched off by model selection predict 0.
        extrapolated : ndarray of bool, shape (N,), optional

        Warns
        -----
        ExtrapolationWarning
            If any input is outside the calibrated range.
        """
        self._check_fitted()
        X = self.features(temp_c, t_s, temp_rate_cps, lagged)
        flags = self._out_of_range(X)
        if flags.any():
            tol = 1e-9 * np.maximum(1.0, np.abs(self.x_hi_))
            out_d = np.any((X < self.x_lo_ - tol) | (X > self.x_hi_ + tol), axis=0)
            parts = []
            if out_d[0]:
                lag = f" (the reading through the model's {self.temp_lag_s:g} s lag)" if self.temp_lag_s else ""
                parts.append(f"temperature{lag} {self.x_lo_[0]:.2f}–{self.x_hi_[0]:.2f} °C; given "
                             f"{float(X[:, 0].min()):.2f}–{float(X[:, 0].max()):.2f} °C")
            if self.uses_rate and out_d[1]:
                parts.append(f"temperature rate {60 * self.x_lo_[1]:.3f}–{60 * self.x_hi_[1]:.3f} °C/min; given "
                             f"{60 * float(X[:, 1].min()):.3f}–{60 * float(X[:, 1].max()):.3f} °C/min")
            warnings.warn(
                f"{int(flags.sum())} of {flags.size} samples outside the calibrated range ({'; '.join(parts)}); "
                f"extrapolation='{self.extrapolation}'",
                ExtrapolationWarning,
                stacklevel=2,
            )
        Xn = self._normalise_x(X, clamp=False)
        out = np.zeros((X.shape[0], 3))
        for ax in range(3):
            if self.enabled_[ax]:
                out[:, ax] = (self._net_out(ax, Xn, flags) * self.y_half_[ax]) + self.y_mid_[ax]
        if gyro_unit != "rad/s":
            out /= gyro_unit_factor(gyro_unit)
        return (out, flags) if return_extrapolated else out

    def _net_out(self, ax, Xn, flags):
        """Normalised network output with the chosen extrapolation outside [−1, 1]."""
        net = self.nets_[ax]
        if self.extrapolation == "network" or not flags.any():
            return net.predict(Xn)
        Xc = np.clip(Xn, -1.0, 1.0)
        y = net.predict(Xc)
        if self.extrapolation == "linear":
            # tangent continuation: the slope of the fitted curve at the edge, by an inward difference
            h = 1e-4
            for d in range(Xn.shape[1]):
                off = Xn[:, d] - Xc[:, d]
                m = off != 0
                if m.any():
                    Xi = Xc[m].copy()
                    step = -np.sign(off[m]) * h
                    Xi[:, d] += step
                    slope = (y[m] - net.predict(Xi)) / (-step)
                    y[m] += slope * off[m]
        return y

    def compensate(self, gyro, temp_c, t_s=None, temp_rate_cps=None, gyro_unit="rad/s"):
        """Compensated gyro ``W = ω − f(T)`` (paper), shape (N, 3), taken and returned in ``gyro_unit``."""
        g = np.asarray(gyro, dtype=float)
        n = np.shape(temp_c)[0] if np.ndim(temp_c) == 1 else None
        if g.shape != (n, 3):
            raise ValueError(f"`gyro` must have shape ({n}, 3) matching `temp_c`, got {g.shape}")
        from insthermal.screening import check_plausible_rate

        check_plausible_rate(g * gyro_unit_factor(gyro_unit), gyro_unit, "compensate")
        return g - self.predict(temp_c, t_s, temp_rate_cps, gyro_unit=gyro_unit)

    # --------------------------------------------------------------------- I/O
    def to_dict(self):
        """JSON-ready dict with every number needed to predict and the fit's provenance."""
        self._check_fitted()
        return {
            "format_version": FORMAT_VERSION,
            "kind": _KIND,
            "units": dict(_UNITS),
            "params": self.get_params(),
            "normalisation": {
                "x_lo": self.x_lo_.tolist(), "x_hi": self.x_hi_.tolist(),
                "y_mid": self.y_mid_.tolist(), "y_half": self.y_half_.tolist(),
            },
            "valid_range": {"temperature_c": [float(self.x_lo_[0]), float(self.x_hi_[0])],
                            **({"temperature_rate_cps": [float(self.x_lo_[1]), float(self.x_hi_[1])]}
                               if self.uses_rate else {})},
            "axes": [{"axis": a, "enabled": bool(self.enabled_[a]), "network": self.nets_[a].to_dict()}
                     for a in range(3)],
            "metrics": {"train_nmse": self.train_nmse_.tolist(), "downweighted": self.downweighted_.tolist()},
            # copies: editing the dict must not edit the model
            "selection": copy.deepcopy(getattr(self, "selection_", None)),
            "residual": copy.deepcopy(getattr(self, "residual_", None)),
            "provenance": copy.deepcopy(self.provenance_),
        }

    def save(self, path):
        """Write the model as versioned JSON (floats round-trip exactly), through a temporary file beside it."""
        from insthermal.fileio import atomic_write

        text = json.dumps(self.to_dict(), indent=1, allow_nan=False)
        atomic_write(path, lambda fh: fh.write(text))

    @classmethod
    def from_dict(cls, d, where="model"):
        """Rebuild a fitted model from :meth:`to_dict` output, validating every field."""
        if not isinstance(d, dict):
            raise ValueError(f"{where}: expected a JSON object at top level")
        if d.get("kind") != _KIND:
            raise ValueError(f"{where}: not an insthermal model file (kind={d.get('kind')!r})")
        v = d.get("format_version")
        if v != FORMAT_VERSION:
            raise ValueError(f"{where}: unsupported format_version {v!r} (this insthermal reads {FORMAT_VERSION})")
        check_known_keys(d, ("format_version", "kind", "units", "params", "normalisation", "valid_range", "axes",
                             "metrics", "selection", "residual", "provenance"), where)
        units = d.get("units", _UNITS)
        if units != _UNITS:
            raise ValueError(f"{where}: `units` must be {_UNITS} (the file's numbers are in these units; a model in "
                             f"other units is not converted), got {units!r}")
        for key in ("params", "normalisation"):
            if key not in d:
                raise ValueError(f"{where}: missing field `{key}`")
            if not isinstance(d[key], dict):
                raise ValueError(f"{where}: `{key}` must be a JSON object, got {type(d[key]).__name__}")
        check_known_keys(d["normalisation"], ("x_lo", "x_hi", "y_mid", "y_half"), f"{where}: `normalisation`")
        try:
            m = cls(**d["params"])
            m._check_params()
            nz = d["normalisation"]
            d_in = 2 if m.uses_rate else 1
            m.x_lo_ = np.asarray(nz["x_lo"], dtype=float)
            m.x_hi_ = np.asarray(nz["x_hi"], dtype=float)
            m.y_mid_ = np.asarray(nz["y_mid"], dtype=float)
            m.y_half_ = np.asarray(nz["y_half"], dtype=float)
            axes = d["axes"]
            metrics = d.get("metrics", {})
        except (KeyError, TypeError, ValueError, AttributeError) as e:
            raise ValueError(f"{where}: missing or malformed field ({type(e).__name__}: {e})") from None
        if m.x_lo_.shape != (d_in,) or m.x_hi_.shape != (d_in,) or m.y_mid_.shape != (3,) or m.y_half_.shape != (3,):
            raise ValueError(f"{where}: normalisation arrays have wrong shapes")
        if not all(np.all(np.isfinite(a)) for a in (m.x_lo_, m.x_hi_, m.y_mid_, m.y_half_)) or np.any(m.y_half_ <= 0):
            raise ValueError(f"{where}: normalisation contains non-finite or non-positive values")
        if np.any(m.x_lo_ > m.x_hi_):
            raise ValueError(f"{where}: normalisation x_lo {m.x_lo_.tolist()} above x_hi {m.x_hi_.tolist()}")
        if not isinstance(axes, list) or len(axes) != 3 or not all(isinstance(a, dict) for a in axes):
            raise ValueError(f"{where}: `axes` must list 3 axis objects")
        for i, a in enumerate(axes):
            check_known_keys(a, ("axis", "enabled", "network"), f"{where}: axes[{i}]")
            if "axis" in a and (isinstance(a["axis"], bool) or a["axis"] != i):
                raise ValueError(f"{where}: axes[{i}] says `axis` {a['axis']!r}; the axes are listed x, y, z as 0, 1, "
                                 "2")
            if "enabled" in a and not isinstance(a["enabled"], bool):
                raise ValueError(f"{where}: axis {i} `enabled` must be true or false, got {a['enabled']!r}")
        m.nets_ = []
        for i, a in enumerate(axes):
            net = RBFNetwork.from_dict(a.get("network", {}), where=f"{where}: axis {i}")
            if net.n_inputs_ != d_in:
                raise ValueError(f"{where}: axis {i} network has {net.n_inputs_} inputs, expected {d_in}")
            m.nets_.append(net)
        m.enabled_ = np.array([bool(a.get("enabled", True)) for a in axes])
        vr = d.get("valid_range")
        if vr is not None:
            want = {"temperature_c": [float(m.x_lo_[0]), float(m.x_hi_[0])]}
            if m.uses_rate:
                want["temperature_rate_cps"] = [float(m.x_lo_[1]), float(m.x_hi_[1])]
            if vr != want:
                raise ValueError(f"{where}: `valid_range` {vr!r} is not the normalisation's range {want!r}; the range "
                                 "is where the model was calibrated and is not edited by hand")
        if not isinstance(metrics, dict):
            raise ValueError(f"{where}: `metrics` must be a JSON object")
        prov = d.get("provenance", {})
        if not isinstance(prov, dict):
            raise ValueError(f"{where}: `provenance` must be a JSON object")
        try:
            nm = metrics.get("train_nmse", [math.nan] * 3)
            dw = metrics.get("downweighted", [0, 0, 0])
            if not (isinstance(nm, list) and len(nm) == 3 and all(x is None or isinstance(x, int | float) for x in nm)):
                raise TypeError("`metrics.train_nmse` must be 3 numbers")
            if not (isinstance(dw, list) and len(dw) == 3 and all(isinstance(x, int) for x in dw)):
                raise TypeError("`metrics.downweighted` must be 3 integers")
            m.train_nmse_ = np.array([math.nan if x is None else x for x in nm], dtype=float)
            m.downweighted_ = np.asarray(dw, dtype=int)
        except (TypeError, ValueError) as e:
            raise ValueError(f"{where}: {e}") from None
        sel = d.get("selection")
        if sel is not None and not isinstance(sel, dict):
            # a record of how the centres were chosen (null for a fixed layout): an object, or nothing
            raise ValueError(f"{where}: `selection` must be a JSON object or null, got {sel!r}")
        m.selection_ = sel
        m.residual_ = _check_residual(d.get("residual"), where)
        m.provenance_ = prov
        m.reference_ = prov.get("reference", "run-mean")
        return m

    @classmethod
    def load(cls, path):
        """Read a model JSON written by :meth:`save` (never a pickle)."""
        return cls.from_dict(read_model_json(path), where=f"model file {path}")






def read_model_json(path):
    """The parsed JSON of a model file, with a clear error for anything that is not JSON text."""
    try:
        with open(path, encoding="utf-8") as fh:
            return json.load(fh)
    except json.JSONDecodeError as e:
        raise ValueError(f"model file {path}: not valid JSON ({e.msg} at line {e.lineno})") from None
    except UnicodeDecodeError:
        raise ValueError(f"model file {path}: not a text JSON file") from None
