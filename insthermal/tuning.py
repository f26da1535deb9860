"""From what a user has to the filter's numbers: the IMU specification, the thermal model file and the record.

One tuning path: :func:`filter_values` turns a specification (:mod:`insthermal.imuspec`), a model (what its fit
measured of its own error: ``ThermalBiasModel.residual_``) and the record's temperature into every filter noise,
prior and covering term, in the units of ``insthermal navigate``'s options (so that an option given on the command
line overrides one value and nothing else); :func:`nav_config` builds the :class:`~insthermal.navigate.NavConfig`
from them. Nothing here knows a simulator's truth.

What the residual-bias state must hold, with a model:

- a constant: the model's level is the calibration run's turn-on bias (with a known reference rate) or the run
  mean, so another run starts off by √2·σ_turn-on or σ_turn-on;
- the model's misfit: its cross-validated residual (``cv_rms_dph``) less the datasheet's in-run instability (which
  the held-out means hold too, and the filter covers on its own);
- where the record starts δ °C from every calibration ambient, the fitted curve's slope × δ in the slow part
  (a map shifted by δ °C errs by about f'(T)·δ, which follows the curve as the run's temperature moves along it:
  the model has not seen that ambient);
- as a walk: the residual's slope with temperature (measured), its heating/cooling hysteresis over the calibrated
  range, the curve slope × δ / range where the ambient is new, and its sensitivity to the temperature rate
  (measured); outside the calibrated range the datasheet's whole bias temperature coefficient.

Without a model the state holds the turn-on bias, and the thermal drift is its walk: (k·abs(dT/dt))²·τ with the
datasheet coefficient k and τ the record's longest one-way temperature run adds up to (k·ΔT)² over that run.
Each axis has its own σ. The state is a random constant where the constant dominates, a 30 min Gauss–Markov
process where the slow part does; the datasheet's instability is three Gauss–Markov states of its own.
"""

from __future__ import annotations

import math

import numpy as np

from insthermal.ekfconfig import COVERING_TOPS, GYRO_BIAS_TOP_RPS, MIN_CORRELATION_S
from insthermal.screening import bound_text
from insthermal.units import ARW_DPSH_TO_RPSS, DEG, DPH_TO_RPS, UG_TO_MPS2, VRW_MPSSH_TO_MPSS

__all__ = ["filter_values", "nav_config", "config_from_values", "DEFAULTS", "GYROCOMPASS_LIMIT_DEG", "mount",
           "MountedModel"]

DEFAULTS = {
    # the values navigate uses without --imu (a navigation-grade FOG's; kept as they were)
    "gyro_arw": 0.002, "accel_vrw": 2.5e-5, "gyro_bias_sigma": 0.01, "gyro_bias_tau_s": 3600.0,
    "gyro_bias_instability": None, "gyro_bias_instability_tau_s": 300.0,
    "gyro_bias_instability_model": "attitude-noise", "accel_temp_coeff_model": "walk",
    "gyro_rate_coeff_model": "walk", "accel_bias_sigma": 25.0,
    "gyro_sf_sigma": 1000.0, "gyro_misalignment_sigma": 100.0, "accel_bias_instability": 5.0,
    "accel_bias_tau_s": 600.0, "gyro_temp_coeff": None, "gyro_temp_coeff_extrapolated": None,
    "accel_temp_coeff": None, "gyro_rate_coeff": None, "temp_coeff_tau_s": 600.0, "gyro_sf_misalignment": None,
    "accel_sf_misalignment": None, "rotation_tau_s": "10", "init_pos_sigma": 1.0, "init_vel_sigma": 0.01,
    "gyro_unit": "deg/h", "accel_unit": "m/s2",
}
"""navigate's values where neither an option nor a specification gives one."""

GYROCOMPASS_LIMIT_DEG = 10.0
"""Above this 1σ heading from gyrocompassing (gyro bias against the horizontal earth rate) the unit cannot find
north: a heading must be given (``--init-heading``)."""

_SLOW_TAU_S = 1800.0  # the Gauss–Markov time of a misfit-dominated residual state
_DATASHEET_T_C = 25.0  # datasheets quote the turn-on bias at room temperature
_WARMUP_SPAN_C = 15.0  # a warm-up's span where the record has no temperature (an assumption, said so)


