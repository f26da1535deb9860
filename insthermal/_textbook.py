"""Slow textbook OLS (Chen, Cowan & Grant 1991) used to verify :mod:`insthermal.rbf`.

Classical recursion: at every step each remaining candidate is orthogonalised
from scratch against all selected regressors (classical Gram–Schmidt), its error
reduction ratio computed, and the best one taken. No shortcuts, no recurrences:
an independent check of the fast implementation, and the benchmark's baseline.
"""

from __future__ import annotations

import numpy as np


def ols_textbook(P, d, rho, max_terms, forced=None):
    """Same contract as :func:`insthermal.rbf.ols_forward_select` (selected, err, theta)."""
    P = np.asarray(P, dtype=float)
    d = np.asarray(d, dtype=float)
    F = np.zeros((d.size, 0)) if forced is None else np.asarray(forced, dtype=float)
    dd = d @ d
    W, g, err = [], [], []

    def ortho(p):
        a = [(w @ p) / (w @ w) for w in W]
        w = p - sum((aj * wj for aj, wj in zip(a, W, strict=True)), np.zeros_like(p))
        return w, a

    A_cols = []
    for k in range(F.shape[1]):
        w, a = ortho(F[:, k])
        W.append(w)
        g.append((w @ d) / (w @ w))
        err.append(g[-1] ** 2 * (w @ w) / dd)
        A_cols.append(a)
    selected = []
    while len(selected) < max_terms and 1.0 - sum(err) >= rho:
        best, best_err = None, -1.0
        for i in range(P.shape[1]):
            if i in selected:
                continue
            w, a = ortho(P[:, i])
            ww = w @ w
            if ww <= 1e-10 * (P[:, i] @ P[:, i]):
                continue
            e = (w @ d) ** 2 / ww / dd
            if e > best_err:
                best, best_err, best_w, best_a = i, e, w, a
        if best is None:
            break
        selected.append(best)
        W.append(best_w)
        g.append((best_w @ d) / (best_w @ best_w))
        err.append(best_err)
        A_cols.append(best_a)
    n = len(W)
    theta = np.zeros(n)
    for k in range(n - 1, -1, -1):  # back substitution of A θ = g, A unit upper triangular
        theta[k] = g[k] - sum(A_cols[j][k] * theta[j] for j in range(k + 1, n))
    return np.asarray(selected, dtype=int), np.asarray(err), theta
