"""The filter's epochs in one compiled call per block: the compiled engine's loop.

:func:`run_epochs` does for a block of epochs what :func:`insthermal.navigate._filter_epoch` does for one — the
increments less the estimated errors mechanized, the covariance propagated with the epoch's covering noise (filterpy's
predict equations), the epoch's updates (filterpy's EKF update) from the aiding kinds the product ships (position and
velocity fixes, ZUPTs, body-velocity constraints), the closed-loop correction and what the run stores — without
returning to Python between epochs. Same equations, same order; ``tests/test_ekf.py`` checks it against the filterpy
engine on the same records. Any other :class:`~insthermal.aiding.Measurement` (a user's class), covariance sub-steps
or a callable residual PSD run epoch by epoch in Python instead.
"""

from __future__ import annotations

import contextlib
import math

import numpy as np
from numba import njit

from insthermal import earth
from insthermal.ekf import _correct_nav, _reported, _reported_accel_var, _reported_bias_cov
from insthermal.errordynamics import _transition_into, at_rest, rest_corrected
from insthermal.interrupts import uninterrupted
from insthermal.kalman import _kf_predict_diag, _qd_diag, _update_into
from insthermal.rotation import quat_to_dcm_1, skew_1
from insthermal.strapdown import _mechanize_kernel

__all__ = ["KIND_CODES", "run_epochs", "measurements", "run_block", "write_logs"]

KIND_CODES = {"position": 0, "velocity": 1, "zupt": 2, "nhc": 3}
"""The aiding kinds the compiled loop builds measurements for (:attr:`Measurement.kind`)."""
_ZUPT = KIND_CODES["zupt"]


@njit(cache=True, inline="always")
def _measurement(code, s, t_fix, t_epoch, val, sig, g, z, H, R):
    """One measurement (fix ``g`` of ``val``/``sig``), as the aiding classes' ``measurement`` builds it, into z (3,),
    H (3, n) and R (3, 3): returns its rows m ≤ 3 (their first m rows)."""
    n = H.shape[1]
    for r in range(3):
        for j in range(n):
            H[r, j] = 0.0
        for j in range(3):
            R[r, j] = 0.0
    if code == 0:  # position fix, the INS position moved to the fix's time by its velocity
        lat, h = s[0], s[2]
        rn, re = earth.radii(lat)
        lead = t_fix - t_epoch
        a0 = lat + s[3] * lead / (rn + h)
        a1 = s[1] + s[4] * lead / ((re + h) * math.cos(lat))
        a2 = h - s[5] * lead
        rn2, re2 = earth.radii(a0)
        z[0] = (a0 - val[g, 0]) * (rn2 + a2)
        z[1] = (a1 - val[g, 1]) * (re2 + a2) * math.cos(a0)
        z[2] = -(a2 - val[g, 2])
        for i in range(3):
            H[i, i] = 1.0
            R[i, i] = sig[g, i] ** 2
        return 3
    if code == 1 or code == 2:  # velocity fix, ZUPT: v̂ − v_known
        for i in range(3):
            z[i] = s[3 + i] - val[g, i]
            H[i, 3 + i] = 1.0
            R[i, i] = sig[g, i] ** 2
        return 3
    # body velocity over the measured (finite) components: z = C_bn v̂_n − v_b
    C_bn = quat_to_dcm_1(s[6:10]).T.copy()
    v = s[3:6].copy()
    Hv = C_bn @ skew_1(v)
    zb = C_bn @ v
    r = 0
    for i in range(3):
        if math.isfinite(val[g, i]):
            z[r] = zb[i] - val[g, i]
            for j in range(3):
                H[r, 3 + j] = C_bn[i, j]
                H[r, 6 + j] = Hv[i, j]
            R[r, r] = sig[g, i] ** 2
            r += 1
    return r