def _fmt(v):
    return ",".join(f"{x:.6g}" for x in v)


def filter_values(spec, model=None, temp_c=None, t_s=None, scale_factor_states=False, misalignment_states=False):
    """Every filter noise, prior and covering term from the specification, the model and the record.

    Parameters
    ----------
    spec : ImuSpecification
    model : ThermalBiasModel or SelectedModel, optional
    temp_c : ndarray, shape (N,), optional
        The record's temperature, °C.
    t_s : ndarray, shape (N,), optional
        Its time stamps, s.
    scale_factor_states, misalignment_states : bool
        The filter estimates these (their part is then not covered as noise).

    Returns
    -------
    values : dict
        Keyed like ``navigate``'s options (``gyro_bias_sigma`` …), in their units (deg/h, µg, ppm, s).
    why : dict
        Per key, where the number comes from (printed in ``summary.json``).
    """
    v, why = {}, {}
    v["gyro_arw"], why["gyro_arw"] = spec.gyro_arw_dpsh, "spec gyro.arw_dpsh"
    v["accel_vrw"], why["accel_vrw"] = spec.accel_vrw_mpsph, "spec accel.vrw_mpsph"
    turn_on, bi, tc = spec.gyro_turn_on_bias_dph, spec.gyro_bias_instability_dph, spec.gyro_bias_temp_coeff_dph_per_c
    T = None if temp_c is None else np.asarray(temp_c, dtype=float)
    if T is not None and t_s is not None and getattr(model, "temp_lag_s", 0):
        T = model.input_temperature(t_s, T)  # the temperature the model's range, slopes and rate are in
    span = float(np.percentile(T, 99.5) - np.percentile(T, 0.5)) if T is not None and T.size else None
    if model is None:
        const, slow, walk = _datasheet_terms(turn_on, tc, span)
        rate_k = None
        why["gyro_bias_sigma"] = ("spec turn-on bias; the thermal drift is covered by the walk bias_temp_coeff × "
                                  "|dT/dt|" if span is not None else
                                  f"spec turn-on bias ⊕ bias_temp_coeff × {_WARMUP_SPAN_C:g} °C (no temperature)")
        why["gyro_temp_coeff"] = "spec gyro.bias_temp_coeff_dph_per_c (no thermal model)"
    else:
        const, slow, walk, rate_k = _model_terms(spec, model, T, t_s, span, why)
        v["gyro_temp_coeff_extrapolated"] = _fmt(np.full(3, tc))
        why["gyro_temp_coeff_extrapolated"] = "spec gyro.bias_temp_coeff_dph_per_c (outside the calibrated range)"
    slow_max, const_max = float(np.max(slow)), float(np.max(const))
    split = const_max >= slow_max
    tau = math.inf if split else _SLOW_TAU_S
    # per axis: one axis's thermal slope is no prior for another's (the vertical bias's ambient-shift term given to
    # all three made the level biases of a land vehicle err 1.4× more); the instability is three states of its own
    # (below) wherever the datasheet has one
    sig = np.sqrt(np.asarray(slow, dtype=float) ** 2 + np.asarray(const, dtype=float) ** 2 + 1e-8)
    v["gyro_bias_sigma"] = float(sig[0]) if np.all(sig == sig[0]) else _fmt(sig)
    v["gyro_bias_tau_s"] = tau
    why["gyro_bias_tau_s"] = ("random constant: the turn-on part dominates" if split else
                              f"{_SLOW_TAU_S:g} s Gauss–Markov: the slow thermal part dominates")
    if bi > 0:
        # a model's shape carries its calibration run's instability as a function of temperature (a 4-centre curve
        # over an hour follows most of a 10 min Gauss–Markov realisation): the test run meets that one and its own
        v["gyro_bias_instability"] = bi * (math.sqrt(2) if model is not None else 1.0)
        v["gyro_bias_instability_tau_s"] = spec.gyro_bias_instability_tau_s
        v["gyro_bias_instability_model"] = "states"
        why["gyro_bias_instability"] = ("spec gyro.bias_instability_dph" + (" × √2 (the calibration run's, in the "
                                        "model's shape, and the run's own)" if model is not None else "")
                                        + ", as three Gauss–Markov states")
    if T is not None:
        v["gyro_temp_coeff"] = _fmt(walk)
        v["accel_temp_coeff"] = _fmt(np.full(3, spec.accel_bias_temp_coeff_ug_per_c))
        why["accel_temp_coeff"] = "spec accel.bias_temp_coeff_ug_per_c"
        if spec.accel_bias_temp_coeff_ug_per_c > 0:
            v["accel_temp_coeff_model"] = "states"
            why["accel_temp_coeff_model"] = ("three coefficient states (prior σ the datasheet's), multiplying the "
                                             "temperature less the run's start")
        if rate_k is not None:
            v["gyro_rate_coeff"] = _fmt(rate_k)
            v["gyro_rate_coeff_model"] = "states"
            why["gyro_rate_coeff_model"] = ("three coefficient states (prior σ the model's held-out bound), "
                                            "multiplying the temperature rate")
        if t_s is not None and np.asarray(t_s).size > 2:
            from insthermal.records import temperature_rate
            from insthermal.runlength import _longest_temperature_run_s

            t = np.asarray(t_s, dtype=float)
            v["temp_coeff_tau_s"] = max(600.0, _longest_temperature_run_s(t, temperature_rate(t, T)))
            why["temp_coeff_tau_s"] = "the record's longest one-way temperature run (at least 600 s)"
    else:
        v.pop("gyro_temp_coeff_extrapolated", None)
    v["accel_bias_sigma"] = max(spec.accel_turn_on_bias_ug, 1.0)
    why["accel_bias_sigma"] = "spec accel.turn_on_bias_ug"
    v["accel_bias_instability"] = spec.accel_bias_instability_ug
    v["accel_bias_tau_s"] = spec.accel_bias_instability_tau_s
    # the datasheet's figures are the 1σ priors of the scale-factor and misalignment states (they had been 3×: on
    # 200 seeds of a world whose constants are drawn at the datasheet's σ, that left the attitude pessimistic, ANEES
    # 2.56 against 2.90 at 1×)
    v["gyro_sf_sigma"] = max(spec.gyro_scale_factor_ppm, 1.0)
    v["gyro_misalignment_sigma"] = max(spec.gyro_misalignment_urad, 1.0)
    sfm = ((0.0 if scale_factor_states else spec.gyro_scale_factor_ppm)
           + (0.0 if misalignment_states else spec.gyro_misalignment_urad)) * math.sqrt(2)
    if sfm > 0:
        v["gyro_sf_misalignment"] = sfm
        v["rotation_tau_s"] = "auto"
        why["gyro_sf_misalignment"] = "spec gyro scale factor + misalignment (not states), over the longest turn"
    asf = (spec.accel_scale_factor_ppm + spec.accel_misalignment_urad) * math.sqrt(2)
    if asf > 0:
        v["accel_sf_misalignment"] = asf
        v["rotation_tau_s"] = "auto"
        why["accel_sf_misalignment"] = "spec accel scale factor + misalignment, over the longest turn across f"
    v["gyro_unit"], v["accel_unit"] = spec.gyro_unit, spec.accel_unit
    return v, why


