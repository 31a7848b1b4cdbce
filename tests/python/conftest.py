"""Shared scenes for the Python tests: small, so that each test runs in well under a second."""

from __future__ import annotations

from typing import Any

import pytest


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
