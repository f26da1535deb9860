"""A scenario describes the user's own unit: every [imu] key lands in the sensor output (issue #13)."""

import math

import numpy as np
import pytest

from insthermal.metrics import allan_deviation
from insthermal.units import DPH_TO_RPS
from sim.scenario import IMU_KEYS, SCENARIO_DIR, ScenarioError, imu_spec, parse_scenario, run_scenario

CUSTOM = {
    "gyro_turn_on_dph": 0.2, "gyro_bias_instability_dph": 0.05, "gyro_bias_instability_tau_s": 100.0,
    "gyro_arw_dpsh": 0.02, "gyro_rrw_dphsh": 0.0, "gyro_sf_ppm": 0.0, "gyro_sf_tc_ppm_per_c": 0.0,
    "gyro_misalignment_urad": 0.0, "gyro_k1_dph_per_c": [0.2, -0.15, 0.3], "gyro_k2_dph_per_c2": [0.004, -0.003, 0.002],
    "gyro_kr_dph_per_cpm": [0.5, -0.4, 0.3], "gyro_kg_dph_per_c": [0.3, 0.2, -0.25], "accel_turn_on_ug": 50.0,
    "accel_bias_instability_ug": 10.0, "accel_bias_instability_tau_s": 300.0, "accel_vrw_mpsph": 1e-3,
    "accel_sf_ppm": 20.0, "accel_tc_ug_per_c": 2.0, "thermal_ref_c": 20.0,
}


def _scenario(**over):
    import tomllib

    d = tomllib.loads((SCENARIO_DIR / "thermal_chamber.toml").read_text())
    d["imu"].update(CUSTOM)
    d["compensation"] = {"variants": ["none"]}
    d["aiding"] = {"kind": "none"}
    d["run"].update(duration_s=7200.0, imu_rate_hz=10.0)
    for k, v in over.items():
        sec, key = k.split("__")
        d[sec][key] = v
    return parse_scenario(d, "custom.toml")


def test_every_sensor_key_is_a_scenario_key():
    from dataclasses import fields

    from sim.imu import ImuSpec

    mapped = {f for f, _, _ in IMU_KEYS.values()}
    assert mapped == {f.name for f in fields(ImuSpec)} - {"name"}
    spec = imu_spec(_scenario())
    assert spec.gyro_bi_dph == 0.05 and spec.gyro_k1_dph_per_c == (0.2, -0.15, 0.3)
    assert spec.accel_tc_ug_per_c == (2.0, 2.0, 2.0)  # a number means every axis
    with pytest.raises(ScenarioError, match="unknown key imu.gyro_arw_dph; did you mean imu.gyro_arw_dpsh"):
        _scenario(imu__gyro_arw_dph=0.1)
    with pytest.raises(ScenarioError, match="imu.gyro_k1_dph_per_c must be a number or a list of 3 numbers"):
        _scenario(imu__gyro_k1_dph_per_c="big")


def test_custom_noise_arw_and_bias_instability():
    """Static, thermal off: Allan deviation at τ = 1 s is the ARW; the GM bump is the instability's."""
    scn = _scenario(imu__thermal=False)
    res = run_scenario(scn)
    rec, traj = res.records["imu"], res.records["trajectory"]
    dth_i, _ = traj.increments()
    err = (rec.dtheta - dth_i[:len(rec)]) / rec.dt / DPH_TO_RPS  # deg/h
    N = CUSTOM["gyro_arw_dpsh"] * 60.0  # deg/h/√Hz: σ_A(1 s) = N/√1
    s, tc = CUSTOM["gyro_bias_instability_dph"], CUSTOM["gyro_bias_instability_tau_s"]
    for i in range(3):
        tau, ad = allan_deviation(err[:, i], rec.rate_hz, taus=np.array([1.0, 2.0, 50.0, 100.0, 190.0, 400.0]))

        def model(T):  # ARW in quadrature with the Allan variance of a first-order Gauss–Markov process
            gm = 2 * s**2 * tc / T * (1 - tc / (2 * T) * (3 - 4 * math.exp(-T / tc) + math.exp(-2 * T / tc)))
            return math.sqrt(N**2 / T + gm)

        assert ad[0] == pytest.approx(model(1.0), rel=0.10)
        # the flat region, 100–400 s, where the instability dominates
        for T, a in zip(tau[3:], ad[3:], strict=True):
            assert a == pytest.approx(model(T), rel=0.30), (i, T, a, model(T))


def test_custom_scale_factor_and_thermal_coefficients_by_regression():
    """A turntable in a chamber: the fixed scale factor and k1, k2, kr, kg come back from the sensor output."""
    sf = [300.0, -200.0, 500.0]
    scn = _scenario(imu__gyro_sf_fixed_ppm=sf, trajectory__kind="manoeuvre", trajectory__segments="turntable",
                    imu__gyro_bias_instability_dph=0.001, imu__gyro_arw_dpsh=0.002)
    res = run_scenario(scn)
    rec, traj, th = res.records["imu"], res.records["trajectory"], res.thermal
    dth_i, _ = traj.increments()
    n = len(rec)
    w_true = dth_i[:n] / rec.dt
    err = rec.dtheta / rec.dt - w_true  # rad/s: (s + M) ω + b
    t = rec.t_s - rec.dt / 2
    coil = np.interp(t, th["t_s"], th["coil_c"])
    house = np.interp(t, th["t_s"], th["housing_c"])
    rate_cpm = 60 * np.interp(t, th["t_s"], np.gradient(th["coil_c"], th["t_s"]))
    dT = coil - CUSTOM["thermal_ref_c"]
    # the coil lags the housing through one R·C: ∇T = T_h − T_c = R·C·dT_c/dt − R·f·P exactly, so the rate and
    # gradient terms reach the output only as k_r + k_g·R·C (per °C/min); that combination is what is recovered
    from sim.thermal import ThermalParams

    tp = ThermalParams()
    rc_min = tp.r_housing_coil_kpw * tp.c_coil_jpk / 60.0
    assert np.corrcoef(house - coil, rate_cpm)[0, 1] > 0.99
    for i in range(3):
        A = np.column_stack([np.ones(n), w_true[:, i], dT, dT**2, rate_cpm])
        coef, *_ = np.linalg.lstsq(A, err[:, i] / DPH_TO_RPS, rcond=None)
        k = (0, sf[i] * 1e-6 / DPH_TO_RPS, CUSTOM["gyro_k1_dph_per_c"][i], CUSTOM["gyro_k2_dph_per_c2"][i],
             CUSTOM["gyro_kr_dph_per_cpm"][i] + CUSTOM["gyro_kg_dph_per_c"][i] * rc_min)
        for j in range(1, 5):
            assert coef[j] == pytest.approx(k[j], rel=0.05), (i, j, coef[j], k[j])