def _datasheet_terms(turn_on, tc, span):
    """The residual state's constant, slow part and walk (3,) each, deg/h, without a model (or on an axis the model
    leaves bare): the turn-on bias; the thermal drift is the walk's — (k·abs(dT/dt))²·τ with τ the longest one-way
    temperature run adds up to (k·ΔT)² over that run, the datasheet bound of the drift — or, where the record has
    no temperature, a warm-up's worth in the slow part."""
    return np.full(3, turn_on), np.full(3, 0.0 if span is not None else tc * _WARMUP_SPAN_C), np.full(3, tc)


def _model_terms(spec, model, T, t_s, span, why):
    """The residual state's constant, slow part, walk (3,) each, deg/h, and rate coefficient (or None) of a record
    navigated with ``model``: its unknown level, and what its fit measured of its own error."""
    turn_on, bi, tc = spec.gyro_turn_on_bias_dph, spec.gyro_bias_instability_dph, spec.gyro_bias_temp_coeff_dph_per_c
    res = getattr(model, "residual_", None)
    if res is not None and "cv_rms_dph" not in res:
        res = None  # the fit could not hold data out: nothing measured
    level_known = getattr(model, "reference_", "run-mean") == "given"
    if level_known:
        const = np.full(3, math.sqrt(2) * turn_on)
    else:
        # fitted against each run's mean (no reference rate): the model's level is the calibration run's mean
        # bias, which nothing in the file measures — its turn-on draw and its thermal bias over the calibrated
        # range, bounded by the datasheet's coefficient × the range's distance from the temperature datasheets
        # quote the bias at (told the turn-on alone, a parked unit's yaw erred 0.63° against a σ of 0.07°)
        lo, hi = float(model.x_lo_[0]), float(model.x_hi_[0])
        level = tc * max(abs(lo - _DATASHEET_T_C), abs(hi - _DATASHEET_T_C))
        const = np.full(3, math.hypot(math.sqrt(2) * turn_on, level))
    if res is None:
        # a model that does not say how wrong it is is trusted no more than the datasheet
        why["gyro_bias_sigma"] = "the model has no measured residual: as without a model"
        why["gyro_temp_coeff"] = "the model has no measured residual: spec bias_temp_coeff"
        return const, np.full(3, tc * (span if span is not None else _WARMUP_SPAN_C)), np.full(3, tc), None
    const, slow, walk, rate_k = _measured_terms(res, model, T, t_s, const, bi, tc, level_known, why)
    # an axis the model leaves uncompensated, or whose fit measured nothing, is covered as without a model
    bare = ~(np.isfinite(slow) & np.isfinite(walk))
    if bare.any():
        d_const, d_slow, d_walk = _datasheet_terms(turn_on, tc, span)
        const, slow, walk = np.where(bare, d_const, const), np.where(bare, d_slow, slow), np.where(bare, d_walk, walk)
        why["gyro_bias_sigma"] += (f"; axis {', '.join(a for a, b in zip('xyz', bare, strict=True) if b)}: "
                                   "no model or nothing measured, as without a model")
    return const, slow, walk, rate_k