@njit(cache=True)
def run_epochs(s, dth, dvb, dk, uniform, dt, hold, j0, j1, t_end, f_mean, extra_g, extra_a, c_att, tau_rot,
               x, P, qc0, gm_rate, bi_cov, gb, ab, sf, ma, has_sf, ima, rotates,
               codes, idx, t_meas, val, sig,
               post, sigo, P_att, P_bg, b_est, a_est, sf_est, ma_est, nis, nis_dof, q_open, q_acc,
               inn_o, nis_o, skip_o, epoch_o, dof_o, store_prior, prior_state, prior_P, prior_b,
               smooth, Phi_o, Pp_o, Pu_o, x_o, B_o, e0, out1, sums, dT_ep, iat, atc, ib, irc, rate_ep, grc,
               first, c_rest, rest, hold_rate, c_acc):
    """The filter over epochs ``e0 … e0 + E − 1`` (rows ``j0[i] … j1[i]`` of the block's increments).

    ``s`` (16,), ``x`` (n,), ``P`` (n, n), ``gb``, ``ab``, ``sf``, ``ma``, ``atc`` (the accelerometer temperature
    coefficients, states at ``iat`` ≥ 0, multiplying ``dT_ep``: the epoch's temperature less the run's start) and
    ``q_acc`` are updated in place, and ``grc`` (the gyro rate coefficients, states at ``irc`` ≥ 0, multiplying
    ``rate_ep``: the epoch's temperature rate; the instability states at ``ib`` ≥ 0); the
    per-epoch outputs are written at ``e0 + i``, the update logs at each measurement's global index. Returns
    ``(x, P, last Φ, last Q_d, elapsed s)``.
    """
    n = P.shape[0]
    E = j0.shape[0]
    nk = codes.shape[0]
    # every per-epoch array allocated once here: with an update at every IMU sample, allocation cost as much as the
    # arithmetic. P and x alternate between two buffers (predict and update write the other one).
    Phi, PhiT, Fd, F2, M, Tm = (np.eye(n), np.eye(n), np.empty((n, n)), np.empty((n, n)), np.empty((n, n)),
                                np.empty((n, n)))
    P, Pn = P.copy(), np.empty((n, n))
    x, xn = x.copy(), np.empty(n)
    # a measurement (≤ 3 rows) and the update's scratch (kalman._update_into)
    z, H, R, y, S = np.empty(3), np.empty((3, n)), np.empty((3, 3)), np.empty(3), np.empty((3, 3))
    HP, KT, DT, SI, G = np.empty((3, n)), np.empty((3, n)), np.empty((3, n)), np.empty((3, 3)), np.empty((3, 3))
    nz, ptr = np.empty(3 * n, dtype=np.int64), np.empty(4, dtype=np.int64)
    cmax = max(1, np.max(j1 - j0)) if E else 1
    d_buf, v_buf = np.empty((cmax, 3)), np.empty((cmax, 3))
    elapsed = 0.0
    C2, f3, w3, vn, pb = np.empty((3, 3)), np.empty(3), np.zeros(3), np.empty(3), np.empty((3, 3))
    gt, abe, Crest, ds3, vs3 = np.empty(3), np.empty(3), np.empty((3, 3)), np.empty(3), np.empty(3)
    qc = np.empty(n)
    hq = np.empty(n)
    for i in range(E):
        k = e0 + i
        a_, b_ = j0[i], j1[i]
        cnt = b_ - a_
        _reported(gb, grc, irc, rate_ep[k], ab, atc, iat, dT_ep[k], gt, abe)
        d, v = d_buf[:cnt], v_buf[:cnt]
        _compensated(dth, dvb, dk, a_, cnt, uniform, dt, gt, abe, sf, ma, has_sf, ima, rotates, d, v)
        for c in range(3):
            b_est[k, c] = f_mean[k, c] + gt[c]
        sums[:] = 0.0
        _mechanize_kernel(s, d, v, dt, hold, cnt, out1, sums)
        T = cnt * dt
        qc[:] = qc0
        if c_att > 0.0:
            L = 0.0
            for r in range(cnt):
                L += math.sqrt(d[r, 0] ** 2 + d[r, 1] ** 2 + d[r, 2] ** 2)
            qc[6:9] += (c_att * L) ** 2 * tau_rot / (T * T)
        _sum_rows(d, v, cnt, ds3, vs3)  # Σ Δθ and Σ Δv: the rate, the turn and the accelerometer cover take them
        qa = _accel_turn(ds3, vs3, c_acc) * tau_rot / T**4 if c_acc > 0.0 else 0.0
        for c in range(3):
            qc[9 + c] += extra_g[i, c]
            qc[12 + c] += extra_a[i, c] + qa
            q_acc[c] += extra_g[i, c] * T
            q_acc[3 + c] += (extra_a[i, c] + qa) * T
        for c in range(6):
            q_open[k, c] = q_acc[c]
        for a in range(3):
            for c in range(3):
                C2[a, c] = sums[3 * a + c] / cnt
            f3[a] = sums[9 + a] / T
            vn[a] = s[3 + a]
        if rotates:
            for c in range(3):
                w3[c] = ds3[c] / T
        Cf = at_rest(_still(codes, idx, k), first, P, C2, f3, s[0], s[2], c_rest, rest, Crest,
                     math.sqrt(ds3[0] ** 2 + ds3[1] ** 2 + ds3[2] ** 2), hold_rate * T)  # a still epoch's F
        # _phi_qd's Φ and Q_d (one interval), Q_d folded into the predict's product (_kf_predict_diag)
        _transition_into(Phi, PhiT, Fd, F2, Cf, f3, s[0], s[2], vn, gm_rate, w3, n, T, has_sf, ima, iat, dT_ep[k], ib,
                         irc, rate_ep[k])
        for c in range(n):
            hq[c] = 0.5 * T * qc[c]
        _kf_predict_diag(Phi, PhiT, P, hq, x, M, Tm, Pn, xn)
        P, Pn, x, xn = Pn, P, xn, x
        for c in range(gb.shape[0]):
            gb[c] = gb[c] * math.exp(gm_rate[c] * T)
        elapsed += T
        if smooth:
            Phi_o[k] = Phi
            Pp_o[k] = P
        had = False
        for q in range(nk):
            g = idx[q, k]
            if g < 0:
                continue
            if not had and store_prior:
                prior_state[k, :] = s[:10]
                prior_P[k] = P
                prior_b[k, :] = b_est[k]
            had = True
            m = _measurement(codes[q], s, t_meas[g], t_end[i], val, sig, g, z, H, R)
            epoch_o[g] = k
            dof_o[g] = m
            finite = True
            for c in range(m):
                if not math.isfinite(z[c]):
                    finite = False
            if not finite:
                skip_o[g] = True
                nis_o[g] = np.nan
                continue
            nu = _update_into(x, P, z, H, R, m, xn, Pn, y, S, HP, KT, DT, SI, G, nz, ptr)
            P, Pn, x, xn = Pn, P, xn, x
            for c in range(m):
                inn_o[g, c] = y[c]
            nis_o[g] = nu
            nis[k] = nu if math.isnan(nis[k]) else nis[k] + nu
            nis_dof[k] += m
        if smooth:
            Pu_o[k] = P
            x_o[k, :] = x
        if had:
            rest_corrected(c_rest, rest, x[6], x[7], x[8])
            _correct_nav(s, x)
            _feedback(x, gb, ab, sf, ma, atc, grc, has_sf, ima, ib, iat, irc)
            x[:] = 0.0
        _reported(gb, grc, irc, rate_ep[k], ab, atc, iat, dT_ep[k], gt, abe)
        if smooth:
            B_o[k, :] = gt
        _store(k, s, P, bi_cov, abe, sf, ma, post, sigo, P_att, P_bg, a_est, sf_est, ma_est, ib, irc, rate_ep[k],
               iat, dT_ep[k], pb)
    # the last epoch's Q_d (what the filter object keeps): its Φ, Φᵀ and ½Δt·Q_c are still in their buffers
    Qd = _qd_diag(Phi, PhiT, hq) if E else np.zeros((n, n))
    return x, P, Phi, Qd, elapsed


