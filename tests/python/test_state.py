"""State as NumPy: zero-copy views that never dangle, (N, 2) arrays, and set_state."""

from __future__ import annotations

import gc
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import sandstir

from conftest import small_scene


def address(a: np.ndarray) -> int:
    return int(a.__array_interface__["data"][0])


def test_views_share_memory_and_are_read_only(scene: dict[str, Any]) -> None:
    sim = sandstir.Simulation(scene)
    for name in ("x", "y", "vx", "vy", "ids"):
        a, b = getattr(sim, name), getattr(sim, name)
        assert np.shares_memory(a, b), name
        assert a.shape == (sim.n,)
        assert not a.flags.writeable and not a.flags.owndata
        assert type(a.base).__name__ == "_StateKeeper"
        with pytest.raises(ValueError):
            a[0] = 0.5
        with pytest.raises(ValueError):
            a.flags.writeable = True
    assert sim.x.dtype == np.float64 and sim.ids.dtype == np.uint32


def test_views_point_into_the_engine(tracer_scene: dict[str, Any]) -> None:
    # Without collisions the engine moves particles in place, so the buffer a view points to
    # is the same before and after a step: the view is the engine's memory, not a copy.
    sim = sandstir.Simulation(tracer_scene)
    before = address(sim.x)
    gc.collect()
    sim.step()
    assert address(sim.x) == before


def test_a_view_keeps_the_simulation_alive(scene: dict[str, Any]) -> None:
    x = sandstir.Simulation(scene).x
    gc.collect()
    assert np.all((x >= 0) & (x < 1))


def test_views_are_frozen_snapshots(scene: dict[str, Any]) -> None:
    sim = sandstir.Simulation(scene)
    x, vx, ids = sim.x, sim.vx, sim.ids
    part = sim.y[10:20]  # a slice outliving the view it came from
    copies = x.copy(), vx.copy(), ids.copy(), part.copy()
    assert vx is not None
    sim.step(5)  # the cell sort permutes and swaps every column
    np.testing.assert_array_equal(x, copies[0])
    np.testing.assert_array_equal(vx, copies[1])
    np.testing.assert_array_equal(ids, copies[2])
    np.testing.assert_array_equal(part, copies[3])
    assert not np.array_equal(sim.x, copies[0])
    sim.set_state(np.full((sim.n, 2), 0.5), np.zeros((sim.n, 2)))  # frees the engine's columns
    np.testing.assert_array_equal(x, copies[0])
    np.testing.assert_array_equal(part, copies[3])
    assert np.all(sim.x == 0.5)


def test_positions_and_velocities(scene: dict[str, Any]) -> None:
    sim = sandstir.Simulation(scene)
    p, v = sim.positions, sim.velocities
    assert v is not None
    assert p.shape == v.shape == (sim.n, 2) and p.dtype == np.float64
    assert not p.flags.writeable and not v.flags.writeable and not p.flags.owndata
    assert type(p.base).__name__ == "_StateKeeper"
    with pytest.raises(ValueError):
        p[0, 0] = 0.5
    # Zero-copy: the columns of the (N, 2) views are the engine's x, y, vx and vy buffers.
    assert address(p[:, 0]) == address(sim.x) and address(p[:, 1]) == address(sim.y)
    assert address(v[:, 0]) == address(sim.vx) and address(v[:, 1]) == address(sim.vy)
    np.testing.assert_array_equal(p, np.column_stack([sim.x, sim.y]))
    np.testing.assert_array_equal(v, np.column_stack([sim.vx, sim.vy]))
    np.testing.assert_array_equal(p[3:7], np.column_stack([sim.x[3:7], sim.y[3:7]]))
    frozen = p.copy()
    sim.step(9)  # the cell index, a physical reorder and the flight all change the state
    np.testing.assert_array_equal(p, frozen)  # a view keeps the state it was read from
    assert not np.array_equal(sim.positions, frozen)
    np.testing.assert_array_equal(sim.positions, np.column_stack([sim.x, sim.y]))


def test_slots_and_ids(scene: dict[str, Any]) -> None:
    sim = sandstir.Simulation(scene)
    np.testing.assert_array_equal(sim.ids, np.arange(sim.n))
    sim.step(3)
    ids = sim.ids
    assert sorted(ids.tolist()) == list(range(sim.n))
    assert not np.array_equal(ids, np.arange(sim.n))  # collision scenes sort slots by cell


def test_tracers_have_no_velocities(tracer_scene: dict[str, Any]) -> None:
    sim = sandstir.Simulation(tracer_scene)
    assert sim.vx is None and sim.vy is None and sim.velocities is None
    assert sim.momentum is None and sim.temperature == 0.0
    assert sim.energy > 0  # the fluid's, at the particles
    sim.set_state(np.full((sim.n, 2), 0.25))
    with pytest.raises(sandstir.StateError, match="tracers"):
        sim.set_state(np.full((sim.n, 2), 0.25), np.zeros((sim.n, 2)))


