import numpy as np
import pytest

from insthermal.ekf import EKFConfig, MeasurementWarning, ResidualBiasEKF
from insthermal.units import ARCMIN, DPH_TO_RPS, UG_TO_MPS2
from sim import trajectory as tj
from sim.closedloop import run_closed_loop
from sim.imu import ImuErrorModel, get_preset
from sim.thermal import ThermalProfile, sensor_reading, simulate_thermal


@pytest.fixture(scope="module")
def static_zupt():
    """2 h static at 40° N, 20 Hz, 1 Hz ZUPT, 0.01 °/h on every gyro axis, no other errors."""
    dur = 7200.0
    tr = tj.static(dur, 20, 40.0)
    sol = simulate_thermal(ThermalProfile("constant", 20.0), dur)
    imu = ImuErrorModel(get_preset("navigation"), seed=0, noise=False, thermal=False, gyro_bias_dph=(0.01,) * 3)
    cfg = EKFConfig(gyro_arw=1e-8, accel_vrw=1e-6, gyro_bias_sigma=(0.02 * DPH_TO_RPS,) * 3,
                    gyro_bias_tau_s=(np.inf,) * 3, gyro_bias_rw=(1e-20,) * 3,
                    accel_bias_sigma=(50 * UG_TO_MPS2,) * 3, att_sigma_rad=(1e-4, 1e-4, 1e-2))
    return run_closed_loop(tr, imu, sol, sensor_reading(sol), None, cfg, "zupt", 1.0, 0.001)


def test_static_zupt_observability(static_zupt):
    r = static_zupt
    eps = 0.01 * DPH_TO_RPS
    err = np.abs(r.gyro_bias_err[-1])
    # north (body x at heading 0) converges fast, vertical slowly, east not at all
    assert err[0] < 0.01 * eps
    assert err[2] < 0.1 * eps
    assert err[1] > 0.9 * eps
    assert r.sigma[-1, 10] > 0.9 * 0.02 * DPH_TO_RPS  # the filter knows it cannot see the east bias
    assert r.sigma[-1, 9] < 0.1 * r.sigma[-1, 10]
    # the heading error settles at ε_E / (Ω_ie cos L): 2.98′ for 0.01 °/h at 40°
    assert abs(r.att_err[-1, 2]) / ARCMIN == pytest.approx(2.98, rel=0.06)
    # the tilts are held by the ZUPTs
    assert np.all(np.abs(r.att_err[-1, :2]) < 0.01 * ARCMIN)


def test_covariance_stays_symmetric_positive_definite(static_zupt):
    f = ResidualBiasEKF()
    C = np.eye(3)
    for k in range(2000):
        f.propagate(1.0, C, np.array([0, 0, -9.8]), 0.7, 0.0, np.zeros(3))
        f.update_zupt(np.zeros(3) + 1e-3 * np.sin(k), 0.01)
        s = np.zeros(16)
        s[0], s[6] = 0.7, 1.0
        f.correct(s)
    P = f.P
    assert np.array_equal(P, P.T)
    assert np.linalg.eigvalsh(P).min() > 0
    assert np.all(np.isfinite(f.gyro_bias_))


def test_ekf_bad_input():
    f = ResidualBiasEKF()
    with pytest.raises(ValueError, match="sigma_mps"):
        f.update_zupt(np.zeros(3), 0.0)
    with pytest.raises(ValueError, match="measurement has 2 components, expected 3"):
        f.update_zupt(np.zeros(2), 0.01)
    with pytest.raises(ValueError, match="`dt` must be positive"):
        f.propagate(-1.0, np.eye(3), np.zeros(3), 0.7, 0.0, np.zeros(3))
    with pytest.warns(MeasurementWarning, match="skipped"):
        u = f.update_zupt(np.array([np.nan, 0, 0]), 0.01)
    assert u.skipped and f.n_skipped == 1
    with pytest.raises(ValueError, match="gyro_bias_sigma"):
        EKFConfig(gyro_bias_sigma=(1.0, -1.0, 1.0))