@njit(cache=True, inline="always")
def _sum_rows(d, v, cnt, ds, vs):
    """Σ Δθ and Σ Δv of an epoch's compensated increments d, v (cnt × 3) into ds, vs (3,)."""
    for c in range(3):
        ds[c] = 0.0
        vs[c] = 0.0
    for r in range(cnt):
        for c in range(3):
            ds[c] += d[r, c]
            vs[c] += v[r, c]


@njit(cache=True, inline="always")
def _accel_turn(ds, vs, m):
    """(m·L⊥·‖Δv‖)² of an epoch, m²/s²: its rotation L = Σ Δθ (``ds``, rad) across its velocity increment
    Δv = Σ Δv (``vs``, m/s), times the unmodelled accelerometer scale factor + misalignment m
    (NavConfig.accel_sf_misalignment). Over T it moves the accelerometer error m·f by m·‖f‖·L⊥ = m·L⊥·‖Δv‖/T, so the
    bias walk's PSD is this times τ/T⁴ (τ the turn's duration, as the gyro's (m·L)²·τ/T²)."""
    # ‖L × Δv‖ = L⊥·‖Δv‖
    cx, cy, cz = ds[1] * vs[2] - ds[2] * vs[1], ds[2] * vs[0] - ds[0] * vs[2], ds[0] * vs[1] - ds[1] * vs[0]
    return m * m * (cx * cx + cy * cy + cz * cz)


