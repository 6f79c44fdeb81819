"""Shared fixtures: random but reproducible problem instances, and every built FMU."""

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


#: Every FMU of the project: (model, FMI version); the example model too (fmu_src/examples).
FMU_CASES = [(m, v) for v in (2, 3) for m in ("Vehicle", "Leader", "HumanDriver", "HMController", "NonlinearVehicle")]


@pytest.fixture(scope="module", params=FMU_CASES, ids=[f"{m}-fmi{v}" for m, v in FMU_CASES])
def fmu(request):
    """``(model, FMI version, path)`` of each FMU, built if stale."""
    from hm_controller.fmu.build import EXAMPLES, MODELS, ensure_built
    name, version = request.param
    assert set(MODELS) | set(EXAMPLES) == {m for m, _ in FMU_CASES}
    return name, version, ensure_built(name, version)
