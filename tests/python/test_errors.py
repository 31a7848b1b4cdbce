"""Every failure reaches Python as a class of the sandstir hierarchy, never a panic."""

from __future__ import annotations

import pathlib
import warnings
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import sandstir

from conftest import small_scene


def test_hierarchy() -> None:
    for cls in (sandstir.SceneError, sandstir.ParameterError, sandstir.StateError):
        assert issubclass(cls, sandstir.SandstirError) and issubclass(cls, ValueError)
    assert issubclass(sandstir.InconsistentError, sandstir.ParameterError)
    assert issubclass(sandstir.TimeStepError, sandstir.ParameterError)
    assert issubclass(sandstir.SceneNotFoundError, FileNotFoundError)
    assert issubclass(sandstir.SceneNotFoundError, sandstir.SandstirError)
    assert issubclass(sandstir.CollapseError, sandstir.SandstirError)


def test_unknown_key_suggests_the_nearest() -> None:
    with pytest.raises(sandstir.SceneError, match="did you mean `restitution`"):
        sandstir.Simulation("paper/fig1b", collisions__restitutoin=0.5)


def test_wrong_type_is_a_scene_error() -> None:
    with pytest.raises(sandstir.SceneError):
        sandstir.Simulation("paper/fig1b", collisions__restitution="high")
    with pytest.raises(sandstir.SceneError, match="not a scene value"):
        sandstir.Simulation("paper/fig1b", collisions__restitution=None)
    with pytest.raises(sandstir.SceneError, match="is a string, not a section"):
        sandstir.Simulation("paper/fig1b", collisions__model__x=1)


def test_out_of_range_is_a_parameter_error() -> None:
    with pytest.raises(sandstir.ParameterError, match=r"collisions.restitution = 1.3"):
        sandstir.Simulation("paper/fig1b", collisions__restitution=1.3)
    with pytest.raises(ValueError):
        sandstir.Simulation("paper/fig1b", drag__tau=-1.0)


def test_inconsistent_and_time_step_errors() -> None:
    with pytest.raises(sandstir.InconsistentError, match="tracers"):
        sandstir.Simulation(small_scene(), drag__tau=0.0)
    with pytest.raises(sandstir.TimeStepError, match="exceeds 1"):
        sandstir.Simulation(small_scene(), run__dt=0.5)


def test_missing_file(tmp_path: pathlib.Path) -> None:
    missing = tmp_path / "nope.toml"
    with pytest.raises(FileNotFoundError, match="nope.toml"):
        sandstir.Simulation(missing)
    with pytest.raises(sandstir.SceneNotFoundError, match="paper/fig1a"):
        sandstir.Simulation("paper/fig9")


def test_bad_toml_file(tmp_path: pathlib.Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("[particles\ncount = 3\n")
    with pytest.raises(sandstir.SceneError, match="bad.toml"):
        sandstir.Simulation(bad)


def test_bad_argument_types() -> None:
    with pytest.raises(TypeError, match="bundled scene name, a path or a dict"):
        sandstir.Simulation(42)  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="overrides must be a dict"):
        sandstir.Simulation("paper/fig1b", [("run.seed", 1)])  # type: ignore[arg-type]
    with pytest.raises(sandstir.SceneError, match="keys must be strings"):
        sandstir.Simulation({"particles": {1: 2}})


def test_huge_particle_counts_fail_before_allocating() -> None:
    # Above the 32-bit slot limit: rejected by validation.
    with pytest.raises(sandstir.ParameterError, match="particles.count"):
        sandstir.Simulation(small_scene(), particles__count=2**40)
    # Allowed by the schema but far beyond this machine's memory.
    with pytest.raises(MemoryError, match="particles.count"):
        sandstir.Simulation(small_scene(), particles__count=4_000_000_000)
    with pytest.raises(sandstir.SceneError, match="64 bits"):
        sandstir.Simulation(small_scene(), particles__count=10**30)


SECTIONS = ["particles", "flow", "drag", "collisions", "run", "output", "analysis", "box"]


@settings(max_examples=40, deadline=None)
@given(
    section=st.sampled_from(SECTIONS),
    field=st.text(alphabet="abcdefghijklmnopqrstuvwxyz_", min_size=1, max_size=12),
)
def test_unknown_keys_are_rejected(section: str, field: str) -> None:
    known = set(sandstir.Simulation(small_scene()).scene.get(section, {}))
    if field in known or field in {"kind", "model"}:
        return
    with pytest.raises(sandstir.SceneError):
        sandstir.Simulation(small_scene(), {f"{section}.{field}": 1.0})


@settings(max_examples=40, deadline=None)
@given(
    key=st.sampled_from(
        ["collisions.tau_c", "collisions.restitution", "drag.tau", "run.t_end", "box.length", "flow.period"]
    ),
    value=st.one_of(
        st.floats(allow_nan=True, allow_infinity=True),
        st.integers(min_value=-(2**63), max_value=2**63 - 1),
        st.text(max_size=5),
        st.booleans(),
        st.lists(st.floats(), max_size=3),
    ),
)
def test_arbitrary_override_values_raise_value_errors_or_work(key: str, value: Any) -> None:
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", sandstir.SandstirWarning)
            sim = sandstir.Simulation(small_scene(), {key: value}, particles__count=20)
    except (ValueError, MemoryError):
        return
    assert sim.n == 20