@njit(cache=True, inline="always")
def _still(codes, idx, k):
    """Whether epoch k carries a ZUPT (the aiding says the unit is still there)."""
    for q in range(codes.shape[0]):
        if codes[q] == _ZUPT and idx[q, k] >= 0:
            return True
    return False


@njit(cache=True, inline="always")
def _feedback(x, gb, ab, sf, ma, atc, grc, has_sf, ima, ib, iat, irc):
    """Closed-loop feedback of the error states into the accumulated estimates (in place)."""
    for c in range(3):
        gb[c] += x[9 + c]
        ab[c] += x[12 + c]
        if ib >= 0:
            gb[3 + c] += x[ib + c]
        if iat >= 0:
            atc[c] += x[iat + c]
        if irc >= 0:
            grc[c] += x[irc + c]
    if has_sf:
        for c in range(3):
            sf[c] += x[15 + c]
    if ima >= 0:
        for c in range(6):
            ma[c] += x[ima + c]


@njit(cache=True, inline="always")
def _compensated(dth, dvb, dk, a_, cnt, uniform, dt, gb, ab, sf, ma, has_sf, ima, rotates, d, v):
    """The epoch's increments less the estimated errors: (ω̃ − b̂)·Δt to first order in ŝ and M̂, and f̃ − â, into
    d and v (cnt × 3)."""
    for r in range(cnt):
        st = dt if uniform else dk[a_ + r]
        for c in range(3):
            d[r, c] = dth[a_ + r, c] - gb[c] * st
            v[r, c] = dvb[a_ + r, c] - ab[c] * st
    if rotates:
        if has_sf:
            for r in range(cnt):
                for c in range(3):
                    d[r, c] = d[r, c] - sf[c] * d[r, c]
        if ima >= 0:
            for r in range(cnt):
                d0, d1, d2 = d[r, 0], d[r, 1], d[r, 2]
                d[r, 0] = d0 - (ma[0] * d1 + ma[1] * d2)
                d[r, 1] = d1 - (ma[2] * d0 + ma[3] * d2)
                d[r, 2] = d2 - (ma[4] * d0 + ma[5] * d1)


@njit(cache=True, inline="always")
def _store(k, s, P, bi_cov, ab, sf, ma, post, sigo, P_att, P_bg, a_est, sf_est, ma_est, ib, irc, rate, iat, dT, pb):
    """What the run keeps of epoch k: the state, every σ, the attitude and the reported biases' covariance
    (:func:`insthermal.ekf._reported_bias_cov`, the accelerometer's σ with coefficient states at ``iat`` ≥ 0), the
    estimates. Element by element (``pb`` (3, 3) is scratch): a row view costs two atomic reference counts."""
    for c in range(10):
        post[k, c] = s[c]
    for c in range(P.shape[0]):
        sigo[k, c] = math.sqrt(P[c, c])
    for a in range(3):
        for c in range(3):
            P_att[k, a, c] = P[6 + a, 6 + c]
    _reported_bias_cov(P, bi_cov, ib, irc, rate, pb)
    for a in range(3):
        for c in range(3):
            P_bg[k, a, c] = pb[a, c]
    if iat >= 0:
        va = np.empty(3)
        _reported_accel_var(P, iat, dT, va)
        for c in range(3):
            sigo[k, 12 + c] = math.sqrt(va[c])
    for c in range(3):
        a_est[k, c] = ab[c]
        sf_est[k, c] = sf[c]
    if ma_est.shape[0] > 0:
        for c in range(6):
            ma_est[k, c] = ma[c]


