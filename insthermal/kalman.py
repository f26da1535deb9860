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
    n = P.shape[0]
    P1 = (F @ P) @ F.T.copy()  # a transposed operand made numba copy it, slower than this copy
    for i in range(n):
        for j in range(i, n):
            v = 0.5 * ((P1[i, j] + Q[i, j]) + (P1[j, i] + Q[j, i]))
            P1[i, j] = v
            P1[j, i] = v
    return F @ x, P1


@njit(cache=True)
def _kf_predict_diag(F, FT, P, hq, x, M, T, P1, x1):
    """filterpy's predict with the trapezoidal Q_d = ½Δt(F·Q_c·Fᵀ + Q_c) of a diagonal Q_c, in place.

    ``hq`` (n,) is ½Δt·diag Q_c and ``FT`` = Fᵀ (contiguous). Q_d is folded into one product,
    F·(P + ½Δt Q_c)·Fᵀ + ½Δt Q_c — the same matrix as :func:`_kf_predict` with that Q_d, to rounding, for one
    sandwich instead of two. Writes P1 (n × n, symmetrised) and x1 = F·x (n,); M and T (n × n) are scratch. The
    compiled epoch loop calls this with arrays it allocated once: at an update every IMU sample, allocation cost as
    much as the arithmetic.
    """
    n = P.shape[0]
    for i in range(n):
        for j in range(n):
            M[i, j] = P[i, j]
        M[i, i] += hq[i]
    np.dot(F, M, T)
    np.dot(T, FT, P1)
    for i in range(n):
        for j in range(i + 1, n):
            v = 0.5 * (P1[i, j] + P1[j, i])
            P1[i, j] = v
            P1[j, i] = v
        P1[i, i] += hq[i]
    for i in range(n):
        acc = 0.0
        for k in range(n):
            acc += F[i, k] * x[k]
        x1[i] = acc


@njit(cache=True)
def _qd_diag(F, FT, hq):
    """The trapezoidal Q_d = F·diag(hq)·Fᵀ + diag(hq) that :func:`_kf_predict_diag` folds into its product
    (``hq`` = ½Δt·diag Q_c, ``FT`` = Fᵀ contiguous), as a matrix (n × n) for a caller that keeps it."""
    Qd = (F * hq) @ FT
    for c in range(hq.shape[0]):
        Qd[c, c] += hq[c]
    return Qd


@njit(cache=True)
def _kf_update(x, P, z, H, R):
    """filterpy's EKF update with a linear H (Joseph form), then P symmetrised and the NIS: one call.

    Returns (x1 (n,), P1 (n, n), y (m,), S (m, m), NIS); :func:`_update_into` does the work.
    """
    n, m = P.shape[0], H.shape[0]
    x1, P1, y, S = np.empty(n), np.empty((n, n)), np.empty(m), np.empty((m, m))
    nu = _update_into(x, P, z, H, R, m, x1, P1, y, S, np.empty((m, n)), np.empty((m, n)), np.empty((m, n)),
                      np.empty((m, m)), np.empty((m, m)), np.empty(m * n, dtype=np.int64),
                      np.empty(m + 1, dtype=np.int64))
    return x1, P1, y, S, nu


