import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from insthermal import earth
from insthermal.rotation import (
    dcm_to_euler,
    dcm_to_quat,
    euler_to_dcm,
    quat_mult,
    quat_to_dcm,
    quat_to_euler,
    quat_to_rotvec,
    rotvec_to_quat,
    small_angle_error,
)
from insthermal.strapdown import NavState, mechanize
from insthermal.units import ARCSEC, DEG, DPH_TO_RPS, UG_TO_MPS2
from sim import trajectory as tj
from sim.imu import ImuErrorModel, get_preset
from sim.thermal import ThermalParams, ThermalProfile, simulate_thermal

angles = st.floats(-3.0, 3.0)


@settings(max_examples=60, deadline=None)
@given(st.floats(-3.1, 3.1), st.floats(-1.5, 1.5), st.floats(-3.1, 3.1))
def test_euler_dcm_quat_round_trips(r, p, y):
    e = np.array([r, p, y])
    C = euler_to_dcm(e)
    np.testing.assert_allclose(C @ C.T, np.eye(3), atol=1e-14)
    assert np.linalg.det(C) == pytest.approx(1.0, abs=1e-14)
    np.testing.assert_allclose(dcm_to_euler(C), e, atol=1e-9)
    q = dcm_to_quat(C)
    np.testing.assert_allclose(quat_to_dcm(q), C, atol=1e-14)


@settings(max_examples=60, deadline=None)
@given(angles, angles, angles)
def test_rotvec_round_trip_and_composition(x, y, z):
    phi = np.array([x, y, z])
    if np.linalg.norm(phi) >= np.pi:
        phi = phi / np.linalg.norm(phi) * 3.0
    q = rotvec_to_quat(phi)
    assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-15)
    np.testing.assert_allclose(quat_to_rotvec(q), phi, atol=1e-12)
    # quaternion product ↔ DCM product
    q2 = rotvec_to_quat(phi[::-1] * 0.3)
    np.testing.assert_allclose(quat_to_dcm(quat_mult(q, q2)), quat_to_dcm(q) @ quat_to_dcm(q2), atol=1e-14)


def test_rotation_bad_shapes():
    with pytest.raises(ValueError, match=r"`q` must have shape \(4,\) or \(N, 4\)"):
        quat_to_dcm(np.zeros((3, 3)))
    with pytest.raises(ValueError, match="non-finite"):
        rotvec_to_quat([np.nan, 0, 0])


def test_earth_reference_numbers():
    L = 40 * DEG
    assert earth.omega_ie_n(L)[0] / DPH_TO_RPS == pytest.approx(11.52, abs=0.01)
    assert earth.OMEGA_IE / DPH_TO_RPS == pytest.approx(15.041, abs=0.001)
    assert earth.gravity(0.0, 0.0) == pytest.approx(9.7803253359)
    assert earth.gravity(np.pi / 2 - 1e-12, 0.0) == pytest.approx(9.8321849378, abs=1e-8)
    # free-air gradient ≈ −3.086e-6 s⁻²
    assert (earth.gravity(L, 1000.0) - earth.gravity(L, 0.0)) / 1000 == pytest.approx(-3.086e-6, rel=0.01)
    assert earth.schuler_period_s(L) / 60 == pytest.approx(84.4, abs=0.1)


def _errors(res, tr):
    e = quat_to_euler(res.q_nb) - tr.rpy()[1:]
    e[:, 2] = (e[:, 2] + np.pi) % (2 * np.pi) - np.pi
    rn, re = earth.radii(tr.lat[-1])
    dn = (res.lat - tr.lat[1:]) * rn
    de = (res.lon - tr.lon[1:]) * re * np.cos(tr.lat[1:])
    return np.degrees(np.abs(e).max(axis=0)), np.hypot(dn, de).max()


def test_zero_test_static_one_hour():
    tr = tj.static(3600, 100, 40.0, 10.0, 100.0, (1.0, -2.0, 30.0))
    dth, dv = tr.increments()
    att, pos = _errors(mechanize(tr.initial_state(), dth, dv, tr.dt), tr)
    assert np.all(att < 1e-8), att
    assert pos < 1e-3


