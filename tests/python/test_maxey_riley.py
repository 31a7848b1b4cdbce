"""Maxey-Riley particles from Python: added mass and gravity as scene keys (docs/model.md 1.7)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import sandstir


def still(**drag: float) -> dict:
    return {
        "particles": {"count": 64, "init": "rest"},
        "flow": {"kind": "still"},
        "drag": {"tau": 0.1, **drag},
        "forces": {"gravity": [0.0, -2.0]},
        "run": {"t_end": 4.0},
    }


@pytest.mark.parametrize("beta", [0.0, 1.0 / 3.0, 3.0])
def test_grains_and_bubbles_reach_their_terminal_velocity(beta: float) -> None:
    # In still fluid v -> tau (1 - beta) g, reached exactly by the exponential schemes: after
    # 40 relaxation times the start (at rest) is forgotten to e^-40 = 4e-18, so the velocities
    # are the terminal one up to the rounding of its product, 1e-15.
    sim = sandstir.Simulation(still(beta=beta))
    sim.run()
    v = sim.velocities
    terminal = 0.1 * (1.0 - beta) * -2.0
    assert np.abs(v[:, 0]).max() < 1e-15
    assert np.abs(v[:, 1] - terminal).max() < 1e-15


def test_the_density_ratio_gives_beta() -> None:
    # rho_p / rho_f = 1 is neutrally buoyant (beta = 1): no settling at all.
    sim = sandstir.Simulation(still(density_ratio=1.0))
    sim.run()
    assert np.abs(sim.velocities).max() < 1e-15


@pytest.mark.parametrize(
    ("drag", "field"),
    [({"beta": 4.0}, "drag.beta"), ({"density_ratio": -2.0}, "drag.density_ratio"), ({"tau": math.inf, "beta": 1.0}, "drag.beta")],
)
def test_bad_added_mass_names_the_field(drag: dict, field: str) -> None:
    with pytest.raises(sandstir.ParameterError, match=field.replace(".", r"\.")):
        sandstir.Simulation(still(**drag))


def test_both_beta_and_density_ratio_are_refused() -> None:
    with pytest.raises(sandstir.InconsistentError, match="not both"):
        sandstir.Simulation(still(beta=1.0, density_ratio=1.0))


def test_bundled_bubbles_and_sand_sort_by_vorticity() -> None:
    # Short runs of the bundled scenes (t = 3 instead of 20): bubbles at the vortex centres
    # have a larger mean |vorticity| than uniform points (16/pi for U = 1, n = 2), sand a
    # smaller one. Without collisions the particles are independent, so the standard error of
    # the mean is sd/sqrt(N); each must sit 5 of them from the uniform value.
    k = 2.0 * math.pi
    means = {}
    for name in ("maxey-riley/bubbles", "maxey-riley/sand"):
        sim = sandstir.Simulation(name, {"run.t_end": 3.0})
        sim.run()
        x = sim.positions
        # The flow oscillates: at t the cells are shifted by b cos(omega t).
        shift = 0.1 * math.cos(2.0 * sim.t)
        w = np.abs(2.0 * k * np.sin(k * (x[:, 0] + shift)) * np.sin(k * x[:, 1]))
        means[name] = (w.mean(), w.std(ddof=1) / math.sqrt(len(w)))
    uniform = 16.0 / math.pi
    bubbles, sand = means["maxey-riley/bubbles"], means["maxey-riley/sand"]
    assert bubbles[0] > uniform + 5 * bubbles[1], means
    assert sand[0] < uniform - 5 * sand[1], means


def test_repr_names_the_forces_only_when_present() -> None:
    assert "beta=3, collisions" in repr(sandstir.Simulation("maxey-riley/bubbles"))
    settling = repr(sandstir.resolve("maxey-riley/settling"))
    assert "beta=0.4762, g=(0, -200)" in settling, settling
    assert "beta" not in repr(sandstir.Simulation("paper/fig1c"))