def measurements(ep, ekf, st, cfg):
    """The aiding as flat arrays for the compiled loop, or None where the epochs must
    run in Python: the filterpy engine, covariance sub-steps, a callable residual PSD, a spilled smoother store, or
    an aiding class the loop does not build measurements for."""
    from insthermal.aiding import BodyVelocity, PositionFixes, VelocityFixes, Zupt

    exact = {"position": PositionFixes, "velocity": VelocityFixes, "zupt": Zupt, "nhc": BodyVelocity}
    if (ekf.engine != "compiled" or int(cfg.covariance_substeps) != 1 or cfg.gyro_bias_psd is not None
            or st.spill is not None
            or any(type(a) is not exact.get(kind) for kind, (a, _, _) in ep.served.items())):
        return None
    codes, idx, t, val, sig, offs = [], [], [], [], [], {}
    off = 0
    for kind in st.at_epoch:
        a = ep.served[kind][0]
        codes.append(KIND_CODES[kind])
        i = st.at_epoch[kind]
        idx.append(np.where(i >= 0, i + off, -1))
        t.append(a.t_s)
        val.append(a.llh if kind == "position" else a.v_b if kind == "nhc" else a.v_n)
        sig.append(a.sigma_m if kind == "position" else a.sigma_mps)
        offs[kind] = (off, off + a.t_s.size)
        off += a.t_s.size
    K = ep.K
    cat = lambda xs, shape: np.ascontiguousarray(np.concatenate(xs), dtype=float) if xs else np.zeros(shape)
    return {"codes": np.asarray(codes, dtype=np.int64), "idx": np.ascontiguousarray(
                np.vstack(idx) if idx else np.zeros((0, K)), dtype=np.int64),
            "t": cat(t, (0,)), "val": cat(val, (0, 3)), "sig": cat(sig, (0, 3)), "offs": offs,
            "inn": np.full((off, 3), np.nan), "nis": np.full(off, np.nan), "skipped": np.zeros(off, dtype=bool),
            "epoch": np.full(off, -1, dtype=np.int64), "dof": np.full(off, 3, dtype=np.int64)}


