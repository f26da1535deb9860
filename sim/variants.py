"""How a scenario configures the navigator of each variant: as a user would from the records and files it writes
(``[ekf] tuning = "specification"``: the unit's datasheet, the model file, the record), or by the simulator's own
rules (``"scenario"``, which know the thermal law), and the consistency figures of a run against its truth."""

from __future__ import annotations

import math

import numpy as np

from insthermal.ekf import EKFConfig, rbf_process_noise
from insthermal.navigate import NavConfig
from insthermal.units import ARW_DPSH_TO_RPSS, DPH_TO_RPS, UG_TO_MPS2, VRW_MPSSH_TO_MPSS

__all__ = ["variant_config", "specification_config", "scenario_datasheet", "residual_fraction", "consistency"]


def _ekf_config(scn, spec, residual, fraction=0.1):
    """Filter tuning from the IMU specification: the whole bias for 'ekf', the RBF residual for 'rbf+ekf'
    (``fraction``: the share of the thermal slope the model leaves, :func:`residual_fraction`)."""
    imu, e = scn["imu"], scn["ekf"]
    noise = imu["noise"]
    # a 15 °C warm-up moves the bias by about k1·15 °C: that is what the filter alone must track
    thermal_span = (15.0 * np.abs(np.asarray(spec.gyro_k1_dph_per_c)).max()) if imu["thermal"] else 0.0
    added = np.abs(np.asarray(imu["gyro_bias_dph"])).max()
    turn_on = spec.gyro_turn_on_dph if noise else 0.0
    bi = spec.gyro_bi_dph if noise else 0.0
    # what the residual state must hold: a constant part (a model fitted on one calibration run carries that
    # run's turn-on bias in its level, so another run starts off by the difference of two turn-on draws,
    # √2·σ_turn-on) and a slow thermal part (the model's misfit: half the slope it leaves over a warm-up's
    # k1·15 °C, 5 % at the calibration ambient)
    const = math.hypot(math.sqrt(2) * turn_on if residual else turn_on, 0.1 * added if residual else added)
    slow = 0.5 * fraction * thermal_span if residual else thermal_span
    tau = e["bias_tau_s"]
    if tau is None:
        # Where the constant dominates, the state is a random constant (with the temperature-driven walk of
        # variant_config) and the fast instability is attitude noise (EKFConfig.gyro_bias_instability): a
        # Gauss–Markov state forgets the constant, and a static tactical unit's heading walked past its σ
        # (RMS(e/σ) 1.7–2.0 over a chamber cycle). Where the slow misfit dominates (navigation grade), a
        # Gauss–Markov state of 30 min follows it (chamber yaw 9′ against 16′ as a random constant).
        tau = math.inf if const >= slow else 1800.0
    split = math.isinf(tau)
    sig = e["residual_sigma_dph"] or math.hypot(slow, const, 0.0 if split else bi, 1e-4)
    bi_cfg = (dict(gyro_bias_instability=(bi * DPH_TO_RPS,) * 3, gyro_bias_instability_tau_s=(spec.gyro_bi_tau_s,) * 3)
              if split and noise else {})
    return EKFConfig(
        **bi_cfg,
        gyro_arw=max(spec.gyro_arw_dpsh * ARW_DPSH_TO_RPSS, 1e-9) if noise else 1e-9,
        accel_vrw=max(spec.accel_vrw_mpsph * VRW_MPSSH_TO_MPSS, 1e-7) if noise else 1e-7,
        gyro_bias_sigma=(sig * DPH_TO_RPS,) * 3, gyro_bias_tau_s=(tau,) * 3,
        accel_bias_sigma=(max(math.hypot(spec.accel_turn_on_ug if noise else 0.0,
                                         np.abs(np.asarray(imu["accel_bias_ug"])).max()), 1.0) * UG_TO_MPS2,) * 3,
        # accelerometer bias instability as a random walk of the same short-term spread, 2σ²/τ
        accel_bias_rw=(2 * (spec.accel_bi_ug * UG_TO_MPS2) ** 2 / spec.accel_bi_tau_s if noise else 0.0,) * 3,
        pos_sigma_m=0.01, vel_sigma_mps=0.001, scale_factor_states=e["scale_factor_states"],
        misalignment_states=e["misalignment_states"],
        gyro_misalignment_sigma=max(3 * spec.gyro_misalign_urad * 1e-6, 1e-6),
        gyro_sf_sigma=max(3 * spec.gyro_sf_ppm * 1e-6, 1e-6),
        att_sigma_rad=(math.radians(e["initial_tilt_sigma_deg"]),) * 2
        + (math.radians(e["initial_heading_sigma_deg"]),),
    )


