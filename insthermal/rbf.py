"""Gaussian radial-basis-function network with uniform or OLS-selected centres.

The network (Yang, Xu & Xu 2010, after Chen, Cowan & Grant 1991) is

    f(x) = w0 + a·x + Σ_i w_i exp(−‖x − c_i‖² / (2 β_i²))

with an optional affine tail ``a·x`` (off in the paper) so that the network
extrapolates linearly instead of decaying to ``w0``. It works on *normalised*
inputs; the scalers belong to :class:`insthermal.model.ThermalBiasModel`.

Centres:

``uniform``
    ``n`` centres evenly spread over the training input range (per input
    dimension a grid is used only for 1-D inputs; for d > 1 the centres are
    spread along the data by quantiles), weights by linear least squares.
``ols``
    Chen–Cowan–Grant forward selection: every candidate (the training inputs,
    thinned to ``max_candidates`` for large N) is a regressor; the one with the
    largest error reduction ratio ``err_k = g_k² w_kᵀw_k / dᵀd`` is chosen,
    the others are orthogonalised against it (modified Gram–Schmidt), until
    ``1 − Σ err < ρ`` or ``max_centers`` is reached (CCG 1991, eq. 13–16).

Constant (and affine) columns are forced regressors selected first. With
``groups`` the single constant becomes one offset per group (one per run: a
FOG's turn-on bias differs between runs while the thermal shape repeats).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from insthermal.screening import check_known_keys, check_square_safe, real_array

__all__ = ["gaussian_design", "ols_forward_select", "RBFNetwork"]


@njit(cache=True, inline="always")
def _gaussian_row(x, i, centers, inv2b2, out):
    for j in range(centers.shape[0]):
        s = 0.0
        for k in range(x.shape[1]):
            t = x[i, k] - centers[j, k]
            s += t * t
        out[i, j] = math.exp(-s * inv2b2[j])


@njit(cache=True)
def _gaussian_design_serial(x, centers, inv2b2):
    out = np.empty((x.shape[0], centers.shape[0]))
    for i in range(x.shape[0]):
        _gaussian_row(x, i, centers, inv2b2, out)
    return out


@njit(cache=True, parallel=True)
def _gaussian_design_parallel(x, centers, inv2b2):
    out = np.empty((x.shape[0], centers.shape[0]))
    for i in prange(x.shape[0]):
        _gaussian_row(x, i, centers, inv2b2, out)
    return out


def gaussian_design(x, centers, widths):
    """Gaussian activations.

    Parameters
    ----------
    x : ndarray, shape (N, d)
        Normalised inputs.
    centers : ndarray, shape (M, d)
    widths : ndarray, shape (M,)
        β_i, same units as ``x``.

    Returns
    -------
    ndarray, shape (N, M)
        ``exp(−‖x − c_i‖² / (2 β_i²))``.
    """
    x = np.ascontiguousarray(x, dtype=float)
    c = np.ascontiguousarray(centers, dtype=float).reshape(-1, x.shape[1])
    inv = 1.0 / (2.0 * np.asarray(widths, dtype=float) ** 2)
    # threads pay off only on large designs (OLS candidates on long records); small ones stay serial
    kernel = _gaussian_design_parallel if x.shape[0] * c.shape[0] > 500_000 else _gaussian_design_serial
    return kernel(x, c, np.ascontiguousarray(inv))


def ols_forward_select(P, d, rho, max_terms, forced=None):
    """Chen–Cowan–Grant OLS forward selection, modified Gram–Schmidt.

    Parameters
    ----------
    P : ndarray, shape (N, M)
        Candidate regressors (columns). Not modified.
    d : ndarray, shape (N,)
        Target.
    rho : float
        Tolerance ρ: stop when ``1 − Σ err < ρ``.
    max_terms : int
        Cap on the number of *candidate* columns selected (forced ones excluded).
    forced : ndarray, shape (N, K), optional
        Regressors always included, selected first in the given order
        (constant, affine, group offsets).

    Returns
    -------
    selected : ndarray of int, shape (k,)
        Candidate column indices in order of selection.
    err : ndarray, shape (K + k,)
        Error reduction ratio of every regressor (forced first).
    theta : ndarray, shape (K + k,)
        Least-squares weights of ``[forced, P[:, selected]]``, from ``A θ = g``.

    Notes
    -----
    Each chosen regressor is orthogonalised against the basis by modified
    Gram–Schmidt. The candidates are not deflated explicitly: since a new basis
    vector ``w_k`` is orthogonal to the previous ones, ``w_kᵀ p̃_j = w_kᵀ p_j``, so
    the squared norms ``p̃_jᵀp̃_j`` and projections ``p̃_jᵀ d̃`` of the deflated
    candidates follow by O(M) recurrences and each step costs one pass ``Pᵀw_k``
    over the data instead of a rank-one update of an N×M matrix.
    """
    from scipy.linalg import solve_triangular

    P = np.asarray(P, dtype=float)
    d = np.asarray(d, dtype=float)
    F = np.zeros((d.size, 0)) if forced is None else np.asarray(forced, dtype=float)
    dd = float(d @ d)
    if dd == 0.0:
        raise ValueError("`d` is identically zero: nothing to fit")
    basis, bb, g_all, err_all, alphas, selected = [], [], [], [], [], []
    ww = np.einsum("ij,ij->j", P, P)  # ‖p̃_j‖² of the deflated candidates
    norms0 = ww.copy()
    gw = P.T @ d  # p̃_jᵀ d̃
    active = np.ones(P.shape[1], dtype=bool)

    def _orthogonalise(p):
        w = np.array(p, dtype=float)
        a = np.zeros(len(basis))
        for j, b in enumerate(basis):  # modified Gram–Schmidt: project the running residual
            a[j] = (b @ w) / bb[j]
            w -= a[j] * b
        return w, a

    def _accept(w, a, err_scale_ok=True):
        nonlocal ww, gw
        wn = float(w @ w)
        g = float(w @ d) / wn
        coef = (P.T @ w) / wn
        ww = ww - coef * coef * wn
        gw = gw - g * coef * wn
        basis.append(w)
        bb.append(wn)
        g_all.append(g)
        err_all.append(g * g * wn / dd)
        alphas.append(a)

    for k in range(F.shape[1]):
        w, a = _orthogonalise(F[:, k])
        if float(w @ w) <= 1e-12 * max(1.0, float(F[:, k] @ F[:, k])):
            raise ValueError("forced regressors are linearly dependent")
        _accept(w, a)

    while len(selected) < max_terms and 1.0 - sum(err_all) >= rho:
        # a candidate numerically in the span of the basis cannot be selected
        ok = active & (ww > 1e-10 * norms0)
        if not ok.any():
            break
        err = np.where(ok, gw * gw / np.where(ok, ww, 1.0) / dd, -1.0)
        i = int(np.argmax(err))
        w, a = _orthogonalise(P[:, i])
        _accept(w, a)
        active[i] = False
        selected.append(i)

    n = len(basis)
    A = np.eye(n)
    for k, a in enumerate(alphas):
        A[: len(a), k] = a
    theta = solve_triangular(A, np.asarray(g_all), lower=False)
    return np.asarray(selected, dtype=int), np.asarray(err_all), theta


def _thin_candidates(x, max_candidates):
    """Candidate centres: the training inputs, thinned by quantile for large N (1-D) or stride."""
    n = x.shape[0]
    if n <= max_candidates:
        return x.copy()
    if x.shape[1] == 1:
        q = np.linspace(0.0, 1.0, max_candidates)
        c = np.unique(np.quantile(x[:, 0], q))
        return c[:, None]
    idx = np.linspace(0, n - 1, max_candidates).round().astype(int)
    return x[idx].copy()


MAX_CENTERS_FILE = 10_000
"""Largest number of centres a model file may hold (a fit with more is not a temperature model)."""


# a Gaussian this wide is flat to 1e-12 over the normalised inputs (−1 … 1): every centre the same column, and
# beyond 1e150 its square overflows
_MAX_WIDTH = 1e6


class RBFNetwork:
    """Gaussian RBF network on normalised inputs.

    Parameters
    ----------
    method : {'uniform', 'ols'}
        Centre placement (see module docstring).
    n_centers : int
        Number of centres for ``uniform`` (paper: 4).
    width : float, optional
        Gaussian width β in normalised input units. Default: the centre spacing of
        ``uniform`` (2/(n−1) on [−1, 1]); 0.5 for ``ols``.
    rho : float
        OLS tolerance ρ on the unexplained fraction 1 − Σ err.
    max_centers : int
        Cap on OLS centres.
    max_candidates : int
        Cap on OLS candidate centres (thinned by quantile above it).
    affine : bool
        Add the affine tail ``a·x``.

    Attributes
    ----------
    centers_ : ndarray, shape (M, d)
    widths_ : ndarray, shape (M,)
    weights_ : ndarray, shape (M,)
    bias_ : float
        w0 (mean of the group offsets when fitted with ``groups``).
    group_offsets_ : ndarray, shape (G,)
        Offset of each group (equal to ``[bias_]`` without groups).
    affine_ : ndarray, shape (d,)
        Zero unless ``affine``.
    err_ : ndarray
        Error reduction ratios (OLS; forced regressors first).
    """

    def __init__(self, method="uniform", n_centers=4, width=None, rho=0.01, max_centers=30,
                 max_candidates=100, affine=False):
        self.method = method
        self.n_centers = n_centers
        self.width = width
        self.rho = rho
        self.max_centers = max_centers
        self.max_candidates = max_candidates
        self.affine = affine

    # ------------------------------------------------------------------ helpers
    def _check_params(self):
        if self.method not in ("uniform", "ols"):
            raise ValueError(f"`method` must be 'uniform' or 'ols', got {self.method!r}")
        if not isinstance(self.affine, bool | np.bool_):
            raise ValueError(f"`affine` must be true or false, got {self.affine!r}")
        for k in ("n_centers", "max_centers", "rho") + (() if self.width is None else ("width",)):
            v = getattr(self, k)
            # a boolean is no number (true was read as 1), and text or NaN would fail the bounds below obscurely
            if isinstance(v, bool) or not isinstance(v, int | float | np.integer | np.floating) \
                    or not math.isfinite(v):
                raise ValueError(f"`{k}` must be a number, got {v!r}")
        if self.method == "uniform" and (int(self.n_centers) != self.n_centers or self.n_centers < 0
                                         or (self.n_centers == 0 and not self.affine)):
            raise ValueError(
                f"`n_centers` must be a positive integer (0 only with affine=True), got {self.n_centers!r}")
        if self.width is not None and not (np.isfinite(self.width) and 1e-6 <= self.width <= _MAX_WIDTH):
            raise ValueError(f"`width` must be a number in 1e-6 … {_MAX_WIDTH:g} (normalised input units, where the "
                             f"inputs span −1 … 1), got {self.width!r}")
        if not (0.0 < self.rho < 1.0):
            raise ValueError(f"`rho` must lie in (0, 1), got {self.rho!r}")
        if int(self.max_centers) != self.max_centers or self.max_centers < 1:
            raise ValueError(f"`max_centers` must be a positive integer, got {self.max_centers!r}")

    @staticmethod
    def _as_x(x, name="x"):
        a = real_array(x, name)
        if a.ndim == 1:
            a = a[:, None]
        if a.ndim != 2:
            raise ValueError(f"`{name}` must have shape (N,) or (N, d), got {np.shape(x)}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"`{name}` contains {int((~np.isfinite(a)).sum())} non-finite values")
        check_square_safe(a, name)  # the design's squared distances would overflow, and the fit be NaN
        return a

    def _forced(self, x, groups):
        cols = []
        if groups is None:
            cols.append(np.ones((x.shape[0], 1)))
        else:
            cols.append((groups[:, None] == np.arange(groups.max() + 1)[None, :]).astype(float))
        if self.affine:
            cols.append(x)
        return np.hstack(cols)

    # --------------------------------------------------------------------- API
    def _ols_width(self, x):
        return self.width if self.width is not None else 0.25 * float(np.mean(np.ptp(x, axis=0)))

    def candidate_design(self, x):
        """OLS candidates and their activations on ``x``: (centres (M, d), design (N, M)).

        Pass the result to :meth:`fit` as ``candidates`` to fit several targets on the
        same inputs (three gyro axes) without recomputing the N×M Gaussians.
        """
        x = self._as_x(x)
        cand = _thin_candidates(x, int(self.max_candidates))
        return cand, gaussian_design(x, cand, np.full(cand.shape[0], self._ols_width(x)))

    def fit(self, x, y, groups=None, sample_weight=None, candidates=None):
        """Fit centres and weights.

        Parameters
        ----------
        x : array_like, shape (N,) or (N, d)
            Normalised inputs.
        y : array_like, shape (N,)
            Normalised target.
        groups : array_like of int, shape (N,), optional
            Run index 0..G−1 of each sample: one offset per run instead of one w0.
        sample_weight : array_like, shape (N,), optional
            Non-negative weights (robust IRLS passes them here).
        candidates : tuple, optional
            ``(centres, design)`` from :meth:`candidate_design` on the same ``x`` (OLS only).

        Returns
        -------
        self
        """
        self._check_params()
        x = self._as_x(x)
        y = np.asarray(y)
        if y.shape != (x.shape[0],):
            raise ValueError(f"`y` must have shape ({x.shape[0]},), got {y.shape}")
        y = self._as_x(y, "y")[:, 0]
        if groups is not None:
            groups = np.asarray(groups)
            if groups.shape != y.shape or groups.min() < 0:
                raise ValueError("`groups` must be non-negative integers of shape (N,)")
            groups = np.unique(groups, return_inverse=True)[1]
        sw = np.ones_like(y) if sample_weight is None else np.asarray(sample_weight, dtype=float)
        if sw.shape != y.shape or np.any(sw < 0) or not np.all(np.isfinite(sw)):
            raise ValueError("`sample_weight` must be finite, non-negative, shape (N,)")
        n_forced = (1 if groups is None else groups.max() + 1) + (x.shape[1] if self.affine else 0)
        need = n_forced + (self.n_centers if self.method == "uniform" else 1)
        if x.shape[0] < need:
            raise ValueError(
                f"{x.shape[0]} samples are fewer than the {need} parameters of the network"
            )
        span = np.ptp(x, axis=0)
        if np.any(span == 0):
            raise ValueError("input is constant over the training data: nothing to fit")
        s = np.sqrt(sw)
        Fz = self._forced(x, groups)
        lo, hi = x.min(axis=0), x.max(axis=0)
        if self.method == "uniform":
            m = int(self.n_centers)
            if x.shape[1] == 1:
                c = np.linspace(lo[0], hi[0], m)[:, None] if m > 1 else ((lo + hi) / 2)[None, :]
            else:
                idx = np.linspace(0, x.shape[0] - 1, m).round().astype(int)
                c = x[np.argsort(x[:, 0])][idx]
            beta = self.width if self.width is not None else (
                float(np.mean(span)) / (m - 1) if m > 1 else float(np.mean(span)))
            if m == 0:  # purely affine: no Gaussian terms
                c = np.zeros((0, x.shape[1]))
            widths = np.full(m, beta)
            Phi = gaussian_design(x, c, widths)
            D = np.hstack([Fz, Phi])
            theta, *_ = np.linalg.lstsq(D * s[:, None], y * s, rcond=None)
            self.err_ = np.array([])
        else:
            beta = self._ols_width(x)
            cand, Pc = candidates if candidates is not None else self.candidate_design(x)
            if Pc.shape != (x.shape[0], cand.shape[0]):
                raise ValueError("`candidates` do not belong to these inputs")
            if sample_weight is not None:  # weighted rows; skip the N×M copy when unweighted
                Pc, Fw, yw = Pc * s[:, None], Fz * s[:, None], y * s
            else:
                Fw, yw = Fz, y
            sel, err, theta = ols_forward_select(Pc, yw, self.rho, int(self.max_centers), forced=Fw)
            c = cand[sel]
            widths = np.full(sel.size, beta)
            self.err_ = err
            self.selected_candidates_ = sel
        k = Fz.shape[1]
        n_off = k - (x.shape[1] if self.affine else 0)
        offsets = theta[:n_off]
        self.group_offsets_ = np.asarray(offsets, dtype=float)
        if groups is None:
            self.bias_ = float(offsets[0])
        else:
            counts = np.bincount(groups)
            self.bias_ = float(np.sum(offsets * counts) / counts.sum())
        self.affine_ = np.asarray(theta[n_off:k], dtype=float) if self.affine else np.zeros(x.shape[1])
        self.centers_ = np.asarray(c, dtype=float)
        self.widths_ = np.asarray(widths, dtype=float)
        self.weights_ = np.asarray(theta[k:], dtype=float)
        self.n_inputs_ = x.shape[1]
        return self

    def _check_fitted(self):
        if not hasattr(self, "weights_"):
            raise RuntimeError("this RBFNetwork is not fitted yet: call fit() first")

    def predict(self, x, groups=None):
        """Network output, shape (N,), for normalised inputs of shape (N,) or (N, d).

        With ``groups`` the fitted per-group offset replaces ``bias_`` (training data only).
        """
        self._check_fitted()
        x = self._as_x(x)
        if x.shape[1] != self.n_inputs_:
            raise ValueError(f"`x` must have {self.n_inputs_} input column(s), got {x.shape[1]}")
        # the design matrix a chunk of rows at a time (N × centres doubles: 29 GB for an hour at 100 Hz and a
        # 10 000-centre model in one piece), at most ~16 MB each
        rows = max(1, int(2_000_000 // max(1, self.centers_.shape[0])))
        out = np.empty(x.shape[0])
        for i in range(0, x.shape[0], rows):
            xi = x[i:i + rows]
            out[i:i + rows] = gaussian_design(xi, self.centers_, self.widths_) @ self.weights_ + xi @ self.affine_
        if groups is None:
            return out + self.bias_
        return out + self.group_offsets_[np.asarray(groups)]

    def to_dict(self):
        """All numbers needed to predict, as JSON-ready lists (floats round-trip exactly)."""
        self._check_fitted()
        return {
            "method": self.method,
            "centers": self.centers_.tolist(),
            "widths": self.widths_.tolist(),
            "weights": self.weights_.tolist(),
            "bias": self.bias_,
            "affine": self.affine_.tolist(),
            "group_offsets": self.group_offsets_.tolist(),
            "err": self.err_.tolist(),
        }

    @classmethod
    def from_dict(cls, d, where="network"):
        """Rebuild a fitted network from :meth:`to_dict` output, validating every field."""
        if not isinstance(d, dict):
            raise ValueError(f"{where}: `network` must be a JSON object, got {type(d).__name__}")
        check_known_keys(d, ("method", "centers", "widths", "weights", "bias", "affine", "group_offsets", "err"),
                         f"{where}: `network`")
        for k in ("centers", "widths", "weights", "affine"):
            if k in d and not isinstance(d[k], list):
                raise ValueError(f"{where}: `{k}` must be a list of numbers, got {type(d[k]).__name__}")
        for k in ("centers", "widths", "weights", "affine", "group_offsets", "err"):
            # a number written as text ("0.5") is not one: numpy would read it silently
            flat = d.get(k, [])
            while isinstance(flat, list) and flat and isinstance(flat[0], list):
                flat = [x for row in flat for x in (row if isinstance(row, list) else [row])]
            bad = [x for x in flat if isinstance(x, bool) or not isinstance(x, int | float)] if isinstance(flat, list) \
                else []
            if bad:
                raise ValueError(f"{where}: `{k}` must hold numbers only, got {bad[0]!r}")
        if "bias" in d and (isinstance(d["bias"], bool) or not isinstance(d["bias"], int | float)):
            raise ValueError(f"{where}: `bias` must be a number, got {d['bias']!r}")
        try:
            a = np.asarray(d["affine"], dtype=float)
            c = np.asarray(d["centers"], dtype=float).reshape(-1, a.size)
            w = np.asarray(d["widths"], dtype=float)
            wt = np.asarray(d["weights"], dtype=float)
            b = float(d["bias"])
            go = np.asarray(d.get("group_offsets", [b]), dtype=float)
            err = np.asarray(d.get("err", []), dtype=float)
            method = str(d["method"])
        except (KeyError, TypeError, ValueError, AttributeError) as e:
            raise ValueError(f"{where}: missing or malformed field ({type(e).__name__}: {e})") from None
        if c.ndim != 2 or w.shape != (c.shape[0],) or wt.shape != (c.shape[0],) or a.shape != (c.shape[1],):
            raise ValueError(
                f"{where}: inconsistent shapes centers {c.shape}, widths {w.shape}, "
                f"weights {wt.shape}, affine {a.shape}"
            )
        if not all(np.all(np.isfinite(v)) for v in (c, w, wt, a, go)) or not np.isfinite(b):
            raise ValueError(f"{where}: non-finite numbers")
        if c.shape[0] > MAX_CENTERS_FILE:
            raise ValueError(f"{where}: {c.shape[0]} centres; a model file holds at most {MAX_CENTERS_FILE}")
        if np.any(w < 1e-6) or np.any(w > _MAX_WIDTH):
            raise ValueError(f"{where}: widths must lie in 1e-6 … {_MAX_WIDTH:g} (normalised input units), got "
                             f"{float(w.min())!r} … {float(w.max())!r}")
        big = max(float(np.abs(wt).max(initial=0.0)), float(np.abs(a).max(initial=0.0)), abs(b),
                  float(np.abs(go).max(initial=0.0)))
        if big > 1e9:
            raise ValueError(f"{where}: a weight of magnitude {big:.3g} (normalised units, at most 1e9): not a model "
                             "insthermal fits")
        net = cls(method=method, n_centers=c.shape[0], affine=bool(np.any(a != 0)))
        net.centers_, net.widths_, net.weights_, net.affine_ = c, w, wt, a
        net.bias_, net.group_offsets_, net.err_ = b, go, err
        net.n_inputs_ = c.shape[1]
        return net
