"""The Kalman filter's predict and update equations, compiled: the twin of filterpy's ``ExtendedKalmanFilter``.

filterpy stays the engine of record (``engine="filterpy"``); these are the same equations in one numba call each,
which :class:`insthermal.ekf.ResidualBiasEKF` and the compiled epoch loop (:mod:`insthermal.fastloop`) use.
``tests/test_ekf.py`` checks the two engines agree on the same records.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["ENGINES"]

ENGINES = ("compiled", "filterpy")
"""The filter's engines: filterpy's ``ExtendedKalmanFilter`` (the engine of record) and its compiled twin, the same
predict and update equations in one numba call each (``tests/test_ekf.py`` checks the two agree)."""


@njit(cache=True)
def _kf_predict(F, P, Q, x):
    """filterpy's predict (x = F·x, P = F·P·Fᵀ + Q), then P symmetrised: one call."""
    P1 = (F @ P) @ F.T + Q
    return F @ x, 0.5 * (P1 + P1.T)


@njit(cache=True)
def _kf_update(x, P, z, H, R):
    """filterpy's EKF update with a linear H (Joseph form), then P symmetrised and the NIS: one call.

    The products are loops over H's non-zero entries (an aiding row selects a state or three: n·nnz operations
    where the matrix products cost n²·m) and S is inverted by Gauss–Jordan with partial pivoting (m ≤ 6: a LAPACK
    call cost more than the arithmetic). The same equations as filterpy's, the same numbers to rounding.
    """
    n, m = P.shape[0], H.shape[0]
    # H's non-zeros, row by row
    nz_r = np.empty(m * n, dtype=np.int64)
    nz_c = np.empty(m * n, dtype=np.int64)
    nnz = 0
    for r in range(m):
        for j in range(n):
            if H[r, j] != 0.0:
                nz_r[nnz] = r
                nz_c[nnz] = j
                nnz += 1
    PHT = _times_ht(P, H, nz_r, nz_c, nnz)
    S = R.copy()
    for q in range(nnz):
        r, j = nz_r[q], nz_c[q]
        h = H[r, j]
        for c in range(m):
            S[r, c] += h * PHT[j, c]
    SI = _inverse(S)
    K = _add_product(np.zeros((n, m)), PHT, SI, 1.0)
    y = z.copy()
    for q in range(nnz):
        y[nz_r[q]] -= H[nz_r[q], nz_c[q]] * x[nz_c[q]]
    x1 = x.copy()
    for i in range(n):
        acc = 0.0
        for r in range(m):
            acc += K[i, r] * y[r]
        x1[i] += acc
    # the Joseph form (I − KH)P(I − KH)ᵀ + KRKᵀ, with (I − KH)P = P − K(HP) and A(I − KH)ᵀ = A − (AHᵀ)Kᵀ
    A = _add_product(P.copy(), K, PHT.T, -1.0)
    AHT = _times_ht(A, H, nz_r, nz_c, nnz)
    # P1 = A + (KR − AHᵀ)Kᵀ
    D = _add_product(-AHT, K, R, 1.0)
    P1 = _add_product(A, D, K.T, 1.0)
    for i in range(n):
        for j in range(i + 1, n):
            v = 0.5 * (P1[i, j] + P1[j, i])
            P1[i, j] = v
            P1[j, i] = v
    nu = 0.0
    for r in range(m):
        acc = 0.0
        for c in range(m):
            acc += SI[r, c] * y[c]
        nu += y[r] * acc
    return x1, P1, y, S, nu


@njit(cache=True)
def _add_product(out, A, B, sign):
    """``out`` += sign·A·B, in place and returned; A (n × m), B (m × k) (a transposed view is fine)."""
    for i in range(out.shape[0]):
        for j in range(out.shape[1]):
            acc = 0.0
            for r in range(A.shape[1]):
                acc += A[i, r] * B[r, j]
            out[i, j] += sign * acc
    return out


@njit(cache=True)
def _times_ht(M, H, nz_r, nz_c, nnz):
    """M·Hᵀ (n × m) over H's ``nnz`` non-zeros at (``nz_r``, ``nz_c``)."""
    out = np.zeros((M.shape[0], H.shape[0]))
    for q in range(nnz):
        r, j = nz_r[q], nz_c[q]
        h = H[r, j]
        for i in range(M.shape[0]):
            out[i, r] += M[i, j] * h
    return out


@njit(cache=True)
def _inverse(S):
    """The inverse of a small matrix by Gauss–Jordan elimination with partial pivoting (m × m, m ≤ 6 here)."""
    m = S.shape[0]
    a = S.copy()
    inv = np.eye(m)
    for c in range(m):
        p = c
        for r in range(c + 1, m):
            if abs(a[r, c]) > abs(a[p, c]):
                p = r
        if p != c:
            for k in range(m):
                a[c, k], a[p, k] = a[p, k], a[c, k]
                inv[c, k], inv[p, k] = inv[p, k], inv[c, k]
        d = a[c, c]
        for k in range(m):
            a[c, k] /= d
            inv[c, k] /= d
        for r in range(m):
            if r != c:
                f = a[r, c]
                if f != 0.0:
                    for k in range(m):
                        a[r, k] -= f * a[c, k]
                        inv[r, k] -= f * inv[c, k]
    return inv
