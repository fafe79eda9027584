import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))  # the oracles live beside the tests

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
