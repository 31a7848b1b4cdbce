"""Building simulations: bundled names, paths, dicts, overrides, and the resolved scene."""

from __future__ import annotations

import pathlib
from typing import Any

import numpy as np
import pytest

import sandstir

from conftest import small_scene


def test_scenes_lists_the_paper_panels() -> None:
    names = sandstir.scenes()
    assert names == sorted(names)
    assert {"paper/fig1a", "paper/fig1b", "paper/fig3c", "paper/fig3d"} <= set(names)
    for name in names:
        assert "[collisions]" in sandstir.scene_text(name) or "[flow]" in sandstir.scene_text(name)


@pytest.mark.parametrize("name", sandstir.scenes())
def test_every_bundled_scene_builds(name: str) -> None:
    sim = sandstir.Simulation(name)
    assert sim.source == name
    assert sim.t == 0.0 and sim.steps == 0
    # The paper's panels run to t = 500 like its figures; the others say how long in the scene.
    assert sim.t_end == (500.0 if name.startswith("paper/") else sim.scene["run"]["t_end"])
    assert sim.n == sim.scene["particles"]["count"]
    assert name in repr(sim) and "tau_f=" in repr(sim)


def test_bundled_name_path_and_dict_agree(tmp_path: pathlib.Path) -> None:
    path = tmp_path / "fig1b.toml"
    path.write_text(sandstir.scene_text("paper/fig1b"))
    by_name = sandstir.Simulation("paper/fig1b")
    by_str_path = sandstir.Simulation(str(path))
    by_path = sandstir.Simulation(path)
    by_dict = sandstir.Simulation(by_name.scene)
    assert by_path.source == str(path)
    assert by_dict.source == "<dict>"
    for other in (by_str_path, by_path, by_dict):
        assert other.scene == by_name.scene
        np.testing.assert_array_equal(other.x, by_name.x)


def test_scene_dict_has_every_default(scene: dict[str, Any]) -> None:
    resolved = sandstir.Simulation(scene).scene
    assert resolved["box"] == {"length": 1.0}
    assert resolved["run"]["dt"] == "auto"
    assert resolved["collisions"]["radius"] == "auto"
    assert resolved["drag"]["scheme"] == "auto"
    assert sandstir.Simulation(resolved).scene == resolved
    assert "[collisions]" in sandstir.Simulation(scene).to_toml()


def test_keyword_and_dict_overrides() -> None:
    a = sandstir.Simulation("paper/fig3c", collisions__restitution=0.8, run__t_end=10.0)
    b = sandstir.Simulation("paper/fig3c", {"collisions.restitution": 0.8, "run.t_end": 10})
    for sim in (a, b):
        assert sim.scene["collisions"]["restitution"] == 0.8
        assert sim.t_end == 10.0
    # Keyword overrides are applied after the dict.
    c = sandstir.Simulation("paper/fig3c", {"run.seed": 5}, run__seed=6)
    assert c.scene["run"]["seed"] == 6


def test_override_values_keep_their_python_types(scene: dict[str, Any]) -> None:
    sim = sandstir.Simulation(
        scene,
        drag__tau=float("inf"),
        flow={"kind": "uniform", "velocity": (0.5, np.float64(0.25))},
        particles__count=np.int64(50),
        output__velocities=True,
        collisions={"model": "none"},
    )
    assert sim.scene["drag"]["tau"] == float("inf")
    assert sim.scene["flow"] == {"kind": "uniform", "velocity": [0.5, 0.25]}
    assert sim.n == 50
    assert sim.scene["output"]["velocities"] is True


def test_sections_can_be_swapped_by_override() -> None:
    # 200 Maxwell molecules in the sine flow: its 50 cells per side hold 0.08 particles each, so
    # the plan warns that pairs meet again in their cell (repeat index 0.63, docs/model.md 3.5).
    with pytest.warns(sandstir.SandstirWarning, match="repeat index"):
        sim = sandstir.Simulation(small_scene(), collisions={"model": "maxwell", "tau_c": 0.1})
    assert sim.scene["collisions"]["model"] == "maxwell"
    assert sim.plan["cells"] == 50 and sim.plan["repeat_index"] == pytest.approx(0.63, abs=0.01)


def test_plan_and_timescales(scene: dict[str, Any]) -> None:
    sim = sandstir.Simulation(scene)
    plan = sim.plan
    assert plan["dt"] == sim.dt > 0
    assert plan["steps"] * sim.dt == pytest.approx(1.0)
    assert isinstance(plan["dt_reason"], str) and plan["dt_reason"]
    # The fixture collides (tau_c = 0.05), so the automatic scheme is ETD2 (docs/model.md 1.2.2).
    assert plan["scheme"] == "etd2" and plan["scheme_reason"].startswith("auto: ETD2")
    assert plan["collision_probability"] == pytest.approx(sim.dt / (2 * 0.05))
    ts = sim.timescales
    assert ts["tau"] == 0.1 and ts["tau_c"] == 0.05 and ts["period"] == 1.0
    assert ts["stokes"] == pytest.approx(ts["tau"] / ts["tau_f"])
    assert sim.warnings == plan["warnings"]


def test_plan_warnings_are_sandstir_warnings(scene: dict[str, Any]) -> None:
    # dt = tau_c makes the collision probability per step 0.5: allowed, but inaccurate.
    with pytest.warns(sandstir.SandstirWarning, match="collision probability"):
        sim = sandstir.Simulation(scene, run__dt=0.05)
    assert any("collision probability" in w for w in sim.warnings)