def run_block(e0, e1, r0, dth, dvb, dk, f_rows, fl, record, th, ep, cfg, s, ekf, st, hold, run, fast):
    """Epochs e0 … e1 − 1 of a block in one compiled call (:func:`run_epochs`)."""
    from insthermal.navigate import _thermal_psds
    from insthermal.runlength import _epoch_means

    starts, ends, dt = ep.starts[e0:e1], ep.ends[e0:e1], record.dt
    counts = ends - starts
    if f_rows is not None:
        st.f_mean[e0:e1] = _epoch_means(f_rows, counts)
    # the epochs' covering PSDs (_thermal_psds, as _covering_noise takes them): the rate at each epoch's first row
    E = e1 - e0
    outside = (_epoch_means(fl[:, None].astype(float), counts)[:, 0] > 0) if fl is not None else np.zeros(E, bool)
    extra_g, extra_a = np.zeros((E, 3)), np.zeros((E, 3))
    g_rate, g_temp, acc = _thermal_psds(th, cfg, starts, outside)
    for eg in (g_rate, g_temp):
        if eg is not None:
            extra_g += eg
    if acc is not None:
        extra_a += acc
    dim = ekf.DIM
    one = lambda *shape: np.zeros((1,) + shape)
    prior = (st.prior_state, st.prior_P, st.prior_b) if cfg.store_prior else (one(10), one(dim, dim), one(3))
    smooth = (st.Phi, st.Pp, st.Pu, st.x, st.B) if cfg.smooth else (one(dim, dim), one(dim, dim), one(dim, dim),
                                                                     one(dim), one(3))
    gb, ab = ekf._gb.copy(), ekf.accel_bias_.copy()
    sf, ma = ekf.gyro_sf_.copy(), ekf.gyro_misalignment_.copy()
    atc, grc = ekf.accel_tc_.copy(), ekf.gyro_rate_coeff_.copy()
    with uninterrupted(), _breakdown_named(record, starts, ends):
        x, P, Phi, Qd, elapsed = run_epochs(
            s, np.ascontiguousarray(dth), np.ascontiguousarray(dvb), np.ascontiguousarray(dk[:, 0]), run["uniform"], dt,
            hold, starts - r0, ends - r0, record.t_s[ends - 1], st.f_mean, extra_g, extra_a,
            float(cfg.gyro_sf_misalignment or 0.0), float(th.tau_rot), ekf.kf.x[:, 0].copy(), ekf.kf.P, ekf._qc,
            ekf._gm_rate, ekf.bias_instability_cov, gb, ab, sf, ma, ekf.has_scale_factor, ekf.i_misalignment,
            ekf.rotates, fast["codes"], fast["idx"], fast["t"], fast["val"], fast["sig"], st.post, st.sig, st.P_att,
            st.P_bg, st.b_est, st.a_est, st.sf_est, st.ma_est if st.ma_est is not None else np.zeros((0, 6)), st.nis,
            st.nis_dof, st.q_open, run["q_acc"], fast["inn"], fast["nis"], fast["skipped"], fast["epoch"], fast["dof"],
            bool(cfg.store_prior), *prior, bool(cfg.smooth), *smooth, e0, run["out1"], run["sums"][0], st.dT,
            ekf.i_accel_tc, atc, ekf.i_instability, ekf.i_rate_coeff, st.rate, grc, bool(cfg.rest_first_estimate),
            run["c_rest"], run["rest"], run["hold_rate"], float(cfg.accel_sf_misalignment or 0.0))
    ekf.kf.x, ekf.kf.P, ekf.kf.F, ekf.kf.Q = x.reshape(-1, 1), P, Phi, Qd
    ekf._gb, ekf.accel_bias_, ekf.gyro_sf_, ekf.gyro_misalignment_, ekf.accel_tc_ = gb, ab, sf, ma, atc
    ekf.gyro_rate_coeff_ = grc
    ekf.t_s += elapsed


@contextlib.contextmanager
def _breakdown_named(record, starts, ends):
    """A division by zero inside the compiled loop (a singular innovation covariance: the covariance has left the
    float range) stopped with the epochs' time span and the likely cause, not as an internal error."""
    try:
        yield
    except ZeroDivisionError:
        t0, t1 = float(record.t_s[starts[0]]), float(record.t_s[ends[-1] - 1])
        raise RuntimeError(f"the filter's covariance broke down (left the float range) between t = {t0:.6g} and "
                           f"{t1:.6g} s: a noise, σ or coefficient far beyond any unit? (check the tuning options' "
                           "units)") from None


def write_logs(ep, ekf, st, fast):
    """The compiled loop's update logs into each kind's log; a skipped (non-finite) measurement warned as the
    filter warns it."""
    import warnings

    from insthermal.ekf import MeasurementWarning

    labels = {"position": "position fix", "velocity": "velocity fix", "zupt": "ZUPT", "nhc": "body velocity"}
    for kind, (a, b) in fast["offs"].items():
        lg = st.logs[kind]
        for key in ("inn", "nis", "skipped", "epoch", "dof"):
            lg[key][...] = fast[key][a:b]
        for i in np.flatnonzero(lg["skipped"]):
            ekf.n_skipped += 1
            t = float(ep.served[kind][0].t_s[i])
            warnings.warn(f"{labels[kind]}: non-finite measurement at t = {t:.3f} s skipped ({ekf.n_skipped} so "
                          "far)", MeasurementWarning, stacklevel=4)