def test_zero_test_manoeuvre_one_hour():
    tr = tj.manoeuvre(tj.LAND_VEHICLE, 3600, 100, 40.0, 10.0, 100.0, 30.0)
    assert np.ptp(tr.h) > 10 and np.degrees(np.ptp(tr.rpy()[:, 2])) > 30  # it does move
    dth, dv = tr.increments()
    att, pos = _errors(mechanize(tr.initial_state(), dth, dv, tr.dt), tr)
    assert att[0] < 1e-6 and att[1] < 1e-6 and att[2] < 1e-5, att
    assert pos < 0.1


def test_chunked_equals_one_run():
    tr = tj.manoeuvre(tj.TURNTABLE, 300, 100, 40.0)
    dth, dv = tr.increments()
    whole = mechanize(tr.initial_state(), dth, dv, tr.dt)
    s = tr.initial_state()
    for k in range(0, 30000, 7000):
        s = mechanize(s, dth[k:k + 7000], dv[k:k + 7000], tr.dt).state
    np.testing.assert_array_equal(s.to_array(), whole.state.to_array())


def _static_with_errors(duration_s, rate_hz, gyro_dph=(0, 0, 0), accel_ug=(0, 0, 0), lat=40.0):
    dth0, dv0 = tj.static_increments(rate_hz, lat)
    n = int(duration_s * rate_hz)
    dt = 1.0 / rate_hz
    dth = np.tile(dth0 + np.asarray(gyro_dph) * DPH_TO_RPS * dt, (n, 1))
    dv = np.tile(dv0 + np.asarray(accel_ug) * UG_TO_MPS2 * dt, (n, 1))
    s0 = NavState(lat * DEG, 0.0, 0.0, np.zeros(3), np.array([1.0, 0, 0, 0]), None, None)
    res = mechanize(s0, dth, dv, dt, vertical="hold", store_every=int(rate_hz))
    att = np.array([small_angle_error(q, [1.0, 0, 0, 0]) for q in res.q_nb])
    return np.arange(1, att.shape[0] + 1) * 1.0, att, res


def test_level_error_and_schuler_period_from_accel_bias():
    t, att, res = _static_with_errors(2 * 5064, 20, accel_ug=(100, 0, 0))
    g = earth.gravity(40 * DEG, 0)
    # north accel bias: the tilt about east oscillates between 0 and 2b/g about its mean b/g (20.6″)
    b_over_g = 100 * UG_TO_MPS2 / g
    assert b_over_g / ARCSEC == pytest.approx(20.6, abs=0.1)
    assert abs(att[:, 1].mean()) == pytest.approx(b_over_g, rel=0.03)
    vn = res.v_n[:, 0]
    # Schuler period from the zero crossings of the velocity error
    zc = t[1:][np.diff(np.sign(vn)) != 0]
    period = 2 * np.mean(np.diff(zc))
    assert period / 60 == pytest.approx(84.4, rel=0.01)


def test_horizontal_gyro_bias_tilt_amplitude():
    t, att, _ = _static_with_errors(5064, 20, gyro_dph=(0.01, 0, 0))
    # north gyro bias 0.01 °/h → Schuler tilt ψ_N = (ε/ω_s)·sin(ω_s t): amplitude 8.1″ about zero
    omega_s = 2 * np.pi / earth.schuler_period_s(40 * DEG)
    amp = 0.01 * DPH_TO_RPS / omega_s
    assert amp / ARCSEC == pytest.approx(8.1, abs=0.05)
    assert att[:, 0].max() == pytest.approx(amp, rel=0.03)
    assert att[:, 0].min() == pytest.approx(-amp, rel=0.03)


def test_vertical_gyro_bias_heading_drift():
    t, att, _ = _static_with_errors(600, 20, gyro_dph=(0, 0, 0.1))
    # heading error ≈ ε_D·t over short times
    np.testing.assert_allclose(att[:, 2], 0.1 * DPH_TO_RPS * t, rtol=0.01, atol=1e-9)


