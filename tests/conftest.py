"""Shared fixtures. Hypothesis runs derandomized so every run of the suite is reproducible."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, settings

from tests.rerun_fixtures import quiet  # noqa: F401 (Rerun's analytics off, for the recorder's tests)
from tests.zenoh_fixtures import processes, router  # noqa: F401 (fixtures for the process-level tests)

settings.register_profile(
    "repro", derandomize=True, deadline=None, max_examples=200, suppress_health_check=[HealthCheck.too_slow]
)
settings.load_profile("repro")


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261212)
