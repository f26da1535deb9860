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
