"""The Rauch–Tung–Striebel smoother over a filter run's stored transitions and covariances, and the spill of those
matrices to temporary files when they would not fit in memory.
"""

from __future__ import annotations

import numpy as np

from insthermal.records import temperature_rate
from insthermal.runlength import _epoch_means

__all__ = ["rts_smooth"]


class _SmootherSpill:
    """The smoother's three (K, n, n) stores as memory-mapped temporary files, removed by :meth:`close`."""

    def __init__(self, K, n, need, name):
        import shutil
        import tempfile

        self._dir = tempfile.TemporaryDirectory(prefix="insthermal-smoother-")
        free = shutil.disk_usage(self._dir.name).free
        if free < 1.05 * need:
            self._dir.cleanup()
            raise ValueError(f"{name}: smoothing {K} epochs of {n} states needs {need / 1e9:.1f} GB, more than "
                             f"`smoother_memory_gb` in memory and more than the {free / 1e9:.1f} GB free in the "
                             f"temporary directory; set TMPDIR to a larger disk, or lower the aiding rate")
        self.arrays = [np.lib.format.open_memmap(f"{self._dir.name}/{k}.npy", mode="w+", dtype=np.float64,
                                                 shape=(K, n, n)) for k in ("phi", "prior", "post")]

    def close(self):
        for a in self.arrays:
            mm = getattr(a, "_mmap", None)  # unmapped before the files go (Windows cannot remove a mapped file)
            if mm is not None:
                mm.close()
        self.arrays = []
        self._dir.cleanup()


def rts_smooth(Phi, P_prior, P_post, x_upd, bias_post, out=None, second_bias=-1, rate_coeff=-1, rate=None):
    """Rauch–Tung–Striebel pass over a closed-loop error-state filter's stored epochs.

    In closed loop the error state is reset after every update: the estimate relative to the corrected
    trajectory is zero, the prediction to the next epoch is zero, and the update's estimate x̂ₖ₊₁ is what
    was fed back. The smoothed error relative to the corrected trajectory at k is then
    x̂ˢₖ = Cₖ (x̂ˢₖ₊₁ + x̂ₖ₊₁) with Cₖ = Pₖ|ₖ Φₖ₊₁ᵀ Pₖ₊₁|ₖ⁻¹, and Pˢₖ = Pₖ|ₖ + Cₖ (Pˢₖ₊₁ − Pₖ₊₁|ₖ) Cₖᵀ
    (Rauch, Tung & Striebel 1965; Groves 2nd ed. §3.4.2). The bias states are fed back by addition, so the
    smoothed residual bias is b̂ₖ + x̂ˢₖ[9:12].

    Parameters
    ----------
    Phi : ndarray, shape (K, n, n)
        Transition into epoch k (from k − 1).
    P_prior, P_post : ndarray, shape (K, n, n)
        Covariance before and after the updates of epoch k.
    x_upd : ndarray, shape (K, n)
        The updates' estimate at each epoch (zero where none), before the feedback.
    bias_post : ndarray, shape (K, 3)
        The filter's accumulated residual gyro bias after each epoch's feedback, rad/s.
    out : ndarray, shape (K, n, n), optional
        Where to put the smoothed covariance; may be ``P_post`` itself (each Pₖ|ₖ is read before Pˢₖ is
        written), which saves a copy of the largest array.
    second_bias : int
        Index of a second part of the gyro bias (instability states, fed back by addition too; -1: none): the
        smoothed bias adds its smoothed error.
    rate_coeff : int
        Index of gyro rate-coefficient states (-1: none); the smoothed bias adds their smoothed error × ``rate``.
    rate : ndarray, shape (K,), optional
        The temperature rate at each epoch, °C/s.

    Returns
    -------
    bias : ndarray, shape (K, 3)
        Smoothed residual gyro bias, rad/s.
    P : ndarray, shape (K, n, n)
        Smoothed covariance.
    """
    K, n = x_upd.shape
    xs = np.zeros((K, n))
    Ps = np.empty_like(P_post) if out is None else out
    Ps[-1] = P_post[-1]
    nxt = np.array(Ps[-1])
    for k in range(K - 2, -1, -1):
        Pk = np.array(P_post[k])
        C = np.linalg.solve(P_prior[k + 1].T, (Pk @ Phi[k + 1].T).T).T
        xs[k] = C @ (xs[k + 1] + x_upd[k + 1])
        nxt = Pk + C @ (nxt - P_prior[k + 1]) @ C.T
        nxt = 0.5 * (nxt + nxt.T)
        Ps[k] = nxt
    b = xs[:, 9:12] if second_bias < 0 else xs[:, 9:12] + xs[:, second_bias:second_bias + 3]
    if rate_coeff >= 0:
        b = b + np.asarray(rate, dtype=float)[:, None] * xs[:, rate_coeff:rate_coeff + 3]
    return bias_post + b, Ps


def _smooth_run(sol, record, th, ep, ekf, st):
    """The Rauch–Tung–Striebel pass over a navigate run's stored transitions (:func:`rts_smooth`), written into
    :attr:`NavSolution.smoothed`; ``record``, ``th``, ``ep``, ``ekf``, ``st`` are the run's record, thermal input,
    epochs, filter and store."""
    T_ep = rate_ep = None
    if record.temp_c is not None:
        r_full = temperature_rate(record.t_s, record.temp_c) if th.rate is None else th.rate
        T_ep, rate_ep = _epoch_means(np.column_stack([record.temp_c, r_full]), ep.ends - ep.starts).T
    try:
        # the smoothed covariance takes the place of the filtered one (read before it is overwritten)
        bs, Ps = rts_smooth(st.Phi, st.Pp, st.Pu, st.x, st.B, out=st.Pu, second_bias=ekf.i_instability,
                            rate_coeff=ekf.i_rate_coeff, rate=st.rate)
        Pb = np.stack([ekf.bias_cov(p, r) for p, r in zip(Ps, st.rate, strict=True)]) \
            if ekf.i_instability >= 0 or ekf.i_rate_coeff >= 0 else \
            Ps[:, 9:12, 9:12] + np.diag(ekf.bias_instability_var)
        sd = np.sqrt(np.diagonal(Ps, axis1=1, axis2=2))
        sd[:, 9:12] = np.sqrt(np.diagonal(Pb, axis1=1, axis2=2))
    finally:
        if st.spill is not None:
            st.spill.close()
    object.__setattr__(sol, "smoothed", {"gyro_bias": st.f_mean + bs, "sigma": sd, "P_gyro_bias": Pb,
                                         "temp_c": T_ep, "temp_rate_cps": rate_ep})
