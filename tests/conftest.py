import warnings

import numpy as np
import pytest
import warp as wp

wp.config.log_level = wp.LOG_WARNING


@pytest.fixture
def rng():
    return np.random.default_rng(20261214)


def pytest_configure(config):
    warnings.filterwarnings("ignore", message="mesh quality")
