"""What the navigator says about its own trustworthiness: the NIS monitor's verdict (or, short of its windows, the run's
NIS), a bias estimate that leaves what its prior allows, an attitude σ beyond the small-angle error model; and, before
the run, aiding that contradicts the initial position or itself (ZUPTs where the fixes show motion), after it a
solution no vehicle can have.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
from scipy.stats import chi2

from insthermal.solution import _DOF
from insthermal.units import DPH_TO_RPS

__all__ = ["NavigationWarning", "SMALL_ANGLE_SIGMA", "BIAS_DEPARTURE_SIGMA"]


class NavigationWarning(UserWarning):
    """Aiding dropped (outside the record), the filter disagrees with its measurements, or its attitude σ
    leaves the small-angle error model (``SMALL_ANGLE_SIGMA``)."""


# the error-state filter linearises C_nb ≈ (I − [ψ×]) C̃_nb: at 3σ = 9° the neglected ψ²/2 terms are 8 % of ψ,
# and the σ of a filter whose attitude σ passes 3° are no longer what its errors do
SMALL_ANGLE_SIGMA = math.radians(3.0)


def _run_nis_check(sol, name, info, alpha=0.001):
    """The whole run's NIS per aiding kind against its χ² band (a short log has fewer epochs than one window of
    the NIS monitor): the sum of the NIS over n updates is χ² with Σdof degrees of freedom for a consistent
    filter."""
    out = {}
    for kind, u in sol.updates.items():
        ok = ~u.skipped & np.isfinite(u.nis)
        if ok.sum() < 5:
            continue
        d = (np.full(u.nis.size, _DOF.get(kind, 3)) if u.dofs is None else u.dofs)[ok]
        tot, dof = float(u.nis[ok].sum()), float(d.sum())
        lo, hi = chi2.ppf([alpha / 2, 1 - alpha / 2], dof)
        if tot > hi or tot < lo:
            out[kind] = {"nis_per_dof": tot / dof, "band": [lo / dof, hi / dof], "updates": int(ok.sum())}
            high = tot > hi
            why = (f"the filter's errors exceed its σ (the unit is worse than its specification says — scale factor, "
                   f"misalignment, noise — or the {kind} σ is too small for the motion)" if high else
                   f"the {kind} σ is larger than the measurements' scatter: the filter's σ are pessimistic")
            warnings.warn(f"{name}: the {kind} updates disagree with the filter over the run: NIS per dof "
                          f"{tot / dof:.2f} over {int(ok.sum())} updates, outside its {100 * (1 - alpha):.1f} % band "
                          f"{lo / dof:.2f}–{hi / dof:.2f}: {why}", NavigationWarning, stacklevel=3)
    if out:
        info["run_nis"] = out


BIAS_DEPARTURE_SIGMA = 5.0
"""A bias estimate further than this from zero, in σ of what its prior and covering noise allow, is warned of."""


def _bias_departure(sol, ekf, c, q_open, p0_extra, info, name):
    """Warn where a bias estimate leaves what its prior allows: the open-loop σ (prior, its walk and the covering
    noise added so far; a Gauss–Markov state at most its stationary σ plus that noise) — the unit is not what its
    specification says, or the thermal model does not fit it."""
    t = sol.t_s - sol.t_s[0] + (sol.t_s[1] - sol.t_s[0] if len(sol) > 1 else 0.0)
    sg = np.asarray(c.gyro_bias_sigma, dtype=float)
    tau = np.asarray(c.gyro_bias_tau_s, dtype=float)
    var_g = sg**2 + (0.0 if p0_extra is None else p0_extra) + np.where(np.isinf(tau), np.asarray(c.gyro_bias_rw) *
                                                                       t[:, None], 0.0) + q_open[:, :3]
    if ekf.i_instability >= 0:
        var_g = var_g + np.asarray(c.gyro_bias_instability, dtype=float) ** 2  # the Gauss–Markov part's own σ
    ra = ekf.accel_bias_rw_psd
    var_a = np.asarray(c.accel_bias_sigma, dtype=float) ** 2 + ra * t[:, None] + q_open[:, 3:]
    resid = sol.gyro_bias - sol.gyro_bias_thermal
    out = {}
    for label, est, var, unit, k in (("gyro", resid, var_g, "deg/h", 1 / DPH_TO_RPS),
                                     ("accelerometer", sol.accel_bias, var_a, "µg", 1 / 9.80665e-6)):
        z = np.abs(est) / np.sqrt(var)
        if np.nanmax(z) > BIAS_DEPARTURE_SIGMA:
            i, ax = np.unravel_index(int(np.nanargmax(z)), z.shape)
            out[label] = {"axis": "xyz"[ax], "max_sigma": float(z[i, ax]), "t_s": float(sol.t_s[i]),
                          "estimate": float(est[i, ax] * k), "prior_sigma": float(np.sqrt(var[i, ax]) * k),
                          "unit": unit}
            sd = float(np.sqrt(var[i, ax]) * k)
            warnings.warn(f"{name}: the {label} bias estimate ({'xyz'[ax]}) reaches {est[i, ax] * k:.3g} {unit} at "
                          f"t = {sol.t_s[i]:.1f} s, {z[i, ax]:.1f}σ of what its prior allows ({sd:.3g} {unit}): "
                          "the unit is not what its specification says (--imu, the bias options), or the "
                          "thermal model does not fit it; its estimates and σ are not to be trusted",
                          NavigationWarning, stacklevel=3)
    if out:
        info["bias_departure"] = out


def _diagnose(sol, ekf, ekf_cfg, q_open, p0_extra, cfg, info):
    """Say where the filter's σ are not to be trusted: the NIS monitor (or, short of its windows, the run's NIS), a
    bias leaving its prior, an attitude σ beyond the small-angle model."""
    name = info["name"]
    flags, ratio = sol.nis_monitor(cfg.nis_window)
    if flags.any():
        low = np.nanmax(ratio[flags]) < 1.0
        why = ("the measurements are better than it is told (their σ too large, or the truth too perfect): its σ "
               "are pessimistic" if low else "its σ are not to be trusted there")
        warnings.warn(f"{name}: the filter disagrees with its measurements: the NIS over {cfg.nis_window} epochs "
                      f"leaves its χ² band (1 % false alarms a run) at {int(flags.sum())} epoch(s), first at "
                      f"t = {sol.t_s[flags][0]:.1f} s (windowed NIS/dof {'at most' if low else 'up to'} "
                      f"{np.nanmax(ratio[flags]):.2f}); {why}", NavigationWarning, stacklevel=3)
    else:
        _run_nis_check(sol, name, info)
    _bias_departure(sol, ekf, ekf_cfg, q_open, p0_extra, info, name)
    sa = sol.sigma[:, 6:9]
    big = np.nanmax(sa, axis=1) > SMALL_ANGLE_SIGMA
    if big.any():
        k, ax = int(np.argmax(big)), int(np.nanargmax(np.nanmax(sa, axis=0)))
        info["small_angle"] = {"max_sigma_deg": float(np.degrees(np.nanmax(sa))), "axis": "NED"[ax],
                               "first_s": float(sol.t_s[k]), "epochs": int(big.sum())}
        warnings.warn(f"{name}: the filter's attitude σ reaches {np.degrees(np.nanmax(sa)):.1f}° "
                      f"(ψ_{'NED'[ax]}; above {math.degrees(SMALL_ANGLE_SIGMA):.0f}° on {int(big.sum())} epoch(s), "
                      f"first at t = {sol.t_s[k]:.1f} s): beyond its small-angle error model, its σ and estimates are "
                      "not to be trusted there (better aiding, a heading fix, or a thermal model for the gyro)",
                      NavigationWarning, stacklevel=3)


# before the run: aiding that contradicts itself or the initial state; after it: a solution no vehicle can have
def _check_zupt_motion(ep):
    """Warn where zero-velocity updates fall where the position or velocity fixes show the unit moving: the ZUPT
    intervals cover motion, and what the filter estimates follows from that (not from the unit)."""
    from insthermal.aiding import moving_times

    if "zupt" not in ep.served:
        return
    z = ep.served["zupt"][0]
    fixes = [a for kind, (a, _, _) in ep.served.items() if kind in ("position", "velocity")]
    mv = moving_times(fixes) if fixes else None
    if mv is None or mv.size == 0 or z.t_s.size == 0:
        return
    mv = np.sort(mv)
    # a ZUPT at the time of a fix that shows motion (to half the fixes' spacing) is in motion; a stop's first and last
    # second can be one each, so a share under a fifth is left alone
    gap = max(float(np.median(np.diff(np.sort(np.concatenate([a.t_s for a in fixes]))))) if sum(
        a.t_s.size for a in fixes) > 1 else 1.0, 1e-3)
    j = np.clip(np.searchsorted(mv, z.t_s), 1, mv.size) - 1
    near = np.minimum(np.abs(z.t_s - mv[j]), np.abs(z.t_s - mv[np.minimum(j + 1, mv.size - 1)])) <= 0.5 * gap
    n = int(near.sum())
    if n >= 3 and n >= 0.2 * z.t_s.size:
        warnings.warn(f"{z.name}: {n} of {z.t_s.size} zero-velocity updates (first at t = "
                      f"{float(z.t_s[near][0]):.3f} s) fall where the position or velocity fixes show the unit moving: "
                      "the ZUPT intervals (--zupt) cover motion, and what the filter estimates follows from that",
                      NavigationWarning, stacklevel=3)


def _check_first_fix(a, llh0, cfg, t0):
    """Warn where the first position fix (within 10 s of the start) is farther from the given initial position than
    the two σ allow many times over: a fix from another place, or another time base, is then the cause of what the
    filter does next, not the unit."""
    from insthermal.aiding import ned_position_error

    near = np.flatnonzero(a.t_s - t0 <= 10.0)
    if near.size == 0:
        return
    i = int(near[0])
    d = float(np.linalg.norm(ned_position_error(llh0, a.llh[i])))
    s_fix = float(np.max(a.sigma_m[i])) if getattr(a, "sigma_m", None) is not None else 0.0
    allow = 100.0 * math.hypot(cfg.ekf.pos_sigma_m if cfg.ekf is not None else 1.0, s_fix)
    if d > max(allow, 100.0):
        warnings.warn(f"{a.name}: the first position fix (t = {a.t_s[i]:.3f} s) is {d:.4g} m from the initial "
                      f"position (init_llh / --init-llh), beyond 100× their σ: the fixes are from another place or "
                      "another time base, or the initial position is wrong; what the filter estimates follows from "
                      "that", NavigationWarning, stacklevel=4)


def _check_physical(sol, name):
    """Stop where the solution leaves its physical range: nothing impossible is returned or written."""
    from insthermal.screening import LIMITS

    lat, h = sol.llh[:, 0], sol.llh[:, 2]
    v = np.linalg.norm(sol.v_n, axis=1)
    for what, x in (("height_m", h), ("speed_mps", v)):
        lo, hi, unit = LIMITS[what]
        bad = ~((x >= lo) & (x <= hi))
        if bad.any() or not np.all(np.isfinite(lat)):
            k = int(np.argmax(bad | ~np.isfinite(lat)))
            raise ValueError(f"{name}: the solution leaves its physical range at t = {float(sol.t_s[k]):.3f} s "
                             f"({what.rsplit('_', 1)[0]} {float(x[k]):.6g}, range {lo:g} … {hi:g} {unit}): the IMU "
                             "record, its units or the aiding are not what they are said to be; nothing written")