def _measured_terms(res, model, T, t_s, const, bi, tc, level_known, why):
    """The residual state's constant, slow part, walk and rate coefficient from what the model's fit measured of
    its own error (its ``residual`` block) and the record's start against the calibration ambients."""
    # the held-out 120 s means hold the unit's in-run instability too, which the filter covers on its own
    # (attitude noise and the reported σ): the misfit is what is left of them
    rk = np.asarray(res.get("rate_coeff_dph_per_cpm", [0.0] * 3), dtype=float)
    rk = np.nan_to_num(rk, nan=0.0)  # an axis that measured nothing has no rate coefficient of its own
    rate_k = rk if np.any(rk > 0) else None
    # with the rate term covered by its own walk, the misfit is what is left without it
    cv_key = "cv_rms_rate_removed_dph" if rate_k is not None and "cv_rms_rate_removed_dph" in res \
        else "cv_rms_dph"
    cv = np.sqrt(np.maximum(np.asarray(res[cv_key], dtype=float) ** 2 - bi**2, 0.0))
    curve = np.asarray(res.get("curve_slope_dph_per_c", [tc] * 3), dtype=float)
    width = float(model.x_hi_[0] - model.x_lo_[0]) if getattr(model, "x_hi_", None) is not None else 1.0
    # the ambients each axis's model has seen (a per-axis model: a recalibrated axis its field runs' too)
    amb = res.get("axis_ambients_c") or [res.get("ambients_c", [])] * 3
    delta = np.zeros(3)
    if T is not None and T.size:
        start = float(np.median(T[: max(1, min(T.size, 60))] if t_s is None else
                                T[np.asarray(t_s) - float(np.asarray(t_s)[0]) <= 60.0]))
        for i, a in enumerate(amb):
            if a:
                delta[i] = max(min(a) - start, start - max(a), 0.0)
    # a map shifted by δ °C errs by about f'(T)·δ, which follows the curve's slope as the run's temperature moves
    # along it: a slow thermal part, not a turn-on constant (held as a random constant, the vertical bias of a
    # land vehicle 1 °C from its bench ambient erred 1.9× more: 0.028 against 0.015 °/h)
    slow = np.hypot(cv, curve * delta)
    # the residual moves with temperature (its slope), by its heating/cooling hysteresis over a one-way run
    # of the calibrated range, and by the curve's slope where the ambient is new
    hyst = np.asarray(res.get("hysteresis_dph") or [0.0] * 3, dtype=float) / max(width, 1e-6)
    walk = np.sqrt(np.asarray(res.get("temp_slope_dph_per_c", [0.0] * 3), dtype=float) ** 2 + hyst**2
                   + (curve * np.minimum(1.0, delta / max(width, 1e-6))) ** 2)
    shift = f"{delta[0]:.2f}" if np.all(delta == delta[0]) else "/".join(f"{d:.2f}" for d in delta)
    level = ("√2×spec turn-on bias" if level_known else "the model's unknown level (its calibration run's mean: "
             f"√2×spec turn-on bias ⊕ bias_temp_coeff × the calibrated range's distance from {_DATASHEET_T_C:g} °C)")
    why["gyro_bias_sigma"] = (f"model: {level} ⊕ cross-validated "
                              f"residual ({res.get('validation')}) ⊕ curve slope × {shift} °C from the "
                              "calibration ambients")
    why["gyro_temp_coeff"] = "model: residual slope with temperature (+ curve slope × ambient shift / range)"
    if rate_k is not None:
        why["gyro_rate_coeff"] = "model: residual's coefficient on the temperature rate"
    return const, slow, walk, rate_k


