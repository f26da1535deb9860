"""What one filter epoch costs, part by part, against the budget issue #23's ZUPT ratio leaves it.

The ZUPT target is 1 h at 100 Hz (360,000 epochs, each a propagation and a 3-row update) in ≤ 8× the same run with
ZUPTs at 1 Hz. This prints, in one run:

1. both runs (``navigate``, the compiled engine, warm, best of three; the 100 Hz one best of two), their ratio and
   the µs an epoch that 8× allows: (8·t₁ − t₁) over the 356,400 extra epochs;
2. the compiled parts every such epoch runs, each timed alone in a compiled loop of 200,000 calls on a 15-state
   filter (a covariance of the run's magnitudes; the values do not change the timing): Φ = I + FΔt + (FΔt)²/2
   (:func:`insthermal.errordynamics._transition_into`), the predict Φ(P + ½Q)Φᵀ + ½Q
   (:func:`insthermal.kalman._kf_predict_diag`, two 15 × 15 OpenBLAS products) and the ZUPT's Joseph-form update
   (:func:`insthermal.kalman._update_into`);
3. their sum against the budget.

Run: ``python benchmarks/epoch_floor.py``.
"""

from __future__ import annotations

import time

import numpy as np
from bench_epochs import _best, _job
from numba import njit

from insthermal.errordynamics import _transition_into
from insthermal.kalman import _kf_predict_diag, _update_into

N_CALLS = 200_000


@njit(cache=True)
def _phi_loop(N, Pi, PiT, Fd, F2, C, f, v, gm, w):
    for _ in range(N):
        _transition_into(Pi, PiT, Fd, F2, C, f, 0.7, 10.0, v, gm, w, 15, 0.01, False, -1, -1, 0.0, -1, -1, 0.0)


@njit(cache=True)
def _predict_loop(N, F, FT, P, hq, x, M, T, P1, x1):
    for _ in range(N):
        _kf_predict_diag(F, FT, P, hq, x, M, T, P1, x1)


@njit(cache=True)
def _update_loop(N, x, P, z, H, R, x1, P1, y, S, HP, KT, DT, SI, G, nz, ptr):
    nu = 0.0
    for _ in range(N):
        nu += _update_into(x, P, z, H, R, 3, x1, P1, y, S, HP, KT, DT, SI, G, nz, ptr)
    return nu


def _per_call_us(loop, args, rounds=5):
    loop(10, *args)  # compiled
    best = np.inf
    for _ in range(rounds):
        t0 = time.perf_counter()
        loop(N_CALLS, *args)
        best = min(best, time.perf_counter() - t0)
    return best / N_CALLS * 1e6


def parts_us():
    """µs per call of Φ, the predict and a 3-row Joseph update (15 states)."""
    n = 15
    rng = np.random.default_rng(0)
    # a covariance of the run's magnitudes: position m², velocity (m/s)², attitude rad², biases
    s = np.r_[np.full(3, 1.0), np.full(3, 0.01), np.full(3, 1e-4), np.full(3, 1e-7), np.full(3, 1e-3)]
    L = rng.normal(size=(n, n)) * 0.1 + np.eye(n)
    P = (s[:, None] * (L @ L.T) * s[None, :]).copy()
    Pi, PiT, Fd, F2 = np.eye(n), np.eye(n), np.empty((n, n)), np.empty((n, n))
    phi_args = (Pi, PiT, Fd, F2, np.eye(3), np.array([0.0, 0.0, -9.80]), np.zeros(3), np.zeros(6), np.zeros(3))
    phi = _per_call_us(_phi_loop, phi_args)
    pred = _per_call_us(_predict_loop, (Pi, PiT, P, np.full(n, 1e-12), np.zeros(n), np.empty((n, n)),
                                        np.empty((n, n)), np.empty((n, n)), np.empty(n)))
    H = np.zeros((3, n))
    H[0, 3] = H[1, 4] = H[2, 5] = 1.0
    upd = _per_call_us(_update_loop, (np.zeros(n), P, np.full(3, 0.01), H, np.eye(3) * 1e-4, np.empty(n),
                                      np.empty((n, n)), np.empty(3), np.empty((3, 3)), np.empty((3, n)),
                                      np.empty((3, n)), np.empty((3, n)), np.empty((3, 3)), np.empty((3, 3)),
                                      np.empty(3 * n, dtype=np.int64), np.empty(4, dtype=np.int64)))
    return phi, pred, upd


def main():
    t = {}
    for rate in (1.0, 100.0):
        _, rec, aids, cfg = _job("zupt", 3600.0, aid_rate=rate)
        t[rate] = _best(rec, aids, cfg, 2 if rate > 10 else 3)
    extra = 360_000 - 3_600
    per_epoch = (t[100.0] - t[1.0]) / extra * 1e6
    budget = 7.0 * t[1.0] / extra * 1e6
    print(f"1 h static, 100 Hz IMU: ZUPT at 1 Hz {t[1.0]:.3f} s, at 100 Hz {t[100.0]:.2f} s "
          f"({t[100.0] / t[1.0]:.0f}×); an extra epoch costs {per_epoch:.2f} µs, and 8× allows {budget:.2f} µs",
          flush=True)
    phi, pred, upd = parts_us()
    print(f"15 states, each alone in a compiled loop: Φ {phi:.2f} µs, predict {pred:.2f} µs, ZUPT update (Joseph) "
          f"{upd:.2f} µs: {phi + pred + upd:.2f} µs, {(phi + pred + upd) / budget:.1f}× the budget before the "
          f"epoch's mechanization, feedback and stores ({per_epoch - phi - pred - upd:.2f} µs of the measured epoch)")


if __name__ == "__main__":
    main()