def consistency(nav, res):
    """Per filter variant: the NIS of every aiding kind, the NIS monitor, and — with the truth — the NEES of
    the attitude and gyro-bias blocks (after each epoch) with the fraction inside their 95 % χ²(3) band and
    RMS(error/σ) per state."""
    from scipy.stats import chi2

    sm = nav.summary()
    out = {"aiding": sm["aiding"], "nis_monitor": sm["nis_monitor"]}
    if "small_angle" in sm:
        out["small_angle"] = sm["small_angle"]
    lo, hi = chi2.ppf([0.025, 0.975], 3)
    for key, err, P in (("attitude", res.att_err, nav.P_att),
                        ("gyro_bias", res.gyro_bias_est - res.gyro_bias_true, nav.P_gyro_bias)):
        ok = np.all(np.isfinite(P.reshape(len(P), -1)), axis=1)
        e, Pk = err[ok], P[ok]
        nees = np.einsum("ki,kij,kj->k", e, np.linalg.inv(Pk), e)
        z = e / np.sqrt(np.diagonal(Pk, axis1=1, axis2=2))
        names = ("n", "e", "d") if key == "attitude" else ("x", "y", "z")
        out[f"nees_{key}"] = {"mean": float(nees.mean()), "dof": 3, "in_95": float(np.mean((nees > lo) & (nees < hi))),
                              "rms_error_over_sigma": {a: float(x) for a, x in
                                                       zip(names, np.sqrt(np.mean(z**2, axis=0)), strict=True)}}
    return out


def residual_fraction(scn):
    """The share of the unit's thermal slope an RBF model leaves on the test run.

    A model fitted at one ambient and used at another is not the same map: the sensor sits on the housing,
    the coil lags it and the rate and gradient terms follow the ambient, so the bias at a sensor temperature
    shifts. Measured on the ``paper`` unit (drift reduction 17–22× at ±1 °C ambient, 4–7× at +2 °C, 3× at
    +5 °C): 10 % up to 1 °C, then 6.25 % per °C (35 % at 5 °C), the whole slope from 15.4 °C on. A chamber
    profile (bench and test sweep the same range): 10 %. A model recalibrated by field runs is told the same:
    its axes improve unevenly (told 10 % after one field run at +5 °C, the z bias was 2.5σ off on the test).

    Parameters
    ----------
    scn : Scenario

    Returns
    -------
    float
    """
    th, cal = scn["thermal"], scn["calibration"]
    if "chamber" in (th["profile"], cal["profile"]):
        return 0.1
    d = abs(th["ambient_c"] - cal["ambient_c"])
    return min(1.0, 0.1 + 0.0625 * max(0.0, d - 1.0))


def scenario_datasheet(scn, spec):
    """The datasheet of the scenario's unit (what ``simulate --records`` writes as ``imu.toml``)."""
    from sim.imu import datasheet

    return datasheet(spec, name=f"{scn.name.removesuffix('.toml')}-imu", noise=scn["imu"]["noise"],
                     thermal=scn["imu"]["thermal"])


def specification_config(scn, spec, v, model, init, record, **extra):
    """A variant's navigator configuration as a user builds it (``navigate --imu imu.toml -m MODEL``): from the
    unit's datasheet, the model file and the record only (:func:`insthermal.tuning.nav_config`); the initial
    state and its σ are what the user is told (``--init-rpy``, ``--init-tilt-sigma`` …)."""
    from insthermal.tuning import nav_config

    if record is None:
        # the user's path always has its record: its temperature sets the walks, the ramp time and the ambient shift
        raise ValueError("the specification tuning needs the run's record (`record=`): without its temperature the "
                         "filter would be tuned for a record nobody has")
    e, aid = scn["ekf"], scn["aiding"]
    use_ekf = v.endswith("ekf")
    return nav_config(scenario_datasheet(scn, spec), record, model if use_ekf or model is not None else None,
                      scale_factor_states=e["scale_factor_states"] and use_ekf,
                      misalignment_states=e["misalignment_states"] and use_ekf,
                      **({} if e["initial_attitude"] == "aligned" else
                         {"tilt_sigma_deg": e["initial_tilt_sigma_deg"],
                          "heading_sigma_deg": e["initial_heading_sigma_deg"]}),
                      overrides={"init_pos_sigma": 0.01, "init_vel_sigma": 0.001},
                      vertical=aid["vertical"] if use_ekf else "hold", use_filter=use_ekf, **init, **extra)


