"""Shared scenes for the Python tests: small, so that each test runs in well under a second."""

from __future__ import annotations

from typing import Any

import pytest
from hypothesis import HealthCheck, settings

# Seconds a test waits for a subprocess or a state that normally arrives within seconds before it
# calls the wait a hang. It guards against hangs only: no verdict depends on how fast the machine
# is, so it sits far above any normal duration, even with every core busy with another load.
HANG_GUARD = 600.0

# Hypothesis judges no test by the clock: no per-example deadline, and no health check that fails
# a test because generating its data was slow (as it is on a loaded machine). Every test's own
# @settings inherits this profile.
settings.register_profile("sandstir", deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("sandstir")


def small_scene(**sections: Any) -> dict[str, Any]:
    """200 inertial particles in the sine flow with the paper's collisions, to t = 1."""
    scene: dict[str, Any] = {
        "particles": {"count": 200},
        "flow": {"kind": "sine", "alpha": 1.0, "period": 1.0},
        "drag": {"tau": 0.1},
        "collisions": {"model": "paper", "tau_c": 0.05, "restitution": 0.8},
        "run": {"t_end": 1.0, "seed": 3},
    }
    scene.update(sections)
    return scene


@pytest.fixture
def scene() -> dict[str, Any]:
    return small_scene()


@pytest.fixture
def tracer_scene() -> dict[str, Any]:
    return small_scene(drag={"tau": 0.0}, collisions={"model": "none"})