def _positive(v, flag):
    if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
        raise ValueError(f"{flag} must be a positive number, got {v!r}")
    return v


def _coeffs(text, flag, factor, field, unit):
    """'K' or 'K,K,K' (non-negative, in ``unit``) → (3,) in SI; None stays None. Above NavConfig's bound for
    ``field`` (``COVERING_TOPS``) refused in the option's own unit."""
    if text is None:
        return None
    out = axes_values(text, flag, factor, positive=False)
    top = COVERING_TOPS[field][0]
    if max(out) > top:
        raise ValueError(f"{flag} = {text!r} is beyond any unit (at most {top / factor:.6g} {unit}); check its unit")
    return out


def _tau_or_auto(text, flag):
    if str(text).strip().lower() == "auto":
        return "auto"
    try:
        v = float(text)
    except ValueError:
        v = float("nan")
    if not (math.isfinite(v) and v > 0):
        raise ValueError(f"{flag} must be a positive number of seconds or 'auto', got {text!r}")
    return _walk_tau(v, flag)


def _walk_tau(v, flag):
    """A covering walk's τ, s, within NavConfig's ``WALK_TAU_S``."""
    from insthermal.navconfig import WALK_TAU_S

    if not WALK_TAU_S[0] <= v <= WALK_TAU_S[1]:
        raise ValueError(f"{flag} = {v!r} s is outside {bound_text(WALK_TAU_S[0])} … {bound_text(WALK_TAU_S[1])} s "
                         "(a millisecond to 31.7 years)")
    return v


_MODELS = {
    # values key: (choices, what "states" needs, where it comes from); the default is DEFAULTS'
    "gyro_bias_instability_model": (("states", "attitude-noise"), "gyro_bias_instability",
                                    "a bias instability (--gyro-bias-instability, or an --imu specification with one)"),
    "accel_temp_coeff_model": (("states", "walk"), "accel_temp_coeff",
                               "a coefficient (--accel-temp-coeff, or an --imu specification with one) and a "
                               "temperature_c column"),
    "gyro_rate_coeff_model": (("states", "walk"), "gyro_rate_coeff",
                              "a coefficient (--gyro-rate-coeff, or a model file that measured one) and a "
                              "temperature_c column"),
}


def _states(v, key):
    """Whether a term is carried as states (``--…-model states``), checked against what the states need."""
    choices, needs, why = _MODELS[key]
    m = v.get(key, DEFAULTS[key])
    flag = "--" + key.replace("_", "-")
    if m not in choices:
        raise ValueError(f"{flag} must be {' or '.join(repr(c) for c in choices)}, got {m!r}")
    if m == "states" and v.get(needs) is None:
        raise ValueError(f"{flag} states needs {why}")
    return m == "states"