def variant_config(scn, spec, v, model, init, residual_fraction=0.1, record=None, **extra):
    """The navigator's configuration of one variant: the filter tuned from the IMU specification and the
    covering process noise (temperature coefficients, rate term, scale factor and misalignment).

    ``residual_fraction``: the share of the thermal slope the RBF model is assumed to leave (10 % for a model
    used at its calibration ambient; a field run with a bench model at another ambient is told more)."""
    imu_s, th, aid = scn["imu"], scn["thermal"], scn["aiding"]
    use_ekf = v.endswith("ekf")
    if scn["ekf"]["tuning"] == "specification":
        return specification_config(scn, spec, v, model, init, record, **extra)
    cfg = _ekf_config(scn, spec, residual=model is not None, fraction=residual_fraction) if use_ekf else None
    extra_q = None
    if use_ekf and model is not None and scn["ekf"]["rate_sigma_dph_per_cpm"] > 0:
        k = scn["ekf"]["rate_sigma_dph_per_cpm"] * DPH_TO_RPS * 60.0
        tau = min(scn["ekf"]["bias_tau_s"] or 1800.0, 1800.0)
        edge = 3 * cfg.gyro_bias_sigma[0]

        def extra_q(t, rate, ex, k=k, tau=tau, edge=edge):
            return rbf_process_noise(rate, ex, (k,) * 3, (edge,) * 3, tau)

    # the datasheet figure a user has: the accelerometer bias temperature coefficient
    tc_a = (float(np.abs(spec.accel_tc_ug_per_c).max()) * UG_TO_MPS2,) * 3 if imu_s["thermal"] else None
    # and the gyro's: the whole thermal slope for 'ekf', what the RBF leaves (10 %) for 'rbf+ekf'
    k1 = np.abs(np.asarray(spec.gyro_k1_dph_per_c)) + 2 * 40.0 * np.abs(np.asarray(spec.gyro_k2_dph_per_c2))
    tc_g = tuple((residual_fraction if model is not None else 1.0) * k1 * DPH_TO_RPS) if imu_s["thermal"] else None
    # outside the model's calibrated range (clamped) the residual moves with the whole slope
    tc_gx = tuple(k1 * DPH_TO_RPS) if imu_s["thermal"] and model is not None else None
    # unmodelled scale factor + misalignment, from the datasheet (the states are optional)
    # (what the filter's states estimate is not covered twice)
    sf_left = 0.0 if use_ekf and scn["ekf"]["scale_factor_states"] else spec.gyro_sf_ppm * 1e-6
    ma_left = 0.0 if use_ekf and scn["ekf"]["misalignment_states"] else spec.gyro_misalign_urad * 1e-6
    sfm = (sf_left + ma_left) * math.sqrt(2) if imu_s["noise"] and sf_left + ma_left > 0 else None
    # the rate (Shupe) term: all of it without a rate input, a tenth with one (per °C/s)
    kr = np.abs(np.asarray(spec.gyro_kr_dph_per_cpm)) * DPH_TO_RPS * 60.0
    kr_g = tuple((0.1 if v == "rbf-rate+ekf" else 1.0) * kr) if imu_s["thermal"] else None
    # a drift at k·dT/dt lasts as long as the temperature keeps moving one way: a chamber ramp, a warm-up
    tau_T = ((th["high_c"] - th["low_c"]) / th["ramp_cpm"] * 60.0 if th["profile"] == "chamber" else 1200.0)
    return NavConfig(**({"ekf": cfg} if cfg is not None else {}), vertical=aid["vertical"] if use_ekf else "hold",
                     gyro_bias_psd=extra_q, use_filter=use_ekf, accel_bias_temp_coeff=tc_a,
                     gyro_bias_temp_coeff=tc_g, gyro_bias_temp_coeff_extrapolated=tc_gx,
                     gyro_sf_misalignment=sfm, gyro_bias_rate_coeff=kr_g,
                     temp_coeff_tau_s=max(600.0, tau_T), rotation_tau_s="auto", **init, **extra)