def test_observables(scene: dict[str, Any]) -> None:
    sim = sandstir.Simulation(scene)
    vx, vy = sim.vx, sim.vy
    assert vx is not None and vy is not None
    assert sim.energy == pytest.approx(np.mean(vx**2 + vy**2), rel=1e-12)
    px, py = sim.momentum or (np.nan, np.nan)
    assert px == pytest.approx(vx.sum(), abs=1e-9) and py == pytest.approx(vy.sum(), abs=1e-9)
    mean = np.array([vx.mean(), vy.mean()])
    temp = 0.5 * np.mean((vx - mean[0]) ** 2 + (vy - mean[1]) ** 2)
    assert sim.temperature == pytest.approx(temp, rel=1e-12)
    sim.step(20)
    assert sim.collisions == sim.totals["collisions"] > 0


def test_set_state_round_trip(scene: dict[str, Any]) -> None:
    sim = sandstir.Simulation(scene)
    rng = np.random.default_rng(0)
    pos = rng.random((sim.n, 2))
    vel = rng.normal(size=(sim.n, 2))
    sim.step(2)
    t = sim.t
    sim.set_state(pos, vel)
    assert sim.t == t
    np.testing.assert_array_equal(sim.positions, pos)
    np.testing.assert_array_equal(sim.velocities, vel)
    np.testing.assert_array_equal(sim.ids, np.arange(sim.n))
    # Non-contiguous input is read correctly.
    wide = np.asfortranarray(rng.random((sim.n, 2)))
    sim.set_state(wide, vel[::-1])
    np.testing.assert_array_equal(sim.positions, wide)
    np.testing.assert_array_equal(sim.velocities, vel[::-1])


def test_set_state_errors_leave_the_state_alone(scene: dict[str, Any]) -> None:
    sim = sandstir.Simulation(scene)
    before = sim.positions.copy()
    n = sim.n
    with pytest.raises(sandstir.StateError, match="outside the box"):
        sim.set_state(np.full((n, 2), 1.0), np.zeros((n, 2)))
    with pytest.raises(sandstir.StateError, match="need velocities"):
        sim.set_state(np.full((n, 2), 0.5))
    with pytest.raises(TypeError, match="numpy.ndarray"):
        sim.set_state([[0.5, 0.5]] * n, np.zeros((n, 2)))  # type: ignore[arg-type]
    np.testing.assert_array_equal(sim.positions, before)


N_SMALL = 30


@pytest.fixture(scope="module")
def little() -> sandstir.Simulation:
    return sandstir.Simulation(small_scene(), particles__count=N_SMALL)


@settings(max_examples=60, deadline=None)
@given(
    shape=hnp.array_shapes(min_dims=0, max_dims=3, max_side=40).filter(lambda s: s != (N_SMALL, 2)),
)
def test_set_state_rejects_wrong_shapes(little: sandstir.Simulation, shape: tuple[int, ...]) -> None:
    good = np.full((N_SMALL, 2), 0.5)
    with pytest.raises(sandstir.StateError, match="shape"):
        little.set_state(np.full(shape, 0.5), good)
    with pytest.raises(sandstir.StateError, match="shape"):
        little.set_state(good, np.zeros(shape))


@settings(max_examples=30, deadline=None)
@given(dtype=st.sampled_from([np.float32, np.int64, np.int32, np.complex128, np.bool_, np.uint8, object]))
def test_set_state_rejects_wrong_dtypes(little: sandstir.Simulation, dtype: Any) -> None:
    good = np.full((N_SMALL, 2), 0.5)
    with pytest.raises(TypeError, match="float64"):
        little.set_state(good.astype(dtype), good)
    with pytest.raises(TypeError, match="float64"):
        little.set_state(good, good.astype(dtype))


@settings(max_examples=60, deadline=None)
@given(
    i=st.integers(0, N_SMALL - 1),
    j=st.integers(0, 1),
    bad=st.sampled_from([np.nan, np.inf, -np.inf]),
    which=st.sampled_from(["positions", "velocities"]),
)
def test_set_state_rejects_non_finite(little: sandstir.Simulation, i: int, j: int, bad: float, which: str) -> None:
    pos = np.full((N_SMALL, 2), 0.5)
    vel = np.zeros((N_SMALL, 2))
    (pos if which == "positions" else vel)[i, j] = bad
    with pytest.raises(sandstir.StateError, match=rf"{which}\[{i}, {j}\] = .* is not finite"):
        little.set_state(pos, vel)


@settings(max_examples=60, deadline=None)
@given(
    pos=hnp.arrays(np.float64, (N_SMALL, 2), elements=st.floats(-2.0, 3.0)),
)
def test_set_state_accepts_exactly_the_box(little: sandstir.Simulation, pos: np.ndarray) -> None:
    vel = np.zeros((N_SMALL, 2))
    inside = bool(np.all((pos >= 0.0) & (pos < 1.0)))
    if inside:
        little.set_state(pos, vel)
        np.testing.assert_array_equal(little.positions, pos)
    else:
        with pytest.raises(sandstir.StateError, match="outside the box"):
            little.set_state(pos, vel)