def axes_values(value, flag, factor=1.0, positive=True):
    """A per-axis option value: a number, three numbers, or their text ('K' or 'K,K,K'), each finite and positive
    (or non-negative) → (3,) floats in the option's unit × ``factor``."""
    from insthermal.units import parse_numbers

    if isinstance(value, str):
        vals = parse_numbers(value)
    elif isinstance(value, int | float) and not isinstance(value, bool):
        vals = [float(value)]
    else:
        vals = list(value) if isinstance(value, tuple | list) else []
    if len(vals) == 1:
        vals = vals * 3
    if len(vals) != 3 or not all(isinstance(x, int | float) and math.isfinite(x) and (x > 0 if positive else x >= 0)
                                 for x in vals):
        need = "positive numbers (x, y, z)" if positive else "non-negative numbers"
        raise ValueError(f"{flag} must be one or three {need}, got {value!r}")
    return tuple(float(x) * factor for x in vals)


def ekf_config_from_values(v, scale_factor_states=False, misalignment_states=False, tilt_sigma_deg=0.005,
                           heading_sigma_deg=0.05):
    """The :class:`~insthermal.ekfconfig.EKFConfig` of a values dict (:func:`filter_values`, edge units)."""
    from insthermal.ekf import EKFConfig

    sg = axes_values(v["gyro_bias_sigma"], "--gyro-bias-sigma", DPH_TO_RPS)
    for k in ("gyro_arw", "accel_vrw", "accel_bias_sigma", "init_pos_sigma", "init_vel_sigma",
              "accel_bias_tau_s", "gyro_bias_instability_tau_s", "gyro_sf_sigma", "gyro_misalignment_sigma"):
        _positive(v[k], "--" + k.replace("_", "-"))
    for k in ("accel_bias_tau_s", "gyro_bias_instability_tau_s", "gyro_bias_tau_s"):
        # as for a specification's correlation times (1e-300 s had been an internal ZeroDivisionError)
        if isinstance(v[k], int | float) and v[k] < MIN_CORRELATION_S:
            raise ValueError(f"--{k.replace('_', '-')} = {v[k]!r} s is under a millisecond; a correlation time "
                             f"starts at {bound_text(MIN_CORRELATION_S)} s")
    if not (isinstance(v["gyro_bias_tau_s"], int | float) and v["gyro_bias_tau_s"] > 0):
        raise ValueError(f"--gyro-bias-tau-s must be a positive number or inf, got {v['gyro_bias_tau_s']!r}")
    ab = v["accel_bias_instability"]
    if not (isinstance(ab, int | float) and math.isfinite(ab) and ab >= 0):
        raise ValueError(f"--accel-bias-instability must be a non-negative number, got {ab!r}")
    if ab > 1e6:
        raise ValueError(f"--accel-bias-instability = {ab!r} µg is beyond any unit (at most 1e6 µg); check its unit")
    bi = {}
    bi_states = _states(v, "gyro_bias_instability_model")
    if v.get("gyro_bias_instability") is not None:
        if _positive(v["gyro_bias_instability"], "--gyro-bias-instability") * DPH_TO_RPS > GYRO_BIAS_TOP_RPS:
            raise ValueError(f"--gyro-bias-instability = {v['gyro_bias_instability']!r} deg/h is beyond any unit (at "
                             f"most {GYRO_BIAS_TOP_RPS / DPH_TO_RPS:.6g} deg/h); check its unit")
        bi = {"gyro_bias_instability": (v["gyro_bias_instability"] * DPH_TO_RPS,) * 3,
              "gyro_bias_instability_tau_s": (v["gyro_bias_instability_tau_s"],) * 3,
              "gyro_bias_instability_states": bi_states}
    atc = None
    if _states(v, "accel_temp_coeff_model"):
        atc = _coeffs(v["accel_temp_coeff"], "--accel-temp-coeff", UG_TO_MPS2, "accel_bias_temp_coeff", "µg per °C")
        # a zero coefficient is no state: the smallest prior a unit can have (1e-3 µg/°C)
        atc = tuple(max(x, 1e-3 * UG_TO_MPS2) for x in atc)
    rc = None
    if _states(v, "gyro_rate_coeff_model"):
        k = _coeffs(v["gyro_rate_coeff"], "--gyro-rate-coeff", DPH_TO_RPS * 60.0, "gyro_bias_rate_coeff",
                    "deg/h per °C/min")
        rc = tuple(max(x, 1e-6 * DPH_TO_RPS * 60.0) for x in k)
    return EKFConfig(**bi, accel_temp_coeff_sigma=atc, gyro_rate_coeff_sigma=rc,
                     scale_factor_states=scale_factor_states,
                     gyro_sf_sigma=v["gyro_sf_sigma"] * 1e-6,
                     misalignment_states=misalignment_states,
                     gyro_misalignment_sigma=v["gyro_misalignment_sigma"] * 1e-6,
                     gyro_arw=v["gyro_arw"] * ARW_DPSH_TO_RPSS, accel_vrw=v["accel_vrw"] * VRW_MPSSH_TO_MPSS,
                     gyro_bias_sigma=sg,
                     gyro_bias_tau_s=(v["gyro_bias_tau_s"],) * 3,
                     accel_bias_sigma=(v["accel_bias_sigma"] * UG_TO_MPS2,) * 3, pos_sigma_m=v["init_pos_sigma"],
                     vel_sigma_mps=v["init_vel_sigma"],
                     att_sigma_rad=(tilt_sigma_deg * DEG, tilt_sigma_deg * DEG, heading_sigma_deg * DEG),
                     accel_bias_rw=(2 * (ab * UG_TO_MPS2) ** 2 / v["accel_bias_tau_s"],) * 3)


