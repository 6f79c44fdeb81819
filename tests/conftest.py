"""Shared fixtures: random but reproducible problem instances."""

import numpy as np
import pytest

from hm_controller import Weights


@pytest.fixture
def rng():
    return np.random.default_rng(20261212)


def random_weights(rng, name):
    """Random positive weights and gap reference [m] for one player."""
    return Weights(q_v=rng.uniform(0.1, 3.0), q_g=rng.uniform(0.01, 1.0), r=rng.uniform(0.2, 3.0),
                   gap_ref=rng.uniform(5.0, 40.0), q_v_terminal=rng.uniform(0.1, 5.0),
                   q_g_terminal=rng.uniform(0.01, 2.0), name=name)
