"""Hostile arguments to the Python API (issue #22): what is not real numbers, not finite, or past the float range
is refused naming the parameter — never converted (numpy drops a complex part with only a warning, reads
booleans as 0/1 and None as NaN), never an IndexError from deep inside, never a NaN result.

Each case was a defect in a 642-call campaign over the public functions before the shared checks
(``screening.real_array``, ``is_positive_number``) existed: 61 calls ended in a traceback, a warning turned
error, a silent conversion or a non-finite result.
"""

import re

import numpy as np
import pytest

from insthermal import aiding, alignment, metrics, records, rotation, strapdown
from insthermal.model import ThermalBiasModel
from insthermal.rbf import RBFNetwork

N = 200
T_S = np.arange(N, dtype=float)
TEMP = np.linspace(20.0, 40.0, N)
GYRO = np.tile([1e-5, -2e-5, 3e-5], (N, 1)) + 1e-7 * np.random.default_rng(0).standard_normal((N, 3))
DTH = np.tile([1e-5, 0.0, 0.0], (N, 1))
DV = np.tile([0.0, 0.0, -0.0981], (N, 1))


@pytest.fixture(scope="module")
def fitted():
    return ThermalBiasModel(average_s=1.0).fit([records.ThermalRecord(T_S, TEMP, GYRO)])