def config_from_values(v, ekf, **nav_kw):
    """The :class:`~insthermal.navigate.NavConfig` of a values dict with its EKFConfig ``ekf``."""
    from insthermal.navigate import NavConfig

    sfm, asf = v.get("gyro_sf_misalignment"), v.get("accel_sf_misalignment")
    for val, flag in ((sfm, "--gyro-sf-misalignment"), (asf, "--accel-sf-misalignment")):
        if val is not None and not (isinstance(val, int | float) and math.isfinite(val) and 0 <= val <= 1e6):
            raise ValueError(f"{flag} must be a number of ppm in [0, 1e6], got {val!r}")
    llh = nav_kw.get("init_llh")
    lat = math.radians(40.0) if llh is None else float(llh[0])
    # NavConfig's bounds, said in the options' units
    return NavConfig(ekf=ekf,
                     gyro_bias_temp_coeff=_coeffs(v.get("gyro_temp_coeff"), "--gyro-temp-coeff", DPH_TO_RPS,
                                                  "gyro_bias_temp_coeff", "deg/h per °C"),
                     gyro_bias_temp_coeff_extrapolated=_coeffs(v.get("gyro_temp_coeff_extrapolated"),
                                                               "--gyro-temp-coeff-extrapolated", DPH_TO_RPS,
                                                               "gyro_bias_temp_coeff_extrapolated", "deg/h per °C"),
                     # as states the coefficient is estimated, not covered by a walk as well
                     accel_bias_temp_coeff=None if _states(v, "accel_temp_coeff_model") else
                     _coeffs(v.get("accel_temp_coeff"), "--accel-temp-coeff", UG_TO_MPS2, "accel_bias_temp_coeff",
                             "µg per °C"),
                     gyro_bias_rate_coeff=None if _states(v, "gyro_rate_coeff_model") else
                     _coeffs(v.get("gyro_rate_coeff"), "--gyro-rate-coeff", DPH_TO_RPS * 60.0, "gyro_bias_rate_coeff",
                             "deg/h per °C/min"),
                     temp_coeff_tau_s=_walk_tau(_positive(v["temp_coeff_tau_s"], "--temp-coeff-tau-s"),
                                                "--temp-coeff-tau-s"),
                     gyro_sf_misalignment=None if sfm is None else sfm * 1e-6,
                     accel_sf_misalignment=None if asf is None else asf * 1e-6,
                     rotation_tau_s=_tau_or_auto(v["rotation_tau_s"], "--rotation-tau-s"),
                     # still spans keep their first attitude where they hold a heading: a unit that gyrocompasses
                     rest_first_estimate=alignment_sigmas_deg(v, lat)[1] <= GYROCOMPASS_LIMIT_DEG, **nav_kw)