@njit(cache=True)
def _update_into(x, P, z, H, R, m, x1, P1, y, S, HP, KT, DT, SI, G, nz, ptr):
    """filterpy's EKF update with a linear H (Joseph form), P1 symmetrised, in place; returns the NIS.

    The first m rows of z, H (· × n) and R are the measurement. Writes x1 (n,), P1 (n, n), the innovation y[:m] and
    its covariance S[:m, :m]. Scratch, at least: HP, KT, DT (m × n), SI, G (m × m), nz (m·n) and ptr (m + 1)
    integers. The compiled epoch loop passes arrays it allocated once, sized for its largest measurement: at an update
    every IMU sample, allocations and array views (each an atomic reference count) cost as much as the arithmetic.

    The products skip H's zeros (an aiding row selects a state or three: n·m operations where the matrix products
    cost n²·m), P1 = A + D·Kᵀ is formed on its upper triangle (it is symmetric) and S is inverted by Gauss–Jordan with
    partial pivoting (m ≤ 6: a LAPACK call cost more than the arithmetic). The same equations as filterpy's, the same
    numbers to rounding.
    """
    n = P.shape[0]
    # H's non-zeros by row: row r holds the columns nz[q] for q in ptr[r] … ptr[r + 1] − 1
    ptr[0] = 0
    q = 0
    for r in range(m):
        for j in range(n):
            if H[r, j] != 0.0:
                nz[q] = j
                q += 1
        ptr[r + 1] = q
    for r in range(m):
        for i in range(n):
            HP[r, i] = 0.0
        for q in range(ptr[r], ptr[r + 1]):
            h, j = H[r, nz[q]], nz[q]
            for i in range(n):
                HP[r, i] += h * P[j, i]
    for r in range(m):
        for c in range(m):
            acc = 0.0
            for q in range(ptr[c], ptr[c + 1]):
                acc += HP[r, nz[q]] * H[c, nz[q]]
            S[r, c] = R[r, c] + acc
    _inverse_into(S, m, G, SI)
    for c in range(m):
        if m == 3:  # the aiding's rows: one pass, the same sums in the same order as the loop below
            a0, a1, a2 = SI[0, c], SI[1, c], SI[2, c]
            for i in range(n):
                KT[c, i] = 0.0 + a0 * HP[0, i] + a1 * HP[1, i] + a2 * HP[2, i]
            continue
        for i in range(n):
            KT[c, i] = 0.0
        for r in range(m):
            a = SI[r, c]
            for i in range(n):
                KT[c, i] += a * HP[r, i]
    for r in range(m):
        y[r] = z[r]
        for q in range(ptr[r], ptr[r + 1]):
            y[r] -= H[r, nz[q]] * x[nz[q]]
    for i in range(n):
        x1[i] = x[i]
    for r in range(m):
        for i in range(n):
            x1[i] += KT[r, i] * y[r]
    # the Joseph form (I − KH)P(I − KH)ᵀ + KRKᵀ, with A = (I − KH)P = P − K(HP) and A(I − KH)ᵀ = A − (AHᵀ)Kᵀ
    A = P1
    for i in range(n):
        if m == 3:
            # a rank-3 row in one pass (2.6× faster than a pass per row of K: the row is read and written once),
            # the same sums in the same order
            k0, k1, k2 = KT[0, i], KT[1, i], KT[2, i]
            for j in range(n):
                A[i, j] = P[i, j] - k0 * HP[0, j] - k1 * HP[1, j] - k2 * HP[2, j]
            continue
        for j in range(n):
            A[i, j] = P[i, j]
        for r in range(m):
            k = KT[r, i]
            for j in range(n):
                A[i, j] -= k * HP[r, j]
    # Dᵀ = (KR − AHᵀ)ᵀ (m × n), then P1 = A + D·Kᵀ; the loops run along rows (long, independent: they pipeline)
    for c in range(m):
        for i in range(n):
            DT[c, i] = 0.0
        for r in range(m):
            rc = R[r, c]
            for i in range(n):
                DT[c, i] += KT[r, i] * rc
        for q in range(ptr[c], ptr[c + 1]):
            h, j = H[c, nz[q]], nz[q]
            for i in range(n):
                DT[c, i] -= A[i, j] * h
    # P1 is symmetric: its upper triangle, mirrored
    for i in range(n):
        if m == 3:
            d0, d1, d2 = DT[0, i], DT[1, i], DT[2, i]
            for j in range(i, n):
                A[i, j] = A[i, j] + d0 * KT[0, j] + d1 * KT[1, j] + d2 * KT[2, j]
            continue
        for c in range(m):
            d = DT[c, i]
            for j in range(i, n):
                A[i, j] += d * KT[c, j]
    for i in range(n):
        for j in range(i + 1, n):
            A[j, i] = A[i, j]
    nu = 0.0
    for r in range(m):
        acc = 0.0
        for c in range(m):
            acc += SI[r, c] * y[c]
        nu += y[r] * acc
    return nu


@njit(cache=True)
def _inverse_into(S, m, G, inv):
    """The inverse of S[:m, :m] (m ≤ 6 here) into inv[:m, :m] by Gauss–Jordan elimination with partial pivoting;
    G (at least m × m) is scratch."""
    for r in range(m):
        for k in range(m):
            G[r, k] = S[r, k]
            inv[r, k] = 1.0 if r == k else 0.0
    for c in range(m):
        p = c
        for r in range(c + 1, m):
            if abs(G[r, c]) > abs(G[p, c]):
                p = r
        if p != c:
            for k in range(m):
                G[c, k], G[p, k] = G[p, k], G[c, k]
                inv[c, k], inv[p, k] = inv[p, k], inv[c, k]
        d = G[c, c]
        for k in range(m):
            G[c, k] /= d
            inv[c, k] /= d
        for r in range(m):
            if r != c:
                f = G[r, c]
                if f != 0.0:
                    for k in range(m):
                        G[r, k] -= f * G[c, k]
                        inv[r, k] -= f * inv[c, k]
