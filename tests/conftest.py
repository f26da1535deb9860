import numpy as np
import pytest

from sim.lab import synthetic_record


@pytest.fixture(scope="session")
def paper_runs():
    """Two 2 h warm-up runs of the paper-class FOG at 100 Hz: train at 20 °C, test at 19 °C ambient."""
    train = synthetic_record("warmup", 20.0, 7200.0, 100.0, grade="paper", seed=1)
    test = synthetic_record("warmup", 19.0, 7200.0, 100.0, grade="paper", seed=1001)
    return train, test


@pytest.fixture()
def rng():
    return np.random.default_rng(12345)


def static_nav_csv(path, n=600, rate_hz=10.0, temp_c=None, **columns):
    """A static unit's navigation record at 40° N (earth rate in deg/h, gravity in m/s²), written to ``path``.

    ``temp_c``: a temperature column (a number or an (n,) array); ``columns`` replace or add columns."""
    from insthermal.fileio import write_columns_csv

    t = (np.arange(n) + 1) / rate_hz
    cols = {"time_s": t, "gyro_x": np.full(n, 11.52), "gyro_y": np.zeros(n), "gyro_z": np.full(n, -9.67),
            "accel_x": np.zeros(n), "accel_y": np.zeros(n), "accel_z": np.full(n, -9.80)}
    if temp_c is not None:
        cols["temperature_c"] = np.broadcast_to(np.asarray(temp_c, dtype=float), (n,))
    cols.update(columns)
    write_columns_csv(path, cols)
    return path


@pytest.fixture(scope="module")
def model_dict():
    """A fitted model's file (dict): a 1 h bench warm-up, the paper's network."""
    from insthermal.model import ThermalBiasModel
    from insthermal.records import ThermalRecord
    from insthermal.units import DPH_TO_RPS

    t = np.arange(0.0, 3600.0, 0.5)
    T = 20.0 + 15.0 * (1 - np.exp(-t / 900.0))
    g = np.column_stack([0.02 * (T - 20), -0.01 * (T - 20), 0.005 * (T - 20) ** 1.2]) * DPH_TO_RPS
    g += 0.01 * DPH_TO_RPS * np.random.default_rng(0).standard_normal(g.shape)
    return ThermalBiasModel().fit(ThermalRecord(t, T, g, name="bench")).to_dict()
