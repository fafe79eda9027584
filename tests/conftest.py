import numpy as np
import pytest

import vgt


@pytest.fixture
def scene():
    return vgt.paper_example()


@pytest.fixture
def geom(scene):
    return scene.module


@pytest.fixture
def rng():
    return np.random.default_rng(2345)