def _with(a, v):
    b = np.array(a, dtype=float)
    b.flat[b.size // 2] = v
    return b


CASES = {
    # what numpy would convert without a word
    "complex temperature": (lambda m: records.ThermalRecord(T_S, TEMP + 0j, GYRO), TypeError, "`temp_c` is complex"),
    "complex increments": (lambda m: records.NavRecord(T_S * 0.01, DTH * (1 + 1j), DV), TypeError,
                           "`dtheta` is complex"),
    "complex fixes": (lambda m: aiding.PositionFixes(T_S, np.tile([0.7, 0.2, 9.0], (N, 1)) + 0j, sigma_m=1.0),
                      TypeError, "`llh` is complex"),
    "complex prediction input": (lambda m: m.predict(TEMP + 0j), TypeError, "`temp_c` is complex"),
    "complex σ": (lambda m: aiding.PositionFixes(T_S, np.tile([0.7, 0.2, 9.0], (N, 1)), sigma_m=np.ones(N) + 0j),
                  TypeError, "`sigma_m` is complex"),
    "boolean rates": (lambda m: metrics.window_average(T_S, GYRO > 0, 10.0), TypeError, "`x` is boolean"),
    "missing temperature": (lambda m: records.temperature_rate(T_S, None), TypeError, "`temp_c` is missing"),
    "text times": (lambda m: strapdown.nominal_interval("0,1,2"), TypeError, "`t_s` must be numbers"),
    # not finite, or past the float range: a NaN or inf result before
    "NaN in an averaged series": (lambda m: metrics.window_average(T_S, _with(GYRO, np.nan), 10.0), ValueError,
                                  "`x` is not finite at row 100"),
    "NaN in error statistics": (lambda m: metrics.error_stats(_with(GYRO, np.nan)), ValueError, "`err` is not finite"),
    "NaN rates to increments": (lambda m: strapdown.rates_to_increments(T_S * 0.01, _with(DTH, np.nan), DV),
                                ValueError, "`omega_ib_b` is not finite at row 100"),
    "NaN temperature to block averages": (lambda m: records.block_average(T_S, _with(TEMP, np.nan), GYRO, 10.0),
                                          ValueError, "NaN/inf values at rows 102"),
    "a rotation of 1e300 rad": (lambda m: rotation.rotvec_to_quat(np.array([1e300, 0.0, 0.0])), ValueError,
                                "`phi` holds values up to 1e+300"),
    "RBF inputs of 1e300": (lambda m: RBFNetwork().fit(TEMP * 1e300, GYRO[:, 0]), ValueError,
                            "`x` holds values up to"),
    "rates of 1e300 in a drift ratio": (lambda m: metrics.drift_reduction(T_S, GYRO, GYRO * 1e300, 10.0), ValueError,
                                        "beyond 1e150"),
    "a velocity fix of 1e298 m/s": (lambda m: aiding.VelocityFixes(T_S, np.tile([1e298, 0, 0], (N, 1)), sigma_mps=1.0),
                                    ValueError, "speed inf"),
    "time stamps of 1e302 s": (lambda m: records.ThermalRecord(T_S * 1e300, TEMP, GYRO), ValueError,
                               "is the time column in seconds?"),
    "a UNIX time in µs": (lambda m: aiding.Zupt(1.7e15 + T_S, sigma_mps=0.01), ValueError,
                          "is the time column in seconds?"),
    # an IndexError from deep inside before
    "one temperature sample": (lambda m: records.temperature_rate(T_S[:1], TEMP[:1]), ValueError, "N ≥ 2"),
    "an empty Allan series": (lambda m: metrics.allan_deviation(GYRO[:0, 0], 100.0), ValueError, "`x` must have shape"),
    "a scalar series": (lambda m: metrics.window_average(T_S, 1.0, 10.0), ValueError, "`x` must have shape"),
    "a window of 1e-300 s": (lambda m: metrics.window_average(T_S, GYRO, 1e-300), ValueError, "is it in seconds?"),
    # accepted before, and then an overflow inside the fit, or a NaN cast in its residual report
    "a Gaussian 1e300 wide": (lambda m: ThermalBiasModel(width=1e300).fit([records.ThermalRecord(T_S, TEMP, GYRO)]),
                              ValueError, "`width` must be a number in 1e-6"),
    "a model file's width of 1e300": (lambda m: RBFNetwork.from_dict(
        {"method": "uniform", "centers": [[0.0]], "widths": [1e300], "weights": [1.0], "bias": 0.0, "affine": [0.1]}),
        ValueError, "widths must lie in 1e-6"),
    "averaging over 1e-300 s": (lambda m: ThermalBiasModel(average_s=1e-300).fit(
        [records.ThermalRecord(T_S, TEMP, GYRO)]), ValueError, "`average_s` (--average-s) must be"),
    # a number given as text: numpy's "ufunc 'isfinite' not supported" before
    "alignment span as text": (lambda m: alignment.coarse_alignment(records.NavRecord(T_S * 0.01, DTH, DV), 0.7,
                                                                     align_s="x"), ValueError, "`align_s` must be"),
    "sample rate as text": (lambda m: metrics.allan_deviation(GYRO[:, 0], "100"), ValueError, "`rate_hz` must be"),
}


@pytest.mark.parametrize("case", list(CASES))
def test_the_api_refuses_by_name(case, fitted):
    call, exc, text = CASES[case]
    with pytest.raises(exc) as e:
        call(fitted)
    assert text in str(e.value), str(e.value)


def test_what_is_real_still_goes_through(fitted):
    """The checks refuse only what is not real numbers: integers, float32, lists, scalars and non-contiguous
    views give the float64 results they gave before."""
    assert aiding.Zupt(T_S, sigma_mps=0.02).sigma_mps.shape == (N, 3)
    np.testing.assert_array_equal(fitted.predict(TEMP.astype(np.float32).tolist()),
                                  fitted.predict(TEMP.astype(np.float32).astype(float)))
    np.testing.assert_array_equal(metrics.window_average(T_S.astype(int), np.repeat(GYRO, 2, axis=0)[::2], 10.0),
                                  metrics.window_average(T_S, GYRO, 10.0))
    q = rotation.rotvec_to_quat([0.0, 0.0, np.pi / 2])
    np.testing.assert_allclose(q, [np.sqrt(0.5), 0.0, 0.0, np.sqrt(0.5)], atol=1e-15)
    assert np.isinf(metrics.drift_reduction(T_S, GYRO, np.zeros_like(GYRO), 10.0)).all()  # no drift left: ∞
    # a 0-d array or a numpy scalar is a number (an array of several is not)
    np.testing.assert_array_equal(metrics.window_average(T_S, GYRO, np.array(10.0)),
                                  metrics.window_average(T_S, GYRO, np.float32(10.0)))
    with pytest.raises(ValueError, match="`window_s` must be"):
        metrics.window_average(T_S, GYRO, np.array([10.0, 20.0]))


def test_a_memory_limit_of_nan_is_no_limit_and_refused(tmp_path, capsys):
    """fit --max-memory-gb nan passed every comparison (no limit at all), exit 0; now refused by name."""
    from insthermal.cli import main

    p = tmp_path / "cal.csv"
    records.write_record_csv(p, records.ThermalRecord(T_S, TEMP, GYRO))
    assert main(["fit", str(p), "--gyro-unit", "rad/s", "--max-memory-gb", "nan", "-o", str(tmp_path / "m.json")]) == 2
    assert "--max-memory-gb must be a positive number" in capsys.readouterr().err
    assert not (tmp_path / "m.json").exists()


@pytest.mark.parametrize("field, value, exc, text", [
    # a 676-case campaign over every NavConfig and EKFConfig field through navigate(): 20 tracebacks, and booleans,
    # text and NaN taken for numbers or flags
    ("ekf", {"gyro_arw": 1e-4}, TypeError, "`ekf` must be an EKFConfig, got dict"),
    ("ekf", None, TypeError, "`ekf` must be an EKFConfig"),
    ("covariance_substeps", float("inf"), ValueError, "`covariance_substeps` must be a whole number"),
    ("nis_window", 0.0, ValueError, "`nis_window` must be a whole number"),
    ("block_s", 1e300, ValueError, "`block_s` = 1e+300 s is beyond 1e9 s"),
    ("smooth", "abc", TypeError, "`smooth` must be True or False"),
    ("store_prior", float("nan"), TypeError, "`store_prior` must be True or False"),
    ("output_interval_s", True, ValueError, "`output_interval_s` must be a positive number"),
    ("init_heading", True, ValueError, "`init_heading` must be an angle"),
])
def test_a_navigator_configuration_field_of_the_wrong_kind_is_refused(field, value, exc, text):
    from insthermal.navconfig import NavConfig

    with pytest.raises(exc, match=re.escape(text)):
        NavConfig(**{field: value})


def test_an_ekf_configuration_flag_or_sigma_of_the_wrong_kind_is_refused():
    from insthermal.ekfconfig import EKFConfig

    with pytest.raises(TypeError, match="`scale_factor_states` must be True or False"):
        EKFConfig(scale_factor_states="yes")
    with pytest.raises(ValueError, match="`gyro_arw` must be a positive number"):
        EKFConfig(gyro_arw=True)
