"""The navigator: an IMU record (+ thermal model, + aiding) → a navigation solution.

``navigate`` is what a navigation engineer runs on their own log; the simulator calls the same
function on the records it makes. It sees no truth. Per epoch (the output grid, 1 s by default,
plus every aiding time):

1. the RBF prediction f(T) of every IMU sample is removed from the angle increments (the
   deterministic input), then the filter's residual-bias estimate b̂_g (and b̂_a, ŝ_g);
2. the strapdown kernel (:mod:`insthermal.strapdown`) runs over the epoch's samples;
3. the error-state EKF (:mod:`insthermal.ekf`) propagates with the epoch's mean C_nb, f_n;
4. the aiding measurements of the epoch update it (position, velocity, ZUPT, in this order);
5. the estimate is fed back into the INS and the error state reset (closed loop).

Without aiding the INS runs free (no filter; vertical channel held unless asked otherwise).
An aiding time is served at the IMU sample nearest to it; a position fix is moved to that
sample by the velocity (lever in time, not in space).
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from dataclasses import dataclass

import numpy as np

from insthermal import alignment
from insthermal.aiding import BodyVelocity, Measurement, PositionFixes, VelocityFixes, Zupt
from insthermal.diagnostics import (  # noqa: F401  (re-exported)
    SMALL_ANGLE_SIGMA,
    NavigationWarning,
    _check_first_fix,
    _check_physical,
    _check_zupt_motion,
    _diagnose,
)
from insthermal.ekf import ResidualBiasEKF
from insthermal.errordynamics import at_rest, rest_corrected
from insthermal.model import ExtrapolationWarning
from insthermal.navconfig import NavConfig
from insthermal.records import NavRecord, temperature_rate
from insthermal.rotation import euler_to_quat
from insthermal.runlength import (  # noqa: F401  (re-exported: the tests and older code import them from here)
    ROTATION_RATE_THRESHOLD,
    TEMPERATURE_RATE_THRESHOLD,
    _epoch_means,
    _longest_rotation_s,
    _longest_run_s,
    _longest_temperature_run_s,
)
from insthermal.smoother import _smooth_run, _SmootherSpill, rts_smooth  # noqa: F401  (rts_smooth re-exported)
from insthermal.solution import _DOF, _STATE_NAMES, NavSolution, UpdateLog  # noqa: F401  (re-exported)
from insthermal.strapdown import NavState, _mechanize_kernel

# NavConfig, NavSolution, UpdateLog, NavigationWarning and rts_smooth are importable from here too (their homes:
# navconfig, solution, diagnostics, smoother)
__all__ = ["navigate", "AIDING_ORDER"]

AIDING_ORDER = ("position", "velocity", "zupt", "nhc")
_AID_TYPES = (PositionFixes, VelocityFixes, Zupt, BodyVelocity)  # the shipped kinds


def _aiding_list(aiding):
    """The aiding sources in update order: the shipped kinds in ``AIDING_ORDER``, any other
    :class:`~insthermal.aiding.Measurement` after them in the order given."""
    if aiding is None:
        return []
    if isinstance(aiding, Measurement):
        aiding = [aiding]
    out = list(aiding)
    bad = next((a for a in out if not isinstance(a, Measurement)), None)
    if bad is not None:
        raise ValueError(f"`aiding` items must be measurements (PositionFixes, VelocityFixes, Zupt, BodyVelocity or "
                         f"an insthermal.aiding.Measurement), got {type(bad).__name__}")
    kinds = [a.kind for a in out]
    if len(set(kinds)) != len(kinds):
        raise ValueError(f"`aiding`: one source per kind, got {kinds}")
    if any(getattr(a, "dof", 3) > 3 for a in out):
        raise ValueError("`aiding`: a measurement has at most 3 components here")
    rank = {k: i for i, k in enumerate(AIDING_ORDER)}
    return sorted(out, key=lambda a: (rank.get(a.kind, len(rank)), kinds.index(a.kind)))


def _sorted_unique(a):
    """np.unique of a 1-D integer array by a sort: numpy's hashing unique took 0.1 s on a 1 h record's 360,000
    epochs, the sort 10 ms."""
    s = np.sort(a)
    return s[np.r_[True, s[1:] != s[:-1]]] if s.size else s


def _event_epochs(a, t_s, t0, dt, name):
    """Sample index (epoch end, 1 … N) of every aiding time; -1 where outside the record."""
    t = a.t_s
    j = np.searchsorted(t_s, t)
    jl = np.clip(j - 1, 0, t_s.size - 1)
    jr = np.clip(j, 0, t_s.size - 1)
    near = np.where(np.abs(t_s[jl] - t) <= np.abs(t_s[jr] - t), jl, jr)
    inside = np.abs(t_s[near] - t) <= 0.5 * dt * (1 + 1e-9)
    ends = np.where(inside, near + 1, -1)
    if not inside.any():
        raise ValueError(f"{a.name}: no {a.kind} aiding inside the record's span ({t0:.3f}–{t_s[-1]:.3f} s); "
                         f"the aiding spans {t[0]:.3f}–{t[-1]:.3f} s")
    return ends


def _align(record, model, rate, llh0, cfg, info):
    """Static coarse alignment on the configured window (the first ``align_s``, or a span — ``'auto'`` is resolved
    to one before, by :func:`insthermal.alignment.start_at_window`), the thermal prediction removed first;
    ``init_heading`` replaces gyrocompassing."""
    n, t_s = len(record), record.t_s
    win = cfg.align_window_s
    thr = (cfg.align_max_rate_dps, cfg.align_max_accel_mps2)
    f_align = None
    if model is not None:
        # the prediction over the window's rows only (the rows coarse_alignment takes)
        na = alignment.window_rows(record, cfg.align_s, win)[1]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ExtrapolationWarning)
            f_align = model.predict(record.temp_c[:na], t_s[:na], None if rate is None else rate[:na], lagged=True)
        f_align = np.vstack([f_align, np.zeros((n - na, 3))])
    al = alignment.coarse_alignment(record, llh0[0], llh0[2], cfg.align_s, f_align, *thr, window_s=win,
                                    heading=cfg.init_heading, accel_bias_sigma_mps2=max(cfg.ekf.accel_bias_sigma))
    info["alignment"] = {"rpy_deg": [float(x) for x in np.degrees(al.rpy)], "span_s": list(al.span_s),
                         "heading": "given" if cfg.init_heading is not None else "gyrocompassing",
                         "heading_noise_deg": float(np.degrees(al.heading_noise_rad)),
                         "tilt_noise_deg": float(np.degrees(al.tilt_noise_rad))}
    return al.rpy, al


def navigate(record: NavRecord, aiding=None, model=None, config: NavConfig | None = None):
    """Run the filter-integrated INS over a record.

    Parameters
    ----------
    record : NavRecord
        IMU increments (and temperature, needed with a model).
    aiding : PositionFixes, VelocityFixes, Zupt or a sequence of them, optional
        At most one of each kind.
    model : ThermalBiasModel or SelectedModel, optional
        RBF thermal model: its prediction is removed from the gyro as a deterministic input.
    config : NavConfig, optional

    Returns
    -------
    NavSolution

    Raises
    ------
    ValueError
        Bad record or aiding (outside the record's span, unsorted times), a model without a
        temperature column, a non-static alignment window, no initial position.
    """
    cfg = NavConfig() if config is None else config
    if not isinstance(cfg, NavConfig):
        hint = " (NavConfig(**d) builds one from a dict)" if isinstance(cfg, dict) else ""
        raise ValueError(f"`config` must be a NavConfig, got {type(cfg).__name__}{hint}")
    if not isinstance(record, NavRecord):
        raise ValueError(f"`record` must be a NavRecord, got {type(record).__name__}")
    aids = _aiding_list(aiding)
    if model is not None and record.temp_c is None:
        raise ValueError(f"{record.name}: a thermal model needs a temperature_c column, and the record has none")
    use_filter = bool(aids) if cfg.use_filter is None else bool(cfg.use_filter)
    if use_filter and not aids:
        raise ValueError("`use_filter` needs aiding")
    hold = cfg.vertical == "hold" or (cfg.vertical == "auto" and not use_filter)
    info = {"name": record.name, "filter": use_filter, "vertical": "hold" if hold else "free", "t0_s": record.t0_s,
            "nis_window": cfg.nis_window, "nav_config": cfg}
    if model is not None and getattr(model, "temp_lag_s", 0):
        # the model's input temperature for the whole record, before anything cuts it (below: ``lagged=True``)
        record = dataclasses.replace(record, temp_c=model.input_temperature(record.t_s, record.temp_c))
    record, cfg = alignment.start_at_window(record, aids, model, cfg, info)
    th = _thermal_input(record, model, cfg, info)
    ep = _epochs(record, aids, cfg, use_filter)
    if use_filter:
        _check_zupt_motion(ep)
    s, ekf, ekf_cfg, p0_extra = _initial_state(record, ep, model, th, cfg, use_filter, info)
    st = _Store(record, ep, ekf, cfg, info, th)
    _run(record, model, th, ep, cfg, s, ekf, st, hold)
    sol = _solution(record, ep, ekf, st, info)
    _check_physical(sol, record.name)
    if cfg.smooth and use_filter:
        _smooth_run(sol, record, th, ep, ekf, st)
    if use_filter:
        # what the coefficient priors let the biases move by at each epoch, (σ_κ·ΔT)² and (σ_κr·Ṫ)², joins the
        # covering noise accumulated so far (the run's own array: nothing else reads it)
        if ekf.i_accel_tc >= 0:
            st.q_open[:, 3:] += (st.dT[:, None] * np.asarray(ekf_cfg.accel_temp_coeff_sigma, dtype=float)) ** 2
        if ekf.i_rate_coeff >= 0:
            st.q_open[:, :3] += (st.rate[:, None] * np.asarray(ekf_cfg.gyro_rate_coeff_sigma, dtype=float)) ** 2
        _diagnose(sol, ekf, ekf_cfg, st.q_open, p0_extra, cfg, info)
    return sol


@dataclass(frozen=True)
class _Thermal:
    """What the temperature drives: the rate, the covering coefficients (abs, SI) and their time constants."""

    rate: np.ndarray | None
    tc_g: np.ndarray | None
    tc_a: np.ndarray | None
    kr_g: np.ndarray | None
    tc_gx: np.ndarray | None
    tau_x: float
    tau_rot: float
    accel_T: np.ndarray | None


def _thermal_input(record, model, cfg, info):
    """The temperature rate (where the model or the covering noise need it) and the covering terms."""
    t_s = record.t_s
    absv = lambda v: None if v is None else np.abs(np.asarray(v, dtype=float))
    tc_g, tc_a, kr_g = absv(cfg.gyro_bias_temp_coeff), absv(cfg.accel_bias_temp_coeff), absv(cfg.gyro_bias_rate_coeff)
    tc_gx = tc_g if cfg.gyro_bias_temp_coeff_extrapolated is None or model is None \
        else absv(cfg.gyro_bias_temp_coeff_extrapolated)
    if tc_gx is not None and tc_gx.shape != (3,):
        raise ValueError(f"`gyro_bias_temp_coeff_extrapolated` must be 3 numbers, got "
                         f"{cfg.gyro_bias_temp_coeff_extrapolated!r}")
    covering = tc_g is not None or tc_gx is not None or tc_a is not None or kr_g is not None
    if covering and record.temp_c is None:
        raise ValueError(f"{record.name}: temperature coefficients of the biases need a temperature_c column")
    rc_states = cfg.ekf is not None and getattr(cfg.ekf, "gyro_rate_coeff_sigma", None) is not None
    if rc_states and record.temp_c is None:
        raise ValueError(f"{record.name}: gyro rate-coefficient states need a temperature_c column")
    needs_rate = (model is not None and getattr(model, "uses_rate", False) or cfg.gyro_bias_psd is not None
                  or covering or rc_states)
    rate = temperature_rate(t_s, record.temp_c) if needs_rate and record.temp_c is not None else None
    tau_x = cfg.temp_coeff_tau_s
    if rate is not None and model is not None and cfg.gyro_bias_temp_coeff_extrapolated is not None:
        # beyond its range a clamped model leaves the whole slope for as long as the temperature keeps moving one
        # way: the walk covers that ramp to its end
        tau_x = max(tau_x, _longest_temperature_run_s(t_s, rate))
        info["extrapolated_tau_s"] = tau_x
    tau_rot = cfg.rotation_tau_s
    if tau_rot == "auto":
        tau_rot = _longest_rotation_s(record) if cfg.gyro_sf_misalignment or cfg.accel_sf_misalignment else 10.0
        info["rotation_tau_s"] = tau_rot
    # d²T/dt² from the smoothed rate, smoothed again over the same window (it is a second derivative)
    accel_T = temperature_rate(t_s, rate) if kr_g is not None else None
    if model is not None:
        info["thermal_model"] = {"inputs": getattr(model, "inputs", "temperature"),
                                 "temp_lag_s": getattr(model, "temp_lag_s", 0.0)}
    return _Thermal(rate, tc_g, tc_a, kr_g, tc_gx, tau_x, tau_rot, accel_T)


@dataclass(frozen=True)
class _Epochs:
    """The epoch grid: epoch k integrates rows ``starts[k]:ends[k]``; per aiding kind (source, measurement indices
    used, their epochs)."""

    m: int
    ends: np.ndarray
    starts: np.ndarray
    served: dict

    @property
    def K(self):
        return self.ends.size


def _epochs(record, aids, cfg, use_filter):
    """The output grid every ``output_interval_s`` and every aiding time (with a filter)."""
    n, dt, t_s, t0 = len(record), record.dt, record.t_s, record.t0_s
    m = max(1, int(round(cfg.output_interval_s / dt)))
    grid = np.arange(m, n + 1, m)
    if grid.size == 0 or grid[-1] != n:
        grid = np.r_[grid, n]
    ev = {}
    for a in aids:
        e = _event_epochs(a, t_s, t0, dt, record.name)
        out = int((e < 1).sum())
        if out:
            warnings.warn(f"{a.name}: {out} of {e.size} {a.kind} measurement(s) outside the record's span "
                          f"({t0:.3f}–{t_s[-1]:.3f} s) not used", NavigationWarning, stacklevel=3)
        ev[a.kind] = (a, e)
    ends = _sorted_unique(np.concatenate([grid] + [e[e >= 1] for _, e in ev.values()])) if use_filter else grid
    served = {}
    for kind, (a, e) in ev.items():
        ok = np.flatnonzero(e >= 1)
        served[kind] = (a, ok, np.searchsorted(ends, e[ok]))
    return _Epochs(m, ends, np.r_[0, ends[:-1]], served)


def _initial_state(record, ep, model, th, cfg, use_filter, info):
    """Position (given or the first fix), velocity (given, zero, or the first velocity fix), attitude (given or
    aligned), and the filter with its initial covariance."""
    t0 = record.t0_s
    aid = {k: v[0] for k, v in ep.served.items()}
    if cfg.init_llh is not None:
        llh0 = np.asarray(cfg.init_llh, dtype=float)
        if "position" in aid:
            _check_first_fix(aid["position"], llh0, cfg, t0)
    elif "position" in aid:
        a = aid["position"]
        llh0 = a.llh[0].copy()
        if a.t_s[0] - t0 > 1.0:
            warnings.warn(f"{a.name}: the first position fix ({a.t_s[0]:.3f} s) is {a.t_s[0] - t0:.1f} s after the "
                          "start; it is used as the initial position", NavigationWarning, stacklevel=3)
    else:
        raise ValueError(f"{record.name}: no initial position: give init_llh (--init-llh LAT,LON,H) or position "
                         "fixes")
    v0 = np.zeros(3) if cfg.init_v_n is None else np.asarray(cfg.init_v_n, dtype=float)
    ekf_cfg = cfg.ekf
    if cfg.init_v_n is None and "velocity" in aid and aid["velocity"].t_s[0] - t0 <= 1.0:
        # started from the first velocity fix: the filter's initial velocity σ is at least that fix's
        a = aid["velocity"]
        v0 = a.v_n[0].copy()
        ekf_cfg = dataclasses.replace(ekf_cfg, vel_sigma_mps=max(ekf_cfg.vel_sigma_mps, float(a.sigma_mps[0].max())))
    p0_extra = None
    lo, hi = (getattr(model, "x_lo_", None), getattr(model, "x_hi_", None)) if model is not None else (None, None)
    if use_filter and th.tc_gx is not None and lo is not None:
        # a run that starts outside the model's calibrated range starts with the residual the clamped model leaves
        # there: up to the unit's whole slope times the distance
        T0 = float(np.nanmedian(record.temp_c[:max(1, int(np.searchsorted(record.t_s - t0, 10.0)))]))
        dist = max(float(lo[0]) - T0, T0 - float(hi[0]), 0.0)
        if np.isfinite(dist) and dist > 0:  # (a model with every axis switched off has no range: nan)
            p0_extra = (th.tc_gx * dist) ** 2
            info["initial_extrapolation_c"] = dist
    al = None
    if cfg.init_rpy is not None:
        rpy0 = np.asarray(cfg.init_rpy, dtype=float)
    else:
        rpy0, al = _align(record, model, th.rate, llh0, cfg, info)
        if use_filter:
            sig = alignment.initial_attitude_sigma(al, ekf_cfg.att_sigma_rad, cfg.init_heading is not None)
            ekf_cfg = dataclasses.replace(ekf_cfg, att_sigma_rad=tuple(float(x) for x in sig))
    s = NavState(float(llh0[0]), float(llh0[1]), float(llh0[2]), v0, euler_to_quat(rpy0), None, None).to_array()
    ekf = ResidualBiasEKF(ekf_cfg, engine=cfg.engine) if use_filter else None
    if ekf is not None and p0_extra is not None:
        ekf.kf.P[9:12, 9:12] += np.diag(p0_extra)  # the initial residual only (not the state's stationary σ)
    if ekf is not None and al is not None:
        win = al.span_s
        # ZUPTs, velocity fixes or NHC inside the window let the filter gyrocompass on the window's data once more
        again = any(k in ("zupt", "velocity", "nhc") and np.any((a.t_s > win[0]) & (a.t_s <= win[1]))
                    for k, (a, _, _) in ep.served.items())
        ekf.kf.P = alignment.aligned_covariance(ekf.kf.P, al, float(llh0[0]), ekf.i_instability,
                                                cfg.init_heading is not None, again, h=float(llh0[2]))
        if cfg.init_heading is not None:  # a unit that cannot gyrocompass: the window measures its gyro bias
            x, ekf.kf.P, z, R = alignment.window_gyro_bias(ekf.kf.P, al, float(llh0[0]), ekf_cfg.gyro_arw,
                                                           ekf.i_instability, ekf.bias_instability_var, again)
            ekf.kf.x = x[:, None]
            ekf.correct(s)
            info["alignment"]["gyro_bias_dph"] = [float(v) for v in np.degrees(z) * 3600.0]
            info["alignment"]["gyro_bias_sigma_dph"] = [float(v) for v in np.degrees(np.sqrt(np.diag(R))) * 3600.0]
        info["alignment"]["initial_sigma_deg"] = [float(x) for x in np.degrees(np.sqrt(np.diag(ekf.kf.P)[6:9]))]
    if use_filter:
        info["ekf_config"] = ekf_cfg
        info["state_names"] = _STATE_NAMES[:15 + 3 * ekf.has_scale_factor] + (
            ("gyro_mis_xy", "gyro_mis_xz", "gyro_mis_yx", "gyro_mis_yz", "gyro_mis_zx", "gyro_mis_zy")
            if ekf.i_misalignment >= 0 else ()) + (
            ("gyro_bias_gm_x", "gyro_bias_gm_y", "gyro_bias_gm_z") if ekf.i_instability >= 0 else ()) + (
            ("accel_tc_x", "accel_tc_y", "accel_tc_z") if ekf.i_accel_tc >= 0 else ()) + (
            ("gyro_rate_coeff_x", "gyro_rate_coeff_y", "gyro_rate_coeff_z") if ekf.i_rate_coeff >= 0 else ())
    return s, ekf, ekf_cfg, p0_extra


class _Store:
    """What the run writes at every epoch: the navigation state, σ, covariance blocks, estimates, NIS and the update
    logs, and what the smoother needs."""

    def __init__(self, record, ep, ekf, cfg, info, th=None):
        K = ep.K
        dim = ekf.DIM if ekf is not None else 15
        self.post = np.empty((K, 10))
        self.sig = np.full((K, dim), np.nan)
        self.P_att = np.full((K, 3, 3), np.nan)
        self.P_bg = np.full((K, 3, 3), np.nan)
        self.b_est, self.f_mean = np.zeros((K, 3)), np.zeros((K, 3))
        self.a_est, self.sf_est = np.zeros((K, 3)), np.zeros((K, 3))
        self.ma_est = np.zeros((K, 6)) if ekf is not None and ekf.i_misalignment >= 0 else None
        self.nis = np.full(K, np.nan)
        self.nis_dof = np.zeros(K, dtype=int)
        # the covering noise added to the bias states so far: with the prior, how far an estimate may wander
        self.q_open = np.zeros((K, 6)) if ekf is not None else None
        self.prior_state = np.full((K, 10), np.nan) if cfg.store_prior else None
        self.prior_P = np.full((K, dim, dim), np.nan) if cfg.store_prior else None
        self.prior_b = np.full((K, 3), np.nan) if cfg.store_prior else None
        self.logs = {k: {"inn": np.full((a.t_s.size, 3), np.nan), "nis": np.full(a.t_s.size, np.nan),
                         "skipped": np.zeros(a.t_s.size, dtype=bool), "epoch": np.full(a.t_s.size, -1),
                         "dof": np.full(a.t_s.size, 3)} for k, (a, _, _) in ep.served.items()}
        # per epoch, the measurement index of each kind (-1: none); the kinds in AIDING_ORDER, then the others
        self.at_epoch = {}
        for kind, (a, ok, e) in ep.served.items():
            idx = np.full(K, -1)
            idx[e] = ok  # several measurements of one kind at one epoch: the last one is used
            self.at_epoch[kind] = idx
            multi = e.size - _sorted_unique(e).size
            if multi:
                warnings.warn(f"{a.name}: {multi} {kind} measurement(s) share an IMU sample with a later one and are "
                              "not used (aiding faster than the IMU?)", NavigationWarning, stacklevel=4)
        self.spill = None
        self.n_extrap = 0
        # per epoch, the temperature less the run's start (what accelerometer temperature-coefficient states multiply)
        self.dT = np.zeros(K)
        if ekf is not None and ekf.i_accel_tc >= 0:
            if record.temp_c is None:
                raise ValueError(f"{record.name}: accelerometer temperature-coefficient states need a temperature_c "
                                 "column")
            T_ep = _epoch_means(record.temp_c[ep.starts[0]:ep.ends[-1], None].astype(float), ep.ends - ep.starts)[:, 0]
            self.dT = T_ep - T_ep[0]
        # and its rate (what gyro rate-coefficient states multiply)
        self.rate = np.zeros(K)
        if ekf is not None and ekf.i_rate_coeff >= 0:
            self.rate = _epoch_means(th.rate[ep.starts[0]:ep.ends[-1], None].astype(float), ep.ends - ep.starts)[:, 0]
        if cfg.smooth and ekf is not None:
            need = 3 * K * dim * dim * 8
            if need > cfg.smoother_memory_gb * 1e9:
                self.spill = _SmootherSpill(K, dim, need, record.name)
                self.Phi, self.Pp, self.Pu = self.spill.arrays
                info["smoother_spill_gb"] = need / 1e9
            else:
                self.Phi, self.Pp, self.Pu = (np.empty((K, dim, dim)) for _ in range(3))
            self.x = np.zeros((K, dim))
            self.B = np.zeros((K, 3))


def _run(record, model, th, ep, cfg, s, ekf, st, hold):
    """Mechanize block by block (bounded memory on long logs): free inertial in one kernel call per block, or epoch
    by epoch with the filter's propagation, the updates of the epoch and the closed-loop correction."""
    dt, t_s, m, ends, starts = record.dt, record.t_s, ep.m, ep.ends, ep.starts
    intervals = record.intervals()
    run = {"uniform": bool(np.all(intervals == dt)), "sums": np.zeros((int(cfg.covariance_substeps), 12)),
           "out1": np.empty((1, 10)), "q_acc": np.zeros(6), "c_rest": np.zeros((3, 3)), "rest": np.zeros(1, np.int64),
           # a unit that cannot gyrocompass holds a still span's first attitude while it turns less than this (at_rest)
           "hold_rate": -1.0 if cfg.rest_first_estimate else math.radians(cfg.align_max_rate_dps)}
    block = max(int(cfg.block_s / dt), m)
    e0, K = 0, ep.K
    from insthermal import fastloop

    fast = fastloop.measurements(ep, ekf, st, cfg) if ekf is not None else None
    while e0 < K:
        # a block of whole epochs
        r0 = starts[e0]
        e1 = max(int(np.searchsorted(ends, r0 + block, side="right")), e0 + 1)
        r1 = ends[e1 - 1]
        dth = record.dtheta[r0:r1].copy()
        dvb = record.dv[r0:r1]
        dk = intervals[r0:r1, None]
        f_rows = fl = None
        if model is not None:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", ExtrapolationWarning)
                f_rows, fl = model.predict(record.temp_c[r0:r1], t_s[r0:r1], None if th.rate is None else
                                           th.rate[r0:r1], return_extrapolated=True, lagged=True)
            st.n_extrap += int(fl.sum())
            dth -= f_rows * dk
        if ekf is None:
            # free inertial: one kernel call over the block, stored on the grid (regular but for the last epoch)
            ne = e1 - e0
            outb = np.empty((ne, 10))
            sums1 = np.zeros(12)
            full = (r1 - r0) // m
            if full:
                _mechanize_kernel(s, dth[:full * m], dvb[:full * m], dt, hold, m, outb, sums1)
            if full < ne:
                _mechanize_kernel(s, dth[full * m:], dvb[full * m:], dt, hold, r1 - r0 - full * m, outb[full:], sums1)
            st.post[e0:e1] = outb
            if f_rows is not None:
                st.f_mean[e0:e1] = _epoch_means(f_rows, ends[e0:e1] - starts[e0:e1])
            st.b_est[e0:e1] = st.f_mean[e0:e1]
        elif fast is not None:
            fastloop.run_block(e0, e1, r0, dth, dvb, dk, f_rows, fl, record, th, ep, cfg, s, ekf, st, hold, run, fast)
        else:
            for k in range(e0, e1):
                j0, j1 = starts[k] - r0, ends[k] - r0
                rows = (dth[j0:j1], dvb[j0:j1], dk[j0:j1], None if f_rows is None else f_rows[j0:j1],
                        None if fl is None else fl[j0:j1])
                _filter_epoch(k, rows, record, th, ep, cfg, s, ekf, st, hold, run)
        e0 = e1
    if fast is not None:
        fastloop.write_logs(ep, ekf, st, fast)
    if st.n_extrap:
        warnings.warn(f"{record.name}: {st.n_extrap} of {len(record)} IMU samples outside the thermal model's "
                      "calibrated range", ExtrapolationWarning, stacklevel=3)


def _filter_epoch(k, rows, record, th, ep, cfg, s, ekf, st, hold, run):
    """One filter epoch: the increments less the estimated errors are mechanized (in covariance sub-steps), the
    covariance propagates with the epoch's covering noise, then the epoch's updates and the correction."""
    dth, dvb, dk, f_rows, fl = rows
    dt = record.dt
    cnt = dth.shape[0]
    step = dt if run["uniform"] else dk
    b_k = ekf.gyro_bias_at(st.rate[k])
    d = dth - b_k * step
    if ekf.rotates:
        d = ekf.compensate_increments(d)  # (ω̃ − b̂)/(1 + ŝ + M̂) to first order
    v = dvb - ekf.accel_bias_at(st.dT[k]) * step
    fk = f_rows.mean(axis=0) if f_rows is not None else np.zeros(3)
    st.f_mean[k] = fk
    st.b_est[k] = fk + b_k
    sums, Ssub = run["sums"], run["sums"].shape[0]
    sums[:] = 0.0
    if Ssub == 1 or cnt < Ssub:
        _mechanize_kernel(s, d, v, dt, hold, cnt, run["out1"], sums[0])
        S_used, sub = 1, cnt
    else:
        sub = cnt // Ssub
        for i in range(Ssub):
            a_, b_ = i * sub, (i + 1) * sub if i < Ssub - 1 else cnt
            _mechanize_kernel(s, d[a_:b_], v[a_:b_], dt, hold, b_ - a_, run["out1"], sums[i])
        S_used = Ssub
    cnts = np.full(S_used, sub, dtype=float)
    if S_used > 1:
        cnts[-1] = cnt - sub * (S_used - 1)
    sm = sums[:S_used]
    extra, extra_a, extra_att = _covering_noise(k, d, v, cnt, fl, record, th, ep, cfg)
    q_acc = run["q_acc"]
    if extra is not None:
        q_acc[:3] += extra * (cnt * dt)
    if extra_a is not None:
        q_acc[3:] += extra_a * (cnt * dt)
    st.q_open[k] = q_acc
    e_ = np.cumsum(np.r_[0, cnts]).astype(int)
    d_sub = np.array([d[e_[i]:e_[i + 1]].sum(axis=0) for i in range(S_used)])  # Σ Δθ per sub-interval
    w_b = d_sub / (cnts[:, None] * dt) if ekf.rotates else None
    C, f_n, zu = (sm[:, :9] / cnts[:, None]).reshape(S_used, 3, 3), sm[:, 9:] / (cnts[:, None] * dt), st.at_epoch
    C = np.array([at_rest("zupt" in zu and zu["zupt"][k] >= 0, cfg.rest_first_estimate, ekf.P, C[i], f_n[i], s[0], s[2],
                          run["c_rest"], run["rest"], np.empty((3, 3)), float(np.linalg.norm(d_sub[i])),
                          run["hold_rate"] * cnts[i] * dt).copy() for i in range(S_used)])  # at_rest
    ekf.propagate(cnt * dt, C, f_n, s[0], s[2], s[3:6], extra,
                  omega_ib_b=w_b, extra_accel_bias_psd=extra_a, extra_attitude_psd=extra_att, temp_offset_c=st.dT[k],
                  temp_rate_cps=st.rate[k])
    if cfg.smooth:
        st.Phi[k] = ekf.kf.F
        st.Pp[k] = ekf.P
    had = _update_epoch(k, record, ep, cfg, s, ekf, st)
    if cfg.smooth:
        st.Pu[k] = ekf.P
        st.x[k] = ekf.kf.x.reshape(-1)
    if had:
        rest_corrected(run["c_rest"], run["rest"], *ekf.kf.x[6:9, 0])
        ekf.correct(s)
    if cfg.smooth:
        st.B[k] = ekf.gyro_bias_at(st.rate[k])
    st.post[k] = s[:10]
    P = ekf.P
    np.sqrt(P.diagonal(), out=st.sig[k])
    st.P_att[k] = P[6:9, 6:9]
    st.P_bg[k] = ekf.bias_cov(P, st.rate[k])
    st.a_est[k] = ekf.accel_bias_at(st.dT[k])
    if ekf.i_accel_tc >= 0:
        st.sig[k, 12:15] = np.sqrt(ekf.accel_bias_var(P, st.dT[k]))
    st.sf_est[k] = ekf.gyro_sf_
    if st.ma_est is not None:
        st.ma_est[k] = ekf.gyro_misalignment_


def _covering_noise(k, d, v, cnt, fl, record, th, ep, cfg):
    """The epoch's covering PSDs: the residual bias (model noise, the temperature- and rate-driven walks, the
    whole datasheet slope where the model extrapolates), the accelerometer bias, and the attitude (unmodelled scale
    factor and misalignment over the epoch's rotation path L: m²·L²·τ/Δt²)."""
    dt, t_s, jj = record.dt, record.t_s, ep.starts[k]
    extra = extra_att = None
    if cfg.gyro_bias_psd is not None:
        extra = cfg.gyro_bias_psd(float(t_s[ep.ends[k] - 1]), 0.0 if th.rate is None else float(th.rate[jj]),
                                  bool(fl.any()) if fl is not None else False)
    if cfg.gyro_sf_misalignment:
        L = float(np.sqrt((d * d).sum(axis=1)).sum())
        T = cnt * dt
        extra_att = (cfg.gyro_sf_misalignment * L) ** 2 * th.tau_rot / (T * T)
    g_rate, g_temp, extra_a = _thermal_psds(th, cfg, np.array([jj]), np.array([fl is not None and fl.any()]))
    for eg in (g_rate, g_temp):
        if eg is not None:
            extra = eg[0] if extra is None else extra + eg[0]
    extra_a = None if extra_a is None else extra_a[0]
    if cfg.accel_sf_misalignment:
        from insthermal.fastloop import _accel_turn, _sum_rows

        ds, vs = np.empty(3), np.empty(3)
        _sum_rows(d, v, cnt, ds, vs)
        qa = _accel_turn(ds, vs, cfg.accel_sf_misalignment) * th.tau_rot / (cnt * dt) ** 4
        extra_a = np.full(3, qa) if extra_a is None else extra_a + qa
    return extra, extra_a, extra_att


def _thermal_psds(th, cfg, rows, outside):
    """What the temperature drives in the covering PSDs of epochs whose first rows are ``rows`` (E,): the residual
    bias's rate term (k_r·abs(d²T/dt²))²·τ and temperature walk (k·abs(dT/dt))²·τ — the datasheet slope and the
    ramp's τ where the epoch extrapolates (``outside``, (E,) bool) — and the accelerometer bias's walk; each (E, 3),
    or None where nothing covers it."""
    g_rate = g_temp = acc = None
    if th.kr_g is not None:
        g_rate = (th.kr_g * np.abs(th.accel_T[rows])[:, None]) ** 2 * cfg.temp_coeff_tau_s
    if th.tc_g is not None or th.tc_gx is not None or th.tc_a is not None:
        rr = np.abs(th.rate[rows])[:, None]
        for mask, tk, tau in ((outside, th.tc_gx, th.tau_x), (~outside, th.tc_g, cfg.temp_coeff_tau_s)):
            if tk is not None and mask.any():
                g_temp = np.zeros((rows.size, 3)) if g_temp is None else g_temp
                g_temp[mask] = (tk * rr[mask]) ** 2 * tau
        if th.tc_a is not None:
            acc = (th.tc_a * rr) ** 2 * cfg.temp_coeff_tau_s
    return g_rate, g_temp, acc


def _update_epoch(k, record, ep, cfg, s, ekf, st):
    """The epoch's updates, one per aiding kind served there; each source builds its own innovation, Jacobian and
    noise (:class:`insthermal.aiding.Measurement`). Returns whether any ran."""
    had = False
    t_epoch = float(record.t_s[ep.ends[k] - 1])
    for kind, idx in st.at_epoch.items():
        i = idx[k]
        if i < 0:
            continue
        if not had and cfg.store_prior:
            st.prior_state[k] = s[:10]
            st.prior_P[k] = ekf.P
            st.prior_b[k] = st.b_est[k]
        had = True
        z, H, R, label = ep.served[kind][0].measurement(i, s, t_epoch, ekf.DIM)
        u = ekf._update(z, H, R, label)
        lg = st.logs[kind]
        m_u = u.innovation.size
        lg["inn"][i, :m_u] = u.innovation
        lg["nis"][i], lg["skipped"][i], lg["epoch"][i] = u.nis, u.skipped, k
        lg["dof"][i] = m_u
        if not u.skipped:
            st.nis[k] = (0.0 if np.isnan(st.nis[k]) else st.nis[k]) + u.nis
            st.nis_dof[k] += m_u
    return had


def _solution(record, ep, ekf, st, info):
    """The :class:`NavSolution` of the stored epochs."""
    if st.n_extrap:
        info["extrapolated_samples"] = st.n_extrap
    updates = {}
    for kind, (a, _, _) in ep.served.items():
        lg = st.logs[kind]
        used = lg["epoch"] >= 0
        updates[kind] = UpdateLog(kind, a.t_s[used], lg["epoch"][used], lg["inn"][used], lg["nis"][used],
                                  lg["skipped"][used], int((~used).sum()), lg["dof"][used])
    sig = st.sig
    if ekf is not None:
        # the instantaneous bias: the states' part and the instability (its states, or what is not a state)
        sig[:, 9:12] = (np.sqrt(sig[:, 9:12] ** 2 + ekf.bias_instability_var)
                        if ekf.i_instability < 0 and ekf.i_rate_coeff < 0 else
                        np.sqrt(np.diagonal(st.P_bg, axis1=1, axis2=2)))
    post = st.post
    return NavSolution(t_s=record.t_s[ep.ends - 1], llh=post[:, 0:3].copy(), v_n=post[:, 3:6].copy(),
                       q_nb=post[:, 6:10].copy(), gyro_bias=st.b_est, gyro_bias_thermal=st.f_mean,
                       accel_bias=st.a_est, gyro_sf=st.sf_est, sigma=sig, P_att=st.P_att, P_gyro_bias=st.P_bg,
                       nis=st.nis, nis_dof=st.nis_dof, updates=updates, prior_state=st.prior_state,
                       prior_P=st.prior_P, prior_gyro_bias=st.prior_b, info=info, gyro_misalignment=st.ma_est)
