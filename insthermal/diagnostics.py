"""What the navigator says about its own trustworthiness: the NIS monitor's verdict (or, short of its windows, the run's
NIS), a bias estimate that leaves what its prior allows, an attitude σ beyond the small-angle error model.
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