def test_thermal_warmup_time_constants_and_lag():
    p = ThermalParams()
    sol = simulate_thermal(ThermalProfile("warmup", 20.0), 6 * 3600.0, p)
    eq = p.equilibrium(20.0)
    assert sol.housing_c[-1] == pytest.approx(eq[0], abs=0.01)
    assert sol.coil_c[-1] == pytest.approx(eq[1], abs=0.01)
    # slow mode of the housing/coil network from the continuous A matrix
    from sim.thermal import thermal_system

    lam = np.sort(np.linalg.eigvals(thermal_system(p).A).real)
    tau_slow = -1 / lam[-1]
    rise = (sol.housing_c - 20) / (eq[0] - 20)
    t63 = sol.t_s[np.argmax(rise >= 1 - np.exp(-1))]
    assert 0.7 * tau_slow < t63 < 1.3 * tau_slow
    # the sensor node lags the housing during the warm-up, and coil rate is the derivative of coil
    assert np.all(sol.sensor_node_c[1:1800] < sol.housing_c[1:1800])
    np.testing.assert_allclose(np.gradient(sol.coil_c, sol.t_s)[10:-10], sol.coil_rate_cps[10:-10], atol=2e-5)


def test_chamber_profile_follows_ramps():
    prof = ThermalProfile("chamber", 20.0, low_c=-20, high_c=60, ramp_cpm=1.0, soak_s=1800)
    amb = prof.ambient(np.arange(0, 30000.0))
    assert amb.max() == 60 and amb.min() == -20
    assert np.max(np.abs(np.diff(amb))) == pytest.approx(1 / 60, rel=1e-9)


def test_imu_model_seeded_and_switchable():
    spec = get_preset("tactical")
    dth = np.zeros((1000, 3))
    a = ImuErrorModel(spec, seed=3).corrupt(dth, dth, 0.01, None if False else {
        "coil_c": np.full(1000, 30.0), "coil_rate_cps": np.zeros(1000), "gradient_c": np.zeros(1000)})
    b = ImuErrorModel(spec, seed=3).corrupt(dth, dth, 0.01, {
        "coil_c": np.full(1000, 30.0), "coil_rate_cps": np.zeros(1000), "gradient_c": np.zeros(1000)})
    np.testing.assert_array_equal(a[0], b[0])
    # the truth adds up: total bias = turn-on + thermal + instability (no added constants here)
    tr = a[2]
    np.testing.assert_allclose(tr.gyro_bias, ImuErrorModel(spec, seed=3).constants["g_turn_on"] + tr.gyro_thermal
                               + tr.gyro_instability, rtol=0, atol=1e-18)
    ideal = ImuErrorModel(spec, seed=3, noise=False, thermal=False).corrupt(dth + 1e-4, dth + 1e-3, 0.01)
    np.testing.assert_array_equal(ideal[0], dth + 1e-4)
    np.testing.assert_array_equal(ideal[1], dth + 1e-3)
    with pytest.raises(ValueError, match="unknown IMU grade 'consumer'"):
        get_preset("consumer")


def test_strapdown_bad_input():
    s0 = NavState(0.7, 0.0, 0.0, np.zeros(3), np.array([1.0, 0, 0, 0]), None, None)
    with pytest.raises(ValueError, match=r"`dtheta` must have shape \(N, 3\)"):
        mechanize(s0, np.zeros((3, 10)), np.zeros((3, 10)), 0.01)
    with pytest.raises(ValueError, match="non-finite values in 1 row"):
        mechanize(s0, np.array([[np.nan, 0, 0]]), np.zeros((1, 3)), 0.01)
    with pytest.raises(ValueError, match="`dt` must be positive"):
        mechanize(s0, np.zeros((1, 3)), np.zeros((1, 3)), 0.0)
    with pytest.raises(ValueError, match="latitude must be within"):
        NavState(2.0, 0.0, 0.0, np.zeros(3), np.array([1.0, 0, 0, 0]), None, None)
    with pytest.raises(ValueError, match="latitude_deg"):
        tj.static(10, 100, 95.0)
    with pytest.raises(ValueError, match="rate_hz"):
        tj.static(10, -1, 45.0)
    with pytest.raises(ValueError, match="unknown segment kind"):
        tj.Segment("loop", 10)
    with pytest.raises(ValueError, match="profile"):
        ThermalProfile("sauna")