def alignment_sigmas_deg(v, lat_rad):
    """The initial tilt and heading σ (deg) a static alignment gives: b/g and ε/(Ω_ie cos L)."""
    from insthermal.earth import OMEGA_IE

    tilt = math.degrees(v["accel_bias_sigma"] * UG_TO_MPS2 / 9.8)
    # the east bias sets the gyrocompass's heading error: the largest horizontal axis's σ bounds it
    eps = max(axes_values(v["gyro_bias_sigma"], "--gyro-bias-sigma", DPH_TO_RPS)[:2])
    head = math.degrees(min(math.pi, eps / (OMEGA_IE * max(math.cos(lat_rad), 1e-3))))
    # no alignment is better than a micro-degree (a vanishing bias σ would make the initial covariance singular)
    return max(tilt, 1e-6), max(head, 1e-6)


def nav_config(spec, record=None, model=None, scale_factor_states=False, misalignment_states=False,
               tilt_sigma_deg=None, heading_sigma_deg=None, overrides=None, **nav_kw):
    """The navigator's configuration from what a user has: the specification, the record and the model.

    Parameters
    ----------
    spec : ImuSpecification or str
        The unit (a shipped name or a TOML file).
    record : NavRecord, optional
        Its temperature sets the span, the ramp time and the ambient shift.
    model : ThermalBiasModel or SelectedModel, optional
    tilt_sigma_deg, heading_sigma_deg : float, optional
        Initial attitude σ; default: what a static alignment gives at ``init_llh`` (or 40°).
    overrides : dict, optional
        Single values in ``navigate``'s option units (``{"gyro_bias_sigma": 0.02}``).
    **nav_kw
        Further :class:`~insthermal.navigate.NavConfig` fields (``init_llh``, ``output_interval_s`` …).

    Returns
    -------
    NavConfig
    """
    from insthermal.imuspec import load_imu_spec

    spec = load_imu_spec(spec)
    T = None if record is None else record.temp_c
    t = None if record is None else record.t_s
    vals, _ = filter_values(spec, model, T, t, scale_factor_states, misalignment_states)
    v = {**DEFAULTS, **vals, **(overrides or {})}
    lat = nav_kw.get("init_llh", (math.radians(40.0),))[0]
    tilt, head = alignment_sigmas_deg(v, lat)
    ekf = ekf_config_from_values(v, scale_factor_states, misalignment_states,
                                 tilt if tilt_sigma_deg is None else tilt_sigma_deg,
                                 head if heading_sigma_deg is None else heading_sigma_deg)
    return config_from_values(v, ekf, **nav_kw)


class MountedModel:
    """A thermal model of the sensor axes, predicting in body axes: ``f_b = C_bs f_s`` (the same interface).

    Parameters
    ----------
    model : ThermalBiasModel or SelectedModel
    C_bs : ndarray, shape (3, 3)
        Sensor → body rotation (the specification's mounting).
    """

    def __init__(self, model, C_bs):
        self.model = model
        self.C_bs = np.asarray(C_bs, dtype=float)

    def predict(self, *args, return_extrapolated=False, **kw):
        out = self.model.predict(*args, return_extrapolated=return_extrapolated, **kw)
        if return_extrapolated:
            f, fl = out
            return f @ self.C_bs.T, fl
        return out @ self.C_bs.T

    def __getattr__(self, k):
        return getattr(self.model, k)


def mount(record, model, C_bs):
    """The record (and the model's prediction) in body axes: increments rotated by the mounting ``C_bs``.

    A fixed rotation commutes with integration, so rotating the increments is exact.

    Returns
    -------
    record : NavRecord
    model : MountedModel or None
    """
    from insthermal.records import NavRecord

    C = np.asarray(C_bs, dtype=float)
    if np.array_equal(C, np.eye(3)):
        return record, model
    rec = NavRecord(record.t_s, record.dtheta @ C.T, record.dv @ C.T, record.temp_c, record.dt,
                    f"{record.name} (mounted)", record.max_gap)
    return rec, (None if model is None else MountedModel(model, C))
